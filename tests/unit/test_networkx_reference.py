"""The benchmarks' networkx A* reference against scipy's Dijkstra on small query graphs."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from probe_planner.core.search import QueryGraph, dijkstra_reference
from probe_tools.networkx_astar import NetworkxAStar


def _query(targets: list[int], target_cost: list[float]) -> QueryGraph:
    # A chain 0 -> 1 -> 2 with unit costs; h = 0 is consistent for any non-negative costs.
    rows, cols, costs = np.array([0, 1]), np.array([1, 2]), np.array([1.0, 1.0])
    adjacency = sp.csr_matrix((costs, (rows, cols)), shape=(3, 3))
    edge_src = np.repeat(np.arange(3), np.diff(adjacency.indptr))
    return QueryGraph(
        adjacency=adjacency,
        edge_src=edge_src,
        h=np.zeros(3),
        sources=np.array([0]),
        targets=np.array(targets),
        target_cost=np.array(target_cost),
    )


@pytest.mark.parametrize("order", ["cheap_first", "cheap_last"])
def test_a_node_that_is_a_target_twice_keeps_its_cheapest_terminal_cost(order):
    # Node 2 reaches the goal at 0.5 or at 3.0 (a direct rotation and a way through the
    # retry's patch): the optimum is 1 + 1 + 0.5, whichever entry comes first.
    costs = [0.5, 3.0] if order == "cheap_first" else [3.0, 0.5]
    query = _query([2, 2, 1], [*costs, 4.0])
    reference, _ = dijkstra_reference(query)
    solver = NetworkxAStar(query.adjacency, query.edge_src)
    cost, _, _ = solver.solve(query)
    assert reference == pytest.approx(2.5)
    assert cost == pytest.approx(reference)
