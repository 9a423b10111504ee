"""Force closure, quality and pull-off tests against independent oracles.

Oracles: scipy.optimize.linprog (HiGHS) LPs on the same linearised model, batched as
block-diagonal LPs (the blocks are independent and the objective is separable, so the
optimum of the sum is the optimum of every block), and scipy.spatial.ConvexHull (qhull)
of the Minkowski-sum vertices for the quality.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from probe_planner.core import grasp_forces, stability_tables
from probe_planner.core import stability as st
from probe_planner.core.errors import InvalidRequestError

MU, F_MAX, SIDES, L = 0.5, 1.0, 4, 50.0
LP_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


# --------------------------------------------------------------------------------------
# Random contact triples


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _ellipsoid_triples(rng, t):
    """Points on random ellipsoids (semi-axes 20–80 µm) with outward normals."""
    axes = rng.uniform(20.0, 80.0, size=(t, 1, 3))
    p = _unit(rng.normal(size=(t, 3, 3))) * axes
    return p, _unit(p / axes**2)


def _box_triples(rng, t):
    """Points on the faces of random boxes (half-sizes 15–50 µm), face normals."""
    half = rng.uniform(15.0, 50.0, size=(t, 1, 3))
    axis = rng.integers(0, 3, size=(t, 3))
    sign = rng.choice([-1.0, 1.0], size=(t, 3))
    p = rng.uniform(-0.9, 0.9, size=(t, 3, 3)) * half
    n = np.zeros((t, 3, 3))
    ti, ci = np.meshgrid(np.arange(t), np.arange(3), indexing="ij")
    n[ti, ci, axis] = sign
    p[ti, ci, axis] = sign * half[ti, 0, axis]
    return p, n


def _free_triples(rng, t):
    """Points in a ball, normals roughly outward with random tilt (often not closure)."""
    p = rng.normal(scale=30.0, size=(t, 3, 3))
    return p, _unit(_unit(p) + 0.6 * rng.normal(size=(t, 3, 3)))


def _mixed_triples(rng, t):
    parts = [_ellipsoid_triples(rng, t // 3), _box_triples(rng, t // 3)]
    parts.append(_free_triples(rng, t - 2 * (t // 3)))
    return np.concatenate([a for a, _ in parts]), np.concatenate([b for _, b in parts])


def _ellipsoid_contacts(rng, n, axes=(60.0, 40.0, 30.0)):
    axes = np.asarray(axes)
    p = _unit(rng.normal(size=(n, 3))) * axes
    return p, _unit(p / axes**2)


# --------------------------------------------------------------------------------------
# LP oracles (independent of the module's polytope machinery: only the grasp matrix)


def _solve_blocks(c, a_ub, b_ub, a_eq, b_eq, bounds):
    res = linprog(
        c, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs",
        options=LP_OPTIONS,
    )  # fmt: skip
    assert res.status == 0, res.message
    return res.x


def _depth_lp(G, target, f_max=F_MAX, batch=150):
    """max δ s.t. Gλ = target, λ >= δ, Σ_j λ_kj <= f_max − δ  (per block).

    δ* > 0 ⇔ target is interior to G(box) when G has rank 6 (a surjective linear map sends
    the interior of the λ-polytope onto the interior of its image).
    G: (B, 6, 3S) scaled grasp matrices; target: (B, 6) scaled wrenches.
    """
    out = []
    m = G.shape[2]
    sums = np.kron(np.eye(3), np.ones((1, m // 3)))
    for s in range(0, len(G), batch):
        g, tg = G[s : s + batch], target[s : s + batch]
        nb = len(g)
        a_eq = sp.block_diag([np.hstack([gi, np.zeros((6, 1))]) for gi in g], format="csc")
        block_ub = np.vstack(
            [np.hstack([-np.eye(m), np.ones((m, 1))]), np.hstack([sums, np.ones((3, 1))])]
        )
        a_ub = sp.block_diag([block_ub] * nb, format="csc")
        b_ub = np.tile(np.concatenate([np.zeros(m), np.full(3, f_max)]), nb)
        c = np.tile(np.concatenate([np.zeros(m), [-1.0]]), nb)
        # δ may go negative (outside points); its lower bound only keeps the LP bounded
        bounds = [
            (None, None) if i % (m + 1) < m else (-100 * f_max, f_max) for i in range(nb * (m + 1))
        ]
        x = _solve_blocks(c, a_ub, b_ub, a_eq, tg.ravel(), bounds)
        out.append(x.reshape(nb, m + 1)[:, -1])
    return np.concatenate(out)


def _radial_lp(G, d, t_max, f_max=F_MAX, batch=150):
    """max t s.t. Gλ = t·d, λ >= 0, Σ_j λ_kj <= f_max, 0 <= t <= t_max (per block)."""
    out = []
    m = G.shape[2]
    sums = np.kron(np.eye(3), np.ones((1, m // 3)))
    for s in range(0, len(G), batch):
        g, dd = G[s : s + batch], d[s : s + batch]
        nb = len(g)
        a_eq = sp.block_diag(
            [np.hstack([gi, -di[:, None]]) for gi, di in zip(g, dd, strict=True)], "csc"
        )
        a_ub = sp.block_diag([np.hstack([sums, np.zeros((3, 1))])] * nb, format="csc")
        b_ub = np.full(3 * nb, f_max)
        c = np.tile(np.concatenate([np.zeros(m), [-1.0]]), nb)
        bounds = [(0, None) if i % (m + 1) < m else (0, t_max) for i in range(nb * (m + 1))]
        x = _solve_blocks(c, a_ub, b_ub, a_eq, np.zeros(6 * nb), bounds)
        out.append(x.reshape(nb, m + 1)[:, -1])
    return np.concatenate(out)


def _rank6(G):
    return np.linalg.matrix_rank(G, tol=1e-9) == 6


def _qhull_quality(G, f_max=F_MAX):
    """Quality from qhull facets of the 5³ Minkowski-sum vertices (one triple)."""
    w = np.swapaxes(G, 0, 1).reshape(3, -1, 6) * f_max
    v = np.concatenate([np.zeros((3, 1, 6)), w], axis=1)
    pts = (v[0][:, None, None] + v[1][None, :, None] + v[2][None, None, :]).reshape(-1, 6)
    return max(0.0, -ConvexHull(pts).equations[:, 6].max())


def _scaled(w):
    return np.concatenate([w[..., :3], w[..., 3:] / L], axis=-1)


def _pulloff_wrench(p, n, f_po):
    """Worst case of §4.1, written out: the detaching probe pulls along the OUTWARD normal."""
    force = f_po * n
    return np.concatenate([force, np.cross(p, force)], axis=-1)


# --------------------------------------------------------------------------------------
# Friction pyramid


def test_friction_pyramid_is_inscribed_and_ordered():
    rng = np.random.default_rng(10)
    n = _unit(rng.normal(size=(50, 3)))
    n[:3] = np.eye(3)  # the tangent basis must not degenerate on the axes
    for sides in (3, 4, 7):
        e = st.friction_pyramid(n, MU, sides)
        assert e.shape == (50, sides, 3)
        np.testing.assert_allclose(np.linalg.norm(e, axis=-1), 1.0, atol=1e-12)
        # Every edge on the cone about -n of half-angle atan(mu): inscribed.
        cos = np.einsum("nsi,ni->ns", e, -n)
        np.testing.assert_allclose(cos, math.cos(math.atan(MU)), atol=1e-12)
        # Consecutive edges turn counter-clockwise about n by 2π/sides.
        turn = np.einsum("nsi,ni->ns", np.cross(e, np.roll(e, -1, axis=1)), n)
        assert np.all(turn > 0)
        tang = e + cos[..., None] * n[:, None, :]
        ang = np.arccos(
            np.clip(np.einsum("nsi,nsi->ns", _unit(tang), _unit(np.roll(tang, -1, 1))), -1, 1)
        )
        np.testing.assert_allclose(ang, 2 * math.pi / sides, atol=1e-9)


# --------------------------------------------------------------------------------------
# Force closure and quality


def test_force_closure_matches_lp():
    rng = np.random.default_rng(11)
    p, n = _mixed_triples(rng, 600)
    is_fc, quality = st.force_closure(p, n, MU, F_MAX, SIDES, L)
    G = st.grasp_wrench_matrix(p, n, MU, SIDES, L)
    delta = _depth_lp(G, np.zeros((len(G), 6)))
    rank6 = np.array([_rank6(g) for g in G])
    # Not closure: the origin is on the boundary, δ* = 0 up to the LP's accuracy.
    lp_fc, lp_not = (delta > 1e-7) & rank6, (delta < 1e-9) | ~rank6
    decided = lp_fc | lp_not
    assert decided.mean() > 0.98
    assert np.array_equal(is_fc[decided], lp_fc[decided])
    # a good mix of both classes, including closure on every kind of object
    assert 0.1 < is_fc.mean() < 0.9
    assert is_fc[:200].sum() >= 10 and is_fc[200:400].sum() >= 10
    assert np.all(quality[~is_fc] == 0) and np.all(quality[is_fc] > st.FC_TOL)


def test_quality_matches_qhull_and_radial_lp():
    rng = np.random.default_rng(12)
    p, n = _mixed_triples(rng, 300)
    is_fc, quality = st.force_closure(p, n, MU, F_MAX, SIDES, L)
    G = st.grasp_wrench_matrix(p, n, MU, SIDES, L)
    fc_rows = np.flatnonzero(is_fc)[:10]
    nonfc_rows = np.flatnonzero(~is_fc)[:6]
    for t in np.concatenate([fc_rows, nonfc_rows]):
        assert quality[t] == pytest.approx(_qhull_quality(G[t]), abs=1e-9)
    # Ball inside: every direction reaches at least epsilon ...
    n_dir = 60
    d = _unit(rng.normal(size=(len(fc_rows), n_dir, 6)))
    rho = _radial_lp(np.repeat(G[fc_rows], n_dir, axis=0), d.reshape(-1, 6), 100.0)
    rho = rho.reshape(len(fc_rows), n_dir)
    assert np.all(rho >= quality[fc_rows, None] * (1 - 1e-6))
    # ... and along the nearest facet's normal no further: a wrench of norm
    # epsilon·(1 + 1e-3) there cannot be resisted.
    A, b = st.wrench_halfspaces(p[fc_rows], n[fc_rows], MU, F_MAX, SIDES, L)
    a_star = A[np.arange(len(fc_rows)), np.argmin(b, axis=1)]
    np.testing.assert_allclose(b.min(axis=1), quality[fc_rows], rtol=1e-12)
    rho_star = _radial_lp(G[fc_rows], a_star, 100.0)
    np.testing.assert_allclose(rho_star, quality[fc_rows], rtol=1e-6)
    probe = _depth_lp(G[fc_rows], a_star * (quality[fc_rows] * (1 + 1e-3))[:, None])
    assert np.all(probe < 0)


def test_quality_is_symmetric_in_the_contact_order():
    rng = np.random.default_rng(13)
    p, n = _mixed_triples(rng, 90)
    _, q = st.force_closure(p, n, MU, F_MAX, SIDES, L)
    for perm in ([1, 2, 0], [2, 1, 0]):
        _, qp = st.force_closure(p[:, perm], n[:, perm], MU, F_MAX, SIDES, L)
        np.testing.assert_allclose(qp, q, atol=1e-12)


def test_halfspaces_contain_the_polytope_exactly():
    """Every Minkowski-sum vertex satisfies all rows; some vertex is tight on each facet."""
    rng = np.random.default_rng(14)
    p, n = _ellipsoid_triples(rng, 20)
    A, b = st.wrench_halfspaces(p, n, MU, F_MAX, SIDES, L)
    G = st.grasp_wrench_matrix(p, n, MU, SIDES, L)
    for t in range(len(p)):
        w = np.swapaxes(G[t], 0, 1).reshape(3, -1, 6) * F_MAX
        v = np.concatenate([np.zeros((3, 1, 6)), w], axis=1)
        pts = (v[0][:, None, None] + v[1][None, :, None] + v[2][None, None, :]).reshape(-1, 6)
        finite = np.isfinite(b[t])
        slack = b[t][finite][:, None] - A[t][finite] @ pts.T
        assert slack.min() > -1e-12
        np.testing.assert_allclose(slack.min(axis=1), 0.0, atol=1e-12)


def test_collinear_contacts_are_never_force_closure():
    """No force at three collinear points has a moment about their common line."""
    rng = np.random.default_rng(15)
    t = 100
    base, axis = rng.normal(scale=20, size=(t, 1, 3)), _unit(rng.normal(size=(t, 1, 3)))
    p = base + rng.uniform(-40, 40, size=(t, 3, 1)) * axis
    n = _unit(rng.normal(size=(t, 3, 3)))
    is_fc, q = st.force_closure(p, n, 1.5, F_MAX, SIDES, L)
    assert not is_fc.any() and np.all(q == 0)
    # control: a small perpendicular offset of one contact makes some of them closure
    p2 = p.copy()
    p2[:, 2] += 15.0 * _unit(np.cross(axis[:, 0], rng.normal(size=(t, 3))))
    assert st.force_closure(p2, n, 1.5, F_MAX, SIDES, L)[0].any()


def test_normals_in_a_narrow_cap_are_never_force_closure():
    """All normals within α of an axis a with α + atan μ < π/2: every probe force has a
    negative component along a, so no external force along −a can be balanced."""
    rng = np.random.default_rng(16)
    t, alpha = 300, math.pi / 2 - math.atan(MU) - 0.02
    axis = _unit(rng.normal(size=(t, 1, 3)))
    tilt = _unit(np.cross(axis, rng.normal(size=(t, 3, 3))))
    ang = rng.uniform(0, alpha, size=(t, 3, 1))
    n = np.cos(ang) * axis + np.sin(ang) * tilt
    p = rng.normal(scale=30, size=(t, 3, 3))
    assert not st.force_closure(p, n, MU, F_MAX, SIDES, L)[0].any()
    # control: allowing normals past the limit admits closure grasps
    wide = rng.uniform(0, math.pi, size=(t, 3, 1))
    n2 = np.cos(wide) * axis + np.sin(wide) * tilt
    assert st.force_closure(p, n2, MU, F_MAX, SIDES, L)[0].any()


def test_sphere_torque_about_the_centre_comes_only_from_friction():
    """Normals through the centre: a probe's torque about O is R·|tangential force|, so
    ε <= 3·f_max·R·sin(atan μ)/L; frictionless in the limit μ → 0 nothing is closure.
    (With μ = 0.5 a sphere *can* be held in force closure, e.g. three equatorial contacts
    120° apart: friction resists torques about the centre.)"""
    rng = np.random.default_rng(17)
    R = 40.0
    # half uniform triples, half close to a great circle (where closure is possible)
    n = _unit(rng.normal(size=(400, 3, 3)))
    pole = _unit(rng.normal(size=(200, 1, 3)))
    n[200:] = _unit(_unit(np.cross(pole, n[200:])) + 0.02 * rng.normal(size=(200, 3, 3)))
    p = R * n
    for mu in (0.05, 0.5):
        is_fc, q = st.force_closure(p, n, mu, F_MAX, SIDES, L)
        bound = 3 * F_MAX * R * math.sin(math.atan(mu)) / L
        assert is_fc.any() and np.all(q <= bound * (1 + 1e-12))
    assert not st.force_closure(p, n, 1e-10, F_MAX, SIDES, L)[0].any()
    ang = 2 * math.pi * np.arange(3) / 3
    n_eq = np.stack([np.cos(ang), np.sin(ang), np.zeros(3)], axis=1)[None]
    is_fc, _ = st.force_closure(R * n_eq, n_eq, MU, F_MAX, SIDES, L)
    G = st.grasp_wrench_matrix(R * n_eq, n_eq, MU, SIDES, L)
    assert is_fc[0] and _depth_lp(G, np.zeros((1, 6)))[0] > 1e-3


# --------------------------------------------------------------------------------------
# Pull-off (worst case, paper §4.1)


def test_pulloff_resisted_matches_lp():
    rng = np.random.default_rng(20)
    p, n = _mixed_triples(rng, 900)
    is_fc, _ = st.force_closure(p, n, MU, F_MAX, SIDES, L)
    # mostly closure triples (the case the planner asks about) plus some others
    rows = np.concatenate([np.flatnonzero(is_fc)[:75], np.flatnonzero(~is_fc)[:25]])
    p, n = p[rows], n[rows]
    D = 20
    dp, dn = _ellipsoid_contacts(rng, D, axes=(45.0, 35.0, 30.0))
    f_po = 0.5
    got = st.pulloff_resisted(p, n, dp, dn, MU, F_MAX, f_po, SIDES, L)
    assert got.shape == (len(rows), D)
    w_po = _scaled(_pulloff_wrench(dp, dn, f_po))  # (D, 6)
    np.testing.assert_allclose(st.pulloff_wrench(dp, dn, f_po), _pulloff_wrench(dp, dn, f_po))
    G = np.repeat(st.grasp_wrench_matrix(p, n, MU, SIDES, L), D, axis=0)
    delta = _depth_lp(G, np.tile(-w_po, (len(rows), 1))).reshape(len(rows), D)
    band = np.abs(delta) < 1e-7
    assert band.mean() < 0.01
    assert np.array_equal(got[~band], delta[~band] > 0)
    assert 0.1 < got.mean() < 0.9
    # per-triple detach sets give the same answers
    got2 = st.pulloff_resisted(
        p, n, np.broadcast_to(dp, (len(rows), D, 3)), np.broadcast_to(dn, (len(rows), D, 3)),
        MU, F_MAX, f_po, SIDES, L,
    )  # fmt: skip
    assert np.array_equal(got, got2)
    # no pull-off: resisted exactly where force closure
    zero = st.pulloff_resisted(p, n, dp, dn, MU, F_MAX, 0.0, SIDES, L)
    assert np.array_equal(zero, np.repeat(is_fc[rows][:, None], D, axis=1))


def test_pulloff_is_monotone_in_the_pulloff_force():
    rng = np.random.default_rng(21)
    p, n = _ellipsoid_triples(rng, 200)
    dp, dn = _ellipsoid_contacts(rng, 10)
    r = [st.pulloff_resisted(p, n, dp, dn, MU, F_MAX, f, SIDES, L) for f in (0.2, 0.5, 1.0)]
    assert np.all(r[1] <= r[0]) and np.all(r[2] <= r[1])
    assert r[0].sum() > r[2].sum()


# --------------------------------------------------------------------------------------
# Tables


def test_triple_index_is_the_row_of_each_triple():
    rng = np.random.default_rng(30)
    p, n = _ellipsoid_contacts(rng, 12)
    table = stability_tables.stability_table(p, n, MU, F_MAX, SIDES, L)
    T = len(table.triples)
    assert T == math.comb(12, 3)
    assert np.all(np.diff(table.triples, axis=1) > 0)
    assert len({tuple(t) for t in table.triples.tolist()}) == T
    rows = stability_tables.triple_index(*table.triples.T)
    assert np.array_equal(rows, np.arange(T))
    # order of the three indices does not matter; broadcasting works
    shuffled = rng.permuted(table.triples, axis=1)
    assert np.array_equal(stability_tables.triple_index(*shuffled.T), np.arange(T))
    assert np.array_equal(table.index(*shuffled.T), np.arange(T))
    assert stability_tables.triple_index(0, 1, np.array([2, 3, 4])).tolist() == [0, 1, 4]
    # the table agrees with force_closure on the same triples
    fc, q = st.force_closure(p[table.triples], n[table.triples], MU, F_MAX, SIDES, L)
    assert np.array_equal(fc, table.is_fc) and np.array_equal(q, table.quality)
    with pytest.raises(InvalidRequestError, match="distinct"):
        stability_tables.triple_index(1, 1, 2)
    with pytest.raises(InvalidRequestError, match=">= 0"):
        stability_tables.triple_index(-1, 1, 2)
    with pytest.raises(InvalidRequestError, match="out of range"):
        table.index(0, 1, 12)


def test_pulloff_table_matches_pulloff_resisted():
    rng = np.random.default_rng(31)
    nc = 16
    p, n = _ellipsoid_contacts(rng, nc)
    table = stability_tables.stability_table(p, n, MU, F_MAX, SIDES, L)
    res = stability_tables.pulloff_table(table, p, n, MU, F_MAX, 0.5, SIDES, L, chunk=7)
    assert res.shape == (len(table.triples), nc) and res.dtype == bool
    assert table.is_fc.sum() > 10 and res.any()
    direct = st.pulloff_resisted(p[table.triples], n[table.triples], p, n, MU, F_MAX, 0.5, SIDES, L)
    member = np.zeros_like(direct)
    member[np.arange(len(table.triples))[:, None], table.triples] = True
    expected = direct & table.is_fc[:, None] & ~member
    assert np.array_equal(res, expected)
    with pytest.raises(InvalidRequestError, match="do not match"):
        stability_tables.pulloff_table(table, p, n, 0.4, F_MAX, 0.5, SIDES, L)


def test_stability_table_44_contacts():
    """Realistic size: all C(44, 3) = 13 244 triples (timings in docs/stability.md)."""
    rng = np.random.default_rng(32)
    p, n = _ellipsoid_contacts(rng, 44)
    table = stability_tables.stability_table(p, n, MU, F_MAX, SIDES, 60.0)
    assert len(table.triples) == 13244
    assert 0.02 < table.is_fc.mean() < 0.5
    sample = rng.choice(13244, 300, replace=False)
    tri = table.triples[sample]
    fc, q = st.force_closure(p[tri], n[tri], MU, F_MAX, SIDES, 60.0)
    assert np.array_equal(fc, table.is_fc[sample]) and np.array_equal(q, table.quality[sample])
    assert not table.triples.flags.writeable


# --------------------------------------------------------------------------------------
# Force set-points (OSQP)


def _check_forces(f, p, n, w_ext, mu, f_max):
    wrench = np.concatenate([f.sum(axis=0), np.cross(p, f).sum(axis=0)])
    np.testing.assert_allclose(_scaled(wrench + w_ext), 0.0, atol=1e-6 * f_max)
    mag = np.linalg.norm(f, axis=1)
    assert np.all(mag <= f_max * (1 + 1e-9))
    # inside the cone about -n (the pyramid is inscribed, so strictly within the cone)
    cos = np.einsum("ki,ki->k", f, -n)
    assert np.all(cos >= mag / math.sqrt(1 + mu * mu) - 1e-9)


def test_solve_grasp_forces_feasible_exactly_when_lp_feasible():
    rng = np.random.default_rng(40)
    p, n = _mixed_triples(rng, 600)
    is_fc, _ = st.force_closure(p, n, MU, F_MAX, SIDES, L)
    rows = np.concatenate([np.flatnonzero(is_fc)[:60], np.flatnonzero(~is_fc)[:60]])
    p, n = p[rows], n[rows]
    G = st.grasp_wrench_matrix(p, n, MU, SIDES, L)
    d = _unit(rng.normal(size=(len(rows), 6)))
    rho = _radial_lp(G, d, 100.0)
    scale = rng.choice([0.3, 0.9, 1.1, 3.0], size=len(rows))
    keep = rho > 1e-3
    n_none = n_ok = 0
    for t in np.flatnonzero(keep):
        target = scale[t] * rho[t] * d[t]  # scaled wrench the probes must apply
        w_ext = -np.concatenate([target[:3], target[3:] * L])
        f = grasp_forces.solve_grasp_forces(p[t], n[t], w_ext, MU, F_MAX, SIDES, L)
        if scale[t] < 1:
            assert f is not None, (t, scale[t])
            assert f.shape == (3, 3)
            _check_forces(f, p[t], n[t], w_ext, MU, F_MAX)
            n_ok += 1
        else:
            assert f is None, (t, scale[t])
            n_none += 1
    assert n_ok > 20 and n_none > 20


def test_solve_grasp_forces_four_contacts_and_zero_wrench():
    rng = np.random.default_rng(41)
    p, n = _ellipsoid_contacts(rng, 4)
    w_ext = np.array([0.1, -0.05, 0.2, 0.5, -1.0, 0.3])
    f = grasp_forces.solve_grasp_forces(p, n, w_ext, MU, F_MAX, SIDES, L)
    G = st.grasp_wrench_matrix(p, n, MU, SIDES, L)
    lp_ok = linprog(
        np.zeros(16), A_eq=G, b_eq=-_scaled(w_ext),
        A_ub=np.kron(np.eye(4), np.ones((1, 4))), b_ub=np.full(4, F_MAX), method="highs",
    ).status == 0  # fmt: skip
    assert (f is not None) == lp_ok
    if f is not None:
        assert f.shape == (4, 3)
        _check_forces(f, p, n, w_ext, MU, F_MAX)
    # nothing to balance: the smallest set-points are zero
    f0 = grasp_forces.solve_grasp_forces(p[:3], n[:3], np.zeros(6), MU, F_MAX, SIDES, L)
    np.testing.assert_allclose(f0, 0.0, atol=1e-9)


def test_pulloff_forces_agree_with_pulloff_resisted():
    rng = np.random.default_rng(42)
    p, n = _ellipsoid_triples(rng, 200)
    is_fc, _ = st.force_closure(p, n, MU, F_MAX, SIDES, L)
    p, n = p[is_fc][:40], n[is_fc][:40]
    dp, dn = _ellipsoid_contacts(rng, 3)
    res = st.pulloff_resisted(p, n, dp, dn, MU, F_MAX, 0.5, SIDES, L)
    assert res.any() and not res.all()
    for t in range(len(p)):
        for c in range(3):
            f = grasp_forces.pulloff_forces(p[t], n[t], dp[c], dn[c], MU, F_MAX, 0.5, SIDES, L)
            if res[t, c]:
                assert f is not None
                _check_forces(f, p[t], n[t], _pulloff_wrench(dp[c], dn[c], 0.5), MU, F_MAX)
            elif f is not None:
                # only on the boundary band may OSQP find what the exact test declines
                G = st.grasp_wrench_matrix(p[t], n[t], MU, SIDES, L)[None]
                w = _scaled(_pulloff_wrench(dp[c], dn[c], 0.5))[None]
                assert abs(_depth_lp(G, -w)[0]) < 1e-6


# --------------------------------------------------------------------------------------
# Validation


def test_bad_arguments_are_rejected_with_clear_messages():
    rng = np.random.default_rng(50)
    p, n = _ellipsoid_triples(rng, 3)
    with pytest.raises(InvalidRequestError, match="mu must be"):
        st.force_closure(p, n, 0.0, F_MAX, SIDES, L)
    with pytest.raises(InvalidRequestError, match="sides must be"):
        st.force_closure(p, n, MU, F_MAX, 2, L)
    with pytest.raises(InvalidRequestError, match="torque_scale"):
        st.force_closure(p, n, MU, F_MAX, SIDES, -1.0)
    with pytest.raises(InvalidRequestError, match="unit vectors"):
        st.force_closure(p, 2 * n, MU, F_MAX, SIDES, L)
    with pytest.raises(InvalidRequestError, match="shape"):
        st.force_closure(p[:, :2], n[:, :2], MU, F_MAX, SIDES, L)
    with pytest.raises(InvalidRequestError, match="non-finite"):
        st.force_closure(np.full_like(p, np.nan), n, MU, F_MAX, SIDES, L)
    with pytest.raises(InvalidRequestError, match="f_pulloff"):
        st.pulloff_resisted(p, n, p[0], n[0], MU, F_MAX, -0.1, SIDES, L)
    with pytest.raises(InvalidRequestError, match="wrench_ext"):
        grasp_forces.solve_grasp_forces(p[0], n[0], np.zeros(5), MU, F_MAX, SIDES, L)


def test_least_distance_solvers_agree():
    """OSQP and the exact Lawson–Hanson NNLS give the same minimum-norm set-points."""
    rng = np.random.default_rng(43)
    p, n = _ellipsoid_triples(rng, 300)
    is_fc, q = st.force_closure(p, n, MU, F_MAX, SIDES, L)
    rows = np.flatnonzero(is_fc & (q > 0.02))[:25]
    assert len(rows) >= 10
    for t in rows:
        G = st.grasp_wrench_matrix(p[t], n[t], MU, SIDES, L)
        target = 0.7 * q[t] * _unit(rng.normal(size=6))
        lam_p = np.linalg.lstsq(G, target, rcond=None)[0]
        null = scipy.linalg.null_space(G)
        sums = np.kron(np.eye(3), np.ones((1, SIDES)))
        C = np.vstack([null, -sums @ null])
        d = np.concatenate([-lam_p, sums @ lam_p - F_MAX])
        y1, y2 = grasp_forces._ldp_osqp(C, d), grasp_forces._ldp_nnls(C, d)
        np.testing.assert_allclose(y1, y2, atol=1e-7)
        assert np.all(C @ y2 >= d - 1e-9)
