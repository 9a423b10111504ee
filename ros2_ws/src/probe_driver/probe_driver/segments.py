"""Segments of a trajectory and the samples they give (no ROS).

- :class:`LinearSegment`: tips (and possibly the object) move on straight lines,
  synchronised on one normalised profile ``s(t) ∈ [0, 1]`` whose limits come from the
  slowest moving probe (lift, approach, engage, gait reposition/attach/detach,
  translate);
- :class:`RotateSegment`: the object turns about a world axis through its centre ``c`` by
  ``s(t)``; grasping tips follow ``c + rot(u, s) R_before p_k`` exactly, idle tips hold.

Units: µm, s, rad; quaternions ``[x, y, z, w]`` object→world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from probe_common.rotations import (
    object_points_world,
    quat_from_axis_angle,
    quat_multiply,
    quat_normalize,
)
from probe_driver.profiles import TrapezoidProfile
from probe_driver.stages import N_JOINTS

__all__ = ["LinearSegment", "MotionSample", "RotateSegment", "Segment", "sample_from"]


class MotionSample(NamedTuple):
    """The driver's state at one or many times (leading dimension n when sampled at n times).

    Attributes
    ----------
    tips_world : ndarray, shape (..., 4, 3)
        Tip positions, world [µm].
    object_position : ndarray, shape (..., 3)
        Object position c, world [µm].
    object_orientation : ndarray, shape (..., 4)
        Object→world ``[x, y, z, w]``.
    joint_positions : ndarray, shape (..., 12)
        ``probe1_x .. probe4_z`` [µm] (= the tips flattened).
    joint_velocities : ndarray, shape (..., 12)
        [µm/s].
    """

    tips_world: np.ndarray
    object_position: np.ndarray
    object_orientation: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray


def sample_from(tips, velocities, position, orientation) -> MotionSample:
    """A :class:`MotionSample` of tips (..., 4, 3) [µm], their velocities [µm/s] and the pose."""
    lead = tips.shape[:-2]
    return MotionSample(
        tips,
        position,
        orientation,
        tips.reshape((*lead, N_JOINTS)),
        velocities.reshape((*lead, N_JOINTS)),
    )


@dataclass(frozen=True, eq=False)
class LinearSegment:
    """Tips (and the object) move on straight lines, synchronised on one normalised profile.

    Attributes
    ----------
    tips_start, tips_end : ndarray, shape (4, 3)
        World [µm]; ``tips = start + s (end − start)`` with ``s = profile.position(τ)``.
    position_start, position_end : ndarray, shape (3,)
        Object position, world [µm].
    orientation : ndarray, shape (4,)
        Object→world, constant.
    profile : TrapezoidProfile
        Over the normalised distance 1 (or 0 when nothing moves).
    step_index : int
        Plan step this segment belongs to (-1: approach before the first step).
    phase : str
        ``approach``, ``engage``, ``reposition``, ``attach``, ``detach`` or ``translate``.
    grasp : tuple of 4 int, or None
        Probes holding the object during the segment; None while not holding.
    """

    tips_start: np.ndarray
    tips_end: np.ndarray
    position_start: np.ndarray
    position_end: np.ndarray
    orientation: np.ndarray
    profile: TrapezoidProfile
    step_index: int
    phase: str
    grasp: tuple[int, ...] | None

    @property
    def duration(self) -> float:
        return self.profile.duration

    def sample(self, tau: np.ndarray) -> MotionSample:
        """Sample at segment-local times ``tau`` [s], shape (n,)."""
        s = self.profile.position(tau)[:, None]
        ds = self.profile.velocity(tau)[:, None, None]
        delta = self.tips_end - self.tips_start
        # exact at both ends, and a still probe stays bit-for-bit still
        tips = np.where(
            s[:, :, None] >= 1.0, self.tips_end, self.tips_start + s[:, :, None] * delta
        )
        velocities = ds * delta
        position = np.where(
            s >= 1.0,
            self.position_end,
            self.position_start + s * (self.position_end - self.position_start),
        )
        orientation = np.broadcast_to(self.orientation, (len(s), 4)).copy()
        return sample_from(tips, velocities, position, orientation)

    def tip_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact per-probe, per-axis range of the tips over the segment, each (4, 3) [µm]."""
        return np.minimum(self.tips_start, self.tips_end), np.maximum(
            self.tips_start, self.tips_end
        )


