"""Closing open (scanned) surfaces so that an open mesh can still be planned.

A reconstructed part is rarely a closed surface: a scanner leaves holes where it saw
nothing, and stitching leaves non-manifold edges. The planner needs from the surface
(docs/objects-and-contacts.md, "Open meshes"):

- the contact points: they lie on real faces where the tangent plane supports the part
  (the convex hull of the vertices), away from open and non-manifold edges;
- the object frame O at the centre of mass, and the torque scale (the radius about O).

Weight is neglected in the model, so force closure and the pull-off test do not depend on
where O lies (they are membership questions in wrench space, unchanged by moving the
reference point); only the frame convention and the quality figure do.

:func:`close_surface` therefore tries, in order:

1. ``trimesh.repair.fill_holes`` (single triangle and quad holes);
2. a fan over every boundary loop (a new vertex at the loop's centroid), after dropping
   faces on non-manifold edges, which opens them into boundary loops too;
3. if the surface still does not close (or the closed surface has no positive volume):
   the open surface is kept as it is, and the centre of mass is *bounded*, not computed:
   it lies inside the convex hull of the vertices, and O is put at the hull's centroid.

Faces added by steps 1–2 are not real surface: they are reported as *synthetic* so that
no contact is placed on them (and the edges they share with real faces are kept clear of).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

#: Longest boundary loop filled by a fan [edges]: beyond it the hole is a missing side of
#: the part, and a fan over it would invent a large face.
MAX_FAN_LOOP = 4096


@dataclass(frozen=True)
class ClosedSurface:
    """Result of :func:`close_surface`.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        The surface to plan with: closed when ``closed``, else the open input (with its
        non-manifold faces still there), vertices in the input's coordinates [µm].
    synthetic : ndarray of bool, shape (n_f,)
        Per face of ``mesh``: added by the repair (no contact may lie on it).
    closed : bool
        The surface is watertight and encloses a positive volume.
    center : ndarray, shape (3,)
        The centre of mass [µm] (uniform density) when ``closed``; else the centroid of
        the convex hull, the centre of the region the true centre of mass is bounded to.
    notes : tuple of str
        What was done and assumed, one line each (for ``ObjectModel.repairs``).
    """

    mesh: trimesh.Trimesh
    synthetic: np.ndarray
    closed: bool
    center: np.ndarray
    notes: tuple[str, ...]


def count_open_edges(mesh: trimesh.Trimesh) -> int:
    """Edges not shared by exactly two faces (open boundary or non-manifold)."""
    counts = np.bincount(mesh.edges_unique_inverse, minlength=len(mesh.edges_unique))
    return int(np.count_nonzero(counts != 2))


def _edge_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directed edges (3 n_f, 2), their undirected key's id, and the count per key."""
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    lo, hi = directed.min(axis=1), directed.max(axis=1)
    key = lo * (int(faces.max(initial=0)) + 1) + hi  # one integer per undirected edge
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    return directed, inverse.reshape(-1), counts


def _boundary_loops(directed: np.ndarray) -> list[np.ndarray] | None:
    """Vertex loops of the boundary edges (each edge a → b once); None if a vertex has
    more than one outgoing boundary edge (a pinched boundary a fan cannot close)."""
    nxt: dict[int, int] = {}
    for a, b in directed.tolist():
        if a in nxt:
            return None
        nxt[a] = b
    loops, seen = [], set()
    for start in nxt:
        if start in seen:
            continue
        loop = [start]
        seen.add(start)
        v = nxt[start]
        while v != start:
            if v in seen or v not in nxt or len(loop) > MAX_FAN_LOOP:
                return None
            loop.append(v)
            seen.add(v)
            v = nxt[v]
        loops.append(np.array(loop))
    return loops


