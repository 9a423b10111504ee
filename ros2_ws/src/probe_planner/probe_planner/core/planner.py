"""The planner façade used by the CLI, the ROS node and the benchmarks.

``Planner`` owns one object, one probe set and one parameter set: it samples the contacts,
computes the stability tables, loads or builds the graph, and answers queries. A query
joins the arbitrary start and goal orientations to the graph (docs/planning.md,
"Queries"; paper Fig. 10):

- the *start layer* holds every grasp eligible at the start orientation (or only the given
  start grasp as a source), with the gait edges among them at that orientation;
- each start-layer grasp may rotate into the ``connect_k`` nearest sampled orientations,
  and each node at the ``connect_k`` orientations nearest the goal may rotate into the
  goal, each such rotation checked exactly like a graph edge (accessibility in closed form
  all along it, cones apart all along it);
- a start-layer grasp may also rotate straight into the goal.

The search is A* with the geodesic-angle heuristic (:mod:`probe_planner.core.search`).
"""

from __future__ import annotations

import itertools
import threading
import time
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.spatial.transform import Rotation

from probe_common.memory import BUILD_MMAP_THRESHOLD, QUERY_MMAP_THRESHOLD, map_large_allocations
from probe_common.probes import ProbeSet
from probe_common.rotations import angle_between, nearest_orientations
from probe_planner.core import (
    diagnosis,
    eligibility,
    grasp_forces,
    stability_tables,
    transitions,
)
from probe_planner.core.cell_model import Progress, no_progress
from probe_planner.core.cell_spec import CellSpec
from probe_planner.core.contacts import ContactSet, require_contacts, sample_contacts
from probe_planner.core.errors import IneligibleGraspError, NoPathError
from probe_planner.core.graph import ManipulationGraph
from probe_planner.core.graph_cache import load_or_build_graph
from probe_planner.core.grasp_catalogue import (
    PAIR_CODE,
    assignment_keys,
    assignment_tables,
    shared_from_tables,
)
from probe_planner.core.mesh import ObjectModel
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import (
    GaitStep,
    Grasp,
    Plan,
    RotateStep,
    TranslateStep,
)
from probe_planner.core.request import PlanRequest
from probe_planner.core.search import (
    GraphHeuristic,
    JoinedQuery,
    SearchWorkspace,
    astar,
    require_reachable_target,
)
from probe_planner.core.symmetry import Symmetry, detect_symmetry

#: Gait force solutions a planner keeps (each a few hundred bytes).
_FORCE_CACHE_SIZE = 20_000

#: The contact budget that follows the shape (docs/objects-and-contacts.md, "The contact
#: budget"): a graph whose largest strongly connected component holds less than this share
#: of its nodes is split (the corpus' spring 4 %, cross 6 %, pin 7.5 %; every part at 12 %
#: or more planned all its pairs), and the planner tries a denser contact set on it ...
SPLIT_SCC_SHARE = 0.10
#: ... or whose grasps cover less than this share of the sampled orientations (holes in
#: the configuration space: the corpus' scan 91 %; no other part of the corpus is under) ...
MIN_ORIENTATION_COVERAGE = 0.95
#: ... of this many times ``n_contacts`` (66 for 44) ...
DENSE_CONTACTS_FACTOR = 1.5
#: ... at this minimum spacing [fraction of the object radius] instead of 0.10: a part whose
#: graph splits is one whose supporting faces are narrow (strips, rims, a pin's side), so
#: the default spacing leaves few contacts on each and few gaits between the grasps.
DENSE_SPACING_FRACTION = 0.06


@dataclass(frozen=True, eq=False)
class _Query:
    """A query graph plus what is needed to turn its path back into steps.

    Nodes below ``n_base`` are the base graph's; the tail holds the temporary nodes
    (node ``n_base + i`` is grasp ``temp_grasp[i]`` at temporary orientation
    ``temp_q[temp_layer[i]]``: the start is layer 0, then the local patch, then the held
    nodes of a re-grasp, at the start too) and the super-source.
    """

    graph: JoinedQuery
    base_graph: ManipulationGraph
    temp_q: np.ndarray  # (T, 4) quaternions of the temporary layers
    temp_layer: np.ndarray  # (n_temp,) layer of each temporary node
    temp_grasp: np.ndarray  # (n_temp,) catalogue row of each temporary node
    super_source: int  # node id of the super-source (-1 when there is none)
    # Per target index: the temporary nodes a target's terminal move runs through
    # (``.get(index, ())``: a dict or :class:`_PatchTails`).
    target_tails: object = field(default_factory=dict)
    # The join's rotations were not checked (Planner.plan checks those of its path): the
    # start and the goal orientations as matrices, shape (3, 3) each.
    unchecked: tuple | None = None
    # Targets from this index on end within the goal tolerance, without a final rotation.
    tolerance_from: int = -1
    # With a goal tolerance, targets below this index rotate toward the goal only until
    # they are within the tolerance (their terminal cost is angle − tolerance).
    partial_before: int = 0

    @property
    def n_base(self) -> int:
        return self.base_graph.n_nodes

    def grasp_of(self, node: int) -> int:
        """Catalogue row of a node (-1 for the super-source)."""
        if node < self.n_base:
            return int(self.base_graph.node_grasp[node])
        if node == self.super_source:
            return -1
        return int(self.temp_grasp[node - self.n_base])

    def orient_key_of(self, node: int) -> int:
        """Orientation id of a node: its sample's index, M + layer for a temporary node
        (M + T for the super-source)."""
        M = self.base_graph.orientations.n_orientations
        if node < self.n_base:
            return int(self.base_graph.node_orient[node])
        if node - self.n_base < len(self.temp_layer):
            return M + int(self.temp_layer[node - self.n_base])
        return M + len(self.temp_q)

    def node_quat(self, node: int) -> np.ndarray:
        if node < self.n_base:
            return self.base_graph.orientations.quaternions[self.base_graph.node_orient[node]]
        if node - self.n_base < len(self.temp_layer):
            return self.temp_q[self.temp_layer[node - self.n_base]]
        return self.temp_q[0]

    @cached_property
    def node_grasp(self) -> np.ndarray:
        """Catalogue row of every node, shape (n,) (materialised on first use: O(n))."""
        extra = [-1] if self.super_source >= 0 else []
        g = self.base_graph.node_grasp.astype(np.int64)
        return np.concatenate([g, np.asarray(self.temp_grasp, dtype=np.int64), extra])

    @cached_property
    def node_orient_key(self) -> np.ndarray:
        """:meth:`orient_key_of` of every node, shape (n,) (materialised on first use)."""
        M, T = self.base_graph.orientations.n_orientations, len(self.temp_q)
        extra = [M + T] if self.super_source >= 0 else []
        g = self.base_graph.node_orient.astype(np.int64)
        return np.concatenate([g, M + np.asarray(self.temp_layer, dtype=np.int64), extra])


