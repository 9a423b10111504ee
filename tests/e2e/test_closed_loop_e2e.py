"""Acceptance of the closed loop across OS processes (docs/executive.md).

Planner, driver (``realistic`` profile, a fixed seed, one slip injected in the middle of
the plan's first rotation), camera (``probe-vision-sim``) and executive
(``probe-executive``) run as separate processes over real DDS, on the driver's sim clock.
The test process sends a ``/reorient`` action goal and checks that the slip was published
on ``/disturbances``, that the executive saw the deviation, replanned and reached the goal
within tolerance, with the action's feedback and result saying so, and that the driver's
ground truth agrees. A second goal then starts from the part in hand and is cancelled: the
motion stops and the goal ends CANCELED.
"""

from __future__ import annotations

import math

import pytest
from helpers.imports import require_module
from helpers.live_cell import action_handshake
from helpers.plans import CAM_GOAL
from scipy.spatial.transform import Rotation

interfaces = require_module("probe_common.ros.interfaces")

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

TOLERANCE = math.radians(1.0)


def _main(module: str) -> list[str]:
    return ["-c", f"import sys; from {module} import main; sys.exit(main())"]


def test_a_slip_mid_plan_is_detected_replanned_and_the_goal_reached(
    ros_context, python_process, tmp_path
):
    require_module("probe_msgs.action")
    from action_msgs.msg import GoalStatus
    from geometry_msgs.msg import PoseStamped, Quaternion
    from probe_msgs.action import Reorient
    from probe_msgs.msg import ExecutionStatus
    from rclpy.action import ActionClient
    from std_msgs.msg import String

    sim = ["-p", "use_sim_time:=true"]
    procs = {
        "planner": python_process(
            [*_main("probe_planner.node"), "--ros-args", "-p", f"cache_dir:={tmp_path / 'c'}"]
        ),
        "driver": python_process(
            [
                *_main("probe_driver_sim.node"),
                "--ros-args",
                "-p",
                "time_scale:=5.0",
                "-p",
                "profile:=realistic",
                "-p",
                "seed:=3",
                "-p",
                "inject_slips:=1:0.5:6",
            ]
        ),
        "vision": python_process(
            [*_main("probe_driver_sim.vision_node"), "--ros-args", "-p", "profile:=realistic", *sim]
        ),
        "executive": python_process([*_main("probe_executive.node"), "--ros-args", *sim]),
    }

    def logs() -> str:
        return "\n".join(f"--- {k}\n{p.output()[-1500:]}" for k, p in procs.items())

    node = ros_context.create_node("closed_loop_client")
    disturbances: list[str] = []
    truth: list = []
    node.create_subscription(
        String, interfaces.DISTURBANCES_TOPIC, lambda m: disturbances.append(m.data), 50
    )
    node.create_subscription(PoseStamped, interfaces.OBJECT_POSE_TOPIC, truth.append, 10)
    client = ActionClient(node, Reorient, interfaces.REORIENT_ACTION)
    ros_context.wait_for(client.server_is_ready, 60, "the /reorient action server")

    goal = Reorient.Goal(
        object_name="cam",
        start_orientation=Quaternion(w=1.0),
        goal_orientation=Quaternion(x=CAM_GOAL[0], y=CAM_GOAL[1], z=CAM_GOAL[2], w=CAM_GOAL[3]),
        tolerance=TOLERANCE,
    )
    action_handshake(client, ros_context)
    feedback: list = []
    sent = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
    ros_context.wait_for(sent.done, 30, "the goal accepted")
    handle = sent.result()
    assert handle is not None and handle.accepted, logs()
    result_future = handle.get_result_async()
    ros_context.wait_for(result_future.done, 300, "the /reorient result")
    result = result_future.result().result

    assert result.success, (result.reason, logs())
    assert result.replans >= 1, logs()
    assert 0.0 <= result.final_error <= TOLERANCE
    assert any("slipped at step 1" in d and '"kind": "injected"' in d for d in disturbances)
    # the feedback showed the deviation, the replan and the steps of both plans
    assert max(f.current_error for f in feedback) > TOLERANCE
    assert any(f.replans >= 1 for f in feedback)
    assert any("replanning" in f.message for f in feedback)
    assert any(f.step_count > 0 and f.step_index >= 0 for f in feedback)
    # the driver's ground truth is at the goal too (the camera's error is a fraction of 1°)
    ros_context.wait_for(lambda: bool(truth), 10, "a ground-truth pose")
    q = truth[-1].pose.orientation
    error = (
        Rotation.from_quat([q.x, q.y, q.z, q.w]).inv() * Rotation.from_quat(CAM_GOAL)
    ).magnitude()
    assert math.degrees(error) < 1.5

    # A second goal starts from the part in hand (the measured pose, the held grasp);
    # cancelling it stops the motion and the goal ends CANCELED.
    statuses: list = []
    node.create_subscription(
        ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, statuses.append, 100
    )
    feedback.clear()
    goal.goal_orientation = Quaternion(w=1.0)
    sent = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
    ros_context.wait_for(sent.done, 30, "the second goal accepted")
    second = sent.result()
    assert second.accepted
    ros_context.wait_for(
        lambda: any(f.step_index >= 0 for f in feedback), 120, "the second plan's steps"
    )
    cancel = second.cancel_goal_async()
    ros_context.wait_for(cancel.done, 30, "the cancel answered")
    result_future = second.get_result_async()
    ros_context.wait_for(result_future.done, 60, "the cancelled goal's result")
    assert result_future.result().status == GoalStatus.STATUS_CANCELED, logs()
    assert not result_future.result().result.success
    ros_context.wait_for(
        lambda: any(s.state == ExecutionStatus.STATE_CANCELLED for s in statuses),
        10,
        "the driver's CANCELLED status",
    )
    assert not any(s.state == ExecutionStatus.STATE_REJECTED for s in statuses), logs()
