"""The simulated driver's pure core: profiles, trajectories, validation, state machine.

No ROS here. Oracles: numerical differentiation of dense samples (limits), an LP over
piecewise-constant accelerations and an integral lower bound (time-optimality), scipy's
``Rotation`` (tips on ``c + R p``), dense sampling (exact arc bounds).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from probe_common.execution import ExecutionState
from probe_common.rotations import probe_quaternion_from_axis
from probe_driver.errors import DriverConfigError, PlanRejectedError
from probe_driver.plan_records import DriverState
from probe_driver.profiles import TrapezoidProfile
from probe_driver.segments import RotateSegment
from probe_driver.stages import home_tips_world
from probe_driver.trajectory import build_trajectory
from probe_driver.validation import (
    plan_problems,
    prepare_execution,
    trajectory_problems,
)
from probe_driver_sim.config import DriverSettings, load_driver_settings, load_stages
from probe_driver_sim.driver import SimulatedDriver
from probe_driver_sim.synthetic import (
    cube_contacts,
    default_synthetic_plan,
    synthetic_plan,
)

pytestmark = pytest.mark.timeout(60)

PERIOD = 0.01


@pytest.fixture(scope="module")
def plan(stages):
    return default_synthetic_plan(stages)


@pytest.fixture(scope="module")
def trajectory(plan, stages, home):
    return prepare_execution(plan, stages, DriverState(home), PERIOD)


def _with_step(plan, index, **changes):
    steps = list(plan.steps)
    steps[index] = dataclasses.replace(steps[index], **changes)
    return dataclasses.replace(plan, steps=tuple(steps))


def _with_stage(stages, index, **changes):
    stages = list(stages)
    stages[index] = dataclasses.replace(stages[index], **changes)
    return tuple(stages)


def _turned(q):
    """``q`` turned by 1 µrad about z: a small orientation jump."""
    return (Rotation.from_rotvec([0.0, 0.0, 1e-6]) * Rotation.from_quat(q)).as_quat()


def _max_rates(t, x):
    """Largest speed and acceleration norms of samples x (n, ..., 3) at uniform times t."""
    dt = t[1] - t[0]
    v = np.linalg.norm(np.diff(x, axis=0) / dt, axis=-1)
    a = np.linalg.norm((x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2, axis=-1)
    return v.max(axis=0), a.max(axis=0)


# --------------------------------------------------------------------------------------
# profiles
# --------------------------------------------------------------------------------------


def _profile_cases():
    rng = np.random.default_rng(7)
    cases = [(1.0, 1.0, 1.0), (0.5, 1.0, 1.0), (1.0, 2.0, 1.0), (100.0, 200.0, 1000.0)]
    for _ in range(6):
        v, a = rng.uniform(0.5, 5.0), rng.uniform(0.5, 5.0)
        # half of them short enough to be triangular (distance < v²/a)
        cases.append((float(rng.uniform(0.05, 2.0) * v * v / a), float(v), float(a)))
    return cases


@pytest.mark.parametrize(("distance", "v_max", "a_max"), _profile_cases())
def test_profile_respects_limits_and_reaches_target(distance, v_max, a_max):
    profile = TrapezoidProfile(distance, v_max, a_max)
    t = np.linspace(-0.1, profile.duration + 0.1, 20001)
    s = profile.position(t)
    dt = t[1] - t[0]
    v_num = np.diff(s) / dt
    a_num = np.diff(s, 2) / dt**2
    assert np.all(np.abs(v_num) <= v_max * (1 + 1e-9))
    assert np.all(np.abs(a_num) <= a_max * (1 + 1e-6))
    # the analytic velocity is the derivative of the position
    mid = 0.5 * (t[1:] + t[:-1])
    assert np.allclose(v_num, profile.velocity(mid), atol=a_max * dt)
    assert np.all(np.diff(s) >= 0)
    assert profile.position(profile.duration) == distance
    assert np.all(profile.position([profile.duration, profile.duration + 1.0]) == distance)
    assert profile.velocity(profile.duration) == 0.0
    assert profile.position(0.0) == 0.0
    triangular = distance < v_max * v_max / a_max
    assert (profile.peak_speed < v_max) == triangular
    assert (profile.t_cruise > 0.0) == (distance > v_max * v_max / a_max)
    assert profile.peak_speed <= v_max


def _lp_min_time(distance, v_max, a_max, t_low, t_high, n=60):
    """Smallest T (bisection) for which piecewise-constant accelerations reach ``distance``.

    Variables: accelerations u_0..u_{n-1} in [-a, a]; node velocities v_i = h Σ_{j<i} u_j
    within [-v, v] and v_n = 0; x_n = Σ h v_i + h²/2 u_i = distance. Any LP solution is a
    feasible continuous trajectory, so its T is an upper bound of the optimum.
    """

    def feasible(total):
        h = total / n
        lower = np.tril(np.ones((n, n)), -1) * h  # v_i for i = 0..n-1 (v_0 = 0)
        last = np.full((1, n), h)  # v_n
        pos = (lower.sum(axis=0) * h + 0.5 * h * h)[None, :]
        a_ub = np.vstack([lower, -lower, last, -last])
        b_ub = np.concatenate([np.full(2 * n, v_max), [v_max, v_max]])
        a_eq = np.vstack([last, pos])
        res = linprog(
            np.zeros(n), A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=[0.0, distance],
            bounds=[(-a_max, a_max)] * n, method="highs",
        )  # fmt: skip
        return res.status == 0

    assert feasible(t_high)
    for _ in range(22):
        mid = 0.5 * (t_low + t_high)
        t_low, t_high = (t_low, mid) if feasible(mid) else (mid, t_high)
    return t_high


def _lower_bound_time(distance, v_max, a_max):
    """Smallest T with ∫ min(v, a t, a (T − t)) dt ≥ distance (dense quadrature, bisection).

    From rest to rest, v(t) ≤ a t, v(t) ≤ a (T − t) and v ≤ v_max, so no motion covers more
    than that integral: this bounds the optimum from below.
    """

    def reach(total):
        t = np.linspace(0.0, total, 20001)
        return np.trapezoid(np.minimum(v_max, np.minimum(a_max * t, a_max * (total - t))), t)

    lo, hi = 0.0, 1.0
    while reach(hi) < distance:
        hi *= 2
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if reach(mid) < distance else (lo, mid)
    return lo


@pytest.mark.parametrize(("distance", "v_max", "a_max"), _profile_cases())
def test_profile_is_time_optimal(distance, v_max, a_max):
    profile = TrapezoidProfile(distance, v_max, a_max)
    t_low = _lower_bound_time(distance, v_max, a_max)
    t_lp = _lp_min_time(distance, v_max, a_max, 0.5 * t_low, 2.0 * profile.duration)
    # no feasible motion is faster than the bound, and the profile is as fast as the LP's best
    assert profile.duration >= t_low * (1 - 1e-6)
    assert profile.duration <= t_lp * (1 + 1e-6)
    assert t_lp <= profile.duration * 1.01  # the LP oracle is sharp enough to mean something


def test_profile_refuses_bad_limits():
    with pytest.raises(ValueError, match="limits"):
        TrapezoidProfile(1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="distance"):
        TrapezoidProfile(float("nan"), 1.0, 1.0)
    zero = TrapezoidProfile(0.0, 1.0, 1.0)
    assert zero.duration == 0.0 and zero.position(1.0) == 0.0


# --------------------------------------------------------------------------------------
# trajectories
# --------------------------------------------------------------------------------------


def test_trajectory_respects_every_stage_limit(trajectory, stages):
    t = np.arange(0.0, trajectory.duration, 1e-3)
    sample = trajectory.sample(t)
    v_max, a_max = _max_rates(t, sample.tips_world)
    assert np.all(v_max <= [s.max_speed * (1 + 1e-6) for s in stages])
    assert np.all(a_max <= [s.max_accel * (1 + 1e-6) for s in stages])
    # the analytic joint velocities match the positions
    dt = t[1] - t[0]
    v_num = np.diff(sample.joint_positions, axis=0) / dt
    v_mid = 0.5 * (sample.joint_velocities[1:] + sample.joint_velocities[:-1])
    assert np.allclose(v_num, v_mid, atol=max(s.max_accel for s in stages) * dt)
    lo = np.array([s.stage_min for s in stages])
    hi = np.array([s.stage_max for s in stages])
    assert np.all((sample.tips_world >= lo) & (sample.tips_world <= hi))
    # the rotations are limited by the probes: each one saturates a speed or an acceleration
    for i, seg in enumerate(trajectory.segments):
        if isinstance(seg, RotateSegment):
            sel = (t > trajectory.starts[i]) & (t < trajectory.ends[i])
            v_seg, a_seg = _max_rates(t[sel], sample.tips_world[sel][:, seg.grasping])
            ratio = max((v_seg / 200.0).max(), (a_seg / 1000.0).max())
            assert ratio > 0.6


def test_rotation_tips_follow_c_plus_Rp(trajectory, plan):
    _, points = cube_contacts()
    for i, seg in enumerate(trajectory.segments):
        if not isinstance(seg, RotateSegment):
            continue
        step = plan.steps[seg.step_index]
        t = np.linspace(trajectory.starts[i], trajectory.ends[i], 501)
        sample = trajectory.sample(t)
        rot = Rotation.from_quat(sample.object_orientation)
        for k, cid in enumerate(step.grasp_before):
            if cid:
                expected = sample.object_position + rot.apply(points[cid - 1])
                assert np.max(np.abs(sample.tips_world[:, k] - expected)) < 1e-9
            else:  # idle probes stay put
                assert np.ptp(sample.tips_world[:, k], axis=0).max() == 0.0
        # the object turns about the step's axis, monotonically, to the planned orientation
        rel = rot * Rotation.from_quat(step.orientation_before).inv()
        rotvec = rel.as_rotvec()
        angles = rotvec @ step.axis_world
        assert np.allclose(np.cross(rotvec, step.axis_world), 0.0, atol=1e-12)
        assert np.all(np.diff(angles) * np.sign(step.angle) >= -1e-15)
        assert np.isclose(angles[-1], step.angle, atol=1e-12)
        end = Rotation.from_quat(sample.object_orientation[-1])
        assert end.approx_equal(Rotation.from_quat(step.orientation_after), atol=1e-9)


def test_gait_and_translate_move_along_axes_and_together(trajectory, plan, stages):
    axes = np.array([s.axis_world for s in stages])
    for i, seg in enumerate(trajectory.segments):
        t = np.linspace(trajectory.starts[i], trajectory.ends[i], 101)
        sample = trajectory.sample(t)
        moved = sample.tips_world - sample.tips_world[0]
        if seg.phase in ("attach", "detach", "engage", "lift"):
            # along each probe's own axis only, object still
            assert np.allclose(np.cross(moved, axes), 0.0, atol=1e-9)
            assert np.ptp(sample.object_position, axis=0).max() == 0.0
            assert np.ptp(sample.object_orientation, axis=0).max() == 0.0
        if seg.phase in ("approach", "reposition"):
            # at a constant height along each probe's axis (in the plane above the object)
            assert np.allclose(np.einsum("nkj,kj->nk", moved, axes), 0.0, atol=1e-9)
        if seg.phase == "detach":
            k = int(np.flatnonzero(np.linalg.norm(moved[-1], axis=1))[0])
            rise = moved[-1, k] @ axes[k]
            height = (sample.tips_world[-1, k] - sample.object_position[-1]) @ axes[k]
            # at least the retract distance, and up to the clearance height
            assert rise >= stages[k].retract_distance - 1e-9
            clearance = plan.clearance_radius + stages[k].retract_distance
            assert height >= clearance - 1e-9
            assert np.isclose(rise, stages[k].retract_distance) or np.isclose(height, clearance)
        if seg.phase == "translate":
            step = plan.steps[seg.step_index]
            # grasp, object and idle probes alike move by the translation
            assert np.allclose(moved[-1], step.translation_world, atol=1e-9)
            obj = sample.object_position - sample.object_position[0]
            assert np.allclose(obj[:, None, :], moved, atol=1e-9)
    end = trajectory.sample(trajectory.duration)
    assert np.allclose(end.object_position, plan.goal_position, atol=1e-9)
    assert Rotation.from_quat(end.object_orientation).approx_equal(
        Rotation.from_quat(plan.goal_orientation), atol=1e-9
    )
    assert trajectory.state_at(trajectory.duration).grasp == plan.steps[-1].grasp_after


def test_approach_starts_where_the_probes_are(trajectory, home, plan):
    start = trajectory.sample(0.0)
    assert np.array_equal(start.tips_world, home)
    assert np.array_equal(start.joint_positions, home.reshape(12))
    assert trajectory.segments[0].phase == "approach"
    assert trajectory.state_at(0.5 * trajectory.segments[0].duration).grasp is None
    assert np.allclose(start.object_position, plan.start_position)
    # a driver that already holds the object skips the approach
    held = trajectory.state_at(trajectory.step_span(0)[0])
    assert held.grasp == plan.start_grasp
    again = build_trajectory(plan, load_stages(), held)
    assert again.segments[0].phase == "rotate"
    assert np.isclose(again.duration, trajectory.duration - trajectory.step_span(0)[0])


def test_rotation_bounds_are_exact(stages):
    rng = np.random.default_rng(3)
    for _ in range(5):
        axis = rng.normal(size=3)
        angle = float(rng.uniform(-4.0, 4.0))
        q0 = Rotation.random(random_state=rng).as_quat()
        plan = synthetic_plan(stages, [("rotate", axis, angle)], start_orientation=q0)
        traj = build_trajectory(plan, stages, DriverState(np.zeros((4, 3))))
        (i,) = [j for j, seg in enumerate(traj.segments) if isinstance(seg, RotateSegment)]
        lo, hi = traj.segments[i].tip_bounds()
        t = np.linspace(traj.starts[i], traj.ends[i], 20001)
        tips = traj.sample(t).tips_world
        assert np.all(tips.min(axis=0) >= lo - 1e-9) and np.all(tips.max(axis=0) <= hi + 1e-9)
        assert np.allclose(tips.min(axis=0), lo, atol=1e-4)
        assert np.allclose(tips.max(axis=0), hi, atol=1e-4)


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------


def test_valid_plan_has_no_problems(plan, stages, home, trajectory):
    assert plan_problems(plan, stages, DriverState(home)) == []
    assert trajectory_problems(trajectory, stages, PERIOD) == []


def test_rejects_tip_outside_stage_limits(plan, stages, home):
    far = synthetic_plan(stages, [("translate", (6000.0, 0.0, 0.0))])
    with pytest.raises(PlanRejectedError) as err:
        prepare_execution(far, stages, DriverState(home), PERIOD)
    reasons = err.value.reasons
    assert any("probe 1 tip leaves its stage limits in step 1 (translate)" in r for r in reasons)
    assert any("x = " in r and "> 5000 µm" in r for r in reasons)
    # The idle probe moves with the object (keeping clear of it), so it leaves too.
    assert any("probe 4 tip leaves its stage limits in step 1 (translate)" in r for r in reasons)


def test_rejects_an_arc_that_leaves_the_stage_between_samples(stages, home):
    # A half turn and more about z: the grasping tips' arcs bulge beyond both ends in x or y.
    plan = synthetic_plan(stages, [("rotate", (0.0, 0.0, 1.0), 2.5)])
    traj = build_trajectory(plan, stages, DriverState(home))
    bounds = traj.tip_bounds()
    # The rotation, probe and axis whose arc peaks farthest above every other segment's
    # range and both of its own ends: a limit just under that peak is crossed only there.
    best = None
    for i, seg in enumerate(traj.segments):
        if not isinstance(seg, RotateSegment):
            continue
        hi = bounds[i][1]
        ends = seg.sample(np.array([0.0, seg.duration])).tips_world.max(axis=0)  # (4, 3)
        others = np.max([b[1] for m, b in enumerate(bounds) if m != i], axis=0)
        bulge = np.where(seg.grasping[:, None], hi - np.maximum(ends, others), -np.inf)
        k, j = np.unravel_index(int(np.argmax(bulge)), bulge.shape)
        if best is None or bulge[k, j] > best[0]:
            best = (bulge[k, j], i, k, j)
    margin, i, k, j = best
    assert margin > 1e-2, "some arc of this plan must peak inside its segment"
    limit = bounds[i][1][k, j] - 1e-3  # 1 nm inside the arc's peak, beyond everything else
    narrow = _with_stage(stages, k, stage_max=np.where(np.arange(3) == j, limit, 5000.0))
    reasons = trajectory_problems(build_trajectory(plan, narrow, DriverState(home)), narrow, 1.0)
    step = traj.segments[i].step_index + 1
    assert reasons and all(
        f"probe {k + 1} tip leaves its stage limits in step {step} (rotate)" in r for r in reasons
    ), reasons
    assert trajectory_problems(traj, stages, 1.0) == []


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (lambda p: _with_step(p, 2, orientation_before=_turned(p.steps[2].orientation_before)),
         "step 3 (rotate) after step 2 (gait): orientation jumps"),
        (lambda p: _with_step(p, 1, position_after=p.steps[1].position_after + np.eye(3)[1] / 100),
         "step 2 (gait) position_after is 0.01 µm off"),
        (lambda p: _with_step(p, 2, grasp_before=(1, 3, 0, 9), grasp_after=(1, 3, 0, 9)),
         "grasp jumps [1, 3, 0, 10] -> [1, 3, 0, 9]"),
        (lambda p: _with_step(p, 0, tips_after=p.steps[0].tips_after + np.eye(4, 3) * 0.01),
         "step 1 (rotate) after: tip of probe 1 is 0.01 µm off c + R p"),
        (lambda p: dataclasses.replace(p, start_position=np.array([0.0, 0.0, 1.0])),
         "step 1 (rotate) after start: object position jumps by 1 µm"),
    ],
)  # fmt: skip
def test_rejects_discontinuities(plan, stages, home, change, expected):
    problems = plan_problems(change(plan), stages, DriverState(home))
    assert any(expected in p and "discontinuous" in p for p in problems), problems


def test_rejects_unknown_contact_id(plan, stages, home):
    bad = _with_step(plan, 1, grasp_after=(1, 3, 0, 99))
    problems = plan_problems(bad, stages, DriverState(home))
    assert any(
        "unknown contact id 99 for probe 4 in step 2 (gait) grasp_after" in p for p in problems
    )
    with pytest.raises(PlanRejectedError, match="unknown contact id 99"):
        prepare_execution(bad, stages, DriverState(home), PERIOD)


def test_rejects_nan(plan, stages, home):
    bad = _with_step(plan, 2, axis_world=np.array([np.nan, 0.0, 1.0]))
    problems = plan_problems(bad, stages, DriverState(home))
    assert problems == ["step 3 (rotate) axis is not finite (NaN or inf): [nan, 0, 1]"]


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (lambda p: _with_step(p, 1, grasp_after=(1, 0, 0, 10)),
         "must engage exactly three probes"),
        (lambda p: _with_step(p, 1, grasp_after=(1, 10, 0, 3)),
         "must change exactly two grasp entries"),
        (lambda p: _with_step(p, 0, grasp_after=(1, 3, 0, 10)),
         "step 1 (rotate) changes the grasp"),
        (lambda p: _with_step(p, 0, axis_world=p.steps[0].axis_world * 1.1),
         "is not a unit vector"),
        (lambda p: dataclasses.replace(p, goal_orientation=np.array([0.0, 0.0, 0.0, 1.0])),
         "the goal orientation is"),
        (lambda p: dataclasses.replace(p, probe_axes_world=p.probe_axes_world[[1, 0, 2, 3]]),
         "probe 1 axis"),
        (lambda p: dataclasses.replace(p, start_orientation=np.array([0.0, 0.0, 0.0, 2.0])),
         "start orientation [0, 0, 0, 2] is not a unit quaternion"),
    ],
)  # fmt: skip
def test_rejects_malformed_plans(plan, stages, home, change, expected):
    problems = plan_problems(change(plan), stages, DriverState(home))
    assert any(expected in p for p in problems), problems


def test_held_object_must_match_the_plan_start(plan, stages, trajectory):
    held = trajectory.state_at(trajectory.duration)
    # a plan from the held pose is accepted (and starts without an approach)
    onward = synthetic_plan(
        stages, [("rotate", (0, 0, 1), 0.2)], plan_id="onward",
        start_orientation=held.object_orientation, start_position=held.object_position,
        start_grasp=held.grasp,
    )  # fmt: skip
    assert plan_problems(onward, stages, held) == []
    # the same plan from elsewhere is not
    assert any(
        "holds the object" in p and "discontinuous" in p for p in plan_problems(plan, stages, held)
    )
    moved = dataclasses.replace(held, object_position=held.object_position + 5.0)
    assert any("starts at position" in p for p in plan_problems(onward, stages, moved))


# --------------------------------------------------------------------------------------
# state machine
# --------------------------------------------------------------------------------------


def _run(driver, now, until, dt):
    ticks = []
    while now < until:
        now += dt
        ticks.append(driver.tick(now))
    return now, ticks


def test_driver_runs_a_plan_to_success(stages, home, plan):
    driver = SimulatedDriver(stages, home, PERIOD, time_scale=10.0)
    tick = driver.tick(0.0)
    assert tick.status.state == ExecutionState.IDLE and not tick.has_object
    assert np.array_equal(tick.sample.tips_world, home)
    status = driver.execute(plan, 0.0)
    assert status.state == ExecutionState.EXECUTING
    _, ticks = _run(driver, 0.0, 2.0, PERIOD)
    states = [t.status.state for t in ticks]
    assert states[-1] == ExecutionState.SUCCEEDED
    assert ExecutionState.EXECUTING in states
    progress = [t.status.progress for t in ticks]
    assert np.all(np.diff(progress) >= 0) and progress[-1] == 1.0
    steps_seen = [t.status.step_index for t in ticks if t.status.state == ExecutionState.EXECUTING]
    assert steps_seen[0] == -1 and set(steps_seen) == {-1, 0, 1, 2, 3}
    events = [e for t in ticks for e in t.events]
    assert sum("started" in e for e in events) == 4 and "finished" in events[-1]
    assert driver.state.grasp == plan.steps[-1].grasp_after


def test_driver_cancel_stops_where_it_is(stages, home, plan):
    driver = SimulatedDriver(stages, home, PERIOD, time_scale=10.0)
    driver.execute(plan, 0.0)
    now, ticks = _run(driver, 0.0, 0.8, PERIOD)
    last = ticks[-1].sample.tips_world
    status = driver.cancel(now)
    assert status.state == ExecutionState.CANCELLED and "cancelled in step" in status.message
    _, after = _run(driver, now, now + 0.5, PERIOD)
    assert all(np.array_equal(t.sample.tips_world, last) for t in after)
    assert all(t.status.state == ExecutionState.CANCELLED for t in after)
    assert driver.cancel(now) is None


def test_driver_rejects_without_moving(stages, home, plan):
    driver = SimulatedDriver(stages, home, PERIOD, time_scale=10.0)
    bad = _with_step(plan, 1, grasp_after=(1, 3, 0, 99))
    status = driver.execute(bad, 0.0)
    assert status.state == ExecutionState.REJECTED and "unknown contact id 99" in status.message
    assert np.array_equal(driver.tick(1.0).sample.tips_world, home)
    # a second plan while one runs is refused; the first one carries on
    assert driver.execute(plan, 1.0).state == ExecutionState.EXECUTING
    second = driver.execute(dataclasses.replace(plan, plan_id="second"), 1.1)
    assert second.state == ExecutionState.REJECTED and second.plan_id == "second"
    assert "is executing" in second.message
    assert driver.status.state == ExecutionState.EXECUTING and driver.status.plan_id == plan.plan_id


# --------------------------------------------------------------------------------------
# configuration and small helpers
# --------------------------------------------------------------------------------------


def test_settings_and_home(stages, tmp_path):
    settings = load_driver_settings()
    assert settings == DriverSettings()
    assert settings.control_period == 0.01
    with pytest.raises(DriverConfigError, match="time_scale"):
        DriverSettings(time_scale=0.0)
    bad = tmp_path / "driver.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    control_rat: 10.0\n")
    with pytest.raises(DriverConfigError, match=r"unknown driver setting.*control_rat"):
        load_driver_settings(bad)
    with pytest.raises(DriverConfigError, match="probe 1 home"):
        home_tips_world(stages, (4900.0, 0.0, 0.0), 1000.0)


def test_probe_quaternion_takes_z_to_the_axis():
    rng = np.random.default_rng(11)
    axes = np.vstack([rng.normal(size=(20, 3)), [[0, 0, 1], [0, 0, -1], [1, 0, 0]]])
    for axis in axes:
        axis = axis / np.linalg.norm(axis)
        q = probe_quaternion_from_axis(axis)
        assert np.isclose(np.linalg.norm(q), 1.0)
        assert np.allclose(Rotation.from_quat(q).apply([0.0, 0.0, 1.0]), axis, atol=1e-12)


def test_plan_deliveries_drop_repeats_forget_refusals_and_the_oldest():
    from probe_driver.status import PlanDeliveries

    seen = PlanDeliveries(capacity=2)
    assert seen.take("a") and not seen.take("a")  # a repeat
    assert seen.take("") and seen.take("")  # no id: never a repeat (refused for its id)
    seen.release("a")  # refused: its repeat is checked again
    assert seen.take("a")
    assert seen.take("b") and seen.take("c")  # "a" is the oldest: forgotten
    assert seen.take("a") and not seen.take("c")
    with pytest.raises(ValueError, match="capacity must be >= 1"):
        PlanDeliveries(0)
