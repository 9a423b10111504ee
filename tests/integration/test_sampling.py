"""Tests of probe_planner.core.sampling (octa/ico sampling of SO(3), adjacency) and of
probe_tools.sampling_quality (covering radius, spread, the §5.1 table)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from probe_common.rotations import angle_between, geodesic_angle, nearest_orientations
from probe_planner.core.errors import ConfigError, InvalidRequestError
from probe_planner.core.sampling import (
    OrientationSet,
    expected_edge_count,
    generation_levels,
    geodesic_sphere,
    orientation_graph_connected,
    sample_orientations,
)
from probe_tools.sampling_quality import (
    covering_radius,
    nearest_neighbour_angles,
    random_euler_quaternions,
    sampling_quality_table,
    sampling_spread,
)

KINDS = ("octa", "ico")
A = {"octa": 4, "ico": 10}  # V_L = a·4^L + 2
PAPER = {"octa": (349, 1620, 3240, 129), "ico": (859, 4038, 8076, 321)}
# Covering radius of the 24-element octahedral group: cos(r/2) = (2 + √2)/4, r ≈ 62.80°
# (Mackenzie's largest cubic disorientation).
OCTAHEDRAL_COVERING = 2.0 * math.acos((2.0 + math.sqrt(2.0)) / 4.0)


@pytest.fixture(scope="module")
def paper_sets() -> dict[str, OrientationSet]:
    return {kind: sample_orientations(kind, 4, math.pi / 6) for kind in KINDS}


# --------------------------------------------------------------------------- geodesic spheres


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("level", range(6))
def test_geodesic_sphere_counts_and_topology(kind, level):
    v, e, f = geodesic_sphere(kind, level)
    n_v = A[kind] * 4**level + 2
    assert v.shape == (n_v, 3)
    assert e.shape == (3 * (n_v - 2), 2)
    assert f.shape == (2 * (n_v - 2), 3)
    assert len(v) - len(e) + len(f) == 2  # Euler characteristic of the sphere
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-15)
    assert np.all(e[:, 0] < e[:, 1])
    assert np.all(np.diff(e[:, 0] * len(v) + e[:, 1]) > 0)  # sorted, unique
    # Closed 2-manifold: every edge bounds exactly two faces.
    sides = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(sides[:, 0] * len(v) + sides[:, 1], return_counts=True)
    np.testing.assert_array_equal(keys, e[:, 0] * len(v) + e[:, 1])
    assert np.all(counts == 2)
    # Outward winding.
    det = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))
    assert np.all(det > 0)
    # Uniform-ish edges: octa subdivision stretches more than ico (measured 1.56 / 1.195).
    length = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    assert length.max() / length.min() < (1.6 if kind == "octa" else 1.2)
    # No two vertices closer than the shortest edge (no degenerate duplicates).
    if len(v) <= 1100:
        d = np.linalg.norm(v[:, None] - v[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        assert d.min() >= length.min() - 1e-12


@pytest.mark.parametrize("kind, angle_deg", [("octa", 90.0), ("ico", 63.4349488)])
def test_base_neighbour_angle(kind, angle_deg):
    v, e, _ = geodesic_sphere(kind, 0)
    ang = np.degrees(np.arccos(np.einsum("ij,ij->i", v[e[:, 0]], v[e[:, 1]])))
    np.testing.assert_allclose(ang, angle_deg, atol=1e-6)


@pytest.mark.parametrize("kind", KINDS)
def test_geodesic_sphere_prefix_and_determinism(kind):
    v4, e4, f4 = geodesic_sphere(kind, 4)
    v5, _, _ = geodesic_sphere(kind, 5)
    np.testing.assert_array_equal(v5[: len(v4)], v4)  # coarse vertices keep their indices
    w4, g4, h4 = geodesic_sphere(kind, 4)
    np.testing.assert_array_equal(v4, w4)
    np.testing.assert_array_equal(e4, g4)
    np.testing.assert_array_equal(f4, h4)


def _trimesh_sphere(kind: str, level: int) -> tuple[np.ndarray, np.ndarray]:
    """Oracle: convex hull of the base vertices, subdivided by trimesh, projected each time."""
    base, _, _ = geodesic_sphere(kind, 0)
    mesh = trimesh.Trimesh(base, ConvexHull(base).simplices, process=False)
    for _ in range(level):
        mesh = mesh.subdivide()
        mesh = trimesh.Trimesh(
            mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True),
            mesh.faces,
            process=False,
        )
    return np.asarray(mesh.vertices), np.asarray(mesh.edges_unique)


def _match(ours: np.ndarray, theirs: np.ndarray, *, distinct: bool = True) -> np.ndarray:
    """Index in ``ours`` of each row of ``theirs`` (same points, any order)."""
    d = np.linalg.norm(theirs[:, None] - ours[None], axis=-1)
    idx = d.argmin(axis=1)
    assert d[np.arange(len(theirs)), idx].max() < 1e-12
    if distinct:
        assert len(np.unique(idx)) == len(theirs)
    return idx


@pytest.mark.parametrize("kind", KINDS)
def test_geodesic_sphere_matches_trimesh_subdivision(kind):
    for level in range(4):
        v, e, _ = geodesic_sphere(kind, level)
        tv, te = _trimesh_sphere(kind, level)
        idx = _match(v, tv)
        mapped = np.sort(idx[te], axis=1)
        assert set(map(tuple, mapped)) == set(map(tuple, e))


@pytest.mark.parametrize("level", [-1, 11, 2.0, True, "3"])
def test_geodesic_sphere_rejects_bad_level(level):
    with pytest.raises(ConfigError, match="level"):
        geodesic_sphere("octa", level)


def test_geodesic_sphere_rejects_bad_kind():
    with pytest.raises(ConfigError, match="'cube'"):
        geodesic_sphere("cube", 1)


# --------------------------------------------------------------------------- orientation set


@pytest.mark.parametrize("kind", KINDS)
def test_paper_counts(paper_sets, kind):
    oset = paper_sets[kind]
    m, p, directed, lines = PAPER[kind]
    assert oset.n_orientations == m
    assert len(oset.edges) == p
    assert oset.n_elementary_rotations == directed
    assert oset.n_axis_lines == lines
    assert oset.max_sampled_angle == pytest.approx(2 * math.pi / 3)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n_gen", [1, 2, 3, 5])
def test_edge_count_formula(kind, n_gen):
    oset = sample_orientations(kind, n_gen, 0.9 * math.pi / n_gen / 1.01)
    a = A[kind]
    v = [a * 4**level + 2 for level in range(n_gen)]
    e = [3 * a * 4**level for level in range(n_gen)]
    # home–gen 1, within each generation, equal axes + half-edges between generations.
    by_hand = v[0] + sum(e) + sum(v[n] + 2 * e[n] for n in range(n_gen - 1))
    assert len(oset.edges) == by_hand == expected_edge_count(kind, n_gen)
    assert oset.n_axis_lines == (a * 4 ** (n_gen - 1) + 2) // 2
    assert oset.n_orientations == 1 + sum(v)


def _rule_oracle(oset: OrientationSet) -> set[tuple[int, int]]:
    """Adjacency from the rule, with meshes built by trimesh and a dense pair enumeration."""
    n_gen = oset.generations
    finest, _, _ = geodesic_sphere(oset.kind, n_gen - 1)
    nf = len(finest)
    mesh_adj = []
    for level in range(n_gen):
        tv, te = _trimesh_sphere(oset.kind, level)
        idx = _match(finest, tv)  # trimesh vertices as indices of the finest mesh
        adj = np.zeros((nf, nf), dtype=bool)
        adj[idx[te[:, 0]], idx[te[:, 1]]] = True
        mesh_adj.append(adj | adj.T)
    # Generating axes identified by coordinates, not by the module's axis_index.
    ax = np.full(oset.n_orientations, -1)
    ax[1:] = _match(finest, oset.axis[1:], distinct=False)
    g = oset.generation
    i, j = np.triu_indices(oset.n_orientations, k=1)
    gi, gj = g[i], g[j]
    lo, hi = np.minimum(gi, gj), np.maximum(gi, gj)
    ai, aj = ax[i], ax[j]
    on_mesh = np.zeros(len(i), dtype=bool)
    for n in range(1, n_gen + 1):
        sel = hi == n
        on_mesh[sel] = mesh_adj[n - 1][ai[sel], aj[sel]]
    adjacent = (
        ((lo == 0) & (hi == 1))
        | ((lo == hi) & (lo >= 1) & on_mesh)
        | ((hi == lo + 1) & (lo >= 1) & ((ai == aj) | on_mesh))
    )
    return set(zip(i[adjacent].tolist(), j[adjacent].tolist(), strict=True))


@pytest.mark.parametrize("kind, n_gen", [("octa", 4), ("ico", 3)])
def test_adjacency_matches_rule_oracle(kind, n_gen):
    oset = sample_orientations(kind, n_gen, math.pi / 6)
    assert set(map(tuple, oset.edges.tolist())) == _rule_oracle(oset)


def _capped_rule_oracle(oset: OrientationSet) -> set[tuple[int, int]]:
    """Adjacency of a capped and/or half-turn-shell sampling, from the rule, independently.

    Every (generation, axis) pair is a sample before merging; the rule is applied to those
    with trimesh-built meshes; then each is mapped to the set's sample of the same
    orientation (geodesic angle < 1e-9) and the edges are collected without self-loops.
    """
    levels = generation_levels(oset.generations, oset.max_level)
    finest, _, _ = geodesic_sphere(oset.kind, max(levels))
    meshes = []
    for level in range(max(levels) + 1):
        tv, te = _trimesh_sphere(oset.kind, level)
        idx = _match(finest, tv)
        meshes.append((idx, {tuple(sorted(e)) for e in idx[te].tolist()}))
    raw = [(0, -1)] + [
        (n, int(v)) for n, level in enumerate(levels, start=1) for v in meshes[level][0]
    ]
    rotvec = np.array([finest[v] * n * oset.theta_samp if n else np.zeros(3) for n, v in raw])
    to_sample = np.argmin(
        geodesic_angle(Rotation.from_rotvec(rotvec).as_quat()[:, None], oset.quaternions[None]),
        axis=1,
    )
    assert (
        geodesic_angle(Rotation.from_rotvec(rotvec).as_quat(), oset.quaternions[to_sample]).max()
        < 1e-9
    )
    edges = set()
    for a, (na, va) in enumerate(raw):
        for b, (nb, vb) in enumerate(raw):
            if not na <= nb or a == b:
                continue
            if na == 0:
                adjacent = nb == 1
            elif nb == na:
                adjacent = (min(va, vb), max(va, vb)) in meshes[levels[na - 1]][1]
            elif nb == na + 1:
                adjacent = va == vb or (min(va, vb), max(va, vb)) in meshes[levels[nb - 1]][1]
            else:
                adjacent = False
            i, j = sorted((int(to_sample[a]), int(to_sample[b])))
            if adjacent and i != j:
                edges.add((i, j))
    return edges


@pytest.mark.parametrize(
    "kind, n_gen, theta, max_level",
    [
        ("octa", 6, math.pi / 6, 3),  # the default: paper N = 4 plus two shells, to π
        ("octa", 5, math.pi / 5, 2),  # a half-turn shell on a capped coarser mesh
        ("ico", 4, math.pi / 4, 2),
        ("octa", 3, math.pi / 4, 1),  # capped, not reaching π
    ],
)
def test_capped_adjacency_matches_rule_oracle(kind, n_gen, theta, max_level):
    oset = sample_orientations(kind, n_gen, theta, max_level)
    assert set(map(tuple, oset.edges.tolist())) == _capped_rule_oracle(oset)
    assert orientation_graph_connected(oset)
    # Each stored rotation joins its edge's ends.
    r = Rotation.from_rotvec(oset.edge_axis_world * oset.edge_angle[:, None])
    ends = r * oset.rotations[oset.edges[:, 0]]
    assert geodesic_angle(ends.as_quat(), oset.quaternions[oset.edges[:, 1]]).max() < 1e-12


def test_uncapped_and_capped_agree_up_to_the_cap():
    for kind in KINDS:
        a = sample_orientations(kind, 4, math.pi / 6)
        b = sample_orientations(kind, 4, math.pi / 6, max_level=3)
        np.testing.assert_array_equal(a.edges, b.edges)
        np.testing.assert_array_equal(a.quaternions, b.quaternions)
    assert generation_levels(6, 3) == (0, 1, 2, 3, 3, 3)
    assert generation_levels(4, None) == (0, 1, 2, 3)


@pytest.mark.parametrize(
    "kind, n_gen, theta, m, p, cover_deg",
    [
        ("octa", 6, math.pi / 6, 736, 6360, 37),
        ("ico", 6, math.pi / 6, 1822, 15882, 37),
        ("octa", 8, math.pi / 8, 1252, 11484, 28),  # the default (PlannerParams)
    ],
)
def test_half_turn_shell_covers_so3(kind, n_gen, theta, m, p, cover_deg):
    oset = sample_orientations(kind, n_gen, theta, max_level=3)
    assert oset.covers_so3
    assert (oset.n_orientations, len(oset.edges)) == (m, p)
    # No orientation twice: rot(u, π) and rot(−u, π) were merged.
    nn = nearest_neighbour_angles(oset)
    assert nn.min() > math.radians(10)
    half_turns = oset.generation == n_gen
    assert np.allclose(Rotation.from_quat(oset.quaternions[half_turns]).magnitude(), math.pi)
    # Every orientation is near a sample: the ball of the samples is all of SO(3).
    full = covering_radius(oset, np.random.default_rng(4), 20_000)
    ball = covering_radius(oset, np.random.default_rng(4), 20_000, max_angle=math.pi)
    assert full == ball < math.radians(cover_deg)
    # Brute-force check of the estimate on probes it did not use.
    q = Rotation.random(20_000, rng=np.random.default_rng(9)).as_quat()
    worst = 2 * np.arccos(np.clip(np.abs(q @ oset.quaternions.T).max(axis=1).min(), 0, 1))
    assert worst <= full + 1e-9


@pytest.mark.parametrize("kind", KINDS)
def test_samples_follow_eq14(paper_sets, kind):
    oset = paper_sets[kind]
    g = oset.generation
    assert g[0] == 0 and np.all(g[1:] >= 1)
    assert np.all(np.diff(g) >= 0)
    np.testing.assert_array_equal(oset.axis[0], 0.0)
    np.testing.assert_allclose(np.linalg.norm(oset.axis[1:], axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(oset.matrices[0], np.eye(3), atol=0)
    expected = Rotation.from_rotvec(oset.axis * (g * oset.theta_samp)[:, None]).as_matrix()
    np.testing.assert_allclose(oset.matrices, expected, atol=1e-15)
    np.testing.assert_allclose(
        Rotation.from_quat(oset.quaternions).as_matrix(), oset.matrices, atol=1e-15
    )
    np.testing.assert_allclose(oset.rotations.as_matrix(), oset.matrices, atol=1e-15)
    assert np.all(oset.quaternions[:, 3] >= 0)
    # Generation n uses the n−1 times subdivided mesh as axes.
    for n in range(1, 5):
        v, _, _ = geodesic_sphere(kind, n - 1)
        np.testing.assert_array_equal(oset.axis[g == n], v)
        np.testing.assert_array_equal(oset.axis_index[g == n], np.arange(len(v)))
    # Distinct samples.
    assert nearest_neighbour_angles(oset.quaternions).min() > 0.2


@pytest.mark.parametrize("kind", KINDS)
def test_edge_rotations_reproduce_targets(paper_sets, kind):
    oset = paper_sets[kind]
    i, j = oset.edges.T
    step = Rotation.from_rotvec(oset.edge_axis_world * oset.edge_angle[:, None]).as_matrix()
    np.testing.assert_allclose(step @ oset.matrices[i], oset.matrices[j], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(oset.edge_axis_world, axis=1), 1.0, atol=1e-14)
    # Independent closed form: for R_i = rot(u, α), R_j = rot(v, β),
    # cos(ω/2) = |cos(α/2)cos(β/2) + sin(α/2)sin(β/2) u·v|.
    alpha = oset.generation * oset.theta_samp
    ca, sa = np.cos(alpha / 2), np.sin(alpha / 2)
    c = ca[i] * ca[j] + sa[i] * sa[j] * np.einsum("ij,ij->i", oset.axis[i], oset.axis[j])
    np.testing.assert_allclose(oset.edge_angle, 2 * np.arccos(np.abs(c)), atol=1e-7)
    assert np.all(oset.edge_angle > 0.2)
    assert np.all(oset.edge_angle <= math.pi)
    # Measured bounds (octa 57.9°, ico 37.6°): elementary rotations stay small.
    assert oset.edge_angle.max() < math.radians(60.0 if kind == "octa" else 40.0)
    # Home→gen-1 and equal-axis edges between generations are θ_samp about the generating axis.
    same_axis = (oset.generation[i] == 0) | (oset.axis_index[i] == oset.axis_index[j])
    v = [A[kind] * 4**level + 2 for level in range(4)]
    assert same_axis.sum() == v[0] + sum(v[:3])  # home–gen 1, then V_{n−1} between n and n+1
    np.testing.assert_allclose(oset.edge_angle[same_axis], oset.theta_samp, atol=1e-12)
    np.testing.assert_allclose(oset.edge_axis_world[same_axis], oset.axis[j[same_axis]], atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_adjacency_structure(paper_sets, kind):
    oset = paper_sets[kind]
    e = oset.edges
    assert np.all(e[:, 0] < e[:, 1])
    assert len(np.unique(e, axis=0)) == len(e)
    lists = oset.adjacency_lists()
    assert len(lists) == oset.n_orientations
    assert sum(len(nb) for nb in lists) == oset.n_elementary_rotations
    for a, nb in enumerate(lists):
        for b in nb[:3]:
            assert a in lists[b]  # symmetric
    gen1 = np.flatnonzero(oset.generation == 1)
    np.testing.assert_array_equal(lists[0], gen1)  # home ↔ exactly generation 1
    # Only consecutive or equal generations are linked.
    assert np.abs(np.diff(oset.generation[e], axis=1)).max() == 1
    assert orientation_graph_connected(oset)


def test_disconnected_graph_detected(paper_sets):
    oset = paper_sets["octa"]
    cut = oset.edges[oset.edges[:, 0] != 0]
    broken = dataclasses.replace(oset, edges=cut)
    assert not orientation_graph_connected(broken)


def test_orientation_set_is_read_only(paper_sets):
    oset = paper_sets["octa"]
    with pytest.raises(ValueError, match="read-only"):
        oset.quaternions[0, 0] = 1.0
    with pytest.raises(AttributeError):
        oset.kind = "ico"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"kind": "cube"}, "'cube'"),
        ({"generations": 0}, "generations"),
        ({"generations": 9}, "generations"),
        ({"generations": 2.0}, "generations"),
        ({"theta_samp": 0.0}, "theta_samp"),
        ({"theta_samp": -0.1}, "theta_samp"),
        ({"theta_samp": float("nan")}, "theta_samp"),
        ({"theta_samp": "abc"}, "theta_samp"),
        ({"generations": 7}, "≤ π"),
        ({"generations": 4, "theta_samp": math.pi / 4 + 1e-6}, "≤ π"),
        ({"max_level": -1}, "max_level"),
        ({"max_level": 2.0}, "max_level"),
    ],
)
def test_sample_orientations_rejects_bad_input(kwargs, match):
    args = {"kind": "octa", "generations": 4, "theta_samp": math.pi / 6, **kwargs}
    with pytest.raises(ConfigError, match=match):
        sample_orientations(**args)


# --------------------------------------------------------------------------- distances


def test_geodesic_angle_matches_scipy():
    rng = np.random.default_rng(3)
    ra = Rotation.random(500, rng=rng)
    # Mix in pairs very close together and pairs near π apart.
    small = Rotation.from_rotvec(rng.normal(size=(500, 3)) * 1e-7)
    axis = rng.normal(size=(500, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    near_pi = Rotation.from_rotvec(axis * (math.pi - 1e-6))
    for rb in (Rotation.random(500, rng=rng), small * ra, near_pi * ra):
        expected = (ra.inv() * rb).magnitude()
        got = geodesic_angle(ra.as_quat(), rb.as_quat())
        np.testing.assert_allclose(got, expected, atol=1e-12, rtol=1e-7)
        # q and −q are the same orientation.
        np.testing.assert_allclose(geodesic_angle(ra.as_quat(), -rb.as_quat()), got, atol=1e-12)
        # The unchecked form normalises its inputs, as scipy does.
        unnormalised = angle_between(3.0 * ra.as_quat(), -0.25 * rb.as_quat())
        np.testing.assert_allclose(unnormalised, expected, atol=1e-12, rtol=1e-7)
        assert float(angle_between(ra.as_quat()[0], rb.as_quat()[0])) == pytest.approx(
            expected[0], abs=1e-12
        )
    # Broadcasting (1, 4) against (n, 4) and (...) shapes.
    q = ra.as_quat()
    assert geodesic_angle(q[:1], q).shape == (500,)
    assert geodesic_angle(q.reshape(20, 25, 4), q.reshape(20, 25, 4)).shape == (20, 25)
    np.testing.assert_allclose(geodesic_angle(q, q), 0.0, atol=1e-15)


@pytest.mark.parametrize(
    "bad, match",
    [
        ([1.0, 0.0, 0.0], r"\(\.\.\., 4\)"),
        ([0.0, 0.0, 0.0, 2.0], "norm 2.0"),
        ([np.nan, 0.0, 0.0, 1.0], "NaN"),
    ],
)
def test_geodesic_angle_rejects_bad_quaternions(bad, match):
    with pytest.raises(InvalidRequestError, match=match):
        geodesic_angle(bad, [0.0, 0.0, 0.0, 1.0])


def test_nearest_orientations_vs_brute_force(paper_sets):
    rng = np.random.default_rng(5)
    oset = paper_sets["ico"]
    for q in Rotation.random(20, rng=rng):
        idx, ang = nearest_orientations(q.as_quat(), oset, k=7)
        brute = (q.inv() * oset.rotations).magnitude()
        order = np.argsort(brute, kind="stable")[:7]
        np.testing.assert_array_equal(idx, order)
        np.testing.assert_allclose(ang, brute[order], atol=1e-12)
    idx, ang = nearest_orientations(oset.quaternions[10], oset, k=1)
    assert idx[0] == 10 and ang[0] == pytest.approx(0.0, abs=1e-12)
    # Accepts a raw quaternion array too.
    idx2, _ = nearest_orientations(oset.quaternions[10], np.asarray(oset.quaternions), k=3)
    assert idx2[0] == 10
    with pytest.raises(InvalidRequestError, match="k must"):
        nearest_orientations(oset.quaternions[0], oset, k=0)
    with pytest.raises(InvalidRequestError, match="k must"):
        nearest_orientations(oset.quaternions[0], oset, k=oset.n_orientations + 1)
    with pytest.raises(InvalidRequestError, match=r"shape \(4,\)"):
        nearest_orientations(oset.quaternions[:2], oset, k=1)


def test_nearest_neighbour_angles_vs_brute_force():
    rng = np.random.default_rng(8)
    r = Rotation.random(300, rng=rng)
    mags = np.array([(r[i].inv() * r).magnitude() for i in range(len(r))])
    np.fill_diagonal(mags, np.inf)
    np.testing.assert_allclose(nearest_neighbour_angles(r.as_quat()), mags.min(axis=1), atol=1e-12)
    with pytest.raises(InvalidRequestError, match="at least 2"):
        nearest_neighbour_angles(r.as_quat()[:1])


# --------------------------------------------------------------------------- covering radius


def test_covering_radius_octahedral_group():
    group = Rotation.create_group("O").as_quat()
    est = covering_radius(group, np.random.default_rng(11), 5000)
    assert est <= OCTAHEDRAL_COVERING + 1e-12  # an estimate from below
    assert est == pytest.approx(OCTAHEDRAL_COVERING, abs=1e-6)
    # Brute-force oracle: a dense random probe without refinement never beats the estimate,
    # and the refinement closes the gap it leaves.
    probes = Rotation.random(400_000, rng=np.random.default_rng(12)).as_quat()
    dense = 2 * np.arccos(np.abs(probes @ group.T).max(axis=1).min())
    assert dense <= est + 1e-12
    assert est - dense < 0.01
    raw = covering_radius(group, np.random.default_rng(11), 5000, n_refine=0)
    assert raw < est - 1e-4  # the refinement is what makes it tight


def test_covering_radius_of_single_sample():
    home = np.array([[0.0, 0.0, 0.0, 1.0]])
    # Whole SO(3): the farthest orientation is any half-turn.
    assert covering_radius(home, np.random.default_rng(1), 2000) == pytest.approx(math.pi, abs=1e-5)
    # Ball of angle ≤ r around I: its boundary is at r.
    for r in (0.3, 2 * math.pi / 3):
        est = covering_radius(home, np.random.default_rng(2), 2000, max_angle=r)
        assert r - 1e-6 <= est <= r + 1e-12


def test_covering_radius_of_paper_octa(paper_sets):
    oset = paper_sets["octa"]
    full = covering_radius(oset, np.random.default_rng(4), 20_000)
    ball = covering_radius(oset, np.random.default_rng(4), 20_000, max_angle=oset.max_sampled_angle)
    # Reference values from 10⁶ probes and 256 refined (docs/sampling.md).
    assert full == pytest.approx(1.0989345, abs=1e-4)
    assert ball == pytest.approx(0.6251051, abs=1e-4)
    # Outside the ball the nearest sample is at least (π − N·θ_samp) away for a half-turn.
    assert full >= math.pi - oset.max_sampled_angle
    # An oracle probe: nearest distance of random probes is never above the estimate.
    q = Rotation.random(50_000, rng=np.random.default_rng(9)).as_quat()
    worst = 2 * np.arccos(np.abs(q @ oset.quaternions.T).max(axis=1).min())
    assert worst <= full + 1e-12


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"rng": None}, "Generator"),
        ({"n_probe": 0}, "n_probe"),
        ({"n_refine": -1}, "n_refine"),
        ({"max_angle": 4.0}, "max_angle"),
        ({"max_angle": 0.0}, "max_angle"),
    ],
)
def test_covering_radius_rejects_bad_input(kwargs, match):
    args = {"oset": np.array([[0.0, 0.0, 0.0, 1.0]]), "rng": np.random.default_rng(0), **kwargs}
    with pytest.raises(InvalidRequestError, match=match):
        covering_radius(**args)


# --------------------------------------------------------------------------- sampling quality


def test_random_euler_is_not_haar():
    # Haar rotations have cos β (β = angle between R e_z and e_z) uniform in [−1, 1]; uniform
    # Euler angles have β uniform in [0, π], so they crowd the poles: P(|cos β| > 0.9) is
    # 0.1 for Haar but 2·arccos(0.9)/π ≈ 0.287 for uniform Euler angles.
    n = 100_000
    r_e = Rotation.from_quat(random_euler_quaternions(n, np.random.default_rng(0)))
    r_h = Rotation.random(n, rng=np.random.default_rng(0))
    pole_e = np.mean(np.abs(r_e.as_matrix()[:, 2, 2]) > 0.9)
    pole_h = np.mean(np.abs(r_h.as_matrix()[:, 2, 2]) > 0.9)
    assert pole_h == pytest.approx(0.1, abs=0.005)
    assert pole_e == pytest.approx(2 * math.acos(0.9) / math.pi, abs=0.005)


def test_sampling_spread_and_quality_table(paper_sets):
    spread = sampling_spread(paper_sets["octa"].quaternions)
    assert spread["n_samples"] == 349
    assert spread["nn_cv"] == pytest.approx(spread["nn_std"] / spread["nn_mean"])
    assert spread["nn_min"] <= spread["nn_mean"] <= spread["nn_max"]

    table = sampling_quality_table(np.random.default_rng(0))
    by = {(row["sampler"], row["n_samples"]): row for row in table}
    assert set(by) == {
        ("octa", 349), ("ico", 859),
        ("random-euler", 349), ("random-quaternion", 349),
        ("random-euler", 859), ("random-quaternion", 859),
    }  # fmt: skip
    # The paper's "0.15" is reproduced by the std of the elementary-rotation angles.
    assert by["octa", 349]["edge_std"] == pytest.approx(0.15, abs=0.01)
    assert by["ico", 859]["edge_std"] == pytest.approx(0.15, abs=0.01)
    assert by["octa", 349]["n_elementary_rotations"] == 3240
    # Geodesic sets are more homogeneous than random ones of the same size.
    for kind, m in (("octa", 349), ("ico", 859)):
        for rnd in ("random-euler", "random-quaternion"):
            assert by[kind, m]["nn_cv"] < by[rnd, m]["nn_cv"]
            assert by[kind, m]["nn_min"] > 2 * by[rnd, m]["nn_min"]
    with pytest.raises(InvalidRequestError, match="Generator"):
        sampling_quality_table(None)
