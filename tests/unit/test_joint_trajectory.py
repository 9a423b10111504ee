"""A plan's motion as joint-trajectory points (pure): the points against the trajectory,
cubic interpolation of them (what a joint_trajectory_controller does) within a few nm of
the motion at any time, and the markers at every segment."""

from __future__ import annotations

import numpy as np
import pytest

from probe_driver.joint_trajectory import (
    JointPoints,
    JointPointsFollower,
    joint_points_from_trajectory,
    markers_from_dicts,
)
from probe_driver.plan_records import DriverState
from probe_driver.stages import JOINT_NAMES
from probe_driver.validation import prepare_execution
from probe_driver_sim.synthetic import default_synthetic_plan

PERIOD = 0.01


@pytest.fixture(scope="module")
def trajectory(stages, home):
    return prepare_execution(default_synthetic_plan(stages), stages, DriverState(home), PERIOD)


def test_points_sample_the_trajectory(trajectory):
    pts = joint_points_from_trajectory(trajectory, PERIOD)
    assert JOINT_NAMES[:4] == ("probe1_x", "probe1_y", "probe1_z", "probe2_x")
    assert pts.times[0] == 0.0 and pts.duration == pytest.approx(trajectory.duration)
    assert np.diff(pts.times).max() <= PERIOD + 1e-12
    # every segment end is a point (every stop, so every contact event)
    for end in trajectory.ends:
        assert np.min(np.abs(pts.times - end)) < 1e-9
    ref = trajectory.sample(pts.times)
    np.testing.assert_allclose(pts.positions, ref.joint_positions.reshape(-1, 12), atol=1e-12)
    np.testing.assert_allclose(pts.velocities, ref.joint_velocities.reshape(-1, 12), atol=1e-9)


def test_interpolated_motion_is_the_trajectory(trajectory):
    """Between points, the controller's cubic interpolation stays within 0.01 µm."""
    follower = JointPointsFollower(joint_points_from_trajectory(trajectory, PERIOD))
    t = np.linspace(0.0, trajectory.duration, 20_000)
    got = np.array([follower.sample(x)[0] for x in t])
    ref = trajectory.sample(t).joint_positions.reshape(-1, 12)
    err = np.abs(got - ref).max()
    assert err < 0.01, f"{err:.2e} µm"
    # held at the end, at rest
    pos, vel = follower.sample(trajectory.duration + 5.0)
    np.testing.assert_allclose(pos, ref[-1], atol=1e-9)
    assert not vel.any()


def test_markers_name_every_segment(trajectory):
    pts = joint_points_from_trajectory(trajectory, PERIOD)
    assert len(pts.markers) == len(trajectory.segments)
    for marker, seg, start in zip(pts.markers, trajectory.segments, trajectory.starts, strict=True):
        assert (marker.step_index, marker.phase, marker.grasp) == (
            seg.step_index,
            seg.phase,
            seg.grasp,
        )
        assert marker.time_from_start == pytest.approx(start)
    phases = {m.phase for m in pts.markers}
    assert {"engage", "rotate", "attach", "detach"} <= phases
    assert markers_from_dicts([m.to_dict() for m in pts.markers]) == pts.markers


def test_points_are_checked():
    with pytest.raises(ValueError, match="shape"):
        JointPoints(np.zeros(2), np.zeros((2, 11)), np.zeros((2, 12)))
    with pytest.raises(ValueError, match="increase strictly"):
        JointPoints(np.array([0.0, 0.0]), np.zeros((2, 12)), np.zeros((2, 12)))
    with pytest.raises(ValueError, match="finite"):
        JointPoints(np.array([0.0, np.nan]), np.zeros((2, 12)), np.zeros((2, 12)))


def test_default_home_is_the_simulators_shipped_home(stages, home):
    from probe_driver.stages import default_home_tips

    np.testing.assert_array_equal(default_home_tips(stages), home)
