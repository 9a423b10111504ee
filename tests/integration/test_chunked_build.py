"""The cam's graph built in pieces equals the graph built at once (real builds).

The cold build runs in chunks (probe_planner.core.parallel: the stability table, the
eligibility tables, the rotation and gait edges) on a thread pool: on 1 and on 3 threads,
with small chunks in every phase, it gives the same arrays bit for bit; and the gait edges
found in runs of whole orientations are those of one pass over all nodes. The pieces'
maths against one-pass oracles on small inputs is tests/unit/test_parallel_build.py and
tests/unit/test_graph_build.py.
"""

from __future__ import annotations

import numpy as np

from probe_planner.core import parallel, stability, stability_tables


def test_graph_is_the_same_on_one_or_several_workers(monkeypatch):
    """Stability table, nodes, rotation and gait edges, in chunks on 1 and on 3 threads."""
    from probe_common.probes import default_probe_set
    from probe_planner.core import eligibility, graph, transitions
    from probe_planner.core.objects import load_bundled
    from probe_planner.core.params import PlannerParams
    from probe_planner.core.planner import Planner

    # Small chunks everywhere, so that every phase has several of them.
    monkeypatch.setattr(stability, "TRIPLE_CHUNK", 256)
    monkeypatch.setattr(graph, "_CANDIDATE_CHUNK", 5_000)
    monkeypatch.setattr(graph, "_ELIGIBLE_BLOCK", 3)
    monkeypatch.setattr(transitions, "_GAIT_CHUNK", 2_000)
    graphs = []
    for workers in ("1", "3"):
        monkeypatch.setenv(parallel.WORKERS_ENV, workers)
        calls = []
        real = parallel.map_chunks

        def spy(fn, chunks, workers=None, _real=real, _calls=calls):
            out = _real(fn, chunks, workers)
            _calls.append(len(out))
            return out

        for module in (stability, stability_tables, graph, transitions, eligibility):
            monkeypatch.setattr(module, "map_chunks", spy)
        planner = Planner(load_bundled("cam"), default_probe_set(), PlannerParams(generations=2))
        assert sum(n > 1 for n in calls) >= 4  # every phase went through the pool in pieces
        graphs.append(planner.graph)
    a, b = graphs
    assert a.n_nodes > 10_000 and a.adjacency.nnz > 50_000
    for name in ("node_orient", "node_grasp", "edge_src"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for name in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(a.adjacency, name), getattr(b.adjacency, name))
    np.testing.assert_array_equal(a.cell.stability.quality, b.cell.stability.quality)
    np.testing.assert_array_equal(a.cell.pulloff, b.cell.pulloff)


def test_gait_pairs_in_runs_equal_gait_pairs_at_once(monkeypatch):
    """Runs of whole orientations give the same gait edges as one pass over all nodes."""
    from probe_common.probes import default_probe_set
    from probe_planner.core import transitions
    from probe_planner.core.eligibility import accessible_contacts, cones_free_static
    from probe_planner.core.objects import load_bundled
    from probe_planner.core.params import PlannerParams
    from probe_planner.core.planner import Planner

    planner = Planner(load_bundled("cam"), default_probe_set(), PlannerParams(generations=2))
    g, cell, cat = planner.graph, planner.cell, planner.catalogue
    R = g.orientations.matrices
    free = cones_free_static(cell, R, accessible_contacts(cell, R))
    # Shuffled nodes: runs must not rely on the input being sorted by orientation.
    perm = np.random.default_rng(0).permutation(g.n_nodes)
    orient, grasp = g.node_orient[perm], g.node_grasp[perm]
    once = transitions.gait_pairs(cell, cat, orient, grasp, free)
    monkeypatch.setattr(transitions, "_GAIT_CHUNK", 500)
    runs = transitions.gait_pairs(cell, cat, orient, grasp, free)
    assert len(once[0]) > 1000 and g.n_nodes > 10 * 500  # several runs, many edges
    assert set(zip(*once, strict=True)) == set(zip(*runs, strict=True))
    assert len(once[0]) == len(runs[0])
