"""Octasampling / icosampling of the orientation space SO(3) (paper §4.2–4.3, eqs. 14–15).

Generation n = 1..N uses as rotation axes the vertices of the octahedron (icosahedron)
subdivided n − 1 times, and the configuration ``R_{i,n} = rot(u_i, n·θ_samp)``; the home
orientation ``R_0 = I`` is sample 0. Adjacency (our reading of eq. 15 and Fig. 9, see
``docs/sampling.md``):

- ``R_0`` with every generation-1 configuration;
- within generation n: configurations whose axes are joined by an edge of generation n's
  mesh (the polyhedron subdivided n − 1 times);
- between generations n and n + 1: configurations whose axes are equal, or joined by an
  edge of generation (n + 1)'s mesh (the coarser vertices are a subset of the finer ones).

At the paper's setting (N = 4, θ_samp = π/6) this gives 1620 (octa) and 4038 (ico) undirected
edges, i.e. the paper's 3240 and 8076 elementary rotations, and 129 / 321 rotation-axis lines.

Beyond the paper: the subdivision level may stop growing at ``max_level`` (later generations
reuse that mesh, and the rule above still reads "equal or joined by an edge of generation
(n + 1)'s mesh"), and the shells may reach N·θ_samp = π, the half-turns, where antipodal axes
give the same orientation and are merged: the samples then cover all of SO(3). Our default
(``PlannerParams``: N = 8, θ_samp = π/8, ``max_level`` 3: 1252 octa orientations, shells
every 22.5° up to the half-turns) covers all of SO(3) and samples the 45° turns about the
principal axes; the paper's sampling is N = 4, θ_samp = π/6 (docs/sampling.md, docs/reach.md).

Quaternions are ``[x, y, z, w]`` (SciPy order); rotation matrices map object-frame vectors to
the world frame; every rotation axis here is a world-frame unit vector; angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial.transform import Rotation

from probe_common.validators import is_integer
from probe_planner.core.errors import ConfigError

__all__ = [
    "SAMPLING_KINDS",
    "OrientationSet",
    "expected_edge_count",
    "generation_levels",
    "geodesic_sphere",
    "orientation_graph_connected",
    "sample_orientations",
]

SAMPLING_KINDS = ("octa", "ico")

#: Largest subdivision level accepted by :func:`geodesic_sphere` (octa: 4·4^10 + 2 ≈ 4.2 M
#: vertices); beyond this the arrays no longer fit comfortably in memory.
MAX_SPHERE_LEVEL = 10
#: Largest number of generations accepted by :func:`sample_orientations` (as ``PlannerParams``).
MAX_GENERATIONS = 8
#: |N·θ_samp − π| below which the outer shell is the shell of half-turns [rad] (θ_samp is
#: usually given as π/6 to 17 digits, so N·θ_samp misses π by rounding only).
HALF_TURN_TOL = 1e-9


# --------------------------------------------------------------------------- geodesic spheres


def _base_polyhedron(kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Unit vertices (V, 3) and outward-oriented faces (F, 3) of the octa- or icosahedron."""
    if kind == "octa":
        vertices = np.array(
            [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
        )
    else:
        g = (1.0 + math.sqrt(5.0)) / 2.0
        vertices = np.array(
            [
                [-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0],
                [0, -1, g], [0, 1, g], [0, -1, -g], [0, 1, -g],
                [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1],
            ],
            dtype=float,
        )  # fmt: skip
        vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
    # Faces are the triangles of the edge graph (true for both solids): deriving them avoids a
    # hand-typed face table, and orienting them by the sign of det makes them all outward.
    n = len(vertices)
    d2 = np.sum((vertices[:, None, :] - vertices[None, :, :]) ** 2, axis=-1)
    edge_d2 = d2[d2 > 1e-9].min()
    adjacent = np.abs(d2 - edge_d2) < 1e-9
    i, j, k = np.array(
        [(a, b, c) for a in range(n) for b in range(a + 1, n) for c in range(b + 1, n)]
    ).T  # at most C(12, 3) = 220 triples
    tri = adjacent[i, j] & adjacent[j, k] & adjacent[i, k]
    faces = np.stack([i[tri], j[tri], k[tri]], axis=1)
    det = np.einsum(
        "ij,ij->i", vertices[faces[:, 0]], np.cross(vertices[faces[:, 1]], vertices[faces[:, 2]])
    )
    faces[det < 0] = faces[det < 0][:, [0, 2, 1]]
    return vertices, faces


def _unique_edges(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Sorted unique undirected edges (E, 2), i < j, of faces (F, 3), and each face side's index.

    Returns
    -------
    edges : ndarray, shape (E, 2), int64
        Lexicographically sorted, ``edges[:, 0] < edges[:, 1]``.
    side_edge : ndarray, shape (F, 3), int64
        Index into ``edges`` of the face sides (0→1, 1→2, 2→0).
    """
    sides = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1)
    sides = np.sort(sides.reshape(-1, 2), axis=1)
    # One int64 key per edge: 1-D unique is much faster than unique(axis=0).
    keys = sides[:, 0].astype(np.int64) * n_vertices + sides[:, 1]
    uniq, inverse = np.unique(keys, return_inverse=True)
    edges = np.stack([uniq // n_vertices, uniq % n_vertices], axis=1)
    return edges, inverse.reshape(-1, 3)


def _subdivide(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every edge at its midpoint (projected to the unit sphere), each face into four.

    The old vertices keep their indices; the midpoints follow in sorted-edge order, so the
    coarse vertex set is a prefix of the fine one.
    """
    n = len(vertices)
    edges, side_edge = _unique_edges(faces, n)
    mid = vertices[edges[:, 0]] + vertices[edges[:, 1]]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    new_vertices = np.concatenate([vertices, mid], axis=0)
    m01, m12, m20 = (n + side_edge).T
    a, b, c = faces.T
    # Each child keeps its parent's (outward) winding.
    new_faces = np.concatenate(
        [
            np.stack([a, m01, m20], axis=1),
            np.stack([m01, b, m12], axis=1),
            np.stack([m20, m12, c], axis=1),
            np.stack([m01, m12, m20], axis=1),
        ],
        axis=0,
    )
    return new_vertices, new_faces


def _check_kind(kind: object) -> str:
    if kind not in SAMPLING_KINDS:
        raise ConfigError(f"sampling kind must be one of {SAMPLING_KINDS}, got {kind!r}")
    return str(kind)


def _check_int(name: str, value: object, low: int, high: int) -> int:
    if not is_integer(value) or not (low <= value <= high):
        raise ConfigError(f"{name} must be an integer in {low}..{high}, got {value!r}")
    return int(value)


def _sphere_chain(kind: str, max_level: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Meshes (vertices, edges, faces) of levels 0..max_level, each refining the previous."""
    vertices, faces = _base_polyhedron(kind)
    chain = []
    for level in range(max_level + 1):
        if level > 0:
            vertices, faces = _subdivide(vertices, faces)
        edges, _ = _unique_edges(faces, len(vertices))
        chain.append((vertices, edges, faces))
    return chain


def geodesic_sphere(kind: str, level: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geodesic sphere: the octahedron or icosahedron subdivided ``level`` times.

    Every subdivision splits each edge at its midpoint, projects the midpoint to the unit
    sphere and splits each triangle into four. The vertex order is exact and deterministic:
    the vertices of level L − 1 are the first ones of level L (same indices), followed by
    the midpoints in lexicographic order of their parent edge (i, j), i < j.

    Parameters
    ----------
    kind : {"octa", "ico"}
        Starting polyhedron.
    level : int
        Number of subdivisions, 0..10.

    Returns
    -------
    vertices : ndarray, shape (V, 3)
        Unit vectors; V = 4·4^L + 2 (octa) or 10·4^L + 2 (ico).
    edges : ndarray, shape (E, 2), int64
        Undirected edges, ``i < j``, lexicographically sorted; E = 3(V − 2).
    faces : ndarray, shape (F, 3), int64
        Triangles wound counter-clockwise seen from outside; F = 2(V − 2).

    Raises
    ------
    ConfigError
        Unknown ``kind`` or ``level`` outside 0..10.
    """
    kind = _check_kind(kind)
    level = _check_int("level", level, 0, MAX_SPHERE_LEVEL)
    return _sphere_chain(kind, level)[-1]


# --------------------------------------------------------------------------- orientation set


@dataclass(frozen=True, eq=False)
class OrientationSet:
    """Sampled orientations and their adjacency (the orientation layer of the graph).

    Sample 0 is the home orientation ``R_0 = I``; then generation 1, 2, ..., N in the vertex
    order of :func:`geodesic_sphere` at levels 0, 1, ..., N − 1.

    Attributes
    ----------
    kind : str
        ``"octa"`` or ``"ico"``.
    generations : int
        Number of generations N.
    theta_samp : float
        Rotation-angle step between generations θ_samp [rad].
    rotations : scipy.spatial.transform.Rotation, shape (M,)
        The orientations (object→world); index 0 is home.
    quaternions : ndarray, shape (M, 4)
        Same, ``[x, y, z, w]``, with w ≥ 0.
    matrices : ndarray, shape (M, 3, 3)
        Same, object→world.
    generation : ndarray, shape (M,), int64
        Generation n of each sample (0 for home).
    axis : ndarray, shape (M, 3)
        Generating axis ``u_i`` (world frame, unit; zero for home): sample = rot(u_i, n·θ_samp).
    axis_index : ndarray, shape (M,), int64
        Index of the generating axis among the vertices of the finest mesh
        ``geodesic_sphere(kind, N - 1)`` (−1 for home).
    edges : ndarray, shape (P, 2), int64
        Undirected adjacency, ``i < j``, lexicographically sorted.
    edge_axis_world : ndarray, shape (P, 3)
        Unit world-frame axis of the single rotation joining each edge's ends.
    edge_angle : ndarray, shape (P,)
        Its angle [rad], in (0, π]: ``R_j = rot(edge_axis_world, edge_angle) · R_i``.
    max_level : int or None
        Finest subdivision level of the axis meshes (None: the paper's level n − 1).
    """

    kind: str
    generations: int
    theta_samp: float
    rotations: Rotation
    quaternions: np.ndarray
    matrices: np.ndarray
    generation: np.ndarray
    axis: np.ndarray
    axis_index: np.ndarray
    edges: np.ndarray
    edge_axis_world: np.ndarray
    edge_angle: np.ndarray
    max_level: int | None = None

    @property
    def n_orientations(self) -> int:
        """Number of sampled orientations M (home included)."""
        return len(self.quaternions)

    @property
    def n_elementary_rotations(self) -> int:
        """Directed elementary rotations 2P (each edge can be travelled both ways)."""
        return 2 * len(self.edges)

    @property
    def max_sampled_angle(self) -> float:
        """N·θ_samp [rad]: the samples fill the ball of rotations of angle ≤ this."""
        return self.generations * self.theta_samp

    @property
    def covers_so3(self) -> bool:
        """Whether the shells reach the half-turns (N·θ_samp = π): all of SO(3) is sampled."""
        return abs(self.max_sampled_angle - math.pi) <= HALF_TURN_TOL

    @cached_property
    def n_axis_lines(self) -> int:
        """Distinct lines (±u identified) among the generating axes."""
        axes = self.axis[self.generation > 0]
        # Symmetric rounding (rint(-x) == -rint(x)) makes u and -u quantise to exact negatives,
        # so a sign fixed by the first non-zero component identifies the line robustly.
        q = np.rint(axes * 1e8).astype(np.int64)
        first = np.argmax(q != 0, axis=1)
        sign = np.sign(q[np.arange(len(q)), first])
        return len(np.unique(q * sign[:, None], axis=0))

    def adjacency_lists(self) -> list[np.ndarray]:
        """Neighbour indices of every sample (list of M int arrays, sorted)."""
        both = np.concatenate([self.edges, self.edges[:, ::-1]], axis=0)
        both = both[np.lexsort((both[:, 1], both[:, 0]))]
        splits = np.searchsorted(both[:, 0], np.arange(1, self.n_orientations))
        return np.split(both[:, 1], splits)


def _readonly(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.flags.writeable = False


def generation_levels(generations: int, max_level: int | None) -> tuple[int, ...]:
    """Subdivision level of the axis mesh of each generation n = 1..N.

    The paper subdivides once per generation (level n − 1). With ``max_level`` the level
    stops growing there: the axes of later generations are those of the level-``max_level``
    mesh. Tangential spacing on shell n is about ``2 sin(nθ/2) · λ/2^level`` (λ = 90° octa,
    63.4° ico), so at θ = π/6 the paper's rule already gives ~20° at n = 4 (octa); another
    subdivision would only crowd the outer shells (~11° at n = 5, 5.6° at n = 6).
    """
    cap = generations if max_level is None else max_level
    return tuple(min(n - 1, cap) for n in range(1, generations + 1))


def sample_orientations(
    kind: str, generations: int, theta_samp: float, max_level: int | None = None
) -> OrientationSet:
    """Octasampling / icosampling of SO(3) with its adjacency (paper eqs. 14–15, Fig. 9).

    Parameters
    ----------
    kind : {"octa", "ico"}
        Starting polyhedron of the axis meshes.
    generations : int
        Number of generations N, 1..8.
    theta_samp : float
        Rotation-angle step θ_samp [rad], > 0, with N·θ_samp ≤ π. At N·θ_samp = π the
        outer shell is the set of half-turns, where rot(u, π) = rot(−u, π): each pair of
        antipodal axes gives one sample, and the samples then cover all of SO(3).
        Beyond π the shells would fold back over the inner ones.
    max_level : int or None
        Finest subdivision level of the axis meshes (:func:`generation_levels`); None is
        the paper's rule (level n − 1 for generation n, no cap).

    Returns
    -------
    OrientationSet
        M = 1 + Σ_n V_{level(n)} samples (half of the last term on a half-turn shell),
        with the adjacency described in the module docstring.

    Raises
    ------
    ConfigError
        Unknown kind, generations outside 1..8, θ_samp not finite and > 0, N·θ_samp > π,
        or max_level outside 0..10.
    """
    kind = _check_kind(kind)
    n_gen = _check_int("generations", generations, 1, MAX_GENERATIONS)
    try:
        theta = float(theta_samp)
    except (TypeError, ValueError):
        raise ConfigError(f"theta_samp must be a number [rad], got {theta_samp!r}") from None
    if not (math.isfinite(theta) and theta > 0):
        raise ConfigError(f"theta_samp must be finite and > 0 [rad], got {theta_samp!r}")
    if max_level is not None:
        max_level = _check_int("max_level", max_level, 0, MAX_SPHERE_LEVEL)
    reach = n_gen * theta
    half_turn_shell = abs(reach - math.pi) <= HALF_TURN_TOL
    if reach > math.pi and not half_turn_shell:
        raise ConfigError(
            f"generations·theta_samp must be ≤ π so shells do not fold back, got "
            f"{n_gen}·{theta!r} = {reach!r} rad"
        )

    levels = generation_levels(n_gen, max_level)
    chain = _sphere_chain(kind, max(levels))
    n_verts = np.array([len(chain[level][0]) for level in levels])
    # sample_of[n - 1][v]: sample index of axis v in generation n (home is sample 0).
    sample_of, start = [], 1
    for n, level in enumerate(levels, start=1):
        ids = start + np.arange(n_verts[n - 1])
        if half_turn_shell and n == n_gen:
            # Half-turns about u and −u are one orientation: keep the lower-indexed axis of
            # each antipodal pair (the meshes are centrally symmetric) and map both to it.
            anti = _antipodes(chain[level][0])
            keep = np.arange(len(anti)) < anti
            ids = np.empty(len(anti), dtype=np.int64)
            ids[keep] = start + np.arange(int(keep.sum()))
            ids[~keep] = ids[anti[~keep]]
        sample_of.append(ids)
        start = int(ids.max()) + 1
    m = start

    generation = np.zeros(m, dtype=np.int64)
    axis_index = np.full(m, -1, dtype=np.int64)
    for n, ids in enumerate(sample_of, start=1):
        # On a half-turn shell two axes share a sample: it keeps the first (kept) one.
        uniq, first = np.unique(ids, return_index=True)
        generation[uniq] = n
        axis_index[uniq] = first
    finest = chain[max(levels)][0]
    axis = np.zeros((m, 3))
    axis[1:] = finest[axis_index[1:]]
    rotvec = axis * (generation * theta)[:, None]
    rotations = Rotation.from_rotvec(rotvec)

    pieces = [np.stack([np.zeros(n_verts[0], dtype=np.int64), sample_of[0]], 1)]
    for n in range(1, n_gen + 1):
        here = sample_of[n - 1]
        pieces.append(here[chain[levels[n - 1]][1]])  # within generation n: its mesh's edges
        if n < n_gen:
            # To generation n + 1: the same axis, or an axis joined to it by an edge of
            # generation (n + 1)'s mesh (its vertices include generation n's).
            nxt = sample_of[n]
            coarse = n_verts[n - 1]
            same = np.arange(coarse)
            pieces.append(np.stack([here[same], nxt[same]], axis=1))
            fine_edges = chain[levels[n]][1]
            for a, b in ((0, 1), (1, 0)):
                sel = fine_edges[:, a] < coarse
                pieces.append(np.stack([here[fine_edges[sel, a]], nxt[fine_edges[sel, b]]], 1))
    edges = np.sort(np.concatenate(pieces, axis=0), axis=1)
    edges = np.unique(edges[edges[:, 0] != edges[:, 1]], axis=0)

    relative = rotations[edges[:, 1]] * rotations[edges[:, 0]].inv()
    edge_rotvec = relative.as_rotvec()
    edge_angle = np.linalg.norm(edge_rotvec, axis=1)
    edge_axis_world = edge_rotvec / edge_angle[:, None]

    quaternions = rotations.as_quat(canonical=True)
    matrices = rotations.as_matrix()
    _readonly(
        quaternions, matrices, generation, axis, axis_index, edges, edge_axis_world, edge_angle
    )
    return OrientationSet(
        kind=kind,
        generations=n_gen,
        theta_samp=theta,
        rotations=rotations,
        quaternions=quaternions,
        matrices=matrices,
        generation=generation,
        axis=axis,
        axis_index=axis_index,
        edges=edges,
        edge_axis_world=edge_axis_world,
        edge_angle=edge_angle,
        max_level=max_level,
    )


def _antipodes(vertices: np.ndarray) -> np.ndarray:
    """Index of the antipode of every vertex of a centrally symmetric unit mesh, shape (V,)."""
    # Nearest vertex to −v; exact symmetry up to rounding, checked.
    dots = vertices @ (-vertices).T
    anti = np.argmax(dots, axis=0)
    if not np.allclose(vertices[anti], -vertices, atol=1e-9):
        raise ConfigError("axis mesh is not centrally symmetric")  # never for octa/ico
    return anti


def expected_edge_count(kind: str, generations: int) -> int:
    """Closed-form number P of undirected edges of :func:`sample_orientations`.

    With V_L = a·4^L + 2 and E_L = 3a·4^L (a = 4 octa, 10 ico):
    P = V_0 + Σ_{L=0}^{N−1} E_L + Σ_{L=0}^{N−2} (V_L + 2E_L)
      = (a + 2) + a(4^N − 1) + 7a(4^{N−1} − 1)/3 + 2(N − 1),
    because a level-L mesh's edges split into 2E_L half-edges (each with exactly one coarse
    end) and 3F_L interior edges (no coarse end) at level L + 1.
    """
    kind = _check_kind(kind)
    n = _check_int("generations", generations, 1, MAX_GENERATIONS)
    a = 4 if kind == "octa" else 10
    return (a + 2) + a * (4**n - 1) + 7 * a * (4 ** (n - 1) - 1) // 3 + 2 * (n - 1)


def orientation_graph_connected(oset: OrientationSet) -> bool:
    """Whether the adjacency graph of ``oset`` is a single connected component."""
    m = oset.n_orientations
    e = oset.edges
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(m, m))
    n_comp, _ = connected_components(adj, directed=False)
    return n_comp == 1
