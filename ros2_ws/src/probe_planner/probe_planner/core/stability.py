"""Grasp stability: force closure, its quality, and the worst-case pull-off test.

Everything here lives in the OBJECT frame. Weight is neglected, so stability does not
depend on the object's orientation and is computed once per contact set.

Model (see ``docs/stability.md``)
---------------------------------
* A probe at contact point ``p`` (outward unit normal ``n``) pushes on the object with a
  force inside the Coulomb cone of half-angle ``atan(mu)`` around ``-n``. The cone is
  replaced by the ``S``-sided pyramid INSCRIBED in it (edges ``e_j`` on the cone surface,
  conservative): ``f = sum_j lambda_j e_j``, ``lambda >= 0``.
* Force bound: ``sum_j lambda_j <= f_max`` per probe, hence ``|f| <= f_max`` (conservative).
  The forces one probe can apply form the pyramid ``Q = f_max conv{0, e_1..e_S}``.
* Wrench of force ``f`` at ``p`` about the object origin O, in the *scaled* wrench space
  used for every distance: ``w = (f, p x f / L)`` with ``L = torque_scale`` [µm] (the
  caller passes a characteristic object length, e.g. its radius), so both parts are in µN.
* A triple of contacts can resist exactly the wrenches of the polytope
  ``P = W_1 Q_1 + W_2 Q_2 + W_3 Q_3`` (Minkowski sum). Force closure: the origin is
  interior to ``P``. Quality ``epsilon``: radius of the largest origin-centred ball in
  ``P`` (Ferrari–Canny with per-probe bounds), 0 when not force closure.

Algorithm
---------
``P`` has support function ``h(u) = f_max sum_k max(0, max_j z_k . e_kj)`` where, writing a
direction as a twist ``u = (v, omega)`` (paired with the unscaled wrench ``(f, tau)`` as
``v.f + omega.tau``), ``z_k = v + omega x p_k`` is the velocity of contact point ``k``.
``epsilon = min_u h(u) / |u|_L`` with ``|u|_L^2 = |v|^2 + L^2 |omega|^2``, attained at a
facet normal. Every facet of ``P`` is ``F_1 + F_2 + F_3`` with faces ``F_k`` of ``Q_k``, and
(by a matroid exchange argument, docs/stability.md) it contains sub-faces whose direction
spaces are a direct sum of dimension 5 with dimensions (3, 1, 1), (2, 2, 1) or (3, 2, 0)
in some order; each such pattern fixes ``u`` up to sign in closed form (the (3, 2, 0) ones
are the rotations about the line through two contacts). So the candidate directions below
include every facet normal. Any candidate, facet or not, gives a valid supporting
half-space ``u.w <= h(u)`` of ``P``, so the minimum over candidates is exactly
``epsilon`` and the candidate half-spaces are an exact (redundant) H-representation of
``P`` — which answers pull-off membership in one matrix product. No qhull, no LP.

Tolerances (conservative: the boundary counts as "not stable")
--------------------------------------------------------------
* Force closure iff ``epsilon > FC_TOL * f_max`` (``FC_TOL = 1e-9``).
* Pull-off resisted iff ``-w_po`` lies at least ``PULLOFF_TOL * f_max`` inside ``P``
  (``PULLOFF_TOL = 1e-9``), measured as Euclidean distance in the scaled wrench space.
* ``solve_grasp_forces`` accepts a solution (OSQP, or the exact NNLS fallback when OSQP's
  fails) only if, after clipping to the bounds, the equilibrium residual (∞-norm, scaled
  wrench) is at most ``FORCE_RESIDUAL_TOL * f_max`` (1e-6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.linalg
import scipy.optimize
import scipy.sparse as sp

from probe_planner.core.errors import InvalidRequestError
from probe_planner.core.parallel import map_chunks

__all__ = [
    "FC_TOL",
    "FORCE_RESIDUAL_TOL",
    "PULLOFF_TOL",
    "StabilityTable",
    "force_closure",
    "friction_pyramid",
    "grasp_wrench_matrix",
    "pulloff_forces",
    "pulloff_resisted",
    "pulloff_table",
    "pulloff_wrench",
    "solve_grasp_forces",
    "stability_table",
    "triple_index",
    "wrench_halfspaces",
]

FC_TOL = 1e-9
"""Force closure iff quality > FC_TOL * f_max (scaled wrench units, µN)."""

PULLOFF_TOL = 1e-9
"""A pull-off is resisted iff -w_po is at least PULLOFF_TOL * f_max inside the polytope."""

FORCE_RESIDUAL_TOL = 1e-6
"""Largest accepted equilibrium residual of a force solution, relative to f_max."""

# Candidates from dependent constraint patterns come out (numerically) zero. Only exact
# zeros must be dropped: any non-zero direction, however noisy, still gives a valid
# supporting half-space, so it can never make the quality too large or the membership
# test wrong; dropping a genuine facet could. Hence an absolute, tiny threshold.
_DEGENERATE = 1e-200

# Triples per chunk of the vectorised candidate evaluation (bounds memory to ~100 MB).
_CHUNK = 512


# --------------------------------------------------------------------------------------
# Validation


def _check_scalars(mu: float, f_max: float, sides: int, torque_scale: float) -> None:
    if not (isinstance(mu, (int, float, np.floating)) and math.isfinite(mu) and mu > 0):
        raise InvalidRequestError(f"mu must be finite and > 0, got {mu!r}")
    if not (math.isfinite(f_max) and f_max > 0):
        raise InvalidRequestError(f"f_max must be finite and > 0, got {f_max!r}")
    if not (isinstance(sides, (int, np.integer)) and not isinstance(sides, bool) and sides >= 3):
        raise InvalidRequestError(f"sides must be an integer >= 3, got {sides!r}")
    if not (math.isfinite(torque_scale) and torque_scale > 0):
        raise InvalidRequestError(f"torque_scale must be finite and > 0, got {torque_scale!r}")


def _as_vectors(name: str, value, shape_tail: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape[arr.ndim - len(shape_tail) :] != shape_tail or arr.ndim < len(shape_tail):
        raise InvalidRequestError(
            f"{name} must have shape (..., {', '.join(map(str, shape_tail))}), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidRequestError(f"{name} contains non-finite values")
    return arr


def _as_normals(name: str, value, shape_tail: tuple[int, ...]) -> np.ndarray:
    arr = _as_vectors(name, value, shape_tail)
    norm = np.linalg.norm(arr, axis=-1)
    if arr.size and np.max(np.abs(norm - 1.0)) > 1e-6:
        raise InvalidRequestError(
            f"{name} must be unit vectors, got norms in [{norm.min():.6g}, {norm.max():.6g}]"
        )
    return arr / norm[..., None]


# --------------------------------------------------------------------------------------
# Friction pyramid and grasp matrix


def friction_pyramid(normals_object: np.ndarray, mu: float, sides: int) -> np.ndarray:
    """Unit edge directions of the friction pyramid inscribed in each contact's cone.

    The cone has half-angle ``atan(mu)`` around ``-n`` (a probe pushes on the object).
    Edge ``j`` is ``(-n + mu (cos θ_j t1 + sin θ_j t2)) / sqrt(1 + mu²)`` with
    ``θ_j = 2πj / sides`` and a deterministic tangent basis ``(t1, t2, n)`` (``t1`` ⟂ the
    coordinate axis least aligned with ``n``), so the edges lie on the cone (inscribed,
    conservative) and run counter-clockwise about ``n``.

    Parameters
    ----------
    normals_object : ndarray, shape (..., 3)
        Unit outward surface normals, object frame.
    mu : float
        Coulomb friction coefficient (> 0).
    sides : int
        Number of pyramid edges S (>= 3).

    Returns
    -------
    edges_object : ndarray, shape (..., S, 3)
        Unit edge directions of the force the probe applies on the object, object frame.
    """
    _check_scalars(mu, 1.0, sides, 1.0)
    n = _as_normals("normals_object", normals_object, (3,))
    axis = np.argmin(np.abs(n), axis=-1)
    helper = np.eye(3)[axis]
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    theta = 2.0 * np.pi * np.arange(sides) / sides
    tangential = (
        np.cos(theta)[:, None] * t1[..., None, :] + np.sin(theta)[:, None] * t2[..., None, :]
    )
    return (-n[..., None, :] + mu * tangential) / math.sqrt(1.0 + mu * mu)


def grasp_wrench_matrix(
    points_object: np.ndarray,
    normals_object: np.ndarray,
    mu: float,
    sides: int,
    torque_scale: float,
) -> np.ndarray:
    """Scaled unit-edge wrenches ``(e, p × e / L)`` of m contacts as a grasp matrix.

    Parameters
    ----------
    points_object : ndarray, shape (..., m, 3) [µm]
    normals_object : ndarray, shape (..., m, 3)
        Unit outward normals, object frame.
    mu, sides, torque_scale
        Friction coefficient, pyramid sides S, torque scale L [µm].

    Returns
    -------
    G : ndarray, shape (..., 6, m·S)
        Column ``k·S + j`` is the scaled wrench of unit force along edge j of contact k, so
        ``G @ lambda`` is the scaled wrench ``(f, τ/L)`` [µN] of the edge magnitudes.
    """
    _check_scalars(mu, 1.0, sides, torque_scale)
    p = _as_vectors("points_object", points_object, (3,))
    e = friction_pyramid(normals_object, mu, sides)
    if e.shape[:-2] != p.shape[:-1]:
        raise InvalidRequestError(
            f"points_object {p.shape} and normals_object {e.shape[:-1]} do not match"
        )
    tau = np.cross(p[..., None, :], e) / torque_scale
    w = np.concatenate([e, tau], axis=-1)  # (..., m, S, 6)
    w = w.reshape((*w.shape[:-3], -1, 6))
    return np.swapaxes(w, -1, -2)


def pulloff_wrench(
    detach_points: np.ndarray, detach_normals: np.ndarray, f_pulloff: float
) -> np.ndarray:
    """Unscaled wrench ``(f, τ)`` on the object of a detaching probe's worst-case pull-off.

    The detaching probe pulls with ``f_pulloff`` along the OUTWARD normal (paper §4.1).

    Parameters
    ----------
    detach_points : ndarray, shape (..., 3) [µm], object frame
    detach_normals : ndarray, shape (..., 3), unit outward, object frame
    f_pulloff : float [µN]

    Returns
    -------
    wrench : ndarray, shape (..., 6)
        Force [µN] and torque about O [µN·µm], object frame.
    """
    p = _as_vectors("detach_points", detach_points, (3,))
    n = _as_normals("detach_normals", detach_normals, (3,))
    force = f_pulloff * n
    return np.concatenate([force, np.cross(p, force)], axis=-1)


# --------------------------------------------------------------------------------------
# Candidate facet directions of the wrench polytope of contact triples


def _face_data(edges: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edge directions (2S) and 2-face normals (S + 1) of each pyramid Q_k.

    edges: (..., S, 3); normals: (..., 3). Faces of conv{0, e_1..e_S}: apex edges
    [0, e_j], base edges [e_j, e_j+1]; triangles [0, e_j, e_j+1] and the base polygon
    (normal n, the base lies in a plane ⟂ n because all edges have the same n-component).
    """
    rolled = np.roll(edges, -1, axis=-2)
    edge_dirs = np.concatenate([edges, rolled - edges], axis=-2)
    tri = np.cross(edges, rolled)
    face_normals = np.concatenate([tri, normals[..., None, :]], axis=-2)
    return edge_dirs, face_normals


