"""Checks a plan must pass before the driver moves (pure; no ROS).

:func:`plan_problems` checks the plan itself (an id and at least one step, finite numbers,
unit axes and quaternions, known contact ids, grasp and pose continuity, tips on
``c + R p``, the start against what the driver holds); :func:`trajectory_problems` checks
the motion the driver would make (every tip inside its stage, exactly and at the control
period; speeds within limits); :func:`cone_problems` is the probe–probe interlock (no two
probe cones meet at any time of the motion, when the plan gives the cone half-angles);
:func:`prepare_execution` runs them and returns the trajectory or raises
:class:`~probe_driver.errors.PlanRejectedError` with every reason.
"""

from __future__ import annotations

import math

import numpy as np

from probe_common.cones import cones_intersect
from probe_common.probes import N_PROBES
from probe_common.rotations import (
    angle_between,
    object_points_world,
    quat_from_axis_angle,
    quat_multiply,
    quat_normalize,
)
from probe_common.steps import StepKind
from probe_driver.errors import PlanRejectedError
from probe_driver.plan_records import DriverPlan, DriverState
from probe_driver.stages import AXIS_NAMES, check_stages
from probe_driver.trajectory import (
    Trajectory,
    build_trajectory,
    reseat_segment,
    reseated_state,
    with_prefix,
)

#: Orientation continuity between consecutive poses: geodesic angle [rad] (2e-9 rad is the
#: sign-invariant quaternion distance 1e-9 this check used before, as ``‖q1 − q2‖ ≈ θ / 2``).
ORIENTATION_TOL = 2e-9
#: The plan's goal against the pose its steps reach: geodesic angle [rad].
GOAL_ORIENTATION_TOL = 2e-6
#: Object position continuity [µm].
POSITION_TOL = 1e-6
#: A stated grasping tip against ``c + R p``, and the held tips against the plan [µm].
TIP_TOL = 1e-3
#: Unit vectors and quaternions: ``|‖x‖ − 1|`` at most this.
UNIT_TOL = 1e-6
#: The plan's probe axes against the driver's [rad].
AXIS_ANGLE_TOL = 1e-6
#: Floating-point slack on stage limits [µm].
LIMIT_TOL = 1e-9


def _fmt(values) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in np.ravel(values)) + "]"


def _step_name(plan: DriverPlan, i: int) -> str:
    # People read these messages: steps are numbered from 1 (docs/driver.md).
    return f"step {i + 1} ({plan.steps[i].kind.name.lower()})"


def _segment_step(step_index: int) -> str:
    """A trajectory segment's step as people read it (1-based, or the approach)."""
    return "the approach" if step_index < 0 else f"step {step_index + 1}"


def _finite_problems(plan: DriverPlan) -> list[str]:
    problems = []
    fields = [
        ("probe axes", plan.probe_axes_world),
        ("contact points", plan.contact_points_object),
        ("start orientation", plan.start_orientation),
        ("start position", plan.start_position),
        ("goal orientation", plan.goal_orientation),
        ("goal position", plan.goal_position),
        ("object radius", np.array([plan.object_radius])),
    ]
    for i, step in enumerate(plan.steps):
        name = _step_name(plan, i)
        fields += [
            (f"{name} axis", step.axis_world),
            (f"{name} angle", np.array([step.angle])),
            (f"{name} orientation_before", step.orientation_before),
            (f"{name} orientation_after", step.orientation_after),
            (f"{name} translation", step.translation_world),
            (f"{name} position_before", step.position_before),
            (f"{name} position_after", step.position_after),
            (f"{name} tips_before", step.tips_before),
            (f"{name} tips_after", step.tips_after),
        ]
    for name, value in fields:
        if not np.all(np.isfinite(value)):
            problems.append(f"{name} is not finite (NaN or inf): {_fmt(value)}")
    return problems


