"""Loading object meshes into :class:`ObjectModel` records.

An object is a rigid, closed triangle mesh. Mesh files (STL, OBJ, PLY) are read in
**micrometres** (µm) unless told otherwise: ``scale`` converts files drawn in other units
(:data:`UNITS`, :func:`scale_from_units`: ``scale=1000`` for millimetres). The loaded mesh
is re-expressed in the object frame O, whose origin is the mesh's centre of mass (uniform
density), with axes parallel to the file's axes.

The loader validates at the boundary and raises :class:`~probe_planner.core.errors.MeshError`
with a one-line message naming the file and the problem: missing file, file too big,
unsupported extension, not a triangle mesh (a point cloud, lines), empty, too many faces,
non-finite vertices, several separate bodies (unless ``body`` picks one), degenerate (zero
area or volume, or an open surface whose convex hull has no volume), and a size
implausible for the cell (:data:`EXTENT_RANGE`; the message suggests the units that would
make it plausible). Inconsistent winding and inverted normals are repaired (and listed in
:attr:`ObjectModel.repairs`), because the centre of mass and the outward contact normals
need a closed, outward-oriented surface. An open surface (a scan) is closed by
:mod:`probe_planner.core.mesh_repair`, or kept open with its centre of mass bounded by its
convex hull; :attr:`ObjectModel.repairs` says which.

Bodies: the file's triangles are split into pieces that share no vertex. A closed piece
lying inside another is a cavity of it (a hollow part is one body); every other piece is
a body of its own. Bodies are numbered 1, 2, ... by decreasing convex-hull volume.
"""

from __future__ import annotations

import hashlib
import io
import math
import pathlib
import re
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from probe_common.validators import is_integer
from probe_planner.core.errors import InvalidRequestError, MeshError
from probe_planner.core.intake import EXTENT_RANGE, MESH_EXTENSIONS, UNITS
from probe_planner.core.mesh_repair import close_surface, count_open_edges

#: Default cap on the mesh file size [bytes].
DEFAULT_MAX_BYTES = 50_000_000

#: Default cap on the number of triangles.
DEFAULT_MAX_FACES = 500_000

#: Largest accepted |coordinate| after scaling [µm] (1 km): beyond it float products overflow.
MAX_COORDINATE = 1e9

# Relative thresholds below which a mesh counts as degenerate (flat or collapsed):
# volume / extent³ and area / extent².
_REL_MIN_VOLUME = 1e-9
_REL_MIN_AREA = 1e-9

# Nesting (cavities) is looked for among at most this many closed pieces: beyond it (a
# noisy scan of thousands of specks) every piece counts as a body.
_MAX_NESTING_PIECES = 64

# Longest text of a parser's exception echoed in a message [characters].
_MAX_CAUSE = 200


#: How messages name the units of :data:`UNITS`.
UNIT_WORDS = {
    "nm": "nanometres",
    "um": "micrometres",
    "mm": "millimetres",
    "cm": "centimetres",
    "m": "metres",
    "in": "inches",
}


def units_name(scale: float) -> str:
    """The unit of :data:`UNITS` whose factor is ``scale``, else ``"×<scale> µm"``."""
    for name, factor in UNITS.items():
        if factor == scale:
            return name
    return f"×{scale:g} µm"


def _units_words(scale: float) -> str:
    name = units_name(scale)
    return UNIT_WORDS.get(name, f"units of {name}")