def _fan_fill(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, int, int] | None:
    """Drop faces on non-manifold edges, then close every boundary loop with a fan.

    Returns the new mesh, the number of original faces kept (they come first) and the
    number of loops filled; None when the boundary cannot be closed this way.
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    _, inverse, counts = _edge_counts(faces)
    bad_face = np.zeros(len(faces), dtype=bool)
    over = counts[inverse] > 2
    bad_face[np.flatnonzero(over) % len(faces)] = True
    faces = faces[~bad_face]
    if len(faces) == 0:
        return None
    directed, inverse, counts = _edge_counts(faces)
    boundary = directed[counts[inverse] == 1]
    if len(boundary) == 0:
        return None
    loops = _boundary_loops(boundary)
    if loops is None:
        return None
    new_vertices, new_faces = [vertices], [faces]
    n_v = len(vertices)
    for loop in loops:
        if len(loop) < 3:
            return None
        centre = vertices[loop].mean(axis=0)
        a, b = loop, np.roll(loop, -1)
        # The boundary runs a → b in the faces beside it; the patch runs b → a.
        new_faces.append(np.stack([b, a, np.full(len(loop), n_v)], axis=1))
        new_vertices.append(centre[None])
        n_v += 1
    out = trimesh.Trimesh(np.concatenate(new_vertices), np.concatenate(new_faces), process=False)
    return out, len(faces), len(loops)


def close_surface(mesh: trimesh.Trimesh) -> ClosedSurface:
    """Close an open surface, or bound its centre of mass when it cannot be closed.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A single-body surface [µm] that is not watertight; not modified.

    Returns
    -------
    ClosedSurface
    """
    n_open = count_open_edges(mesh)
    n_faces = len(mesh.faces)
    filled = mesh.copy()
    trimesh.repair.fill_holes(filled)
    if filled.is_watertight and filled.is_winding_consistent:
        synthetic = np.arange(len(filled.faces)) >= n_faces
        result = _closed(filled, synthetic, (f"filled holes ({n_open} open edges)",))
        if result.closed:
            return result
    wound = mesh.copy()
    trimesh.repair.fix_winding(wound)
    fan = _fan_fill(wound)
    if fan is not None:
        out, n_kept, n_loops = fan
        if out.is_watertight and out.is_winding_consistent:
            synthetic = np.arange(len(out.faces)) >= n_kept
            dropped = n_faces - n_kept
            note = (
                f"filled {n_loops} hole{'s' if n_loops != 1 else ''} ({n_open} open or "
                "non-manifold edges) with flat fans"
                + (f", after removing {dropped} faces on non-manifold edges" if dropped else "")
                + "; no contact is placed on the patches"
            )
            result = _closed(out, synthetic, (note,))
            if result.closed:
                return result
    hull = mesh.convex_hull
    center = np.asarray(hull.center_mass, dtype=np.float64)
    kept = mesh.copy()
    if _signed_volume_about(kept, center) < 0:
        # Outward normals decide where contacts go: a scan wound inside-out is flipped.
        kept.invert()
    note = (
        f"open surface ({n_open} open or non-manifold edges) that hole filling does not "
        f"close: planned as it is; centre of mass assumed at the convex hull's centroid "
        f"(the true one lies inside the hull, volume at most {hull.volume:.3g} µm³; weight "
        "is neglected, so force closure and pull-off do not depend on it); no contact "
        "near an open edge"
    )
    return ClosedSurface(
        mesh=kept,
        synthetic=np.zeros(n_faces, dtype=bool),
        closed=False,
        center=center,
        notes=(note,),
    )


def _signed_volume_about(mesh: trimesh.Trimesh, point: np.ndarray) -> float:
    """Signed volume of the cone from ``point`` over the faces [µm³] (> 0: mostly outward)."""
    tri = np.asarray(mesh.triangles) - point
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def _closed(mesh: trimesh.Trimesh, synthetic: np.ndarray, notes: tuple[str, ...]) -> ClosedSurface:
    """A closed surface, flipped outward if it came out inside-out."""
    if mesh.volume < 0:
        mesh.invert()
    volume = float(mesh.volume)
    center = np.asarray(mesh.center_mass, dtype=np.float64) if volume > 0 else np.zeros(3)
    return ClosedSurface(
        mesh=mesh,
        synthetic=synthetic,
        closed=bool(volume > 0 and np.all(np.isfinite(center))),
        center=center,
        notes=notes,
    )
