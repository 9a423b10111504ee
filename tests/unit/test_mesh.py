"""Mesh loading: the object frame, read-only arrays, digests, and every refusal path."""

from __future__ import annotations

import dataclasses
import hashlib
import io
import logging
import re

import numpy as np
import pytest
import trimesh

from probe_planner.core.contacts import sample_contacts
from probe_planner.core.errors import InvalidRequestError, MeshError
from probe_planner.core.intake import scale_from_units
from probe_planner.core.mesh import ObjectModel, load_object
from probe_planner.core.objects import bundled_object_names, bundled_object_path


def _box(size=(100.0, 60.0, 40.0), offset=(500.0, -200.0, 30.0)) -> trimesh.Trimesh:
    box = trimesh.creation.box(size)
    box.apply_translation(offset)
    return box


def _write(tmp_path, name: str, mesh: trimesh.Trimesh, file_type: str | None = None):
    path = tmp_path / name
    path.write_bytes(mesh.export(file_type=file_type or path.suffix[1:]))
    return path


def _obj_text(vertices, faces) -> str:
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("name", bundled_object_names())
def test_bundled_object_frame_is_centre_of_mass(name):
    obj = load_object(bundled_object_path(name), name=name)
    assert isinstance(obj, ObjectModel)
    assert obj.name == name
    assert obj.mesh.is_watertight and obj.mesh.is_winding_consistent
    assert obj.volume > 0
    # O is the centre of mass: the mesh's own centre of mass is the origin.
    np.testing.assert_allclose(obj.mesh.center_mass, 0.0, atol=1e-6 * obj.radius)
    # Vertices + centre give back the file's coordinates (as a set: merge may reorder).
    raw = trimesh.load(bundled_object_path(name), process=False)
    file_vertices = np.unique(np.round(np.asarray(raw.vertices), 4), axis=0)
    back = np.unique(np.round(obj.vertices + obj.center_mesh, 4), axis=0)
    np.testing.assert_allclose(back, file_vertices, atol=2e-4)
    # The centre of mass in file coordinates, checked against trimesh on the raw file.
    np.testing.assert_allclose(obj.center_mesh, raw.center_mass, atol=1e-6 * obj.radius)


@pytest.mark.parametrize("name", bundled_object_names())
def test_bundled_digest_extent_radius(name):
    path = bundled_object_path(name)
    obj = load_object(path)
    assert obj.digest == hashlib.sha256(path.read_bytes()).hexdigest()
    assert obj.source == str(path.resolve())
    v = np.asarray(obj.vertices)
    np.testing.assert_allclose(obj.extent, v.max(axis=0) - v.min(axis=0))
    assert obj.radius == pytest.approx(max(np.linalg.norm(x) for x in v))
    assert obj.size == pytest.approx(float(np.max(obj.extent)))
    assert obj.repairs == ()