def _length(value: float) -> str:
    """A length for a message: 4 significant digits, no exponent below 1e7."""
    return f"{value:.0f}" if 1e4 <= abs(value) < 1e7 else f"{value:.4g}"


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """A rigid object: a closed triangle mesh in its own frame O.

    Attributes
    ----------
    name : str
        Object name (bundled name, or the file stem).
    mesh : trimesh.Trimesh
        Watertight mesh with outward normals, vertices in the object frame O [µm]
        (O = centre of mass, axes parallel to the file's). Vertex and face arrays are
        read-only: callers that transform the mesh must ``copy()`` it first.
    center_mesh : ndarray, shape (3,)
        Position of O in the original mesh coordinates [µm] (after ``scale``); a vertex
        ``v_object`` of :attr:`mesh` sits at ``v_object + center_mesh`` in the file.
    source : str
        Absolute path of the mesh file (stays on this host: plans carry :attr:`resource`).
    digest : str
        SHA-256 hex digest of the mesh file bytes (and of ``scale`` when it is not 1);
        the key of graph caches.
    scale : float
        Factor applied to the file's coordinates to get µm.
    repairs : tuple of str
        Repairs the loader applied (e.g. ``"fixed inverted normals"``); empty if none.
    resource : str
        The mesh file's portable name: its path relative to the objects directory it was
        found in (``"cam.ply"`` for a bundled object, ``"parts/gear.stl"`` in an
        ``objects_dir``); the bare file name when loaded from an arbitrary path. Never a
        host path: this is what plans carry.
    file_sha256 : str
        SHA-256 hex digest of the mesh file bytes alone (what a receiver checks its copy
        against; equal to :attr:`digest` when ``scale`` is 1).
    body : int or None
        Which body of a multi-body file this is (1 = largest), None for a single-body file.
    n_bodies : int
        Number of separate bodies in the file.
    closed : bool
        The surface is closed (watertight), as read or after filling its holes. False for
        an open surface the loader could not close (docs/objects-and-contacts.md, "Open
        meshes"): O is then the centroid of its convex hull, which bounds the true centre
        of mass, and :attr:`volume` is the hull's volume (an upper bound).
    synthetic_faces : ndarray of bool, shape (n_f,)
        Faces added by hole filling: not real surface, so no contact lies on them.
    """

    name: str
    mesh: trimesh.Trimesh
    center_mesh: np.ndarray
    source: str
    digest: str
    scale: float = 1.0
    repairs: tuple[str, ...] = field(default=())
    resource: str = ""
    file_sha256: str = ""
    body: int | None = None
    n_bodies: int = 1
    closed: bool = True
    synthetic_faces: np.ndarray | None = None

    def __post_init__(self) -> None:
        center = np.array(self.center_mesh, dtype=np.float64).reshape(3)
        center.flags.writeable = False
        object.__setattr__(self, "center_mesh", center)
        n_f = len(self.mesh.faces)
        synthetic = (
            np.zeros(n_f, dtype=bool)
            if self.synthetic_faces is None
            else np.array(self.synthetic_faces, dtype=bool).reshape(n_f)
        )
        synthetic.flags.writeable = False
        object.__setattr__(self, "synthetic_faces", synthetic)

    @property
    def vertices(self) -> np.ndarray:
        """Vertices in the object frame O, shape (n_v, 3) [µm] (read-only view)."""
        return self.mesh.vertices

    @property
    def faces(self) -> np.ndarray:
        """Triangles as vertex indices, shape (n_f, 3) (read-only view)."""
        return self.mesh.faces

    @cached_property
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds in O, shape (2, 3) [µm]: row 0 minimum, row 1 maximum."""
        bounds = np.array(self.mesh.bounds, dtype=np.float64)
        bounds.flags.writeable = False
        return bounds

    @property
    def extent(self) -> np.ndarray:
        """Side lengths of the axis-aligned bounding box, shape (3,) [µm]."""
        return self.bounds[1] - self.bounds[0]

    @property
    def size(self) -> float:
        """Largest side of the axis-aligned bounding box [µm]."""
        return float(np.max(self.extent))

    @cached_property
    def radius(self) -> float:
        """Largest distance of a vertex from O [µm] (bounding-sphere radius about O)."""
        return float(np.max(np.linalg.norm(self.mesh.vertices, axis=1)))

    @property
    def volume(self) -> float:
        """Enclosed volume [µm³]; for an open surface the convex hull's (an upper bound)."""
        return float(self.mesh.volume if self.closed else self.mesh.convex_hull.volume)

    @property
    def area(self) -> float:
        """Surface area [µm²]."""
        return float(self.mesh.area)

    def __repr__(self) -> str:
        ext = ", ".join(f"{e:.1f}" for e in self.extent)
        return (
            f"ObjectModel(name={self.name!r}, faces={len(self.mesh.faces)}, "
            f"extent=[{ext}] µm, digest={self.digest[:12]}…)"
        )


