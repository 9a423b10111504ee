"""A* (reduced-cost Dijkstra with a limit) against plain Dijkstra and networkx."""

import itertools

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from probe_planner.core.errors import NoPathError
from probe_planner.core.search import QueryGraph, astar, astar_csgraph, dijkstra_reference


def _random_query(rng: np.random.Generator, n: int = 400, degree: int = 6) -> QueryGraph:
    """Nodes in the plane; edge cost ≥ Euclidean length, so h = distance to goal is consistent."""
    xy = rng.uniform(0, 10, size=(n, 2))
    sources = rng.choice(n, size=3, replace=False)
    xy[sources] = xy[sources[0]]  # like the planner's start layer: one orientation, one h
    goal = rng.uniform(0, 10, size=2)
    src = np.repeat(np.arange(n), degree)
    dst = rng.integers(0, n, size=n * degree)
    keep = src != dst
    src, dst = src[keep], dst[keep]
    length = np.linalg.norm(xy[src] - xy[dst], axis=1)
    # Some zero-slack edges (cost == length: reduced cost exactly 0) and some detours.
    cost = length * np.where(rng.random(len(src)) < 0.3, 1.0, rng.uniform(1.0, 2.0, len(src)))
    a = sp.coo_matrix((cost, (src, dst)), shape=(n, n)).tocsr()
    a.sum_duplicates()
    h = np.linalg.norm(xy - goal, axis=1)
    targets = rng.choice(n, size=5, replace=False)
    target_cost = h[targets] * rng.uniform(1.0, 1.5, size=5)
    rows = np.repeat(np.arange(n), np.diff(a.indptr))
    return QueryGraph(
        adjacency=a,
        edge_src=rows,
        h=h,
        sources=sources,
        targets=targets,
        target_cost=target_cost,
    )


def _networkx_cost(q: QueryGraph) -> float:
    g = nx.DiGraph()
    coo = q.adjacency.tocoo()
    g.add_weighted_edges_from(
        zip(coo.row.tolist(), coo.col.tolist(), coo.data.tolist(), strict=True)
    )
    g.add_node("S")
    g.add_node("T")
    for s in q.sources:
        g.add_edge("S", int(s), weight=0.0)
    for t, c in zip(q.targets, q.target_cost, strict=True):
        g.add_edge(int(t), "T", weight=float(c))
    return nx.shortest_path_length(g, "S", "T", weight="weight")


@pytest.mark.parametrize("seed", range(25))
def test_astar_cost_equals_dijkstra_and_networkx(seed):
    rng = np.random.default_rng(seed)
    q = _random_query(rng)
    try:
        ref_cost, _ = dijkstra_reference(q)
    except NoPathError:
        with pytest.raises(NoPathError):
            astar(q)
        return
    res = astar(q)
    assert res.cost == pytest.approx(ref_cost, abs=1e-9)
    assert res.cost == pytest.approx(_networkx_cost(q), abs=1e-9)
    assert astar_csgraph(q).cost == pytest.approx(ref_cost, abs=1e-9)
    # The path is made of real edges, starts at a source, ends at the chosen target, and
    # its cost adds up.
    assert res.path[0] in set(q.sources.tolist())
    assert res.path[-1] == q.targets[res.target_index]
    walked = sum(q.adjacency[u, v] for u, v in zip(res.path[:-1], res.path[1:], strict=True))
    assert walked + q.target_cost[res.target_index] == pytest.approx(res.cost, abs=1e-9)


def test_astar_expands_fewer_nodes_than_dijkstra_on_a_grid():
    # A long grid with the goal near the sources: the heuristic must prune the far side.
    n = 200
    xy = np.stack(np.meshgrid(np.arange(n), np.arange(5), indexing="ij"), -1).reshape(-1, 2)
    idx = np.arange(len(xy)).reshape(n, 5)
    src = np.concatenate(
        [idx[:-1].ravel(), idx[1:].ravel(), idx[:, :-1].ravel(), idx[:, 1:].ravel()]
    )
    dst = np.concatenate(
        [idx[1:].ravel(), idx[:-1].ravel(), idx[:, 1:].ravel(), idx[:, :-1].ravel()]
    )
    a = sp.csr_matrix((np.ones(len(src)), (src, dst)), shape=(len(xy), len(xy)))
    goal = np.array([10.0, 2.0])
    h = np.abs(xy - goal).sum(axis=1)  # Manhattan: consistent on a unit grid
    rows = np.repeat(np.arange(len(xy)), np.diff(a.indptr))
    target = idx[10, 2]
    q = QueryGraph(a, rows, h, np.array([idx[0, 2]]), np.array([target]), np.array([0.0]))
    for search in (astar, astar_csgraph):
        res = search(q)
        assert res.cost == pytest.approx(10.0)
        assert res.nodes_expanded < len(xy) / 4


