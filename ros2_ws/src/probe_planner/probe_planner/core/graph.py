"""The manipulation graph: (orientation, grasp) nodes, rotation edges and gait edges,
assembled into one CSR adjacency (docs/planning.md).

The pieces live beside it: the grasp catalogue (:mod:`~probe_planner.core.grasp_catalogue`),
which grasps are nodes at which orientation (:mod:`~probe_planner.core.eligibility`), which
rotations and gaits a grasp can make (:mod:`~probe_planner.core.transitions`), the cell and
its stability tables (:mod:`~probe_planner.core.cell_model`), and the disk cache
(:mod:`~probe_planner.core.graph_cache`). This module assembles them.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from probe_planner.core.cell_model import CellModel, Progress, no_progress
from probe_planner.core.eligibility import accessible_contacts, cones_free_static, eligible_grasps
from probe_planner.core.grasp_catalogue import GraspCatalogue, make_grasp_catalogue
from probe_planner.core.parallel import map_chunks
from probe_planner.core.sampling import OrientationSet, sample_orientations
from probe_planner.core.transitions import gait_pairs, rotation_feasible

#: Candidate (adjacency, grasp) pairs per chunk of the rotation-edge phase (bounds memory).
_CANDIDATE_CHUNK = 400_000


@dataclass(frozen=True)
class GraphStats:
    """Sizes and provenance of a graph."""

    sampling: str
    generations: int
    adhesion: bool
    contacts: int
    orientations: int
    elementary_rotations: int
    grasps: int
    nodes: int
    rotation_edges: int
    gait_edges: int
    build_time_s: float
    from_cache: bool

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ManipulationGraph:
    """The searchable graph.

    Attributes
    ----------
    cell : CellModel
    catalogue : GraspCatalogue
    orientations : OrientationSet
    node_orient, node_grasp : ndarray of int32, shape (N,)
        Orientation index and catalogue row of each node; nodes are sorted by
        (orientation, grasp).
    adjacency : scipy.sparse.csr_matrix, shape (N, N)
        Directed edge costs [rad]; an edge joining two orientations is a rotation, one
        within an orientation is a gait.
    edge_src : ndarray of int32, shape (E,)
        Row (source node) of each stored entry of ``adjacency`` (CSR order).
    stats : GraphStats
    """

    cell: CellModel
    catalogue: GraspCatalogue
    orientations: OrientationSet
    node_orient: np.ndarray
    node_grasp: np.ndarray
    adjacency: sp.csr_matrix
    edge_src: np.ndarray
    stats: GraphStats

    @property
    def n_nodes(self) -> int:
        return len(self.node_orient)

    @cached_property
    def largest_scc_nodes(self) -> int:
        """Nodes of the graph's largest strongly connected component (computed once per
        graph, ~0.2 s for 6 M edges, and kept in its cache file): a start and a goal whose
        nodes lie in different components cannot be joined, so a graph whose largest
        component is a small share of its nodes is *split* (the planner then tries a denser
        contact set, docs/objects-and-contacts.md, "The contact budget")."""
        if self.n_nodes == 0:
            return 0
        _, labels = connected_components(self.adjacency, directed=True, connection="strong")
        return int(np.bincount(labels).max())

    @property
    def orientation_coverage(self) -> float:
        """Share of the sampled orientations at which at least one grasp is a node: an
        orientation with none is a hole in the configuration space (a start there is
        ungraspable, and paths go around it)."""
        n = self.orientations.n_orientations
        if self.n_nodes == 0 or n == 0:
            return 0.0
        # Nodes are sorted by orientation: count the distinct runs.
        return float(np.count_nonzero(np.diff(self.node_orient)) + 1) / n

    @cached_property
    def node_keys(self) -> np.ndarray:
        """``orientation · G + catalogue row`` of every node, shape (n_nodes,), ascending
        (nodes are sorted by orientation, then grasp); computed once per graph."""
        return self.node_orient.astype(np.int64) * len(self.catalogue) + self.node_grasp

    def node_id(self, orient: np.ndarray, grasp: np.ndarray) -> np.ndarray:
        """Node id of (orientation, catalogue row) pairs, -1 where not a node."""
        G = len(self.catalogue)
        keys = self.node_keys
        q = np.asarray(orient, dtype=np.int64) * G + np.asarray(grasp, dtype=np.int64)
        pos = np.minimum(np.searchsorted(keys, q), len(keys) - 1)
        return np.where(keys[pos] == q, pos, -1) if len(keys) else np.full(q.shape, -1)


def build_graph(
    cell: CellModel, progress: Progress = no_progress, orientations: OrientationSet | None = None
) -> ManipulationGraph:
    """Build the manipulation graph (docs/planning.md) for the cell's parameters."""
    t_start = time.perf_counter()
    params = cell.params
    oset = orientations or sample_orientations(
        params.sampling, params.generations, params.theta_samp, params.axis_max_level
    )
    cat = make_grasp_catalogue(cell.stability)
    progress(
        f"graph: {oset.n_orientations} orientations, {oset.n_elementary_rotations} elementary "
        f"rotations, {len(cat)} candidate grasps ({params.sampling}, N={params.generations}, "
        f"adhesion={'on' if params.adhesion else 'off'})"
    )
    R = oset.matrices
    t0 = time.perf_counter()
    acc = accessible_contacts(cell, R)
    free = cones_free_static(cell, R, acc)
    node_orient, node_grasp = _eligible_nodes(cell, cat, acc, free)
    progress(f"nodes: {len(node_orient)} eligible ({time.perf_counter() - t0:.2f} s)")
    G = len(cat)
    node_keys = node_orient.astype(np.int64) * G + node_grasp

    # Rotation edges: candidates are grasps eligible at both ends of an adjacency.
    t0 = time.perf_counter()
    ei, ej = oset.edges[:, 0], oset.edges[:, 1]
    n_edges = len(ei)
    # Nodes are sorted by (orientation, grasp): orient_start[o] is orientation o's first.
    orient_start = np.searchsorted(node_orient, np.arange(oset.n_orientations + 1))
    per_edge = orient_start[ei + 1] - orient_start[ei]
    # Chunks of adjacencies holding about _CANDIDATE_CHUNK nodes at their first end.
    bounds = np.searchsorted(
        np.cumsum(per_edge), np.arange(_CANDIDATE_CHUNK, per_edge.sum(), _CANDIDATE_CHUNK)
    )
    R_from = R[ei]
    chunks = [
        (lo, hi)
        for lo, hi in itertools.pairwise([0, *np.unique(bounds + 1).tolist(), n_edges])
        if hi > lo
    ]

    def rotation_chunk(chunk: tuple[int, int]):
        e, src, dst = _common_nodes(node_keys, orient_start, G, ei, ej, *chunk)
        g = node_grasp[src]
        ok = rotation_feasible(cell, cat, R_from, oset.edge_axis_world, oset.edge_angle, e, g)
        e, src, dst = e[ok], src[ok].astype(np.int32), dst[ok].astype(np.int32)
        return (
            np.concatenate([src, dst]),
            np.concatenate([dst, src]),
            np.tile(oset.edge_angle[e], 2),
        )

    # Chunks run on the build's threads; their edges are stacked in chunk order.
    done = map_chunks(rotation_chunk, chunks)
    rot_src = np.concatenate([d[0] for d in done]) if done else np.zeros(0, dtype=np.int32)
    rot_dst = np.concatenate([d[1] for d in done]) if done else np.zeros(0, dtype=np.int32)
    rot_cost = np.concatenate([d[2] for d in done]) if done else np.zeros(0)
    del done
    progress(
        f"rotation edges: {len(rot_src)} over {n_edges} adjacencies "
        f"({time.perf_counter() - t0:.2f} s)"
    )

    t0 = time.perf_counter()
    gait_src, gait_dst = gait_pairs(cell, cat, node_orient, node_grasp, free, dtype=np.int32)
    del free
    progress(f"gait edges: {len(gait_src)} ({time.perf_counter() - t0:.2f} s)")

    n_rot, n_gait = len(rot_src), len(gait_src)
    adjacency, edge_src = _assemble(
        len(node_orient), rot_src, rot_dst, rot_cost, gait_src, gait_dst, params.gait_cost
    )
    del rot_src, rot_dst, rot_cost, gait_src, gait_dst
    stats = GraphStats(
        sampling=params.sampling,
        generations=params.generations,
        adhesion=params.adhesion,
        contacts=cell.n_contacts,
        orientations=oset.n_orientations,
        elementary_rotations=oset.n_elementary_rotations,
        grasps=len(cat),
        nodes=len(node_orient),
        rotation_edges=n_rot,
        gait_edges=n_gait,
        build_time_s=time.perf_counter() - t_start,
        from_cache=False,
    )
    progress(f"graph built in {stats.build_time_s:.2f} s")
    return ManipulationGraph(
        cell=cell,
        catalogue=cat,
        orientations=oset,
        node_orient=node_orient.astype(np.int32),
        node_grasp=node_grasp.astype(np.int32),
        adjacency=adjacency,
        edge_src=edge_src,
        stats=stats,
    )


