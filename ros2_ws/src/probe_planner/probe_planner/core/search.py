"""A* on the manipulation graph, run as Dijkstra on reduced costs in compiled code.

With a consistent heuristic ``h``, A* expands nodes in the order of Dijkstra's algorithm on
the reduced costs ``c'(u, v) = c(u, v) − h(u) + h(v) ≥ 0``, and the two return the same
optimal path (``d(v) = d'(v) + h(s) − h(v)`` for every source ``s`` with ``h(s)`` equal for
all sources). Our heuristic — the geodesic angle from a node's orientation to the goal —
is consistent: a rotation edge of angle θ joins orientations whose geodesic distance is θ,
so ``|h(u) − h(v)| ≤ θ`` (triangle inequality on SO(3)); a gait edge keeps the orientation,
so ``h(u) = h(v)`` and ``c' = g_g ≥ 0``.

We therefore reweight the CSR cost array in one vectorised pass and hand it to
``scipy.sparse.csgraph.dijkstra`` with a distance ``limit``: nodes whose reduced distance
exceeds the limit are never expanded, exactly as A* never expands nodes with
``f = g + h`` above the optimum. The limit starts small and doubles until a target is
settled, so the work stays close to what A* with a perfect tie-break would do while the
inner loop runs at C speed.

Targets carry a terminal cost (the checked rotation into the goal orientation, design §2);
the terminal cost of a target ``v`` is at least ``h(v)``, so its reduced terminal cost
``t(v) − h(v)`` is ≥ 0 and the stopping rule stays exact: once the best settled
``d'(v) + t(v) − h(v)`` is ≤ limit, no unsettled target can beat it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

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
    """Reusable scratch arrays for :func:`astar` (avoids two large allocations per query).

    Not thread-safe: one search at a time per workspace.
    """

    def __init__(self) -> None:
        self._a = np.zeros(0)
        self._b = np.zeros(0)

    def arrays(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Two float64 arrays of length ``n`` (contents undefined)."""
        if len(self._a) < n:
            grow = int(n * 1.1) + 1024
            self._a, self._b = np.empty(grow), np.empty(grow)
        return self._a[:n], self._b[:n]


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


def astar(
    query: QueryGraph,
    time_limit: float | None = None,
    workspace: SearchWorkspace | None = None,
) -> SearchResult:
    """Optimal path by A* (reduced-cost Dijkstra with an increasing distance limit).

    Raises
    ------
    NoPathError
        No source reaches a target.
    PlanningTimeoutError
        ``time_limit`` [s] elapsed between two passes.
    """
    t0 = time.perf_counter()
    if len(query.sources) == 0:
        raise NoPathError("no eligible grasp at the start orientation")
    if len(query.targets) == 0:
        raise NoPathError("no sampled orientation near the goal can be rotated into it")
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
            raise NoPathError(
                f"the goal is not reachable: the {reached} nodes reachable from the start "
                "include no node that can rotate into the goal"
            )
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
