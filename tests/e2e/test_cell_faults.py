"""Faults of the live cell during a ``/reorient`` goal, each across OS processes.

Planner, driver (5×, ``/clock``), camera, executive and a recorder run as processes in a
namespace of their own; the test process is the action client. Each fault ends with a
clear action result, the driver's motion stopped or finished, the reason in the recording
(``/executive_events``), and nothing hangs (docs/robustness.md, "Faults of the live
cell"):

- the planner killed (SIGKILL) while a goal runs, a replan then needed (a slip injected);
- the camera killed mid-goal;
- the driver killed mid-goal and restarted;
- a second client sending a goal while one runs: rejected, the first goal unharmed.
"""

from __future__ import annotations

import json
import signal
import time

import pytest
from helpers.imports import require_module

interfaces = require_module("probe_common.ros.interfaces")

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

RECORDED = ("executive_events", "execution_status", "object_pose_measured")


def _events(cell, path) -> list[dict]:
    """The executive's events in the recording (the recorder stopped first)."""
    from probe_cell.mcap_io.reader import iter_decoded_messages

    assert cell.procs["recorder"].stop(signal.SIGTERM, 20) == 0, cell.logs()
    topic = cell.topic("executive_events")
    return [json.loads(m.data) for _, m in iter_decoded_messages(path, topics=[topic])]


def _start(cell, tmp_path, **executive):
    cell.run("planner")
    cell.run("driver", **executive.pop("driver", {}))
    cell.run("vision")
    # The recorder before the executive, so that it holds the whole goal (an event sent
    # before the two matched still arrives: the events are transient local).
    recorder = cell.record(tmp_path / "run.mcap", RECORDED)
    cell.run("executive", **executive)
    cell.handshake()
    return recorder


def _wait_steps(cell, feedback: list, what: str) -> None:
    cell.ros.wait_for(lambda: any(f.step_index >= 0 for f in feedback), 120, what)


def _report(fault: str, since: float, result) -> None:
    """One line for docs/robustness.md (``pytest -s`` shows it); not an assertion."""
    print(f"\n[fault] {fault}: ended {time.monotonic() - since:.1f} s later: {result.reason}")


def test_the_planner_killed_mid_goal_ends_it_with_the_reason(live_cell, tmp_path):
    from action_msgs.msg import GoalStatus

    cell = live_cell
    # a 6° slip in the middle of step 1 needs a replan, after the planner is gone
    _start(cell, tmp_path, plan_timeout_s=30.0, driver={"inject_slips": "1:0.5:6", "seed": 3})
    feedback: list = []
    handle = cell.send(cell.goal(), feedback)
    assert handle.accepted
    cell.ros.wait_for(lambda: any(f.step_count > 0 for f in feedback), 120, "the first plan")
    killed = time.monotonic()
    cell.procs["planner"].stop(signal.SIGKILL)
    status, result = cell.result(handle, 120)
    _report("planner killed", killed, result)
    assert status == GoalStatus.STATUS_ABORTED, (result.reason, cell.logs())
    assert result.reason == "no plan from the measured orientation: /plan did not answer in 30 s"
    assert result.replans == 1
    events = _events(cell, tmp_path / "run.mcap")
    assert [e["event"] for e in events if e["event"] != "result"][-2:] == ["goal", "replan"]
    assert events[-1] == {**events[-1], "event": "result", "outcome": "failed"}
    assert events[-1]["reason"] == result.reason


def test_the_camera_stopping_mid_goal_stops_the_plan_and_ends_the_goal(live_cell, tmp_path):
    from action_msgs.msg import GoalStatus
    from probe_msgs.msg import ExecutionStatus

    cell = live_cell
    statuses: list = []
    cell.node.create_subscription(
        ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, statuses.append, 500
    )
    _start(cell, tmp_path, measurement_timeout_s=2.0)
    feedback: list = []
    handle = cell.send(cell.goal(), feedback)
    assert handle.accepted
    _wait_steps(cell, feedback, "the plan's first step")
    killed = time.monotonic()
    cell.procs["vision"].stop(signal.SIGKILL)
    status, result = cell.result(handle, 120)
    _report("camera killed", killed, result)
    assert status == GoalStatus.STATUS_ABORTED, (result.reason, cell.logs())
    topic = cell.topic("object_pose_measured")
    assert result.reason.startswith(f"no measurement on {topic} for 2."), result.reason
    assert result.reason.endswith("is the camera running? The plan was stopped")
    cell.ros.wait_for(
        lambda: any(s.state == ExecutionStatus.STATE_CANCELLED for s in statuses),
        30,
        "the plan stopped on the driver",
    )
    assert not any(s.state == ExecutionStatus.STATE_SUCCEEDED for s in statuses)
    events = _events(cell, tmp_path / "run.mcap")
    assert events[-1]["event"] == "result" and events[-1]["reason"] == result.reason


def test_the_driver_restarted_mid_goal_ends_it_and_nothing_is_held(live_cell, tmp_path):
    from action_msgs.msg import GoalStatus

    cell = live_cell
    _start(cell, tmp_path, status_timeout_s=60.0, measurement_timeout_s=60.0)
    feedback: list = []
    handle = cell.send(cell.goal(), feedback)
    assert handle.accepted
    _wait_steps(cell, feedback, "the plan's first step")
    killed = time.monotonic()
    cell.procs["driver"].stop(signal.SIGKILL)
    cell.run("driver")
    status, result = cell.result(handle, 120)
    _report("driver restarted", killed, result)
    assert status == GoalStatus.STATUS_ABORTED, (result.reason, cell.logs())
    assert result.reason.startswith("the driver restarted during the plan: started: idle"), (
        result.reason
    )
    # the cell goes on: the next goal, planned with nothing in hand, reaches the goal
    # (its plan may go out before the executive matched the new driver: it is resent)
    status, again = cell.reorient(cell.goal())
    assert status == GoalStatus.STATUS_SUCCEEDED, (again.reason, cell.logs())
    events = _events(cell, tmp_path / "run.mcap")
    results = [e for e in events if e["event"] == "result"]  # after the handshake's goal
    assert [e["outcome"] for e in results[-2:]] == ["failed", "succeeded"], results
    assert results[-2]["reason"] == result.reason


def test_a_second_client_is_rejected_while_a_goal_runs(live_cell, tmp_path):
    from action_msgs.msg import GoalStatus
    from probe_msgs.action import Reorient
    from rclpy.action import ActionClient

    cell = live_cell
    _start(cell, tmp_path)
    other = ActionClient(
        cell.ros.create_node("second_client", namespace=cell.namespace), Reorient, "reorient"
    )
    cell.ros.wait_for(other.server_is_ready, 60, "the action server for the second client")
    feedback: list = []
    handle = cell.send(cell.goal(), feedback)
    assert handle.accepted
    _wait_steps(cell, feedback, "the plan's first step")
    sent = other.send_goal_async(cell.goal((0.0, 0.0, 0.0, 1.0)))
    cell.ros.wait_for(sent.done, 60, "the second goal answered")
    assert not sent.result().accepted
    status, result = cell.result(handle, 300)
    assert status == GoalStatus.STATUS_SUCCEEDED, (result.reason, cell.logs())
    print(f"\n[fault] second client: rejected; first goal error {result.final_error:.4f} rad")
    events = _events(cell, tmp_path / "run.mcap")
    rejected = [e for e in events if e["event"] == "rejected"]
    assert rejected and rejected[0]["reason"] == "a reorientation of 'cam' is running"
    assert events[-1]["event"] == "result" and events[-1]["outcome"] == "succeeded"