@dataclass(frozen=True, eq=False)
class RotateSegment:
    """The object turns by ``s(τ)`` about ``axis_world`` through its centre.

    Grasping tips: ``c + R(s) p_k`` with ``R(s) = rot(u, s) · R_before``; idle tips hold.

    Attributes
    ----------
    center : ndarray, shape (3,)
        Object position c, world [µm] (constant).
    orientation_before : ndarray, shape (4,)
        Object→world at the start of the segment.
    axis_world : ndarray, shape (3,)
        Unit axis u, world.
    angle : float
        Signed total angle [rad]; ``s(τ) = sign(angle) · profile.position(τ)``.
    points_object : ndarray, shape (4, 3)
        Contact points of the grasping probes, object frame [µm] (rows of idle ignored).
    grasping : ndarray of bool, shape (4,)
    idle_tips : ndarray, shape (4, 3)
        Where the idle probes hold, world [µm].
    profile : TrapezoidProfile
        Over ``|angle|`` [rad].
    step_index : int
    phase : str
    grasp : tuple of 4 int
    """

    center: np.ndarray
    orientation_before: np.ndarray
    axis_world: np.ndarray
    angle: float
    points_object: np.ndarray
    grasping: np.ndarray
    idle_tips: np.ndarray
    profile: TrapezoidProfile
    step_index: int
    phase: str
    grasp: tuple[int, ...]

    @property
    def duration(self) -> float:
        return self.profile.duration

    def _sign(self) -> float:
        return -1.0 if self.angle < 0 else 1.0

    def sample(self, tau: np.ndarray) -> MotionSample:
        """Sample at segment-local times ``tau`` [s], shape (n,)."""
        s = self._sign() * self.profile.position(tau)
        ds = self._sign() * self.profile.velocity(tau)
        orientation = quat_normalize(
            quat_multiply(quat_from_axis_angle(self.axis_world, s), self.orientation_before)
        )
        world = object_points_world(
            np.broadcast_to(self.center, (len(s), 3)), orientation, self.points_object
        )
        mask = self.grasping[None, :, None]
        tips = np.where(mask, world, self.idle_tips)
        offsets = world - self.center
        velocities = np.where(mask, ds[:, None, None] * np.cross(self.axis_world, offsets), 0.0)
        position = np.broadcast_to(self.center, (len(s), 3)).copy()
        return sample_from(tips, velocities, position, orientation)

    def tip_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact per-probe, per-axis range of the tips over the rotation, each (4, 3) [µm].

        A grasping tip's coordinate is ``A + B cos s + C sin s`` (with ``r_∥``, ``r_⊥`` and
        ``u × r`` of its initial offset), whose extrema lie at the interval ends or at
        ``s = atan2(C, B) + mπ``.
        """
        u = self.axis_world
        r0 = (
            object_points_world(self.center, self.orientation_before, self.points_object)
            - self.center
        )
        r_par = (r0 @ u)[:, None] * u
        b = r0 - r_par
        c = np.cross(u, r0)
        lo_s, hi_s = min(0.0, self.angle), max(0.0, self.angle)
        base = np.arctan2(c, b)  # (4, 3)
        n_extra = math.ceil((hi_s - lo_s) / math.pi) + 2
        m0 = np.floor((lo_s - base) / math.pi)
        cand = base[..., None] + (m0[..., None] + np.arange(n_extra)) * math.pi
        inside = (cand >= lo_s) & (cand <= hi_s)
        ends = np.broadcast_to(np.array([lo_s, hi_s]), (*base.shape, 2))
        s_all = np.concatenate([np.where(inside, cand, lo_s), ends], axis=-1)
        values = (
            (self.center + r_par)[..., None]
            + b[..., None] * np.cos(s_all)
            + c[..., None] * np.sin(s_all)
        )
        lo = np.where(self.grasping[:, None], values.min(axis=-1), self.idle_tips)
        hi = np.where(self.grasping[:, None], values.max(axis=-1), self.idle_tips)
        return lo, hi


Segment = LinearSegment | RotateSegment
