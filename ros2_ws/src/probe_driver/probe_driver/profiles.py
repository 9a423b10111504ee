"""Time-optimal motion profiles of the stages (no ROS): the 1-D trapezoid and the limits.

A segment of a trajectory (:mod:`probe_driver.segments`) runs on one
:class:`TrapezoidProfile`; :func:`linear_profile` and :func:`rotation_profile` derive its
limits from the stages' speed and acceleration limits (the slowest probe sets the pace).
Units: µm, s, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["MIN_LEVER_ARM", "TrapezoidProfile", "linear_profile", "rotation_profile"]

#: Smallest lever arm [µm] used to derive angular limits: a tip closer than this to the
#: rotation axis barely moves, and without a floor the angular speed would be unbounded.
MIN_LEVER_ARM = 1.0


@dataclass(frozen=True)
class TrapezoidProfile:
    """Time-optimal rest-to-rest motion over ``distance`` with ``|v| ≤ v_max``, ``|a| ≤ a_max``.

    Bang-coast-bang: accelerate at ``a_max``, cruise at ``v_max``, decelerate at ``a_max``;
    triangular (no cruise, peak ``√(a_max · distance)``) when ``distance < v_max² / a_max``.
    ``position(t) == distance`` exactly for ``t ≥ duration``.

    Parameters
    ----------
    distance : float
        Path length ≥ 0 (µm, rad or a normalised unit, the caller's choice).
    max_speed, max_accel : float
        Limits > 0 in the same unit per s and per s².
    """

    distance: float
    max_speed: float
    max_accel: float
    peak_speed: float = field(init=False)
    t_accel: float = field(init=False)
    t_cruise: float = field(init=False)
    duration: float = field(init=False)

    def __post_init__(self) -> None:
        d, v, a = float(self.distance), float(self.max_speed), float(self.max_accel)
        if not (math.isfinite(d) and d >= 0):
            raise ValueError(f"distance must be finite and >= 0, got {self.distance!r}")
        if not (math.isfinite(v) and v > 0 and math.isfinite(a) and a > 0):
            raise ValueError(f"limits must be finite and > 0, got v={v!r}, a={a!r}")
        if d * a >= v * v:
            peak = v
            t_cruise = (d - v * v / a) / v
        else:
            peak = math.sqrt(a * d)
            t_cruise = 0.0
        t_accel = peak / a
        for name, value in (
            ("distance", d),
            ("max_speed", v),
            ("max_accel", a),
            ("peak_speed", peak),
            ("t_accel", t_accel),
            ("t_cruise", t_cruise),
            ("duration", 2.0 * t_accel + t_cruise),
        ):
            object.__setattr__(self, name, value)

    def position(self, t) -> np.ndarray:
        """Distance travelled at times ``t`` [s] (any shape), clamped to ``[0, distance]``."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        a, ta = self.max_accel, self.t_accel
        accel = 0.5 * a * t * t
        cruise = 0.5 * a * ta * ta + self.peak_speed * (t - ta)
        # written from the end so that the target is reached exactly
        decel = self.distance - 0.5 * a * (self.duration - t) ** 2
        s = np.where(t < ta, accel, np.where(t < ta + self.t_cruise, cruise, decel))
        return np.where(t >= self.duration, self.distance, s)

    def velocity(self, t) -> np.ndarray:
        """Speed at times ``t`` [s] (any shape)."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        a, ta = self.max_accel, self.t_accel
        return np.where(
            t < ta,
            a * t,
            np.where(t < ta + self.t_cruise, self.peak_speed, a * (self.duration - t)),
        )

    def acceleration(self, t) -> np.ndarray:
        """Acceleration at times ``t`` [s] (any shape); 0 outside ``[0, duration)``."""
        t = np.asarray(t, dtype=float)
        ta = self.t_accel
        inside = (t >= 0) & (t < self.duration)
        acc = np.where(
            t < ta, self.max_accel, np.where(t < ta + self.t_cruise, 0.0, -self.max_accel)
        )
        return np.where(inside, acc, 0.0)


def linear_profile(tips_start, tips_end, stages) -> TrapezoidProfile:
    """Normalised profile (distance 1) moving every tip on its line within its limits.

    The slowest probe sets the pace: ``v = min_k v_k / L_k``, ``a = min_k a_k / L_k`` over
    the probes that move (``L_k = ‖end_k − start_k‖``), so each tip's speed and acceleration
    stay within its own stage's limits.

    Parameters
    ----------
    tips_start, tips_end : array_like, shape (4, 3)
        World [µm].
    stages : sequence of Probe, length 4

    Returns
    -------
    TrapezoidProfile
        Distance 1 (or 0 with duration 0 when no tip moves).
    """
    lengths = np.linalg.norm(np.asarray(tips_end) - np.asarray(tips_start), axis=1)
    moving = lengths > 0
    if not np.any(moving):
        return TrapezoidProfile(0.0, 1.0, 1.0)
    v = np.array([s.max_speed for s in stages])[moving] / lengths[moving]
    a = np.array([s.max_accel for s in stages])[moving] / lengths[moving]
    return TrapezoidProfile(1.0, float(v.min()), float(a.min()))


def rotation_profile(axis_world, angle: float, offsets_world, stages) -> TrapezoidProfile:
    """Time-optimal angle profile keeping every grasping tip within its speed and accel limits.

    A tip at offset ``r`` from the centre has lever arm ``ρ = ‖u × r‖`` (constant during the
    rotation), speed ``ρ ṡ`` and acceleration ``ρ √(s̈² + ṡ⁴)`` (tangential and centripetal).
    The angular speed cap ``ω = min_k min(v_k / ρ_k, √(a_k / (√2 ρ_k)))`` keeps the
    centripetal part below ``a_k / √2``; the angular acceleration
    ``α = min_k √((a_k / ρ_k)² − ω⁴)`` then uses what is left, so ``‖a_k‖ ≤ a_k`` throughout.

    Parameters
    ----------
    axis_world : array_like, shape (3,)
        Unit rotation axis, world.
    angle : float
        Signed rotation angle [rad].
    offsets_world : array_like, shape (m, 3)
        Offsets ``r_k = R p_k`` of the grasping tips from the object centre, world [µm].
    stages : sequence of Probe, length m
        The stages of those probes, in the same order.

    Returns
    -------
    TrapezoidProfile
        Over ``|angle|`` [rad], limits in rad/s and rad/s².
    """
    rho = np.linalg.norm(
        np.cross(np.asarray(axis_world, float), np.asarray(offsets_world, float)), axis=1
    )
    rho = np.maximum(rho, MIN_LEVER_ARM)
    v = np.array([s.max_speed for s in stages])
    a = np.array([s.max_accel for s in stages])
    omega = float(np.min(np.minimum(v / rho, np.sqrt(a / (math.sqrt(2.0) * rho)))))
    alpha = float(np.min(np.sqrt((a / rho) ** 2 - omega**4)))
    return TrapezoidProfile(abs(float(angle)), omega, alpha)