def _grasp_problems(known: set[int], grasp, where: str) -> list[str]:
    problems = [
        f"unknown contact id {cid} for probe {k + 1} in {where} (not in plan.contacts)"
        for k, cid in enumerate(grasp)
        if cid != 0 and cid not in known
    ]
    used = [c for c in grasp if c]
    if len(used) != 3:
        problems.append(f"{where} {list(grasp)} must engage exactly three probes")
    if len(set(used)) != len(used):
        problems.append(f"{where} {list(grasp)} puts two probes on one contact")
    return problems


def _tip_problems(plan, grasp, position, orientation, tips, where: str) -> list[str]:
    engaged = np.asarray(grasp) != 0
    expected = object_points_world(
        position, quat_normalize(orientation), plan.contact_points(grasp)
    )
    error = np.linalg.norm(tips - expected, axis=1)
    return [
        f"{where} tip of probe {k + 1} is {error[k]:.6g} µm off c + R p (discontinuous)"
        for k in np.flatnonzero(engaged & (error > TIP_TOL))
    ]


def plan_problems(plan: DriverPlan, stages, state: DriverState) -> list[str]:
    """Everything that makes ``plan`` unexecutable from ``state``, before any motion.

    Parameters
    ----------
    plan : DriverPlan
    stages : sequence of Probe, length 4
        The driver's probes (axes checked against the plan's).
    state : DriverState
        The driver now; when it holds an object, the plan must start at the held pose, with
        the held grasp, and its grasping tips where the held tips are.

    Returns
    -------
    list of str
        One sentence per problem (empty when the plan is fine). The stage limits are
        checked on the trajectory by :func:`trajectory_problems`.
    """
    stages = check_stages(stages)
    problems = []
    if not plan.plan_id:
        # "" is what ExecutionStatus reports when no plan is concerned: it would be ambiguous.
        problems.append("plan_id is empty: a plan needs an id for its statuses")
    if not plan.steps:
        problems.append("plan has no steps (nothing to execute)")
    problems += _finite_problems(plan)
    if problems:
        return problems  # nothing below means anything with NaN around (or without steps)

    # probes
    if plan.probe_ids != tuple(range(1, N_PROBES + 1)):
        problems.append(f"plan probes have ids {list(plan.probe_ids)}, the driver has 1..4")
    else:
        for stage, axis in zip(stages, plan.probe_axes_world, strict=True):
            norm = float(np.linalg.norm(axis))
            if abs(norm - 1.0) > UNIT_TOL:
                problems.append(f"probe {stage.id} axis {_fmt(axis)} is not a unit vector")
                continue
            angle = math.acos(float(np.clip(axis @ stage.axis_world / norm, -1.0, 1.0)))
            if angle > AXIS_ANGLE_TOL:
                problems.append(
                    f"probe {stage.id} axis {_fmt(axis)} differs from the driver's "
                    f"{_fmt(stage.axis_world)} by {angle:.3g} rad"
                )
    if plan.object_radius < 0.0:
        problems.append(f"object radius must be >= 0, got {plan.object_radius:g} µm")
    ids = plan.contact_ids
    if len(set(ids.tolist())) != len(ids) or np.any(ids < 1):
        problems.append(f"contact ids must be distinct and >= 1, got {ids.tolist()}")

    # quaternions and axes
    quats = [
        ("start orientation", plan.start_orientation),
        ("goal orientation", plan.goal_orientation),
    ]
    for i, step in enumerate(plan.steps):
        quats += [
            (f"{_step_name(plan, i)} orientation_before", step.orientation_before),
            (f"{_step_name(plan, i)} orientation_after", step.orientation_after),
        ]
        if step.kind == StepKind.ROTATE and abs(np.linalg.norm(step.axis_world) - 1.0) > UNIT_TOL:
            problems.append(
                f"{_step_name(plan, i)} axis {_fmt(step.axis_world)} is not a unit vector"
            )
    for name, q in quats:
        if abs(np.linalg.norm(q) - 1.0) > UNIT_TOL:
            problems.append(f"{name} {_fmt(q)} is not a unit quaternion")

    # grasps: known ids, three engaged; a gait swaps exactly two entries
    known = set(ids.tolist())
    problems += _grasp_problems(known, plan.start_grasp, "start_grasp")
    for i, step in enumerate(plan.steps):
        name = _step_name(plan, i)
        problems += _grasp_problems(known, step.grasp_before, f"{name} grasp_before")
        problems += _grasp_problems(known, step.grasp_after, f"{name} grasp_after")
        before, after = np.asarray(step.grasp_before), np.asarray(step.grasp_after)
        if step.kind == StepKind.GAIT:
            changed = np.flatnonzero(before != after)
            attach = (before[changed] == 0) & (after[changed] != 0)
            detach = (before[changed] != 0) & (after[changed] == 0)
            if len(changed) != 2 or attach.sum() != 1 or detach.sum() != 1:
                problems.append(
                    f"{name} must change exactly two grasp entries (one idle probe attaches, "
                    f"one grasping probe detaches): {before.tolist()} -> {after.tolist()}"
                )
        elif not np.array_equal(before, after):
            problems.append(f"{name} changes the grasp {before.tolist()} -> {after.tolist()}")
    if problems:
        return problems  # the pose checks below need well-formed grasps

    problems += _pose_problems(plan)
    if state.holding:
        problems += _held_problems(plan, state)
    return problems


