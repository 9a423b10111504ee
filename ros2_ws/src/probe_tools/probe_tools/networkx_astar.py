"""networkx A* on the planner's query graph: the reference the benchmarks time ours against."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import scipy.sparse as sp

from probe_planner.core.search import QueryGraph


class NetworkxAStar:
    """networkx A* on the same explicit graph (what a Python user would write).

    The base graph becomes an ``nx.DiGraph`` once (``convert_s``). Per query, the query
    graph's extra rows (the start layer), a super-source joined at cost 0 to every source
    and a super-sink joined from every target at its terminal cost are added, searched with
    ``nx.astar_path`` and the heuristic ``q.h`` (0 at the sink, h(sources) at the
    super-source: both keep it consistent), then removed again. Only ``nx.astar_path`` is
    timed as the query; the augmentation time is reported apart.

    Parameters
    ----------
    adjacency : scipy.sparse.csr_matrix, shape (n, n)
        Base graph edge costs [rad].
    edge_src : ndarray of int, shape (E,)
        Source node of each stored entry (CSR order).
    """

    def __init__(self, adjacency: sp.csr_matrix, edge_src: np.ndarray) -> None:
        import networkx as nx

        self._nx = nx
        t0 = time.perf_counter()
        self.n_base = adjacency.shape[0]
        self.nnz_base = adjacency.nnz
        g = nx.DiGraph()
        g.add_nodes_from(range(self.n_base))
        g.add_weighted_edges_from(
            zip(edge_src.tolist(), adjacency.indices.tolist(), adjacency.data.tolist(), strict=True)
        )
        self.graph = g
        self.convert_s = time.perf_counter() - t0

    def solve(self, q: QueryGraph) -> tuple[float, float, float]:
        """Optimal cost [rad] (inf if none), search time [s], augmentation time [s]."""
        nx = self._nx
        g = self.graph
        a = q.adjacency
        n_total = a.shape[0]
        if a.indptr[self.n_base] != self.nnz_base:
            raise RuntimeError("query graph does not extend the base graph row-wise")
        t0 = time.perf_counter()
        lo = int(a.indptr[self.n_base])
        src, s, t = q.edge_src[lo:], n_total, n_total + 1
        g.add_weighted_edges_from(
            zip(src.tolist(), a.indices[lo:].tolist(), a.data[lo:].tolist(), strict=True)
        )
        g.add_weighted_edges_from((s, int(v), 0.0) for v in q.sources)
        # A node can be a target more than once (a direct rotation into the goal and a
        # way through the retry's local patch): a DiGraph keeps one weight per edge, the
        # last added, so keep each target's cheapest terminal cost explicitly.
        order = np.lexsort((q.target_cost, q.targets))
        tgt, first = np.unique(q.targets[order], return_index=True)
        g.add_weighted_edges_from(
            (int(v), t, float(c)) for v, c in zip(tgt, q.target_cost[order][first], strict=True)
        )
        g.add_node(s)
        g.add_node(t)
        h_list = q.h.tolist()
        h_list.append(float(q.h[q.sources[0]]) if len(q.sources) else 0.0)
        h_list.append(0.0)
        prepare_s = time.perf_counter() - t0

        def heuristic(u: int, _target: int) -> float:
            return h_list[u]

        t0 = time.perf_counter()
        try:
            path = nx.astar_path(g, s, t, heuristic=heuristic, weight="weight")
            cost = float(sum(g[u][v]["weight"] for u, v in itertools.pairwise(path)))
        except nx.NetworkXNoPath:
            cost = math.inf
        search_s = time.perf_counter() - t0
        g.remove_nodes_from(range(self.n_base, n_total + 2))
        return cost, search_s, prepare_s