def test_unreachable_goal_raises_no_path():
    a = sp.csr_matrix((np.ones(2), (np.array([0, 1]), np.array([1, 0]))), shape=(4, 4))
    rows = np.array([0, 1])
    q = QueryGraph(a, rows, np.zeros(4), np.array([0]), np.array([3]), np.array([0.0]))
    with pytest.raises(NoPathError, match="not reachable"):
        astar(q)
    with pytest.raises(NoPathError, match="not reachable"):
        astar_csgraph(q)
    with pytest.raises(NoPathError):
        dijkstra_reference(q)


def test_no_sources_or_targets_raise_clear_errors():
    a = sp.csr_matrix((2, 2))
    q = QueryGraph(a, np.zeros(0, int), np.zeros(2), np.array([], int), np.array([1]), np.ones(1))
    with pytest.raises(NoPathError, match="start"):
        astar(q)
    q = QueryGraph(a, np.zeros(0, int), np.zeros(2), np.array([0]), np.array([], int), np.ones(0))
    with pytest.raises(NoPathError, match="goal"):
        astar(q)


def test_sources_with_different_heuristics_are_refused_by_the_csgraph_variant():
    a = sp.csr_matrix((3, 3))
    q = QueryGraph(
        a, np.zeros(0, int), np.array([0.0, 1.0, 0.0]), np.array([0, 1]), np.array([2]), np.zeros(1)
    )
    with pytest.raises(ValueError, match="same heuristic"):
        astar_csgraph(q)


def test_compiled_astar_handles_several_sources_with_different_heuristics():
    # The kernel itself needs no equal-h sources (the csgraph variant does).
    rng = np.random.default_rng(5)
    q = _random_query(rng)
    sources = np.array([0, 7, 99])  # three nodes in different places, so different h
    q2 = QueryGraph(q.adjacency, q.edge_src, q.h, sources, q.targets, q.target_cost)
    ref, _ = dijkstra_reference(q2)
    assert astar(q2).cost == pytest.approx(ref, abs=1e-9)


def test_a_reused_workspace_gives_the_same_answers_and_is_restored():
    from probe_planner.core.search import SearchWorkspace

    ws = SearchWorkspace()
    for seed in range(8):
        q = _random_query(np.random.default_rng(100 + seed))
        try:
            fresh = astar(q)
        except NoPathError:
            with pytest.raises(NoPathError):
                astar(q, workspace=ws)
            continue
        again = astar(q, workspace=ws)
        assert again.cost == fresh.cost and again.path == fresh.path
    g, pred, closed, terminal = ws.node_state(1)
    assert np.isinf(g).all() and (pred == -1).all() and not closed.any()
    assert np.isinf(terminal).all()


def _joined_query(rng: np.random.Generator):
    """A random base graph, a tail of 5 nodes with edges into it, and the factored
    heuristic (orientations and grasps drawn at random, target grasps among them)."""
    from probe_planner.core.grasp_catalogue import assignment_tables
    from probe_planner.core.search import GraphHeuristic, JoinedQuery

    base_q = _random_query(rng, n=300)
    n_base, n_tail = 300, 5
    M, G, n_c = 7, 40, 6
    keys = np.sort(rng.choice(4 * n_c, size=(G, 3)), axis=1).astype(np.int64)
    node_orient = rng.integers(0, M, n_base).astype(np.int32)
    node_grasp = rng.integers(0, G, n_base).astype(np.int32)
    one, two, tgt = assignment_tables(keys, rng.choice(G, 4, replace=False), n_c)
    # h_orient ≥ 0 and small against the costs: the test checks equal costs, not optimality
    # of a consistent heuristic, so the answer is compared with Dijkstra on the same graph.
    heuristic = GraphHeuristic(
        h_orient=np.zeros(M),
        node_orient=node_orient,
        node_grasp=node_grasp,
        gait_cost=0.0,
        keys=keys,
        one=one,
        two=two,
        target_grasp=tgt,
    )
    src = np.repeat(np.arange(n_tail), 4)
    dst = rng.integers(0, n_base + n_tail, size=len(src))
    key = np.unique(src * (n_base + n_tail) + dst)
    src, dst = np.divmod(key, n_base + n_tail)
    counts = np.bincount(src, minlength=n_tail)
    a = base_q.adjacency
    q = JoinedQuery(
        base=a,
        base_edge_src=base_q.edge_src,
        tail_indptr=np.concatenate([[0], np.cumsum(counts)]).astype(a.indptr.dtype),
        tail_indices=dst.astype(a.indices.dtype),
        tail_data=rng.uniform(0.0, 3.0, len(dst)),
        h_tail=np.zeros(n_tail),
        heuristic=heuristic,
        sources=np.array([n_base]),
        targets=base_q.targets,
        target_cost=base_q.target_cost,
    )
    return q


