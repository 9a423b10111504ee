"""Contact points on an object's surface (paper §3.1, Fig. 12).

A contact point ``p`` with outward unit normal ``n`` (object frame O, µm) is admissible
only where the tangent plane does not cut the object: every vertex ``v`` of the mesh
satisfies ``n · (v − p) ≤ support_tol`` (τ = 1e-3 R, :data:`SUPPORT_TOL_FRACTION`).
Such points lie within τ of the convex hull, and with the check near each point
(:class:`_ProbeConeCheck`) a probe that passes the accessibility test (eq. 2) at ``p``
cannot hit the object elsewhere.

The sampler, :func:`sample_contacts`, works in four stages.

1. **Supporting faces.** Faces are first joined into coplanar groups (across edges whose
   dihedral angle is below ``flat_tolerance``; a group must be planar within
   ``plane_tol`` as a whole, else it falls apart into single faces). A group supports
   the object when the plane with its area-weighted normal through its highest vertex
   has every hull vertex on its inner side (within ``support_tol``); then points
   anywhere on it are admissible.
2. **Regions.** Supporting groups wide enough to be real faces (``2·area / perimeter ≥
   2·edge_clearance``) are *flat* regions; the other supporting faces (facets of
   tessellated curves) are joined across edges with dihedral angle ≤ ``sharp_angle``
   into *curved* regions.
3. **Candidates.** Flat regions get a square grid of step ``min_spacing`` in their plane,
   through their area centroid and aligned with their longest boundary edge (refined
   2× or 4× only if no coarse grid point survives the clearance, e.g. on narrow chamfer
   strips); curved regions get random points, uniform by area, drawn from ``rng``.
   Candidates closer than ``edge_clearance`` to a *clearance edge* are dropped: a sharp
   edge (dihedral angle > ``sharp_angle``) or an edge between a supporting and a
   non-supporting face (where the tangent plane starts to cut the object).
4. **Selection.** Points are placed one at a time. First every region gets one point
   (or, when there are more than ``n_target`` regions, ``n_target // 2`` regions chosen
   by farthest-point order on their mean normals, to cover distinct directions),
   smallest regions first. Then the region that gets the next point is chosen by the
   Sainte-Laguë rule on the regions' usable areas (larger regions get more points, in
   proportion), and no region takes more than ``max_region_share · n_target`` points
   while other regions can still take one. In a flat region the first point is the grid
   point nearest the centroid of its still-available grid points and later ones are the
   grid points farthest from all points chosen so far; in a curved region points are
   taken in the random order they were drawn (dart throwing). Every new point keeps
   ``min_spacing`` from all points already chosen.

If the object cannot host ``n_target`` points under these constraints, the sampler
returns as many as fit, without a warning; :attr:`ContactSet.shortfall` says how many are
missing and the caller reports it. The result depends only on the mesh, the parameters
and the state of ``rng``.

Normals of flat-region points are the region's plane normal (and the points lie on the
supporting plane with that normal); normals of curved-region points are the normal of
the triangle they lie on, exact for the tessellated surface, so the tangent-plane
property holds exactly. A final brute-force check against the hull vertices guards it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from probe_common.validators import is_integer, positive_number
from probe_planner.core.errors import InvalidRequestError, MeshError
from probe_planner.core.mesh import ObjectModel

#: Contact-sampling arguments: finite numbers > 0 (or >= 0), never a bool.
_positive = functools.partial(positive_number, error=InvalidRequestError)

#: Default number of contact points (paper: 41–44; ``PlannerParams.n_contacts``).
DEFAULT_N_CONTACTS = 44

#: Kind labels of :attr:`ContactSet.kind`.
KIND_FLAT = "flat"
KIND_CURVED = "curved"

#: Default minimum spacing between contacts, as a fraction of the object radius.
SPACING_FRACTION = 0.10
#: Default edge clearance, as a fraction of the object radius.
CLEARANCE_FRACTION = 0.04
#: Default angle [rad] below which adjacent faces count as coplanar.
DEFAULT_FLAT_TOLERANCE = math.radians(0.5)
#: Default dihedral angle [rad] above which an edge is sharp.
DEFAULT_SHARP_ANGLE = math.radians(20.0)
#: Default largest share of ``n_target`` one region may take while others can still grow.
DEFAULT_MAX_REGION_SHARE = 0.25
#: Narrow regions (rims of thin plates, narrow faces): a region narrower than twice the
#: edge clearance keeps this fraction of its width as its own clearance, so its centre
#: line still holds points ...
NARROW_CLEARANCE_FRACTION = 0.4
#: ... but never less than this fraction of the edge clearance (0.01 R by default).
MIN_CLEARANCE_FRACTION = 0.25
#: Tangent-plane tolerance τ, as a fraction of the object radius: the tangent plane at a
#: contact may cut the object by up to τ (0.15 µm on a 150 µm scan). Why this is safe:
#: an accessible probe's cone lies at least Δφ above the tangent plane (its axis within
#: 90° − φ_l of n, its surface within φ of its axis), so an object point at most τ above
#: the plane can only be inside a probe's cone within τ / tan Δφ of the contact
#: (6.3 τ, 1 µm), and :class:`_ProbeConeCheck` checks the vertices there. 1e-5 R
#: (a few nm) refused the faces of every scanned (noisy) surface: a scan's vertex noise
#: (σ 0.03 µm) cuts most tangent planes by more, and the 150 µm scan kept 18 of 44
#: contacts (44 at 1e-3 R). No closed CAD part of the corpus changes its contacts.
SUPPORT_TOL_FRACTION = 1e-3
#: The probes' safety margin Δφ [rad] the support tolerance is checked with by default
#: (the paper's π/20, :attr:`PlannerParams.margin`).
DEFAULT_PROBE_MARGIN = math.pi / 20
#: Flatness tolerance of a flat region, as a fraction of the object radius.
PLANE_TOL_FRACTION = 1e-3

# Caps that keep the candidate sets (and so time and memory) bounded on big meshes.
_MAX_GRID_POINTS = 20_000
_GRID_REFINEMENTS = (1, 2, 4)  # grid step = min_spacing / refinement, finest last resort
_CURVED_DENSITY = 16.0  # random candidates per min_spacing² of curved area
_MIN_CURVED_CANDIDATES = 32
_MAX_CURVED_CANDIDATES = 20_000
_CHUNK = 2_000_000  # largest temporary (rows × cols) array in chunked products


@dataclass(frozen=True, eq=False)
class ContactSet:
    """Contact points on an object, in its frame O.

    Contact ids are ``1..n`` (array index + 1), as in the plan file.

    Attributes
    ----------
    points : ndarray, shape (n, 3)
        Contact positions in the object frame O [µm].
    normals : ndarray, shape (n, 3)
        Outward unit surface normals at the contacts, object frame.
    face_index : ndarray, shape (n,), int
        Mesh triangle each point lies on.
    kind : ndarray, shape (n,), str
        ``"flat"`` (grid point of a flat region) or ``"curved"`` (random point).
    region : ndarray, shape (n,), int
        Index of the surface region the point was drawn from (flat regions first).
    n_target : int
        Number of points requested.
    min_spacing : float
        Minimum distance kept between any two points [µm].
    edge_clearance : float
        Minimum distance kept from sharp edges and support boundaries [µm].
    """

    points: np.ndarray
    normals: np.ndarray
    face_index: np.ndarray
    kind: np.ndarray
    region: np.ndarray
    n_target: int = 0
    min_spacing: float = 0.0
    edge_clearance: float = 0.0

    def __post_init__(self) -> None:
        points = np.array(self.points, dtype=np.float64).reshape(-1, 3)
        normals = np.array(self.normals, dtype=np.float64).reshape(-1, 3)
        n = len(points)
        face_index = np.array(self.face_index, dtype=np.int64).reshape(-1)
        kind = np.array(self.kind, dtype="<U6").reshape(-1)
        region = np.array(self.region, dtype=np.int64).reshape(-1)
        for label, arr in (("normals", normals), ("face_index", face_index)):
            if len(arr) != n:
                raise InvalidRequestError(f"ContactSet: {label} has {len(arr)} rows, points {n}")
        for label, arr in (("kind", kind), ("region", region)):
            if len(arr) != n:
                raise InvalidRequestError(f"ContactSet: {label} has {len(arr)} rows, points {n}")
        if not (np.all(np.isfinite(points)) and np.all(np.isfinite(normals))):
            raise InvalidRequestError("ContactSet: points and normals must be finite")
        norms = np.linalg.norm(normals, axis=1)
        if n and np.max(np.abs(norms - 1.0)) > 1e-6:
            raise InvalidRequestError(
                f"ContactSet: normals must be unit vectors (norms {norms.min():.6g}.."
                f"{norms.max():.6g})"
            )
        bad_kind = sorted(set(kind.tolist()) - {KIND_FLAT, KIND_CURVED})
        if bad_kind:
            raise InvalidRequestError(f"ContactSet: unknown kind(s) {bad_kind}")
        for label, arr in (
            ("points", points),
            ("normals", normals),
            ("face_index", face_index),
            ("kind", kind),
            ("region", region),
        ):
            arr.flags.writeable = False
            object.__setattr__(self, label, arr)

    @property
    def n(self) -> int:
        """Number of contact points."""
        return len(self.points)

    def __len__(self) -> int:
        return self.n

    @property
    def ids(self) -> np.ndarray:
        """Contact ids ``1..n``, shape (n,)."""
        return np.arange(1, self.n + 1)

    @property
    def shortfall(self) -> int:
        """How many of the requested ``n_target`` points the object could not host."""
        return max(0, self.n_target - self.n)

    def to_list(self) -> list[dict]:
        """Plain-JSON list ``[{"id", "point", "normal"}, ...]`` (plan file ``contacts``)."""
        return [
            {"id": i + 1, "point": p, "normal": q}
            for i, (p, q) in enumerate(
                zip(self.points.tolist(), self.normals.tolist(), strict=True)
            )
        ]


@dataclass(frozen=True)
class SurfaceRegions:
    """Surface analysis of a mesh: supporting faces, regions, clearance edges."""

    supporting: np.ndarray  # (n_f,) bool
    face_region: np.ndarray  # (n_f,) int, -1 outside every region
    region_flat: np.ndarray  # (n_r,) bool
    region_normal: np.ndarray  # (n_r, 3): plane normal (flat) or mean normal (curved)
    region_offset: np.ndarray  # (n_r,): supporting-plane offset n·x = d (flat only)
    region_area: np.ndarray  # (n_r,) [µm²]
    clearance_edges: np.ndarray  # (n_e, 2, 3) segments [µm]
    region_width: np.ndarray | None = None  # (n_r,) 2·area/perimeter [µm]


def sample_contacts(
    obj: ObjectModel,
    n_target: int | None,
    rng: np.random.Generator,
    *,
    min_spacing: float | None = None,
    edge_clearance: float | None = None,
    flat_tolerance: float = DEFAULT_FLAT_TOLERANCE,
    sharp_angle: float = DEFAULT_SHARP_ANGLE,
    max_region_share: float = DEFAULT_MAX_REGION_SHARE,
    narrow_regions: bool = True,
    probe_margin: float = DEFAULT_PROBE_MARGIN,
) -> ContactSet:
    """Sample contact points where the tangent plane supports the object.

    Parameters
    ----------
    obj : ObjectModel
        The object; its mesh is in the object frame O [µm].
    n_target : int or None
        Number of points wanted; ``None`` means :data:`DEFAULT_N_CONTACTS` (44).
    rng : numpy.random.Generator
        Source of the random points on curved regions.
    min_spacing : float, optional
        Minimum distance between any two points [µm]; default
        ``SPACING_FRACTION · obj.radius`` (0.10 R). Also the grid step on flat regions.
    edge_clearance : float, optional
        Points closer than this to a sharp edge or to the boundary of the supporting
        surface are dropped [µm]; default ``CLEARANCE_FRACTION · obj.radius`` (0.04 R).
    flat_tolerance : float
        Largest angle [rad] between adjacent faces merged into one flat region.
    sharp_angle : float
        Dihedral angle [rad] above which an edge is sharp (kept clear of, and separating
        curved regions). Must exceed the facet angle of tessellated curves.
    max_region_share : float
        Largest fraction of ``n_target`` one region takes while other regions can still
        take points (keeps points off a single large face).
    narrow_regions : bool
        Regions narrower than twice ``edge_clearance`` (rims of thin plates, narrow faces)
        keep a clearance of their own (:func:`region_clearance`) instead of none at all.
    probe_margin : float
        The probes' safety margin Δφ [rad] (``PlannerParams.margin``): near each point,
        no vertex may lie inside the cone that holds every accessible probe
        (:data:`SUPPORT_TOL_FRACTION`).

    Returns
    -------
    ContactSet
        ``n ≤ n_target`` points with outward unit normals, object frame. Fewer than
        ``n_target`` points (see :attr:`ContactSet.shortfall`) means the object cannot
        host more with this spacing and clearance.

    Raises
    ------
    InvalidRequestError
        If a parameter is out of range or ``rng`` is not a ``numpy.random.Generator``.
    """
    if not isinstance(obj, ObjectModel):
        raise InvalidRequestError(f"obj must be an ObjectModel, got {type(obj).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise InvalidRequestError(f"rng must be a numpy.random.Generator, got {type(rng)!r}")
    if n_target is None:
        n_target = DEFAULT_N_CONTACTS
    if not is_integer(n_target):
        raise InvalidRequestError(f"n_target must be an integer, got {n_target!r}")
    n_target = int(n_target)
    if not 1 <= n_target <= 10_000:
        raise InvalidRequestError(f"n_target must be in 1..10000, got {n_target}")
    radius = obj.radius
    spacing = _positive(
        SPACING_FRACTION * radius if min_spacing is None else min_spacing, "min_spacing"
    )
    clearance = _positive(
        CLEARANCE_FRACTION * radius if edge_clearance is None else edge_clearance,
        "edge_clearance",
        allow_zero=True,
    )
    sharp_angle = _positive(sharp_angle, "sharp_angle")
    if sharp_angle >= math.pi / 2:
        raise InvalidRequestError(f"sharp_angle must be < π/2, got {sharp_angle!r}")
    flat_tolerance = _positive(flat_tolerance, "flat_tolerance")
    if flat_tolerance > sharp_angle:
        raise InvalidRequestError(
            f"flat_tolerance ({flat_tolerance!r}) must not exceed sharp_angle ({sharp_angle!r})"
        )
    share = _positive(max_region_share, "max_region_share")
    if share > 1:
        raise InvalidRequestError(f"max_region_share must be in (0, 1], got {share!r}")
    probe_margin = _positive(probe_margin, "probe_margin")
    if probe_margin >= math.pi / 2:
        raise InvalidRequestError(f"probe_margin must be < π/2, got {probe_margin!r}")

    mesh = obj.mesh
    regions = analyse_surface(
        mesh,
        flat_tolerance=flat_tolerance,
        sharp_angle=sharp_angle,
        min_flat_width=2.0 * clearance,
        support_tol=SUPPORT_TOL_FRACTION * radius,
        plane_tol=PLANE_TOL_FRACTION * radius,
        excluded_faces=obj.synthetic_faces,
    )
    cones = _ProbeConeCheck(np.asarray(mesh.vertices), SUPPORT_TOL_FRACTION * radius, probe_margin)
    cand = _candidates(mesh, regions, spacing, clearance, rng, narrow_regions, cones)
    chosen = _select(cand, regions, n_target, spacing, share)

    # Ids grouped by region (flat regions first), in pick order within a region.
    order = np.lexsort((np.arange(len(chosen)), cand.region[chosen]))
    chosen = chosen[order]
    points = cand.points[chosen]
    normals = cand.normals[chosen]
    # Guard: the construction guarantees the tangent-plane property; keep it checked.
    slack = _support_slack(points, normals, np.asarray(mesh.convex_hull.vertices))
    keep = slack <= SUPPORT_TOL_FRACTION * radius
    chosen, points, normals = chosen[keep], points[keep], normals[keep]
    flat = regions.region_flat[cand.region[chosen]]
    return ContactSet(
        points=points,
        normals=normals,
        face_index=cand.face[chosen],
        kind=np.where(flat, KIND_FLAT, KIND_CURVED),
        region=cand.region[chosen],
        n_target=n_target,
        min_spacing=spacing,
        edge_clearance=clearance,
    )


#: Fewest contact points a part must offer: a grasp holds it with three.
MIN_CONTACTS = 3


def require_contacts(obj: ObjectModel, contacts: ContactSet) -> None:
    """Refuse a part that offers fewer than :data:`MIN_CONTACTS` usable contact points.

    A usable point is one whose tangent plane keeps the whole part on one side (so it lies
    on the convex hull) and that keeps its spacing and edge clearance. The message says
    how much of the surface supports the part at all, which tells a part without such
    surface (every face cut by its own tangent plane) from one whose supporting surface
    is too narrow for the clearance.

    Raises
    ------
    MeshError
        With the counts, spacing, clearance and supporting share of the surface.
    """
    if contacts.n >= MIN_CONTACTS:
        return
    mesh = obj.mesh
    area = np.asarray(mesh.area_faces)
    slack = _support_slack(
        np.asarray(mesh.triangles_center),
        np.asarray(mesh.face_normals),
        np.asarray(mesh.convex_hull.vertices),
    )
    supporting = slack <= SUPPORT_TOL_FRACTION * obj.radius
    share = float(area[supporting].sum() / area.sum()) if area.sum() > 0 else 0.0
    raise MeshError(
        f"object {obj.name!r} ({obj.source}) offers {contacts.n} usable contact point"
        f"{'' if contacts.n == 1 else 's'} of the {contacts.n_target} sought, and a grasp "
        f"needs {MIN_CONTACTS}: a contact needs a tangent plane that keeps the whole part "
        f"on one side, {contacts.min_spacing:.3g} µm from other contacts and "
        f"{contacts.edge_clearance:.3g} µm from sharp edges; {100 * share:.1f} % of its "
        f"surface ({int(supporting.sum())} of {len(area)} triangles) has such a tangent plane"
    )


def _support_slack(points: np.ndarray, normals: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """``max_v n_i · (v − p_i)`` per point, shape (n,) [µm] (≤ 0: plane supports).

    Brute force over ``vertices`` (n_v, 3), in chunks.
    """
    if len(points) == 0:
        return np.zeros(0)
    out = np.empty(len(points))
    step = max(1, _CHUNK // max(1, len(vertices)))
    for start in range(0, len(points), step):
        sl = slice(start, start + step)
        proj = normals[sl] @ vertices.T  # (chunk, n_v)
        out[sl] = proj.max(axis=1) - np.einsum("ij,ij->i", normals[sl], points[sl])
    return out


def support_function(directions: np.ndarray, hull: trimesh.Trimesh) -> np.ndarray:
    """Support function ``h(n) = max_v n · v`` over the hull vertices, shape (n,) [µm].

    Exact, without the (n × hull vertices) product: a vertex whose hull neighbours are
    all no better in direction ``n`` maximises ``n · v`` over a convex polytope, so a
    vectorised hill climb on the hull's vertex graph, started at a vertex of the hull
    facet whose normal is nearest to ``n``, ends at the maximiser in a few steps.

    Parameters
    ----------
    directions : ndarray, shape (n, 3)
        Unit directions, object frame.
    hull : trimesh.Trimesh
        Convex hull of the object [µm].
    """
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    vertices = np.asarray(hull.vertices)
    if len(directions) == 0:
        return np.zeros(0)
    edges = np.asarray(hull.edges_unique)
    source = np.concatenate([edges[:, 0], edges[:, 1]])
    target = np.concatenate([edges[:, 1], edges[:, 0]])
    order = np.argsort(source, kind="stable")
    source, target = source[order], target[order]
    degree = np.bincount(source, minlength=len(vertices))
    max_degree = int(degree.max()) if len(degree) else 0
    if max_degree == 0 or max_degree * len(vertices) > _CHUNK:
        # A hull with a huge fan vertex: the padded table would not fit; brute force.
        return _support_slack(np.zeros_like(directions), directions, vertices)
    # Padded neighbour table; padding repeats the vertex itself (never an improvement).
    table = np.repeat(np.arange(len(vertices))[:, None], max_degree, axis=1)
    table[source, np.arange(len(source)) - np.repeat(np.cumsum(degree) - degree, degree)] = target
    _, facet = cKDTree(np.asarray(hull.face_normals)).query(directions)
    current = np.asarray(hull.faces)[facet, 0]
    value = np.einsum("ij,ij->i", directions, vertices[current])
    active = np.arange(len(directions))
    step = max(1, _CHUNK // (3 * max_degree))
    for _ in range(len(vertices)):  # each step strictly improves, so this bound is loose
        if len(active) == 0:
            break
        moved = []
        for start in range(0, len(active), step):
            idx = active[start : start + step]
            cand = table[current[idx]]  # (k, max_degree)
            vals = np.einsum("kj,kdj->kd", directions[idx], vertices[cand])
            best = np.argmax(vals, axis=1)
            best_val = vals[np.arange(len(idx)), best]
            # A relative margin stops the climb from cycling on plateaus (ties).
            better = best_val > value[idx] + 1e-12 * (1.0 + np.abs(value[idx]))
            current[idx[better]] = cand[better, best[better]]
            value[idx[better]] = best_val[better]
            moved.append(idx[better])
        active = np.concatenate(moved)
    return value


def _group_lists(labels: np.ndarray, n_groups: int) -> list[np.ndarray]:
    """Indices of each label 0..n_groups-1 (labels < 0 ignored), without O(n·groups)."""
    idx = np.flatnonzero(labels >= 0)
    order = idx[np.argsort(labels[idx], kind="stable")]
    counts = np.bincount(labels[idx], minlength=n_groups)
    return np.split(order, np.cumsum(counts)[:-1])


def analyse_surface(
    mesh: trimesh.Trimesh,
    *,
    flat_tolerance: float,
    sharp_angle: float,
    min_flat_width: float,
    support_tol: float,
    plane_tol: float,
    excluded_faces: np.ndarray | None = None,
) -> SurfaceRegions:
    """Find the supporting faces, group them into flat and curved regions.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Closed mesh in the object frame [µm].
    flat_tolerance, sharp_angle : float
        Coplanarity and sharp-edge angles [rad].
    min_flat_width : float
        Smallest ``2·area/perimeter`` of a flat region [µm]; narrower coplanar groups
        (facets of tessellated curves) count as curved.
    support_tol, plane_tol : float
        Tangent-plane and flatness tolerances [µm].
    excluded_faces : ndarray of bool, shape (n_f,), optional
        Faces that are not real surface (hole patches of a repaired scan): they hold no
        contact, and the edges between them and real faces are clearance edges.

    Returns
    -------
    SurfaceRegions
        Per-face support flags and region labels, per-region data, clearance edges.
    """
    vertices = np.asarray(mesh.vertices)
    faces = np.asarray(mesh.faces)
    face_normals = np.asarray(mesh.face_normals)
    face_area = np.asarray(mesh.area_faces)
    n_faces = len(faces)
    hull = mesh.convex_hull
    adjacency = np.asarray(mesh.face_adjacency)  # (n_a, 2) face pairs sharing an edge
    angles = np.asarray(mesh.face_adjacency_angles)
    adj_edges = np.asarray(mesh.face_adjacency_edges)  # (n_a, 2) vertex ids
    edge_length = np.linalg.norm(vertices[adj_edges[:, 0]] - vertices[adj_edges[:, 1]], axis=1)

    # Coplanar groups: faces joined across near-coplanar edges. A group is judged as a
    # whole (area-weighted normal), so sliver triangles with noisy normals inside a flat
    # face inherit the face's plane; a group bent by a chain of small angles is not
    # planar and falls back to single faces.
    n_groups, group = _components(n_faces, adjacency[angles < flat_tolerance])
    normal_sum = np.stack(
        [np.bincount(group, face_normals[:, k] * face_area, n_groups) for k in range(3)], 1
    )
    norm = np.linalg.norm(normal_sum, axis=1)
    group_normal = normal_sum / np.where(norm > 0, norm, 1.0)[:, None]
    gn = group_normal[group]  # (n_f, 3)
    height = np.einsum("fj,fkj->fk", gn, vertices[faces])  # (n_f, 3) vertex heights
    top = np.full(n_groups, -np.inf)
    bottom = np.full(n_groups, np.inf)
    np.maximum.at(top, group, height.max(axis=1))
    np.minimum.at(bottom, group, height.min(axis=1))
    min_cos = np.ones(n_groups)
    np.minimum.at(min_cos, group, np.einsum("ij,ij->i", face_normals, gn))
    planar = (norm > 0) & (top - bottom <= plane_tol) & (min_cos >= math.cos(flat_tolerance))
    planar_face = planar[group]
    if not planar_face.all():
        # Non-planar groups dissolve into single faces, labelled after the planar groups.
        relabel = np.cumsum(planar) - 1
        group = np.where(planar_face, relabel[group], -1)
        loose = np.flatnonzero(~planar_face)
        group[loose] = np.count_nonzero(planar) + np.arange(len(loose))
        n_groups = np.count_nonzero(planar) + len(loose)
        # A single face is planar in its own normal.
        group_normal = np.concatenate([group_normal[planar], face_normals[loose]])
        loose_top = np.einsum("ij,ij->i", face_normals[loose], vertices[faces[loose, 0]])
        top = np.concatenate([top[planar], loose_top])

    # The plane through a group's highest vertex, with the group normal, must support.
    group_supports = support_function(group_normal, hull) - top <= support_tol
    supporting = group_supports[group]
    if excluded_faces is not None:
        supporting = supporting & ~np.asarray(excluded_faces, dtype=bool)

    group_area = np.bincount(group, face_area, n_groups)
    face_perimeter = np.linalg.norm(
        vertices[faces] - vertices[np.roll(faces, -1, axis=1)], axis=2
    ).sum(axis=1)
    internal = group[adjacency[:, 0]] == group[adjacency[:, 1]]
    perimeter = np.bincount(group, face_perimeter, n_groups) - 2.0 * np.bincount(
        group[adjacency[internal, 0]], edge_length[internal], n_groups
    )
    width = 2.0 * group_area / np.where(perimeter > 0, perimeter, np.inf)
    flat_group = group_supports & (width >= min_flat_width) & (group_area > 0)
    is_flat_face = flat_group[group] & supporting

    # Curved regions: the other supporting faces, joined across non-sharp edges.
    curved_face = supporting & ~is_flat_face
    curved_link = (
        curved_face[adjacency[:, 0]] & curved_face[adjacency[:, 1]] & (angles <= sharp_angle)
    )
    n_curved, curved = _components(n_faces, adjacency[curved_link])
    curved = np.where(curved_face, curved, -1)
    curved_area = np.bincount(curved[curved_face], face_area[curved_face], n_curved)
    same_curved = curved_face[adjacency[:, 0]] & (
        curved[adjacency[:, 0]] == curved[adjacency[:, 1]]
    )
    curved_perimeter = np.bincount(
        curved[curved_face], face_perimeter[curved_face], n_curved
    ) - 2.0 * np.bincount(curved[adjacency[same_curved, 0]], edge_length[same_curved], n_curved)
    curved_width = 2.0 * curved_area / np.where(curved_perimeter > 0, curved_perimeter, np.inf)
    curved_sum = np.stack(
        [
            np.bincount(
                curved[curved_face], (face_normals[:, k] * face_area)[curved_face], n_curved
            )
            for k in range(3)
        ],
        1,
    )

    # Region numbering: flat regions by decreasing area, then curved ones.
    flat_ids = np.flatnonzero(flat_group)
    flat_ids = flat_ids[np.argsort(-group_area[flat_ids], kind="stable")]
    curved_ids = np.flatnonzero(curved_area > 0)
    curved_ids = curved_ids[np.argsort(-curved_area[curved_ids], kind="stable")]
    face_region = np.full(n_faces, -1, dtype=np.int64)
    flat_rank = np.full(n_groups, -1, dtype=np.int64)
    flat_rank[flat_ids] = np.arange(len(flat_ids))
    face_region[is_flat_face] = flat_rank[group[is_flat_face]]
    curved_rank = np.full(n_curved, -1, dtype=np.int64)
    curved_rank[curved_ids] = len(flat_ids) + np.arange(len(curved_ids))
    face_region[curved_face] = curved_rank[curved[curved_face]]

    flat_normal = group_normal[flat_ids]
    # The supporting plane with the region's normal: every hull vertex on its inner side.
    flat_offset = support_function(flat_normal, hull)
    mean = curved_sum[curved_ids]
    mean_norm = np.linalg.norm(mean, axis=1, keepdims=True)
    mean = mean / np.where(mean_norm > 0, mean_norm, 1.0)

    # Clearance edges: sharp creases, and where the tangent plane starts to cut the object.
    support_change = supporting[adjacency[:, 0]] != supporting[adjacency[:, 1]]
    clear = (angles > sharp_angle) | support_change
    segments = vertices[adj_edges[clear]]
    # Open or non-manifold edges (not in face_adjacency) would also be edges to keep off.
    counts = np.bincount(mesh.edges_unique_inverse, minlength=len(mesh.edges_unique))
    odd = np.asarray(mesh.edges_unique)[counts != 2]
    if len(odd):
        segments = np.concatenate([segments, vertices[odd]])

    return SurfaceRegions(
        supporting=supporting,
        face_region=face_region,
        region_flat=np.concatenate(
            [np.ones(len(flat_ids), dtype=bool), np.zeros(len(curved_ids), dtype=bool)]
        ),
        region_normal=np.concatenate([flat_normal, mean]).reshape(-1, 3),
        region_offset=np.concatenate([flat_offset, np.full(len(curved_ids), np.nan)]),
        region_area=np.concatenate([group_area[flat_ids], curved_area[curved_ids]]),
        clearance_edges=segments.reshape(-1, 2, 3),
        region_width=np.concatenate([width[flat_ids], curved_width[curved_ids]]),
    )


def _components(n: int, pairs: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of a graph on ``n`` nodes given as (m, 2) index pairs."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)


@dataclass(frozen=True)
class _Candidates:
    points: np.ndarray  # (m, 3)
    normals: np.ndarray  # (m, 3)
    face: np.ndarray  # (m,)
    region: np.ndarray  # (m,)
    usable_area: np.ndarray  # (n_r,) [µm²] area left after the clearance filter


def _candidates(
    mesh: trimesh.Trimesh,
    regions: SurfaceRegions,
    spacing: float,
    clearance: float,
    rng: np.random.Generator,
    narrow_regions: bool = True,
    cones: _ProbeConeCheck | None = None,
) -> _Candidates:
    """Grid candidates on flat regions, random candidates on curved ones, edge-filtered
    (and, with ``cones``, clear of every accessible probe's cone)."""
    tri = np.asarray(mesh.triangles)
    vertices = np.asarray(mesh.vertices)
    mesh_faces = np.asarray(mesh.faces)
    face_normals = np.asarray(mesh.face_normals)
    face_area = np.asarray(mesh.area_faces)
    pts, nrm, fcs, reg = [], [], [], []
    edges = _SegmentIndex(regions.clearance_edges)
    n_regions = len(regions.region_area)
    usable = np.zeros(n_regions)
    for r, faces in enumerate(_group_lists(regions.face_region, n_regions)):
        clear_r = region_clearance(regions, r, clearance) if narrow_regions else clearance
        if regions.region_flat[r]:
            # Grid of step min_spacing; regions narrower than the grid (chamfer strips)
            # get a finer grid only when no coarse grid point clears the edges.
            for refine in _GRID_REFINEMENTS:
                p, f, cell = _grid_on_region(
                    mesh_faces[faces],
                    vertices,
                    regions.region_normal[r],
                    regions.region_offset[r],
                    spacing / refine,
                )
                keep = edges.far(p, clear_r)
                if keep.any():
                    break
            n = np.broadcast_to(regions.region_normal[r], p.shape)
        else:
            area = face_area[faces]
            k = int(
                np.clip(
                    math.ceil(_CURVED_DENSITY * area.sum() / spacing**2),
                    _MIN_CURVED_CANDIDATES,
                    _MAX_CURVED_CANDIDATES,
                )
            )
            p, f = _random_on_faces(tri[faces], area, k, rng)
            n = face_normals[faces[f]]
            cell = area.sum() / k
            keep = edges.far(p, clear_r)
        if cones is not None and keep.any():
            keep[keep] = cones.clear(p[keep], n[keep])
        usable[r] = cell * np.count_nonzero(keep)
        pts.append(p[keep])
        nrm.append(n[keep])
        fcs.append(faces[f[keep]])
        reg.append(np.full(np.count_nonzero(keep), r, dtype=np.int64))
    if not pts:
        empty = np.zeros((0, 3))
        return _Candidates(empty, empty, np.zeros(0, np.int64), np.zeros(0, np.int64), usable)
    return _Candidates(
        points=np.concatenate(pts),
        normals=np.concatenate(nrm),
        face=np.concatenate(fcs),
        region=np.concatenate(reg),
        usable_area=usable,
    )


class _ProbeConeCheck:
    """Near a contact, no vertex inside the cone that holds every accessible probe.

    An accessible probe's axis is within 90° − φ_l of the contact normal ``n`` and its
    surface within φ of the axis, so every probe that may touch ``p`` lies in the cone of
    half-angle 90° − Δφ about ``n`` with apex ``p``. Where the tangent plane cuts the
    object by at most ``support_tol`` (τ), an object point can only be in that cone
    within ``τ / tan Δφ`` of ``p`` (its height above the plane is at least
    ``tan Δφ`` × its distance along the plane); vertices within twice that are tested
    (the faces that rise there are shorter than τ / tan Δφ: their vertices lie within).

    Parameters
    ----------
    vertices : ndarray, shape (V, 3)
        Mesh vertices, object frame O [µm].
    support_tol : float
        τ [µm].
    margin : float
        Δφ [rad].
    """

    def __init__(self, vertices: np.ndarray, support_tol: float, margin: float) -> None:
        self._vertices = vertices
        self._tree = cKDTree(vertices)
        self._radius = 2.0 * support_tol / math.tan(margin)
        self._sin_margin = math.sin(margin)

    def clear(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Per point, no vertex within reach strictly inside the cone, shape (m,) bool.

        ``points``, ``normals``: shape (m, 3), object frame [µm], unit normals.
        """
        near = self._tree.query_ball_point(points, self._radius)
        counts = np.fromiter((len(v) for v in near), dtype=np.int64, count=len(near))
        if not counts.any():
            return np.ones(len(points), dtype=bool)
        owner = np.repeat(np.arange(len(points)), counts)
        index = np.fromiter((i for v in near for i in v), dtype=np.int64, count=counts.sum())
        d = self._vertices[index] - points[owner]
        height = np.einsum("ij,ij->i", d, normals[owner])
        # inside: the angle to n below 90° − Δφ, i.e. n·d > |d| sin Δφ (with a hair of slack
        # for the contact's own face, whose vertices lie in its plane)
        inside = height > np.linalg.norm(d, axis=1) * self._sin_margin + 1e-9
        bad = np.zeros(len(points), dtype=bool)
        np.logical_or.at(bad, owner, inside)
        return ~bad


def region_clearance(regions: SurfaceRegions, r: int, clearance: float) -> float:
    """Edge clearance of region ``r`` [µm].

    The clearance keeps contacts where the normal is well defined, away from edges. A
    region narrower than twice the clearance (the rim of a plate thinner than that, a
    narrow face) would keep no point at all, although a probe can touch its middle: it
    keeps :data:`NARROW_CLEARANCE_FRACTION` of its width ``w = 2·area/perimeter`` instead,
    never less than :data:`MIN_CLEARANCE_FRACTION` of the clearance. Wider regions keep
    the clearance unchanged.
    """
    if regions.region_width is None:
        return clearance
    width = float(regions.region_width[r])
    if not width < 2.0 * clearance:
        return clearance
    return min(
        clearance, max(MIN_CLEARANCE_FRACTION * clearance, NARROW_CLEARANCE_FRACTION * width)
    )


def _plane_basis(
    normal: np.ndarray, faces: np.ndarray, vertices: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """In-plane unit axes (u, v), u along the longest boundary edge of a face group.

    ``faces`` (t, 3) are vertex indices into ``vertices`` (n_v, 3). Boundary edges (used
    by one triangle of the group) give a rectangle's sides, where the longest triangle
    edge would be its diagonal.
    """
    edges = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=-1).reshape(-1, 2), 1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = unique[counts == 1] if np.any(counts == 1) else unique
    vectors = vertices[boundary[:, 1]] - vertices[boundary[:, 0]]
    vectors = vectors - np.outer(vectors @ normal, normal)
    u = vectors[np.argmax(np.linalg.norm(vectors, axis=1))]
    u = u / np.linalg.norm(u)
    return u, np.cross(normal, u)


def _grid_on_region(
    faces: np.ndarray, vertices: np.ndarray, normal: np.ndarray, offset: float, spacing: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Square-grid points inside a flat region, on its supporting plane.

    ``faces`` (t, 3) are the region's triangles as indices into ``vertices`` (n_v, 3) [µm].
    Returns the points (m, 3) [µm], the index (m,) of the triangle (within ``faces``)
    each lies in, and the grid cell area [µm²].
    """
    tri = vertices[faces]
    u, v = _plane_basis(normal, faces, vertices)
    tri2 = np.stack([tri @ u, tri @ v], axis=-1)  # (t, 3, 2)
    lo = tri2.reshape(-1, 2).min(axis=0)
    hi = tri2.reshape(-1, 2).max(axis=0)
    e1, e2 = tri2[:, 1] - tri2[:, 0], tri2[:, 2] - tri2[:, 0]
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]  # twice the signed triangle areas
    area = 0.5 * np.abs(cross).sum()
    if not area > 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64), 0.0
    # Grid through the area centroid: symmetric faces get symmetric grids, and a strip
    # gets a row along its centre line.
    centroid = (np.abs(cross)[:, None] * tri2.mean(axis=1)).sum(axis=0) / (2.0 * area)
    step = max(spacing, math.sqrt(area / _MAX_GRID_POINTS))
    first = np.floor((lo - centroid) / step)
    last = np.ceil((hi - centroid) / step)
    gu, gv = np.meshgrid(
        centroid[0] + step * np.arange(first[0], last[0] + 1),
        centroid[1] + step * np.arange(first[1], last[1] + 1),
    )
    grid = np.column_stack([gu.ravel(), gv.ravel()])
    face = _locate_in_triangles(grid, tri2)
    inside = face >= 0
    grid, face = grid[inside], face[inside]
    points = offset * normal + np.outer(grid[:, 0], u) + np.outer(grid[:, 1], v)
    return points, face, step * step