def _tail_rows(src_parts, dst_parts, cost_parts, n_base: int, n_total: int, base) -> dict:
    """CSR rows of a query's tail (every edge starts at a node ≥ n_base), each row sorted
    by destination as the search expects (the old full-CSR order).

    The (src, dst) pairs are distinct, so one sort of the combined key
    ``(src − n_base)·n_total + dst`` orders them as a lexicographic sort would; the edge's
    position rides in its low bits, which makes it a plain sort of int64 (start layers have
    up to ~10⁵ gait edges: several times faster than lexsort or argsort). The parts are
    consumed (the lists are emptied) and the key is worked on in place: a retried query's
    tail has millions of edges. Returns the ``tail_indptr``, ``tail_indices`` and
    ``tail_data`` of a :class:`~probe_planner.core.search.JoinedQuery`.
    """
    key = np.concatenate(src_parts).astype(np.int64, copy=False)
    src_parts.clear()
    key -= n_base
    key *= n_total
    key += np.concatenate(dst_parts)
    dst_parts.clear()
    cost = np.concatenate(cost_parts)
    cost_parts.clear()
    n_tail = n_total - n_base
    bits = max(len(key).bit_length(), 1)  # enough low bits for every position
    if n_tail * n_total < 2 ** (62 - bits):
        key <<= bits
        key |= np.arange(len(key))
        key.sort()
        order = key & (2**bits - 1)
        key >>= bits
    else:  # pragma: no cover - beyond any graph here
        order = np.argsort(key)
        key = key[order]
    # Rows start where the sorted key reaches row · n_total; the key modulo n_total is the
    # destination.
    indptr = np.searchsorted(key, np.arange(n_tail + 1, dtype=np.int64) * n_total)
    np.remainder(key, n_total, out=key)
    index = base.indices.dtype if n_total < np.iinfo(base.indices.dtype).max else np.int64
    return {
        "tail_indptr": indptr.astype(base.indptr.dtype),
        "tail_indices": key.astype(index),
        "tail_data": cost[order],
    }


def _pair_keys(rows: list, G: int) -> np.ndarray:
    """``e · G + row`` of every row of ``rows[e]``, concatenated (sorted when each
    ``rows[e]`` is sorted and below ``G``), int64."""
    if not len(rows):
        return np.zeros(0, np.int64)
    sizes = np.fromiter((len(r) for r in rows), dtype=np.int64, count=len(rows))
    flat = np.concatenate([np.asarray(r, dtype=np.int64) for r in rows])
    return flat + np.repeat(np.arange(len(rows), dtype=np.int64) * G, sizes)


#: Largest (distinct arrays × catalogue rows) membership table :func:`_common_rows` fills.
_MASK_ENTRIES = 1 << 25