def test_object_model_is_frozen_and_read_only(tmp_path):
    obj = load_object(_write(tmp_path, "box.stl", _box()))
    with pytest.raises(dataclasses.FrozenInstanceError):
        obj.name = "other"
    with pytest.raises(ValueError, match="read-only"):
        obj.mesh.vertices[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        obj.mesh.faces[0, 0] = 1
    with pytest.raises(ValueError, match="read-only"):
        obj.center_mesh[0] = 1.0
    # Read-only arrays still allow the queries the planner makes.
    assert obj.mesh.contains([[0.0, 0.0, 0.0]])[0]
    assert len(obj.mesh.convex_hull.vertices) == 8


def test_box_frame_and_units(tmp_path):
    obj = load_object(_write(tmp_path, "box.ply", _box()), name="block")
    assert obj.name == "block"
    np.testing.assert_allclose(obj.center_mesh, [500.0, -200.0, 30.0], atol=1e-9)
    np.testing.assert_allclose(obj.extent, [100.0, 60.0, 40.0])
    assert obj.volume == pytest.approx(100.0 * 60.0 * 40.0)
    assert obj.radius == pytest.approx(np.linalg.norm([50.0, 30.0, 20.0]))


def test_scale_converts_units_and_changes_digest(tmp_path):
    path = _write(tmp_path, "mm_box.stl", _box(size=(0.1, 0.2, 0.3), offset=(1.0, 0.0, 0.0)))
    obj_um = load_object(path, extent_range=None)  # 0.3 µm: only without the size check
    obj_mm = load_object(path, scale=1000.0)
    np.testing.assert_allclose(obj_mm.extent, [100.0, 200.0, 300.0], rtol=1e-6)
    np.testing.assert_allclose(obj_mm.center_mesh, [1000.0, 0.0, 0.0], rtol=1e-6)
    assert obj_mm.scale == 1000.0
    assert obj_mm.digest != obj_um.digest  # a rescaled object is another cache key


def test_scene_of_several_bodies_is_refused_with_the_count_or_one_is_chosen(tmp_path):
    a, b = _box(offset=(0, 0, 0)), _box(size=(50.0, 60.0, 40.0), offset=(300.0, 0, 0))
    text = "o a\n" + _obj_text(a.vertices, a.faces)
    text += "o b\n" + _obj_text(b.vertices, b.faces + len(a.vertices))
    path = tmp_path / "two.obj"
    path.write_text(text)
    with pytest.raises(MeshError, match=r"holds 2 separate bodies \(1: 100 × 60 × 40 µm; 2: 50 ×"):
        load_object(path)
    big = load_object(path, body=1)
    assert len(big.faces) == 12 and big.body == 1 and big.n_bodies == 2
    assert big.volume == pytest.approx(100.0 * 60.0 * 40.0)
    np.testing.assert_allclose(big.center_mesh, [0.0, 0.0, 0.0], atol=1e-9)
    small = load_object(path, body=2)
    assert small.volume == pytest.approx(50.0 * 60.0 * 40.0)
    np.testing.assert_allclose(small.center_mesh, [300.0, 0.0, 0.0], atol=1e-9)
    # Each body is its own object, so its own graph cache key.
    assert len({big.digest, small.digest, hashlib.sha256(path.read_bytes()).hexdigest()}) == 3
    with pytest.raises(MeshError, match="holds 2 bodies, so there is no body 3"):
        load_object(path, body=3)


def test_inverted_normals_are_fixed(tmp_path):
    box = _box()
    box.invert()
    obj = load_object(_write(tmp_path, "inv.stl", box))
    assert obj.volume == pytest.approx(100.0 * 60.0 * 40.0)
    assert "fixed inverted normals" in obj.repairs
    # Outward normals: the face centres pushed along their normal leave the box.
    probe = obj.mesh.triangles_center + 1.0 * obj.mesh.face_normals
    assert not obj.mesh.contains(probe).any()


def test_inconsistent_winding_is_fixed(tmp_path):
    box = _box()
    faces = np.array(box.faces)
    faces[:3] = faces[:3, ::-1]
    path = tmp_path / "mixed.ply"
    path.write_bytes(trimesh.Trimesh(box.vertices, faces, process=False).export(file_type="ply"))
    obj = load_object(path)
    assert "fixed inconsistent winding" in obj.repairs
    assert obj.mesh.is_winding_consistent
    assert obj.volume == pytest.approx(100.0 * 60.0 * 40.0)


def test_single_quad_hole_is_filled(tmp_path):
    box = _box()
    keep = box.face_normals[:, 2] < 0.5  # drop the top face (two triangles)
    path = _write(tmp_path, "open1.stl", trimesh.Trimesh(box.vertices, box.faces[keep]))
    obj = load_object(path)
    assert obj.mesh.is_watertight
    assert any(r.startswith("filled holes") for r in obj.repairs)
    assert obj.volume == pytest.approx(100.0 * 60.0 * 40.0)


def test_missing_file(tmp_path):
    with pytest.raises(MeshError, match="not found"):
        load_object(tmp_path / "nope.stl")


def test_directory_is_not_a_file(tmp_path):
    (tmp_path / "dir.stl").mkdir()
    with pytest.raises(MeshError, match="not a regular file"):
        load_object(tmp_path / "dir.stl")


@pytest.mark.parametrize("suffix", [".step", ".txt", ""])
def test_unsupported_extension(tmp_path, suffix):
    path = tmp_path / f"part{suffix}"
    path.write_bytes(_box().export(file_type="stl"))
    with pytest.raises(MeshError, match="unsupported mesh file extension"):
        load_object(path)


def test_file_too_big(tmp_path):
    path = _write(tmp_path, "box.stl", _box())
    with pytest.raises(MeshError, match=r"too big: \d+ bytes > max_bytes=100"):
        load_object(path, max_bytes=100)


@pytest.mark.parametrize("suffix", [".stl", ".ply", ".obj"])
def test_empty_file(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    path.write_bytes(b"")
    with pytest.raises(MeshError, match="empty"):
        load_object(path)


@pytest.mark.parametrize("suffix", [".stl", ".ply", ".obj"])
def test_text_garbage(tmp_path, suffix):
    path = tmp_path / f"garbage{suffix}"
    path.write_text("this is not a mesh at all\n" * 20)
    with pytest.raises(MeshError, match=r"cannot parse|no triangle geometry|not a triangle mesh"):
        load_object(path)


def test_point_cloud_is_not_a_mesh(tmp_path):
    path = tmp_path / "cloud.ply"
    path.write_bytes(trimesh.PointCloud(_box().vertices).export(file_type="ply"))
    with pytest.raises(MeshError, match="not a triangle mesh"):
        load_object(path)


def test_single_triangle_is_refused(tmp_path):
    tri = trimesh.Trimesh([[0, 0, 0], [100.0, 0, 0], [0, 100.0, 0]], [[0, 1, 2]])
    with pytest.raises(MeshError, match="not watertight"):
        load_object(_write(tmp_path, "tri.stl", tri))


def test_open_box_is_closed_by_a_fan(tmp_path):
    """Two adjacent sides missing (a hole of six edges, beyond trimesh's hole filling):
    the loop is closed by a fan, the patch is marked, no contact lies on it."""
    box = _box()
    normals = box.face_normals
    keep = ~((normals[:, 2] > 0.5) | (normals[:, 0] > 0.5))  # two adjacent faces missing
    path = _write(tmp_path, "open.stl", trimesh.Trimesh(box.vertices, box.faces[keep]))
    obj = load_object(path)
    assert obj.closed and obj.mesh.is_watertight
    assert any("with flat fans" in r and "6 open" in r for r in obj.repairs), obj.repairs
    assert obj.synthetic_faces.sum() == 6  # one fan triangle per boundary edge
    # The fan's apex (the loop's centroid) cuts the missing corner: less than the box.
    assert 0.7 * 100.0 * 60.0 * 40.0 < obj.volume < 100.0 * 60.0 * 40.0
    contacts = sample_contacts(obj, 44, np.random.default_rng(0))
    assert contacts.n >= 10
    # Every contact is on a real face, none on a patch, none on the missing sides.
    assert not obj.synthetic_faces[contacts.face_index].any()
    world = contacts.points + obj.center_mesh
    assert np.all(world[:, 2] < 30.0 + 20.0 - 1e-6) and np.all(world[:, 0] < 550.0 - 1e-6)


def test_scan_with_holes_fin_and_noise_is_closed(tmp_path):
    """A scan-like surface: three holes, sub-µm noise and a non-manifold fin."""
    rng = np.random.default_rng(1)
    m = trimesh.creation.icosphere(4, radius=150.0)
    m.apply_scale([1.3, 1.0, 0.7])
    m.vertices += rng.normal(0.0, 0.1, m.vertices.shape)
    keep = np.ones(len(m.faces), dtype=bool)
    centres = m.triangles_center / np.linalg.norm(m.triangles_center, axis=1)[:, None]
    for d in rng.normal(size=(3, 3)):
        keep &= centres @ (d / np.linalg.norm(d)) < 0.93
    scan = trimesh.Trimesh(m.vertices, m.faces[keep], process=False)
    scan.remove_unreferenced_vertices()
    e = scan.edges_unique[10]
    tip = (scan.vertices[e[0]] + scan.vertices[e[1]]) / 2 + [0.0, 0.0, 40.0]
    vertices = np.vstack([scan.vertices, tip])
    faces = np.vstack([scan.faces, [[e[0], e[1], len(scan.vertices)]]])
    obj = load_object(_write(tmp_path, "scan.stl", trimesh.Trimesh(vertices, faces, process=False)))
    assert obj.closed
    (note,) = obj.repairs
    assert re.search(r"filled \d+ holes .* after removing \d+ faces on non-manifold edges", note)
    contacts = sample_contacts(obj, 44, np.random.default_rng(0))
    assert contacts.n >= 30
    assert not obj.synthetic_faces[contacts.face_index].any()


def test_open_surface_that_cannot_be_closed_keeps_a_bounded_centre(tmp_path):
    """Two boxes sharing one edge: dropping the four faces on it leaves holes that meet
    at a vertex, which a fan cannot close. The surface is planned as it is, with O at its
    hull's centroid, and the repair says so."""
    box = _box(offset=(0.0, 0.0, 0.0))
    other = box.copy()
    other.apply_translation((100.0, 60.0, 0.0))
    mesh = trimesh.Trimesh(
        np.vstack([box.vertices, other.vertices]), np.vstack([box.faces, box.faces + 8])
    )
    obj = load_object(_write(tmp_path, "two.stl", mesh))
    assert not obj.closed
    (note,) = obj.repairs
    assert "centre of mass assumed at the convex hull's centroid" in note
    hull = trimesh.Trimesh(np.vstack([box.vertices, other.vertices])).convex_hull
    assert np.allclose(obj.center_mesh, hull.center_mass)
    assert obj.volume == pytest.approx(hull.volume)
    contacts = sample_contacts(obj, 44, np.random.default_rng(0))
    assert contacts.n >= 10


def test_open_flat_surface_is_refused(tmp_path):
    square = trimesh.Trimesh(
        [[0, 0, 0], [100.0, 0, 0], [0, 100.0, 0], [100.0, 100.0, 0]], [[0, 1, 2], [1, 3, 2]]
    )
    with pytest.raises(MeshError, match=r"not watertight \(4 open .* convex hull has no volume"):
        load_object(_write(tmp_path, "sheet.stl", square))


def test_ply_with_a_missing_texture_loads_without_noise(tmp_path, capfd, caplog):
    """trimesh would log a traceback for the missing texture file: the header line goes."""
    box = _box()
    data = box.export(file_type="ply", encoding="ascii")
    data = data.replace(b"format ascii 1.0\n", b"format ascii 1.0\ncomment TextureFile gone.png\n")
    path = tmp_path / "textured.ply"
    path.write_bytes(data)
    with caplog.at_level(logging.DEBUG, logger="trimesh"):
        obj = load_object(path)
    assert obj.volume == pytest.approx(100.0 * 60.0 * 40.0)
    _, err = capfd.readouterr()
    assert "Traceback" not in err and "unable to load image" not in err
    assert not [r for r in caplog.records if r.exc_info or "image" in r.getMessage()]


def test_nan_vertex(tmp_path):
    box = _box()
    vertices = np.array(box.vertices)
    vertices[3, 1] = np.nan
    path = tmp_path / "nan.obj"
    path.write_text(_obj_text(vertices, box.faces))
    with pytest.raises(MeshError, match="NaN or infinite coordinates in 1 of 8 vertices"):
        load_object(path)


def test_all_vertices_coincide(tmp_path):
    path = tmp_path / "point.obj"
    path.write_text(_obj_text(np.zeros((4, 3)), [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]))
    with pytest.raises(MeshError, match="degenerate"):
        load_object(path)


def test_too_many_faces(tmp_path):
    path = _write(tmp_path, "box.stl", _box())
    with pytest.raises(MeshError, match="too many faces: 12 > max_faces=5"):
        load_object(path, max_faces=5)
    assert len(load_object(path, max_faces=12).faces) == 12


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scale": 0.0}, "scale"),
        ({"scale": float("nan")}, "scale"),
        ({"max_faces": 0}, "max_faces"),
        ({"max_bytes": -1}, "max_bytes"),
    ],
)
def test_bad_limits(tmp_path, kwargs, match):
    path = _write(tmp_path, "box.stl", _box())
    with pytest.raises(MeshError, match=match):
        load_object(path, **kwargs)