def _one_line(exc: BaseException) -> str:
    """``Type: text`` of an exception on one line, clipped (parsers write long texts)."""
    text = " ".join(str(exc).split())
    if len(text) > _MAX_CAUSE:
        text = text[:_MAX_CAUSE] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _as_trimesh(loaded: object, path: pathlib.Path) -> trimesh.Trimesh:
    """Turn what ``trimesh.load`` returned into one Trimesh (scenes are concatenated)."""
    if isinstance(loaded, trimesh.Scene):
        # Scenes place their geometry with node transforms; dump() applies them.
        meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces) > 0]
        if not meshes:
            kinds = sorted({type(g).__name__ for g in loaded.geometry.values()})
            held = f" (only {', '.join(kinds)})" if kinds else ""
            raise MeshError(f"mesh file {path} holds no triangle geometry{held}")
        return trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
    if isinstance(loaded, trimesh.Trimesh):
        return loaded
    what = type(loaded).__name__
    if isinstance(loaded, trimesh.PointCloud):
        what = f"point cloud of {len(loaded.vertices)} points, no faces"
    raise MeshError(f"mesh file {path} is not a triangle mesh (trimesh read a {what})")


def _normalise_obj(data: bytes) -> bytes:
    """OBJ text with lines unindented and tabs as spaces.

    trimesh finds faces by ``"\nf "``: faces indented under a group (``g part`` then
    ``  f 1 2 3``) or written ``f\t1 2 3`` would be dropped, and the file read as a
    point cloud. Neither whitespace carries meaning in OBJ.
    """
    return re.sub(rb"(?m)^[ \t]+", b"", data).replace(b"\t", b" ")


def _hull_volume(mesh: trimesh.Trimesh) -> float:
    """Volume of the convex hull [µm³]; 0 for a flat or collapsed vertex set."""
    try:
        return float(mesh.convex_hull.volume)
    except Exception:  # qhull refuses coplanar input
        return 0.0


def _strip_ply_textures(data: bytes) -> bytes:
    """PLY bytes without ``comment TextureFile`` lines in the header.

    trimesh tries to open a PLY's texture file and, with no resolver (we load from bytes
    so a file cannot pull in others), logs a traceback on stderr before our own message.
    A texture carries no geometry.
    """
    end = data.find(b"end_header")
    if end < 0:
        return data
    header = re.sub(rb"(?im)^comment[ \t]+TextureFile[^\n]*\n", b"", data[:end])
    return header + data[end:]


def _read_checked(path: pathlib.Path, max_bytes: int) -> bytes:
    """Read a mesh file after checking it exists, has a known extension and a sane size."""
    if not path.exists():
        raise MeshError(f"mesh file not found: {path}")
    if not path.is_file():
        raise MeshError(f"mesh path is not a regular file: {path}")
    ext = path.suffix.lower()
    if ext not in MESH_EXTENSIONS:
        raise MeshError(
            f"unsupported mesh file extension {path.suffix!r} for {path}; "
            f"expected one of {', '.join(MESH_EXTENSIONS)}"
        )
    size = path.stat().st_size
    if size > max_bytes:
        raise MeshError(f"mesh file {path} is too big: {size} bytes > max_bytes={max_bytes}")
    if size == 0:
        raise MeshError(f"mesh file {path} is empty (0 bytes)")
    return path.read_bytes()


def _validate_limits(
    max_bytes: int,
    max_faces: int,
    scale: float,
    body: int | None,
    extent_range: tuple[float, float] | None,
) -> None:
    if not (is_integer(max_bytes) and max_bytes > 0):
        raise MeshError(f"max_bytes must be a positive integer, got {max_bytes!r}")
    if not (is_integer(max_faces) and max_faces > 0):
        raise MeshError(f"max_faces must be a positive integer, got {max_faces!r}")
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise MeshError(f"scale must be a finite number > 0, got {scale!r}")
    if body is not None and (not is_integer(body) or body < 1):
        raise InvalidRequestError(f"body must be an integer >= 1 (1 = the largest), got {body!r}")
    if extent_range is not None:
        lo, hi = extent_range
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise InvalidRequestError(
                f"extent range must be finite with 0 <= min < max [µm], got {extent_range!r}"
            )


