"""A plan's motion as joint-trajectory points for the twelve stage axes, and back (no ROS).

What ros2_control's joint_trajectory_controller executes is a list of points (positions,
velocities, ``time_from_start``) that it interpolates: cubic between points that carry
positions and velocities. :func:`joint_points_from_trajectory` samples a
:class:`~probe_driver.trajectory.Trajectory` at every segment boundary (every stop,
so every contact event falls on a point) and at least every ``period`` seconds in between;
:class:`JointPointsFollower` is the interpolation (cubic Hermite, as the controller's), so
the simulator and the tests run a trajectory the way a controller would.

Gait and contact events have no place in the points themselves; they travel as
:class:`TrajectoryMarker` records beside them (``markers`` in the ``--trajectory`` file and
the ``/plan`` response; docs/driver.md, "Joint trajectories"): one per segment, at its
start, with the plan step (-1: the approach), the segment's phase and the grasp it holds.
A probe touches its contact at the *end* of an ``engage`` or ``attach`` segment (the start
of the next marker) and lets go at the start of a ``detach``.

Units: µm, µm/s, s (the messages' m and m/s are :mod:`probe_driver.conversions`'
business). Joint order: ``probe1_x, probe1_y, probe1_z, ..., probe4_z``, as on
``/joint_states``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from probe_driver.plan_records import DriverPlan, DriverState
from probe_driver.stages import N_JOINTS
from probe_driver.trajectory import Trajectory
from probe_driver.validation import prepare_execution

__all__ = [
    "JointPoints",
    "JointPointsFollower",
    "TrajectoryMarker",
    "joint_points_from_home",
    "joint_points_from_trajectory",
    "markers_from_dicts",
]


@dataclass(frozen=True)
class TrajectoryMarker:
    """A segment of the motion: where a phase starts.

    Attributes
    ----------
    time_from_start : float
        [s].
    step_index : int
        0-based plan step; -1 for the approach (and a re-seat) before the first step.
    phase : str
        ``lift``, ``approach``, ``engage``, ``rotate``, ``reposition``, ``attach``,
        ``detach``, ``translate``, ``reseat``.
    grasp : tuple of 4 int, or None
        The contact each probe holds during the segment (0 = idle); None before the object
        is held.
    """

    time_from_start: float
    step_index: int
    phase: str
    grasp: tuple[int, ...] | None

    def to_dict(self) -> dict:
        """JSON-ready: ``{"time_from_start", "step", "phase", "grasp"}`` (``step`` 0-based)."""
        return {
            "time_from_start": self.time_from_start,
            "step": self.step_index,
            "phase": self.phase,
            "grasp": None if self.grasp is None else list(self.grasp),
        }


def markers_from_dicts(items) -> tuple[TrajectoryMarker, ...]:
    """Inverse of :meth:`TrajectoryMarker.to_dict` over a list."""
    return tuple(
        TrajectoryMarker(
            float(d["time_from_start"]),
            int(d["step"]),
            str(d["phase"]),
            None if d.get("grasp") is None else tuple(int(g) for g in d["grasp"]),
        )
        for d in items
    )


@dataclass(frozen=True, eq=False)
class JointPoints:
    """Joint-trajectory points of the twelve stage axes.

    Attributes
    ----------
    times : ndarray, shape (n,)
        ``time_from_start`` [s], strictly increasing, from 0.
    positions : ndarray, shape (n, 12)
        [µm], joint order :data:`JOINT_NAMES`.
    velocities : ndarray, shape (n, 12)
        [µm/s].
    markers : tuple of TrajectoryMarker
    plan_id : str
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    markers: tuple[TrajectoryMarker, ...] = ()
    plan_id: str = ""

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        p = np.asarray(self.positions, dtype=float)
        v = np.asarray(self.velocities, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise ValueError(f"times must have shape (n,), n >= 1; got {t.shape}")
        if p.shape != (t.size, N_JOINTS) or v.shape != (t.size, N_JOINTS):
            raise ValueError(
                f"positions and velocities must have shape ({t.size}, {N_JOINTS}); got "
                f"{p.shape} and {v.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise ValueError("joint trajectory points must be finite")
        if np.any(np.diff(t) <= 0) or t[0] < 0:
            raise ValueError("time_from_start must start at >= 0 and increase strictly")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "velocities", v)

    @property
    def duration(self) -> float:
        """``time_from_start`` of the last point [s]."""
        return float(self.times[-1])


def joint_points_from_trajectory(trajectory: Trajectory, period: float) -> JointPoints:
    """Sample a trajectory into joint-trajectory points.

    Parameters
    ----------
    trajectory : Trajectory
    period : float
        Largest time between two points [s] (> 0); the control period is a good choice:
        cubic interpolation of these points then stays within a few nm of the motion
        (``tests/unit/test_joint_trajectory.py`` measures it).

    Returns
    -------
    JointPoints
        A point at ``t = 0``, at every segment end, and every ``period`` within segments.
    """
    if not period > 0:
        raise ValueError(f"period must be > 0 s, got {period!r}")
    times = [np.zeros(1)]
    for start, end in zip(trajectory.starts, trajectory.ends, strict=True):
        if end <= start:
            continue  # a segment of zero length adds no point (its marker stays)
        n = max(1, int(np.ceil((end - start) / period - 1e-9)))
        times.append(start + (end - start) * np.arange(1, n + 1) / n)
    t = np.concatenate(times)
    keep = np.concatenate([[True], np.diff(t) > 1e-9])
    t = t[keep]
    sample = trajectory.sample(t)
    # At a segment boundary every segment is at rest (rest-to-rest profiles): the
    # velocity there is 0 whichever side samples it.
    markers = tuple(
        TrajectoryMarker(float(start), seg.step_index, seg.phase, seg.grasp)
        for start, seg in zip(trajectory.starts, trajectory.segments, strict=True)
    )
    return JointPoints(
        t,
        sample.joint_positions.reshape(len(t), N_JOINTS),
        sample.joint_velocities.reshape(len(t), N_JOINTS),
        markers,
        trajectory.plan_id,
    )


def joint_points_from_home(plan: DriverPlan, stages, home_tips_world, period: float) -> JointPoints:
    """The points of ``plan`` as the driver would run it from its home (holding nothing):
    checked exactly as the driver checks a plan, approach included.

    Parameters
    ----------
    plan : DriverPlan
    stages : sequence of Probe, length 4
    home_tips_world : array_like, shape (4, 3)
        The stages' tips before the plan, world [µm].
    period : float
        Largest time between two points [s].

    Raises
    ------
    PlanRejectedError
        When the driver would refuse the plan from there (with its reasons).
    """
    state = DriverState(np.asarray(home_tips_world, dtype=float))
    return joint_points_from_trajectory(prepare_execution(plan, stages, state, period), period)


class JointPointsFollower:
    """What a joint trajectory controller makes of the points: cubic Hermite interpolation
    of positions and velocities, holding the last point after the end (and the first
    before the start).

    Parameters
    ----------
    points : JointPoints
    """

    def __init__(self, points: JointPoints) -> None:
        self.points = points
        self._spline = (
            CubicHermiteSpline(points.times, points.positions, points.velocities, axis=0)
            if points.times.size >= 2
            else None
        )

    @property
    def duration(self) -> float:
        return self.points.duration

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions [µm] and velocities [µm/s] at ``t`` [s from start], shape (12,)."""
        p = self.points
        if self._spline is None or t >= p.times[-1]:
            return p.positions[-1].copy(), np.zeros(N_JOINTS)
        if t <= p.times[0]:
            return p.positions[0].copy(), np.zeros(N_JOINTS)
        return self._spline(t), self._spline(t, 1)