def test_obj_cannot_pull_in_other_files(tmp_path):
    # The loader parses bytes without a resolver: a material library is never opened.
    box = _box()
    (tmp_path / "secret.mtl").write_text("newmtl x\nKd 1 0 0\n")
    path = tmp_path / "with_mtl.obj"
    path.write_text("mtllib secret.mtl\nusemtl x\n" + _obj_text(box.vertices, box.faces))
    obj = load_object(path)
    assert len(obj.faces) == 12


def test_stl_round_trip_through_bytes():
    # Guard on the trimesh behaviour the loader relies on: parsing from a byte stream.
    data = _box().export(file_type="stl")
    mesh = trimesh.load(io.BytesIO(data), file_type="stl", process=False)
    assert len(mesh.faces) == 12


# --------------------------------------------------------------------------------------
# Intake: units, size, bodies, OBJ groups (docs/objects-and-contacts.md)


def test_units_name_their_scale():
    assert scale_from_units(None) == scale_from_units("") == scale_from_units("um") == 1.0
    assert scale_from_units("µm") == 1.0
    assert scale_from_units("mm") == 1000.0 and scale_from_units("in") == 25400.0
    with pytest.raises(InvalidRequestError, match="units must be one of nm, um, mm"):
        scale_from_units("ft")


@pytest.mark.parametrize(
    ("size", "scale", "words", "hint"),
    [
        ((5.0, 2.5, 1.4), 1.0, r"5 × 2\.5 × 1\.4 µm as read in micrometres, smaller", "--units mm"),
        ((0.3, 0.2, 0.1), 1.0, "smaller", "--units mm"),  # a CAD part in mm
        ((0.012, 0.01, 0.004), 1.0, "smaller", "--units in"),  # a part in inches
        ((20000.0, 3000.0, 1000.0), 1.0, "larger", "--units nm"),
        (
            (9.0, 3.0, 1.0),
            1000.0,
            r"9000 × 3000 × 1000 µm as read in millimetres, larger",
            "rescale",
        ),
    ],
)
def test_implausible_sizes_are_refused_with_the_units_that_fit(tmp_path, size, scale, words, hint):
    path = _write(tmp_path, "part.stl", _box(size=size, offset=(0, 0, 0)))
    with pytest.raises(MeshError) as info:
        load_object(path, scale=scale)
    text = str(info.value)
    assert re.search(words, text) and hint in text and "--no-size-check" in text
    assert "\n" not in text
    # The check can be lifted, or moved.
    assert load_object(path, scale=scale, extent_range=None).size > 0
    lo = float(np.max(size)) * scale / 2
    assert load_object(path, scale=scale, extent_range=(lo, 3 * lo)).size > 0


