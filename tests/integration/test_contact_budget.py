"""The contact budget that follows the shape: a split graph is built again on more contacts
(``Planner(adaptive_contacts=True)``, docs/objects-and-contacts.md, "The contact budget").

The corpus' seed-0 spring is the case: its 37 contacts at 0.10 R give a graph whose
largest strongly connected component holds 4 % of the nodes, and half of its Haar pairs
end in GOAL_UNREACHABLE; 66 contacts at 0.06 R join it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from probe_common.probes import default_probe_set
from probe_planner.analysis.reach import haar_pairs
from probe_planner.core import graph_cache
from probe_planner.core.errors import NoPathError
from probe_planner.core.objects import load_bundled
from probe_planner.core.plan import plan_to_json
from probe_planner.core.planner import (
    DENSE_CONTACTS_FACTOR,
    SPLIT_SCC_SHARE,
    Planner,
)
from probe_planner.core.request import PlanRequest
from probe_tools import parts


@pytest.fixture(scope="module")
def spring(tmp_path_factory):
    return parts.part_object(parts.make_part("spring", 0), tmp_path_factory.mktemp("parts"))


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("graph-cache")


def test_a_split_graph_is_built_again_on_more_contacts(spring, cache, plan_checker):
    fixed = Planner(spring, default_probe_set(), cache_dir=cache, adaptive_contacts=False)
    assert not fixed.contacts_densified and fixed.contacts.n == 37
    assert fixed.graph.largest_scc_nodes < SPLIT_SCC_SHARE * fixed.graph.n_nodes

    lines: list[str] = []
    planner = Planner(spring, default_probe_set(), cache_dir=cache, progress=lines.append)
    assert planner.contacts_densified
    assert planner.contacts.n == round(DENSE_CONTACTS_FACTOR * planner.params.n_contacts)
    assert planner.graph.largest_scc_nodes > fixed.graph.largest_scc_nodes
    assert any("is split" in line and "trying 66 contacts" in line for line in lines)
    assert planner.graph.stats.contacts == planner.contacts.n

    # A pair the 37-contact graph cannot join (its start and goal in different pieces) is
    # planned on the denser one, and the plan passes the independent checker.
    start, goal = haar_pairs(10, np.random.default_rng(0))[2]
    request = PlanRequest(start_orientation=tuple(start), goal_orientation=tuple(goal))
    with pytest.raises(NoPathError):
        fixed.plan(request)
    plan = planner.plan(request)
    plan_checker(json.loads(plan_to_json(plan)))
    assert len(json.loads(plan_to_json(plan))["contacts"]) == planner.contacts.n

    # Both graphs are cached: a reload makes the same choice from the files, building none.
    lines.clear()
    again = Planner(spring, default_probe_set(), cache_dir=cache, progress=lines.append)
    assert again.contacts_densified
    np.testing.assert_array_equal(again.contacts.points, planner.contacts.points)
    assert again.graph.stats.from_cache and again.graph.n_nodes == planner.graph.n_nodes
    assert sum("graph loaded from cache" in line for line in lines) == 2
    assert not any("graph built" in line for line in lines)


def test_a_connected_graph_keeps_its_budget(tmp_path):
    # The bundled L-part has the smallest share of the parts that plan every pair (12 %):
    # above the threshold, so it is not touched.
    planner = Planner(load_bundled("lpart"), default_probe_set(), cache_dir=tmp_path)
    assert not planner.contacts_densified and planner.contacts.n == 44
    share = planner.graph.largest_scc_nodes / planner.graph.n_nodes
    assert SPLIT_SCC_SHARE < share < 0.2


def test_the_component_size_is_stored_with_the_graph(spring, cache):
    planner = Planner(spring, default_probe_set(), cache_dir=cache, adaptive_contacts=False)
    (path,) = [
        p
        for p in cache.glob("graph-*.npz")
        if np.load(p)["node_orient"].shape[0] == planner.graph.n_nodes
    ]
    with np.load(path) as z:
        stored = int(z["largest_scc"])
    assert stored == planner.graph.largest_scc_nodes
    # Recomputed from the adjacency (a file written before the size was stored).
    loaded = graph_cache.load_graph(path, planner.graph.cell.spec)
    del loaded.__dict__["largest_scc_nodes"]
    assert loaded.largest_scc_nodes == stored


def test_a_graph_with_holes_is_built_again_too(monkeypatch, tmp_path):
    # Holes: orientations at which no grasp is a node (the corpus' scan: 9 % of them). A
    # small graph stands in, with the coverage threshold raised above anything reachable.
    from probe_planner.core import planner as planner_mod
    from probe_planner.core.params import PlannerParams

    monkeypatch.setattr(planner_mod, "SPLIT_SCC_SHARE", 0.0)
    params = PlannerParams(generations=2)
    base = Planner(load_bundled("lpart"), default_probe_set(), params, adaptive_contacts=False)
    g = base.graph
    assert g.orientation_coverage == len(np.unique(g.node_orient)) / g.orientations.n_orientations
    monkeypatch.setattr(planner_mod, "MIN_ORIENTATION_COVERAGE", 1.01)
    lines: list[str] = []
    planner = Planner(load_bundled("lpart"), default_probe_set(), params, progress=lines.append)
    assert any("has holes" in line and "trying 66 contacts" in line for line in lines)
    assert planner.contacts.n == 66
    assert planner.contacts_densified == (
        planner.graph.largest_scc_nodes > base.graph.largest_scc_nodes
    )
