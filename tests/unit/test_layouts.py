"""Candidate probe layouts, the reach benchmark's pairs and ``probe-layout``'s refusals.

(Reach measured by a planner, layouts ranked by it and the command's ranking:
tests/integration/test_layout_ranking.py.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probe_common.probes import default_probe_set
from probe_planner.analysis.layouts import (
    DEFAULT_LAYOUT,
    candidate_layouts,
    probe_set_with_axes,
)
from probe_planner.analysis.reach import haar_pairs
from probe_planner.cli import layout as layout_cli
from probe_planner.core.errors import ConfigError, InvalidRequestError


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
