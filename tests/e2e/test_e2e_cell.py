"""End to end across OS processes: planner, driver and recorder talk over real DDS.

The test process is the client: it calls ``/plan``, sends the plan to ``/execute``, waits
for the driver to finish, stops the recorder with SIGTERM and reads the MCAP back with the
mcap reader and its ROS 2 decoder. Then ``probe-replay`` re-publishes the recording and the
tip-pose stream received must equal the recorded one.
"""

from __future__ import annotations

import signal

import numpy as np
import pytest
from helpers.imports import require_module
from helpers.ros import plan_service_handshake
from scipy.spatial.transform import Rotation

interfaces = require_module("probe_common.ros.interfaces")

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

GOAL = tuple(
    float(v) for v in Rotation.from_rotvec(np.radians(120) * np.array([0, 0.6, 0.8])).as_quat()
)


def _main(module: str) -> list[str]:
    return ["-c", f"import sys; from {module} import main; sys.exit(main())"]


def _read(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, ros_msg in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, ros_msg))
    return out


def test_plan_execute_record_replay(ros_context, python_process, tmp_path):
    require_module("probe_msgs.srv")
    from geometry_msgs.msg import PoseArray, Quaternion
    from probe_msgs.msg import ExecutionStatus, ManipulationPlan
    from probe_msgs.srv import Plan as PlanSrv

    from probe_planner.conversions import plan_document_from_msg

    mcap_path = tmp_path / "run.mcap"
    cache = tmp_path / "cache"
    planner = python_process(
        [*_main("probe_planner.node"), "--ros-args", "-p", f"cache_dir:={cache}"]
    )
    driver = python_process(
        [*_main("probe_driver_sim.node"), "--ros-args", "-p", "time_scale:=20.0"]
    )
    recorder = python_process([*_main("probe_cell.recorder"), "--output", str(mcap_path)])

    node = ros_context.create_node("e2e_client")
    statuses: list = []
    node.create_subscription(
        ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, statuses.append, 100
    )
    tips: list = []
    node.create_subscription(PoseArray, interfaces.TIP_POSES_TOPIC, tips.append, 100)
    execute_pub = node.create_publisher(
        ManipulationPlan, interfaces.EXECUTE_TOPIC, interfaces.TOPIC_QOS
    )
    client = node.create_client(PlanSrv, interfaces.PLAN_SERVICE)
    ros_context.wait_for(client.service_is_ready, 60, "the /plan service")
    plan_service_handshake(client, executor=ros_context.executor)
    ros_context.wait_for(
        lambda: execute_pub.get_subscription_count() >= 2,
        60,
        "driver and recorder subscribed to /execute",
    )

    req = PlanSrv.Request()
    req.object_name = "cam"
    req.start_orientation = Quaternion(w=1.0)
    req.goal_orientation = Quaternion(x=GOAL[0], y=GOAL[1], z=GOAL[2], w=GOAL[3])
    future = client.call_async(req)
    ros_context.wait_for(future.done, 120, "the /plan response")
    res = future.result()
    assert res.success, (res.error_code, res.message, planner.output()[-2000:])
    assert len(res.plan.steps) > 0

    execute_pub.publish(res.plan)
    ros_context.wait_for(
        lambda: any(
            s.state == ExecutionStatus.STATE_SUCCEEDED and s.plan_id == res.plan.plan_id
            for s in statuses
        ),
        120,
        "the driver to finish the plan",
    )
    assert not any(
        s.state in (ExecutionStatus.STATE_REJECTED, ExecutionStatus.STATE_FAILED) for s in statuses
    )
    # The recorder receives what we receive: once 30 more tip samples (0.3 s at 100 Hz)
    # reached us after the end, the final poses have reached it too. (Tips, not statuses:
    # the idle driver's status is a 1 Hz heartbeat.)
    n_done = len(tips)
    ros_context.wait_for(lambda: len(tips) >= n_done + 30, 30, "tip samples after the end")

    # Stop the driver (its idle stream would mix with the replay) and the recorder.
    driver.popen.terminate()
    planner.popen.terminate()
    recorder.popen.send_signal(signal.SIGTERM)
    assert recorder.popen.wait(timeout=20) == 0, recorder.output()[-2000:]
    assert driver.popen.wait(timeout=20) is not None  # gone before the replay starts

    rec = _read(mcap_path)
    # The plan is in the recording, complete.
    plans = [m for _, m in rec["/execute"]]
    assert len(plans) == 1 and plans[0].plan_id == res.plan.plan_id
    # Rebuilt from the fields (the planner sends no JSON copy unless asked).
    doc = plan_document_from_msg(plans[0])
    assert doc["format"] == "probe-plan/1" and len(doc["steps"]) == len(res.plan.steps)
    points_m = np.array([c["point"] for c in doc["contacts"]]) * 1e-6
    by_probe = [
        {
            g[k]
            for s in doc["steps"]
            for g in (s.get("grasp"), s.get("grasp_before"), s.get("grasp_after"))
            if g and g[k]
        }
        for k in range(4)
    ]

    # Tips vs c + R p at every sample where the object is held.
    poses = {(m.header.stamp.sec, m.header.stamp.nanosec): m.pose for _, m in rec["/object_pose"]}
    # Samples of the plan's steps (the approach to the start grasp comes before step 0).
    in_steps = {
        (m.header.stamp.sec, m.header.stamp.nanosec)
        for _, m in rec["/execution_status"]
        if m.step_index >= 0 or m.state == ExecutionStatus.STATE_SUCCEEDED
    }
    checked = 0
    for _, tips in rec["/tip_poses"]:
        key = (tips.header.stamp.sec, tips.header.stamp.nanosec)
        if key not in poses or key not in in_steps:
            continue
        pose = poses[key]
        c = np.array([pose.position.x, pose.position.y, pose.position.z])
        R = Rotation.from_quat(
            [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
        )
        touching = 0
        for k, tip in enumerate(tips.poses):
            t = np.array([tip.position.x, tip.position.y, tip.position.z])
            cand = np.array(sorted(by_probe[k])) - 1
            if len(cand) and np.min(np.linalg.norm(c + R.apply(points_m[cand]) - t, axis=1)) < 1e-9:
                touching += 1
        assert touching >= 3, f"object held by {touching} probes at stamp {key}"
        checked += 1
    assert checked > 50

    # The object ends at the goal.
    last = rec["/object_pose"][-1][1].pose.orientation
    q_end = [last.x, last.y, last.z, last.w]
    assert (Rotation.from_quat(q_end).inv() * Rotation.from_quat(GOAL)).magnitude() < 1e-6

    # Replay reproduces the tip-pose stream, count and content.
    received: list = []
    node.create_subscription(PoseArray, interfaces.TIP_POSES_TOPIC, received.append, 5000)
    replay = python_process(
        [
            *_main("probe_cell.replay"),
            str(mcap_path),
            "--topics",
            "/tip_poses",
            "--rate",
            "4",
            "--wait-for-subscribers",
            "20",
        ]
    )
    expected = [m for _, m in rec["/tip_poses"]]
    # Keep waiting after a clean exit (the tail may still be queued in our reader); stop
    # early only if the replayer failed.
    ros_context.wait_for(
        lambda: len(received) >= len(expected) or replay.popen.poll() not in (None, 0),
        120,
        "the replayed tip poses",
    )
    assert len(received) == len(expected), (len(received), len(expected), replay.output()[-1500:])
    for a, b in zip(received, expected, strict=True):
        assert (a.header.stamp.sec, a.header.stamp.nanosec) == (
            b.header.stamp.sec,
            b.header.stamp.nanosec,
        )
        assert [(p.position.x, p.position.y, p.position.z) for p in a.poses] == [
            (p.position.x, p.position.y, p.position.z) for p in b.poses
        ]
    assert replay.popen.wait(timeout=30) == 0, replay.output()[-2000:]
