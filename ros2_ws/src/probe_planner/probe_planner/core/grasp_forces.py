"""Force set-points of a grasp (OSQP): the smallest contact forces balancing a wrench.

Object frame, µm, µN; the friction pyramids and grasp matrix are
:mod:`probe_planner.core.stability`'s. :func:`solve_grasp_forces` accepts a solution (OSQP,
or the exact NNLS fallback when OSQP's fails) only if, after clipping to the bounds, the
equilibrium residual (∞-norm, scaled wrench) is at most ``FORCE_RESIDUAL_TOL * f_max``
(1e-6).
"""

from __future__ import annotations

import math

import numpy as np
import osqp
import scipy.linalg
import scipy.optimize
import scipy.sparse as sp

from probe_planner.core.errors import InvalidRequestError
from probe_planner.core.stability import (
    check_parameters,
    finite_vectors,
    friction_pyramid,
    grasp_wrench_matrix,
    pulloff_wrench,
    unit_normals,
)

__all__ = ["FORCE_RESIDUAL_TOL", "pulloff_forces", "solve_grasp_forces"]


FORCE_RESIDUAL_TOL = 1e-6
"""Largest accepted equilibrium residual of a force solution, relative to f_max."""


def solve_grasp_forces(
    points: np.ndarray,
    normals: np.ndarray,
    wrench_ext: np.ndarray,
    mu: float,
    f_max: float,
    sides: int,
    torque_scale: float,
) -> np.ndarray | None:
    """Smallest contact forces balancing an external wrench (OSQP QP).

    Minimises ``Σ λ²`` subject to ``G λ = -ŵ_ext``, ``λ >= 0``, per-contact
    ``Σ_j λ_kj <= f_max`` (pyramid edges, scaled wrench space). The equality is eliminated
    through the null space of ``G`` and the remaining least-distance problem is solved by
    OSQP (polished); if OSQP's answer fails the check (ADMM stalls on ill-conditioned
    grasps, ε ≲ 1e-3·f_max), the exact Lawson–Hanson NNLS method decides instead.

    Parameters
    ----------
    points : ndarray, shape (m, 3) [µm]
        Grasping contact points, object frame.
    normals : ndarray, shape (m, 3)
        Unit outward normals, object frame.
    wrench_ext : ndarray, shape (6,)
        External wrench on the object: force [µN] and torque about O [µN·µm], object frame.
    mu, f_max, sides, torque_scale
        As in :func:`force_closure`.

    Returns
    -------
    forces : ndarray, shape (m, 3) [µN] or None
        Force each probe applies ON THE OBJECT, object frame (rotate to world with R).
        Every returned solution is checked: edge magnitudes clipped to ``λ >= 0`` and
        ``Σ_j λ_kj <= f_max`` (so each force is inside its inscribed pyramid and
        ``|f_k| <= f_max`` exactly), equilibrium residual (∞-norm, scaled wrench) <=
        ``FORCE_RESIDUAL_TOL·f_max``. None when no checked solution exists (infeasible QP).
    """
    check_parameters(mu, f_max, sides, torque_scale)
    p, n = finite_vectors("points", points, (3,)), unit_normals("normals", normals, (3,))
    if p.ndim != 2 or p.shape != n.shape or p.shape[0] < 1:
        raise InvalidRequestError(
            f"points and normals must both have shape (m, 3), got {p.shape} and {n.shape}"
        )
    w = finite_vectors("wrench_ext", wrench_ext, (6,))
    if w.shape != (6,):
        raise InvalidRequestError(f"wrench_ext must have shape (6,), got {w.shape}")
    L = float(torque_scale)
    target = -np.concatenate([w[:3], w[3:] / L])  # scaled wrench the probes must apply
    m = p.shape[0]
    G = grasp_wrench_matrix(p, n, mu, sides, L)  # (6, m·S)
    # λ = λ_p + N y with λ_p = G⁺ target (row space) and N an orthonormal null-space basis:
    # the equality holds by construction and Σλ² = |λ_p|² + |y|², so the QP becomes a
    # least-distance problem in y with inequality constraints only. (The direct form with
    # Gλ = target as equality rows makes ADMM stall on ill-conditioned grasps.)
    lam_p, *_ = np.linalg.lstsq(G, target, rcond=None)
    if not np.max(np.abs(G @ lam_p - target)) <= FORCE_RESIDUAL_TOL * f_max:
        return None  # target outside the span of the contact wrenches (collinear contacts)
    null = scipy.linalg.null_space(G)  # (m·S, r)
    sums = np.kron(np.eye(m), np.ones((1, sides)))
    # Constraints C y >= d:  λ_p + N y >= 0  and  f_max - B(λ_p + N y) >= 0.
    C = np.vstack([null, -sums @ null])
    d = np.concatenate([-lam_p, sums @ lam_p - f_max])
    for solve in (_ldp_osqp, _ldp_nnls):
        y = solve(C, d)
        lam = _checked_lambda(y, lam_p, null, G, target, m, sides, f_max)
        if lam is not None:
            return np.einsum("kj,kji->ki", lam, friction_pyramid(n, mu, sides))
    return None


