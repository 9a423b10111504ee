"""The disturbed simulated driver run tick by tick over the cam's planned reorientation.

A plan from the planner (the session's cam planner, tests/conftest.py) executed by the
simulated driver with a disturbance model (probe_driver_sim.disturbances; the model's
maths against its oracles is in tests/unit/test_disturbances.py): ``ideal`` leaves every
sample exactly nominal, a seed reproduces every disturbance, an injected slip turns the
part by its angle about the slipping contact, a part lost fails the execution with its
reason, and a plan from the true pose is re-seated (refused by an ideal driver).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from probe_common.execution import ExecutionState
from probe_driver.stages import home_tips_world
from probe_driver_sim.disturbances import DisturbanceProfile, Disturbances, load_profile
from probe_driver_sim.driver import SimulatedDriver


def _run(plan, stages, disturbances, period=0.01):
    driver = SimulatedDriver(
        stages, home_tips_world(stages, (0, 0, 0), 1000.0), period, disturbances=disturbances
    )
    status = driver.execute(plan, 0.0)
    assert status.state == ExecutionState.EXECUTING, status.message
    ticks, t = [], 0.0
    while True:
        t += period
        tick = driver.tick(t)
        ticks.append(tick)
        if tick.status.state != ExecutionState.EXECUTING:
            return driver, ticks


def test_ideal_disturbances_leave_every_sample_exactly_nominal(cam_driver_plan, stages):
    nominal = _run(cam_driver_plan, stages, None)[1]
    ideal = _run(
        cam_driver_plan, stages, Disturbances(DisturbanceProfile(), np.random.default_rng(0))
    )[1]
    assert len(ideal) == len(nominal)
    for a, b in zip(ideal, nominal, strict=True):
        assert np.array_equal(a.sample.tips_world, b.sample.tips_world)
        assert np.allclose(a.sample.object_orientation, b.sample.object_orientation, atol=1e-12)
        assert np.allclose(a.sample.object_position, b.sample.object_position, atol=1e-9)
        assert a.status == b.status and not a.disturbances


def test_a_seed_reproduces_every_disturbance(cam_driver_plan, stages):
    profile = replace(load_profile("harsh"), lose_angle_deg=90.0)

    def run(seed):
        ticks = _run(cam_driver_plan, stages, Disturbances(profile, np.random.default_rng(seed)))[1]
        return (
            np.array([t.sample.object_orientation for t in ticks]),
            [e.message for t in ticks for e in t.disturbances],
        )

    q1, events1 = run(7)
    q2, events2 = run(7)
    q3, _ = run(8)
    assert np.array_equal(q1, q2) and events1 == events2 and events1
    assert not np.array_equal(q1, q3)


def test_an_injected_slip_turns_the_part_about_the_contact_normal(cam_driver_plan, stages):
    profile = DisturbanceProfile(name="inject", scheduled_slips=("1:0.5:5",))
    _, ticks = _run(cam_driver_plan, stages, Disturbances(profile, np.random.default_rng(0)))
    events = [e for t in ticks for e in t.disturbances]
    assert [e.step_index for e in events] == [0]
    assert events[0].message.startswith("probe ") and "slipped at step 1" in events[0].message
    assert math.degrees(events[0].angle) == pytest.approx(5.0)
    end = Rotation.from_quat(ticks[-1].sample.object_orientation)
    goal = Rotation.from_quat(cam_driver_plan.goal_orientation)
    assert math.degrees((goal.inv() * end).magnitude()) == pytest.approx(5.0, abs=1e-6)


def test_a_slip_turns_the_part_about_the_slipping_contact_which_stays_put(cam_driver_plan, stages):
    plan = cam_driver_plan
    profile = DisturbanceProfile(name="inject", scheduled_slips=("1:0.5:8",))
    _, ticks = _run(plan, stages, Disturbances(profile, np.random.default_rng(0)))
    fired = next(i for i, t in enumerate(ticks) if t.disturbances)
    (event,) = ticks[fired].disturbances
    k = event.probe - 1
    point = plan.contact_points(plan.steps[0].grasp_before)[k]  # object frame [µm]
    sample = ticks[fired].sample
    nominal_center = plan.steps[0].position_before
    # the contact (on the part) is still at the probe's tip: the part turned about it ...
    true_point = sample.object_position + Rotation.from_quat(sample.object_orientation).apply(point)
    assert np.linalg.norm(true_point - sample.tips_world[k]) < 1e-6
    # ... so its centre moved, by about |p| · angle (a chord of the turn about the contact)
    moved = float(np.linalg.norm(sample.object_position - nominal_center))
    chord = (
        2
        * float(np.linalg.norm(np.cross(event.axis_object, point)))
        * math.sin(abs(event.angle) / 2)
    )
    assert moved == pytest.approx(chord, rel=1e-6) and moved > 1.0


def test_a_part_lost_fails_the_execution_with_the_reason(cam_driver_plan, stages):
    profile = DisturbanceProfile(name="lose", scheduled_slips=("1:0.5:30:0",), lose_angle_deg=20)
    driver, ticks = _run(cam_driver_plan, stages, Disturbances(profile, np.random.default_rng(0)))
    last = ticks[-1]
    assert last.status.state == ExecutionState.FAILED
    assert last.status.message.endswith("slipped at step 1, part lost")
    assert [e.lost for e in last.disturbances] == [True]
    assert not driver.state.holding  # nothing held: the next plan approaches afresh


def test_a_plan_from_the_true_pose_is_re_seated_only_when_disturbed(
    cam_planner, cam_driver_plan, stages
):
    from probe_driver.validation import prepare_execution

    plan = cam_driver_plan
    profile = DisturbanceProfile(
        name="inject", scheduled_slips=("1:0.3:4",), reseat_max_deg=15.0, reseat_max_um=50.0
    )
    dist = Disturbances(profile, np.random.default_rng(0))
    driver = SimulatedDriver(
        stages, home_tips_world(stages, (0, 0, 0), 1000.0), 0.01, disturbances=dist
    )
    driver.execute(plan, 0.0)
    t = 0.0
    while not any(e for e in driver.tick(t).disturbances):
        t += 0.01
    driver.cancel(t)
    held = driver.state
    assert held.holding and held.true_orientation is not None
    assert held.reseat_angle == pytest.approx(math.radians(15.0))
    # A replan from the true pose with the held grasp (what the executive asks for).
    from helpers.plans import CAM_GOAL, driver_plan_of

    from probe_planner.core.request import PlanRequest

    request = PlanRequest(
        start_orientation=tuple(held.true_orientation),
        goal_orientation=CAM_GOAL,
        start_position=tuple(held.true_position),
        goal_position=tuple(held.true_position),
        start_grasp=held.grasp,
    )
    replan = driver_plan_of(cam_planner, cam_planner.plan(request), "replan")
    trajectory = prepare_execution(replan, stages, held, 0.01)
    assert trajectory.segments[0].phase == "reseat"
    moved = np.linalg.norm(trajectory.segments[0].tips_end - trajectory.segments[0].tips_start)
    assert 0.0 < moved < 100.0
    ideal = replace(held, true_orientation=None, reseat_angle=0.0, reseat_distance=0.0)
    with pytest.raises(Exception, match="discontinuous"):
        prepare_execution(replan, stages, ideal, 0.01)
