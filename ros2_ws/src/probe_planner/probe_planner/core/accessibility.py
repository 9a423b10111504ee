"""Probe–object accessibility (paper eq. 2) and its closed form along rotations (eqs. 7–9).

Probe k (unit axis ``a_k``, tip → body, world frame) can touch a contact point with unit
outward normal ``n`` (object frame) at orientation ``R`` (object → world) iff

    m_k(R) = (Rᵀ a_k) · n − sin φ_l ≥ 0,            φ_l = φ + Δφ.            (eq. 2)

Along the world-frame rotation ``R(s) = rot(u, s) · R0`` the margin is a sinusoid in s.
With ``w = R0 n`` (the contact normal in the world frame at s = 0) and Rodrigues' formula
``rot(u, s) w = w cos s + (u × w) sin s + u (u·w)(1 − cos s)``:

    m(s) = a·rot(u, s) w − sin φ_l = A cos s + B sin s + C,
    A = a·w − (u·a)(u·w),   B = a·(u × w),   C = (u·a)(u·w) − sin φ_l.

Writing ``A cos s + B sin s = ρ cos(s − ψ)`` with ``ρ = hypot(A, B)`` and
``ψ = atan2(B, A)``, the margin's only minimum over a period is ``C − ρ`` at
``s = ψ + π (mod 2π)``, and its zeros are ``s = ψ ± arccos(−C/ρ)``. Everything here is
exact (no sampling). The derivation, the relation to the paper's α, β, γ and the
conventions are in ``docs/geometry.md``.
"""

from __future__ import annotations

import math

import numpy as np

from probe_common.validators import checked_array
from probe_planner.core.errors import InvalidRequestError

__all__ = ["accessibility_margin", "accessible_along_rotation", "rotation_limits"]

_TWO_PI = 2.0 * math.pi


def _as_array(value, tail: tuple[int, ...], ndim: int, name: str) -> np.ndarray:
    """Float64 array of ``ndim`` dims whose trailing dims are ``tail``; finite."""
    shape = (None,) * (ndim - len(tail)) + tail
    return checked_array(value, shape, name, error=InvalidRequestError, finite=True, copy=False)


def _check_phi_l(phi_l) -> float:
    phi = float(phi_l)
    if not (math.isfinite(phi) and 0.0 <= phi < math.pi / 2):
        raise InvalidRequestError(f"phi_l must be in [0, π/2) rad, got {phi_l!r}")
    return phi


def accessibility_margin(R_object2world, axes_world, normals_object, phi_l) -> np.ndarray:
    """Accessibility margin of eq. 2 for every orientation, probe and contact.

    Parameters
    ----------
    R_object2world : ndarray, shape (M, 3, 3)
        Object orientations (object → world).
    axes_world : ndarray, shape (K, 3)
        Unit probe axes, tip → body, world frame.
    normals_object : ndarray, shape (N, 3)
        Unit outward contact normals, object frame.
    phi_l : float
        Admissible angle φ_l = φ + Δφ [rad].

    Returns
    -------
    margin : ndarray, shape (M, K, N)
        ``(Rᵀ a_k) · n − sin φ_l`` (dimensionless); probe k can access contact n at
        orientation m iff ``margin[m, k, n] >= 0``.
    """
    R = _as_array(R_object2world, (3, 3), 3, "R_object2world")
    axes = _as_array(axes_world, (3,), 2, "axes_world")
    normals = _as_array(normals_object, (3,), 2, "normals_object")
    sin_phi = math.sin(_check_phi_l(phi_l))
    # Probe axes seen from the object: (Rᵀ a)_i = Σ_j R_ji a_j.
    axes_object = np.einsum("mji,kj->mki", R, axes)
    return axes_object @ normals.T - sin_phi


def _sinusoid(R0, axis_world, axes_world, normals_object, phi_l):
    """Coefficients of m(s) = A cos s + B sin s + C and the direct m(0).

    Shapes: R0 (M, 3, 3), axis_world (M, 3) unit, axes_world (K, 3), normals (N, 3).
    Returns A, B, C, m0, each (M, K, N).
    """
    sin_phi = math.sin(phi_l)
    normals_world = np.einsum("mij,nj->mni", R0, normals_object)  # w, (M, N, 3)
    u_dot_a = axis_world @ axes_world.T  # (M, K)
    u_dot_w = np.einsum("mi,mni->mn", axis_world, normals_world)  # (M, N)
    a_dot_w = np.einsum("ki,mni->mkn", axes_world, normals_world)  # (M, K, N)
    u_cross_w = np.cross(axis_world[:, None, :], normals_world)  # (M, N, 3)
    B = np.einsum("ki,mni->mkn", axes_world, u_cross_w)
    axial = u_dot_a[:, :, None] * u_dot_w[:, None, :]
    A = a_dot_w - axial
    C = axial - sin_phi
    # m(0) straight from eq. 2 rather than as A + C: no cancellation through the axial
    # term, so the start of a rotation agrees with accessibility_margin to rounding.
    m0 = a_dot_w - sin_phi
    return A, B, C, m0