def _pieces(mesh: trimesh.Trimesh) -> tuple[int, np.ndarray]:
    """Pieces of a mesh that share no vertex: their number and each face's piece label."""
    faces = np.asarray(mesh.faces)
    n_v = len(mesh.vertices)
    a = np.concatenate([faces[:, 0], faces[:, 1]])
    b = np.concatenate([faces[:, 1], faces[:, 2]])
    graph = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n_v, n_v))
    _, vertex_label = connected_components(graph, directed=False)
    # Unreferenced vertices make pieces of their own; relabel over the faces' pieces only.
    used, face_label = np.unique(vertex_label[faces[:, 0]], return_inverse=True)
    return len(used), face_label.reshape(-1)


def _signed_volumes(mesh: trimesh.Trimesh, label: np.ndarray, n: int) -> np.ndarray:
    """Signed enclosed volume of every piece, shape (n,) [µm³] (> 0: outward normals)."""
    tri = np.asarray(mesh.triangles)
    six_v = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    return np.bincount(label, weights=six_v, minlength=n) / 6.0


def _bodies(mesh: trimesh.Trimesh, label: np.ndarray, n: int) -> tuple[list[list[int]], dict]:
    """Group pieces into bodies: a closed piece inside another closed piece is a cavity.

    Returns
    -------
    bodies : list of list of int
        Piece labels of each body, its outer piece first; sorted by decreasing hull volume.
    depth : dict of int to int
        How many closed pieces enclose each piece (even: outer shell, odd: cavity).
    """
    vertices = np.asarray(mesh.vertices)
    faces = np.asarray(mesh.faces)
    parts = [trimesh.Trimesh(vertices, faces[label == k], process=False) for k in range(n)]
    for part in parts:
        part.remove_unreferenced_vertices()
    closed = [k for k in range(n) if parts[k].is_watertight]
    inside: dict[int, list[int]] = {k: [] for k in range(n)}  # piece -> pieces enclosing it
    if 1 < len(closed) <= _MAX_NESTING_PIECES:
        lo = np.array([parts[k].bounds[0] for k in range(n)])
        hi = np.array([parts[k].bounds[1] for k in range(n)])
        for a in closed:
            for b in closed:
                if a == b or not (np.all(lo[a] <= lo[b]) and np.all(hi[b] <= hi[a])):
                    continue
                if bool(parts[a].contains(parts[b].vertices[:1])[0]):
                    inside[b].append(a)
    depth = {k: len(inside[k]) for k in range(n)}
    owner = {}
    for k in range(n):
        if depth[k] % 2 == 1:
            # A cavity belongs to the innermost shell enclosing it.
            owner[k] = next(a for a in inside[k] if depth[a] == depth[k] - 1)
    outers = [k for k in range(n) if depth[k] % 2 == 0]
    bodies = [[k] + [c for c in range(n) if owner.get(c) == k] for k in outers]

    def hull_volume(k: int) -> float:
        try:
            return float(parts[k].convex_hull.volume)
        except Exception:  # a flat or collapsed piece has no hull volume
            return 0.0

    volume = {k: hull_volume(k) for k in outers}
    bodies.sort(key=lambda body: (-volume[body[0]], body[0]))
    return bodies, depth