def _pose_problems(plan: DriverPlan) -> list[str]:
    problems = []
    # each step on its own
    for i, step in enumerate(plan.steps):
        name = _step_name(plan, i)
        q_b, q_a = quat_normalize(step.orientation_before), quat_normalize(step.orientation_after)
        if step.kind == StepKind.ROTATE:
            expected = quat_normalize(
                quat_multiply(
                    quat_from_axis_angle(quat_normalize(step.axis_world[None])[0], step.angle), q_b
                )
            )
            moved_to = step.position_before
        elif step.kind == StepKind.GAIT:
            expected, moved_to = q_b, step.position_before
        else:
            expected, moved_to = q_b, step.position_before + step.translation_world
        gap = float(angle_between(expected, q_a))
        if gap > ORIENTATION_TOL:
            problems.append(
                f"{name} orientation_after is {gap:.3g} off its expected value (discontinuous)"
            )
        gap = float(np.linalg.norm(step.position_after - moved_to))
        if gap > POSITION_TOL:
            problems.append(
                f"{name} position_after is {gap:.6g} µm off its expected value (discontinuous)"
            )
        problems += _tip_problems(
            plan, step.grasp_before, step.position_before, q_b, step.tips_before, f"{name} before:"
        )
        problems += _tip_problems(
            plan, step.grasp_after, step.position_after, q_a, step.tips_after, f"{name} after:"
        )

    # consecutive steps, and the plan's start and goal
    prev = ("start", plan.start_orientation, plan.start_position, plan.start_grasp, None)
    for i, step in enumerate(plan.steps):
        prev_name, q_prev, c_prev, g_prev, tips_prev = prev
        where = f"{_step_name(plan, i)} after {prev_name}"
        gap = float(angle_between(quat_normalize(q_prev), quat_normalize(step.orientation_before)))
        if gap > ORIENTATION_TOL:
            problems.append(f"{where}: orientation jumps by {gap:.3g} (discontinuous)")
        gap = float(np.linalg.norm(step.position_before - c_prev))
        if gap > POSITION_TOL:
            problems.append(f"{where}: object position jumps by {gap:.6g} µm (discontinuous)")
        if tuple(step.grasp_before) != tuple(g_prev):
            problems.append(
                f"{where}: grasp jumps {list(g_prev)} -> {list(step.grasp_before)} (discontinuous)"
            )
        if tips_prev is not None:
            gap = float(np.max(np.linalg.norm(step.tips_before - tips_prev, axis=1)))
            if gap > TIP_TOL:
                problems.append(f"{where}: a tip jumps by {gap:.6g} µm (discontinuous)")
        prev = (
            _step_name(plan, i),
            step.orientation_after,
            step.position_after,
            step.grasp_after,
            step.tips_after,
        )
    end_name, q_end, c_end = prev[0], prev[1], prev[2]
    gap = float(angle_between(quat_normalize(q_end), quat_normalize(plan.goal_orientation)))
    if gap > GOAL_ORIENTATION_TOL:
        problems.append(f"the goal orientation is {gap:.3g} away from where {end_name} ends")
    gap = float(np.linalg.norm(c_end - plan.goal_position))
    if gap > TIP_TOL:
        problems.append(f"the goal position is {gap:.6g} µm away from where {end_name} ends")
    return problems