#: The constraint patterns of the candidates (module docstring), in the order they are
#: stacked: the three line rotations, the (3, 1, 1) and the (2, 2, 1) families.
PATTERNS = ("320", "311", "221")


def _candidates(
    p: np.ndarray,
    e: np.ndarray,
    n: np.ndarray,
    full: bool = True,
    patterns: tuple[str, ...] | None = None,
) -> np.ndarray:
    """Candidate facet-normal twists ``(v, ω)`` of the wrench polytopes of T triples.

    Parameters
    ----------
    p : (T, 3, 3) contact points [µm]; e : (T, 3, S, 3) unit pyramid edges; n : (T, 3, 3)
    full : bool
        False: only the cheap (3, 2, 0) and (3, 1, 1) patterns (a pre-filter: their minimum
        is an upper bound of epsilon); True: also the (2, 2, 1) patterns (exact).
    patterns : tuple of str, optional
        The patterns to stack, a subset of :data:`PATTERNS` (overrides ``full``); each
        candidate is computed the same whatever else is stacked with it.

    Returns
    -------
    twists : (T, K, 6) unnormalised, one sign per candidate (callers use both signs).
    """
    if patterns is None:
        patterns = PATTERNS if full else PATTERNS[:2]
    T = p.shape[0]
    edge_dirs, face_normals = _face_data(e, n)  # (T,3,2S,3), (T,3,S+1,3)
    parts = []
    pairs = ((0, 1, 2), (1, 2, 0), (2, 0, 1))
    for a, b, _ in pairs if "320" in patterns else ():
        # (3, 2, 0): rotation about the line through contacts a and b.
        r = p[:, b] - p[:, a]
        parts.append(np.concatenate([np.cross(p[:, a], r), r], axis=-1)[:, None, :])
    for k1, k2, k3 in pairs if "311" in patterns else ():
        # (3, 1, 1): Q_k1 whole (z_k1 = 0, so v = p_k1 × ω) and one edge of each other
        # pyramid (z_k·d = ω·(r_k × d) = 0).
        r2 = p[:, k2] - p[:, k1]
        r3 = p[:, k3] - p[:, k1]
        m2 = np.cross(r2[:, None, :], edge_dirs[:, k2])  # (T, 2S, 3)
        m3 = np.cross(r3[:, None, :], edge_dirs[:, k3])
        omega = np.cross(m2[:, :, None, :], m3[:, None, :, :]).reshape(T, -1, 3)
        v = np.cross(p[:, k1, None, :], omega)
        parts.append(np.concatenate([v, omega], axis=-1))
    if "221" in patterns:
        for a, b, c in pairs:
            # (2, 2, 1): z_a ∥ nf_a, z_b ∥ nf_b (a 2-D family spanned by the line rotation
            # b1 and a particular twist b2), then z_c ⟂ one edge of Q_c.
            r = p[:, b] - p[:, a]  # (T, 3)
            r2 = np.einsum("ti,ti->t", r, r)[:, None, None, None]
            b1 = np.concatenate([np.cross(p[:, a], r), r], axis=-1)[:, None, None, :]
            na = face_normals[:, a][:, :, None, :]  # (T, S+1, 1, 3)
            nb = face_normals[:, b][:, None, :, :]  # (T, 1, S+1, 3)
            rr = r[:, None, None, :]
            alpha = np.sum(nb * rr, axis=-1, keepdims=True)
            beta = np.sum(na * rr, axis=-1, keepdims=True)
            cvec = beta * nb - alpha * na  # ⟂ r by construction
            omega2 = np.cross(rr, cvec) / r2
            v2 = alpha * na - np.cross(omega2, p[:, a][:, None, None, :])
            b2 = np.concatenate([v2, omega2], axis=-1)  # (T, S+1, S+1, 6)
            d = edge_dirs[:, c]  # (T, 2S, 3)
            row = np.concatenate([d, np.cross(p[:, c][:, None, :], d)], axis=-1)  # (T,2S,6)
            s1 = np.einsum("tj,tej->te", b1[:, 0, 0], row)[:, None, None, :, None]
            s2 = np.einsum("tfgj,tej->tfge", b2, row)[..., None]
            u = s1 * b2[:, :, :, None, :] - s2 * b1[:, :, :, None, :]
            parts.append(u.reshape(T, -1, 6))
    return np.concatenate(parts, axis=1)