def test_a_part_in_mm_loads_with_its_units(tmp_path):
    path = _write(tmp_path, "part_mm.stl", _box(size=(0.3, 0.2, 0.1), offset=(0, 0, 0)))
    obj = load_object(path, scale=scale_from_units("mm"))
    np.testing.assert_allclose(obj.extent, [300.0, 200.0, 100.0], rtol=1e-6)


def test_coordinates_beyond_a_kilometre_are_refused(tmp_path):
    path = _write(tmp_path, "far.stl", _box(offset=(1e10, 0.0, 0.0)))
    with pytest.raises(MeshError, match=r"coordinates up to 1e\+10 µm"):
        load_object(path)


def test_a_hollow_part_is_one_body_with_its_cavity(tmp_path):
    outer = _box(size=(300.0, 200.0, 150.0), offset=(0, 0, 0))
    inner = _box(size=(100.0, 80.0, 50.0), offset=(20.0, 0, 0))
    inner.invert()  # a cavity, written the way CAD exports it
    mesh = trimesh.util.concatenate([outer, inner])
    obj = load_object(_write(tmp_path, "hollow.stl", mesh))
    assert obj.n_bodies == 1 and obj.body is None
    assert obj.volume == pytest.approx(300 * 200 * 150 - 100 * 80 * 50)
    # Written with both shells outward (a common export bug), it is repaired the same way.
    inner.invert()
    obj = load_object(_write(tmp_path, "hollow2.stl", trimesh.util.concatenate([outer, inner])))
    assert obj.volume == pytest.approx(300 * 200 * 150 - 100 * 80 * 50)
    assert "fixed inverted normals" in obj.repairs


