"""A* on the manipulation graph: a compiled kernel, and a csgraph-based twin.

:func:`astar` runs a textbook A* (binary heap, closed set, stop when the best f on the heap
reaches the best goal cost found) compiled with numba over the CSR arrays: it touches only
the nodes it expands, so a query on a graph of millions of edges costs milliseconds.

:func:`astar_csgraph` reaches the same optimum with scipy only: with a consistent
heuristic ``h``, A* expands nodes in the order of Dijkstra's algorithm on the reduced costs
``c'(u, v) = c(u, v) − h(u) + h(v) ≥ 0``, so it reweights the CSR cost array (one pass over
all edges) and runs ``scipy.sparse.csgraph.dijkstra`` with a distance ``limit`` doubled
until a target settles. It needs no compiler but pays the full reweighting on every query;
it is kept as a second, independent implementation (tests, benchmarks, and a fallback
where numba is unavailable).

Our heuristics are consistent — see docs/planning.md: the geodesic angle to the goal (a
rotation edge of angle θ changes it by at most θ, a gait not at all) plus g_g per finger
gait that cannot be avoided (a gait changes it by at most g_g, a rotation not at all).

Targets carry a terminal cost (the checked rotation into the goal orientation;
docs/planning.md, "Queries") of at least ``h(target)``, so both stopping rules are exact.
"""

from __future__ import annotations

import heapq
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

try:  # numba compiles the A* kernel; without it the csgraph variant serves.
    import numba
except ImportError:  # pragma: no cover - numba is in requirements-core.txt
    numba = None

from probe_planner.core.errors import NoPathError, PlanningTimeoutError

#: First distance limit [rad] of the reduced-cost search; doubled until a target settles.
FIRST_LIMIT = 4.0
_NO_PRED = -9999


@dataclass(frozen=True)
class QueryGraph:
    """An explicit search problem: the graph augmented with a query's start and goal.

    Attributes
    ----------
    adjacency : scipy.sparse.csr_matrix, shape (n, n)
        Directed edge costs [rad] (explicit zeros are edges).
    edge_src : ndarray of int, shape (E,)
        Source node of each stored entry of ``adjacency`` (CSR order).
    h : ndarray, shape (n,)
        Heuristic [rad]: geodesic angle from the node's orientation to the goal.
    sources : ndarray of int, shape (s,)
        Start nodes (all at distance 0, all with the same heuristic value: the planner's
        sources all sit at the start orientation).
    targets : ndarray of int, shape (t,)
        Nodes from which the goal is reached.
    target_cost : ndarray, shape (t,)
        Cost [rad] of the final move from each target into the goal (≥ h of the target).
    """

    adjacency: sp.csr_matrix
    edge_src: np.ndarray
    h: np.ndarray
    sources: np.ndarray
    targets: np.ndarray
    target_cost: np.ndarray

    @property
    def n_nodes(self) -> int:
        return self.adjacency.shape[0]


@dataclass(frozen=True, eq=False)
class GraphHeuristic:
    """The heuristic of every base-graph node in factored form (docs/planning.md, "Search").

    ``h(v) = h_orient[node_orient[v]] + gait_cost · (3 − s(node_grasp[v]))``, where
    ``s(g)`` is the most (probe, contact) assignments grasp ``g`` shares with a target grasp:
    3 if ``target_grasp[g]``, else 2 if a pair of its assignments is marked in ``two``, else 1
    if one of them is marked in ``one``, else 0
    (:func:`~probe_planner.core.grasp_catalogue.max_shared_assignments`). The A* kernel
    evaluates it for the nodes it touches only, so a query costs nothing per base node.

    Attributes
    ----------
    h_orient : ndarray, shape (M,)
        Geodesic angle [rad] from each sampled orientation to the goal.
    node_orient, node_grasp : ndarray of int32, shape (n_base,)
        The base graph's node arrays.
    gait_cost : float
        g_g [rad].
    keys : ndarray of int64, shape (G, 3)
        Assignment id ``probe · n_c + contact`` of each catalogue grasp's three probes
        (:func:`~probe_planner.core.grasp_catalogue.assignment_keys`).
    one : ndarray of bool, shape (W,)
        Assignments held by some target grasp (W = 4 · n_c).
    two : ndarray of bool, shape (W · W,)
        Ordered pairs ``a · W + b`` (a's probe < b's) held together by some target grasp.
    target_grasp : ndarray of bool, shape (G,)
        Catalogue rows of the target grasps.
    """

    h_orient: np.ndarray
    node_orient: np.ndarray
    node_grasp: np.ndarray
    gait_cost: float
    keys: np.ndarray
    one: np.ndarray
    two: np.ndarray
    target_grasp: np.ndarray

    def gait_term(self) -> np.ndarray:
        """``gait_cost · (3 − s(g))`` for every catalogue grasp, shape (G,) [rad]."""
        from probe_planner.core.grasp_catalogue import shared_from_tables

        shared = shared_from_tables(self.keys, self.one, self.two, self.target_grasp)
        return self.gait_cost * (3 - shared)

    def values(self) -> np.ndarray:
        """h of every base node, shape (n_base,) [rad] (the kernel's values, materialised)."""
        return np.take(self.h_orient, self.node_orient) + np.take(self.gait_term(), self.node_grasp)


