"""The driver node in-process: a private rclpy context, one executor, no bare sleeps.

Each test starts a fresh ``DriverSimNode`` (time scale 20, so a plan takes well under a
second) in its own namespace, plus a client node that sends plans and cancels and records
every published message. Plans are synthetic (a rotate, a gait, a rotate, a translate on a
200 µm cube), built by :mod:`probe_driver_sim.synthetic`.
"""

from __future__ import annotations

import dataclasses
import re
import signal

import numpy as np
import pytest
from helpers.ros import wait_for
from scipy.spatial.transform import Rotation

from probe_common.stamps import ns_from_stamp
from probe_driver_sim.synthetic import cube_contacts, default_synthetic_plan, synthetic_plan

pytestmark = [pytest.mark.ros, pytest.mark.timeout(60)]

TIME_SCALE = 20.0
RATE = 100.0
EXECUTING, SUCCEEDED, CANCELLED, REJECTED = 1, 2, 3, 4


def _stamp(header) -> int:
    return ns_from_stamp(header.stamp)


def _um(point) -> np.ndarray:
    return np.array([point.x, point.y, point.z]) * 1e6


@pytest.fixture
def cell(driver_cell):
    return driver_cell(TIME_SCALE, RATE)


def _send(cell, plan):
    from probe_driver.conversions import plan_msg_from_driver_plan

    cell.execute.publish(plan_msg_from_driver_plan(plan))


def test_idle_at_home_on_startup(cell, home, stages):
    cell.spin_ticks(3)
    assert cell.statuses[0].state == 0 and cell.statuses[0].step_index == -1
    for _, tips in cell.tips:
        assert np.allclose(tips, home, atol=1e-9)
    assert not cell.objects  # no object placed yet
    joint = cell.joints[-1]
    assert joint.name[:3] == ["probe1_x", "probe1_y", "probe1_z"] and len(joint.name) == 12
    assert np.allclose(np.array(joint.position) * 1e6, home.reshape(12))
    assert np.all(np.array(joint.velocity) == 0.0)


def test_plan_executes_to_success_within_limits(driver_cell, stages):
    # Time scale 5, not 20: the driver follows wall time, so at 20 a step lasts two ticks
    # and one stalled tick on a loaded machine would skip a whole step's statuses.
    cell = driver_cell(5.0, RATE)
    plan = default_synthetic_plan(stages, plan_id="good")
    _send(cell, plan)
    cell.wait_state("good", SUCCEEDED, 20.0)
    cell.spin_ticks(2)

    tips = np.array([t for _, t in cell.tips])
    lo = np.array([s.stage_min for s in stages])
    hi = np.array([s.stage_max for s in stages])
    assert np.all((tips >= lo) & (tips <= hi))
    speeds = np.linalg.norm(np.array([j.velocity for j in cell.joints]).reshape(-1, 4, 3), axis=2)
    assert np.all(speeds <= np.array([s.max_speed for s in stages]) * 1e-6 * (1 + 1e-9))
    assert speeds.max() > 0.5 * 200e-6  # it did move, near its limits

    # tip poses and object pose of one tick share a stamp; grasping tips are on c + R p
    _, points = cube_contacts()
    tips_by_stamp = dict(cell.tips)
    status_by_stamp = {_stamp(s.header): s for s in cell.statuses}
    checked = 0
    for stamp, c, q in cell.objects:
        assert stamp in tips_by_stamp
        status = status_by_stamp.get(stamp)
        if status is None or status.state != EXECUTING or status.step_index < 0:
            continue
        step = plan.steps[status.step_index]
        rot = Rotation.from_quat(q)
        for k, (before, after) in enumerate(zip(step.grasp_before, step.grasp_after, strict=True)):
            if before and before == after:  # engaged throughout the step
                expected = c + rot.apply(points[before - 1])
                assert np.linalg.norm(tips_by_stamp[stamp][k] - expected) < 1e-6  # 1e-12 m
                checked += 1
    assert checked > 60

    executing = [s for s in cell.statuses if s.plan_id == "good" and s.state == EXECUTING]
    assert [s.step_index for s in executing] == sorted(s.step_index for s in executing)
    assert {s.step_index for s in executing} >= {-1, 0, 1, 2, 3}
    done = cell.status_of("good", SUCCEEDED)[-1]
    assert done.progress == 1.0 and done.step_index == 3 and done.step_count == 4
    _, c, q = cell.objects[-1]
    assert np.allclose(c, plan.goal_position, atol=1e-6)
    assert Rotation.from_quat(q).approx_equal(Rotation.from_quat(plan.goal_orientation), 1e-9)


def test_cancel_stops_within_one_period(cell, stages):
    plan = default_synthetic_plan(stages, plan_id="to_cancel")
    _send(cell, plan)
    cell.wait_for(
        lambda: any(s.progress > 0.3 for s in cell.status_of("to_cancel", EXECUTING)),
        10.0,
        "progress",
    )
    from std_msgs.msg import Empty

    cell.cancel.publish(Empty())
    cancelled = cell.wait_state("to_cancel", CANCELLED)
    # (steps numbered from 1 in every message; at 30 % the approach may still run)
    assert re.match(r"cancelled in (step \d+ of 4|the approach) \(\w+\) at t = ", cancelled.message)
    assert cancelled.phase == 0  # PHASE_NONE: the motion ended
    cell.spin_ticks(20)
    # The probes hold the sample of the last tick before the cancel was handled (the tip
    # poses stamped at or before the CANCELLED status), and every tick after one control
    # period repeats it. Compared by stamp, not with what the client had received when it
    # sent the cancel: a loaded executor may deliver tips late.
    cancel_ns = _stamp(cancelled.header)
    held = max((st for st in cell.tips if st[0] <= cancel_ns), key=lambda st: st[0])[1]
    period_ns = int(1e9 / RATE)
    after = [t for stamp, t in cell.tips if stamp > cancel_ns + period_ns]
    assert len(after) >= 5
    assert all(np.array_equal(t, held) for t in after)
    assert not np.array_equal(held, cell.tips[0][1])  # it had moved, and stays there
    assert not cell.status_of("to_cancel", SUCCEEDED)
    assert cell.statuses[-1].state == CANCELLED