def _held_problems(plan: DriverPlan, state: DriverState) -> list[str]:
    problems = []
    gap = float(angle_between(quat_normalize(plan.start_orientation), state.object_orientation))
    if gap > ORIENTATION_TOL:
        problems.append(
            f"plan starts at orientation {_fmt(plan.start_orientation)} but the driver holds the "
            f"object at {_fmt(state.object_orientation)} (discontinuous, gap {gap:.3g})"
        )
    gap = float(np.linalg.norm(plan.start_position - state.object_position))
    if gap > POSITION_TOL:
        problems.append(
            f"plan starts at position {_fmt(plan.start_position)} µm but the driver holds the "
            f"object at {_fmt(state.object_position)} µm (discontinuous)"
        )
    if tuple(plan.start_grasp) != tuple(state.grasp):
        problems.append(
            f"plan starts with grasp {list(plan.start_grasp)} but the driver holds "
            f"{list(state.grasp)} (discontinuous)"
        )
    elif not problems:
        problems += _tip_problems(
            plan,
            state.grasp,
            plan.start_position,
            plan.start_orientation,
            state.tips_world,
            "held:",
        )
    return problems


def trajectory_problems(trajectory: Trajectory, stages, control_period: float) -> list[str]:
    """Stage-limit and speed violations of a trajectory (empty when it is fine).

    Every segment's exact tip range (lines: end points; arcs: analytic extrema) must lie in
    each stage's box; the samples at the control period (and the end) must too, and their
    tip speeds must stay within ``max_speed``. A violation names the probe, the axis, the
    value, the bound, the step and the first sample time at which it happens.

    Parameters
    ----------
    trajectory : Trajectory
    stages : sequence of Probe, length 4
    control_period : float
        Sampling period in trajectory time [s].

    Returns
    -------
    list of str
    """
    stages = check_stages(stages)
    lo_box = np.array([s.stage_min for s in stages]) - LIMIT_TOL
    hi_box = np.array([s.stage_max for s in stages]) + LIMIT_TOL
    vmax = np.array([s.max_speed for s in stages])
    t = np.append(np.arange(0.0, trajectory.duration, control_period), trajectory.duration)
    sample = trajectory.sample(t)
    bad_sample = (sample.tips_world < lo_box) | (sample.tips_world > hi_box)  # (n, 4, 3)
    problems = []
    reported = set()
    for i, (lo, hi) in enumerate(trajectory.tip_bounds()):
        seg = trajectory.segments[i]
        bad = (lo < lo_box) | (hi > hi_box)
        for k, j in zip(*np.nonzero(bad), strict=True):
            if (k, j) in reported:
                continue
            reported.add((k, j))
            over = hi[k, j] > hi_box[k, j]
            value, bound = (
                (hi[k, j], stages[k].stage_max[j]) if over else (lo[k, j], stages[k].stage_min[j])
            )
            in_seg = (t >= trajectory.starts[i]) & (t <= trajectory.ends[i]) & bad_sample[:, k, j]
            when = (
                f" from t = {t[in_seg][0]:.3f} s" if np.any(in_seg) else " between control samples"
            )
            step = _segment_step(seg.step_index)
            problems.append(
                f"probe {k + 1} tip leaves its stage limits in {step} ({seg.phase}){when}: "
                f"{AXIS_NAMES[j]} = {value:.6g} µm {'>' if over else '<'} {bound:.6g} µm"
            )
    speed = np.linalg.norm(sample.joint_velocities.reshape(-1, N_PROBES, 3), axis=2)
    for k in np.flatnonzero(np.any(speed > vmax * (1 + 1e-9), axis=0)):
        problems.append(
            f"probe {k + 1} tip speed {speed[:, k].max():.6g} µm/s exceeds {vmax[k]:.6g} µm/s"
        )
    return problems