@dataclass(frozen=True, eq=False)
class JoinedQuery:
    """A search problem as the planner builds it: the base graph untouched plus a short
    tail of query nodes (the start layer, a super-source) with their own rows.

    Nodes ``0 .. n_base − 1`` are the base graph's, with its CSR rows and the factored
    heuristic; nodes ``n_base ..`` are the tail's, with rows in ``tail_*`` and their own
    heuristic values. Edges may go from the tail to anywhere, never from the base into the
    tail. Nothing of size n_base is written per query. The explicit arrays of
    :class:`QueryGraph` (``adjacency``, ``edge_src``, ``h``) are built on first access
    only (the csgraph and networkx twins, the tests, the diagnosis use them).

    Attributes
    ----------
    base : scipy.sparse.csr_matrix, shape (n_base, n_base)
    base_edge_src : ndarray of int, shape (E_base,)
    tail_indptr : ndarray of int, shape (n_tail + 1,)
        Row offsets into ``tail_indices`` / ``tail_data`` (starting at 0).
    tail_indices : ndarray of int, shape (E_tail,)
        Destination node ids (base or tail), sorted within each row.
    tail_data : ndarray, shape (E_tail,)
        Edge costs [rad].
    h_tail : ndarray, shape (n_tail,)
        Heuristic of the tail nodes [rad].
    heuristic : GraphHeuristic
        Heuristic of the base nodes.
    sources, targets, target_cost
        As in :class:`QueryGraph`.
    """

    base: sp.csr_matrix
    base_edge_src: np.ndarray
    tail_indptr: np.ndarray
    tail_indices: np.ndarray
    tail_data: np.ndarray
    h_tail: np.ndarray
    heuristic: GraphHeuristic
    sources: np.ndarray
    targets: np.ndarray
    target_cost: np.ndarray

    @property
    def n_base(self) -> int:
        return self.base.shape[0]

    @property
    def n_nodes(self) -> int:
        return self.n_base + len(self.h_tail)

    @cached_property
    def adjacency(self) -> sp.csr_matrix:
        """The whole graph as one CSR, shape (n, n) (a copy of the base: O(E))."""
        b, n = self.base, self.n_nodes
        index = np.result_type(b.indices.dtype, self.tail_indices.dtype)
        indptr = np.concatenate([b.indptr, b.indptr[-1] + self.tail_indptr[1:]])
        indices = np.concatenate([b.indices, self.tail_indices]).astype(index, copy=False)
        data = np.concatenate([b.data, self.tail_data])
        return sp.csr_matrix((data, indices, indptr.astype(index)), shape=(n, n))

    @cached_property
    def edge_src(self) -> np.ndarray:
        """Source node of each stored entry of :attr:`adjacency`, shape (E,)."""
        tail_rows = np.repeat(
            np.arange(self.n_base, self.n_nodes, dtype=self.base_edge_src.dtype),
            np.diff(self.tail_indptr),
        )
        return np.concatenate([self.base_edge_src, tail_rows])

    @cached_property
    def h(self) -> np.ndarray:
        """Heuristic of every node, shape (n,) [rad]."""
        return np.concatenate([self.heuristic.values(), self.h_tail])

    def explicit(self) -> QueryGraph:
        """The same problem as a :class:`QueryGraph`."""
        return QueryGraph(
            adjacency=self.adjacency,
            edge_src=self.edge_src,
            h=self.h,
            sources=self.sources,
            targets=self.targets,
            target_cost=self.target_cost,
        )


