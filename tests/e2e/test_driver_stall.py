"""The driver keeps its control rate while plans are sent, accepted or rejected.

docs/driver.md, "No stall", describes the design this checks.

Across processes, over real DDS: the driver runs in its own process (``probe-driver-sim``
at 100 Hz); this test sends it heavy plans (100 steps with the probe-probe interlock on,
so that checking one takes tens of control periods), one that is accepted,
one rejected only by the last checks (its final translation leaves the stages), one sent
while another is being checked or executed, and a cancel. It then reads the header stamps
of every driver topic (the driver's own clock at each tick) and bounds the largest gap
between consecutive samples by two control periods (in sim time: two periods times the
time scale). Before the fix, acceptance ran on the control thread and the topics had a
gap as long as the check (the issue measured 0.20 s, 20 periods).

A loaded test machine delays any process's ticks, plans or not. So the driver first runs
idle for as long as the plans will take, and the bound is two periods or, on a machine
whose idle driver already shows longer gaps, one period more than the idle driver's worst
gap: the plans may add no stall of their own. The idle baseline is capped (a machine that
cannot keep the idle loop within five periods fails the test rather than hiding a stall).

``check_periods`` (measured in this process with the same code) shows the test can fail:
the check of the accepted plan takes several control periods.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest
from helpers.imports import require_module

from probe_common.stamps import ns_from_stamp

interfaces = require_module("probe_common.ros.interfaces")

RATE = 100.0  # the driver's default control rate [Hz]
PERIOD_NS = round(1e9 / RATE)
#: Largest accepted gap between consecutive samples of one topic [control periods].
MAX_GAP_PERIODS = 2.0
#: Largest idle-driver gap the bound may stretch to (see the module docstring).
MAX_BASELINE_PERIODS = 5.0
#: Pairs of back-and-forth rotations in the heavy plans (each pair is two steps): 30
#: steps, ten times the demo plan's, so that checking one takes tens of periods.
PAIRS = 50

EXECUTING, SUCCEEDED, CANCELLED, REJECTED = 1, 2, 3, 4


def _heavy_plan(stages, plan_id: str, *, leave_stages: bool = False):
    """A valid synthetic plan of 2 · PAIRS small rotations, cone half-angles set (so the
    interlock runs); with ``leave_stages`` a last translation takes it out of the stages."""
    from probe_driver_sim.synthetic import synthetic_plan

    steps = []
    for _ in range(PAIRS):
        steps += [("rotate", (0.0, 0.0, 1.0), 0.04), ("rotate", (0.0, 0.0, 1.0), -0.04)]
    if leave_stages:
        steps.append(("translate", (0.0, 0.0, 5000.0)))
    plan = synthetic_plan(stages, steps, plan_id=plan_id)
    return replace(plan, probe_half_angles=np.full(4, math.pi / 12))


def _gaps_in_periods(stamps: list[int], scale: float) -> float:
    """Largest gap between consecutive distinct stamps, in control periods."""
    s = np.unique(np.asarray(stamps, dtype=np.int64))
    if s.size < 2:
        return 0.0
    return float(np.max(np.diff(s))) / (PERIOD_NS * scale)


# At time scale 1: the stamps are the system clock at each tick, so a stalled tick shows.
# (At other scales sim time advances one step per tick, whenever the tick runs: the stamps
# are regular by construction and a stall would only slow sim time down; the control
# thread and its acceptance path are the same.)
@pytest.mark.parametrize("time_scale", [1.0])
def test_no_gap_while_plans_are_checked(
    time_scale, python_process, ros_context, ros_import, stages, home
):
    ros_import("probe_msgs.msg")
    from geometry_msgs.msg import PoseArray, PoseStamped
    from probe_msgs.msg import ExecutionStatus, ManipulationPlan
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Empty

    from probe_driver.conversions import plan_msg_from_driver_plan
    from probe_driver.plan_records import DriverState
    from probe_driver.validation import prepare_execution

    accepted = _heavy_plan(stages, "accepted")
    late_reject = _heavy_plan(stages, "late-reject", leave_stages=True)
    busy = _heavy_plan(stages, "busy")

    # The check this test is about is long enough to matter (else it could not fail).
    t0 = time.perf_counter()
    prepare_execution(accepted, stages, DriverState(np.asarray(home)), 1.0 / RATE)
    check_periods = (time.perf_counter() - t0) * RATE
    assert check_periods > 3 * MAX_GAP_PERIODS, f"the check takes {check_periods:.1f} periods"

    # A control loop runs at real-time priority on a cell PC (docs/driver.md, "No stall"),
    # as ros2_control's does; so here where permitted (root), so that the bound measures
    # the driver's own work, not other processes of an oversubscribed test machine.
    driver = python_process(
        [
            "-c",
            "import os, sys\n"
            "try:\n    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))\n"
            "except OSError:\n    pass\n"
            "from probe_driver_sim.node import main\n"
            "sys.exit(main(['probe-driver-sim', *sys.argv[1:]]))",
            "--ros-args",
            "-p",
            f"time_scale:={time_scale}",
            "-p",
            f"control_rate:={RATE}",
            # Statuses at every tick while idle too (the heartbeat is 1 Hz by default): the
            # status topic then shows a stall of the control loop as the others do.
            "-p",
            f"idle_status_rate:={float(RATE)}",
        ]
    )
    node = ros_context.create_node("stall_test")
    stamps: dict[str, list[int]] = {
        "tip_poses": [],
        "joint_states": [],
        "object_pose": [],
        "execution_status": [],
    }
    statuses: list = []

    def recorder(topic):
        def on_msg(msg) -> None:
            stamps[topic].append(ns_from_stamp(msg.header.stamp))
            if topic == "execution_status":
                statuses.append(msg)

        return on_msg

    for topic, cls in (
        ("tip_poses", PoseArray),
        ("joint_states", JointState),
        ("object_pose", PoseStamped),
        ("execution_status", ExecutionStatus),
    ):
        node.create_subscription(cls, topic, recorder(topic), 10_000)
    execute = node.create_publisher(
        ManipulationPlan, interfaces.EXECUTE_TOPIC, interfaces.TOPIC_QOS
    )
    cancel = node.create_publisher(Empty, interfaces.CANCEL_TOPIC, interfaces.TOPIC_QOS)

    def wait(cond, timeout, what):
        if not driver.alive():
            pytest.fail(f"the driver exited:\n{driver.output()}")
        ros_context.wait_for(cond, timeout, message=what)

    def state_of(plan_id, state):
        return [s for s in statuses if s.plan_id == plan_id and s.state == state]

    wait(
        lambda: execute.get_subscription_count() > 0 and len(stamps["tip_poses"]) > 20,
        30.0,
        "driver discovery and first ticks",
    )
    # Idle baseline: as many ticks as the plan phase below takes (about 3 s on this machine).
    base = len(stamps["tip_poses"])
    wait(lambda: len(stamps["tip_poses"]) > base + 3 * RATE, 30.0, "idle ticks")
    idle_first, idle_last = stamps["tip_poses"][base], stamps["tip_poses"][-1]
    baseline = max(
        _gaps_in_periods([s for s in values if idle_first <= s <= idle_last], time_scale)
        for values in stamps.values()
    )
    start = len(stamps["tip_poses"])

    # 1. rejected by the last checks (trajectory limits), after the whole expensive check
    execute.publish(plan_msg_from_driver_plan(late_reject))
    wait(lambda: state_of("late-reject", REJECTED), 30.0, "late rejection")
    assert "leaves its stage limits" in state_of("late-reject", REJECTED)[0].message
    # 2. accepted, with a second plan arriving while it is being checked
    execute.publish(plan_msg_from_driver_plan(accepted))
    execute.publish(plan_msg_from_driver_plan(busy))
    wait(lambda: state_of("accepted", EXECUTING), 30.0, "acceptance")
    assert "being checked" in state_of("busy", REJECTED)[0].message
    # 3. sent while executing, then the running plan is cancelled
    execute.publish(plan_msg_from_driver_plan(busy))
    wait(
        lambda: any("is executing" in s.message for s in state_of("busy", REJECTED)),
        30.0,
        "rejection while executing",
    )
    cancel.publish(Empty())  # (at 10x the plan may be done by now: then it succeeded)
    wait(
        lambda: state_of("accepted", CANCELLED) or state_of("accepted", SUCCEEDED),
        30.0,
        "cancel",
    )
    ticks = len(stamps["tip_poses"])
    wait(lambda: len(stamps["tip_poses"]) > ticks + 20, 10.0, "ticks after the cancel")

    first = stamps["tip_poses"][start]
    gaps = {
        topic: _gaps_in_periods([s for s in values if s >= first], time_scale)
        for topic, values in stamps.items()
    }
    bound = max(MAX_GAP_PERIODS, baseline + 1.0)
    print(
        f"time scale {time_scale:g}: check {check_periods:.1f} periods in-process; idle "
        f"driver's largest gap {baseline:.2f} periods (bound {bound:.2f}); largest gaps "
        + ", ".join(f"/{t} {g:.2f}" for t, g in gaps.items())
        + " periods"
    )
    assert baseline <= MAX_BASELINE_PERIODS, f"the idle driver alone has {baseline:.2f}-period gaps"
    assert len(stamps["object_pose"]) > 20  # the object was held, its pose published
    for topic, gap in gaps.items():
        assert gap <= bound, f"/{topic}: a gap of {gap:.2f} control periods (bound {bound:.2f})"
    assert not state_of("accepted", REJECTED) and not state_of("late-reject", EXECUTING)
