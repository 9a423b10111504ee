"""Faults across OS processes over real DDS: crashes and restarts of the cell's nodes.

- The driver killed (SIGKILL) mid-plan and restarted comes back safe: IDLE, no plan, no
  object held, the probes at their last published positions (its ``state_file``), its
  status saying it restarted and which plan was abandoned; nothing moves until a new plan,
  and a new plan then runs from where the probes are.
- The planner killed (SIGKILL) after building a graph and restarted answers its first
  ``/plan`` from the disk cache (log line "loaded from cache", ``GraphStats.source``),
  many times faster, with the same plan.
- The recorder stopped by SIGTERM right after a burst records every message already
  delivered to it (it drains its queues before closing the file).

The recorder's SIGTERM-leaves-a-complete-file and SIGKILL-then-``probe-mcap-recover``
cases are in tests/e2e/test_recorder.py. The pure part of the driver's state file (parsing,
checks, messages) is tested here too.
"""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
from helpers.imports import require_module
from helpers.ros import wait_for

from probe_driver.errors import DriverConfigError
from probe_driver_sim.driver import (
    STARTED_MESSAGE,
    DriverSnapshot,
    ExecutionState,
    restart_message,
)

interfaces = require_module("probe_common.ros.interfaces")

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

EXECUTING, SUCCEEDED, IDLE = 1, 2, 0


def _main(module: str) -> list[str]:
    return ["-c", f"import sys; from {module} import main; sys.exit(main())"]


def _um(point) -> np.ndarray:
    return np.array([point.x, point.y, point.z]) * 1e6


# -- the driver's state file (pure) ----------------------------------------------------------


def test_snapshot_round_trip_and_checks(stages, home):
    rng = np.random.default_rng(11)
    lo = np.array([s.stage_min for s in stages])
    hi = np.array([s.stage_max for s in stages])
    tips = lo + rng.uniform(0.1, 0.9, size=(4, 3)) * (hi - lo)
    snap = DriverSnapshot(tips, ExecutionState.EXECUTING, "plan-a", 2, 5)
    back = DriverSnapshot.from_json(snap.to_json(), stages)
    assert back.same_as(snap) and np.array_equal(back.tips_world, tips)  # JSON floats round-trip
    assert not back.same_as(DriverSnapshot(tips, ExecutionState.SUCCEEDED, "plan-a", 2, 5))
    assert not back.same_as(DriverSnapshot(tips + 1e-9, ExecutionState.EXECUTING, "plan-a", 2, 5))

    doc = json.loads(snap.to_json())
    outside = json.loads(snap.to_json())
    outside["tips_world_um"][2][1] = float(hi[2, 1] + 1.0)
    cases = {
        "not json {": "not JSON",
        json.dumps(
            {**doc, "format": "other/9"}
        ): "format must be 'probe-driver-state/1', got 'other/9'",
        json.dumps([1, 2]): "got 'list'",
        json.dumps({**doc, "tips_world_um": [[0, 0, 0]] * 3}): "must be 4 × 3 finite numbers",
        json.dumps({**doc, "tips_world_um": [[float("nan")] * 3] * 4}): "must be 4 × 3 finite",
        json.dumps({**doc, "state": "DANCING"}): "DANCING",
        json.dumps({k: v for k, v in doc.items() if k != "tips_world_um"}): "tips_world_um",
        json.dumps(outside): "puts probe 3 at",
    }
    for text, reason in cases.items():
        with pytest.raises(DriverConfigError, match=reason.replace("(", r"\(")):
            DriverSnapshot.from_json(text, stages)


def test_restart_messages(home):
    mid = restart_message(DriverSnapshot(home, ExecutionState.EXECUTING, "p1", 3, 7), "f.json")
    assert mid.startswith("restarted: idle, no plan, no object held")
    assert "last recorded positions (f.json)" in mid
    # index 3 is the fourth step: people read steps from 1
    assert "plan 'p1' was interrupted in step 4 of 7 and is abandoned" in mid
    approach = restart_message(DriverSnapshot(home, ExecutionState.EXECUTING, "p1", -1, 7), "f")
    assert "interrupted during the approach" in approach
    done = restart_message(DriverSnapshot(home, ExecutionState.SUCCEEDED, "p1", 6, 7), "f")
    assert done.endswith("last state SUCCEEDED") and "interrupted" not in done
    assert "no plan" in STARTED_MESSAGE and "started" in STARTED_MESSAGE


