"""Disturbance profiles of the simulated driver (pure): the physics against oracles.

The friction-cone test against a brute-force angle to the sampled cone surface, the grasp
fit against scipy's Kabsch fit, seeded reproducibility, ``ideal`` as a no-op, a part lost
failing the execution with its reason, and the re-seat of a grasp on a plan made from the
true pose (refused by an ideal driver).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probe_common.execution import ExecutionState
from probe_driver.errors import DriverConfigError
from probe_driver.stages import home_tips_world
from probe_driver_sim.disturbances import (
    PROFILE_NAMES,
    DisturbanceProfile,
    Disturbances,
    ScheduledSlip,
    cone_excess,
    grasp_fit,
    load_profile,
)
from probe_driver_sim.driver import SimulatedDriver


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


def _run(plan, stages, disturbances, period=0.01):
    driver = SimulatedDriver(
        stages, home_tips_world(stages, (0, 0, 0), 1000.0), period, disturbances=disturbances
    )
    status = driver.execute(plan, 0.0)
    assert status.state == ExecutionState.EXECUTING, status.message
    ticks, t = [], 0.0
    while True:
        t += period
        tick = driver.tick(t)
        ticks.append(tick)
        if tick.status.state != ExecutionState.EXECUTING:
            return driver, ticks


def test_ideal_disturbances_leave_every_sample_exactly_nominal(cam_driver_plan, stages):
    nominal = _run(cam_driver_plan, stages, None)[1]
    ideal = _run(
        cam_driver_plan, stages, Disturbances(DisturbanceProfile(), np.random.default_rng(0))
    )[1]
    assert len(ideal) == len(nominal)
    for a, b in zip(ideal, nominal, strict=True):
        assert np.array_equal(a.sample.tips_world, b.sample.tips_world)
        assert np.allclose(a.sample.object_orientation, b.sample.object_orientation, atol=1e-12)
        assert np.allclose(a.sample.object_position, b.sample.object_position, atol=1e-9)
        assert a.status == b.status and not a.disturbances


def test_a_seed_reproduces_every_disturbance(cam_driver_plan, stages):
    profile = replace(load_profile("harsh"), lose_angle_deg=90.0)

    def run(seed):
        ticks = _run(cam_driver_plan, stages, Disturbances(profile, np.random.default_rng(seed)))[1]
        return (
            np.array([t.sample.object_orientation for t in ticks]),
            [e.message for t in ticks for e in t.disturbances],
        )

    q1, events1 = run(7)
    q2, events2 = run(7)
    q3, _ = run(8)
    assert np.array_equal(q1, q2) and events1 == events2 and events1
    assert not np.array_equal(q1, q3)


def test_an_injected_slip_turns_the_part_about_the_contact_normal(cam_driver_plan, stages):
    profile = DisturbanceProfile(name="inject", scheduled_slips=("1:0.5:5",))
    _, ticks = _run(cam_driver_plan, stages, Disturbances(profile, np.random.default_rng(0)))
    events = [e for t in ticks for e in t.disturbances]
    assert [e.step_index for e in events] == [0]
    assert events[0].message.startswith("probe ") and "slipped at step 1" in events[0].message
    assert math.degrees(events[0].angle) == pytest.approx(5.0)
    end = Rotation.from_quat(ticks[-1].sample.object_orientation)
    goal = Rotation.from_quat(cam_driver_plan.goal_orientation)
    assert math.degrees((goal.inv() * end).magnitude()) == pytest.approx(5.0, abs=1e-6)


def test_a_slip_turns_the_part_about_the_slipping_contact_which_stays_put(cam_driver_plan, stages):
    plan = cam_driver_plan
    profile = DisturbanceProfile(name="inject", scheduled_slips=("1:0.5:8",))
    _, ticks = _run(plan, stages, Disturbances(profile, np.random.default_rng(0)))
    fired = next(i for i, t in enumerate(ticks) if t.disturbances)
    (event,) = ticks[fired].disturbances
    k = event.probe - 1
    point = plan.contact_points(plan.steps[0].grasp_before)[k]  # object frame [µm]
    sample = ticks[fired].sample
    nominal_center = plan.steps[0].position_before
    # the contact (on the part) is still at the probe's tip: the part turned about it ...
    true_point = sample.object_position + Rotation.from_quat(sample.object_orientation).apply(point)
    assert np.linalg.norm(true_point - sample.tips_world[k]) < 1e-6
    # ... so its centre moved, by about |p| · angle (a chord of the turn about the contact)
    moved = float(np.linalg.norm(sample.object_position - nominal_center))
    chord = (
        2
        * float(np.linalg.norm(np.cross(event.axis_object, point)))
        * math.sin(abs(event.angle) / 2)
    )
    assert moved == pytest.approx(chord, rel=1e-6) and moved > 1.0


def test_a_part_lost_fails_the_execution_with_the_reason(cam_driver_plan, stages):
    profile = DisturbanceProfile(name="lose", scheduled_slips=("1:0.5:30:0",), lose_angle_deg=20)
    driver, ticks = _run(cam_driver_plan, stages, Disturbances(profile, np.random.default_rng(0)))
    last = ticks[-1]
    assert last.status.state == ExecutionState.FAILED
    assert last.status.message.endswith("slipped at step 1, part lost")
    assert [e.lost for e in last.disturbances] == [True]
    assert not driver.state.holding  # nothing held: the next plan approaches afresh


def test_a_plan_from_the_true_pose_is_re_seated_only_when_disturbed(
    cam_planner, cam_driver_plan, stages
):
    from probe_driver.validation import prepare_execution

    plan = cam_driver_plan
    profile = DisturbanceProfile(
        name="inject", scheduled_slips=("1:0.3:4",), reseat_max_deg=15.0, reseat_max_um=50.0
    )
    dist = Disturbances(profile, np.random.default_rng(0))
    driver = SimulatedDriver(
        stages, home_tips_world(stages, (0, 0, 0), 1000.0), 0.01, disturbances=dist
    )
    driver.execute(plan, 0.0)
    t = 0.0
    while not any(e for e in driver.tick(t).disturbances):
        t += 0.01
    driver.cancel(t)
    held = driver.state
    assert held.holding and held.true_orientation is not None
    assert held.reseat_angle == pytest.approx(math.radians(15.0))
    # A replan from the true pose with the held grasp (what the executive asks for).
    from helpers.plans import CAM_GOAL, driver_plan_of

    from probe_planner.core.request import PlanRequest

    request = PlanRequest(
        start_orientation=tuple(held.true_orientation),
        goal_orientation=CAM_GOAL,
        start_position=tuple(held.true_position),
        goal_position=tuple(held.true_position),
        start_grasp=held.grasp,
    )
    replan = driver_plan_of(cam_planner, cam_planner.plan(request), "replan")
    trajectory = prepare_execution(replan, stages, held, 0.01)
    assert trajectory.segments[0].phase == "reseat"
    moved = np.linalg.norm(trajectory.segments[0].tips_end - trajectory.segments[0].tips_start)
    assert 0.0 < moved < 100.0
    ideal = replace(held, true_orientation=None, reseat_angle=0.0, reseat_distance=0.0)
    with pytest.raises(Exception, match="discontinuous"):
        prepare_execution(replan, stages, ideal, 0.01)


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
