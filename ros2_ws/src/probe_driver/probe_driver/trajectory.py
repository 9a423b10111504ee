"""The motion of a whole plan (no ROS): segments back to back, and how they are built.

:func:`build_trajectory` turns a checked :class:`~probe_driver.plan_records.DriverPlan`
into a :class:`Trajectory` of :mod:`probe_driver.segments` from what the driver holds
(free moves keep idle probes clear of the object, docs/driver.md "Free moves");
:func:`reseated_state` / :func:`reseat_segment` re-seat a grasp on a plan made from a
measured pose. Units: µm, s, rad; quaternions ``[x, y, z, w]`` object→world.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common.probes import N_PROBES
from probe_common.rotations import object_points_world, quat_normalize
from probe_common.steps import StepKind
from probe_driver.plan_records import DriverPlan, DriverState
from probe_driver.profiles import linear_profile, rotation_profile
from probe_driver.segments import LinearSegment, MotionSample, RotateSegment, sample_from
from probe_driver.stages import check_stages

__all__ = [
    "StepProgress",
    "Trajectory",
    "build_trajectory",
    "reseat_segment",
    "reseated_state",
    "static_sample",
    "with_prefix",
]


class StepProgress(NamedTuple):
    """Where a trajectory is at a time: current step, progress within it and overall."""

    step_index: int
    step_progress: float
    progress: float
    phase: str


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The motion of a whole plan: segments back to back from ``t = 0``.

    Attributes
    ----------
    plan_id : str
    segments : tuple of Segment
        At least one.
    step_count : int
        Number of plan steps (segments carry ``step_index`` in ``-1 .. step_count − 1``).
    final_grasp : tuple of 4 int, or None
        The grasp holding the object once the trajectory is done.
    """

    plan_id: str
    segments: tuple
    step_count: int
    final_grasp: tuple[int, ...] | None = None
    starts: np.ndarray = field(init=False)
    ends: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if not self.segments:
            raise ValueError("a trajectory needs at least one segment")
        ends = np.cumsum([seg.duration for seg in self.segments])
        object.__setattr__(self, "ends", ends)
        object.__setattr__(self, "starts", np.concatenate([[0.0], ends[:-1]]))

    @property
    def duration(self) -> float:
        """Total duration [s]."""
        return float(self.ends[-1])

    def _locate(self, t: np.ndarray) -> np.ndarray:
        # first segment ending after t: zero-length segments are skipped, t ≥ end -> last
        return np.minimum(np.searchsorted(self.ends, t, side="right"), len(self.segments) - 1)

    def sample(self, t) -> MotionSample:
        """State at times ``t`` [s] (scalar or shape (n,)); clamped to ``[0, duration]``.

        Returns
        -------
        MotionSample
            Arrays with a leading dimension n, or none for a scalar ``t``.
        """
        scalar = np.ndim(t) == 0
        t = np.atleast_1d(np.asarray(t, dtype=float))
        index = self._locate(t)
        tips = np.empty((len(t), N_PROBES, 3))
        vel = np.empty((len(t), N_PROBES, 3))
        pos = np.empty((len(t), 3))
        quat = np.empty((len(t), 4))
        for i in np.unique(index):
            sel = index == i
            seg = self.segments[i]
            tau = np.clip(t[sel] - self.starts[i], 0.0, seg.duration)
            part = seg.sample(tau)
            tips[sel], vel[sel] = part.tips_world, part.joint_velocities.reshape(-1, N_PROBES, 3)
            pos[sel], quat[sel] = part.object_position, part.object_orientation
        out = sample_from(tips, vel, pos, quat)
        if scalar:
            return MotionSample(*(x[0] for x in out))
        return out

    def segment_at(self, t: float) -> int:
        """Index of the segment running at time ``t`` [s] (the last one once finished)."""
        return int(self._locate(np.asarray([t], dtype=float))[0])

    def step_span(self, step_index: int) -> tuple[float, float]:
        """Start and end time [s] of a plan step (or of the approach, ``step_index = -1``)."""
        idx = [i for i, seg in enumerate(self.segments) if seg.step_index == step_index]
        if not idx:
            raise ValueError(f"no segment of step {step_index}")
        return float(self.starts[idx[0]]), float(self.ends[idx[-1]])

    def progress_at(self, t: float) -> StepProgress:
        """Current step, its progress [0, 1] and the plan's progress [0, 1] at time ``t``."""
        seg = self.segments[self.segment_at(t)]
        if t >= self.duration:
            last = self.step_count - 1 if self.step_count else -1
            return StepProgress(last, 1.0, 1.0, "done")
        t0, t1 = self.step_span(seg.step_index)
        step_progress = 1.0 if t1 <= t0 else float(np.clip((t - t0) / (t1 - t0), 0.0, 1.0))
        return StepProgress(
            seg.step_index, step_progress, float(np.clip(t / self.duration, 0, 1)), seg.phase
        )

    def state_at(self, t: float) -> DriverState:
        """What the driver holds if it stops at time ``t`` [s] (``final_grasp`` once done)."""
        grasp = self.final_grasp if t >= self.duration else self.segments[self.segment_at(t)].grasp
        sample = self.sample(float(t))
        return DriverState(
            sample.tips_world, sample.object_position, sample.object_orientation, grasp
        )

    def tip_bounds(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Exact tip range of every segment: list of (lo, hi), each (4, 3) [µm]."""
        return [seg.tip_bounds() for seg in self.segments]


def _engaged(grasp) -> np.ndarray:
    return np.asarray(grasp) != 0


def build_trajectory(plan: DriverPlan, stages, state: DriverState) -> Trajectory:
    """Turn a (structurally checked) plan into the driver's trajectory from ``state``.

    Free moves keep every probe that does not hold the object clear of it (docs/driver.md,
    "Free moves"). With ``R`` = :attr:`DriverPlan.clearance_radius` and ``d_k`` the retract
    distance, the *clearance height* of probe k is ``h_k = R + d_k`` above the object
    centre ``c`` along its own axis ``a_k``: a tip with ``(tip - c)·a_k ≥ h_k`` has its
    whole cone (which opens along ``+a_k``) beyond the plane that bounds the ball of
    radius R about c, so neither the object nor any rotation of it about c can touch it.

    - Approach (when ``state`` holds no object): the object is placed at the plan's start
      pose; every probe below its clearance height first rises along its axis (``lift``;
      the cone moves into itself, so this is safe from wherever it is); each grasping
      probe then moves at its height to the point above its contact on its axis
      (``approach``) and descends along the axis onto ``x_c = c + R p`` (``engage``).
    - Gait: the attaching probe, idle at or above its clearance height, moves at its
      height to above its new contact (``reposition``) and descends onto it (``attach``);
      the detaching one rises along its axis by ``d_k``, and further if needed, up to its
      clearance height (``detach``). An accessible contact's cone lies on the free side of
      the contact's tangent plane, which the object does not cross, and so does every cone
      above it on the same axis.
    - Rotation: idle probes hold still, above their clearance heights.
    - Translation: the grasping tips and the object move together; idle probes move with
      them, keeping their clearance.

    The driver carries the object pose forward itself (each rotation ends at
    ``rot(u, θ) · q_before``), so the tips stay exactly on ``c + R p``.

    Parameters
    ----------
    plan : DriverPlan
        Checked with :func:`probe_driver.validation.plan_problems` first (contact ids
        known, grasps consistent, finite numbers).
    stages : sequence of Probe, length 4
    state : DriverState
        Where the driver is now.

    Returns
    -------
    Trajectory
    """
    stages = check_stages(stages)
    axes = np.array([s.axis_world for s in stages])
    retract = np.array([s.retract_distance for s in stages])
    clearance = plan.clearance_radius + retract  # (4,) [µm] above c along each axis
    tips = state.tips_world.copy()
    q = quat_normalize(plan.start_orientation)
    c = plan.start_position.copy()
    segments: list = []

    def heights(points: np.ndarray) -> np.ndarray:
        """Height of each probe's point above c along its own axis, shape (4,) [µm]."""
        return np.einsum("kj,kj->k", points - c, axes)

    def linear(tips_end, step_index, phase, grasp, position_end=None):
        nonlocal tips, c
        position_end = c if position_end is None else position_end
        profile = linear_profile(tips, tips_end, stages)
        segments.append(
            LinearSegment(
                tips.copy(),
                tips_end.copy(),
                c.copy(),
                position_end.copy(),
                q.copy(),
                profile,
                step_index,
                phase,
                grasp,
            )
        )
        tips, c = tips_end.copy(), position_end.copy()

    def lift(free: np.ndarray, step_index: int, grasp) -> None:
        """Raise the ``free`` probes that are below their clearance height, if any."""
        rise = np.where(free, np.maximum(0.0, clearance - heights(tips)), 0.0)
        if np.any(rise > 0.0):
            linear(tips + rise[:, None] * axes, step_index, "lift", grasp)

    if not state.holding:
        grasp = plan.start_grasp
        engaged = _engaged(grasp)
        contacts_world = object_points_world(c, q, plan.contact_points(grasp))
        lift(np.ones(N_PROBES, dtype=bool), -1, None)
        over = contacts_world + (heights(tips) - heights(contacts_world))[:, None] * axes
        linear(np.where(engaged[:, None], over, tips), -1, "approach", None)
        linear(np.where(engaged[:, None], contacts_world, tips), -1, "engage", None)

    for i, step in enumerate(plan.steps):
        if step.kind == StepKind.ROTATE:
            engaged = _engaged(step.grasp_before)
            points = plan.contact_points(step.grasp_before)
            offsets = object_points_world(c, q, points) - c
            idx = np.flatnonzero(engaged)
            profile = rotation_profile(
                step.axis_world, step.angle, offsets[idx], [stages[k] for k in idx]
            )
            seg = RotateSegment(
                c.copy(),
                q.copy(),
                step.axis_world.copy(),
                step.angle,
                points,
                engaged,
                tips.copy(),
                profile,
                i,
                "rotate",
                step.grasp_before,
            )
            segments.append(seg)
            end = seg.sample(np.array([seg.duration]))
            tips, q = end.tips_world[0], end.object_orientation[0]
        elif step.kind == StepKind.GAIT:
            before, after = np.asarray(step.grasp_before), np.asarray(step.grasp_after)
            k_a = int(np.flatnonzero((before == 0) & (after != 0))[0])
            k_d = int(np.flatnonzero((before != 0) & (after == 0))[0])
            only_a = np.arange(N_PROBES) == k_a
            lift(only_a, i, step.grasp_before)  # (idle probes normally are above already)
            contact = object_points_world(c, q, plan.contact_points(step.grasp_after)[[k_a]])[0]
            above = heights(tips)[k_a] - float((contact - c) @ axes[k_a])
            target = tips.copy()
            target[k_a] = contact + above * axes[k_a]
            linear(target, i, "reposition", step.grasp_before)
            target = tips.copy()
            target[k_a] = contact
            linear(target, i, "attach", step.grasp_before)
            rise = max(retract[k_d], clearance[k_d] - heights(tips)[k_d])
            target = tips.copy()
            target[k_d] = tips[k_d] + rise * axes[k_d]
            linear(target, i, "detach", step.grasp_after)
        else:
            # Everything moves with the object: the grasp holds it, idle probes keep clear.
            linear(
                tips + step.translation_world,
                i,
                "translate",
                step.grasp_before,
                c + step.translation_world,
            )

    if not segments:  # holding already and nothing to do: one still segment
        linear(tips.copy(), -1, "hold", state.grasp)
    final_grasp = plan.steps[-1].grasp_after if plan.steps else plan.start_grasp
    return Trajectory(plan.plan_id, tuple(segments), len(plan.steps), tuple(final_grasp))


def reseated_state(plan: DriverPlan, state: DriverState) -> DriverState | None:
    """The held state after re-seating the grasp on the plan's start, or None.

    A disturbance profile (:mod:`probe_driver_sim.disturbances`) leaves the real object off
    the nominal pose the driver tracks; a plan made from the *measured* pose then starts
    near the true pose, not at the nominal one. Within ``state.reseat_angle`` [rad] and
    ``state.reseat_distance`` [µm] of the true pose, with the held grasp, the driver
    re-seats: the grasping tips move onto the plan's start contacts ``c + R p`` (a short
    linear move, :func:`reseat_segment`) and the nominal pose becomes the plan's start.

    Returns
    -------
    DriverState or None
        Nominal pose = the plan's start, grasping tips on ``c + R p``, idle tips unchanged;
        None when no re-seat applies (not holding, ``ideal``, grasp differs, too far).
    """
    if not state.holding or state.reseat_angle <= 0.0 or state.true_orientation is None:
        return None
    if tuple(plan.start_grasp) != tuple(state.grasp):
        return None
    true_rot = Rotation.from_quat(state.true_orientation)
    start_rot = Rotation.from_quat(quat_normalize(plan.start_orientation))
    angle = float((start_rot.inv() * true_rot).magnitude())
    true_c = state.object_position if state.true_position is None else state.true_position
    if angle > state.reseat_angle or np.linalg.norm(plan.start_position - true_c) > (
        state.reseat_distance
    ):
        return None
    engaged = _engaged(state.grasp)
    contacts = object_points_world(
        plan.start_position, plan.start_orientation, plan.contact_points(state.grasp)
    )
    tips = np.where(engaged[:, None], contacts, state.tips_world)
    return DriverState(
        tips, plan.start_position.copy(), quat_normalize(plan.start_orientation), state.grasp
    )


def reseat_segment(tips_from, state: DriverState, stages) -> LinearSegment:
    """The re-seat move from the held tips onto ``state``'s (:func:`reseated_state`):
    step -1, phase ``reseat``, the object still at the new nominal pose."""
    return LinearSegment(
        np.asarray(tips_from, dtype=float).copy(),
        state.tips_world.copy(),
        state.object_position.copy(),
        state.object_position.copy(),
        state.object_orientation.copy(),
        linear_profile(tips_from, state.tips_world, stages),
        -1,
        "reseat",
        state.grasp,
    )


def with_prefix(trajectory: Trajectory, segment) -> Trajectory:
    """``trajectory`` with ``segment`` run first."""
    return Trajectory(
        trajectory.plan_id,
        (segment, *trajectory.segments),
        trajectory.step_count,
        trajectory.final_grasp,
    )


def static_sample(state: DriverState) -> MotionSample:
    """The driver holding still in ``state`` (zero velocities; identity pose if no object)."""
    position = np.zeros(3) if state.object_position is None else state.object_position
    orientation = (
        np.array([0.0, 0.0, 0.0, 1.0])
        if state.object_orientation is None
        else state.object_orientation
    )
    tips = state.tips_world.copy()
    return sample_from(tips, np.zeros_like(tips), position.copy(), orientation.copy())
