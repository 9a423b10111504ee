"""A plan on stages driven by a joint trajectory controller, end to end: plan →
``probe-trajectory-bridge`` → the simulator's controller interface
(``<controller>/joint_trajectory``, feedback on ``joint_states``) → the same tip poses as
the simulator running the plan directly (within 0.1 µm at every sample), with the
``/execute`` / ``/execution_status`` contract of the simulator.

Three processes: a simulator driven only through its controller interface (namespace
``stages``), the bridge (namespace ``bridge``) and, beside them, a simulator that runs the
same plan directly (namespace ``direct``). Both runs are compared with the trajectory the
driver builds for the plan from home (``prepare_execution``), at each sample's stamp: the
direct run at the stamp since its first EXECUTING status (the tick it started at), the
bridge run at the stamp since the joint command's ``header.stamp`` (when its first point
is due)."""

from __future__ import annotations

import uuid

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

EXECUTING, SUCCEEDED = 1, 2
CODE = "import sys; from {m} import main; sys.exit(main())"


# (cam_driver_plan first: the plan is made before rclpy starts in this process.)
def test_bridge_runs_a_plan_like_the_simulator(
    cam_driver_plan, python_process, ros_context, ros_import, stages, home
):
    ros_import("probe_msgs.msg")
    from geometry_msgs.msg import PoseArray
    from probe_msgs.msg import ExecutionStatus, ManipulationPlan
    from trajectory_msgs.msg import JointTrajectory

    from probe_common.stamps import ns_from_stamp
    from probe_driver.conversions import plan_msg_from_driver_plan
    from probe_driver.plan_records import DriverState
    from probe_driver.validation import prepare_execution

    tag = uuid.uuid4().hex[:6]
    stages_ns, bridge_ns, direct_ns = f"/stages_{tag}", f"/bridge_{tag}", f"/direct_{tag}"
    controller = f"{stages_ns}/joint_trajectory_controller"
    sims = []
    for ns in (stages_ns, direct_ns):
        sims += [
            python_process(
                ["-c", CODE.format(m="probe_driver_sim.node"), "--ros-args", "-r", f"__ns:={ns}"]
            )
        ]
    bridge = python_process(
        [
            "-c",
            CODE.format(m="probe_driver.bridge_node"),
            "--ros-args",
            "-r",
            f"__ns:={bridge_ns}",
            "-p",
            f"controller:={controller}",
            "-p",
            f"joint_states_topic:={stages_ns}/joint_states",
        ]
    )
    node = ros_context.create_node(f"bridge_test_{tag}")
    got: dict[str, list] = {
        "stages": [],
        "direct": [],
        "status": [],
        "direct_status": [],
        "command": [],
    }

    def tips(key):
        def on(msg):
            pts = np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses])
            got[key].append((ns_from_stamp(msg.header.stamp), pts * 1e6))

        return on

    node.create_subscription(PoseArray, f"{stages_ns}/tip_poses", tips("stages"), 5000)
    node.create_subscription(PoseArray, f"{direct_ns}/tip_poses", tips("direct"), 5000)
    node.create_subscription(
        ExecutionStatus, f"{bridge_ns}/execution_status", got["status"].append, 5000
    )
    node.create_subscription(
        ExecutionStatus, f"{direct_ns}/execution_status", got["direct_status"].append, 5000
    )
    node.create_subscription(
        JointTrajectory, f"{controller}/joint_trajectory", got["command"].append, 10
    )
    to_bridge = node.create_publisher(ManipulationPlan, f"{bridge_ns}/execute", 10)
    to_direct = node.create_publisher(ManipulationPlan, f"{direct_ns}/execute", 10)

    def ready() -> bool:
        return bool(
            to_bridge.get_subscription_count() > 0
            and to_direct.get_subscription_count() > 0
            and got["status"]  # the bridge has feedback from the stages
            and got["stages"]
            and got["direct"]
        )

    try:
        ros_context.wait_for(ready, 240, "the three processes")
    except TimeoutError:
        logs = "\n".join(p.output()[-1500:] for p in (*sims, bridge))
        counts = {k: len(v) for k, v in got.items()}
        raise AssertionError(f"not ready: {counts}\n{logs}") from None
    plan_msg = plan_msg_from_driver_plan(cam_driver_plan)
    to_bridge.publish(plan_msg)
    to_direct.publish(plan_msg)

    def ended(key):
        return [s for s in got[key] if s.plan_id == cam_driver_plan.plan_id and s.state >= 2]

    ros_context.wait_for(lambda: ended("status") and ended("direct_status"), 180, "both runs")
    assert ended("status")[0].state == SUCCEEDED, ended("status")[0].message
    assert ended("direct_status")[0].state == SUCCEEDED, ended("direct_status")[0].message
    assert "finished" in ended("status")[0].message

    # the same statuses: the same steps reported in the same order
    def steps(key):
        seen = []
        for s in got[key]:
            if s.state == EXECUTING and s.plan_id == cam_driver_plan.plan_id:
                if not seen or seen[-1] != s.step_index:
                    seen.append(s.step_index)
        return seen

    assert steps("status") == steps("direct_status") == list(range(-1, len(cam_driver_plan.steps)))

    reference = prepare_execution(cam_driver_plan, stages, DriverState(home), 0.01)
    (command,) = got["command"]
    assert list(command.joint_names)[:3] == ["probe1_x", "probe1_y", "probe1_z"]
    start_ns = ns_from_stamp(command.header.stamp)
    direct_start = min(
        ns_from_stamp(s.header.stamp)
        for s in got["direct_status"]
        if s.state == EXECUTING and s.plan_id == cam_driver_plan.plan_id
    )

    def errors(samples, t0_ns):
        stamps = np.array([t for t, _ in samples if t >= t0_ns])
        measured = np.array([p for t, p in samples if t >= t0_ns])
        ref = reference.sample((stamps - t0_ns) * 1e-9).tips_world
        return np.linalg.norm(measured - ref, axis=2).max(axis=1), stamps

    bridge_err, bridge_stamps = errors(got["stages"], start_ns)
    direct_err, direct_stamps = errors(got["direct"], direct_start)
    span = (reference.duration - 0.05) * 1e9
    assert bridge_stamps[-1] - start_ns > span and direct_stamps[-1] - direct_start > span
    assert direct_err.max() < 1e-6, direct_err.max()
    assert bridge_err.max() < 0.1, f"bridge path off the direct one by {bridge_err.max():.4f} µm"
    print(f"bridge vs direct path: max {bridge_err.max():.2e} µm over {bridge_err.size} samples")
    # before its start the stages held still at home
    before = [p for t, p in got["stages"] if t < start_ns]
    assert before and all(np.allclose(p, home, atol=1e-9) for p in before)
    assert bridge.alive()
