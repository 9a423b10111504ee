"""The driver as a managed node, across processes: ``probe-driver-sim --no-autostart`` in
its own process, driven through its lifecycle services exactly as ``ros2 lifecycle set`` /
``get`` drive it (lifecycle_msgs/srv/ChangeState and GetState on ``<node>/change_state``,
``<node>/get_state``). A plan sent to an inactive driver is refused with the reason and
nothing moves; deactivating stops a running plan where the stages are and holds."""

from __future__ import annotations

import signal
import uuid

import numpy as np
import pytest
from helpers.ros import wait_for

pytestmark = [pytest.mark.ros, pytest.mark.e2e, pytest.mark.slow]

EXECUTING, SUCCEEDED, CANCELLED, REJECTED = 1, 2, 3, 4


def test_lifecycle_transitions_across_processes(python_process, ros_context, ros_import, stages):
    ros_import("probe_msgs.msg")
    from lifecycle_msgs.msg import State, Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    from probe_msgs.msg import ExecutionStatus, ManipulationPlan
    from sensor_msgs.msg import JointState

    from probe_driver.conversions import plan_msg_from_driver_plan
    from probe_driver_sim.synthetic import default_synthetic_plan

    ns = f"/lc_{uuid.uuid4().hex[:8]}"
    child = python_process(
        [
            "-c",
            "import sys; from probe_driver_sim.node import main; sys.exit(main())",
            "--no-autostart",
            "--ros-args",
            "-r",
            f"__ns:={ns}",
            "-p",
            "time_scale:=2.0",
        ]
    )
    node = ros_context.create_node("lifecycle_client", namespace=ns)
    get_state = node.create_client(GetState, "probe_driver_sim/get_state")
    change_state = node.create_client(ChangeState, "probe_driver_sim/change_state")
    execute = node.create_publisher(ManipulationPlan, "execute", 10)
    statuses: list = []
    joints: list = []
    node.create_subscription(ExecutionStatus, "execution_status", statuses.append, 1000)
    node.create_subscription(JointState, "joint_states", joints.append, 1000)

    def call(client, request):
        ros_context.wait_for(client.service_is_ready, 30, f"{client.srv_name}")
        # Lifecycle services are not idempotent (a second configure fails): one call,
        # sent once both directions are matched (get_state answered first, below).
        future = client.call_async(request)
        ros_context.wait_for(future.done, 30, f"the answer of {client.srv_name}")
        return future.result()

    def state_id() -> int:
        ros_context.wait_for(get_state.service_is_ready, 30, "get_state")
        for _ in range(10):  # idempotent: resent until answered (the handshake)
            future = get_state.call_async(GetState.Request())
            try:
                ros_context.wait_for(future.done, 3, "get_state answer")
            except TimeoutError:
                continue
            return future.result().current_state.id
        raise AssertionError("get_state never answered")

    def transition(tid: int) -> bool:
        return call(change_state, ChangeState.Request(transition=Transition(id=tid))).success

    def send(plan_id: str) -> None:
        execute.publish(plan_msg_from_driver_plan(default_synthetic_plan(stages, plan_id)))

    def status_of(plan_id: str, state: int) -> list:
        return [s for s in statuses if s.plan_id == plan_id and s.state == state]

    # unconfigured: no control loop, nothing published
    assert state_id() == State.PRIMARY_STATE_UNCONFIGURED
    assert not joints

    # configure: the loop runs and holds; plans are refused (inactive)
    assert transition(Transition.TRANSITION_CONFIGURE)
    assert state_id() == State.PRIMARY_STATE_INACTIVE
    ros_context.wait_for(lambda: execute.get_subscription_count() > 0, 20, "the driver's /execute")
    ros_context.wait_for(lambda: len(joints) > 5, 20, "joint states while inactive")
    home = np.array(joints[-1].position)
    send("early")
    ros_context.wait_for(lambda: status_of("early", REJECTED), 20, "the refusal")
    assert "inactive" in status_of("early", REJECTED)[0].message
    n = len(joints)
    ros_context.wait_for(lambda: len(joints) > n + 20, 20, "more joint states")
    assert all(np.allclose(j.position, home, atol=0) for j in joints), "nothing may move"
    assert not status_of("early", EXECUTING)

    # activate: plans run
    assert transition(Transition.TRANSITION_ACTIVATE)
    assert state_id() == State.PRIMARY_STATE_ACTIVE
    send("run")
    ros_context.wait_for(lambda: status_of("run", EXECUTING), 30, "the plan running")
    ros_context.wait_for(
        lambda: not np.allclose(joints[-1].position, home, atol=1e-9), 30, "motion"
    )

    # deactivate: the plan stops where the stages are and they hold there
    assert transition(Transition.TRANSITION_DEACTIVATE)
    assert state_id() == State.PRIMARY_STATE_INACTIVE
    ros_context.wait_for(lambda: status_of("run", CANCELLED), 20, "the cancel on deactivate")
    assert not status_of("run", SUCCEEDED)
    n = len(joints)
    ros_context.wait_for(lambda: len(joints) > n + 20, 20, "joint states after the stop")
    held = [np.array(j.position) for j in joints[n:]]
    assert all(np.array_equal(p, held[0]) for p in held), "the stages hold"
    send("late")
    ros_context.wait_for(lambda: status_of("late", REJECTED), 20, "the refusal")
    assert "inactive" in status_of("late", REJECTED)[0].message

    # cleanup: back to unconfigured, the loop stops; shutdown: finalized
    assert transition(Transition.TRANSITION_CLEANUP)
    assert state_id() == State.PRIMARY_STATE_UNCONFIGURED
    ros_context.wait_for(
        lambda: execute.get_subscription_count() == 0, 20, "the driver's /execute gone"
    )
    # configure again (parameters read again), then shut down from inactive
    assert transition(Transition.TRANSITION_CONFIGURE)
    assert state_id() == State.PRIMARY_STATE_INACTIVE
    ros_context.wait_for(lambda: execute.get_subscription_count() > 0, 20, "/execute again")
    assert transition(Transition.TRANSITION_INACTIVE_SHUTDOWN)
    assert state_id() == State.PRIMARY_STATE_FINALIZED
    assert child.alive()
    child.popen.send_signal(signal.SIGINT)
    assert child.popen.wait(timeout=20) == 0, child.output()
    wait_for(lambda: not child.alive(), 5)