def _locate_in_triangles(pts: np.ndarray, tri2: np.ndarray) -> np.ndarray:
    """Index of a 2-D triangle containing each point, or -1; shapes (m, 2), (t, 3, 2)."""
    out = np.full(len(pts), -1, dtype=np.int64)
    a, b, c = tri2[:, 0], tri2[:, 1], tri2[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    good = np.abs(det) > 0
    a, b, c, det = a[good], b[good], c[good], det[good]
    ids = np.flatnonzero(good)
    if len(ids) == 0:
        return out
    step = max(1, _CHUNK // len(ids))
    eps = 1e-9
    for start in range(0, len(pts), step):
        p = pts[start : start + step, None, :]  # (chunk, 1, 2)
        l1 = (
            (b[:, 1] - c[:, 1]) * (p[..., 0] - c[:, 0])
            + (c[:, 0] - b[:, 0]) * (p[..., 1] - c[:, 1])
        ) / det
        l2 = (
            (c[:, 1] - a[:, 1]) * (p[..., 0] - c[:, 0])
            + (a[:, 0] - c[:, 0]) * (p[..., 1] - c[:, 1])
        ) / det
        inside = (l1 >= -eps) & (l2 >= -eps) & (1.0 - l1 - l2 >= -eps)
        hit = inside.any(axis=1)
        out[start : start + step][hit] = ids[np.argmax(inside[hit], axis=1)]
    return out


def _random_on_faces(
    tri: np.ndarray, area: np.ndarray, k: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``k`` points uniform by area on triangles (t, 3, 3); returns points and triangle ids."""
    face = rng.choice(len(tri), size=k, p=area / area.sum())
    r1, r2 = rng.random(k), rng.random(k)
    s = np.sqrt(r1)
    w = np.column_stack([1.0 - s, s * (1.0 - r2), s * r2])
    return np.einsum("kj,kjd->kd", w, tri[face]), face


class _SegmentIndex:
    """Which points keep a clearance from a set of segments (e, 2, 3) [µm].

    Segments are cut into pieces no longer than the clearance, so a k-d tree on piece
    midpoints finds every piece within reach of a point. The pieces and the tree are built
    once per clearance value and reused for every region (a noisy scan has hundreds of
    regions and thousands of clearance edges: rebuilding them per region cost seconds).
    """

    def __init__(self, segments: np.ndarray) -> None:
        self._segments = segments
        self._by_clearance: dict[float, tuple] = {}

    def _index(self, clearance: float) -> tuple:
        if clearance not in self._by_clearance:
            a, b = self._segments[:, 0], self._segments[:, 1]
            length = np.linalg.norm(b - a, axis=1)
            pieces = np.maximum(1, np.ceil(length / clearance).astype(int))
            seg = np.repeat(np.arange(len(self._segments)), pieces)
            first = np.cumsum(pieces) - pieces
            t0 = (np.arange(len(seg)) - np.repeat(first, pieces)) / np.repeat(pieces, pieces)
            t1 = t0 + 1.0 / np.repeat(pieces, pieces)
            pa = a[seg] + t0[:, None] * (b - a)[seg]
            pb = a[seg] + t1[:, None] * (b - a)[seg]
            half = 0.5 * np.linalg.norm(pb - pa, axis=1).max()
            self._by_clearance[clearance] = (pa, pb, half, cKDTree(0.5 * (pa + pb)))
        return self._by_clearance[clearance]

    def far(self, points: np.ndarray, clearance: float) -> np.ndarray:
        """Mask (m,) of points at distance ≥ ``clearance`` from every segment."""
        keep = np.ones(len(points), dtype=bool)
        if clearance <= 0 or len(self._segments) == 0 or len(points) == 0:
            return keep
        pa, pb, half, tree = self._index(float(clearance))
        near = tree.query_ball_point(points, r=clearance + half)
        lens = np.fromiter((len(x) for x in near), dtype=np.int64, count=len(near))
        if lens.sum() == 0:
            return keep
        pi = np.repeat(np.arange(len(points)), lens)
        si = np.fromiter((i for x in near for i in x), dtype=np.int64, count=int(lens.sum()))
        d = _point_segment_distance(points[pi], pa[si], pb[si])
        too_close = np.zeros(len(points), dtype=bool)
        np.logical_or.at(too_close, pi, d < clearance)
        return ~too_close


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (m,) from points p to segments [a, b], all shapes (m, 3)."""
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", p - a, ab) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _coverage_regions(regions: SurfaceRegions, has_cand: np.ndarray, n_target: int) -> np.ndarray:
    """Regions that get a first point.

    All regions with candidates if there are at most ``n_target``; otherwise
    ``n_target // 2`` of them with spread-out normals, so the rest of the points still
    follow the areas.
    """
    ids = np.flatnonzero(has_cand)
    if len(ids) <= n_target:
        return ids
    k = max(1, n_target // 2)
    normals = regions.region_normal[ids]
    chosen = [int(np.argmax(regions.region_area[ids]))]
    # Farthest-point order on the sphere of region normals, from the largest region.
    best = normals @ normals[chosen[0]]
    for _ in range(k - 1):
        nxt = int(np.argmin(best))
        chosen.append(nxt)
        best = np.maximum(best, normals @ normals[nxt])
    return ids[np.array(chosen)]


def _select(
    cand: _Candidates,
    regions: SurfaceRegions,
    n_target: int,
    spacing: float,
    share: float,
) -> np.ndarray:
    """Pick up to ``n_target`` candidate indices (see the module docstring, stage 4)."""
    n_regions = len(regions.region_area)
    m = len(cand.points)
    valid = np.ones(m, dtype=bool)
    mindist = np.full(m, np.inf)  # distance of each candidate to the chosen points
    chosen: list[int] = []
    seats = np.zeros(n_regions, dtype=np.int64)
    weight = cand.usable_area
    cap = max(1, math.ceil(share * n_target))

    def open_regions() -> np.ndarray:
        return np.bincount(cand.region[valid], minlength=n_regions) > 0

    def place(r: int) -> None:
        idx = np.flatnonzero(valid & (cand.region == r))
        if regions.region_flat[r]:
            if seats[r] == 0:
                centroid = cand.points[idx].mean(axis=0)
                pick = idx[np.argmin(np.linalg.norm(cand.points[idx] - centroid, axis=1))]
            else:
                pick = idx[np.argmax(mindist[idx])]
        else:
            # Curved candidates were drawn i.i.d.: index order is a random order.
            pick = idx[0]
        chosen.append(int(pick))
        seats[r] += 1
        d = np.linalg.norm(cand.points - cand.points[pick], axis=1)
        np.minimum(mindist, d, out=mindist)
        valid[d < spacing] = False
        valid[pick] = False

    has_cand = open_regions()
    first = _coverage_regions(regions, has_cand, n_target)
    # Small regions first: their few candidates are the easiest to crowd out.
    for r in first[np.argsort(weight[first], kind="stable")]:
        if len(chosen) >= n_target:
            break
        if open_regions()[r]:
            place(int(r))
    for limit in (cap, n_target):
        while len(chosen) < n_target:
            avail = open_regions() & (seats < limit)
            if not avail.any():
                break
            # Sainte-Laguë: next point to the region with the most area per point.
            priority = np.where(avail, weight / (2.0 * seats + 1.0), -np.inf)
            place(int(np.argmax(priority)))
    return np.array(chosen, dtype=np.int64)
