"""Grasp stability: force closure, its quality, and the worst-case pull-off test.

The wrench polytope of a contact triple and the tests on it. The tables of every triple of a
contact set are :mod:`probe_planner.core.stability_tables`; the force set-points (OSQP) are
:mod:`probe_planner.core.grasp_forces`.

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
"""

from __future__ import annotations

import math

import numpy as np

from probe_common.validators import checked_array
from probe_planner.core.errors import InvalidRequestError
from probe_planner.core.parallel import map_chunks

__all__ = [
    "FC_TOL",
    "PATTERNS",
    "PULLOFF_TOL",
    "TRIPLE_CHUNK",
    "check_parameters",
    "finite_vectors",
    "force_closure",
    "friction_pyramid",
    "grasp_wrench_matrix",
    "normalised_candidates",
    "pulloff_margin",
    "pulloff_resisted",
    "pulloff_wrench",
    "unit_normals",
    "wrench_halfspaces",
]


FC_TOL = 1e-9
"""Force closure iff quality > FC_TOL * f_max (scaled wrench units, µN)."""


PULLOFF_TOL = 1e-9
"""A pull-off is resisted iff -w_po is at least PULLOFF_TOL * f_max inside the polytope."""


# Candidates from dependent constraint patterns come out (numerically) zero. Only exact
# zeros must be dropped: any non-zero direction, however noisy, still gives a valid
# supporting half-space, so it can never make the quality too large or the membership
# test wrong; dropping a genuine facet could. Hence an absolute, tiny threshold.
_DEGENERATE = 1e-200


# Triples per chunk of the vectorised candidate evaluation (bounds memory to ~100 MB).
TRIPLE_CHUNK = 512


def check_parameters(mu: float, f_max: float, sides: int, torque_scale: float) -> None:
    if not (isinstance(mu, (int, float, np.floating)) and math.isfinite(mu) and mu > 0):
        raise InvalidRequestError(f"mu must be finite and > 0, got {mu!r}")
    if not (math.isfinite(f_max) and f_max > 0):
        raise InvalidRequestError(f"f_max must be finite and > 0, got {f_max!r}")
    if not (isinstance(sides, (int, np.integer)) and not isinstance(sides, bool) and sides >= 3):
        raise InvalidRequestError(f"sides must be an integer >= 3, got {sides!r}")
    if not (math.isfinite(torque_scale) and torque_scale > 0):
        raise InvalidRequestError(f"torque_scale must be finite and > 0, got {torque_scale!r}")


def finite_vectors(name: str, value, shape_tail: tuple[int, ...]) -> np.ndarray:
    return checked_array(
        value, (..., *shape_tail), name, error=InvalidRequestError, finite=True, copy=False
    )


def unit_normals(name: str, value, shape_tail: tuple[int, ...]) -> np.ndarray:
    arr = finite_vectors(name, value, shape_tail)
    norm = np.linalg.norm(arr, axis=-1)
    if arr.size and np.max(np.abs(norm - 1.0)) > 1e-6:
        raise InvalidRequestError(
            f"{name} must be unit vectors, got norms in [{norm.min():.6g}, {norm.max():.6g}]"
        )
    return arr / norm[..., None]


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
    check_parameters(mu, 1.0, sides, 1.0)
    n = unit_normals("normals_object", normals_object, (3,))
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
    check_parameters(mu, 1.0, sides, torque_scale)
    p = finite_vectors("points_object", points_object, (3,))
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
    p = finite_vectors("detach_points", detach_points, (3,))
    n = unit_normals("detach_normals", detach_normals, (3,))
    force = f_pulloff * n
    return np.concatenate([force, np.cross(p, force)], axis=-1)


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


def normalised_candidates(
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
    p = finite_vectors(name, points, (3, 3))
    n = unit_normals("normals", normals, (3, 3))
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
        _, hp, hn = normalised_candidates(p[alive], e[alive], n[alive], L, patterns=patterns)
        best[alive] = np.minimum(best[alive], f_max * np.minimum(hp.min(axis=1), hn.min(axis=1)))
        alive = alive[best[alive] > FC_TOL * f_max]
    return np.where(best > FC_TOL * f_max, best, 0.0)


def _quality(p, n, e, L, f_max):
    """Exact epsilon of each triple (chunks of ``TRIPLE_CHUNK`` triples on the build's workers:
    :mod:`probe_planner.core.parallel`; the same bits whatever their number)."""
    T = p.shape[0]
    bounds = [(s, min(s + TRIPLE_CHUNK, T)) for s in range(0, T, TRIPLE_CHUNK)]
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
    check_parameters(mu, f_max, sides, torque_scale)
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
    check_parameters(mu, f_max, sides, torque_scale)
    p, n, e = _prepare_triples(points, normals, mu, sides)
    L = float(torque_scale)
    twists, hp, hn = normalised_candidates(p, e, n, L, full=True)
    # Scaled-space normal of twist (v, ω) is (v, L ω) (it pairs with (f, τ/L)).
    A = np.concatenate([twists[..., :3], L * twists[..., 3:]], axis=-1)
    return np.concatenate([A, -A], axis=1), f_max * np.concatenate([hp, hn], axis=1)


def pulloff_margin(twists, h_pos, h_neg, x):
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
    check_parameters(mu, f_max, sides, torque_scale)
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
    chunk = max(1, TRIPLE_CHUNK // max(1, x.shape[1] // 8))
    for s in range(0, T, chunk):
        sl = slice(s, min(s + chunk, T))
        twists, hp, hn = normalised_candidates(p[sl], e[sl], n[sl], L, full=True)
        margin = pulloff_margin(twists, f_max * hp, f_max * hn, x[sl])
        out[sl] = margin < -PULLOFF_TOL * f_max
    return out