def test_unusable_state_file_starts_at_home(ros_context, ros_import, tmp_path, home):
    ros_import("probe_msgs.msg")
    from rclpy.parameter import Parameter

    from probe_driver_sim.node import DriverSimNode

    path = tmp_path / "state.json"
    path.write_text('{"format": "probe-driver-state/1", "tips_world_um": "garbage"')
    node = DriverSimNode(
        context=ros_context.context,
        namespace="/unusable_state",
        parameter_overrides=[Parameter("state_file", value=str(path))],
    )
    ros_context.nodes.append(node)
    status = node.driver.status
    assert status.state == ExecutionState.IDLE
    assert status.message.startswith(STARTED_MESSAGE) and "unusable" in status.message
    assert np.array_equal(node.driver.state.tips_world, home)
    assert not node.driver.state.holding
    # The first tick replaces the damaged file by a good one.
    ros_context.executor.add_node(node)
    wait_for(
        lambda: path.read_text().endswith("}") and "IDLE" in path.read_text(),
        5.0,
        executor=ros_context.executor,
        message="the state file to be rewritten",
    )
    assert DriverSnapshot.from_json(path.read_text(), node.driver.stages).same_as(
        DriverSnapshot(home, ExecutionState.IDLE)
    )


# -- driver killed mid-plan ------------------------------------------------------------------


@pytest.mark.e2e
def test_driver_killed_mid_plan_restarts_idle_where_it_was(
    ros_context, ros_import, python_process, tmp_path, stages, home
):
    ros_import("probe_msgs.msg")
    from geometry_msgs.msg import PoseArray, PoseStamped
    from probe_msgs.msg import ExecutionStatus, ManipulationPlan

    from probe_common.stamps import ns_from_stamp as stamp_ns
    from probe_driver.conversions import plan_msg_from_driver_plan
    from probe_driver_sim.synthetic import default_synthetic_plan

    # Slow enough that plan-a is still running when the kill lands, even if this process
    # sees its statuses late (about 2 s of plan left once it reached step 0).
    time_scale = 4.0
    state_file = tmp_path / "driver-state.json"
    args = [
        *_main("probe_driver_sim.node"),
        "--ros-args",
        "-p",
        f"time_scale:={time_scale}",
        "-p",
        f"state_file:={state_file}",
    ]
    node = ros_context.create_node("fault_client")
    tips: list[np.ndarray] = []
    tip_stamps: list[int] = []  # [ns], the driver's clock
    objects: list = []
    statuses: list = []
    node.create_subscription(
        PoseArray,
        interfaces.TIP_POSES_TOPIC,
        lambda m: (
            tips.append(np.array([_um(p.position) for p in m.poses])),
            tip_stamps.append(stamp_ns(m.header.stamp)),
        ),
        1000,
    )
    node.create_subscription(PoseStamped, interfaces.OBJECT_POSE_TOPIC, objects.append, 1000)
    node.create_subscription(
        ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, statuses.append, 1000
    )
    execute = node.create_publisher(
        ManipulationPlan, interfaces.EXECUTE_TOPIC, interfaces.TOPIC_QOS
    )

    driver = None  # the driver process now running

    def wait(condition, timeout, message):
        """Spin until ``condition``; fail with the driver's log if it dies or time runs out."""
        try:
            ros_context.wait_for(lambda: condition() or not driver.alive(), timeout, message)
        except TimeoutError as exc:
            raise AssertionError(f"{exc}\n{driver.output()[-3000:]}") from None
        assert driver.alive(), f"the driver exited:\n{driver.output()[-3000:]}"

    first = driver = python_process(args)
    wait(lambda: execute.get_subscription_count() >= 1 and statuses, 30, "driver 1 to start")
    assert statuses[-1].state == IDLE and statuses[-1].message == STARTED_MESSAGE
    plan_a = default_synthetic_plan(stages, plan_id="plan-a")
    execute.publish(plan_msg_from_driver_plan(plan_a))
    # Kill it while the probes hold the object (past the approach, inside step 0 or later).
    wait(
        lambda: any(s.plan_id == "plan-a" and s.step_index >= 0 for s in statuses),
        20,
        "plan-a to reach its steps",
    )
    first.popen.send_signal(signal.SIGKILL)
    assert first.popen.wait(timeout=10) == -signal.SIGKILL
    assert not any(s.state == SUCCEEDED for s in statuses), "plan-a ended before the kill"
    # Take everything already delivered: spin until no sample came for 0.5 s.
    quiet_since, seen = time.monotonic(), len(tips)
    while time.monotonic() - quiet_since < 0.5:
        ros_context.executor.spin_once(timeout_sec=0.1)
        if len(tips) != seen:
            quiet_since, seen = time.monotonic(), len(tips)
    before = list(tips)
    saved = DriverSnapshot.from_json(state_file.read_text(), stages)
    assert saved.state == ExecutionState.EXECUTING and saved.plan_id == "plan-a"
    # The file holds the last published sample (one of the last few we received).
    assert any(np.allclose(saved.tips_world, t, rtol=0, atol=1e-6) for t in before[-3:]), (
        saved.tips_world,
        before[-3:],
    )
    assert np.max(np.abs(saved.tips_world - home)) > 1.0  # it was not at home

    tips.clear()
    tip_stamps.clear()
    objects.clear()
    statuses.clear()
    driver = python_process(args)
    wait(lambda: len(tips) >= 60 and statuses, 30, "driver 2 to publish 0.6 s of samples")
    status = statuses[-1]
    assert status.state == IDLE and status.plan_id == ""
    assert status.message.startswith("restarted: idle, no plan, no object held"), status.message
    assert f"state file '{state_file}'" in status.message
    assert f"plan 'plan-a' was interrupted in step {saved.step_index + 1} of" in status.message
    assert {s.state for s in statuses} == {IDLE}
    # Where it was, not at home, and still: no motion without a plan.
    restored = np.array(tips)
    assert np.max(np.abs(restored - saved.tips_world)) < 1e-6  # µm (m → µm rounding only)
    assert not objects  # no object is claimed after a restart

    plan_b = default_synthetic_plan(stages, plan_id="plan-b")
    # The killed driver's subscription lingers in discovery until its lease ends, so the
    # match count cannot tell whether the new one listens yet: resend while it says nothing.
    # Not sooner than 10 s: a sample that reached the reader before the match is
    # retransmitted after a heartbeat (seconds), and a copy would then be a second plan.
    for _attempt in range(3):
        execute.publish(plan_msg_from_driver_plan(plan_b))
        try:
            ros_context.wait_for(
                lambda: any(s.plan_id == "plan-b" for s in statuses), 10.0, "plan-b accepted"
            )
            break
        except TimeoutError:
            continue
    wait(
        lambda: any(s.plan_id == "plan-b" and s.state == SUCCEEDED for s in statuses),
        30,
        "plan-b to finish",
    )
    # received (IDLE, "received: checking it"), then executing and succeeded: nothing else
    received = "plan 'plan-b' received: checking it"
    own = [s for s in statuses if s.plan_id == "plan-b"]
    assert not [s for s in own if s.state not in (1, 2) and (s.state, s.message) != (0, received)]
    # The approach starts from the restored tips: the first moving sample is no farther
    # from them than the speed limit allows since the last still one (no jump, by the
    # driver's own clock, so a late delivery here cannot fail it).
    speed = max(s.max_speed for s in stages) * time_scale  # µm per node-clock second
    first = next(
        i
        for i in range(len(restored), len(tips))
        if np.max(np.abs(tips[i] - saved.tips_world)) > 1e-6
    )
    elapsed_s = (tip_stamps[first] - tip_stamps[first - 1]) * 1e-9
    jump = np.max(np.linalg.norm(tips[first] - saved.tips_world, axis=1))
    assert jump <= speed * elapsed_s * (1 + 1e-6) + 1e-6, (jump, speed, elapsed_s)
    # ... and it ends on plan-b's goal, holding the object there.
    goal = objects[-1].pose
    assert np.allclose(_um(goal.position), plan_b.goal_position, atol=1e-3)
    q = np.array([goal.orientation.x, goal.orientation.y, goal.orientation.z, goal.orientation.w])
    assert abs(abs(float(q @ plan_b.goal_orientation)) - 1.0) < 1e-9
    # The file follows within a tick (it is written right after the status is published).
    wait(
        lambda: (
            DriverSnapshot.from_json(state_file.read_text(), stages).state
            == ExecutionState.SUCCEEDED
        ),
        5,
        "the state file to record SUCCEEDED",
    )
    assert DriverSnapshot.from_json(state_file.read_text(), stages).plan_id == "plan-b"