@pytest.mark.parametrize("seed", range(10))
def test_joined_query_searched_in_place_equals_its_explicit_graph(seed):
    """The kernel over base + tail (factored h) answers as Dijkstra and as the kernel over
    the materialised arrays."""
    q = _joined_query(np.random.default_rng(seed))
    assert q.adjacency.shape == (q.n_nodes, q.n_nodes)
    assert len(q.edge_src) == q.adjacency.nnz and len(q.h) == q.n_nodes
    try:
        ref, _ = dijkstra_reference(q)
    except NoPathError:
        with pytest.raises(NoPathError):
            astar(q)
        return
    in_place = astar(q)
    explicit = astar(q.explicit())
    assert in_place.cost == pytest.approx(ref, abs=1e-9)
    assert explicit.cost == pytest.approx(ref, abs=1e-9)
    assert in_place.path == explicit.path and in_place.path[0] == q.n_base


def test_factored_heuristic_values_follow_the_shared_assignments():
    """GraphHeuristic.values: h_orient of the node's orientation + g_g · (3 − s)."""
    from probe_planner.core.grasp_catalogue import shared_from_tables

    q = _joined_query(np.random.default_rng(0))
    hz = q.heuristic
    hz = type(hz)(**{**hz.__dict__, "h_orient": np.arange(7.0), "gait_cost": np.pi})
    shared = shared_from_tables(hz.keys, hz.one, hz.two, hz.target_grasp)
    assert set(np.unique(shared)) >= {1, 3}
    expected = np.arange(7.0)[hz.node_orient] + np.pi * (3 - shared[hz.node_grasp])
    np.testing.assert_array_equal(hz.values(), expected)


@pytest.mark.parametrize("seed", range(10))
def test_breadth_first_order_in_place_equals_scipy_on_the_explicit_graph(seed):
    """search.breadth_first_order (base CSR and tail read in place) gives the nodes and
    the order of scipy's breadth_first_order on the materialised graph, from a tail node
    and from a base node, zero-cost edges included."""
    from scipy.sparse.csgraph import breadth_first_order as scipy_bfs

    from probe_planner.core.search import breadth_first_order

    rng = np.random.default_rng(seed)
    q = _joined_query(rng)
    q = type(q)(
        **{**q.__dict__, "tail_data": np.where(rng.random(len(q.tail_data)) < 0.3, 0.0, 1.0)}
    )
    for source in (q.n_base, q.n_nodes - 1, int(rng.integers(q.n_base))):
        ref = scipy_bfs(q.adjacency, source, directed=True, return_predecessors=False)
        got = breadth_first_order(q, source)
        assert got.dtype == np.int64
        np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("seed", range(12))
def test_require_reachable_target_raises_exactly_what_an_exhausted_astar_raises(seed):
    """The breadth-first pre-check of the retry: NO_PATH with A*'s own message (its count
    of expanded nodes) when no target is reachable, nothing when one is."""
    from probe_planner.core.search import require_reachable_target

    rng = np.random.default_rng(seed)
    q = _joined_query(rng)
    if seed % 2:  # the tail's edges stay in the tail: the base's targets are unreachable
        n_tail = q.n_nodes - q.n_base
        inside = q.n_base + q.tail_indices % n_tail
        q = type(q)(**{**q.__dict__, "tail_indices": inside.astype(q.tail_indices.dtype)})
    try:
        astar(q)
    except NoPathError as exc:
        assert "reachable from the start" in str(exc)
        with pytest.raises(NoPathError) as pre:
            require_reachable_target(q)
        assert str(pre.value) == str(exc)
    else:
        assert seed % 2 == 0
        require_reachable_target(q)


def test_the_time_limit_spares_the_call_that_compiles_the_kernel(monkeypatch):
    # The first search of an install compiles the kernel for seconds: no TIMEOUT for that.
    from probe_planner.core import errors, search

    query = _random_query(np.random.default_rng(4))
    kernel = search._astar_kernel
    clock = itertools.count(0.0, 30.0)  # every reading 30 s later: a search "takes" 30 s
    monkeypatch.setattr(search.time, "perf_counter", lambda: next(clock))

    class Compiling:
        """The kernel, with a signature added by its first call (as numba's compile)."""

        def __init__(self) -> None:
            self.signatures: list[str] = []

        def __call__(self, *args):
            if not self.signatures:
                self.signatures.append("compiled")
            return kernel(*args)

    monkeypatch.setattr(search, "_astar_kernel", Compiling())
    assert search.astar(query, time_limit=10.0).cost > 0  # compiled in this call
    with pytest.raises(errors.PlanningTimeoutError, match="over its time limit of 10 s"):
        search.astar(query, time_limit=10.0)  # compiled before: the limit holds