def _unit_axes(axis_world, name: str) -> np.ndarray:
    norm = np.linalg.norm(axis_world, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise InvalidRequestError(f"{name} must be non-zero vectors")
    return axis_world / norm


def accessible_along_rotation(
    R0, axis_world, angle, axes_world, normals_object, phi_l
) -> np.ndarray:
    """Whether eq. 2 holds for every s in [0, angle] along R(s) = rot(u, s) · R0.

    Exact: the margin is the sinusoid ``A cos s + B sin s + C`` (module docstring), so its
    minimum over the closed interval is at an endpoint or at the interior stationary
    point ``s ≡ ψ + π (mod 2π)`` where it equals ``C − ρ``. Intervals of length ≥ 2π
    contain that point.

    Parameters
    ----------
    R0 : ndarray, shape (M, 3, 3)
        Start orientations (object → world).
    axis_world : ndarray, shape (M, 3)
        Rotation axes u, world frame (normalised here); right-handed.
    angle : ndarray, shape (M,)
        Rotation angles [rad]; negative angles rotate the other way (the interval is
        then [angle, 0]).
    axes_world : ndarray, shape (K, 3)
        Unit probe axes, tip → body, world frame.
    normals_object : ndarray, shape (N, 3)
        Unit outward contact normals, object frame.
    phi_l : float
        Admissible angle φ_l [rad].

    Returns
    -------
    ok : ndarray of bool, shape (M, K, N)
        True iff probe k can access contact n at every orientation of rotation m
        (both end orientations included).
    """
    R0 = _as_array(R0, (3, 3), 3, "R0")
    axis = _unit_axes(_as_array(axis_world, (3,), 2, "axis_world"), "axis_world")
    angle = _as_array(angle, (), 1, "angle")
    if not (R0.shape[0] == axis.shape[0] == angle.shape[0]):
        raise InvalidRequestError(
            f"R0, axis_world and angle must share M, got {R0.shape[0]}, {axis.shape[0]}, "
            f"{angle.shape[0]}"
        )
    axes = _as_array(axes_world, (3,), 2, "axes_world")
    normals = _as_array(normals_object, (3,), 2, "normals_object")
    A, B, C, m0 = _sinusoid(R0, axis, axes, normals, _check_phi_l(phi_l))

    s = angle[:, None, None]
    m_end = A * np.cos(s) + B * np.sin(s) + C
    lo = np.minimum(s, 0.0)
    span = np.abs(s)
    psi = np.arctan2(B, A)
    # Distance (forward, mod 2π) from the interval's lower end to the minimiser ψ + π;
    # it is < 2π, so an interval of a full turn or more always contains the minimiser.
    offset = np.mod(psi + math.pi - lo, _TWO_PI)
    interior = offset <= span
    m_interior = np.where(interior, C - np.hypot(A, B), np.inf)
    return np.minimum(np.minimum(m0, m_end), m_interior) >= 0.0


def rotation_limits(
    R0, axis_world, axes_world, normals_object, phi_l
) -> tuple[np.ndarray, np.ndarray]:
    """Accessible rotation range Δθ_k = [θ_min, θ_max] about u from R0 (eqs. 7–9).

    For each probe k and contact n, the maximal closed interval of s containing 0 on
    which eq. 2 holds along ``R(s) = rot(u, s) · R0``. The margin vanishes where
    ``ρ cos(s − ψ) = −C`` (our form of the paper's ``α cos θ + β sin θ = γ``), i.e. at
    ``s = ψ ± δ`` with ``δ = arccos(−C/ρ)``, ψ taken in [−π, π] so that the interval is
    ``[ψ − δ, ψ + δ] ∋ 0``. Its length is 2δ < 2π.

    Conventions:

    * not accessible at s = 0 (eq. 2 fails at R0): both limits are NaN;
    * never lost (``C − ρ ≥ 0``: accessible at every angle, e.g. u ∥ a_k): the limits are
      −inf and +inf, so a rotation by any angle (even several turns) is allowed;
    * otherwise finite, ``−2π < θ_min ≤ 0 ≤ θ_max < 2π``, and a rotation by ``angle``
      keeps the probe accessible iff ``θ_min ≤ angle ≤ θ_max``.

    Parameters
    ----------
    R0 : ndarray, shape (3, 3)
        Start orientation (object → world).
    axis_world : ndarray, shape (3,)
        Rotation axis u, world frame (normalised here); right-handed.
    axes_world : ndarray, shape (K, 3)
        Unit probe axes, tip → body, world frame.
    normals_object : ndarray, shape (N, 3)
        Unit outward contact normals, object frame.
    phi_l : float
        Admissible angle φ_l [rad].

    Returns
    -------
    theta_min, theta_max : ndarray, shape (K, N)
        Limits [rad] of the accessible interval around 0.
    """
    R0 = _as_array(R0, (3, 3), 2, "R0")
    axis = _unit_axes(_as_array(axis_world, (3,), 1, "axis_world"), "axis_world")
    axes = _as_array(axes_world, (3,), 2, "axes_world")
    normals = _as_array(normals_object, (3,), 2, "normals_object")
    A, B, C, m0 = _sinusoid(R0[None], axis[None], axes, normals, _check_phi_l(phi_l))
    A, B, C, m0 = A[0], B[0], C[0], m0[0]

    rho = np.hypot(A, B)
    psi = np.arctan2(B, A)
    never_lost = C - rho >= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(rho > 0.0, -C / np.where(rho > 0.0, rho, 1.0), -1.0)
    delta = np.arccos(np.clip(ratio, -1.0, 1.0))
    # Rounding can put 0 a hair outside [ψ − δ, ψ + δ] when m(0) ≈ 0; keep 0 inside.
    theta_min = np.minimum(psi - delta, 0.0)
    theta_max = np.maximum(psi + delta, 0.0)
    theta_min = np.where(never_lost, -np.inf, theta_min)
    theta_max = np.where(never_lost, np.inf, theta_max)
    blocked = m0 < 0.0
    theta_min = np.where(blocked, np.nan, theta_min)
    theta_max = np.where(blocked, np.nan, theta_max)
    return theta_min, theta_max
