"""Bad-input corpus against a running simulated driver (``/execute``), in-process.

Each test starts a fresh ``DriverSimNode`` (private context, own namespace, time scale 100
so a valid plan runs in a fraction of a second) and a client node recording every tip
sample, object pose and status. A corpus case publishes one malformed, truncated or
out-of-limit ``ManipulationPlan`` (the synthetic cube plan of
:mod:`probe_driver_sim.synthetic`, broken at the message level) and asserts

- a ``REJECTED`` status for that plan id whose message holds the specific reason,
- no motion: every tip sample stays at home, no object is placed, no ``EXECUTING``,
- then the same node executes a valid plan to ``SUCCEEDED``.

Plans arriving while one runs are rejected and the running plan continues.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers.imports import require_module

from probe_driver_sim.synthetic import default_synthetic_plan, synthetic_plan

pytestmark = [pytest.mark.ros, pytest.mark.timeout(60)]

TIME_SCALE = 100.0
RATE = 100.0
IDLE, EXECUTING, SUCCEEDED, REJECTED = 0, 1, 2, 4
NAN, INF = math.nan, math.inf
PLAN_ID = "bad"


def _um(point) -> np.ndarray:
    return np.array([point.x, point.y, point.z]) * 1e6


@pytest.fixture
def cell(request, driver_cell):
    """A fresh driver (time scale ``request.param`` if parametrised indirectly, else
    :data:`TIME_SCALE`) and its recording client."""
    return driver_cell(getattr(request, "param", TIME_SCALE), RATE)


def _msg(plan):
    from probe_driver.conversions import plan_msg_from_driver_plan

    return plan_msg_from_driver_plan(plan)


def _good_msg(stages, plan_id=PLAN_ID):
    return _msg(default_synthetic_plan(stages, plan_id=plan_id))


def _set(point, **values):
    for key, value in values.items():
        setattr(point, key, value)


# --------------------------------------------------------------------------------------
# The corpus: each case breaks the good message (a rotate, a gait, a rotate, a translate)


def _zero_steps(msg, stages):
    msg.steps = []


def _nan_axis(msg, stages):
    msg.steps[0].axis.x = NAN


def _nan_angle(msg, stages):
    msg.steps[2].angle = NAN


def _inf_angle(msg, stages):
    msg.steps[0].angle = INF


def _nan_orientation_before(msg, stages):
    msg.steps[0].orientation_before.w = NAN


def _nan_orientation_after(msg, stages):
    msg.steps[2].orientation_after.x = NAN


def _nan_start_orientation(msg, stages):
    msg.start.orientation.z = NAN


def _nan_tip(msg, stages):
    msg.steps[1].tips_after[2].y = NAN


def _inf_position(msg, stages):
    msg.steps[3].position_after.x = INF


def _nan_translation(msg, stages):
    msg.steps[3].translation.z = NAN


def _inf_contact(msg, stages):
    msg.contacts[4].point.y = -INF


def _nan_probe_axis(msg, stages):
    msg.probes[3].axis.y = NAN


def _unknown_contact_in_gait(msg, stages):
    msg.steps[1].grasp_after[3] = 42


def _unknown_contact_at_start(msg, stages):
    msg.start_grasp = [1, 3, 99, 0]
    msg.steps[0].grasp_before = [1, 3, 99, 0]


def _two_probes(msg, stages):
    msg.start_grasp = [1, 3, 0, 0]


def _four_probes(msg, stages):
    msg.steps[2].grasp_before = [1, 3, 6, 10]


def _shared_contact(msg, stages):
    msg.start_grasp = [1, 1, 6, 0]


def _duplicate_contact_ids(msg, stages):
    msg.contacts[1].id = 1


def _unknown_kind(msg, stages):
    msg.steps[0].kind = 7


def _three_probes(msg, stages):
    msg.probes = msg.probes[:3]


def _five_probes(msg, stages):
    msg.probes = [*msg.probes, msg.probes[0]]


def _wrong_probe_axis(msg, stages):
    _set(msg.probes[0].axis, x=0.0, y=0.0, z=1.0)


def _non_unit_quaternion(msg, stages):
    q = msg.steps[0].orientation_after
    _set(q, x=2 * q.x, y=2 * q.y, z=2 * q.z, w=2 * q.w)


def _non_unit_axis(msg, stages):
    a = msg.steps[2].axis
    _set(a, x=3 * a.x, y=3 * a.y, z=3 * a.z)


def _orientation_jump(msg, stages):
    # step 2 starts 0.2 rad away from where the gait left the object (and ends consistently)
    from scipy.spatial.transform import Rotation

    step = msg.steps[2]
    q = step.orientation_before
    jumped = Rotation.from_rotvec([0.2, 0.0, 0.0]) * Rotation.from_quat([q.x, q.y, q.z, q.w])
    x, y, z, w = jumped.as_quat()
    _set(q, x=x, y=y, z=z, w=w)


def _position_jump(msg, stages):
    msg.steps[1].position_before.y += 3e-6  # 3 µm


def _gait_changing_three(msg, stages):
    # (1, 3, 6, 0) -> (2, 3, 0, 10): probe 1 moves to another contact in the same gait
    msg.steps[1].grasp_after = [2, 3, 0, 10]


def _rotate_changing_grasp(msg, stages):
    msg.steps[0].grasp_after = [1, 3, 0, 10]


def _tip_off_contact(msg, stages):
    msg.steps[0].tips_after[0].x += 5e-6  # 5 µm off c + R p


def _goal_elsewhere(msg, stages):
    msg.goal.position.x += 1e-3  # 1 mm


def _outside_stage_limits(msg, stages):
    far = _msg(synthetic_plan(stages, [("translate", (0.0, 0.0, -6000.0))], plan_id=PLAN_ID))
    msg.steps, msg.goal = far.steps, far.goal


def _too_many_steps(msg, stages):
    msg.steps = [msg.steps[0]] * 1001


def _too_many_contacts(msg, stages):
    msg.contacts = [*msg.contacts, *([msg.contacts[0]] * 10_000)]


CASES = {
    "zero steps": (_zero_steps, "plan has no steps"),
    "nan rotate axis": (_nan_axis, "step 1 (rotate) axis is not finite (NaN or inf)"),
    "nan angle": (_nan_angle, "step 3 (rotate) angle is not finite"),
    "inf angle": (_inf_angle, "step 1 (rotate) angle is not finite (NaN or inf): [inf]"),
    "nan orientation_before": (
        _nan_orientation_before,
        "step 1 (rotate) orientation_before is not finite",
    ),
    "nan orientation_after": (
        _nan_orientation_after,
        "step 3 (rotate) orientation_after is not finite",
    ),
    "nan start orientation": (_nan_start_orientation, "start orientation is not finite"),
    "nan tip": (_nan_tip, "step 2 (gait) tips_after is not finite"),
    "inf object position": (_inf_position, "step 4 (translate) position_after is not finite"),
    "nan translation": (_nan_translation, "step 4 (translate) translation is not finite"),
    "inf contact point": (_inf_contact, "contact points is not finite"),
    "nan probe axis": (_nan_probe_axis, "probe axes is not finite"),
    "unknown contact id in a gait": (
        _unknown_contact_in_gait,
        "unknown contact id 42 for probe 4 in step 2 (gait) grasp_after (not in plan.contacts)",
    ),
    "unknown contact id at the start": (
        _unknown_contact_at_start,
        "unknown contact id 99 for probe 3 in start_grasp",
    ),
    "grasp with 2 probes": (
        _two_probes,
        "start_grasp [1, 3, 0, 0] must engage exactly three probes",
    ),
    "grasp with 4 probes": (
        _four_probes,
        "step 3 (rotate) grasp_before [1, 3, 6, 10] must engage exactly three probes",
    ),
    "two probes on one contact": (
        _shared_contact,
        "start_grasp [1, 1, 6, 0] puts two probes on one contact",
    ),
    "duplicate contact ids": (_duplicate_contact_ids, "contact ids must be distinct and >= 1"),
    "unknown step kind": (_unknown_kind, "unknown step kind 7"),
    "3 probes (truncated)": (_three_probes, "plan probes have ids [1, 2, 3], the driver has 1..4"),
    "5 probes": (_five_probes, "plan has 5 probes, the driver has 4"),
    "probe axis not the driver's": (
        _wrong_probe_axis,
        "probe 1 axis [0, 0, 1] differs from the driver's",
    ),
    "non-unit quaternion": (_non_unit_quaternion, "step 1 (rotate) orientation_after"),
    "non-unit rotate axis": (_non_unit_axis, "step 3 (rotate) axis"),
    "discontinuous orientations between steps": (
        _orientation_jump,
        "step 3 (rotate) after step 2 (gait): orientation jumps by",
    ),
    "discontinuous positions between steps": (
        _position_jump,
        "step 2 (gait) after step 1 (rotate): object position jumps by 3 µm (discontinuous)",
    ),
    "gait changing 3 entries": (
        _gait_changing_three,
        "step 2 (gait) must change exactly two grasp entries (one idle probe attaches, one "
        "grasping probe detaches): [1, 3, 6, 0] -> [2, 3, 0, 10]",
    ),
    "rotate changing the grasp": (
        _rotate_changing_grasp,
        "step 1 (rotate) changes the grasp [1, 3, 6, 0] -> [1, 3, 0, 10]",
    ),
    "tip not at c + R p": (
        _tip_off_contact,
        "step 1 (rotate) after: tip of probe 1 is 5 µm off c + R p (discontinuous)",
    ),
    "goal not where the steps end": (
        _goal_elsewhere,
        "the goal position is 1000 µm away from where step 4",
    ),
    "tips outside the stage limits": (
        _outside_stage_limits,
        "tip leaves its stage limits in step 1 (translate)",
    ),
    "1001 steps": (_too_many_steps, "plan has 1001 steps, more than 1000"),
    "10 000 extra contacts": (_too_many_contacts, "contacts, more than 10000"),
}
# Messages that also carry a different reason first are matched anywhere in the status.
EXTRA_CHECKS = {
    "non-unit quaternion": "is not a unit quaternion",
    "non-unit rotate axis": "is not a unit vector",
}


def assert_rejected_without_motion(cell, home, plan_id, reason):
    rejected = cell.wait_state(plan_id, REJECTED)
    assert reason in rejected.message, rejected.message
    cell.spin_ticks(5)
    # every sample the same, and at home (µm -> m -> µm on the wire: 1e-9 µm slack)
    tips = [t for _, t in cell.tips]
    assert all(np.array_equal(t, tips[0]) for t in tips), "a probe moved"
    assert np.allclose(tips[0], home, rtol=0.0, atol=1e-9)
    assert not cell.objects, "an object was placed"
    assert not cell.status_of(plan_id, EXECUTING)
    assert cell.statuses[-1].state == REJECTED and cell.driver.driver.trajectory is None
    return rejected


def assert_executes_a_valid_plan(cell, stages, plan_id="after"):
    cell.execute.publish(_good_msg(stages, plan_id))
    done = cell.wait_state(plan_id, SUCCEEDED, 10.0)
    assert done.progress == 1.0 and done.step_count == 4
    assert cell.objects, "the valid plan placed no object"


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_plan_is_rejected_without_motion_and_a_valid_one_runs_after(cell, stages, home, case):
    breaker, reason = CASES[case]
    msg = _good_msg(stages)
    breaker(msg, stages)
    cell.execute.publish(msg)
    rejected = assert_rejected_without_motion(cell, home, PLAN_ID, reason)
    if case in EXTRA_CHECKS:
        assert EXTRA_CHECKS[case] in rejected.message, rejected.message
    assert_executes_a_valid_plan(cell, stages)


def test_empty_plan_id_is_rejected(cell, stages, home):
    cell.execute.publish(_good_msg(stages, plan_id=""))
    assert_rejected_without_motion(cell, home, "", "plan_id is empty")
    assert_executes_a_valid_plan(cell, stages)


def test_over_long_plan_id_is_rejected_and_clipped(cell, stages, home):
    from probe_driver.conversions import MAX_PLAN_ID_LENGTH

    plan_id = "p" * 100_000
    clipped = plan_id[:MAX_PLAN_ID_LENGTH] + "..."
    cell.execute.publish(_good_msg(stages, plan_id=plan_id))
    rejected = assert_rejected_without_motion(
        cell, home, clipped, f"plan_id is 100000 characters long, more than {MAX_PLAN_ID_LENGTH}"
    )
    assert len(rejected.message) < 1000
    assert_executes_a_valid_plan(cell, stages)


@pytest.fixture(scope="module")
def huge_plan(stages):
    """A 100 000-step plan with id ``"huge"``, serialised (~51 MB).

    Published as bytes, so that this process serialises it once (~1.5 s, during which the
    in-process driver would not tick), here rather than while a test measures or a plan runs.
    """
    require_module("probe_msgs.msg")
    from rclpy.serialization import serialize_message

    msg = _good_msg(stages, "huge")
    msg.steps = [msg.steps[0]] * 100_000
    return serialize_message(msg)


def test_huge_plan_is_rejected_by_its_size_before_it_is_read(
    cell, huge_plan, home, stages, monkeypatch
):
    from probe_driver.conversions import MAX_PLAN_BYTES

    # Deserialising 100 000 steps would take rclpy ~6 s and stall the control loop: the
    # size check must come first. A spy on the node's plan acceptor (which deserialises, in
    # its child process) shows it does (a wall clock bound would tell it too, but not on a
    # loaded machine).
    read: list[int] = []
    acceptor = cell.driver._acceptor
    real = acceptor.check

    def spy(data, state):
        read.append(len(data))
        return real(data, state)

    monkeypatch.setattr(acceptor, "check", spy)
    data = huge_plan  # bytes
    assert len(data) > 50e6
    cell.execute.publish(data)
    rejected = assert_rejected_without_motion(cell, home, "huge", "plan message is ")
    assert f"plan message is {len(data)} bytes, more than {MAX_PLAN_BYTES}" in rejected.message
    assert read == []  # never deserialised
    assert_executes_a_valid_plan(cell, stages)
    assert read and max(read) < MAX_PLAN_BYTES  # the spy sees the plans the node does read


# Time scale 2: the plan runs ~6.5 s, long enough for three plans (one of 51 MB) to arrive
# and be rejected meanwhile, on a loaded machine too.
@pytest.mark.parametrize("cell", [2.0], indirect=True, ids=["time_scale=2"])
def test_plans_arriving_while_one_runs_are_rejected_and_it_continues(cell, stages, huge_plan):
    later = {
        "second": _good_msg(stages, "second"),  # valid, but one plan at a time
        "nan_while_running": _good_msg(stages, "nan_while_running"),
        "huge": huge_plan,
    }
    _nan_angle(later["nan_while_running"], stages)
    cell.execute.publish(_good_msg(stages, "first"))
    cell.wait_state("first", EXECUTING)
    for plan_id, msg in later.items():
        cell.execute.publish(msg)
        reject = cell.wait_state(plan_id, REJECTED)
        assert "rejected" in reject.message and plan_id in reject.message
        if plan_id != "huge":
            assert "plan 'first' is executing" in reject.message
        assert cell.driver.driver.executing and cell.driver.driver.status.plan_id == "first"
    done = cell.wait_state("first", SUCCEEDED, 30.0)
    assert done.progress == 1.0 and done.step_count == 4
    for plan_id in later:
        assert not cell.status_of(plan_id, EXECUTING)
    # the rejections did not replace the running plan's status stream
    running = [s for s in cell.statuses if s.state == EXECUTING]
    assert {s.plan_id for s in running} == {"first"}
    steps = [s.step_index for s in running]
    assert steps == sorted(steps) and steps[-1] == 3


def test_plan_id_is_read_from_serialized_bytes(ros_import, stages):
    """The CDR peek that names an oversized plan, against rclpy's own serialiser."""
    ros_import("probe_msgs.msg")
    from rclpy.serialization import serialize_message

    from probe_driver.conversions import MAX_PLAN_ID_LENGTH, plan_id_from_serialized

    msg = _good_msg(stages)
    for frame_id in ("", "w", "wo", "wor", "world", "a/longer/frame"):
        for plan_id in ("", "x", "abc", "0123456789abcdef" * 2, "é-ü", "q" * 1000):
            msg.header.frame_id, msg.plan_id = frame_id, plan_id
            expected = plan_id if len(plan_id) <= MAX_PLAN_ID_LENGTH else plan_id[:256] + "..."
            assert plan_id_from_serialized(serialize_message(msg)) == expected
    assert plan_id_from_serialized(b"") == ""
    assert plan_id_from_serialized(b"\x00\x01\x00\x00" + b"\xff" * 20) == ""