# -- planner restarted -----------------------------------------------------------------------


@pytest.mark.e2e
def test_planner_restarted_reloads_its_cache(ros_context, ros_import, python_process, tmp_path):
    ros_import("probe_msgs.srv")
    from probe_msgs.srv import Plan as PlanSrv

    from probe_cell.cell import DEFAULT_GOAL
    from probe_planner.conversions import PlanOverrides, plan_srv_request_from_request
    from probe_planner.core.request import PlanRequest

    cache = tmp_path / "cache"
    args = [
        *_main("probe_planner.node"),
        "--ros-args",
        "-p",
        f"cache_dir:={cache}",
        "-p",
        "default_generations:=3",
    ]
    request = plan_srv_request_from_request(
        "cam",
        PlanRequest(start_orientation=(0.0, 0.0, 0.0, 1.0), goal_orientation=DEFAULT_GOAL),
        PlanOverrides(),
    )

    def ask(planner, name: str, attempts: int, timeout: float):
        """Call /plan on a fresh client, resending after ``timeout`` s.

        After a SIGKILL the dead planner's endpoints stay in DDS discovery until their
        lease runs out, so a new client may call them "ready" and send before the new
        planner's reader has matched; that request is never seen. Planning is idempotent,
        so the test resends (the times compared are the server's own ``planning_time``).
        """
        client = ros_context.create_node(name).create_client(PlanSrv, interfaces.PLAN_SERVICE)
        try:
            wait_for(
                lambda: "serving /plan" in planner.output() or not planner.alive(),
                60,
                message="the planner to serve",
            )
        except TimeoutError:
            pass
        assert "serving /plan" in planner.output(), planner.output()[-3000:]
        ros_context.wait_for(client.service_is_ready, 30, "the /plan service")
        response = ros_context.call(client, request, attempts=attempts, timeout=timeout)
        assert response is not None, f"no /plan response:\n{planner.output()[-3000:]}"
        return response

    first = python_process(args)
    res1 = ask(first, "restart_client_1", 1, 90.0)  # builds the graph
    assert res1.success, (res1.error_code, res1.message)
    assert res1.graph.source == res1.graph.SOURCE_BUILT
    assert "graph cached in" in first.output() and "loaded from cache" not in first.output()
    first.popen.send_signal(signal.SIGKILL)  # a crash, not a clean stop
    assert first.popen.wait(timeout=10) == -signal.SIGKILL
    assert len(list(cache.glob("graph-*.npz"))) == 1

    second = python_process(args)
    t0 = time.monotonic()
    res2 = ask(second, "restart_client_2", 10, 3.0)
    assert res2.success, (res2.error_code, res2.message)
    # Loaded from the disk cache (or, for a resent request, held since that load).
    assert res2.graph.source in (res2.graph.SOURCE_DISK_CACHE, res2.graph.SOURCE_MEMORY)
    assert "loaded from cache" in second.output()
    assert time.monotonic() - t0 < 60
    # The first answer built the graph, the second only read it. (The whole planning time
    # is no measure of that any more: the cold build on both cores is now about as long as
    # the reload plus the first query's kernel load.)
    assert res2.graph.build_time < res1.graph.build_time / 10, (
        res1.graph.build_time,
        res2.graph.build_time,
    )
    # The same graph, so the same plan.
    for field in ("nodes", "rotation_edges", "gait_edges", "contacts", "orientations"):
        assert getattr(res2.graph, field) == getattr(res1.graph, field), field
    assert len(res2.plan.steps) == len(res1.plan.steps)
    assert res2.plan.cost_rotation == pytest.approx(res1.plan.cost_rotation, abs=1e-9)


