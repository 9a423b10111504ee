"""Rotations and quaternions of the cell (no ROS): one copy of each for every package.

Quaternions are ``[x, y, z, w]`` (scipy's and ``geometry_msgs/Quaternion``'s order) and
map object-frame vectors to the world frame; ``q`` and ``−q`` are the same orientation.

**One strictness policy** for a quaternion that comes from outside (a command line, a
message, a JSON document, a goal), :func:`checked_quaternion`: it must be 4 finite numbers,
not the zero quaternion, with a norm within a tolerance of 1; accepted values are
normalised (kept bit for bit when already within 1e-12 of unit, so JSON round trips are
exact). The tolerance says who wrote the digits:

- :data:`MACHINE_TOLERANCE` (1e-6) for what programs wrote (messages, plan documents):
  a larger error is a bug upstream, refused;
- :data:`HAND_TYPED_TOLERANCE` (1e-3) for what people typed (``--goal 0,0.5196,0.6928,0.5``
  or an action goal given on a command line): four digits give a norm a few 1e-5 off.

The messages are the same everywhere and name the value; the caller chooses the exception
class (``InvalidRequestError`` in the planner, ``argparse.ArgumentTypeError`` on a command
line, ``ValueError`` in the executive). Arrays of many quaternions are checked the same way
by :func:`unit_quaternions` (machine tolerance).

Angles: :func:`geodesic_angle` (checked) and :func:`angle_between` (normalising, for
callers that checked already) are the one geodesic distance, scipy's
``(Rotation(q_a).inv() * Rotation(q_b)).magnitude()`` (an atan2: accurate near 0 and π);
:func:`nearest_orientations` ranks samples by it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common.errors import InvalidRequestError
from probe_common.validators import is_integer

__all__ = [
    "HAND_TYPED_TOLERANCE",
    "MACHINE_TOLERANCE",
    "angle_between",
    "checked_quaternion",
    "geodesic_angle",
    "nearest_orientations",
    "object_points_world",
    "probe_quaternion_from_axis",
    "quat_from_axis_angle",
    "quat_multiply",
    "quat_normalize",
    "unit_quaternions",
]

#: Norm tolerance of quaternions that programs wrote (messages, plan documents, arrays).
MACHINE_TOLERANCE = 1e-6
#: Norm tolerance of quaternions typed by hand (command lines): ``0.7071,0,0,0.7071``.
HAND_TYPED_TOLERANCE = 1e-3
#: Within this of unit norm a value is kept as given (exact round trips).
_EXACT = 1e-12


def checked_quaternion(
    value: Any,
    name: str,
    *,
    tolerance: float = MACHINE_TOLERANCE,
    error: type[Exception] = InvalidRequestError,
) -> tuple[float, float, float, float]:
    """Check one quaternion ``[x, y, z, w]`` from outside and return it normalised.

    Parameters
    ----------
    value : array_like, shape (4,)
    name : str
        What the value is (``"goal_orientation"``, ``"quaternion 1,2,3,4"``): the messages
        start with it.
    tolerance : float
        Largest ``| ‖q‖ − 1 |`` accepted: :data:`MACHINE_TOLERANCE` or
        :data:`HAND_TYPED_TOLERANCE`.
    error : exception type
        Raised (with one message argument) when the value is refused.

    Returns
    -------
    tuple of 4 float
        Unit ``(x, y, z, w)``.
    """
    try:
        q = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be 4 numbers (x, y, z, w), got {value!r}") from None
    shown = "(" + ", ".join(f"{v:.9g}" for v in q.ravel()) + ")"
    if q.shape != (4,):
        raise error(f"{name} must have 4 components (x, y, z, w), got {shown}")
    if not np.all(np.isfinite(q)):
        raise error(f"{name} must be finite, got (x, y, z, w) = {shown}")
    norm = float(np.linalg.norm(q))
    if norm < 1e-12:
        raise error(f"{name} is the zero quaternion, which is no rotation (the identity is w = 1)")
    if abs(norm - 1.0) > tolerance:
        raise error(
            f"{name} must be a unit quaternion: |q| = {norm:.9g} (tolerance {tolerance:g}); "
            f"normalise {shown}"
        )
    if abs(norm - 1.0) > _EXACT:
        q = q / norm
    x, y, z, w = (float(v) for v in q)
    return (x, y, z, w)


def unit_quaternions(
    q: Any, name: str, *, error: type[Exception] = InvalidRequestError
) -> np.ndarray:
    """Check an array of unit quaternions (machine tolerance) and return it renormalised.

    Parameters
    ----------
    q : array_like, shape (..., 4)
    name : str
        Named in the messages.
    error : exception type
        Raised when the array is refused.

    Returns
    -------
    ndarray, shape (..., 4), float64
    """
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be an array of quaternions, got {q!r}") from None
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise error(f"{name} must have shape (..., 4) [x, y, z, w], got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} contains NaN or inf")
    norm = np.linalg.norm(arr, axis=-1, keepdims=True)
    bad = np.abs(norm[..., 0] - 1.0) > MACHINE_TOLERANCE
    if np.any(bad):
        worst = float(norm[..., 0][bad].flat[0])
        raise error(f"{name} must hold unit quaternions, found norm {worst!r}")
    return arr / norm


def angle_between(q_a: Any, q_b: Any) -> np.ndarray:
    """Geodesic angle [rad] of the rotation taking orientation a to b, unchecked.

    Parameters
    ----------
    q_a, q_b : array_like, shape (..., 4)
        Quaternions ``[x, y, z, w]`` (broadcast against each other; normalised here).

    Returns
    -------
    ndarray, shape (...)
        ``(Rotation(q_a).inv() * Rotation(q_b)).magnitude()`` in [0, π]; a scalar array for
        two single quaternions (``float(...)`` it).

    Notes
    -----
    Computed in closed form, ``4·atan2(|a − s b|, |a + s b|)`` with ``s = sign(a·b)`` (the
    chord and its complement on the unit 3-sphere: accurate at 0 and at π, unlike
    ``2·acos|a·b|``), rather than by composing scipy rotations: the planner asks for the
    angles of all 1 252 sample orientations to one orientation several times per plan, and
    scipy 1.17 composes one rotation with 1 252 in 1.0–1.3 ms (array-API dispatch) where
    this takes 0.02 ms. It agrees with scipy to a few 1e-15 (tests/integration/test_sampling.py).
    """
    qa = np.asarray(q_a, dtype=float)
    qb = np.asarray(q_b, dtype=float)
    qa = qa / np.linalg.norm(qa, axis=-1, keepdims=True)
    qb = qb / np.linalg.norm(qb, axis=-1, keepdims=True)
    # q and −q are one orientation: compare a with whichever of ±b lies in its hemisphere.
    qb = np.where(np.sum(qa * qb, axis=-1, keepdims=True) < 0.0, -qb, qb)
    chord = np.linalg.norm(qa - qb, axis=-1)
    complement = np.linalg.norm(qa + qb, axis=-1)
    return np.asarray(4.0 * np.arctan2(chord, complement))


def geodesic_angle(q_a: Any, q_b: Any) -> np.ndarray:
    """Angle of the rotation taking orientation a to orientation b [rad], in [0, π].

    Parameters
    ----------
    q_a, q_b : array_like, shape (..., 4)
        Unit quaternions ``[x, y, z, w]`` (broadcast against each other); q and −q are the
        same orientation.

    Returns
    -------
    ndarray, shape (...)
        ``|rot(q_b) · rot(q_a)⁻¹|`` = ``(Rotation(q_a).inv() * Rotation(q_b)).magnitude()``.

    Raises
    ------
    InvalidRequestError
        Not shape (..., 4), non-finite, or a norm further than 1e-6 from 1.
    """
    return angle_between(unit_quaternions(q_a, "q_a"), unit_quaternions(q_b, "q_b"))


def nearest_orientations(q: Any, samples: Any, k: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The k samples nearest to one orientation, by geodesic angle.

    Parameters
    ----------
    q : array_like, shape (4,)
        Unit quaternion ``[x, y, z, w]``.
    samples : array_like, shape (M, 4), or a record with ``quaternions`` of that shape
        The samples (an ``OrientationSet`` passes as is).
    k : int
        How many, 1..M.

    Returns
    -------
    indices : ndarray, shape (k,), int64
        Sample indices, nearest first (ties by index).
    angles : ndarray, shape (k,)
        Their geodesic angles [rad], non-decreasing.

    Raises
    ------
    InvalidRequestError
        Bad quaternions, no samples, or k outside 1..M.
    """
    qq = unit_quaternions(q, "q")
    if qq.shape != (4,):
        raise InvalidRequestError(f"q must have shape (4,), got {qq.shape}")
    quats = getattr(samples, "quaternions", samples)
    if isinstance(quats, np.ndarray) and quats is not samples:
        quats = np.asarray(quats, dtype=float)  # a checked record (an OrientationSet)
    else:
        quats = unit_quaternions(quats, "samples")
    if quats.ndim != 2 or len(quats) == 0:
        raise InvalidRequestError(f"samples must have shape (M, 4) with M ≥ 1, got {quats.shape}")
    m = len(quats)
    if not is_integer(k) or not 1 <= k <= m:
        raise InvalidRequestError(f"k must be an integer in 1..{m}, got {k!r}")
    angles = angle_between(quats, qq)
    order = np.argsort(angles, kind="stable")[:k]
    return order.astype(np.int64), angles[order]