def _ldp_osqp(C: np.ndarray, d: np.ndarray) -> np.ndarray | None:
    """min |y|² s.t. C y >= d with OSQP (polished, tight tolerances); None if it fails."""
    if C.shape[1] == 0:
        return np.zeros(0)
    solver = osqp.OSQP()
    solver.setup(
        sp.eye(C.shape[1], format="csc") * 2.0,
        np.zeros(C.shape[1]),
        sp.csc_matrix(C),
        d,
        np.full(len(d), np.inf),
        verbose=False,
        polishing=True,
        eps_abs=1e-10,
        eps_rel=1e-10,
        adaptive_rho_interval=25,
        max_iter=20000,
    )
    res = solver.solve(raise_error=False)
    accepted = {
        int(osqp.SolverStatus.OSQP_SOLVED),
        int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE),
        int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED),
    }
    if res.info.status_val not in accepted or res.x is None:
        return None
    return np.asarray(res.x, dtype=float)


def _ldp_nnls(C: np.ndarray, d: np.ndarray) -> np.ndarray | None:
    """Exact least-distance programming (Lawson & Hanson 1974, ch. 23) via NNLS.

    min |y|² s.t. C y >= d: solve min |E u - f|, u >= 0 with E = [Cᵀ; dᵀ], f = e_last;
    with residual r = E u - f, y = -r[:-1] / r[-1], and r = 0 means infeasible. Used when
    OSQP's (ADMM) answer does not pass the check, which happens on ill-conditioned grasps.
    """
    if C.shape[1] == 0:
        return np.zeros(0) if np.all(d <= 0) else None
    E = np.vstack([C.T, d[None, :]])
    f = np.zeros(E.shape[0])
    f[-1] = 1.0
    try:
        u, _ = scipy.optimize.nnls(E, f, maxiter=50 * E.shape[1])
    except RuntimeError:
        return None
    r = E @ u - f
    if not abs(r[-1]) > 1e-12:
        return None
    return -r[:-1] / r[-1]


def _checked_lambda(y, lam_p, null, G, target, m, sides, f_max) -> np.ndarray | None:
    """Edge magnitudes (m, S) from y, clipped to the bounds and verified; None if not."""
    if y is None or not np.all(np.isfinite(y)):
        return None
    lam = np.maximum(lam_p + null @ y, 0.0).reshape(m, sides)
    # Pull any tiny bound excess back onto the bound (changes the wrench by <= the excess).
    total = lam.sum(axis=1)
    lam *= np.where(total > f_max, f_max / np.maximum(total, 1e-300), 1.0)[:, None]
    residual = np.max(np.abs(G @ lam.ravel() - target))
    return lam if residual <= FORCE_RESIDUAL_TOL * f_max else None


def pulloff_forces(
    points3: np.ndarray,
    normals3: np.ndarray,
    detach_point: np.ndarray,
    detach_normal: np.ndarray,
    mu: float,
    f_max: float,
    f_pulloff: float,
    sides: int,
    torque_scale: float,
) -> np.ndarray | None:
    """Force set-points of the grasping probes while a probe detaches (worst case).

    Parameters
    ----------
    points3, normals3 : ndarray, shape (m, 3)
        Remaining grasping contacts (object frame, µm / unit outward), usually m = 3.
    detach_point, detach_normal : ndarray, shape (3,)
        Contact of the detaching probe (object frame).
    mu, f_max, f_pulloff, sides, torque_scale
        As in :func:`pulloff_resisted`.

    Returns
    -------
    forces : ndarray, shape (m, 3) [µN] or None
        Forces ON THE OBJECT (object frame) balancing the pull-off ``+f_pulloff·n`` at the
        detaching contact; None if they do not exist.
    """
    if not (math.isfinite(f_pulloff) and f_pulloff >= 0):
        raise InvalidRequestError(f"f_pulloff must be finite and >= 0, got {f_pulloff!r}")
    w = pulloff_wrench(np.reshape(detach_point, 3), np.reshape(detach_normal, 3), f_pulloff)
    return solve_grasp_forces(points3, normals3, w, mu, f_max, sides, torque_scale)