def _select_body(
    mesh: trimesh.Trimesh, path: pathlib.Path, body: int | None
) -> tuple[trimesh.Trimesh, np.ndarray, int]:
    """The faces of the chosen body, which of them bound a cavity, and the body count.

    Returns
    -------
    mesh : trimesh.Trimesh
        The chosen body's faces (the input mesh itself for a single-piece file).
    cavity : ndarray of bool, shape (n_f,)
        Per face of ``mesh``: it belongs to a cavity (its normals must point inward).
    n_bodies : int

    Raises
    ------
    MeshError
        Several bodies and no ``body`` chosen (the message gives the count and sizes), or
        ``body`` beyond the count.
    """
    n, label = _pieces(mesh)
    if n == 1:
        bodies, depth = [[0]], {0: 0}
    else:
        bodies, depth = _bodies(mesh, label, n)
    n_bodies = len(bodies)
    if body is None and n_bodies > 1:
        vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        sizes = []
        for k, members in enumerate(bodies[:5]):
            ext = np.ptp(vertices[np.unique(faces[label == members[0]])], axis=0)
            sizes.append(f"{k + 1}: {' × '.join(f'{e:.3g}' for e in ext)} µm")
        more = f"; ... ({n_bodies - 5} more)" if n_bodies > 5 else ""
        raise MeshError(
            f"mesh file {path} holds {n_bodies} separate bodies ({'; '.join(sizes)}{more}); "
            "the cell handles one part: choose one with body K (probe-plan --body K, /plan "
            "body: K; 1 = the largest), or merge them into one closed mesh"
        )
    if body is not None and body > n_bodies:
        raise MeshError(
            f"mesh file {path} holds {n_bodies} bod{'y' if n_bodies == 1 else 'ies'}, "
            f"so there is no body {body}"
        )
    chosen = bodies[(body or 1) - 1]
    piece_is_cavity = np.array([depth[k] % 2 == 1 for k in range(n)])
    if n == 1:
        return mesh, np.zeros(len(mesh.faces), dtype=bool), n_bodies
    keep = np.isin(label, chosen)
    sub = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)[keep], process=False)
    sub.remove_unreferenced_vertices()
    return sub, piece_is_cavity[label[keep]], n_bodies


def _orient_outward(mesh: trimesh.Trimesh, cavity: np.ndarray) -> bool:
    """Flip pieces whose normals point the wrong way: outer shells outward (volume > 0),
    cavities inward (volume < 0). True if a piece was flipped.

    Parameters
    ----------
    cavity : ndarray of bool, shape (n_f',)
        Per face: part of a cavity. Faces beyond its length (added by hole filling)
        count as outer.
    """
    n, label = _pieces(mesh)
    is_cavity = np.zeros(len(mesh.faces), dtype=bool)
    m = min(len(cavity), len(is_cavity))
    is_cavity[:m] = cavity[:m]
    # A piece is a cavity when most of its faces were (hole filling adds outer faces).
    votes = np.bincount(label, weights=np.where(is_cavity, 1.0, -1.0), minlength=n)
    want = np.where(votes > 0, -1.0, 1.0)
    volume = _signed_volumes(mesh, label, n)
    flip = np.sign(volume) * want < 0
    if not flip.any():
        return False
    faces = np.array(mesh.faces)
    rows = flip[label]
    faces[rows] = faces[rows][:, ::-1]
    mesh.faces = faces
    return True


def _size_problem(
    path: pathlib.Path, extent_um: np.ndarray, scale: float, extent_range: tuple[float, float]
) -> str:
    """The refusal of a part whose largest side is outside ``extent_range`` [µm], or ""."""
    lo, hi = extent_range
    size = float(np.max(extent_um))
    if lo <= size <= hi:
        return ""
    sides = " × ".join(_length(e) for e in extent_um)
    file_size = size / scale
    fits = [
        name
        for name in ("mm", "in", "cm", "m", "um", "nm")
        if UNITS[name] != scale and lo <= file_size * UNITS[name] <= hi
    ]
    if fits:
        u = fits[0]
        hint = (
            f"if the file is drawn in {UNIT_WORDS[u]}, give its units (probe-plan --units "
            f"{u}; /plan units: '{u}'): it is then {_length(file_size * UNITS[u])} µm long"
        )
    else:
        hint = "rescale the file"
    return (
        f"mesh file {path} is {sides} µm as read in {_units_words(scale)}, "
        f"{'smaller' if size < lo else 'larger'} than the parts of this cell "
        f"({lo:g} µm to {hi / 1000:g} mm): {hint}; to plan it at this size anyway, lift "
        "the check (probe-plan --no-size-check; node parameters min_extent_um and "
        "max_extent_um)"
    )