def test_three_bodies_are_counted_and_sorted_by_size(tmp_path):
    boxes = [
        _box(size=(50.0, 50.0, 50.0), offset=(0, 0, 0)),
        _box(size=(200.0, 100.0, 100.0), offset=(400.0, 0, 0)),
        _box(size=(100.0, 100.0, 100.0), offset=(800.0, 0, 0)),
    ]
    path = _write(tmp_path, "three.stl", trimesh.util.concatenate(boxes))
    with pytest.raises(MeshError, match=r"holds 3 separate bodies \(1: 200 × 100 × 100 µm; 2: 100"):
        load_object(path)
    assert load_object(path, body=3).volume == pytest.approx(50.0**3)
    with pytest.raises(InvalidRequestError, match="body must be an integer >= 1"):
        load_object(path, body=0)


def _group_obj(box: trimesh.Trimesh, indent: str = "", sep: str = " ") -> str:
    lines = ["mtllib part.mtl", "o part"]
    lines += [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in box.vertices]
    for name, faces in (("top", box.faces[:6]), ("bottom", box.faces[6:])):
        lines += [f"g {name}", f"usemtl {name}_steel"]
        lines += [f"{indent}f{sep}{a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("indent", "sep"), [("", " "), ("  ", " "), ("\t", "\t")], ids=["plain", "indented", "tabs"]
)
def test_obj_faces_under_groups_and_materials_are_a_mesh(tmp_path, indent, sep):
    path = tmp_path / "grouped.obj"
    path.write_text(_group_obj(_box(), indent, sep))
    obj = load_object(path)
    assert len(obj.faces) == 12 and obj.n_bodies == 1
    assert obj.volume == pytest.approx(100.0 * 60.0 * 40.0)