def _bad_plans(stages):
    good = default_synthetic_plan(stages, plan_id="bad")
    steps = list(good.steps)
    unknown = dataclasses.replace(
        good,
        steps=(*steps[:1], dataclasses.replace(steps[1], grasp_after=(1, 3, 0, 42)), *steps[2:]),
    )
    nan = dataclasses.replace(
        good, steps=(*steps[:2], dataclasses.replace(steps[2], angle=float("nan")), *steps[3:])
    )
    jump = dataclasses.replace(good, start_position=np.array([0.0, 3.0, 0.0]))
    far = synthetic_plan(stages, [("translate", (0.0, 0.0, -6000.0))], plan_id="bad")
    return {
        "unknown contact": (unknown, "unknown contact id 42"),
        "nan": (nan, "angle is not finite"),
        "discontinuity": (jump, "discontinuous"),
        "limits": (far, "tip leaves its stage limits"),
    }


@pytest.mark.parametrize("case", ["unknown contact", "nan", "discontinuity", "limits"])
def test_bad_plan_rejected_without_motion(cell, stages, home, case):
    plan, reason = _bad_plans(stages)[case]
    _send(cell, plan)
    rejected = cell.wait_state("bad", REJECTED)
    assert reason in rejected.message
    cell.spin_ticks(10)
    for _, tips in cell.tips:
        assert np.allclose(tips, home, atol=1e-9)
    assert not cell.objects
    assert not cell.status_of("bad", EXECUTING)
    assert cell.statuses[-1].state == REJECTED


def test_second_plan_during_execution_is_rejected(cell, stages):
    first = default_synthetic_plan(stages, plan_id="first")
    second = default_synthetic_plan(stages, plan_id="second")
    _send(cell, first)
    cell.wait_state("first", EXECUTING)
    _send(cell, second)
    rejected = cell.wait_state("second", REJECTED)
    assert "'first' is executing" in rejected.message
    cell.wait_state("first", SUCCEEDED, 10.0)
    assert not cell.status_of("second", EXECUTING)


def test_console_script_starts_and_stops_on_sigint(python_process, ros_import):
    ros_import("probe_msgs.msg")
    child = python_process(["-m", "probe_driver_sim.node", "--ros-args", "-p", "time_scale:=5.0"])
    wait_for(lambda: "ready:" in child.output() or not child.alive(), 20.0, message="ready")
    assert "time scale 5" in child.output()
    child.popen.send_signal(signal.SIGINT)
    assert child.popen.wait(timeout=10) == 0, child.output()


def test_plan_message_round_trip_and_units(ros_import, stages):
    ros_import("probe_msgs.msg")
    from probe_common.rotations import probe_quaternion_from_axis
    from probe_driver.conversions import (
        driver_plan_from_msg,
        plan_msg_from_driver_plan,
        pose_array_from_tips,
    )

    plan = default_synthetic_plan(stages)
    msg = plan_msg_from_driver_plan(plan)
    assert msg.steps[3].translation.x == pytest.approx(40e-6)  # metres on the wire
    back = driver_plan_from_msg(msg)
    assert back.start_grasp == plan.start_grasp and back.plan_id == plan.plan_id
    assert np.allclose(back.contact_points_object, plan.contact_points_object, atol=1e-9)
    for a, b in zip(back.steps, plan.steps, strict=True):
        assert a.kind == b.kind and a.grasp_after == b.grasp_after
        assert np.allclose(a.tips_after, b.tips_after, atol=1e-9)
        assert np.array_equal(a.orientation_after, b.orientation_after)
    # Half-angles (the cone interlock's input): 0 when the plan has none, else carried.
    assert np.array_equal(back.probe_half_angles, np.zeros(4))
    cones = dataclasses.replace(plan, probe_half_angles=[0.5, 0.51, 0.52, 0.53])
    again = driver_plan_from_msg(plan_msg_from_driver_plan(cones))
    assert np.array_equal(again.probe_half_angles, [0.5, 0.51, 0.52, 0.53])
    orientations = [probe_quaternion_from_axis(s.axis_world) for s in stages]
    poses = pose_array_from_tips(np.eye(4, 3) * 1e6, orientations, msg.header.stamp, "world")
    assert poses.header.frame_id == "world" and poses.poses[0].position.x == 1.0
    q = poses.poses[1].orientation
    axis = Rotation.from_quat([q.x, q.y, q.z, q.w]).apply([0.0, 0.0, 1.0])
    assert np.allclose(axis, stages[1].axis_world)


def test_sim_clock_steps_exactly_one_scaled_period_per_tick():
    from probe_driver_sim.node import SimClock

    clock = SimClock(10.0, 0.01, origin_ns=1_000_000_000)
    stamps = [clock.tick()]
    between = []
    for _ in range(50):
        between.append(clock.now_ns())
        stamps.append(clock.tick())
    assert stamps[0] == clock.origin_ns == 1_000_000_000
    assert set(np.diff(stamps)) == {100_000_000}  # 10 ms × 10, exactly, whatever the load
    # Between ticks: increasing, never reaching the next tick's stamp.
    assert all(a <= b < c for a, b, c in zip(stamps[:-1], between, stamps[1:], strict=True))
