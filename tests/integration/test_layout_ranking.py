"""Reach measured by the planner and probe layouts ranked by it (real graphs).

``measure_reach`` records what a small cam planner says of random start–goal pairs,
``rank_layouts`` orders candidate layouts by the pairs solved, and ``probe-layout`` ranks
two candidates and writes the best as a loadable layout. The candidates, the pairs and the
command line's refusals are tested in tests/unit/test_layouts.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from probe_common.probes import default_probe_set, load_probe_set
from probe_planner.analysis.layouts import candidate_layouts, rank_layouts
from probe_planner.analysis.reach import haar_pairs, measure_reach
from probe_planner.cli import layout as layout_cli
from probe_planner.core.errors import InvalidRequestError
from probe_planner.core.objects import load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.planner import Planner


@pytest.fixture(scope="module")
def small_planner(tmp_path_factory):
    params = PlannerParams(n_contacts=24, generations=4)
    return Planner(
        load_bundled("cam"), default_probe_set(), params, cache_dir=tmp_path_factory.mktemp("c")
    )


def test_measure_reach_records_what_the_planner_says(small_planner):
    pairs = haar_pairs(6, np.random.default_rng(1))
    reach = measure_reach(small_planner, pairs, keep_plans=True)
    assert reach.pairs == 6 and len(reach.times()) == 6
    for outcome, (q_s, q_g) in zip(reach.outcomes, pairs, strict=True):
        np.testing.assert_array_equal(outcome.start, q_s)
        assert outcome.start_graspable == (len(small_planner.eligible_at(q_s)) > 0)
        assert outcome.goal_graspable == (len(small_planner.eligible_at(q_g)) > 0)
        if outcome.solved:
            assert outcome.plan is not None and outcome.cost == outcome.plan.cost_total
        else:
            assert outcome.plan is None and math.isnan(outcome.cost) and outcome.message
            assert outcome.necessary or outcome.kind.endswith("UNGRASPABLE")
    assert reach.solved == reach.kinds["SOLVED"] == len(reach.costs())
    assert reach.rate == reach.solved / 6
    with pytest.raises(InvalidRequestError, match="shape"):
        measure_reach(small_planner, pairs[:, 0])


def test_rank_layouts_orders_by_solved_pairs(tmp_path):
    cands = {c.name: c for c in candidate_layouts()}
    pairs = haar_pairs(3, np.random.default_rng(2))
    scores = rank_layouts(
        load_bundled("cam"),
        default_probe_set(),
        PlannerParams(n_contacts=20, generations=4),
        pairs,
        candidates=(cands["tetrahedral"], cands["square"]),
        cache_dir=tmp_path,
    )
    assert {s.candidate.name for s in scores} == {"tetrahedral", "square"}
    keys = [s.sort_key() for s in scores]
    assert keys == sorted(keys)


def test_probe_layout_cli_ranks_and_writes_a_loadable_layout(tmp_path, capsys):
    out = tmp_path / "layout.yaml"
    argv = ["--object", "cam", "--pairs", "2", "--contacts", "20", "--candidates"]
    argv += ["square,crown-15", "--cache-dir", str(tmp_path / "cache"), "--output", str(out)]
    assert layout_cli.main([*argv, "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "rank" in text and "square" in text and "crown-15" in text and "best for cam" in text
    probes = load_probe_set(out)
    best = text.split("best for cam: ")[1].split(" ")[0]
    np.testing.assert_allclose(
        probes.axes_world, {c.name: c for c in candidate_layouts()}[best].axes_world, atol=1e-12
    )
    assert out.read_text().startswith(f"# Probe layout '{best}'")
