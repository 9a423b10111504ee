"""Contact sampling against brute-force oracles on the bundled objects and simple solids."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.distance import pdist
from shapely.geometry import box

from probe_planner.core.contacts import (
    DEFAULT_MAX_REGION_SHARE,
    DEFAULT_N_CONTACTS,
    DEFAULT_SHARP_ANGLE,
    SUPPORT_TOL_FRACTION,
    ContactSet,
    sample_contacts,
    support_function,
)
from probe_planner.core.errors import InvalidRequestError
from probe_planner.core.mesh import load_object
from probe_planner.core.objects import bundled_object_names, load_bundled
from probe_planner.core.solids import extrude, finish_mesh

NAMES = bundled_object_names()


@pytest.fixture(scope="module")
def objects():
    return {name: load_bundled(name) for name in NAMES}


@pytest.fixture(scope="module")
def default_contacts(objects):
    return {
        name: sample_contacts(obj, None, np.random.default_rng(0)) for name, obj in objects.items()
    }


def _solid(tmp_path, mesh: trimesh.Trimesh, name: str):
    path = tmp_path / f"{name}.ply"
    path.write_bytes(mesh.export(file_type="ply"))
    return load_object(path)


# --- brute-force oracles ---------------------------------------------------------------


def _tangent_slack(obj, contacts) -> np.ndarray:
    """max over ALL mesh vertices of n·(v − p), per contact [µm]."""
    v = np.asarray(obj.vertices)
    return np.max(
        contacts.normals @ v.T - np.sum(contacts.normals * contacts.points, 1)[:, None], 1
    )


def _clearance_edges(obj, sharp_angle=DEFAULT_SHARP_ANGLE) -> np.ndarray:
    """Edges to keep clear of, recomputed from scratch: sharp, or bounding the support.

    A face is supporting when its plane has every mesh vertex on its inner side.
    """
    mesh = obj.mesh
    v = np.asarray(mesh.vertices)
    tri = v[np.asarray(mesh.faces)]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    slack = np.max(normal @ v.T - np.sum(normal * tri[:, 0], 1)[:, None], 1)
    supporting = slack <= SUPPORT_TOL_FRACTION * obj.radius
    # Pair up the two faces of each undirected edge.
    f = np.asarray(mesh.faces)
    edges = np.sort(np.stack([f, np.roll(f, -1, 1)], -1).reshape(-1, 2), 1)
    owner = np.repeat(np.arange(len(f)), 3)
    order = np.lexsort(edges.T[::-1])
    edges, owner = edges[order], owner[order]
    assert np.all(edges[0::2] == edges[1::2]), "mesh must be closed and manifold"
    a, b = owner[0::2], owner[1::2]
    angle = np.arccos(np.clip(np.sum(normal[a] * normal[b], 1), -1, 1))
    keep = (angle > sharp_angle) | (supporting[a] != supporting[b])
    return v[edges[0::2][keep]]


def _distance_to_segments(points, segments) -> np.ndarray:
    """(n, e) distances, brute force."""
    a, b = segments[None, :, 0], segments[None, :, 1]
    p = points[:, None, :]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.sum(ab * ab, -1), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


# --- bundled objects -------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_default_count(name, default_contacts):
    contacts = default_contacts[name]
    assert contacts.n >= 40
    assert contacts.n == DEFAULT_N_CONTACTS  # these objects host the full default
    assert contacts.shortfall == 0
    np.testing.assert_array_equal(contacts.ids, np.arange(1, contacts.n + 1))


@pytest.mark.parametrize("name", NAMES)
def test_tangent_plane_does_not_cut_object(name, objects, default_contacts):
    obj, contacts = objects[name], default_contacts[name]
    assert np.all(_tangent_slack(obj, contacts) <= SUPPORT_TOL_FRACTION * obj.radius)


@pytest.mark.parametrize("name", NAMES)
def test_min_spacing(name, default_contacts):
    contacts = default_contacts[name]
    assert contacts.min_spacing > 0
    assert pdist(contacts.points).min() >= contacts.min_spacing * (1 - 1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_edge_clearance(name, objects, default_contacts):
    obj, contacts = objects[name], default_contacts[name]
    segments = _clearance_edges(obj)
    assert len(segments) > 50
    d = _distance_to_segments(contacts.points, segments)
    assert d.min() >= contacts.edge_clearance * (1 - 1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_points_on_faces_and_normals_outward(name, objects, default_contacts):
    obj, contacts = objects[name], default_contacts[name]
    mesh = obj.mesh
    np.testing.assert_allclose(np.linalg.norm(contacts.normals, axis=1), 1.0, atol=1e-12)
    # Each point lies on its reported triangle, and the normal is that face's normal.
    tri = mesh.triangles[contacts.face_index]
    bary = trimesh.triangles.points_to_barycentric(tri, contacts.points)
    assert np.all(bary >= -1e-6)
    fn = mesh.face_normals[contacts.face_index]
    plane_dist = np.abs(np.sum((contacts.points - tri[:, 0]) * fn, 1))
    assert plane_dist.max() < 1e-3 * obj.radius
    assert np.all(np.sum(fn * contacts.normals, 1) > math.cos(math.radians(1)))
    # Outward: a small step along the normal leaves the solid, one against it enters.
    eps = 0.01 * obj.radius
    assert not mesh.contains(contacts.points + eps * contacts.normals).any()
    assert mesh.contains(contacts.points - eps * contacts.normals).all()


@pytest.mark.parametrize("name", NAMES)
def test_spread_over_all_sides(name, default_contacts):
    contacts = default_contacts[name]
    n = contacts.normals
    for axis in np.vstack([np.eye(3), -np.eye(3)]):
        assert np.max(n @ axis) >= 0.5, f"no contact facing {axis}"
    assert np.min(n @ n.T) < -0.95  # opposing normals exist
    assert set(contacts.kind.tolist()) == {"flat", "curved"}
    # No region (e.g. the largest face) takes more than its capped share.
    cap = math.ceil(DEFAULT_MAX_REGION_SHARE * contacts.n_target)
    assert np.bincount(contacts.region).max() <= cap
    assert len(np.unique(contacts.region)) >= 6


@pytest.mark.parametrize("name", NAMES)
def test_deterministic_for_a_seed(name, objects, default_contacts):
    again = sample_contacts(objects[name], None, np.random.default_rng(0))
    ref = default_contacts[name]
    np.testing.assert_array_equal(again.points, ref.points)
    np.testing.assert_array_equal(again.normals, ref.normals)
    np.testing.assert_array_equal(again.face_index, ref.face_index)
    other = sample_contacts(objects[name], None, np.random.default_rng(1))
    curved = other.kind == "curved"
    assert curved.any()
    assert not np.array_equal(other.points, ref.points)


def test_more_than_the_object_can_host(objects):
    obj = objects["lpart"]
    contacts = sample_contacts(obj, 1000, np.random.default_rng(3))
    assert 44 < contacts.n < 1000
    assert contacts.shortfall == 1000 - contacts.n
    assert pdist(contacts.points).min() >= contacts.min_spacing * (1 - 1e-12)
    assert np.all(_tangent_slack(obj, contacts) <= SUPPORT_TOL_FRACTION * obj.radius)
    d = _distance_to_segments(contacts.points, _clearance_edges(obj))
    assert d.min() >= contacts.edge_clearance * (1 - 1e-9)


def test_larger_spacing_gives_fewer_points(objects):
    obj = objects["bracket"]
    wide = sample_contacts(obj, None, np.random.default_rng(0), min_spacing=0.5 * obj.radius)
    assert wide.n < DEFAULT_N_CONTACTS
    assert pdist(wide.points).min() >= 0.5 * obj.radius * (1 - 1e-12)


def test_few_points_cover_distinct_directions(objects):
    contacts = sample_contacts(objects["bracket"], 7, np.random.default_rng(0))
    assert contacts.n == 7
    # Seven regions, one point each: the first points go to distinct regions.
    assert len(np.unique(contacts.region)) == 7


# --- simple solids with known answers --------------------------------------------------


def test_cube_grid_points(tmp_path):
    obj = _solid(tmp_path, trimesh.creation.box((100.0, 100.0, 100.0)), "cube")
    # One point per face: the grid point at the face centre (grid runs through centroid).
    six = sample_contacts(obj, 6, np.random.default_rng(0), min_spacing=20.0, edge_clearance=10.0)
    assert six.n == 6
    assert set(six.kind.tolist()) == {"flat"}
    np.testing.assert_allclose(np.abs(six.points).max(axis=1), 50.0, atol=1e-9)
    np.testing.assert_allclose(np.sort(np.abs(six.points), axis=1)[:, :2], 0.0, atol=1e-9)
    np.testing.assert_allclose(six.normals, six.points / 50.0, atol=1e-12)

    full = sample_contacts(obj, 44, np.random.default_rng(0), min_spacing=20.0, edge_clearance=10.0)
    assert full.n == 44
    counts = np.bincount(full.region)
    assert counts.max() - counts.min() <= 1  # equal faces, equal shares
    # Regular grid: in-plane coordinates are multiples of the 20 µm step from the centre.
    for r in np.unique(full.region):
        p = full.points[full.region == r]
        n = full.normals[full.region == r][0]
        in_plane = p[:, np.abs(n) < 0.5]
        np.testing.assert_allclose(in_plane / 20.0, np.round(in_plane / 20.0), atol=1e-9)
        assert np.abs(in_plane).max() <= 40.0 + 1e-9  # 10 µm clear of the cube's edges


def test_sphere_is_all_curved(tmp_path):
    obj = _solid(tmp_path, trimesh.creation.icosphere(subdivisions=3, radius=100.0), "sphere")
    contacts = sample_contacts(obj, 30, np.random.default_rng(5))
    assert contacts.n == 30
    assert set(contacts.kind.tolist()) == {"curved"}
    assert np.all(_tangent_slack(obj, contacts) <= SUPPORT_TOL_FRACTION * obj.radius)
    # Normals of a sphere point away from its centre.
    radial = contacts.points / np.linalg.norm(contacts.points, axis=1, keepdims=True)
    assert np.min(np.sum(radial * contacts.normals, 1)) > math.cos(math.radians(10))


def _inside_probe_union_cone(obj, contacts, margin: float) -> np.ndarray:
    """Brute force over every vertex: per contact, is any vertex strictly inside the cone
    of half-angle 90° − Δφ about its normal (where every accessible probe lies)?"""
    vertices = np.asarray(obj.mesh.vertices)
    d = vertices[None, :, :] - contacts.points[:, None, :]  # (n, V, 3)
    height = np.einsum("nvk,nk->nv", d, contacts.normals)
    return np.any(height > np.linalg.norm(d, axis=2) * math.sin(margin) + 1e-9, axis=1)


def test_a_noisy_scan_keeps_contacts_and_no_probe_touches_it_elsewhere(tmp_path, monkeypatch):
    # A box tessellated as a scan is (12 µm edges), with a scanner's vertex noise (σ 0.03 µm):
    # the noise cuts every tangent plane by a few tens of nm. Within a few nm (1e-5 R, the
    # old tolerance) at most one contact was left; within τ = 1e-3 R there are, and no vertex
    # anywhere lies in the cone that holds every accessible probe (brute force).
    import probe_planner.core.contacts as contacts_module

    box = trimesh.creation.box((300.0, 200.0, 100.0))
    vertices, faces = trimesh.remesh.subdivide_to_size(box.vertices, box.faces, max_edge=12.0)
    rng = np.random.default_rng(3)
    vertices = vertices + rng.normal(0.0, 0.03, vertices.shape)
    obj = _solid(tmp_path, trimesh.Trimesh(vertices, faces), "noisy")
    spacing = 0.1 * obj.radius  # the default, without its finer steps (not the matter here)
    contacts = sample_contacts(obj, 30, np.random.default_rng(5), min_spacing=spacing)
    assert contacts.n >= 10
    slack = _tangent_slack(obj, contacts)
    assert np.all(slack <= SUPPORT_TOL_FRACTION * obj.radius)
    assert np.mean(slack > 1e-5 * obj.radius) > 0.5  # most cut by more than the old tolerance
    assert not _inside_probe_union_cone(obj, contacts, math.pi / 20).any()
    wide = sample_contacts(
        obj, 30, np.random.default_rng(5), min_spacing=spacing, probe_margin=math.radians(20)
    )
    assert not _inside_probe_union_cone(obj, wide, math.radians(20)).any()
    monkeypatch.setattr(contacts_module, "SUPPORT_TOL_FRACTION", 1e-5)
    assert sample_contacts(obj, 30, np.random.default_rng(5), min_spacing=spacing).n <= 1


def test_the_probe_cone_check_against_brute_force():
    # Points on z = 0 with normal +z; vertices of a rough surface around them, heights
    # within τ: a vertex is inside the cone of every accessible probe when its elevation
    # above the plane, seen from the point, exceeds Δφ.
    from probe_planner.core.contacts import _ProbeConeCheck

    rng = np.random.default_rng(8)
    tau, margin = 0.2, math.pi / 20
    vertices = np.column_stack(
        [rng.uniform(-5, 5, 200), rng.uniform(-5, 5, 200), rng.uniform(-tau, tau, 200)]
    )
    points = np.column_stack([rng.uniform(-4, 4, 300), rng.uniform(-4, 4, 300), np.zeros(300)])
    normals = np.tile([0.0, 0.0, 1.0], (300, 1))
    clear = _ProbeConeCheck(vertices, tau, margin).clear(points, normals)
    d = vertices[None, :, :] - points[:, None, :]
    elevation = np.arctan2(d[..., 2], np.linalg.norm(d[..., :2], axis=2))
    brute = ~np.any(elevation > margin + 1e-9, axis=1)
    np.testing.assert_array_equal(clear, brute)
    assert 0 < clear.sum() < len(clear)  # both answers occur


def test_concave_faces_are_never_contacts(tmp_path):
    # A block with a slot: the slot's floor and walls are cut by their tangent planes.
    block = trimesh.creation.box((200.0, 100.0, 100.0))
    slot = trimesh.creation.box((60.0, 120.0, 60.0))
    slot.apply_translation([0.0, 0.0, 50.0])
    obj = _solid(tmp_path, trimesh.boolean.difference([block, slot], engine="manifold"), "slot")
    contacts = sample_contacts(obj, 200, np.random.default_rng(0), min_spacing=15.0)
    assert contacts.n > 30
    # Slot floor (z = 20) and walls (|x| = 30), in the mesh file's coordinates.
    p = contacts.points + obj.center_mesh
    in_slot = (np.abs(p[:, 0]) <= 30.0 + 1e-9) & (p[:, 2] >= 20.0 - 1e-9)
    assert not in_slot.any()
    assert np.all(_tangent_slack(obj, contacts) <= SUPPORT_TOL_FRACTION * obj.radius)
    # The two top faces beside the slot do carry contacts.
    assert np.any(np.isclose(p[:, 2], 50.0) & (np.abs(p[:, 0]) > 30.0))


def _synthetic(kind: str) -> trimesh.Trimesh:
    if kind == "coarse_cylinder":  # 22.5° creases: every side facet is a flat region
        return trimesh.creation.cylinder(radius=100.0, height=150.0, sections=16)
    if kind == "fine_cylinder":  # 0.36° facets chain below flat_tolerance: still curved
        return trimesh.creation.cylinder(radius=100.0, height=150.0, sections=1000)
    if kind == "annulus":
        return trimesh.creation.annulus(r_min=40.0, r_max=120.0, height=60.0, sections=128)
    if kind == "capsule":
        return trimesh.creation.capsule(height=200.0, radius=60.0, count=[32, 32])
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["coarse_cylinder", "fine_cylinder", "annulus", "capsule"])
def test_oracles_on_synthetic_solids(tmp_path, kind):
    obj = _solid(tmp_path, _synthetic(kind), kind)
    contacts = sample_contacts(obj, None, np.random.default_rng(11))
    assert contacts.n == DEFAULT_N_CONTACTS
    assert np.all(_tangent_slack(obj, contacts) <= SUPPORT_TOL_FRACTION * obj.radius)
    assert pdist(contacts.points).min() >= contacts.min_spacing * (1 - 1e-12)
    segments = _clearance_edges(obj)
    if len(segments):
        d = _distance_to_segments(contacts.points, segments)
        assert d.min() >= contacts.edge_clearance * (1 - 1e-9)
    eps = 0.01 * obj.radius
    assert not obj.mesh.contains(contacts.points + eps * contacts.normals).any()
    assert obj.mesh.contains(contacts.points - eps * contacts.normals).all()
    side = np.abs(contacts.normals[:, 2]) < 0.5
    if kind == "coarse_cylinder":
        assert set(contacts.kind.tolist()) == {"flat"}
    if kind == "fine_cylinder":
        assert side.any() and set(contacts.kind[side].tolist()) == {"curved"}
        assert set(contacts.kind[~side].tolist()) == {"flat"}


@pytest.mark.parametrize("name", [*NAMES, "cube"])
def test_support_function_matches_brute_force(name, objects):
    if name == "cube":  # many ties: directions along the axes hit whole faces
        hull = trimesh.creation.box((80.0, 80.0, 80.0))
    else:
        hull = objects[name].mesh.convex_hull
    rng = np.random.default_rng(7)
    u = rng.normal(size=(3000, 3))
    u = np.vstack([u, np.eye(3), -np.eye(3), hull.face_normals, -hull.face_normals])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    brute = np.max(u @ np.asarray(hull.vertices).T, axis=1)
    np.testing.assert_allclose(support_function(u, hull), brute, rtol=0, atol=1e-9)


# --- records and validation -------------------------------------------------------------


def test_to_list_is_plain_json(default_contacts):
    contacts = default_contacts["cam"]
    items = contacts.to_list()
    assert [item["id"] for item in items] == list(range(1, contacts.n + 1))
    assert set(items[0]) == {"id", "point", "normal"}
    back = json.loads(json.dumps(items))
    np.testing.assert_allclose([item["point"] for item in back], contacts.points)
    np.testing.assert_allclose([item["normal"] for item in back], contacts.normals)


def test_contact_set_validates_and_is_read_only(default_contacts):
    contacts = default_contacts["bracket"]
    with pytest.raises(ValueError, match="read-only"):
        contacts.points[0, 0] = 0.0
    with pytest.raises(InvalidRequestError, match="unit"):
        ContactSet(
            points=[[0, 0, 0]], normals=[[0, 0, 2.0]], face_index=[0], kind=["flat"], region=[0]
        )
    with pytest.raises(InvalidRequestError, match="normals has 2 rows"):
        ContactSet(
            points=[[0, 0, 0]],
            normals=[[0, 0, 1.0], [0, 1.0, 0]],
            face_index=[0],
            kind=["flat"],
            region=[0],
        )
    with pytest.raises(InvalidRequestError, match="unknown kind"):
        ContactSet(
            points=[[0, 0, 0]], normals=[[0, 0, 1.0]], face_index=[0], kind=["edge"], region=[0]
        )
    assert len(contacts) == contacts.n


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_target": 0}, "n_target"),
        ({"n_target": True}, "n_target"),
        ({"n_target": 4.5}, "n_target"),
        ({"rng": 0}, "rng"),
        ({"rng": None}, "rng"),
        ({"rng": np.random.RandomState(0)}, "rng"),
        ({"min_spacing": 0.0}, "min_spacing"),
        ({"min_spacing": float("nan")}, "min_spacing"),
        ({"edge_clearance": -1.0}, "edge_clearance"),
        ({"sharp_angle": 2.0}, "sharp_angle"),
        ({"flat_tolerance": 0.5}, "flat_tolerance"),
        ({"max_region_share": 1.5}, "max_region_share"),
        ({"probe_margin": 0.0}, "probe_margin"),
        ({"probe_margin": 2.0}, "probe_margin"),
    ],
)
def test_bad_arguments(objects, kwargs, match):
    args = {"n_target": 10, "rng": np.random.default_rng(0)}
    args.update(kwargs)
    n_target, rng = args.pop("n_target"), args.pop("rng")
    with pytest.raises(InvalidRequestError, match=match):
        sample_contacts(objects["cam"], n_target, rng, **args)


def test_obj_must_be_object_model():
    with pytest.raises(InvalidRequestError, match="ObjectModel"):
        sample_contacts("cam", 10, np.random.default_rng(0))


def test_no_room_at_all_gives_empty_set(objects):
    obj = objects["cam"]
    contacts = sample_contacts(
        obj, 10, np.random.default_rng(0), edge_clearance=obj.radius, narrow_regions=False
    )
    assert contacts.n == 0
    assert contacts.shortfall == 10
    assert contacts.points.shape == (0, 3)
    assert contacts.to_list() == []


@pytest.mark.parametrize("thickness", [8.0, 12.0, 16.7])
def test_rims_of_thin_plates_hold_contacts_on_their_centre_line(tmp_path, thickness):
    """A plate thinner than twice the edge clearance: its rim faces get points, on their
    centre line (about 40 % of the thickness from both edges), with rim normals."""
    plate = finish_mesh(extrude(box(0, 0, 400, 267), 0, thickness))
    obj = _solid(tmp_path, plate, "plate")
    assert thickness < 2 * 0.04 * obj.radius  # the rim is narrower than twice the clearance
    contacts = sample_contacts(obj, 44, np.random.default_rng(0))
    rim = np.abs(contacts.normals[:, 2]) < 1e-9
    assert rim.sum() >= 8, rim.sum()
    z = contacts.points[rim, 2] + obj.center_mesh[2]  # height in the plate's own frame
    # 40 % of the rim's width 2·area/perimeter, a little under the thickness.
    assert np.all(np.minimum(z, thickness - z) >= 0.38 * thickness)
    without = sample_contacts(obj, 44, np.random.default_rng(0), narrow_regions=False)
    assert not np.any(np.abs(without.normals[:, 2]) < 1e-9)  # before: faces only