#: Orientations per block of the node-eligibility phase (bounds its (block, G) temporaries).
_ELIGIBLE_BLOCK = 16


def _eligible_nodes(cell, cat, acc, free):
    """Node arrays (orientation, catalogue row) of every eligible grasp, sorted by
    (orientation, grasp): blocks of orientations on the build's threads, so that no
    (M, G) table is ever held whole.

    Returns
    -------
    node_orient, node_grasp : ndarray of int32, shape (N,)
    """
    M = len(acc)
    blocks = [(lo, min(lo + _ELIGIBLE_BLOCK, M)) for lo in range(0, M, _ELIGIBLE_BLOCK)]

    def block(b: tuple[int, int]):
        lo, hi = b
        o, g = np.nonzero(eligible_grasps(cell, cat, acc[lo:hi], free[lo:hi]))
        return (o + lo).astype(np.int32), g.astype(np.int32)

    parts = map_chunks(block, blocks)
    if not parts:
        return np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.int32)
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def _common_nodes(node_keys, orient_start, n_grasps, ei, ej, lo, hi):
    """The grasps that are nodes at both ends of adjacencies ``lo..hi − 1``.

    Every node at an adjacency's first orientation ``ei[e]`` is looked up at its second
    ``ej[e]`` in the sorted ``node_keys = orientation · n_grasps + grasp``.

    Returns
    -------
    e, src, dst : ndarray of int64, shape (m,)
        Adjacency index and the node ids of the grasp at its first and second end.
    """
    first = orient_start[ei[lo:hi]]
    counts = orient_start[ei[lo:hi] + 1] - first
    e = np.repeat(np.arange(lo, hi), counts)
    src = np.repeat(first - (np.cumsum(counts) - counts), counts) + np.arange(counts.sum())
    query = ej[e].astype(np.int64) * n_grasps + node_keys[src] % n_grasps
    dst = np.minimum(np.searchsorted(node_keys, query), max(len(node_keys) - 1, 0))
    hit = node_keys[dst] == query if len(node_keys) else np.zeros(0, dtype=bool)
    return e[hit], src[hit], dst[hit]