def load_object(
    path: str | pathlib.Path,
    name: str | None = None,
    *,
    max_bytes: int = DEFAULT_MAX_BYTES,
    max_faces: int = DEFAULT_MAX_FACES,
    scale: float = 1.0,
    resource: str | None = None,
    body: int | None = None,
    extent_range: tuple[float, float] | None = EXTENT_RANGE,
) -> ObjectModel:
    """Load, validate and repair a mesh file into an :class:`ObjectModel`.

    Parameters
    ----------
    path : str or pathlib.Path
        STL, OBJ or PLY file, coordinates in µm (times ``scale``).
    name : str, optional
        Object name; defaults to the file stem.
    max_bytes : int
        Largest accepted file size [bytes].
    max_faces : int
        Largest accepted number of triangles.
    scale : float
        Factor from file units to µm (1 for files in µm, 1000 for files in mm; see
        :func:`scale_from_units`).
    body : int, optional
        Which body of a file holding several separate bodies to load (1 = largest hull
        volume); without it such a file is refused with its body count.
    extent_range : (float, float) or None
        Plausible range of the part's largest side [µm] (:data:`EXTENT_RANGE`); None
        accepts any size.
    resource : str, optional
        Portable name of the file (relative to its objects directory); default the file
        name.

    Returns
    -------
    ObjectModel
        Watertight, outward-oriented mesh in the object frame O (centre of mass).

    Raises
    ------
    MeshError
        If the file is missing, too big, of an unsupported type, not a triangle mesh,
        empty, has too many faces or non-finite vertices, holds several bodies (and
        ``body`` does not choose one), is degenerate (zero area or volume), is open and
        one round of hole filling does not close it, or its size is implausible.
        Every message is one line.
    InvalidRequestError
        A bad ``body`` or ``extent_range``.
    """
    _validate_limits(max_bytes, max_faces, scale, body, extent_range)
    path = pathlib.Path(path).expanduser().absolute()
    data = _read_checked(path, max_bytes)
    ext = path.suffix.lower()
    text = (
        _normalise_obj(data)
        if ext == ".obj"
        else _strip_ply_textures(data)
        if ext == ".ply"
        else data
    )

    # Garbage decodes to NaN, inf and overflowing floats: they are refused below with a
    # message, so numpy's floating-point warnings would only add noise (errstate is
    # thread-local, unlike the warnings filters).
    with np.errstate(all="ignore"):
        try:
            # From bytes, without a resolver: an OBJ cannot pull in other files (materials).
            loaded = trimesh.load(io.BytesIO(text), file_type=ext[1:], process=False)
        except MeshError:
            raise
        except Exception as exc:  # trimesh raises many types for malformed files
            raise MeshError(f"cannot parse mesh file {path}: {_one_line(exc)}") from exc
        try:
            return _object_from_trimesh(
                loaded, path, data, name, max_faces, float(scale), body, extent_range, resource
            )
        except (MeshError, InvalidRequestError):
            raise
        except Exception as exc:  # trimesh repairs on arbitrary input: a refusal, not a crash
            raise MeshError(f"cannot process mesh file {path}: {_one_line(exc)}") from exc