def test_a_plan_sent_again_runs_once_and_a_refused_one_is_refused_again(cell, stages, home):
    # The executive sends a plan again until a status names it (a plan published before
    # the publisher matched a just-started driver is lost): /execute is idempotent by id.
    msg = _good_msg(stages, "once")
    cell.execute.publish(msg)
    cell.execute.publish(msg)  # while it is checked
    cell.wait_state("once", EXECUTING)
    # received: named at once, before the check ends (the executive stops sending it)
    first = next(s for s in cell.statuses if s.plan_id == "once")
    assert (first.state, first.message) == (IDLE, "plan 'once' received: checking it")
    cell.execute.publish(msg)  # while it runs
    cell.wait_state("once", SUCCEEDED, 10.0)
    cell.execute.publish(msg)  # after it ran
    cell.spin_ticks(20)
    assert not cell.status_of("once", REJECTED), [s.message for s in cell.statuses]
    assert len(cell.status_of("once", SUCCEEDED)) == 1
    running = [s.step_index for s in cell.statuses if s.state == EXECUTING]
    assert running == sorted(running), "the plan started over"
    # a refused plan is not taken: its repeat is refused again, with the reason
    bad = _good_msg(stages, "refused")
    _nan_angle(bad, stages)
    for _ in range(2):
        before = len(cell.status_of("refused", REJECTED))
        cell.execute.publish(bad)
        cell.wait_for(lambda n=before: len(cell.status_of("refused", REJECTED)) > n, 10.0)
    assert all("angle is not finite" in s.message for s in cell.status_of("refused", REJECTED))
