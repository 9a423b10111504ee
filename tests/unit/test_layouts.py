"""Candidate probe layouts, reach measurement and the ``probe-layout`` tool."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probe_common.probes import default_probe_set, load_probe_set
from probe_planner.analysis.layouts import (
    DEFAULT_LAYOUT,
    candidate_layouts,
    probe_set_with_axes,
    rank_layouts,
)
from probe_planner.analysis.reach import haar_pairs, measure_reach
from probe_planner.cli import layout as layout_cli
from probe_planner.core.errors import ConfigError, InvalidRequestError
from probe_planner.core.objects import load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.planner import Planner


def test_candidates_are_valid_distinct_and_include_the_default():
    template = default_probe_set()
    names = [c.name for c in candidate_layouts()]
    assert len(names) == len(set(names)) and DEFAULT_LAYOUT in names
    gram = set()
    for cand in candidate_layouts():
        probes = probe_set_with_axes(template, cand.axes_world)  # passes the 65° rule
        np.testing.assert_allclose(np.linalg.norm(probes.axes_world, axis=1), 1.0)
        # Only the angles between the axes matter: no two candidates are the same layout.
        key = tuple(np.round(np.sort((probes.axes_world @ probes.axes_world.T).ravel()), 6))
        assert key not in gram, cand.name
        gram.add(key)
    default = {c.name: c for c in candidate_layouts()}[DEFAULT_LAYOUT]
    np.testing.assert_allclose(default.axes_world, template.axes_world, atol=1e-12)


def test_probe_set_with_axes_keeps_every_other_setting():
    template = default_probe_set()
    tetra = {c.name: c for c in candidate_layouts()}["tetrahedral"]
    probes = probe_set_with_axes(template, tetra.axes_world * 3.0)  # normalised
    for a, b in zip(probes, template, strict=True):
        assert (a.half_angle, a.length, a.max_speed) == (b.half_angle, b.length, b.max_speed)
        np.testing.assert_array_equal(a.stage_min, b.stage_min)
    angles = np.degrees(np.arccos(np.clip(probes.axes_world @ probes.axes_world.T, -1, 1)))
    np.testing.assert_allclose(angles[~np.eye(4, dtype=bool)], 109.4712206, atol=1e-6)
    with pytest.raises(ConfigError, match="shape"):
        probe_set_with_axes(template, np.eye(3))
    with pytest.raises(ConfigError, match="apart"):
        probe_set_with_axes(template, [[1, 0, 0], [1, 0.1, 0], [-1, 0, 0], [0, -1, 0]])


def test_haar_pairs_are_seeded_unit_and_uniform():
    a = haar_pairs(500, np.random.default_rng(3))
    b = haar_pairs(500, np.random.default_rng(3))
    assert a.shape == (500, 2, 4)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(np.linalg.norm(a, axis=-1), 1.0, atol=1e-12)
    # Haar: P(angle ≤ θ) = (θ − sin θ)/π; at θ = 2π/3 that is 0.391.
    angles = Rotation.from_quat(a.reshape(-1, 4)).magnitude()
    assert abs(np.mean(angles <= 2 * math.pi / 3) - 0.391) < 0.04
    with pytest.raises(InvalidRequestError, match="n must"):
        haar_pairs(0, np.random.default_rng(0))
    with pytest.raises(InvalidRequestError, match="Generator"):
        haar_pairs(3, 0)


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


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--object", "cam", "--candidates", "pentagon"], "unknown layout"),
        (["--object", "no-such-part"], "UNKNOWN_OBJECT"),
        (["--object", "cam", "--pairs", "0"], "--pairs must be"),
    ],
)
def test_probe_layout_cli_refuses_bad_input_in_one_line(argv, match, capsys):
    assert layout_cli.main([*argv, "--quiet", "--no-cache"]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err