def _object_from_trimesh(
    loaded: object,
    path: pathlib.Path,
    data: bytes,
    name: str | None,
    max_faces: int,
    scale: float,
    body: int | None,
    extent_range: tuple[float, float] | None,
    resource: str | None,
) -> ObjectModel:
    """The checks and repairs of :func:`load_object` after parsing."""
    raw = _as_trimesh(loaded, path)
    n_faces = len(raw.faces)
    if n_faces == 0 or len(raw.vertices) == 0:
        raise MeshError(f"mesh file {path} is empty (no triangles)")
    if n_faces > max_faces:
        raise MeshError(f"mesh file {path} has too many faces: {n_faces} > max_faces={max_faces}")
    vertices = np.asarray(raw.vertices, dtype=np.float64)
    if not np.all(np.isfinite(vertices)):
        bad = int(np.count_nonzero(~np.all(np.isfinite(vertices), axis=1)))
        raise MeshError(
            f"mesh file {path} has NaN or infinite coordinates in {bad} of {len(vertices)} vertices"
        )
    faces = np.asarray(raw.faces)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(f"mesh file {path} has faces that index missing vertices")
    vertices = vertices * scale
    largest = float(np.max(np.abs(vertices[np.unique(faces)])))
    if largest > MAX_COORDINATE:
        raise MeshError(
            f"mesh file {path} has coordinates up to {largest:.3g} µm (as read in "
            f"{_units_words(scale)}), beyond {MAX_COORDINATE:g} µm: not a part of this cell"
        )

    mesh = trimesh.Trimesh(vertices, faces, process=True)
    # Zero-area triangles have no normal; they would break the winding and facet logic.
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise MeshError(f"mesh file {path} is degenerate: every triangle has zero area")

    mesh, cavity, n_bodies = _select_body(mesh, path, body)

    extent = float(np.max(mesh.extents))
    if not extent > 0:
        raise MeshError(f"mesh file {path} is degenerate: all vertices coincide")
    if mesh.area <= _REL_MIN_AREA * extent**2:
        raise MeshError(f"mesh file {path} is degenerate: zero surface area")
    if extent_range is not None:
        problem = _size_problem(path, np.asarray(mesh.extents, dtype=float), scale, extent_range)
        if problem:
            raise MeshError(problem)

    repairs: list[str] = []
    if n_bodies > 1:
        repairs.append(f"kept body {body} of {n_bodies}")
    closed = True
    synthetic = np.zeros(len(mesh.faces), dtype=bool)
    if not mesh.is_watertight:
        # A scanned part is rarely closed: close it, or bound its centre of mass
        # (core.mesh_repair); a part without volume is refused below.
        if not _hull_volume(mesh) > _REL_MIN_VOLUME * extent**3:
            raise MeshError(
                f"mesh file {path} is not watertight ({count_open_edges(mesh)} open or "
                "non-manifold edges) and is degenerate: its convex hull has no volume"
            )
        n_kept = len(mesh.faces)
        surface = close_surface(mesh)
        mesh, synthetic, closed = surface.mesh, surface.synthetic, surface.closed
        repairs.extend(surface.notes)
        if len(cavity) > n_kept or len(mesh.faces) < n_kept:
            cavity = np.zeros(0, dtype=bool)  # faces were dropped: every piece is outer
    if closed and not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        repairs.append("fixed inconsistent winding")
    if closed and _orient_outward(mesh, cavity):
        repairs.append("fixed inverted normals")

    volume = float(mesh.volume if closed else mesh.convex_hull.volume)
    if not volume > _REL_MIN_VOLUME * extent**3:
        raise MeshError(
            f"mesh file {path} is degenerate: enclosed volume {volume:.3g} µm³ is zero "
            f"for a bounding box of {extent:.3g} µm"
        )

    center = np.array(mesh.center_mass if closed else surface.center, dtype=np.float64)
    if not np.all(np.isfinite(center)):
        raise MeshError(f"mesh file {path}: centre of mass is not finite")
    obj_mesh = trimesh.Trimesh(
        np.asarray(mesh.vertices) - center, np.asarray(mesh.faces), process=False
    )
    obj_mesh.vertices.flags.writeable = False
    obj_mesh.faces.flags.writeable = False

    digest = hashlib.sha256(data)
    file_sha256 = digest.hexdigest()
    if scale != 1.0:
        # A rescaled object is a different object: give it a different cache key.
        digest.update(f"\0scale={float(scale)!r}".encode())
    if n_bodies > 1:
        # So is another body of the same file.
        digest.update(f"\0body={body}".encode())
    return ObjectModel(
        name=name if name is not None else path.stem,
        mesh=obj_mesh,
        center_mesh=center,
        source=str(path),
        digest=digest.hexdigest(),
        scale=float(scale),
        repairs=tuple(repairs),
        resource=resource if resource is not None else path.name,
        file_sha256=file_sha256,
        body=body if n_bodies > 1 else None,
        n_bodies=n_bodies,
        closed=closed,
        synthetic_faces=synthetic,
    )