def quat_multiply(q1: Any, q2: Any) -> np.ndarray:
    """Hamilton product ``q1 ⊗ q2`` of ``[x, y, z, w]`` quaternions, broadcasting (..., 4).

    Written out (rather than through scipy) so that the result is continuous in its inputs:
    scipy may return either sign of a product.
    """
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    x1, y1, z1, w1 = np.moveaxis(q1, -1, 0)
    x2, y2, z2, w2 = np.moveaxis(q2, -1, 0)
    return np.stack(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ],
        axis=-1,
    )


def quat_from_axis_angle(axis_world: Any, angles: Any) -> np.ndarray:
    """Quaternions ``[x, y, z, w]`` of ``rot(axis, angle)``, shape ``angles.shape + (4,)``.

    Written out: the axis is used as given (scipy's ``from_rotvec`` would renormalise it),
    and the sign follows the angle continuously.
    """
    axis = np.asarray(axis_world, dtype=float)
    half = 0.5 * np.asarray(angles, dtype=float)[..., None]
    return np.concatenate([np.sin(half) * axis, np.cos(half)], axis=-1)


def quat_normalize(q: Any) -> np.ndarray:
    """Unit quaternion(s) (..., 4)."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def probe_quaternion_from_axis(axis_world: Any) -> np.ndarray:
    """The fixed orientation of a probe: the rotation taking world +z to its axis.

    Parameters
    ----------
    axis_world : array_like, shape (3,)
        Unit axis, tip → body, world frame.

    Returns
    -------
    ndarray, shape (4,)
        ``[x, y, z, w]``; the shortest rotation (about ``z × a``), or π about x when
        ``a = −z``.
    """
    a = np.asarray(axis_world, dtype=float)
    a = a / np.linalg.norm(a)
    cos = float(a[2])
    if cos < -1.0 + 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    # half-way quaternion: [z × a, 1 + z·a], normalised
    q = np.array([-a[1], a[0], 0.0, 1.0 + cos])
    return q / np.linalg.norm(q)


def object_points_world(position_world: Any, orientation: Any, points_object: Any) -> np.ndarray:
    """``c + R p`` for object-frame points, for one or many poses.

    Parameters
    ----------
    position_world : array_like, shape (..., 3)
        Object position c, world [µm].
    orientation : array_like, shape (..., 4)
        Object→world quaternion(s) ``[x, y, z, w]`` (normalised here).
    points_object : array_like, shape (m, 3)
        Points in the object frame [µm].

    Returns
    -------
    ndarray, shape (..., m, 3)
        World points [µm].
    """
    q = np.asarray(orientation, dtype=float)
    matrices = Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape((*q.shape[:-1], 3, 3))
    offsets = np.einsum("...ij,mj->...mi", matrices, np.asarray(points_object, dtype=float))
    return np.asarray(position_world, dtype=float)[..., None, :] + offsets