#: Longest tip travel [µm] between two samples of the cone interlock: the inflation it
#: needs (δ / sin φ along the axis) stays a few µm, far below the planner's margins.
CONE_CHECK_STEP_UM = 2.0


def cone_problems(trajectory: Trajectory, plan: DriverPlan, stages) -> list[str]:
    """Probe pairs whose cones would meet at some time of ``trajectory`` (empty if none).

    The interlock behind "free moves cannot bring two probes together": the planner checks
    the grasping probes' cones along rotations; this checks every probe pair along the
    whole motion, free moves (lift, approach, reposition, detach) included, as the driver
    will run it. Rigorous, not sampled: the motion is sampled so that no tip travels more
    than δ ≤ :data:`CONE_CHECK_STEP_UM` between samples (speed limit × time), and each
    cone is inflated to contain every cone whose apex is within δ of the sample (apex moved
    back by ``δ / sin φ`` along the axis); the infinite cones are then tested exactly
    (:func:`probe_common.cones.cones_intersect`), which is conservative for the
    real, finite ones. A plan without half-angles (0 or missing, e.g. synthetic test
    plans) is not checked.

    Parameters
    ----------
    trajectory : Trajectory
    plan : DriverPlan
        Gives the cone half-angles φ_k [rad].
    stages : sequence of Probe, length 4
        Gives the probe axes (tip → body, world) and speed limits.

    Returns
    -------
    list of str
        One reason per colliding pair: the probes, the step and phase, the time.
    """
    stages = check_stages(stages)
    half = np.asarray(plan.probe_half_angles, dtype=float)
    if half.shape != (N_PROBES,) or not np.all((half > 0) & (half < np.pi / 2)):
        return []
    axes = np.array([s.axis_world for s in stages])  # (4, 3), unit
    vmax = max(s.max_speed for s in stages)
    times = []
    for start, end in zip(trajectory.starts, trajectory.ends, strict=True):
        n = max(2, math.ceil(vmax * (end - start) / CONE_CHECK_STEP_UM) + 1)
        times.append(np.linspace(start, end, n))
    t = np.concatenate(times)
    tips = trajectory.sample(t).tips_world  # (n, 4, 3)
    # Per interval [t_i, t_i+1] and probe: the travel bound δ (the chord bounds the distance
    # of every point of a line or of a short arc from its start), and the inflated apex.
    travel = np.linalg.norm(np.diff(tips, axis=0), axis=2)  # (n-1, 4)
    apex = tips[:-1] - (travel / np.sin(half))[..., None] * axes
    problems = []
    for i in range(N_PROBES):
        for j in range(i + 1, N_PROBES):
            meet = cones_intersect(apex[:, j] - apex[:, i], axes[i], axes[j], half[i], half[j])
            if not np.any(meet):
                continue
            when = float(t[np.argmax(meet)])
            seg = trajectory.segments[trajectory.segment_at(when)]
            step = _segment_step(seg.step_index)
            problems.append(
                f"probes {i + 1} and {j + 1} would collide (their cones meet) in {step} "
                f"({seg.phase}) at t = {when:.3f} s"
            )
    return problems


def prepare_execution(
    plan: DriverPlan, stages, state: DriverState, control_period: float
) -> Trajectory:
    """Check a plan and build its trajectory from ``state``; nothing moves here.

    Raises
    ------
    PlanRejectedError
        With every reason from :func:`plan_problems`, then from :func:`trajectory_problems`
        and :func:`cone_problems`.
    """
    held_tips = state.tips_world
    reseated = reseated_state(plan, state)
    if reseated is not None:  # a disturbed driver re-seats its grasp on the plan's start
        state = reseated
    problems = plan_problems(plan, stages, state)
    if problems:
        raise PlanRejectedError(problems)
    trajectory = build_trajectory(plan, stages, state)
    if reseated is not None:
        trajectory = with_prefix(trajectory, reseat_segment(held_tips, reseated, stages))
    problems = trajectory_problems(trajectory, stages, control_period)
    problems += cone_problems(trajectory, plan, stages)
    if problems:
        raise PlanRejectedError(problems)
    return trajectory