# -- recorder stopped right after a burst -----------------------------------------------------


@pytest.mark.e2e
def test_sigterm_records_every_message_already_delivered(
    ros_context, ros_import, python_process, tmp_path
):
    """A burst of 4 × 500 messages, SIGTERM as soon as DDS acknowledged them (they are in
    the recorder's DDS reader, and it has not had the time to process them): all recorded."""
    ros_import("probe_msgs.msg")
    from geometry_msgs.msg import Pose, PoseArray

    from probe_cell.mcap_io.reader import iter_raw_messages
    from probe_cell.recorder import recording_qos
    from probe_tools.load_bench import seq_from_cdr

    topics = [f"/burst/t{i}" for i in range(4)]
    path = tmp_path / "burst.mcap"
    recorder = python_process(
        [
            "-m",
            "probe_cell.recorder",
            "--output",
            str(path),
            "--topics",
            *[f"{t}:geometry_msgs/msg/PoseArray" for t in topics],
        ]
    )
    node = ros_context.create_node("burst_source")
    pubs = [node.create_publisher(PoseArray, t, recording_qos(1000)) for t in topics]
    ros_context.wait_for(
        lambda: all(p.get_subscription_count() >= 1 for p in pubs) or not recorder.alive(),
        30,
        "the recorder to subscribe",
    )
    assert recorder.alive(), recorder.output()
    from rclpy.duration import Duration

    msg = PoseArray(poses=[Pose() for _ in range(4)])
    # Message 0 first, acknowledged: the recorder's readers have matched our writers both
    # ways, so the burst is delivered at once (not by a retransmission after the signal).
    msg.header.frame_id = "0"
    for pub in pubs:
        pub.publish(msg)
    assert all(pub.wait_for_all_acked(Duration(seconds=15)) for pub in pubs)
    n = 501  # per topic: below the queue depth (1000), so nothing can overflow
    for i in range(1, n):
        msg.header.frame_id = str(i)
        for pub in pubs:
            pub.publish(msg)
    assert all(pub.wait_for_all_acked(Duration(seconds=15)) for pub in pubs)
    recorder.popen.send_signal(signal.SIGTERM)
    assert recorder.popen.wait(timeout=30) == 0, recorder.output()
    got: dict[str, list[int]] = {t: [] for t in topics}
    for record in iter_raw_messages(path):
        got[record.topic].append(seq_from_cdr(record.data))
    for topic in topics:
        assert got[topic] == list(range(n)), (topic, len(got[topic]), recorder.output()[-500:])