def test_parser_errors_are_one_line(tmp_path):
    path = tmp_path / "bad.ply"
    header = "ply\nformat binary_little_endian 1.0\nelement vertex 8\nproperty float x\n"
    header += "property float y\nproperty float z\nelement face 12\n"
    header += "property list uchar int vertex_indices\nend_header\n"
    path.write_bytes(header.encode() + np.random.default_rng(1).bytes(300))
    with pytest.raises(MeshError) as info:
        load_object(path)
    assert "\n" not in str(info.value)


def test_units_and_body_enter_the_graph_cache_key(tmp_path):
    """Through the object digest: a file read in mm and in inches, or two of its bodies,
    name different graphs."""
    from probe_planner.core.cell_spec import CellSpec
    from probe_planner.core.params import PlannerParams

    boxes = [
        _box(size=(0.3, 0.2, 0.1), offset=(0, 0, 0)),
        _box(size=(0.1, 0.1, 0.1), offset=(1, 0, 0)),
    ]
    path = _write(tmp_path, "two_mm.stl", trimesh.util.concatenate(boxes))

    def key(obj):
        z = np.zeros((4, 3))
        spec = CellSpec(z, z, np.eye(4, 3), np.ones(4), PlannerParams(), 1.0, obj.digest)
        return spec.cache_key()

    mm = load_object(path, scale=scale_from_units("mm"), body=1)
    inch = load_object(path, scale=scale_from_units("in"), body=1, extent_range=None)
    other = load_object(path, scale=scale_from_units("mm"), body=2)
    assert len({key(mm), key(inch), key(other)}) == 3
    assert key(mm) == key(load_object(path, scale=1000.0, body=1))  # same reading, same key