def _common_rows(rows_from: list, rows_to: list, G: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows common to ``rows_from[e]`` and ``rows_to[e]`` for every pair ``e``.

    Parameters
    ----------
    rows_from, rows_to : list of P sorted arrays of unique catalogue rows (< ``G``)

    Returns
    -------
    pair, row : ndarray of int64, shape (m,)
        Sorted by pair, then by row: what one ``intersect1d`` per pair, concatenated,
        gives. The callers pass the same few arrays many times on one side (a layer's
        rows against each of its nearest samples' grasps): a membership table of that
        side's distinct arrays, (U, G) booleans, is read at every row of the other side,
        one gather. Otherwise one binary search of the sorted keys ``pair · G + row``.
    """
    P = len(rows_from)
    if P == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    distinct = [{id(r): r for r in side} for side in (rows_from, rows_to)]
    table_side = 0 if len(distinct[0]) <= len(distinct[1]) else 1
    if len(distinct[table_side]) * G <= _MASK_ENTRIES:
        table_rows = (rows_from, rows_to)[table_side]
        probe_rows = (rows_from, rows_to)[1 - table_side]
        index = {key: u for u, key in enumerate(distinct[table_side])}
        table = np.zeros((len(index), G), dtype=bool)
        for key, r in distinct[table_side].items():
            table[index[key], r] = True
        which = np.fromiter((index[id(r)] for r in table_rows), dtype=np.int64, count=P)
        sizes = np.fromiter((len(r) for r in probe_rows), dtype=np.int64, count=P)
        flat = np.concatenate([np.asarray(r, dtype=np.int64) for r in probe_rows])
        pair = np.repeat(np.arange(P, dtype=np.int64), sizes)
        hit = table[np.repeat(which, sizes), flat]
        return pair[hit], flat[hit]
    a, b = _pair_keys(rows_from, G), _pair_keys(rows_to, G)
    if len(a) == 0 or len(b) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    if len(a) > len(b):
        a, b = b, a  # search the shorter: the common keys are the same, in the same order
    pos = np.minimum(np.searchsorted(b, a), len(b) - 1)
    common = a[b[pos] == a]
    return np.divmod(common, G)


@dataclass(frozen=True, eq=False)
class _PatchTails:
    """The temporary nodes each patch target's terminal move runs through, read off the
    patch's backward Dijkstra only for the target a plan ends at (``get`` as a dict's).

    Attributes
    ----------
    first : int
        Target index of the first patch target.
    entries : ndarray of int64
        Per patch target, its entry node in the patch (local id, ``node − lo``).
    pred : ndarray of int
        Predecessors of the backward Dijkstra (local ids; the virtual goal is ``goal``).
    lo, goal : int
    """

    first: int
    entries: np.ndarray
    pred: np.ndarray
    lo: int
    goal: int

    def get(self, index: int, default=()):
        i = index - self.first
        if not 0 <= i < len(self.entries):
            return default
        tail, v = [], int(self.entries[i])
        while v != self.goal and v >= 0:
            tail.append(v + self.lo)
            v = int(self.pred[v])
        return tuple(tail)


class Planner:
    """Plans reorientations of one object with one probe set and one parameter set.

    Parameters
    ----------
    obj : ObjectModel
    probes : ProbeSet
    params : PlannerParams
    cache_dir : Path or None
        Where graphs are cached (None: always build).
    progress : callable(str)
        Receives progress lines during long work.
    connect_k : int
        Number of nearest sampled orientations the start and the goal are joined to.
    connect_k_retry : int
        When the search finds no path, it is run once more with the start and the goal
        joined to this many nearest samples (0 or ≤ ``connect_k``: no retry). A start or
        goal outside the sampled ball can have its 12 nearest samples all in a small
        component; the wider join finds the paths through the rest (docs/planning.md).
        Found plans are unchanged: the retry only runs where the first search failed.
    patch_k, patch_fractions : int, tuple of float
        The retry also refines the join locally (:meth:`build_query`, ``refine``): for
        each of the ``patch_k`` samples nearest the start and the goal, temporary
        orientations at these fractions of the way to it. 0: no refinement.
    contacts : ContactSet, optional
        The contacts to plan with, used as given; default: sampled (``n_contacts``, 0.10 R,
        ``contact_seed``).
    adaptive_contacts : bool
        With sampled contacts, a graph that is split (its largest strongly connected
        component under :data:`SPLIT_SCC_SHARE` of the nodes) or has holes (grasps at
        under :data:`MIN_ORIENTATION_COVERAGE` of the orientations) is built again on
        :data:`DENSE_CONTACTS_FACTOR` × ``n_contacts`` contacts at
        :data:`DENSE_SPACING_FRACTION` R, and that graph is kept if its largest component is
        larger (:attr:`contacts_densified`; both graphs are cached, so a reload makes the
        same choice from the files). False: ``n_contacts`` at 0.10 R, always.
    """

    def __init__(
        self,
        obj: ObjectModel,
        probes: ProbeSet,
        params: PlannerParams | None = None,
        *,
        cache_dir: Path | None = None,
        progress: Progress = no_progress,
        connect_k: int = 12,
        connect_k_retry: int = 40,
        contacts: ContactSet | None = None,
        patch_k: int = 6,
        patch_fractions: tuple[float, ...] = (1 / 3, 2 / 3),
        adaptive_contacts: bool = True,
    ) -> None:
        self.obj = obj
        self.probes = probes
        self.params = params or PlannerParams()
        self.connect_k = int(connect_k)
        self.connect_k_retry = int(connect_k_retry)
        self.patch_k = int(patch_k)
        self.patch_fractions = tuple(float(f) for f in patch_fractions)
        # The build's many 1–4 MiB temporaries from the heap (probe_common.memory).
        map_large_allocations(BUILD_MMAP_THRESHOLD)
        adaptive = contacts is None and adaptive_contacts
        t0 = time.perf_counter()
        if contacts is None:
            contacts = self._sample_contacts(self.params.n_contacts, None)
        progress(f"{obj.name}: {contacts.n} contact points ({time.perf_counter() - t0:.2f} s)")
        require_contacts(obj, contacts)  # BAD_MESH, naming the part, below three
        graph = self._load_or_build(contacts, cache_dir, progress)
        #: Whether the contacts are the denser set a split graph (or one with holes) asked for.
        self.contacts_densified = False
        # The component is computed only here (or stored in the cache file): a planner
        # with a fixed budget never needs it.
        share = graph.largest_scc_nodes / max(graph.n_nodes, 1) if adaptive else 1.0
        coverage = graph.orientation_coverage
        if adaptive and (share < SPLIT_SCC_SHARE or coverage < MIN_ORIENTATION_COVERAGE):
            n_dense = round(DENSE_CONTACTS_FACTOR * self.params.n_contacts)
            dense = self._sample_contacts(n_dense, DENSE_SPACING_FRACTION * obj.radius)
            if dense.n > contacts.n:
                why = (
                    f"is split (its largest strongly connected component holds "
                    f"{100 * share:.1f} % of the nodes)"
                    if share < SPLIT_SCC_SHARE
                    else f"has holes (grasps at {100 * coverage:.1f} % of the orientations)"
                )
                progress(
                    f"{obj.name}: the graph on {contacts.n} contacts {why}: "
                    f"trying {dense.n} contacts at {DENSE_SPACING_FRACTION:g} R"
                )
                base_scc = graph.largest_scc_nodes
                del graph  # its memory before the next build (it is in the cache)
                graph = self._load_or_build(dense, cache_dir, progress)
                if graph.largest_scc_nodes > base_scc:
                    contacts, self.contacts_densified = dense, True
                else:
                    progress(f"{obj.name}: no larger component; keeping {contacts.n} contacts")
                    graph = self._load_or_build(contacts, cache_dir, progress)
        self.contacts = contacts
        self.graph = graph
        self.cell = self.graph.cell
        self._lock = threading.Lock()
        self._workspace = SearchWorkspace()
        self._forces: dict[tuple, np.ndarray | None] = {}  # see _pulloff_forces
        # Within one plan() call (under the lock), the eligible layers and the nearest
        # samples of the orientations its query builds ask about: the retry and the
        # diagnosis rebuild the query of the same request (None outside plan()).
        self._memo: dict | None = None
        self._symmetry: Symmetry | None = None
        self.oset = self.graph.orientations
        self.catalogue = self.graph.catalogue
        # Nodes are sorted by orientation: ranges give each orientation's grasps.
        self._orient_start = np.searchsorted(
            self.graph.node_orient, np.arange(self.oset.n_orientations + 1)
        )
        # Per graph, not per query: the assignment ids of the heuristic's gait term.
        self._assignment_keys = assignment_keys(self.catalogue, self.cell.n_contacts)

    def _sample_contacts(self, n: int, spacing: float | None) -> ContactSet:
        """The part's contacts at a budget and a spacing [µm] (None: the sampler's 0.10 R);
        seeded by ``params.contact_seed``, so a cached graph is found again."""
        rng = np.random.default_rng(self.params.contact_seed)
        return sample_contacts(
            self.obj, n, rng, min_spacing=spacing, probe_margin=self.params.margin
        )

    def _load_or_build(
        self, contacts: ContactSet, cache_dir: Path | None, progress: Progress
    ) -> ManipulationGraph:
        """The graph on ``contacts`` (this planner's probes and parameters), from the cache
        or built (:func:`~probe_planner.core.graph_cache.load_or_build_graph`)."""
        spec = CellSpec(
            points_object=contacts.points,
            normals_object=contacts.normals,
            axes_world=self.probes.axes_world,
            half_angles=self.probes.half_angles,
            params=self.params,
            torque_scale=self.obj.radius,
            object_digest=self.obj.digest,
        )
        return load_or_build_graph(spec, cache_dir, progress=progress)

    # ----------------------------------------------------------------------------------

    def _grasps_at(self, o: int) -> np.ndarray:
        lo, hi = self._orient_start[o], self._orient_start[o + 1]
        return self.graph.node_grasp[lo:hi].astype(np.int64)

    def eligible_at(self, quat: np.ndarray) -> np.ndarray:
        """Catalogue rows of the grasps eligible at an orientation ``[x, y, z, w]``."""
        return self._layer(quat)[0]

    def _layer(self, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eligible catalogue rows at an orientation, and its separation table (1, 6, n, n)
        (read-only arrays; kept for the rest of a :meth:`plan` call, see :attr:`_memo`)."""
        memo = self._memo  # read once: plan() may end (and drop it) in another thread
        key = ("layer", np.asarray(quat, dtype=float).tobytes())
        if memo is not None and key in memo:
            return memo[key]
        R = Rotation.from_quat(quat).as_matrix()[None]
        acc = eligibility.accessible_contacts(self.cell, R)
        free = eligibility.cones_free_static(self.cell, R, acc)
        rows = np.flatnonzero(eligibility.eligible_grasps(self.cell, self.catalogue, acc, free)[0])
        rows.flags.writeable = free.flags.writeable = False
        if memo is not None:
            memo[key] = rows, free
        return rows, free

    def _nearest(self, q: np.ndarray, k: int) -> np.ndarray:
        """Indices of the ``k`` samples nearest to ``q``, nearest first (ties by index):
        :func:`~probe_common.rotations.nearest_orientations`, whose order is kept for the
        rest of a :meth:`plan` call (the retry and the diagnosis ask again, for other k)."""
        k_memo = max(self.connect_k, self.connect_k_retry, self.patch_k, 1)
        k_memo = min(k_memo, self.oset.n_orientations)
        memo = self._memo
        if memo is None or k > k_memo:
            return nearest_orientations(q, self.oset.quaternions, k)[0]
        key = ("nearest", np.asarray(q, dtype=float).tobytes())
        if key not in memo:
            # The k nearest are the first k of the stable order: one order serves every k.
            memo[key] = nearest_orientations(q, self.oset.quaternions, k_memo)[0]
        return memo[key][:k]

    def explain_grasp(self, grasp: tuple[int, ...], quat: np.ndarray) -> str:
        """Why a grasp is not eligible at an orientation (empty string if it is)."""
        g = Grasp(tuple(grasp))
        n = self.cell.n_contacts
        if len(g.active_probes) != 3:
            return f"a grasp uses exactly three probes, {g.contacts} uses {len(g.active_probes)}"
        bad = [c for c in g.contacts if c > n]
        if bad:
            return f"unknown contact id(s) {bad}: this object has contacts 1..{n}"
        idx = np.array([g.contacts[k] - 1 for k in g.active_probes])
        row = stability_tables.triple_index(*np.sort(idx)[:, None])
        if not self.cell.stability.is_fc[int(np.ravel(row)[0])]:
            return f"contacts {sorted((idx + 1).tolist())} are not a force-closure grasp"
        R = Rotation.from_quat(quat).as_matrix()[None]
        acc = eligibility.accessible_contacts(self.cell, R)[0]
        for k in g.active_probes:
            if not acc[k, g.contacts[k] - 1]:
                return f"probe {k + 1} cannot access contact {g.contacts[k]} at this orientation"
        free = eligibility.cones_free_static(self.cell, R)[0]
        act = g.active_probes
        for u in range(3):
            for v in range(u + 1, 3):
                ka, kb = act[u], act[v]
                if not free[PAIR_CODE[ka, kb], g.contacts[ka] - 1, g.contacts[kb] - 1]:
                    return f"probes {ka + 1} and {kb + 1} collide at this orientation"
        return ""

    # ----------------------------------------------------------------------------------

    def _rotations_between(self, R_from: np.ndarray, R_to: np.ndarray):
        """World-frame axis and angle of ``R_to = rot(axis, angle) · R_from`` (batched)."""
        rotvec = (Rotation.from_matrix(R_to) * Rotation.from_matrix(R_from).inv()).as_rotvec()
        rotvec = np.atleast_2d(rotvec)
        angle = np.linalg.norm(rotvec, axis=1)
        axis = np.where(
            angle[:, None] > 1e-15, rotvec / np.maximum(angle, 1e-300)[:, None], [0.0, 0.0, 1.0]
        )
        return axis, angle

    def _patch(self, q_s: np.ndarray, q_g: np.ndarray) -> np.ndarray:
        """Orientations of the local refinement around the start and the goal, shape (P, 4).

        For each of the ``patch_k`` samples nearest the start (the goal), the points at
        the fractions :attr:`patch_fractions` of the way from the start (goal) to it:
        places between the query's ends and the graph where a gait can change the grasp
        (a goal 13° from a reachable node is joined through one at 4–9°).
        """
        out = []
        for q in (q_s, q_g):
            near = self._nearest(q, self.patch_k)
            ends = Rotation.from_quat(self.oset.quaternions[near])
            here = Rotation.from_quat(q)
            delta = (ends * here.inv()).as_rotvec()  # world-frame rotation to each sample
            for f in self.patch_fractions:
                out.append((Rotation.from_rotvec(f * delta) * here).as_quat())
        return np.concatenate(out).reshape(-1, 4)

    def _joins(self, R_from, R_to, rows_from, rows_to, check: bool = True):
        """Checked rotations of the grasps common to both ends of each pair.

        Parameters
        ----------
        R_from, R_to : ndarray, shape (P, 3, 3)
        rows_from, rows_to : list of P sorted int arrays
            Catalogue rows eligible at each end.
        check : bool
            False: every candidate, unchecked (:meth:`plan` checks those of its path).

        Returns
        -------
        pair, row : ndarray of int64, shape (m,)
            The feasible (pair, catalogue row) combinations (all candidates unchecked).
        angle : ndarray, shape (P,)
            Rotation angle of each pair [rad].
        """
        axes, angles = self._rotations_between(R_from, R_to)
        e_arr, g_arr = _common_rows(rows_from, rows_to, len(self.catalogue))
        if not check:
            return e_arr, g_arr, angles
        ok = transitions.rotation_feasible(
            self.cell, self.catalogue, R_from, axes, angles, e_arr, g_arr
        )
        return e_arr[ok], g_arr[ok], angles

    def _patch_targets(
        self,
        goal_layers,
        offset,
        sizes,
        temp_rows,
        temp_R,
        temp_id,
        near,
        src_parts,
        dst_parts,
        cost_parts,
        direct_ids,
        direct_cost,
        check=True,
    ):
        """Targets through the goal's patch: (node ids, terminal costs, (entries, pred,
        lo, goal) for :class:`_PatchTails`).

        ``src_parts``/``dst_parts``/``cost_parts`` hold the temporary edges built so far
        (gaits and rotations among temporary layers); the ones inside the goal's patch,
        reversed, and the patch's direct rotations into the goal give the cheapest cost
        to the goal of every patch node (scipy's Dijkstra from a virtual goal node).
        """
        g = self.graph
        lo = int(offset[goal_layers[0]])
        hi = int(offset[goal_layers[-1]] + sizes[goal_layers[-1]])
        n_p = hi - lo
        # The edges inside the patch, part by part (the parts are never concatenated
        # whole: millions of gait edges on a large graph).
        src_in, dst_in, cost_in = [], [], []
        for src, dst, cost in zip(src_parts, dst_parts, cost_parts, strict=True):
            inside = np.flatnonzero((src >= lo) & (src < hi) & (dst >= lo) & (dst < hi))
            src_in.append(src[inside] - lo)
            dst_in.append(dst[inside] - lo)
            cost_in.append(cost[inside])
        into = (direct_ids >= lo) & (direct_ids < hi)
        goal = n_p  # the virtual goal node
        rev = sp.csr_matrix(
            (
                np.concatenate([*cost_in, direct_cost[into]]),
                (
                    np.concatenate([*dst_in, np.full(int(into.sum()), goal)]),
                    np.concatenate([*src_in, direct_ids[into] - lo]),
                ),
            ),
            shape=(n_p + 1, n_p + 1),
        )
        ctg, pred = dijkstra(rev, directed=True, indices=goal, return_predecessors=True)
        # The rotations from each goal layer's nearest samples into it, of the grasps that
        # reach the goal from there: every layer's in one batch (one check), in layer order.
        pair_layer, pair_o, rows_to = [], [], []
        for j in goal_layers:
            rows_j = temp_rows[j]
            if len(rows_j) == 0:
                continue
            here = ctg[offset[j] - lo : offset[j] - lo + len(rows_j)]
            if not np.isfinite(here).any():
                continue
            useful = rows_j[np.isfinite(here)]
            pair_layer.append(np.full(len(near[j]), j, dtype=np.int64))
            pair_o.append(near[j])
            rows_to += [useful] * len(near[j])
        if not pair_o:
            return np.zeros(0, np.int64), np.zeros(0), (np.zeros(0, np.int64), pred, lo, goal)
        pair_layer, pair_o = np.concatenate(pair_layer), np.concatenate(pair_o)
        e, rows, angles = self._joins(
            self.oset.matrices[pair_o],
            temp_R[pair_layer],
            [self._grasps_at(int(o)) for o in pair_o],
            rows_to,
            check,
        )
        entry = temp_id(pair_layer[e], rows)
        ids = g.node_id(pair_o[e], rows)
        return ids, angles[e] + ctg[entry - lo], (entry - lo, pred, lo, goal)

    def build_query(
        self,
        request: PlanRequest,
        *,
        connect_k: int | None = None,
        refine: bool | None = None,
        check_join: bool = True,
    ) -> _Query:
        """The query graph of a request (exposed for tests, benchmarks and the diagnosis).

        The base graph is shared, never copied or written: the query's nodes and rows
        are a short tail (:class:`~probe_planner.core.search.JoinedQuery`).
        ``connect_k`` overrides the number of nearest samples the start and the goal are
        joined to. ``check_join=False`` (what :meth:`plan` asks first) leaves the join's
        rotations unchecked when there is no patch: every candidate is an edge or a
        target, and the plan checks those its path uses (:meth:`_path_join_ok`). ``refine``
        adds the local patch (:meth:`_patch`: temporary orientations between the query's
        ends and their nearest samples, each with its eligible grasps and their gaits,
        joined by checked rotations to the start, the goal, each other and their own
        nearest samples); by default it comes with the wider join (``connect_k`` above
        the planner's), so the retry's graph is rebuilt by passing its ``connect_k``.
        """
        cell, cat, g = self.cell, self.catalogue, self.graph
        q_s = np.asarray(request.start_orientation)
        q_g = np.asarray(request.goal_orientation)
        n_base = g.n_nodes
        M = self.oset.n_orientations
        k = min(self.connect_k if connect_k is None else int(connect_k), M)
        if refine is None:
            refine = k > self.connect_k and self.patch_k > 0
        check = check_join

        start_layer = self._layer(q_s)
        start_rows = start_layer[0]
        held_row = -1  # an ineligible grasp in hand, re-grasped by first gaits
        if request.start_grasp is not None:
            row = int(cat.find(np.array([request.start_grasp]))[0])
            why = self.explain_grasp(request.start_grasp, q_s)
            if row >= 0 and why and request.regrasp:
                held_row = row
            elif row < 0 or why:
                raise IneligibleGraspError(
                    f"start grasp {list(request.start_grasp)} is not eligible: "
                    f"{why or 'not a grasp of the catalogue'}"
                )
            source_rows = np.array([row])
        else:
            source_rows = start_rows
        if len(start_rows) == 0:
            raise NoPathError("no grasp is eligible at the start orientation")
        # Temporary layers: the start (layer 0), then the patch orientations (made only
        # once the start is known to have a grasp).
        temp_q = np.concatenate([q_s[None], self._patch(q_s, q_g)]) if refine else q_s[None]
        temp_R = Rotation.from_quat(temp_q).as_matrix()
        R_g = Rotation.from_quat(q_g).as_matrix()
        layers = [start_layer, *(self._layer(q) for q in temp_q[1:])]
        T = len(temp_q)
        temp_rows = [rows for rows, _ in layers]
        sizes = np.array([len(r) for r in temp_rows])
        offset = n_base + np.concatenate([[0], np.cumsum(sizes)])  # first node id per layer
        n_temp = int(sizes.sum())
        temp_layer = np.repeat(np.arange(T), sizes)
        temp_grasp = np.concatenate(temp_rows).astype(np.int64)

        # Layer j's rows are sorted and the layers follow each other: the keys
        # j · G + row of the tail's temporary nodes are sorted, in node order.
        temp_keys = _pair_keys(temp_rows, len(cat))

        def temp_id(layer: np.ndarray, rows: np.ndarray) -> np.ndarray:
            """Node ids of (temporary layer, catalogue row) pairs (rows eligible there)."""
            key = np.asarray(layer, dtype=np.int64) * len(cat) + np.asarray(rows, np.int64)
            return n_base + np.searchsorted(temp_keys, key)

        free = np.concatenate([f for _, f in layers])
        gs_src, gs_dst = transitions.gait_pairs(cell, cat, temp_layer, temp_grasp, free)
        gs_src += n_base  # node ids, in place (fresh int64 arrays: no copies kept)
        gs_dst += n_base
        src_parts, dst_parts = [gs_src], [gs_dst]
        cost_parts = [np.full(len(gs_src), self.params.gait_cost)]
        del gs_src, gs_dst

        def add_edges(src_ids, dst_ids, cost):
            src_parts.append(src_ids)
            dst_parts.append(dst_ids)
            cost_parts.append(cost)

        held_rows = np.zeros(0, dtype=np.int64)
        if held_row >= 0:
            held_rows, r_src, r_dst = self._regrasp_edges(held_row, temp_R[0], start_rows)
            if len(r_src) == 0:
                raise IneligibleGraspError(
                    f"start grasp {list(request.start_grasp)} is not eligible: {why}; and no "
                    "finger gaits at this orientation (one or two) reach an eligible grasp "
                    "from it"
                )
            # held node i has id n_base + n_temp + i; a destination >= len(start_rows) is
            # a held node too, else a node of the start layer
            n_s = len(start_rows)
            add_edges(
                n_base + n_temp + r_src,
                np.where(r_dst < n_s, offset[0] + r_dst, n_base + n_temp + r_dst - n_s),
                np.full(len(r_src), self.params.gait_cost),
            )

        # Temporary layers → their nearest sampled orientations (and back, for the patch).
        near = [self._nearest(q, k) for q in temp_q]
        pair_t = np.repeat(np.arange(T), k)
        pair_o = np.concatenate(near)
        e, rows, angles = self._joins(
            temp_R[pair_t],
            self.oset.matrices[pair_o],
            [temp_rows[t] for t in pair_t],
            [self._grasps_at(int(o)) for o in pair_o],
            check,
        )
        add_edges(temp_id(pair_t[e], rows), g.node_id(pair_o[e], rows), angles[e])

        if T > 1:
            # Among temporary layers, both ways.
            a, b = np.triu_indices(T, 1)
            e, rows, angles = self._joins(
                temp_R[a], temp_R[b], [temp_rows[i] for i in a], [temp_rows[i] for i in b], check
            )
            ids_a, ids_b = temp_id(a[e], rows), temp_id(b[e], rows)
            add_edges(
                np.concatenate([ids_a, ids_b]),
                np.concatenate([ids_b, ids_a]),
                np.tile(angles[e], 2),
            )

        # Nearest sampled orientations → goal (targets with their terminal rotation).
        near_g = self._nearest(q_g, k)
        goal_rows = self.eligible_at(q_g)
        e, rows, angles = self._joins(
            self.oset.matrices[near_g],
            np.broadcast_to(R_g, (k, 3, 3)),
            [self._grasps_at(int(o)) for o in near_g],
            [goal_rows] * k,
            check,
        )
        targets = [g.node_id(near_g[e], rows)]
        target_cost = [angles[e]]

        # Temporary layers (the start, the patch) → goal directly.
        e, rows, angles = self._joins(
            temp_R, np.broadcast_to(R_g, (T, 3, 3)), temp_rows, [goal_rows] * T, check
        )
        direct_ids, direct_cost = temp_id(e, rows), angles[e]
        targets.append(direct_ids)
        target_cost.append(direct_cost)

        tails: object = {}
        if T > 1:
            # The graph enters the goal's patch: base rows stay untouched, so a node at a
            # sample near a patch orientation becomes a target whose terminal cost is the
            # rotation into the patch plus the patch's own cheapest way to the goal (a
            # backward Dijkstra over the patch's layers), and whose tail is that way.
            goal_layers = np.arange(1 + (T - 1) // 2, T)
            n_done = sum(len(t) for t in targets)
            more, cost_more, tail_more = self._patch_targets(
                goal_layers,
                offset,
                sizes,
                temp_rows,
                temp_R,
                temp_id,
                near,
                src_parts,
                dst_parts,
                cost_parts,
                direct_ids,
                direct_cost,
                check,
            )
            targets.append(more)
            target_cost.append(cost_more)
            tails = _PatchTails(n_done, *tail_more)

        tol = float(request.goal_tolerance)
        tolerance_from = -1
        partial_before = len(targets[0]) + len(targets[1]) if tol > 0 else 0
        if tol > 0:
            # The rotation into the goal may stop once within the tolerance (a part of a
            # feasible rotation is feasible), and anywhere within it ends the plan.
            target_cost[0] = np.maximum(target_cost[0] - tol, 0.0)
            target_cost[1] = np.maximum(target_cost[1] - tol, 0.0)
            tolerance_from = sum(len(t) for t in targets)
            close = np.flatnonzero(angle_between(self.oset.quaternions, q_g) <= tol)
            lo_hi = [np.arange(self._orient_start[o], self._orient_start[o + 1]) for o in close]
            close_temp = np.flatnonzero(angle_between(temp_q, q_g) <= tol)
            temp_nodes = [offset[j] + np.arange(sizes[j]) for j in close_temp]
            within = np.concatenate([np.zeros(0, np.int64), *lo_hi, *temp_nodes])
            targets.append(within.astype(np.int64))
            target_cost.append(np.zeros(len(within)))

        targets_arr = np.concatenate(targets).astype(np.int64)
        n_held = len(held_rows)
        if n_held:
            sources = np.array([n_base + n_temp])  # the grasp in hand (held_rows[0])
        else:
            sources = offset[0] + np.searchsorted(start_rows, source_rows)
        n_total = n_base + n_temp + n_held + (1 if len(sources) > 1 else 0)
        # The held nodes (the grasp in hand, the re-grasp's intermediates) follow the
        # temporary ones, at the start orientation (layer 0): their edges are gaits.
        tail_layer = np.concatenate([temp_layer, np.zeros(n_held, dtype=temp_layer.dtype)])
        tail_grasp = np.concatenate([temp_grasp, held_rows]).astype(np.int64)
        # Heuristic: geodesic angle to the goal plus g_g per finger gait still needed. A
        # plan must end in a target's grasp and a gait changes one (probe, contact)
        # assignment, so a grasp sharing s assignments with the best target grasp needs
        # at least 3 − s gaits: admissible and consistent (see search.py). The base nodes
        # get it in factored form: the kernel evaluates the nodes it touches, so nothing
        # of the base graph's size is written per query.
        in_base = targets_arr < n_base
        target_rows = np.unique(
            np.concatenate(
                [g.node_grasp[targets_arr[in_base]], temp_grasp[targets_arr[~in_base] - n_base]]
            )
        )
        keys = self._assignment_keys
        one, two, target_grasp = assignment_tables(keys, target_rows, cell.n_contacts)
        heuristic = GraphHeuristic(
            # With a goal tolerance the angle still to turn is at least angle − tol: still
            # 1-Lipschitz in the orientation, so consistent.
            h_orient=np.maximum(angle_between(self.oset.quaternions, q_g) - tol, 0.0),
            node_orient=g.node_orient,
            node_grasp=g.node_grasp,
            gait_cost=float(self.params.gait_cost),
            keys=keys,
            one=one,
            two=two,
            target_grasp=target_grasp,
        )
        temp_shared = shared_from_tables(keys[temp_grasp], one, two, target_grasp[temp_grasp])
        h_tail = np.empty(n_total - n_base)
        h_tail[:n_temp] = np.maximum(angle_between(temp_q, q_g) - tol, 0.0)[
            temp_layer
        ] + self.params.gait_cost * (3 - temp_shared)
        if n_held:
            # one gait at least precedes any target grasp (they are not eligible)
            held_shared = shared_from_tables(keys[held_rows], one, two, target_grasp[held_rows])
            h_start = max(float(angle_between(q_s[None], q_g)[0]) - tol, 0.0)
            h_tail[n_temp : n_temp + n_held] = h_start + np.maximum(
                self.params.gait_cost * (3 - held_shared), self.params.gait_cost
            )
        super_source = -1
        if len(sources) > 1:
            # One super-source (edges of cost 0) so that every start grasp keeps its own h.
            super_source = n_base + n_temp + n_held
            add_edges(np.full(len(sources), super_source), sources, np.zeros(len(sources)))
            h_tail[n_temp] = h_tail[sources - n_base].min()
            sources = np.array([super_source])

        qg = JoinedQuery(
            base=g.adjacency,
            base_edge_src=g.edge_src,
            **_tail_rows(src_parts, dst_parts, cost_parts, n_base, n_total, g.adjacency),
            h_tail=h_tail,
            heuristic=heuristic,
            sources=sources,
            targets=targets_arr,
            target_cost=np.concatenate(target_cost),
        )
        unchecked = None if check else (temp_R, R_g)
        return _Query(
            qg,
            g,
            temp_q,
            tail_layer,
            tail_grasp,
            super_source,
            tails,
            unchecked,
            tolerance_from,
            partial_before,
        )

    def _regrasp_edges(self, held_row: int, R: np.ndarray, start_rows: np.ndarray):
        """Finger gaits at ``R`` from an ineligible grasp in hand to eligible grasps.

        The grasp in hand ``H`` has probes that lost their access (or collide): *bad*. One
        gait: the idle probe attaches where the two good probes and it make an eligible
        grasp, and the bad one detaches. Two gaits: first the idle probe attaches and a
        *good* probe detaches (the intermediate keeps the bad probe where it is, so it is
        no eligible grasp, but each new contact is accessible, its cone clear of the three
        others, the three force closure and able to hold the detaching probe's pull-off),
        then the one-gait case from there. The gait test of :mod:`transitions` checks the
        attaching probe against the detaching one on separation tables of every contact
        pair (the bad probe's contact is inaccessible, so the eligible layer's tables mark
        it blocked).

        Returns
        -------
        held_rows : ndarray of int64, shape (h,)
            Catalogue rows of ``H`` (first) and of the intermediates.
        src, dst : ndarray of int64, shape (E,)
            Edges: ``src`` indexes ``held_rows``; ``dst`` < len(start_rows) indexes
            ``start_rows``, else ``len(start_rows) + i`` is ``held_rows[i]``.
        """
        cell, cat = self.cell, self.catalogue
        n, n_s = cell.n_contacts, len(start_rows)
        acc = eligibility.accessible_contacts(cell, R[None])[0]  # (4, n)
        free_all = eligibility.cones_free_static(cell, R[None])  # (1, 6, n, n)
        held = cat.contacts[held_row].astype(np.int64)  # (4,) ids, 0 = idle
        engaged = [k for k in range(4) if held[k]]
        (idle,) = [k for k in range(4) if not held[k]]

        def clear(ka: int, ca: int, kb: int, cb: int) -> bool:
            a, b = (ka, kb) if ka < kb else (kb, ka)
            ia, ib = (ca, cb) if ka < kb else (cb, ca)
            return bool(free_all[0, PAIR_CODE[a, b], ia - 1, ib - 1])

        bad = {k for k in engaged if not acc[k, held[k] - 1]}
        bad |= {
            k
            for k in engaged
            for j in engaged
            if j != k and not clear(k, int(held[k]), j, int(held[j]))
        }
        # Intermediates: idle probe at c, a good probe g detaches.
        middle = []
        for g in (k for k in engaged if k not in bad):
            for c in range(1, n + 1):
                if c in held or not acc[idle, c - 1]:
                    continue
                if not all(clear(idle, c, k, int(held[k])) for k in engaged):
                    continue
                grasp = held.copy()
                grasp[g], grasp[idle] = 0, c
                row = int(cat.find(grasp[None])[0])
                if row < 0:
                    continue
                if cell.pulloff is not None and not cell.pulloff[cat.triple[row], held[g] - 1]:
                    continue
                middle.append(row)
        held_rows = np.array([held_row, *middle], dtype=np.int64)
        both = np.r_[start_rows, held_rows]
        g_src, g_dst = transitions.gait_pairs(
            cell, cat, np.zeros(len(both), dtype=np.int64), both, free_all
        )
        # into the eligible layer from any held node
        keep = (g_src >= n_s) & (g_dst < n_s)
        src, dst = g_src[keep] - n_s, g_dst[keep]
        # and the first gaits, grasp in hand → intermediates (checked above)
        first = np.arange(1, len(held_rows))
        # only intermediates that lead on to an eligible grasp are worth a node
        useful = np.isin(first, src)
        src = np.r_[np.zeros(int(useful.sum()), dtype=np.int64), src]
        dst = np.r_[n_s + first[useful], dst]
        return held_rows, src, dst

    def _path_join_ok(self, query: _Query, path: tuple[int, ...]) -> bool:
        """Whether the join rotations a path uses are feasible all along: every rotation
        with a temporary end (out of the start layer, among and out of the patch's
        layers, into a patch) and the final one into the goal, each checked exactly as a
        graph edge is, all in one call. On an unchecked join these are the only
        rotations :meth:`plan` checks (``path`` with its target's tail)."""
        temp_R, R_g = query.unchecked
        n_base, n_temp = query.n_base, len(query.temp_layer)
        node_orient = self.graph.node_orient
        matrices = self.oset.matrices

        def matrix(v: int) -> np.ndarray:
            return matrices[node_orient[v]] if v < n_base else temp_R[query.temp_layer[v - n_base]]

        R_from, R_to, rows = [], [], []
        for u, v in itertools.pairwise(path):
            if u >= n_base + n_temp or (u < n_base and v < n_base):
                continue  # out of the super-source, or a graph edge (checked in the build)
            if query.orient_key_of(u) == query.orient_key_of(v):
                continue  # a gait
            R_from.append(matrix(u))
            R_to.append(matrix(v))
            rows.append(query.grasp_of(u))
        R_from.append(matrix(path[-1]))
        R_to.append(R_g)
        rows.append(query.grasp_of(path[-1]))
        R_from, R_to = np.stack(R_from), np.stack(R_to)
        axes, angles = self._rotations_between(R_from, R_to)
        ok = transitions.rotation_feasible(
            self.cell,
            self.catalogue,
            R_from,
            axes,
            angles,
            np.arange(len(rows)),
            np.array(rows, dtype=np.int64),
        )
        return bool(ok.all())

    def _search_join(self, request: PlanRequest, k: int, time_limit: float | None):
        """Search a request joined to its k nearest samples.

        The join is searched unchecked first: every candidate rotation out of the start
        layer, among and out of the patch's layers and into the goal is an edge or a
        target (the patch's targets' costs come from its unchecked edges too): a
        supergraph of the checked query graph, whose optimum is a lower bound. Only the
        join rotations of the path found are then checked (:meth:`_path_join_ok`). All
        feasible: that path is in the checked graph with the same cost, so optimal there.
        One not (rare: the check passes for over 99.8 % of the candidates on the core
        benchmark): the whole join is checked and searched again, on exactly the graph
        :meth:`build_query` gives. A NO_PATH on the supergraph holds for the checked
        graph too.
        """
        query = self.build_query(request, connect_k=k, check_join=False)
        if k > self.connect_k:
            # The retry (the first search found no path) most often finds none either: a
            # breadth-first search proves it, with A*'s error, for a fraction of an
            # exhaustive A*; a target it reaches means a path, searched as before.
            require_reachable_target(query.graph)
        result = astar(query.graph, time_limit=time_limit, workspace=self._workspace)
        path = tuple(result.path) + query.target_tails.get(result.target_index, ())
        if self._path_join_ok(query, path):
            return query, result, "lazy"
        query = self.build_query(request, connect_k=k)
        result = astar(query.graph, time_limit=time_limit, workspace=self._workspace)
        return query, result, "checked after a failed check"

    # ----------------------------------------------------------------------------------

    def plan(self, request: PlanRequest) -> Plan:
        """Optimal plan on the graph for a request.

        Raises
        ------
        InvalidRequestError, IneligibleGraspError, PlanningTimeoutError
        NoPathError
            With its ``diagnosis`` (:mod:`probe_planner.core.diagnosis`): the failure
            kind, the counts and the closest reachable orientation.
        """
        with self._lock:  # the query buffers and the search workspace are shared
            # A query's arrays in mappings of their own, so that what it frees leaves the
            # process (probe_common.memory: 260–350 MiB held between core queries otherwise).
            map_large_allocations(QUERY_MMAP_THRESHOLD)
            self._memo = {}
            try:
                if request.goal_symmetry == "auto":
                    return self._plan_symmetric(request)
                return self._plan(request)
            except NoPathError as exc:
                if exc.diagnosis is not None:
                    raise
                raise diagnosis.with_diagnosis(
                    self, replace(request, goal_symmetry="none"), exc
                ) from exc
            finally:
                self._memo = None

    @property
    def symmetry(self) -> Symmetry:
        """The part's rotational symmetry (detected once, geometrically, seeded)."""
        if self._symmetry is None:
            rng = np.random.default_rng(self.params.contact_seed)
            self._symmetry = detect_symmetry(self.obj, rng)
        return self._symmetry

    def _plan_symmetric(self, request: PlanRequest) -> Plan:
        """The cheapest plan to any orientation equivalent to the goal under the part's
        symmetry: ``R_goal · S`` for every symmetry rotation ``S`` (object frame).

        Each equivalent goal is planned exactly (the plans are optimal on their query
        graphs); goals are tried in the order of their angle from the start, which
        bounds any plan's cost from below, and skipped once that bound reaches the best
        cost found, so the answer is the cheapest over all of them.
        """
        sym = self.symmetry
        plain = replace(request, goal_symmetry="none")
        if sym.n == 1:
            plan = self._plan(plain)
            return replace(plan, stats=dict(plan.stats, goal_symmetry=sym.describe()))
        goal = Rotation.from_quat(request.goal_orientation)
        goals = (goal * Rotation.from_quat(sym.rotations)).as_quat()  # (m, 4)
        bound = angle_between(goals, np.asarray(request.start_orientation))
        best: tuple[Plan, int] | None = None
        first_error: NoPathError | None = None
        for i in np.argsort(bound, kind="stable"):
            if best is not None and bound[i] >= best[0].cost_total:
                break
            try:
                plan = self._plan(replace(plain, goal_orientation=tuple(goals[i])))
            except NoPathError as exc:
                if i == 0:
                    first_error = exc
                continue
            if best is None or plan.cost_total < best[0].cost_total - 1e-12:
                best = (plan, int(i))
        if best is None:
            if first_error is None:
                first_error = NoPathError("no equivalent goal orientation is reachable")
            raise first_error
        plan, i = best
        if i == 0:  # the goal itself was the cheapest: an exact plan, nothing to claim
            return replace(plan, stats=dict(plan.stats, goal_symmetry=sym.describe()))
        claim = {
            "mode": "auto",
            "kind": sym.kind,
            "rotation": [float(x) for x in sym.rotations[i]],
            "equivalent_orientations": int(sym.n),
            "tolerance_um": float(sym.tolerance),
            "description": sym.describe(),
        }
        error = float(angle_between(np.asarray(plan.goal_reached)[None], goals[i])[0])
        stats = dict(plan.stats, goal_error_rad=error, symmetry_goals_tried=int(sym.n))
        return replace(
            plan,
            goal_orientation=request.goal_orientation,
            goal_symmetry=claim,
            stats=stats,
        )

    def _search(self, request: PlanRequest, t0: float):
        """Build the query graph and search it; on NO_PATH once more with the wider join."""
        k = self.connect_k
        try:
            query, result, how = self._search_join(request, k, request.time_limit)
        except NoPathError as first:
            k = self.connect_k_retry
            if k <= self.connect_k:
                raise
            left = None
            if request.time_limit is not None:
                left = request.time_limit - (time.perf_counter() - t0)
                if left <= 0:
                    raise
            try:
                query, result, how = self._search_join(request, k, left)
            except NoPathError as again:
                raise NoPathError(
                    f"{again} (start and goal joined to their {self.connect_k} and then "
                    f"{k} nearest sampled orientations)"
                ) from first
        return query, result, time.perf_counter() - t0 - result.time_s, k, how

    def _plan(self, request: PlanRequest) -> Plan:
        t0 = time.perf_counter()
        query, result, t_query, connect_k, how = self._search(request, t0)
        path = result.path[1:] if result.path[0] == query.super_source else result.path
        path = tuple(path) + query.target_tails.get(result.target_index, ())
        within = 0 <= query.tolerance_from <= result.target_index
        partial = result.target_index < query.partial_before
        steps, q_end = self._steps(request, query, path, rotate_to_goal=not within, partial=partial)
        grasp0 = Grasp(tuple(int(c) for c in self.catalogue.contacts[query.grasp_of(path[0])]))
        stats = {
            "planning_time_s": time.perf_counter() - t0,
            "query_build_time_s": t_query,
            "search_time_s": result.time_s,
            "nodes_expanded": result.nodes_expanded,
            "search_passes": result.passes,
            "connect_k": connect_k,
            # Whether the join's rotations were checked lazily (only the path's) or all.
            "join_check": how,
            # The plan runs through the local patch around the start or the goal.
            "join_patch": any(query.orient_key_of(v) > self.oset.n_orientations for v in path),
            "search_cost": result.cost,
            "goal_error_rad": float(
                angle_between(q_end[None], np.asarray(request.goal_orientation))[0]
            ),
            "graph": self.graph.stats.to_dict(),
        }
        plan = Plan(
            object_name=self.obj.name,
            mesh=self.obj.resource,
            mesh_sha256=self.obj.file_sha256,
            mesh_repairs=tuple(self.obj.repairs),
            center_mesh=tuple(float(v) for v in self.obj.center_mesh),
            params=self.params,
            probe_axes_world=self.probes.axes_world,
            probe_half_angles=self.probes.half_angles,
            probe_lengths=np.array([p.length for p in self.probes.probes]),
            contact_points=self.contacts.points,
            contact_normals=self.contacts.normals,
            start_orientation=request.start_orientation,
            start_position=request.start_position,
            start_grasp=grasp0,
            goal_orientation=request.goal_orientation,
            goal_position=request.goal_position,
            steps=tuple(steps),
            goal_tolerance=request.goal_tolerance,
            goal_reached=tuple(float(x) for x in q_end),
            stats=stats,
        )
        return plan

    def _steps(
        self,
        request: PlanRequest,
        query: _Query,
        path: tuple[int, ...],
        rotate_to_goal: bool = True,
        partial: bool = False,
    ) -> tuple[list, np.ndarray]:
        """The steps of a node path, and the orientation the plan ends at ``[x, y, z, w]``
        (the goal; with ``rotate_to_goal`` False the path's last orientation, within the
        goal tolerance; with ``partial`` the final rotation stops at the tolerance)."""
        cat = self.catalogue
        pos = request.start_position
        steps = []
        path = list(path)
        q_before = np.asarray(request.start_orientation)
        for u, v in itertools.pairwise(path):
            gu, gv = query.grasp_of(u), query.grasp_of(v)
            if query.orient_key_of(u) == query.orient_key_of(v):
                steps.append(self._gait_step(q_before, gu, gv, pos))
            else:
                q_after = query.node_quat(v)
                steps.append(self._rotate_step(q_before, q_after, gu, pos))
                q_before = np.asarray(steps[-1].orientation_after)
        last = path[-1]
        q_goal = np.asarray(request.goal_orientation)
        if partial:
            # Toward the goal along the checked rotation, as far as the tolerance needs.
            turn = Rotation.from_quat(q_goal) * Rotation.from_quat(q_before).inv()
            left = turn.magnitude() - request.goal_tolerance
            q_goal = (
                (
                    Rotation.from_rotvec(turn.as_rotvec() * (left / turn.magnitude()))
                    * Rotation.from_quat(q_before)
                ).as_quat()
                if left > 1e-12
                else q_before
            )
        if not rotate_to_goal:
            q_goal = q_before
        elif angle_between(q_before[None], q_goal)[0] > 1e-12:
            steps.append(self._rotate_step(q_before, q_goal, query.grasp_of(last), pos))
            q_goal = np.asarray(steps[-1].orientation_after)
        if np.linalg.norm(np.subtract(request.goal_position, request.start_position)) > 0:
            grasp = Grasp(tuple(int(c) for c in cat.contacts[query.grasp_of(last)]))
            steps.append(
                TranslateStep(
                    grasp=grasp,
                    orientation=tuple(float(x) for x in q_goal),
                    position_before=pos,
                    delta=tuple(
                        float(b - a)
                        for a, b in zip(request.start_position, request.goal_position, strict=True)
                    ),
                )
            )
        return steps, q_goal

    def _rotate_step(self, q_before, q_after, grasp_row: int, pos) -> RotateStep:
        r_before = Rotation.from_quat(q_before)
        rotvec = (Rotation.from_quat(q_after) * r_before.inv()).as_rotvec()
        angle = float(np.linalg.norm(rotvec))
        axis = rotvec / angle if angle > 0 else np.array([0.0, 0.0, 1.0])
        # Chain the orientation through the step's own rotation so that
        # orientation_after == rot(axis, angle) · orientation_before holds to round-off.
        after = (Rotation.from_rotvec(axis * angle) * r_before).as_quat()
        grasp = Grasp(tuple(int(c) for c in self.catalogue.contacts[grasp_row]))
        return RotateStep(
            grasp=grasp,
            axis_world=tuple(float(x) for x in axis),
            angle=angle,
            orientation_before=tuple(float(x) for x in q_before),
            orientation_after=tuple(float(x) for x in after),
            position=pos,
        )

    def _pulloff_forces(self, contacts: tuple[int, ...], detach: int) -> np.ndarray | None:
        """OSQP force set-points (object frame, µN) of the grasping contacts ``contacts``
        (0-based, in probe order) while ``detach`` lets go; memoised, since they depend on
        the contact geometry only (weight is neglected) and plans share many gaits."""
        key = (contacts, detach)
        if key not in self._forces:
            if len(self._forces) >= _FORCE_CACHE_SIZE:
                self._forces.pop(next(iter(self._forces)))  # oldest first
            idx = np.array(contacts)
            self._forces[key] = grasp_forces.pulloff_forces(
                self.cell.points_object[idx],
                self.cell.normals_object[idx],
                self.cell.points_object[detach],
                self.cell.normals_object[detach],
                self.params.mu,
                self.params.f_max,
                self.params.f_pulloff,
                self.params.pyramid_sides,
                self.cell.torque_scale,
            )
        return self._forces[key]

    def _gait_step(self, quat, row_before: int, row_after: int, pos) -> GaitStep:
        cat = self.catalogue
        before = Grasp(tuple(int(c) for c in cat.contacts[row_before]))
        after = Grasp(tuple(int(c) for c in cat.contacts[row_after]))
        (detach,) = set(before.active_probes) - set(after.active_probes)
        c_detach = before.contacts[detach] - 1
        active = after.active_probes
        idx = np.array([after.contacts[k] - 1 for k in active])
        rot = Rotation.from_quat(quat)
        forces_obj = self._pulloff_forces(tuple(idx.tolist()), c_detach)
        forces: list = [None] * 4
        if forces_obj is not None:
            world = rot.apply(np.asarray(forces_obj))
            for j, k in enumerate(active):
                forces[k] = tuple(float(x) for x in world[j])
        return GaitStep(
            orientation=tuple(float(x) for x in quat),
            grasp_before=before,
            grasp_after=after,
            forces=tuple(forces),
            position=pos,
            gait_cost=self.params.gait_cost,
        )
