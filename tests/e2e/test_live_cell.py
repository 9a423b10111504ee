"""The live cell as the ``ros2`` CLI sees it: goals, parameters and statuses over DDS.

Planner, driver (``ideal``, 5× with ``/clock``), executive and, where a test says so, the
camera run as OS processes in a namespace of their own; the test process is the
``ros2 action send_goal`` / ``ros2 param set`` / ``ros2 topic echo`` user: an rclpy
``ActionClient`` with the goal status, ``AsyncParameterClient`` on the parameter
services, subscriptions (docs/executive.md).
"""

from __future__ import annotations

import itertools

import pytest
from helpers.imports import require_module
from helpers.plans import CAM_GOAL

interfaces = require_module("probe_common.ros.interfaces")

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _set_parameter(cell, node_name: str, name: str, value) -> None:
    """``ros2 param set <node> <name> <value>`` and check it was accepted."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(cell.node, f"{cell.namespace}/{node_name}")
    cell.ros.wait_for(client.services_are_ready, 30, f"{node_name}'s parameter services")
    future = client.set_parameters([Parameter(name, value=value)])
    cell.ros.wait_for(future.done, 30, "the set answered")
    result = future.result().results[0]
    assert result.successful, result.reason


def test_without_a_camera_a_goal_ends_aborted_naming_the_topic_or_runs_open_loop(live_cell):
    from action_msgs.msg import GoalStatus
    from probe_msgs.msg import ExecutionStatus

    cell = live_cell
    statuses: list = []
    cell.node.create_subscription(
        ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, statuses.append, 500
    )
    cell.run("planner")
    cell.run("driver")
    cell.run("executive", measurement_timeout_s=2.0)
    cell.handshake()

    status, result = cell.reorient(cell.goal())
    assert status == GoalStatus.STATUS_ABORTED, cell.logs()
    topic = cell.topic("object_pose_measured")
    assert result.reason.startswith(f"no measurement on {topic} for "), result.reason
    assert "is the camera running?" in result.reason
    # the plan was stopped, not run to its end blind (statuses and the result are on
    # different topics: wait for the status)
    cell.ros.wait_for(
        lambda: any(s.state == ExecutionStatus.STATE_CANCELLED for s in statuses),
        30,
        "the driver's CANCELLED status",
    )
    assert not any(s.state == ExecutionStatus.STATE_SUCCEEDED for s in statuses)

    # A new driver (holding nothing), and open loop switched on live, as `ros2 param set`.
    cell.procs["driver"].stop()
    cell.run("driver")
    # The goal goes out at once: a plan published before the executive has matched the new
    # driver's /execute is lost, and the executive sends it again until a status names it.
    _set_parameter(cell, "probe_executive", "open_loop", True)
    statuses.clear()
    status, result = cell.reorient(cell.goal())
    assert status == GoalStatus.STATUS_SUCCEEDED, (result.reason, cell.logs())
    assert result.success and result.final_error == -1.0  # nothing measured it
    assert result.reason.startswith(f"open loop: no measurement on {topic}"), result.reason
    cell.ros.wait_for(
        lambda: any(s.state == ExecutionStatus.STATE_SUCCEEDED for s in statuses),
        30,
        "the driver's SUCCEEDED status (another topic than the result)",
    )


def test_goals_keep_the_grasp_across_failures_and_a_reached_goal_succeeds_at_once(live_cell):
    from action_msgs.msg import GoalStatus
    from probe_msgs.msg import ExecutionStatus, ManipulationPlan

    cell = live_cell
    statuses: list = []
    plans: list = []
    cell.node.create_subscription(
        ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, statuses.append, 1000
    )
    cell.node.create_subscription(ManipulationPlan, interfaces.EXECUTE_TOPIC, plans.append, 10)
    cell.run("planner")
    cell.run("driver")
    cell.run("vision")
    cell.run("executive")
    cell.handshake()

    status, result = cell.reorient(cell.goal(CAM_GOAL))
    assert status == GoalStatus.STATUS_SUCCEEDED, (result.reason, cell.logs())
    first_plan = plans[-1].plan_id

    # another object fails (the planner does not know it) ...
    status, result = cell.reorient(cell.goal(CAM_GOAL, object_name="nosuchpart"))
    assert status == GoalStatus.STATUS_ABORTED
    assert "UNKNOWN_OBJECT" in result.reason, result.reason
    # ... and the part in hand is still known: the next goal starts from it
    status, result = cell.reorient(cell.goal(IDENTITY))
    assert status == GoalStatus.STATUS_SUCCEEDED, (result.reason, cell.logs())
    assert result.reason == ""
    assert len(plans) == 2 and plans[-1].plan_id != first_plan
    assert not any(s.state == ExecutionStatus.STATE_REJECTED for s in statuses), [
        s.message for s in statuses if s.state == ExecutionStatus.STATE_REJECTED
    ]

    # the goal reached already: SUCCEEDED at once, nothing sent to the driver
    feedback: list = []
    status, result = cell.reorient(cell.goal(IDENTITY), feedback=feedback)
    assert status == GoalStatus.STATUS_SUCCEEDED, (result.reason, cell.logs())
    assert result.success and result.replans == 0 and result.final_error < 1e-6
    assert len(plans) == 2, "a plan was sent for a goal already reached"

    # the executive's handshake is no warning in the planner's log
    planner_log = cell.procs["planner"].output()
    assert "object_name is empty" not in planner_log, planner_log[-2000:]

    # /execution_status: every control tick while executing, a heartbeat while idle, and
    # every transition of both plans (compared by the driver's stamps)
    step_ns = round(0.01 * cell.time_scale * 1e9)
    for plan in plans:
        own = [s for s in statuses if s.plan_id == plan.plan_id]
        states = [s.state for s in own]
        # named at once when received (the executive stops sending it), then it runs
        assert states[0] == ExecutionStatus.STATE_IDLE
        assert own[0].message == f"plan {plan.plan_id!r} received: checking it"
        assert ExecutionStatus.STATE_EXECUTING in states[1:]
        assert ExecutionStatus.STATE_SUCCEEDED in states
        running = [_ns(s) for s in own if s.state == ExecutionStatus.STATE_EXECUTING]
        gaps = sorted(b - a for a, b in itertools.pairwise(running))
        # one per tick (a message lost by a loaded test process would show as one long gap,
        # hence the median)
        assert abs(gaps[len(gaps) // 2] - step_ns) < 1e6, gaps
        seen_steps = {s.step_index for s in own if s.state == ExecutionStatus.STATE_EXECUTING}
        assert set(range(len(plan.steps))) <= seen_steps, seen_steps
    idle = [_ns(s) for s in statuses if s.state != ExecutionStatus.STATE_EXECUTING]
    idle_gaps = [b - a for a, b in itertools.pairwise(idle) if b > a]
    # at 1 Hz of wall time and 5x, idle statuses are ~5 s of sim time apart (>> 1 tick)
    assert idle_gaps and sorted(idle_gaps)[len(idle_gaps) // 2] > 20 * step_ns, idle_gaps


def _ns(status) -> int:
    from probe_common.stamps import ns_from_stamp

    return ns_from_stamp(status.header.stamp)
