"""Probe–probe cone collision vs brute-force oracles.

Oracles:

* surface sampling (the paper's test, eqs. 3–6): points on each cone's lateral surface,
  out to 20·|d|, tested against the other cone. A hit is a certificate of intersection,
  so ours must agree on every hit (zero misses allowed);
* an LP bracket: the circular cones replaced by inscribed / circumscribed regular
  pyramids with 128 faces. A feasible inscribed LP certifies intersection (ours must say
  "intersect"), an infeasible circumscribed LP certifies freedom (ours may say
  "intersect" only rarely: that fraction measures our conservativeness). Cases where
  the two LPs disagree lie within ~1e-5 rad of the boundary and are left out;
* dense sampling of the rotation for ``cones_apart_along_rotation``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from probe_common.cones import cones_apart_along_rotation, cones_intersect
from probe_planner.core.errors import InvalidRequestError

PHI = math.pi / 6


def unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def orthonormal_frames(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing each axis (rows) to an orthonormal frame."""
    helper = np.where(np.abs(axes[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(axes, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(axes, e1)


def random_pairs(rng: np.random.Generator, n: int, min_gap: float = 0.01):
    """Random non-degenerate probe pairs (axes more than φa + φb + min_gap apart).

    A tenth are nearly opposing probes (axis_b ≈ −axis_a, down to exactly opposite).
    """
    a = unit_vectors(rng, n)
    b = unit_vectors(rng, n)
    opposing = rng.random(n) < 0.1
    scale = rng.choice([0.0, 1e-9, 1e-7, 1e-4, 1e-2, 0.1], n)[:, None]
    b_opp = -a + scale * rng.normal(size=(n, 3))
    b = np.where(opposing[:, None], b_opp / np.linalg.norm(b_opp, axis=1, keepdims=True), b)
    kind = rng.random(n)
    ha = np.where(kind < 0.5, PHI, rng.uniform(0.05, 0.8, n))
    hb = np.where(kind < 0.75, ha, rng.uniform(0.05, 0.8, n))
    gap = np.arccos(np.clip(np.sum(a * b, axis=1), -1, 1)) - ha - hb
    bad = gap <= min_gap
    if bad.any():  # resample the degenerate ones
        a2, b2, ha2, hb2 = random_pairs(rng, int(bad.sum()), min_gap)
        a[bad], b[bad], ha[bad], hb[bad] = a2, b2, ha2, hb2
    return a, b, ha, hb


def boundary_offsets(rng, a, b, ha, hb):
    """Offsets d close to the boundary of K (found by bisection on ours), then pushed
    off it by a random angle of 1e-2 .. 1e-5 rad in a random direction."""
    n = len(a)
    inside = a.copy()  # d along a_a is always in K
    # -n0 with n0 inside the dual lens is always outside K.
    c1, c2 = a, -b
    theta = np.arccos(np.clip(np.sum(c1 * c2, axis=1), -1, 1))
    rho1, rho2 = math.pi / 2 - ha, math.pi / 2 - hb
    t = np.clip(0.5 * (theta + rho1 - rho2), 0.0, theta)
    ortho = c2 - np.sum(c1 * c2, axis=1, keepdims=True) * c1
    norm = np.linalg.norm(ortho, axis=1, keepdims=True)
    ortho = np.where(norm > 1e-12, ortho / np.where(norm > 1e-12, norm, 1.0), 0.0)
    outside = -(np.cos(t)[:, None] * c1 + np.sin(t)[:, None] * ortho)
    w = unit_vectors(rng, n)
    w -= np.sum(w * inside, axis=1, keepdims=True) * inside
    w /= np.linalg.norm(w, axis=1, keepdims=True)

    def path(m):
        m = m[:, None]
        return (1 - m) * inside + m * outside + 4 * m * (1 - m) * w

    assert cones_intersect(inside, a, b, ha, hb).all()
    assert not cones_intersect(outside, a, b, ha, hb).any()
    lo, hi = np.zeros(n), np.ones(n)
    for _ in range(55):
        mid = 0.5 * (lo + hi)
        hit = cones_intersect(path(mid), a, b, ha, hb)
        lo, hi = np.where(hit, mid, lo), np.where(hit, hi, mid)
    p = path(lo)
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    eps = 10.0 ** rng.uniform(-5, -2, n)
    v = unit_vectors(rng, n)
    v -= np.sum(v * p, axis=1, keepdims=True) * p
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return np.cos(eps)[:, None] * p + np.sin(eps)[:, None] * v


def test_cases(rng, n_random, n_boundary):
    a, b, ha, hb = random_pairs(rng, n_random + n_boundary)
    d = unit_vectors(rng, n_random + n_boundary)
    d[n_random:] = boundary_offsets(rng, a[n_random:], b[n_random:], ha[n_random:], hb[n_random:])
    d *= 10.0 ** rng.uniform(-1, 3, (len(d), 1))  # µm; the test is scale-free
    return d, a, b, ha, hb


test_cases.__test__ = False  # a helper, not a test


def surface_oracle(d, a, b, ha, hb, generators=64, stations=50, length_factor=20.0):
    """Whether a sampled point of either lateral surface lies in the other cone.

    Cone A has apex 0, cone B apex d. Points at distances L·(i/T)² along ``generators``
    generatrices, L = length_factor·|d|, apex included; containment by eqs. 5–6:
    P is outside cone (O, z, φ) iff z_p < 0 or z_p tan φ < sqrt(x_p² + y_p²).
    """
    n = len(d)
    hits = np.zeros(n, dtype=bool)
    omega = 2.0 * math.pi * np.arange(generators) / generators
    frac = (np.arange(stations) / (stations - 1)) ** 2
    for start in range(0, n, 200):
        sl = slice(start, min(start + 200, n))
        dd = d[sl]
        length = length_factor * np.linalg.norm(dd, axis=1)
        for apex_s, axis_s, half_s, apex_o, axis_o, half_o in (
            (0.0 * dd, a[sl], ha[sl], dd, b[sl], hb[sl]),
            (dd, b[sl], hb[sl], 0.0 * dd, a[sl], ha[sl]),
        ):
            e1, e2 = orthonormal_frames(axis_s)
            radial = (
                np.cos(omega)[None, :, None] * e1[:, None, :]
                + np.sin(omega)[None, :, None] * e2[:, None, :]
            )
            gen = (
                np.cos(half_s)[:, None, None] * axis_s[:, None, :]
                + np.sin(half_s)[:, None, None] * radial
            )  # (c, G, 3)
            points = (
                apex_s[:, None, None, :]
                + (length[:, None] * frac[None, :])[:, None, :, None] * gen[:, :, None, :]
            )  # (c, G, T, 3)
            rel = points - apex_o[:, None, None, :]
            z = np.einsum("cgti,ci->cgt", rel, axis_o)
            radial_dist = np.linalg.norm(rel - z[..., None] * axis_o[:, None, None, :], axis=-1)
            outside = (z < 0.0) | (z * np.tan(half_o)[:, None, None] < radial_dist)
            hits[sl] |= ~outside.reshape(len(dd), -1).all(axis=1)
    return hits


def _pyramid_facets(axis, half_angle, sides):
    """Unit outward facet normals of the regular pyramid circumscribing the cone."""
    e1, e2 = orthonormal_frames(axis[None])
    omega = 2.0 * math.pi * np.arange(sides) / sides
    radial = np.cos(omega)[:, None] * e1 + np.sin(omega)[:, None] * e2
    return -math.sin(half_angle) * axis[None] + math.cos(half_angle) * radial


def _slack_constraints(d, a, b, ha, hb, sides, inscribed):
    """``A [x, t] <= rhs`` of a point x inside both polyhedral cones with slack t (|d| = 1).

    The inscribed pyramid of half-angle φ is the circumscribed one of
    tan φ' = tan φ cos(π/sides). Returns A, shape (2·sides, 4), and rhs, shape (2·sides,).
    """
    if inscribed:
        ha = math.atan(math.tan(ha) * math.cos(math.pi / sides))
        hb = math.atan(math.tan(hb) * math.cos(math.pi / sides))
    fa, fb = _pyramid_facets(a, ha, sides), _pyramid_facets(b, hb, sides)
    ones = np.ones((sides, 1))
    A = np.vstack([np.hstack([fa, ones]), np.hstack([fb, ones])])
    return A, np.concatenate([np.zeros(sides), fb @ d])


def lp_slacks(d, a, b, ha, hb, sides, inscribed, block=20):
    """Largest uniform slack t of a point inside both polyhedral cones, for each row (|d| = 1).

    t > 0: the pyramids' interiors intersect; t < 0: they are disjoint (t <= 1 bounds it).
    ``block`` cases are solved as one LP with block-diagonal constraints: the blocks share
    no variable, so the largest sum of their slacks is where each slack is largest (one
    solver call per block instead of one per case; the same optima as one LP per case
    within the solver's tolerances, 3e-9 at most on three seeds' cases, under the 1e-8
    band the bracket leaves undecided).
    """
    out = np.empty(len(d))
    for start in range(0, len(d), block):
        rows = range(start, min(start + block, len(d)))
        parts = [_slack_constraints(d[i], a[i], b[i], ha[i], hb[i], sides, inscribed) for i in rows]
        res = linprog(
            np.tile([0.0, 0.0, 0.0, -1.0], len(parts)),
            A_ub=scipy.sparse.block_diag([A for A, _ in parts], format="csr"),
            b_ub=np.concatenate([rhs for _, rhs in parts]),
            bounds=[(None, None), (None, None), (None, None), (None, 1.0)] * len(parts),
            method="highs",
        )
        assert res.status == 0, res.message
        out[rows.start : rows.stop] = res.x[3::4]
    return out


def test_cones_intersect_never_misses_a_surface_sampled_intersection():
    rng = np.random.default_rng(2024)
    d, a, b, ha, hb = test_cases(rng, 1400, 700)
    ours = cones_intersect(d, a, b, ha, hb)
    oracle = surface_oracle(d, a, b, ha, hb)
    misses = oracle & ~ours
    assert not misses.any(), f"{misses.sum()} misses of {oracle.sum()} oracle hits"
    # Both outcomes well represented, near-boundary ones included.
    assert 0.2 < oracle.mean() < 0.8 and 0.2 < ours.mean() < 0.8
    assert oracle[1400:].sum() > 150 and (~ours[1400:]).sum() > 150
    # Finite surface sampling misses only intersections far out or in thin slivers;
    # most of ours are confirmed by it even at L = 20 |d|.
    assert (ours & ~oracle)[:1400].sum() < 0.1 * ours[:1400].sum()


def test_cones_intersect_is_exact_against_lp_bracket():
    rng = np.random.default_rng(7)
    d, a, b, ha, hb = test_cases(rng, 250, 150)
    d_unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    ours = cones_intersect(d, a, b, ha, hb)
    sides, certain = 128, 1e-8
    inner = lp_slacks(d_unit, a, b, ha, hb, sides, True)
    outer = lp_slacks(d_unit, a, b, ha, hb, sides, False)
    hit, free = inner > certain, outer < -certain
    assert not (hit & free).any()
    misses = hit & ~ours
    assert not misses.any(), f"{misses.sum()} certified intersections reported free"
    over = free & ours
    # Ours is exact up to a 1e-9 band: (almost) never "intersect" when certifiably free.
    assert over.sum() <= 0.02 * ours.sum(), f"{over.sum()} of {ours.sum()} over-conservative"
    assert over.sum() == 0
    undecided = ~hit & ~free
    assert undecided.sum() < 0.15 * len(d)  # only the closest near-boundary cases
    assert hit.sum() > 80 and free.sum() > 150, (hit.sum(), free.sum())


def test_degenerate_pairs_always_collide():
    rng = np.random.default_rng(3)
    a = unit_vectors(rng, 500)
    # Axes closer than φa + φb: the direction cones overlap, every placement collides.
    tilt = rng.uniform(0.0, 2 * PHI, 500)
    e1, _ = orthonormal_frames(a)
    b = np.cos(tilt)[:, None] * a + np.sin(tilt)[:, None] * e1
    d = unit_vectors(rng, 500) * 50.0
    assert cones_intersect(d, a, b, PHI, PHI).all()
    # And they really do: long enough cones meet (surface oracle, L = 1000 |d|).
    oracle = surface_oracle(d, a, b, np.full(500, PHI), np.full(500, PHI), length_factor=1e3)
    assert oracle.mean() > 0.9


def test_opposing_probes():
    # Facing probes (a_b = −a_a): the cones meet iff d lies in the larger cap about a_a.
    a = np.array([0.0, 0.0, 1.0])
    b = -a
    for ha, hb in ((PHI, PHI), (0.3, 0.6), (0.6, 0.3)):
        big = max(ha, hb)
        inside = np.array([math.sin(big - 1e-6), 0.0, math.cos(big - 1e-6)])
        outside = np.array([math.sin(big + 1e-5), 0.0, math.cos(big + 1e-5)])
        assert cones_intersect(inside, a, b, ha, hb)
        assert not cones_intersect(outside, a, b, ha, hb)
        assert not cones_intersect(-inside, a, b, ha, hb)


def test_touching_collides_and_zero_offset_collides():
    a = np.array([0.0, 0.0, 1.0])
    b = np.array([1.0, 0.0, 0.0])
    assert cones_intersect(np.zeros(3), a, b, PHI, PHI)
    # d along a generator of cone A: B's apex on A's surface.
    on_surface = np.array([math.sin(PHI), 0.0, math.cos(PHI)])
    surface_dir = np.array([0.0, math.sin(PHI), math.cos(PHI)])
    assert cones_intersect(on_surface, a, b, PHI, PHI)
    assert cones_intersect(surface_dir, a, b, PHI, PHI)


def test_symmetry_scale_monotonicity_and_broadcasting():
    rng = np.random.default_rng(99)
    d, a, b, ha, hb = test_cases(rng, 1000, 300)
    ours = cones_intersect(d, a, b, ha, hb)
    assert np.array_equal(ours, cones_intersect(-d, b, a, hb, ha))
    assert np.array_equal(ours, cones_intersect(d * 1e-3, a, b, ha, hb))
    # Inflating the cones can only add collisions.
    inflated = cones_intersect(d, a, b, ha + 0.01, hb + 0.01)
    assert not (ours & ~inflated).any()
    assert (inflated & ~ours).sum() > 10
    grid = cones_intersect(d[:5, None, :], a[None, :4], b[None, :4], PHI, PHI)
    assert grid.shape == (5, 4)
    for i in range(5):
        for j in range(4):
            assert grid[i, j] == cones_intersect(d[i], a[j], b[j], PHI, PHI)
    assert cones_intersect(d[0], a[0], b[0], PHI, PHI).shape == ()


def test_default_layout_pair_collision_region():
    # Tetrahedral axes 109.47° apart, φ = π/6: K spans 70.5° + 2·30° on the sphere;
    # 18.3 % of all offset directions collide (Monte Carlo; documented in geometry.md).
    rng = np.random.default_rng(0)
    a = np.array([1.0, 1.0, 1.0]) / math.sqrt(3)
    b = np.array([-1.0, -1.0, 1.0]) / math.sqrt(3)
    d = unit_vectors(rng, 100_000)
    fraction = cones_intersect(d, a, b, PHI, PHI).mean()
    assert 0.175 < fraction < 0.19


def dense_rotation_collides(d0, u, angle, a, b, ha, hb, samples=1501):
    """Whether the uninflated cones intersect at any of ``samples`` angles in [0, angle]."""
    s = np.linspace(0.0, 1.0, samples)[None, :] * angle[:, None]
    rot = Rotation.from_rotvec((u[:, None, :] * s[..., None]).reshape(-1, 3))
    d = rot.apply(np.repeat(d0, samples, axis=0)).reshape(len(d0), samples, 3)
    hits = cones_intersect(d, a[:, None], b[:, None], ha[:, None], hb[:, None])
    return hits.any(axis=1)


@pytest.mark.parametrize("step", [math.radians(2.0), 0.1, 0.3])
def test_apart_along_rotation_is_conservative_vs_dense_sampling(step):
    rng = np.random.default_rng(int(step * 1e4))
    n = 600
    a, b, ha, hb = random_pairs(rng, n, min_gap=0.1)
    d0 = unit_vectors(rng, n) * rng.uniform(10.0, 500.0, (n, 1))
    u = unit_vectors(rng, n)
    angle = rng.uniform(-math.pi, math.pi, n)
    angle[:50] = 0.0
    ours = cones_apart_along_rotation(d0, u, angle, a, b, ha, hb, step)
    dense = dense_rotation_collides(d0, u, angle, a, b, ha, hb)
    unsafe = ours & dense
    assert not unsafe.any(), f"{unsafe.sum()} rotations reported apart but colliding"
    assert 0.2 < ours.mean() < 0.8
    # Price of the rigour: rotations refused although no dense sample collides.
    refused_free = (~ours & ~dense).sum() / max((~dense).sum(), 1)
    assert refused_free < {math.radians(2.0): 0.02, 0.1: 0.05, 0.3: 0.2}[step]
    # angle = 0 is the plain test at the start.
    assert np.array_equal(ours[:50], ~cones_intersect(d0[:50], a[:50], b[:50], ha[:50], hb[:50]))


def test_apart_along_rotation_catches_brief_contacts_between_samples():
    # B's apex circles about x at 60.5° from it and grazes cone A (axis z) only for
    # s in [1.4710, 1.6706] rad (dense oracle); cone B (axis x) stays out of the way.
    a, b, u = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    beta = math.radians(60.5)
    d0 = 100.0 * np.array([math.cos(beta), math.sin(beta), 0.0])
    s = np.linspace(0.0, 2.0 * math.pi, 20001)
    hits = cones_intersect(Rotation.from_rotvec(np.outer(s, u)).apply(d0), a, b, PHI, PHI)
    first, last = s[hits].min(), s[hits].max()
    assert 1.47 < first < last < 1.675 and hits[(s > first) & (s < last)].all()

    def apart(angle, step, start=0.0):
        d_start = Rotation.from_rotvec(start * u).apply(d0)
        return bool(cones_apart_along_rotation(d_start, u, angle, a, b, PHI, PHI, step))

    for step in (0.5, 0.3, 0.05, 0.01):
        # 2.2 rad in 5 pieces of 0.44 puts no sample inside [first, last]: only the
        # inflation by half a piece catches the contact.
        assert not apart(2.2, step)
        assert not apart(-(2.0 * math.pi - 1.5), step)  # the other way round
        assert not apart(0.01, step, start=1.6)  # inside the contact interval
        assert not apart(-1.0, step, start=first + 0.5)
    for step in (0.05, 0.01, math.radians(2.0)):
        # The apex approaches the cone at a grazing angle, so the refusal extends a
        # couple of steps beyond the contact; a little further the rotation is allowed.
        clear = 0.05 + 2.5 * step
        assert apart(first - clear, step)
        assert apart(-(2.0 * math.pi - last - clear), step)
        assert apart(0.3, step, start=last + clear)


def test_apart_along_rotation_batch_independent_and_chunked():
    rng = np.random.default_rng(5)
    n = 3000  # × ~90 samples exceeds one chunk
    a, b, ha, hb = random_pairs(rng, n, min_gap=0.1)
    d0 = unit_vectors(rng, n)
    u = unit_vectors(rng, n)
    angle = rng.uniform(-math.pi, math.pi, n)
    step = math.radians(2.0)
    batch = cones_apart_along_rotation(d0, u, angle, a, b, ha, hb, step)
    for i in rng.choice(n, 40, replace=False):
        alone = cones_apart_along_rotation(d0[i], u[i], angle[i], a[i], b[i], ha[i], hb[i], step)
        assert alone.shape == () and bool(alone) == batch[i]
    shaped = cones_apart_along_rotation(
        d0[:12].reshape(3, 4, 3), u[:12].reshape(3, 4, 3), angle[:12].reshape(3, 4),
        a[:12].reshape(3, 4, 3), b[:12].reshape(3, 4, 3), ha[:12].reshape(3, 4),
        hb[:12].reshape(3, 4), step,
    )  # fmt: skip
    assert np.array_equal(shaped.ravel(), batch[:12])
    assert not cones_apart_along_rotation(np.zeros(3), u[0], 0.5, a[0], b[0], PHI, PHI, step)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: cones_intersect(np.ones(2), np.ones(3), np.ones(3), PHI, PHI), "d_world"),
        (lambda: cones_intersect(np.ones(3), np.zeros(3), np.ones(3), PHI, PHI), "non-zero"),
        (lambda: cones_intersect(np.ones(3), np.ones(3), -np.ones(3), -0.1, PHI), "half_angle_a"),
        (
            lambda: cones_intersect(np.ones(3), np.ones(3), [np.nan, 0, 1], PHI, PHI),
            "axis_b",
        ),
        (
            lambda: cones_apart_along_rotation(
                np.ones(3), np.ones(3), 1.0, np.ones(3), -np.ones(3), PHI, PHI, 0.0
            ),
            "step",
        ),
        (
            lambda: cones_apart_along_rotation(
                np.ones(3), np.zeros(3), 1.0, np.ones(3), -np.ones(3), PHI, PHI, 0.1
            ),
            "rot_axis_world",
        ),
        (
            lambda: cones_apart_along_rotation(
                np.ones(3), np.ones(3), 10.0, np.ones(3), -np.ones(3), PHI, PHI, 1e-6
            ),
            "too small",
        ),
    ],
)
def test_bad_arguments_raise(call, match):
    with pytest.raises(InvalidRequestError, match=match):
        call()


def test_angular_gap_is_a_tight_lower_bound_of_the_distance_to_the_hull():
    """``_angular_gap`` against a dense sampling of K = K_a + (−K_b) (the fast path of
    ``cones_apart_along_rotation`` rests on it being a lower bound)."""
    from probe_common.cones import _angular_gap, _hull

    rng = np.random.default_rng(17)
    n = 150
    a, b, ha, hb = random_pairs(rng, n, min_gap=0.1)
    d = unit_vectors(rng, n)
    h = _hull(a, b, ha, hb)
    gap = _angular_gap(h, *(np.sum(d * e, axis=1) for e in (h.e1, h.e2, h.e3)))
    # K is generated by the two caps' rims (c1 = a, c2 = −b): sample λ x1 + (1 − λ) x2
    # (90 points on each rim, 41 values of λ) and take the smallest angle to d. With unit
    # rim points, the cosine of that angle is (λ x1·d + (1 − λ) x2·d) / |λ x1 + (1 − λ) x2|
    # and |λ x1 + (1 − λ) x2|² = λ² + (1 − λ)² + 2 λ (1 − λ) x1·x2: every sample's angle
    # from the rims' dot products, without forming the points.
    t = np.linspace(0.0, 2.0 * math.pi, 90, endpoint=False)
    lam = np.linspace(0.0, 1.0, 41)
    rims = []
    for c, r in ((a, ha), (-b, hb)):
        e1, e2 = orthonormal_frames(c)
        radial = np.cos(t)[None, :, None] * e1[:, None] + np.sin(t)[None, :, None] * e2[:, None]
        rims.append(np.cos(r)[:, None, None] * c[:, None] + np.sin(r)[:, None, None] * radial)
    x1_d, x2_d = (np.einsum("nkj,nj->nk", rim, d) for rim in rims)  # (n, 90) each
    x1_x2 = np.einsum("nkj,nmj->nkm", *rims)  # (n, 90, 90)
    best = np.full(n, -np.inf)  # the largest cosine over the samples
    for w in lam:
        dot = w * x1_d[:, :, None] + (1 - w) * x2_d[:, None, :]
        norm = np.sqrt(w * w + (1 - w) ** 2 + 2 * w * (1 - w) * x1_x2)
        best = np.maximum(best, (dot / norm).max(axis=(1, 2)))
    inside = cones_intersect(d, a, b, ha, hb)
    oracle = np.where(inside, 0.0, np.arccos(np.clip(best, -1, 1)))
    outside = oracle > 0
    assert outside.sum() > 50
    assert np.all(gap[~outside] <= 0.0)
    # A lower bound, and a tight one (the oracle over-estimates by its grid spacing) up to
    # a right angle, where the sine of the distance saturates.
    assert np.all(gap[outside] <= oracle[outside] + 1e-9)
    assert np.all(gap[outside] >= np.minimum(oracle[outside], math.pi / 2) - 0.03)


def test_apart_along_rotation_fast_path_agrees_with_dense_sampling():
    # Short rotations of offsets well clear of K: most are decided without samples.
    rng = np.random.default_rng(23)
    n = 800
    a, b, ha, hb = random_pairs(rng, n, min_gap=0.1)
    d0 = unit_vectors(rng, n) * 100.0
    u = unit_vectors(rng, n)
    angle = rng.uniform(-0.6, 0.6, n)
    ours = cones_apart_along_rotation(d0, u, angle, a, b, ha, hb, math.radians(2.0))
    dense = dense_rotation_collides(d0, u, angle, a, b, ha, hb)
    assert not (ours & dense).any()
    assert (~ours & ~dense).sum() <= 0.02 * (~dense).sum()
