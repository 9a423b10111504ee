"""Unit tests of the graph assembly helpers (probe_planner.core.graph) against dense oracles.

(The gait edges of a real graph found in runs against one pass over all nodes:
tests/integration/test_chunked_build.py.)
"""

from __future__ import annotations

import numpy as np
import pytest

from probe_planner.core.graph import _common_nodes


@pytest.mark.parametrize("seed", range(5))
def test_common_nodes_equals_the_dense_intersection(seed):
    rng = np.random.default_rng(seed)
    n_orient, n_grasps = int(rng.integers(2, 30)), int(rng.integers(1, 200))
    elig = rng.random((n_orient, n_grasps)) < rng.uniform(0.0, 0.6)
    node_orient, node_grasp = np.nonzero(elig)
    node_keys = node_orient.astype(np.int64) * n_grasps + node_grasp
    orient_start = np.searchsorted(node_orient, np.arange(n_orient + 1))
    pairs = rng.integers(0, n_orient, size=(int(rng.integers(1, 60)), 2))
    ei, ej = pairs[:, 0], pairs[:, 1]
    lo, hi = 0, len(ei)
    if hi > 2:
        lo = int(rng.integers(0, hi // 2))
    e, src, dst = _common_nodes(node_keys, orient_start, n_grasps, ei, ej, lo, hi)
    dense_e, dense_g = np.nonzero(elig[ei[lo:hi]] & elig[ej[lo:hi]])
    expected = sorted(zip((dense_e + lo).tolist(), dense_g.tolist(), strict=True))
    assert sorted(zip(e.tolist(), node_grasp[src].tolist(), strict=True)) == expected
    # src and dst are the node ids of the same grasp at the two ends.
    np.testing.assert_array_equal(node_orient[src], ei[e])
    np.testing.assert_array_equal(node_orient[dst], ej[e])
    np.testing.assert_array_equal(node_grasp[src], node_grasp[dst])


def test_common_nodes_of_an_empty_graph():
    e, src, dst = _common_nodes(
        np.zeros(0, dtype=np.int64), np.zeros(4, dtype=np.int64), 7, np.array([0, 1]),
        np.array([2, 0]), 0, 2,
    )  # fmt: skip
    assert len(e) == len(src) == len(dst) == 0


@pytest.mark.parametrize("seed", range(3))
def test_assemble_equals_a_lexicographic_sort(seed):
    """COO → CSR with sorted rows is the CSR of the (src, dst)-sorted edge list."""
    import scipy.sparse as sp

    from probe_planner.core.graph import _assemble

    rng = np.random.default_rng(seed)
    n = 300
    pairs = rng.choice(n * n, size=2000, replace=False)  # distinct (src, dst)
    src, dst = np.divmod(pairs, n)
    rot, gait = slice(0, 1500), slice(1500, None)
    cost = rng.uniform(0.1, 1.0, 1500)
    adjacency, edge_src = _assemble(n, src[rot], dst[rot], cost, src[gait], dst[gait], 3.0)
    all_cost = np.r_[cost, np.full(500, 3.0)]
    order = np.lexsort((dst, src))
    assert np.array_equal(adjacency.indices, dst[order])
    assert np.array_equal(adjacency.data, all_cost[order])
    assert np.array_equal(edge_src, src[order])
    dense = np.zeros((n, n))
    dense[src, dst] = all_cost
    assert np.array_equal(adjacency.toarray(), dense)
    assert isinstance(adjacency, sp.csr_matrix) and adjacency.has_sorted_indices
