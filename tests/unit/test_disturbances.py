"""Disturbance profiles of the simulated driver (pure): the physics against oracles.

The friction-cone test against a brute-force angle to the sampled cone surface, the grasp
fit against scipy's Kabsch fit, shipped and bad profiles, and a re-seat keeping the true
pose (the grasp fit counted once). The driver run over a planned plan with these
disturbances (``ideal`` as a no-op, seeds, slips, a part lost, a re-seat refused by an
ideal driver) is tests/integration/test_disturbed_driver.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probe_driver.errors import DriverConfigError
from probe_driver_sim.disturbances import (
    PROFILE_NAMES,
    DisturbanceProfile,
    Disturbances,
    ScheduledSlip,
    cone_excess,
    grasp_fit,
    load_profile,
)


def _cone_excess_brute_force(force, normal, mu, samples=20000):
    """Signed angle from ``force`` to the cone surface, from densely sampled generators."""
    n = normal / np.linalg.norm(normal)
    t1 = np.cross(n, [1.0, 0.0, 0.0])
    if np.linalg.norm(t1) < 1e-6:
        t1 = np.cross(n, [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    alpha = math.atan(mu)
    phi = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
    gens = math.cos(alpha) * -n + math.sin(alpha) * (
        np.outer(np.cos(phi), t1) + np.outer(np.sin(phi), t2)
    )
    f = force / np.linalg.norm(force)
    to_surface = float(np.min(np.arccos(np.clip(gens @ f, -1, 1))))
    inside = math.acos(np.clip(f @ -n, -1, 1)) <= alpha
    return -to_surface if inside else to_surface


def test_cone_excess_matches_the_sampled_cone_surface():
    rng = np.random.default_rng(0)
    for _ in range(200):
        normal = rng.normal(size=3)
        force = rng.normal(size=3) * rng.uniform(0.01, 1.0)
        mu = rng.uniform(0.1, 1.0)
        got = cone_excess(force, normal / np.linalg.norm(normal), mu)
        want = _cone_excess_brute_force(force, normal, mu)
        assert got == pytest.approx(want, abs=1e-3)
        # the slip criterion (outside by more than a margin) agrees wherever it is not a tie
        margin = math.radians(2.0)
        if abs(want - margin) > 1e-3:
            assert (got > margin) == (want > margin)


def test_cone_excess_of_a_zero_force_and_a_pure_push():
    assert cone_excess([0, 0, 0], [0, 0, 1], 0.5) == pytest.approx(-math.atan(0.5))
    assert cone_excess([0, 0, -1], [0, 0, 1], 0.5) == pytest.approx(-math.atan(0.5))
    assert cone_excess([0, 0, 1], [0, 0, 1], 0.5) == pytest.approx(math.pi - math.atan(0.5))


def test_grasp_fit_without_ridge_is_the_kabsch_fit_to_first_order():
    rng = np.random.default_rng(1)
    for _ in range(20):
        points = rng.normal(scale=150.0, size=(3, 3))
        errors = rng.normal(scale=0.05, size=(3, 3))
        rotvec, t = grasp_fit(points, errors, ridge=0.0)
        c = points.mean(axis=0)
        kabsch, _ = Rotation.align_vectors(points + errors - (c + errors.mean(0)), points - c)
        assert np.linalg.norm(rotvec - kabsch.as_rotvec()) < 0.02 * np.linalg.norm(rotvec)
        assert np.allclose(t, errors.mean(axis=0))


def test_grasp_fit_ridge_keeps_a_nearly_collinear_grasp_from_amplifying_errors():
    points = np.array([[-150.0, 0, 0], [0.0, 0.5, 0], [150.0, 0, 0]])  # nearly collinear
    errors = np.array([[0, 0, 0.0], [0, 0, 1.0], [0, 0, 0.0]])
    plain, _ = grasp_fit(points, errors, ridge=0.0)
    ridged, _ = grasp_fit(points, errors)
    assert np.linalg.norm(plain) > math.radians(10)  # 1 µm over 0.5 µm: a huge turn
    assert np.linalg.norm(ridged) < math.radians(0.5)


def test_shipped_profiles_load_and_only_ideal_is_ideal():
    for name in PROFILE_NAMES:
        profile = load_profile(name)
        assert profile.name == name
        assert profile.is_ideal == (name == "ideal")
    assert DisturbanceProfile() == load_profile("ideal")
    realistic, harsh = load_profile("realistic"), load_profile("harsh")
    assert harsh.slip_rate_per_s > realistic.slip_rate_per_s > 0
    assert harsh.vision_noise_deg > realistic.vision_noise_deg > 0


def test_bad_profiles_are_refused_with_the_name(tmp_path):
    with pytest.raises(DriverConfigError, match="unknown disturbance profile 'windy'"):
        load_profile("windy")
    bad = tmp_path / "bad.yaml"
    bad.write_text("slip_rate_per_s: -1\n")
    with pytest.raises(DriverConfigError, match="slip_rate_per_s must be finite and >= 0"):
        load_profile(bad)
    bad.write_text("slip_rate: 1\n")
    with pytest.raises(DriverConfigError, match=r"unknown disturbance setting.*slip_rate"):
        load_profile(bad)
    with pytest.raises(DriverConfigError, match="STEP:PROGRESS:ANGLE_DEG"):
        ScheduledSlip.parse("3-0.5")
    assert ScheduledSlip.parse("3:0.5:-6:2") == ScheduledSlip(3, 0.5, -6.0, 2)


def test_a_re_seat_keeps_the_true_pose_and_counts_the_grasp_fit_once():
    from probe_common.rotations import object_points_world
    from probe_driver.plan_records import DriverState
    from probe_driver.trajectory import static_sample

    dist = Disturbances(
        DisturbanceProfile(name="tips", tip_calibration_um=2.0), np.random.default_rng(0)
    )
    points = np.array([[150.0, 0, 0], [-80.0, 120, 0], [-80.0, -120, 30], [0, 0, 0]])
    grasp = (1, 2, 3, 0)
    q0 = Rotation.from_rotvec([0.2, -0.1, 0.3]).as_quat()

    def true_orientation(q):
        tips = object_points_world(np.zeros(3), q, points)
        state = DriverState(tips, np.zeros(3), q, grasp)
        real, _ = dist.apply(
            static_sample(state), plan=None, trajectory=None, tau=0.0, dtau=0.0, grasp=grasp
        )
        return real.object_orientation

    q_true = true_orientation(q0)
    fit_angle = (Rotation.from_quat(q0).inv() * Rotation.from_quat(q_true)).magnitude()
    assert fit_angle > math.radians(0.05)  # the tips' errors turn the part
    dist.rebase(q_true)  # a plan made from the true pose, the grasp re-seated on it
    q_after = true_orientation(q_true)
    moved = (Rotation.from_quat(q_true).inv() * Rotation.from_quat(q_after)).magnitude()
    assert moved < 0.02 * fit_angle  # the part stays where it is (not turned by the fit again)