@dataclass(frozen=True)
class SearchResult:
    """Outcome of a search.

    Attributes
    ----------
    cost : float
        Optimal cost [rad] from a source to the goal (terminal move included).
    path : tuple of int
        Node ids from a source to the chosen target.
    target_index : int
        Index into ``QueryGraph.targets`` of the chosen target.
    nodes_expanded : int
        Nodes settled by the final search pass.
    passes : int
        Number of limit-doubling passes.
    time_s : float
        Wall time of the search [s].
    """

    cost: float
    path: tuple[int, ...]
    target_index: int
    nodes_expanded: int
    passes: int
    time_s: float


def _path_to(pred: np.ndarray, node: int) -> tuple[int, ...]:
    path = [int(node)]
    while pred[path[-1]] != _NO_PRED:
        path.append(int(pred[path[-1]]))
    return tuple(reversed(path))


class SearchWorkspace:
    """Reusable arrays for the searches (no large allocation per query).

    Per-node state of the A* kernel (g, predecessor, closed, terminal cost) is kept between
    searches in its neutral value; each search restores exactly the entries it touched,
    so a query costs time proportional to the nodes it expands, not to the graph size.
    Not thread-safe: one search at a time per workspace.
    """

    def __init__(self) -> None:
        self._a = np.zeros(0)
        self._b = np.zeros(0)
        self._n = -1

    def node_state(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(g = inf, pred = -1, closed = False, terminal = inf) arrays of length ≥ n."""
        if self._n < n:
            size = int(n * 1.1) + 1024
            self.g = np.full(size, np.inf)
            self.pred = np.full(size, -1, dtype=np.int64)
            self.closed = np.zeros(size, dtype=np.bool_)
            self.terminal = np.full(size, np.inf)
            self._n = size
        return self.g, self.pred, self.closed, self.terminal

    def arrays(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Two float64 arrays of length ``n`` (contents undefined)."""
        if len(self._a) < n:
            grow = int(n * 1.1) + 1024
            self._a, self._b = np.empty(grow), np.empty(grow)
        return self._a[:n], self._b[:n]


def _check_endpoints(query: QueryGraph) -> None:
    """NO_PATH before any search when the query has no source or no target."""
    if len(query.sources) == 0:
        raise NoPathError("no eligible grasp at the start orientation")
    if len(query.targets) == 0:
        raise NoPathError("no sampled orientation near the goal can be rotated into it")


def reduced_costs(
    adjacency: sp.csr_matrix,
    edge_src: np.ndarray,
    h: np.ndarray,
    out: np.ndarray | None = None,
    scratch: np.ndarray | None = None,
) -> np.ndarray:
    """``c − h(src) + h(dst)`` for every stored edge, clamped at 0 (round-off)."""
    out = np.empty(adjacency.nnz) if out is None else out
    scratch = np.empty(adjacency.nnz) if scratch is None else scratch
    np.take(h, adjacency.indices, out=out)
    np.add(out, adjacency.data, out=out)
    np.take(h, edge_src, out=scratch)
    np.subtract(out, scratch, out=out)
    # Float round-off can make a consistent heuristic look a hair inconsistent.
    np.maximum(out, 0.0, out=out)
    return out


def astar_csgraph(
    query: QueryGraph,
    time_limit: float | None = None,
    workspace: SearchWorkspace | None = None,
) -> SearchResult:
    """Optimal path by A* run as reduced-cost Dijkstra (scipy) with an increasing limit.

    Raises
    ------
    NoPathError
        No source reaches a target.
    PlanningTimeoutError
        ``time_limit`` [s] elapsed between two passes.
    """
    t0 = time.perf_counter()
    _check_endpoints(query)
    a = query.adjacency
    h = query.h
    if np.ptp(h[query.sources]) > 1e-12:
        # All sources start at reduced distance 0, which is exact only for equal h.
        raise ValueError("all sources must have the same heuristic value")
    reduced, scratch = (workspace or SearchWorkspace()).arrays(a.nnz)
    reduced_costs(a, query.edge_src, h, out=reduced, scratch=scratch)
    graph = sp.csr_matrix((reduced, a.indices, a.indptr), shape=a.shape)
    terminal = np.maximum(query.target_cost - h[query.targets], 0.0)
    limit = FIRST_LIMIT
    passes = 0
    reached_before = -1
    while True:
        passes += 1
        dist, pred, _ = dijkstra(
            graph,
            directed=True,
            indices=query.sources,
            return_predecessors=True,
            min_only=True,
            limit=limit,
        )
        total = dist[query.targets] + terminal
        best = int(np.argmin(total))
        if total[best] <= limit:
            break
        reached = int(np.count_nonzero(np.isfinite(dist)))
        if reached == reached_before and not np.isfinite(total[best]):
            raise _unreachable(reached)
        if np.isinf(limit):
            raise NoPathError("the goal is not reachable from the start")
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            raise PlanningTimeoutError(
                f"search exceeded its time limit of {time_limit:.3g} s after {passes} passes"
            )
        reached_before = reached
        limit = limit * 2 if limit < 1e4 else np.inf
    target = int(query.targets[best])
    cost = float(total[best] + h[query.sources[0]])
    return SearchResult(
        cost=cost,
        path=_path_to(pred, target),
        target_index=best,
        nodes_expanded=int(np.count_nonzero(np.isfinite(dist))),
        passes=passes,
        time_s=time.perf_counter() - t0,
    )


def _h_of(v, n_base, h_tail, h_orient, node_orient, node_grasp, gait_cost, keys, one, two, tgt):
    """Heuristic of node v (see :class:`GraphHeuristic`; tail nodes: ``h_tail``)."""
    if v >= n_base:
        return h_tail[v - n_base]
    grasp = node_grasp[v]
    k0, k1, k2 = keys[grasp, 0], keys[grasp, 1], keys[grasp, 2]
    width = one.shape[0]
    if tgt[grasp]:
        shared = 3
    elif two[k0 * width + k1] or two[k0 * width + k2] or two[k1 * width + k2]:
        shared = 2
    elif one[k0] or one[k1] or one[k2]:
        shared = 1
    else:
        shared = 0
    return h_orient[node_orient[v]] + gait_cost * (3 - shared)


def _astar_kernel(
    b_indptr,
    b_indices,
    b_data,
    t_indptr,
    t_indices,
    t_data,
    h_tail,
    h_orient,
    node_orient,
    node_grasp,
    gait_cost,
    keys,
    one,
    two,
    tgt,
    sources,
    g,
    pred,
    closed,
    terminal,
):
    """A* over a base CSR (nodes < n_base, factored heuristic) and a tail CSR (the rest,
    heuristic ``h_tail``); ``terminal[v]`` is the goal cost from v (inf: not a target).

    ``g``, ``pred``, ``closed`` must hold inf / -1 / False on entry; they are restored on
    exit (only the touched entries). Returns (best cost, path from a source to the best
    target as node ids, nodes expanded); an empty path when no target is reachable.
    """
    n_base = b_indptr.shape[0] - 1
    touched = [np.int64(0)]
    touched.pop()
    heap = [(0.0, np.int64(0))]
    heap.pop()
    for s in sources:
        g[s] = 0.0
        touched.append(np.int64(s))
        hs = _h_of(
            s, n_base, h_tail, h_orient, node_orient, node_grasp, gait_cost, keys, one, two, tgt
        )
        heapq.heappush(heap, (hs, np.int64(s)))
    best = np.inf
    best_node = np.int64(-1)
    expanded = 0
    while len(heap) > 0:
        f, u = heapq.heappop(heap)
        if f >= best:
            break  # consistent h: no later pop has a smaller f, so nothing beats best
        if closed[u]:
            continue
        closed[u] = True
        expanded += 1
        gu = g[u]
        if gu + terminal[u] < best:
            best = gu + terminal[u]
            best_node = u
        if u < n_base:
            lo, hi = b_indptr[u], b_indptr[u + 1]
        else:
            lo, hi = t_indptr[u - n_base], t_indptr[u - n_base + 1]
        for e in range(lo, hi):
            if u < n_base:
                v, cost = np.int64(b_indices[e]), b_data[e]
            else:
                v, cost = np.int64(t_indices[e]), t_data[e]
            if closed[v]:
                continue
            ng = gu + cost
            if ng < g[v]:
                if g[v] == np.inf:
                    touched.append(v)
                g[v] = ng
                pred[v] = u
                hv = _h_of(
                    v,
                    n_base,
                    h_tail,
                    h_orient,
                    node_orient,
                    node_grasp,
                    gait_cost,
                    keys,
                    one,
                    two,
                    tgt,
                )
                heapq.heappush(heap, (ng + hv, v))
    path = [np.int64(0)]
    path.pop()
    node = best_node
    while node >= 0:
        path.append(node)
        node = pred[node]
    for v in touched:
        g[v] = np.inf
        pred[v] = -1
        closed[v] = False
    out = np.empty(len(path), dtype=np.int64)
    for i in range(len(path)):
        out[i] = path[len(path) - 1 - i]
    return best, out, expanded


if numba is not None:
    # cache=True keeps the machine code beside the module: only the first process compiles.
    _h_of = numba.njit(cache=True, nogil=True, inline="always")(_h_of)
    _astar_kernel = numba.njit(cache=True, nogil=True)(_astar_kernel)


def _bfs_kernel(sources, b_indptr, b_indices, t_indptr, t_indices, n_base, n, is_target):
    """Breadth-first order from ``sources`` over the base rows and the tail's, visiting
    each row's entries in stored order (what scipy's ``breadth_first_order`` does on the
    explicit CSR, without the copy). With a non-empty ``is_target`` (bool, shape (n,)),
    stops at the first target dequeued. Returns (order, whether a target was reached)."""
    seen = np.zeros(n, dtype=np.bool_)
    order = np.empty(n, dtype=np.int64)
    end = 0
    for s in sources:
        if not seen[s]:
            seen[s] = True
            order[end] = s
            end += 1
    stop = len(is_target) > 0
    i = 0
    while i < end:
        u = order[i]
        i += 1
        if stop and is_target[u]:
            return order[:end], True
        if u < n_base:
            lo, hi = b_indptr[u], b_indptr[u + 1]
        else:
            lo, hi = t_indptr[u - n_base], t_indptr[u - n_base + 1]
        for j in range(lo, hi):
            v = np.int64(b_indices[j]) if u < n_base else np.int64(t_indices[j])
            if not seen[v]:
                seen[v] = True
                order[end] = v
                end += 1
    return order[:end], False


if numba is not None:
    _bfs_kernel = numba.njit(cache=True, nogil=True)(_bfs_kernel)


def _bfs(query: JoinedQuery, sources: np.ndarray, is_target: np.ndarray):
    return _bfs_kernel(
        np.asarray(sources, dtype=np.int64),
        query.base.indptr,
        query.base.indices,
        query.tail_indptr,
        query.tail_indices,
        query.n_base,
        query.n_nodes,
        is_target,
    )


def breadth_first_order(query: JoinedQuery, source: int) -> np.ndarray:
    """The nodes reachable from ``source``, in the breadth-first order of
    ``scipy.sparse.csgraph.breadth_first_order(query.adjacency, source)``, read off the
    base CSR and the tail in place (no copy of the base graph: a retried query's
    diagnosis would otherwise hold two of it), shape (r,), int64."""
    return _bfs(query, np.array([source]), np.zeros(0, dtype=np.bool_))[0]


def _unreachable(reached: int) -> NoPathError:
    return NoPathError(
        f"the goal is not reachable: the {reached} nodes reachable from the start "
        "include no node that can rotate into the goal"
    )


def require_reachable_target(query: JoinedQuery) -> None:
    """Raise the :class:`NoPathError` :func:`astar` would raise when no target is
    reachable, by a breadth-first search that stops at the first target reached.

    An exhausted A* expands every node reachable from the sources once (the costs and
    the heuristic are finite), so its count is the breadth-first search's; a search that
    reaches a target finds a path. This proves a NO_PATH for a fraction of an exhaustive
    A* (no heap, no heuristic): the planner asks before its retry's search, which most
    often fails.
    """
    _check_endpoints(query)
    if numba is None:  # pragma: no cover - the interpreted kernel would be slower than A*
        return
    is_target = np.zeros(query.n_nodes, dtype=np.bool_)
    is_target[query.targets] = True
    order, found = _bfs(query, query.sources, is_target)
    if not found:
        raise _unreachable(len(order))


#: Stand-ins for the factored heuristic of a query without a base part (all nodes "tail").
_NO_BASE = {
    "h_orient": np.zeros(1),
    "keys": np.zeros((1, 3), dtype=np.int64),
    "one": np.zeros(1, dtype=np.bool_),
    "two": np.zeros(1, dtype=np.bool_),
    "tgt": np.zeros(1, dtype=np.bool_),
}


def _kernel_arrays(query: QueryGraph | JoinedQuery) -> tuple:
    """The kernel's graph and heuristic arguments for either kind of query."""
    if isinstance(query, JoinedQuery):
        b, hz = query.base, query.heuristic
        return (
            b.indptr,  # int32 or int64: numba compiles one kernel per index type
            b.indices,
            b.data.astype(np.float64, copy=False),
            query.tail_indptr,
            query.tail_indices,
            query.tail_data.astype(np.float64, copy=False),
            np.ascontiguousarray(query.h_tail, dtype=np.float64),
            hz.h_orient,
            hz.node_orient,
            hz.node_grasp,
            float(hz.gait_cost),
            hz.keys,
            hz.one,
            hz.two,
            hz.target_grasp,
        )
    a = query.adjacency
    no_nodes = np.zeros(0, dtype=a.indices.dtype)
    nb = _NO_BASE
    return (
        np.zeros(1, dtype=a.indptr.dtype),  # an empty base: every node is in the "tail"
        no_nodes,
        np.zeros(0),
        a.indptr,
        a.indices,
        a.data.astype(np.float64, copy=False),
        np.ascontiguousarray(query.h, dtype=np.float64),
        nb["h_orient"],
        no_nodes,
        no_nodes,
        0.0,
        nb["keys"],
        nb["one"],
        nb["two"],
        nb["tgt"],
    )


def astar(
    query: QueryGraph | JoinedQuery,
    time_limit: float | None = None,
    workspace: SearchWorkspace | None = None,
) -> SearchResult:
    """Optimal path by A* (compiled kernel; :func:`astar_csgraph` without numba).

    Parameters
    ----------
    query : QueryGraph or JoinedQuery
        A :class:`JoinedQuery` is searched in place (base graph and tail, factored
        heuristic); a :class:`QueryGraph` through its explicit arrays.
    time_limit : float, optional
        [s]; checked when the search ends (a search on our graphs takes milliseconds and
        is bounded by the graph size), except on the call that compiled the kernel.
    workspace : SearchWorkspace, optional
        Reusable per-node arrays (the planner keeps one); without it they are allocated.

    Raises
    ------
    NoPathError
        No source reaches a target.
    PlanningTimeoutError
        The search took longer than ``time_limit``.
    """
    if numba is None:  # pragma: no cover
        return astar_csgraph(query, time_limit, workspace)
    t0 = time.perf_counter()
    # The first search of an install compiles the kernel (seconds; numba caches the machine
    # code beside the module, so once per install and per change of this module): that is
    # not search time, and a cold demo must not end in TIMEOUT for it.
    compiled_before = len(_astar_kernel.signatures)
    _check_endpoints(query)
    g, pred, closed, terminal = (workspace or SearchWorkspace()).node_state(query.n_nodes)
    # Several targets may be one node (reached from two orientations): keep the cheapest.
    np.minimum.at(terminal, query.targets, query.target_cost)
    try:
        best, path, expanded = _astar_kernel(
            *_kernel_arrays(query),
            np.asarray(query.sources, dtype=np.int64),
            g,
            pred,
            closed,
            terminal,
        )
        best_terminal = terminal[path[-1]] if len(path) else np.inf
    finally:
        terminal[query.targets] = np.inf
    elapsed = time.perf_counter() - t0
    if len(path) == 0 or not np.isfinite(best):
        raise _unreachable(expanded)
    compiled_now = len(_astar_kernel.signatures) > compiled_before
    if time_limit is not None and elapsed > time_limit and not compiled_now:
        raise PlanningTimeoutError(
            f"search took {elapsed:.3g} s, over its time limit of {time_limit:.3g} s"
        )
    best_node = int(path[-1])
    target_index = int(
        np.flatnonzero((query.targets == best_node) & (query.target_cost == best_terminal))[0]
    )
    return SearchResult(
        cost=float(best),
        path=tuple(int(v) for v in path),
        target_index=target_index,
        nodes_expanded=int(expanded),
        passes=1,
        time_s=elapsed,
    )


def dijkstra_reference(query: QueryGraph) -> tuple[float, tuple[int, ...]]:
    """Plain multi-source Dijkstra on the true costs (no heuristic): the optimality oracle."""
    dist, pred, _ = dijkstra(
        query.adjacency,
        directed=True,
        indices=query.sources,
        return_predecessors=True,
        min_only=True,
    )
    total = dist[query.targets] + query.target_cost
    best = int(np.argmin(total)) if len(total) else -1
    if best < 0 or not np.isfinite(total[best]):
        raise NoPathError("the goal is not reachable from the start")
    return float(total[best]), _path_to(pred, int(query.targets[best]))