def _edge_wrenches(p: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Unscaled wrenches ``(e, p × e)`` of the pyramid edges: (T, 3, S, 3) -> (T, 3S, 6)."""
    g = np.concatenate([e, np.cross(p[:, :, None, :], e)], axis=-1)
    return g.reshape(p.shape[0], -1, 6)


def _normalised_candidates(
    p: np.ndarray,
    e: np.ndarray,
    n: np.ndarray,
    L: float,
    full: bool = True,
    patterns: tuple[str, ...] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit candidates (scaled norm) and the support values of both signs, f_max = 1
    (``full``, ``patterns``: as in :func:`_candidates`).

    Returns
    -------
    twists : (T, K, 6) ``(v, ω)`` with ``|v|² + L²|ω|² = 1`` (zero rows for dropped
        degenerate candidates); the candidate directions are ``+twists`` and ``-twists``.
    h_pos, h_neg : (T, K) ``h(±u)/f_max`` (``+inf`` for dropped candidates).
    """
    u = _candidates(p, e, n, full, patterns)
    norm = np.sqrt(np.sum(u[..., :3] ** 2, axis=-1) + L * L * np.sum(u[..., 3:] ** 2, axis=-1))
    ok = norm > _DEGENERATE
    u = np.where(ok[..., None], u / np.where(ok, norm, 1.0)[..., None], 0.0)
    # u·g_kj = z_k·e_kj with z_k = v + ω × p_k; laid out (T, 3, S, K) so that the small
    # reductions run over a non-contiguous axis (numpy vectorises them over K).
    vals = (_edge_wrenches(p, e) @ np.swapaxes(u, 1, 2)).reshape(p.shape[0], 3, -1, u.shape[1])
    h_pos = np.maximum(vals.max(axis=2), 0.0).sum(axis=1)
    h_neg = np.maximum(-vals.min(axis=2), 0.0).sum(axis=1)
    h_pos[~ok] = np.inf
    h_neg[~ok] = np.inf
    return u, h_pos, h_neg


def _prepare_triples(points, normals, mu, sides, name="points"):
    p = _as_vectors(name, points, (3, 3))
    n = _as_normals("normals", normals, (3, 3))
    if p.shape != n.shape:
        raise InvalidRequestError(f"{name} {p.shape} and normals {n.shape} must match")
    p = p.reshape(-1, 3, 3)
    n = n.reshape(-1, 3, 3)
    return p, n, friction_pyramid(n, mu, sides)


#: The stages of the quality computation: the three line rotations alone rule out most
#: triples that are not force closure (87 % of the bracket's 117 480 at n_c = 90), the
#: (3, 1, 1) candidates most of the rest, and only the triples still alive pay for the
#: (2, 2, 1) ones, the most numerous.
_STAGES = (("320",), ("311",), ("221",))


def _quality_chunk(p, n, e, L, f_max):
    """Exact epsilon of each triple of one chunk, the candidates taken stage by stage.

    Every candidate gives an upper bound of epsilon, and the minimum over all of them is
    epsilon: a triple whose bound falls to FC_TOL·f_max at some stage is not force closure
    whatever the later stages give, so it leaves; the others keep the minimum over all
    stages, which is the minimum over the whole candidate set.
    """
    best = np.full(p.shape[0], np.inf)
    alive = np.arange(p.shape[0])
    for patterns in _STAGES:
        if not alive.size:
            break
        _, hp, hn = _normalised_candidates(p[alive], e[alive], n[alive], L, patterns=patterns)
        best[alive] = np.minimum(best[alive], f_max * np.minimum(hp.min(axis=1), hn.min(axis=1)))
        alive = alive[best[alive] > FC_TOL * f_max]
    return np.where(best > FC_TOL * f_max, best, 0.0)


def _quality(p, n, e, L, f_max):
    """Exact epsilon of each triple (chunks of ``_CHUNK`` triples on the build's workers:
    :mod:`probe_planner.core.parallel`; the same bits whatever their number)."""
    T = p.shape[0]
    bounds = [(s, min(s + _CHUNK, T)) for s in range(0, T, _CHUNK)]
    parts = map_chunks(
        lambda b: _quality_chunk(*(x[b[0] : b[1]] for x in (p, n, e)), L, f_max), bounds
    )
    return np.concatenate(parts) if parts else np.zeros(0)


def force_closure(
    points: np.ndarray,
    normals: np.ndarray,
    mu: float,
    f_max: float,
    sides: int,
    torque_scale: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Force closure and quality ε of many three-contact grasps.

    Parameters
    ----------
    points : ndarray, shape (T, 3, 3) [µm]
        Contact points of each triple, object frame.
    normals : ndarray, shape (T, 3, 3)
        Unit outward normals, object frame.
    mu : float
        Friction coefficient (> 0).
    f_max : float
        Per-probe force bound [µN] (on the sum of pyramid-edge magnitudes).
    sides : int
        Pyramid sides S (>= 3).
    torque_scale : float
        Characteristic length L [µm] dividing torques (use the object radius).

    Returns
    -------
    is_fc : ndarray of bool, shape (T,)
        The three contacts can resist any small wrench (ε > FC_TOL·f_max).
    quality : ndarray, shape (T,) [µN]
        Radius of the largest origin-centred ball of scaled wrenches ``(f, τ/L)`` the
        bounded contact forces can resist; 0 when not force closure.
    """
    _check_scalars(mu, f_max, sides, torque_scale)
    p, n, e = _prepare_triples(points, normals, mu, sides)
    quality = _quality(p, n, e, float(torque_scale), float(f_max))
    return quality > 0.0, quality


def wrench_halfspaces(
    points: np.ndarray,
    normals: np.ndarray,
    mu: float,
    f_max: float,
    sides: int,
    torque_scale: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact (redundant) H-representation of the resistible-wrench polytope of triples.

    ``{ŵ : A ŵ <= b}`` equals the set of scaled wrenches ``ŵ = (f, τ/L)`` that the three
    bounded contacts can apply; the rows of ``A`` are unit vectors, so ``min(b)`` is the
    quality ε when the origin is interior. Rows include every facet (and redundant
    supporting half-spaces).

    Parameters
    ----------
    points, normals : ndarray, shape (T, 3, 3)
        As in :func:`force_closure`.
    mu, f_max, sides, torque_scale
        As in :func:`force_closure`.

    Returns
    -------
    A : ndarray, shape (T, K, 6)
        Unit outward normals in scaled wrench space (zero rows for dropped candidates).
    b : ndarray, shape (T, K) [µN]
        Offsets (``+inf`` on dropped rows).
    """
    _check_scalars(mu, f_max, sides, torque_scale)
    p, n, e = _prepare_triples(points, normals, mu, sides)
    L = float(torque_scale)
    twists, hp, hn = _normalised_candidates(p, e, n, L, full=True)
    # Scaled-space normal of twist (v, ω) is (v, L ω) (it pairs with (f, τ/L)).
    A = np.concatenate([twists[..., :3], L * twists[..., 3:]], axis=-1)
    return np.concatenate([A, -A], axis=1), f_max * np.concatenate([hp, hn], axis=1)


def _pulloff_margin(twists, h_pos, h_neg, x):
    """Largest ``u·x − h(u)`` over the signed candidates: (T,K,6), (T,K), (T,D,6) -> (T,D).

    Negative: ``x`` is inside the polytope by at least that distance (scaled wrench space);
    positive: outside.
    """
    prod = twists @ np.swapaxes(x, 1, 2)  # (T, K, D)
    return np.maximum(
        np.max(prod - h_pos[:, :, None], axis=1), np.max(-prod - h_neg[:, :, None], axis=1)
    )


def pulloff_resisted(
    points: np.ndarray,
    normals: np.ndarray,
    detach_points: np.ndarray,
    detach_normals: np.ndarray,
    mu: float,
    f_max: float,
    f_pulloff: float,
    sides: int,
    torque_scale: float,
) -> np.ndarray:
    """Worst-case pull-off test (paper §4.1) of triples against detaching contacts.

    The detaching probe pulls on the object with ``f_pulloff`` along the outward normal at
    its contact (force ``+f_pulloff·n_c`` at ``p_c``); the three grasping probes get plain
    pyramids (no adhesion help) and must balance it: exists ``λ >= 0``, per-probe
    ``Σλ <= f_max``, ``Gλ + w_po = 0``. Answered exactly by membership of ``-w_po`` in the
    triple's wrench polytope; "resisted" needs a margin of ``PULLOFF_TOL·f_max``
    (conservative on the boundary). Triples with collinear contacts resist nothing (their
    polytope is flat, the margin is 0).

    Parameters
    ----------
    points, normals : ndarray, shape (T, 3, 3)
        Grasping contacts (object frame, µm / unit outward).
    detach_points, detach_normals : ndarray, shape (T, D, 3) or (D, 3)
        Detaching contacts (object frame), per triple or shared by all triples.
    mu, f_max, f_pulloff, sides, torque_scale
        Friction, force bound [µN], pull-off force [µN], pyramid sides, torque scale [µm].

    Returns
    -------
    resisted : ndarray of bool, shape (T, D)
    """
    _check_scalars(mu, f_max, sides, torque_scale)
    if not (math.isfinite(f_pulloff) and f_pulloff >= 0):
        raise InvalidRequestError(f"f_pulloff must be finite and >= 0, got {f_pulloff!r}")
    p, n, e = _prepare_triples(points, normals, mu, sides)
    T = p.shape[0]
    x = -pulloff_wrench(detach_points, detach_normals, f_pulloff)
    if x.ndim == 2:
        x = np.broadcast_to(x, (T, *x.shape))
    if x.ndim != 3 or x.shape[0] != T:
        raise InvalidRequestError(
            f"detach_points must have shape ({T}, D, 3) or (D, 3), got {np.shape(detach_points)}"
        )
    L = float(torque_scale)
    out = np.zeros(x.shape[:2], dtype=bool)
    chunk = max(1, _CHUNK // max(1, x.shape[1] // 8))
    for s in range(0, T, chunk):
        sl = slice(s, min(s + chunk, T))
        twists, hp, hn = _normalised_candidates(p[sl], e[sl], n[sl], L, full=True)
        margin = _pulloff_margin(twists, f_max * hp, f_max * hn, x[sl])
        out[sl] = margin < -PULLOFF_TOL * f_max
    return out


# --------------------------------------------------------------------------------------
# Tables over all C(n, 3) triples


def _binom2(x):
    return x * (x - 1) // 2


def _binom3(x):
    return x * (x - 1) * (x - 2) // 6


def triple_index(i, j, k) -> np.ndarray:
    """Row of the contact triple {i, j, k} in a :class:`StabilityTable` (vectorised).

    Rows follow the combinatorial number system (colexicographic order): the sorted
    triple ``a < b < c`` is row ``C(c, 3) + C(b, 2) + a``, independent of n.

    Parameters
    ----------
    i, j, k : int or array_like of int (broadcastable)
        Distinct 0-based contact indices, in any order.

    Returns
    -------
    row : ndarray of int64 (broadcast shape)
    """
    stacked = np.stack(np.broadcast_arrays(*(np.asarray(x) for x in (i, j, k))), axis=-1)
    if not np.issubdtype(stacked.dtype, np.integer):
        if not np.all(np.mod(stacked, 1) == 0):
            raise InvalidRequestError(f"contact indices must be integers, got {stacked!r}")
    s = np.sort(stacked.astype(np.int64), axis=-1)
    if np.any(s[..., 0] < 0):
        raise InvalidRequestError(f"contact indices must be >= 0, got minimum {s.min()}")
    if np.any((s[..., 0] == s[..., 1]) | (s[..., 1] == s[..., 2])):
        raise InvalidRequestError("the three contact indices of a triple must be distinct")
    return _binom3(s[..., 2]) + _binom2(s[..., 1]) + s[..., 0]


def _all_triples(n: int) -> np.ndarray:
    """All sorted triples of range(n) in colexicographic order, shape (C(n,3), 3)."""
    c = np.arange(n)
    a, b, cc = np.meshgrid(c, c, c, indexing="ij")
    keep = (a < b) & (b < cc)
    t = np.stack([a[keep], b[keep], cc[keep]], axis=-1)
    return t[np.argsort(triple_index(t[:, 0], t[:, 1], t[:, 2]))]


# eq=False: field-wise == on ndarrays is ambiguous; identity equality is what callers need.
@dataclass(frozen=True, eq=False)
class StabilityTable:
    """Force closure and quality of every contact triple of one contact set.

    Attributes
    ----------
    triples : ndarray of int64, shape (T, 3)
        All C(n, 3) sorted triples (0-based contact indices); row ``t`` is
        ``triple_index(*triples[t])`` (colexicographic order).
    is_fc : ndarray of bool, shape (T,)
    quality : ndarray, shape (T,) [µN]
        ε of :func:`force_closure`, 0 where not force closure.
    n_contacts : int
    mu, f_max, sides, torque_scale
        The parameters the table was computed with (checked by :func:`pulloff_table`).
    """

    triples: np.ndarray
    is_fc: np.ndarray
    quality: np.ndarray
    n_contacts: int
    mu: float
    f_max: float
    sides: int
    torque_scale: float

    def index(self, i, j, k) -> np.ndarray:
        """Row of triple {i, j, k} (vectorised), checked against ``n_contacts``."""
        stacked = np.stack(np.broadcast_arrays(*(np.asarray(x) for x in (i, j, k))))
        if stacked.size and stacked.max() >= self.n_contacts:
            raise InvalidRequestError(
                f"contact index {stacked.max()} out of range 0..{self.n_contacts - 1}"
            )
        return triple_index(i, j, k)


def _check_contact_set(points, normals):
    p = _as_vectors("points", points, (3,))
    n = _as_normals("normals", normals, (3,))
    if p.ndim != 2 or p.shape != n.shape:
        raise InvalidRequestError(
            f"points and normals must both have shape (n, 3), got {p.shape} and {n.shape}"
        )
    if p.shape[0] < 3:
        raise InvalidRequestError(f"need at least 3 contacts, got {p.shape[0]}")
    return p, n


def stability_table(
    points: np.ndarray,
    normals: np.ndarray,
    mu: float,
    f_max: float,
    sides: int,
    torque_scale: float,
) -> StabilityTable:
    """Force closure and quality of all C(n, 3) triples of a contact set.

    Parameters
    ----------
    points : ndarray, shape (n, 3) [µm]
        Contact points, object frame.
    normals : ndarray, shape (n, 3)
        Unit outward normals, object frame.
    mu, f_max, sides, torque_scale
        As in :func:`force_closure`.

    Returns
    -------
    StabilityTable
    """
    _check_scalars(mu, f_max, sides, torque_scale)
    p, n = _check_contact_set(points, normals)
    triples = _all_triples(p.shape[0])
    is_fc, quality = force_closure(p[triples], n[triples], mu, f_max, sides, torque_scale)
    for arr in (triples, is_fc, quality):
        arr.setflags(write=False)
    return StabilityTable(
        triples=triples,
        is_fc=is_fc,
        quality=quality,
        n_contacts=int(p.shape[0]),
        mu=float(mu),
        f_max=float(f_max),
        sides=int(sides),
        torque_scale=float(torque_scale),
    )


def pulloff_table(
    table: StabilityTable,
    points: np.ndarray,
    normals: np.ndarray,
    mu: float,
    f_max: float,
    f_pulloff: float,
    sides: int,
    torque_scale: float,
    *,
    chunk: int = 64,
) -> np.ndarray:
    """Worst-case pull-off resistance of every force-closure triple against every contact.

    Parameters
    ----------
    table : StabilityTable
        From :func:`stability_table` on the same contacts and parameters.
    points, normals : ndarray, shape (n, 3)
        The contact set (object frame).
    mu, f_max, f_pulloff, sides, torque_scale
        As in :func:`pulloff_resisted`; must equal the table's.
    chunk : int
        Triples evaluated at once (memory ~ chunk · 1600 · n · 8 bytes).

    Returns
    -------
    resisted : ndarray of bool, shape (T, n)
        ``resisted[t, c]``: triple ``t`` is force closure, ``c`` is not one of its
        contacts, and the triple resists the pull-off of a probe detaching from ``c``.
    """
    _check_scalars(mu, f_max, sides, torque_scale)
    if not (math.isfinite(f_pulloff) and f_pulloff >= 0):
        raise InvalidRequestError(f"f_pulloff must be finite and >= 0, got {f_pulloff!r}")
    p, n = _check_contact_set(points, normals)
    given = (float(mu), float(f_max), int(sides), float(torque_scale), int(p.shape[0]))
    stored = (table.mu, table.f_max, table.sides, table.torque_scale, table.n_contacts)
    if given != stored:
        raise InvalidRequestError(
            f"pulloff_table parameters (mu, f_max, sides, torque_scale, n) = {given} do not "
            f"match the stability table's {stored}"
        )
    T, nc = len(table.triples), p.shape[0]
    out = np.zeros((T, nc), dtype=bool)
    x_all = -pulloff_wrench(p, n, f_pulloff)  # (n, 6), unscaled
    rows = np.flatnonzero(table.is_fc)
    L = float(torque_scale)
    e_all = friction_pyramid(n, mu, sides)

    def rows_chunk(start: int) -> None:
        # Each chunk writes its own rows of ``out``: the chunks run on the build's threads.
        r = rows[start : start + chunk]
        tri = table.triples[r]
        twists, hp, hn = _normalised_candidates(p[tri], e_all[tri], n[tri], L, full=True)
        x = np.broadcast_to(x_all, (len(r), nc, 6))
        margin = _pulloff_margin(twists, f_max * hp, f_max * hn, x)
        out[r] = margin < -PULLOFF_TOL * f_max

    map_chunks(rows_chunk, range(0, rows.size, chunk))
    out[np.arange(T)[:, None], table.triples] = False
    return out


# --------------------------------------------------------------------------------------
# Force set-points (OSQP)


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
    _check_scalars(mu, f_max, sides, torque_scale)
    p, n = _as_vectors("points", points, (3,)), _as_normals("normals", normals, (3,))
    if p.ndim != 2 or p.shape != n.shape or p.shape[0] < 1:
        raise InvalidRequestError(
            f"points and normals must both have shape (m, 3), got {p.shape} and {n.shape}"
        )
    w = _as_vectors("wrench_ext", wrench_ext, (6,))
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
