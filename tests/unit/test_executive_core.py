"""The executive's decisions (pure): its state machine in one thread, no DDS.

The deviation from a plan is zero along the plan's own orientations and equals an offset
across it; the state machine answers with the right commands (no plan, rejection, a
cancel of the action, timeouts, resends). The plan is a synthetic one (the state machine
reads only its id, steps, grasps and orientations); the in-process loop of planner,
disturbed driver, camera and executive is tests/integration/test_executive_closed_loop.py.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from helpers.plans import CAM_GOAL
from scipy.spatial.transform import Rotation

from probe_common.execution import ExecutionState
from probe_common.steps import StepKind
from probe_driver_sim.synthetic import synthetic_plan
from probe_executive.core import (
    CANCELLED,
    EXECUTING,
    REJECTED,
    SUCCEEDED,
    Cancel,
    Execute,
    Executive,
    ExecutiveSettings,
    Finish,
    Held,
    Outcome,
    ReorientGoal,
    RequestPlan,
    Status,
    plan_deviation,
    step_orientations,
)

GOAL = ReorientGoal("cam", (0.0, 0.0, 0.0, 1.0), CAM_GOAL)


@pytest.fixture(scope="module")
def plan(stages):
    """A plan of GOAL without the planner: half the turn, a gait, the other half.

    probe_driver_sim.synthetic on its cube's contacts, from the identity at the origin to
    CAM_GOAL: a plan the driver would accept, with rotations for the deviation to follow.
    """
    half = 0.5 * Rotation.from_quat(CAM_GOAL).as_rotvec()
    axis, angle = half / np.linalg.norm(half), float(np.linalg.norm(half))
    steps = [("rotate", axis, angle), ("gait", (1, 3, 0, 10)), ("rotate", axis, angle)]
    return synthetic_plan(stages, steps, plan_id="cam-120")


def test_deviation_is_zero_along_the_plan_and_the_offset_across_it(plan):
    for i in range(len(plan.steps)):
        for q in step_orientations(plan, i, samples=9):
            assert plan_deviation(plan, i, q) < 1e-6
    rotate = next(i for i, s in enumerate(plan.steps) if s.kind is StepKind.ROTATE)
    step = plan.steps[rotate]
    mid = Rotation.from_rotvec(0.5 * step.angle * step.axis_world) * Rotation.from_quat(
        step.orientation_before
    )
    # 2° about an axis perpendicular to the rotation's: that far from every point of it
    # (to first order; the arc is sampled at θ/32).
    normal = np.cross(step.axis_world, [0.3, 0.5, 0.8])
    off = Rotation.from_rotvec(math.radians(2.0) * normal / np.linalg.norm(normal)) * mid
    assert math.degrees(plan_deviation(plan, rotate, off.as_quat())) == pytest.approx(2.0, abs=0.1)


def test_no_plan_and_a_rejected_plan_end_the_goal_with_the_reason(plan):
    exe = Executive(GOAL, ExecutiveSettings())
    (request,) = exe.start()
    assert isinstance(request, RequestPlan) and request.start_grasp is None
    (finish,) = exe.on_plan(None, "NO_PATH: the goal is not reachable")
    assert isinstance(finish, Finish) and finish.result.outcome == Outcome.FAILED
    assert finish.result.reason == "no plan from the start: NO_PATH: the goal is not reachable"

    exe = Executive(GOAL, ExecutiveSettings())
    exe.start()
    assert exe.on_plan(plan) == [Execute(plan.plan_id)]
    status = Status(REJECTED, plan.plan_id, -1, 0, 0, 0, "plan 'x' rejected: bad", 1)
    (finish,) = exe.on_status(status)
    assert finish.result.reason == "the driver rejected the plan: plan 'x' rejected: bad"


def test_cancelling_the_goal_cancels_the_motion(plan):
    exe = Executive(GOAL, ExecutiveSettings())
    exe.start()
    exe.on_plan(plan)
    pid = plan.plan_id
    assert exe.on_status(Status(EXECUTING, pid, 0, 7, 0.2, 0.1, "step 1 of 7", 10)) == []
    assert exe.cancel() == [Cancel()]
    (finish,) = exe.on_status(Status(CANCELLED, pid, 0, 7, 0.3, 0.1, "cancelled in ...", 20))
    assert finish.result.outcome == Outcome.CANCELLED


def _running(plan, settings: ExecutiveSettings, t: float = 0.0) -> Executive:
    """An executive whose plan has started its first step at time ``t`` [s]."""
    exe = Executive(GOAL, settings)
    exe.on_time(t)
    exe.start()
    assert exe.on_plan(plan) == [Execute(plan.plan_id)]
    exe.on_time(t)
    assert exe.on_status(Status(EXECUTING, plan.plan_id, 0, 7, 0.1, 0.1, "step 1", 10)) == []
    return exe


def test_without_measurements_the_plan_is_stopped_and_the_goal_fails_naming_the_topic(
    plan,
):
    exe = _running(plan, ExecutiveSettings(measurement_timeout=2.0))
    assert exe.on_time(1.9) == []  # within the timeout, statuses keep coming
    exe.on_status(Status(EXECUTING, plan.plan_id, 0, 7, 0.5, 0.1, "step 1", 20))
    assert exe.on_time(2.1) == [Cancel()]
    assert "no measurement on /object_pose_measured for 2.1 s" in exe.feedback.message
    (finish,) = exe.on_status(Status(CANCELLED, plan.plan_id, 0, 7, 0.5, 0.1, "cancelled", 30))
    assert finish.result.outcome == Outcome.FAILED
    assert finish.result.reason.startswith("no measurement on /object_pose_measured for 2.1 s")
    assert exe.held_after == Held("cam", tuple(plan.steps[0].grasp_before))
    # measurements reset the clock: the same wait with one measurement in between is fine
    exe = _running(plan, ExecutiveSettings(measurement_timeout=2.0))
    exe.on_time(1.5)
    exe.on_measurement(5, (0, 0, 0), plan.start_orientation)
    exe.on_status(Status(EXECUTING, plan.plan_id, 0, 7, 0.5, 0.1, "step 1", 20))
    assert exe.on_time(3.0) == []


def test_open_loop_runs_the_plan_to_its_end_and_says_so(plan):
    exe = _running(plan, ExecutiveSettings(measurement_timeout=1.0, open_loop=True))
    exe.on_status(Status(EXECUTING, plan.plan_id, 3, 7, 0.5, 0.5, "step 4", 20))
    assert exe.on_time(1.5) == []
    assert exe.feedback.message.startswith("open loop: no measurement")
    exe.on_time(1.6)
    (finish,) = exe.on_status(Status(SUCCEEDED, plan.plan_id, 6, 7, 1.0, 1.0, "done", 40))
    assert finish.result.outcome == Outcome.SUCCEEDED
    assert "open loop" in finish.result.reason and "not verified" in finish.result.reason
    assert math.isnan(finish.result.final_error)
    # the next goal starts where the plan ended, with its grasp
    assert exe.pose_after[1] == tuple(plan.goal_orientation)
    assert exe.held_after == Held("cam", tuple(plan.steps[-1].grasp_after))


def test_a_silent_or_restarted_driver_ends_the_goal_and_nothing_is_held(plan):
    exe = _running(plan, ExecutiveSettings(status_timeout=3.0, measurement_timeout=60.0))
    (finish,) = exe.on_time(3.5)
    assert finish.result.outcome == Outcome.FAILED
    assert f"no status of plan {plan.plan_id!r} on /execution_status" in finish.result.reason
    assert exe.held_after is None
    exe = _running(plan, ExecutiveSettings())
    restarted = Status(int(ExecutionState.IDLE), "", -1, 0, 0, 0, "restarted: idle, no plan", 9)
    (finish,) = exe.on_status(restarted)
    assert finish.result.reason == "the driver restarted during the plan: restarted: idle, no plan"
    assert exe.held_after is None


def test_a_plan_being_checked_waits_on_the_heartbeat_then_times_out(plan):
    exe = Executive(GOAL, ExecutiveSettings(status_timeout=3.0, plan_timeout=20.0))
    exe.on_time(0.0)
    exe.start()
    exe.on_plan(plan)
    idle = Status(int(ExecutionState.IDLE), "", -1, 0, 0, 0, "started: idle", 1)
    for t in range(1, 20):  # the driver's idle heartbeat while it checks the plan
        # only the plan sent again, every resend_period (2 s): drivers drop repeats
        expected = [Execute(plan.plan_id, t // 2)] if t % 2 == 0 else []
        assert exe.on_time(float(t)) == expected
        exe.on_status(idle)
    (finish,) = exe.on_time(20.5)
    assert finish.result.reason.startswith(f"the driver did not start plan {plan.plan_id!r}")
    # without the heartbeat, the status timeout
    exe = Executive(GOAL, ExecutiveSettings(status_timeout=3.0, plan_timeout=20.0))
    exe.on_time(0.0)
    exe.start()
    exe.on_plan(plan)
    (finish,) = exe.on_time(3.5)
    assert "on /execution_status for 3.5 s" in finish.result.reason


def test_a_plan_not_heard_of_is_sent_again_until_a_status_names_it(plan):
    exe = Executive(GOAL, ExecutiveSettings(resend_period=0.5))
    exe.on_time(10.0)
    exe.start()
    assert exe.on_plan(plan) == [Execute(plan.plan_id)]
    assert exe.on_time(10.4) == []
    assert exe.on_time(10.5) == [Execute(plan.plan_id, 1)]  # lost to discovery, perhaps
    exe.on_status(Status(int(ExecutionState.IDLE), "", -1, 0, 0, 0, "idle", 1))
    assert exe.on_time(10.9) == []  # a heartbeat of any plan is not news of this one
    assert exe.on_time(11.0) == [Execute(plan.plan_id, 2)]
    # the driver names it (it checks the plan): received, never sent again
    checking = "plan 'x' received: checking it"
    exe.on_status(Status(int(ExecutionState.IDLE), plan.plan_id, -1, 0, 0, 0, checking, 2))
    assert exe.feedback.message == checking
    assert exe.on_time(11.5) == [] and exe.on_time(14.0) == []
    exe.on_status(Status(EXECUTING, plan.plan_id, -1, 7, 0.0, 0.0, "approaching", 2))
    assert exe.phase.value == "executing"
    assert exe.on_time(20.0) == []  # started: never sent again
    # a refusal of the repeat ends the goal as the first refusal would
    exe = Executive(GOAL, ExecutiveSettings(resend_period=0.5))
    exe.on_time(0.0)
    exe.start()
    exe.on_plan(plan)
    assert exe.on_time(0.6) == [Execute(plan.plan_id, 1)]
    (finish,) = exe.on_status(Status(REJECTED, plan.plan_id, -1, 0, 0, 0, "rejected: x", 3))
    assert finish.result.reason == "the driver rejected the plan: rejected: x"
    assert exe.on_time(5.0) == []


def test_an_unanswered_plan_request_times_out():
    exe = Executive(GOAL, ExecutiveSettings(plan_timeout=5.0))
    exe.on_time(100.0)
    exe.start()
    assert exe.on_time(104.0) == []
    (finish,) = exe.on_time(105.5)
    assert finish.result.reason == "no plan from the start: /plan did not answer in 5 s"


def test_a_goal_already_reached_succeeds_with_no_motion(plan):
    at_goal = replace(plan, steps=(), start_orientation=plan.goal_orientation)
    exe = Executive(GOAL, ExecutiveSettings())
    exe.start()
    (finish,) = exe.on_plan(at_goal)
    assert finish.result.outcome == Outcome.SUCCEEDED and finish.result.reason == ""
    assert finish.result.final_error < 1e-9
    assert exe.feedback.message == "already at the goal: nothing to execute"


def test_the_grasp_in_hand_survives_a_goal_for_another_object(plan):
    held = Held("cam", (0, 23, 31, 35))
    other = Executive(ReorientGoal("nosuchpart", (0, 0, 0, 1), CAM_GOAL), ExecutiveSettings(), held)
    (request,) = other.start()
    assert request.start_grasp is None
    other.on_plan(None, "UNKNOWN_OBJECT: unknown object 'nosuchpart'")
    assert other.held_after == held  # nothing was sent to the driver
    again = Executive(GOAL, ExecutiveSettings(), held, measured=((0, 0, 0), CAM_GOAL))
    (request,) = again.start()
    assert request.start_grasp == held.grasp


def test_settings_are_checked():
    with pytest.raises(ValueError, match="tolerance must be > 0"):
        ExecutiveSettings(tolerance=0.0)
    with pytest.raises(ValueError, match="measurement_timeout must be > 0 s"):
        ExecutiveSettings(measurement_timeout=0.0)
    with pytest.raises(ValueError, match="resend_period must be > 0 s"):
        ExecutiveSettings(resend_period=-1.0)
    with pytest.raises(ValueError, match="open_loop must be true or false"):
        ExecutiveSettings(open_loop=1)
    with pytest.raises(ValueError, match="goal_orientation is the zero quaternion"):
        ReorientGoal("cam", (0, 0, 0, 1), (0, 0, 0, 0))
    with pytest.raises(ValueError, match="goal_orientation must be a unit quaternion"):
        ReorientGoal("cam", (0, 0, 0, 1), (0, 0, 0, 1.1))