def _assemble(n, rot_src, rot_dst, rot_cost, gait_src, gait_dst, gait_cost):
    """CSR adjacency (n nodes) of rotation edges (cost = their elementary rotation's angle
    [rad]) and gait edges (cost = g_g).

    Built by scipy's COO → CSR conversion (C, linear in the edges) on 32-bit node ids,
    with the column indices of every row then sorted in place: the same matrix as a
    lexicographic sort of (src, dst), at about a third of its peak memory (a graph of
    millions of nodes has tens of millions of edges). No (src, dst) pair occurs twice: a
    rotation edge joins two orientations, a gait edge two grasps at one orientation.
    """
    index_dtype = np.int32 if max(n, len(rot_src) + len(gait_src)) < 2**31 else np.int64
    src = np.concatenate([rot_src, gait_src]).astype(index_dtype, copy=False)
    dst = np.concatenate([rot_dst, gait_dst]).astype(index_dtype, copy=False)
    cost = np.concatenate([rot_cost, np.full(len(gait_src), float(gait_cost))])
    adjacency = sp.coo_matrix((cost, (src, dst)), shape=(n, n)).tocsr()
    del src, dst, cost
    adjacency.sort_indices()
    indptr = adjacency.indptr
    edge_src = np.repeat(np.arange(n, dtype=np.int32), np.diff(indptr))
    return adjacency, edge_src


def graph_bytes(graph: ManipulationGraph) -> int:
    """Approximate memory held by the graph arrays [bytes]."""
    a = graph.adjacency
    return int(
        a.data.nbytes
        + a.indices.nbytes
        + a.indptr.nbytes
        + graph.edge_src.nbytes
        + graph.node_orient.nbytes
        + graph.node_grasp.nbytes
    )
