"""Mesh loading: the object frame, read-only arrays, digests, and every refusal path."""

from __future__ import annotations

import dataclasses
import hashlib
import io

import numpy as np
import pytest
import trimesh

from probe_planner.core.errors import MeshError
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
    obj_um = load_object(path)
    obj_mm = load_object(path, scale=1000.0)
    np.testing.assert_allclose(obj_mm.extent, [100.0, 200.0, 300.0], rtol=1e-6)
    np.testing.assert_allclose(obj_mm.center_mesh, [1000.0, 0.0, 0.0], rtol=1e-6)
    assert obj_mm.scale == 1000.0
    assert obj_mm.digest != obj_um.digest  # a rescaled object is another cache key


def test_scene_with_several_objects_is_concatenated(tmp_path):
    a, b = _box(offset=(0, 0, 0)), _box(offset=(300.0, 0, 0))
    text = "o a\n" + _obj_text(a.vertices, a.faces)
    text += "o b\n" + _obj_text(b.vertices, b.faces + len(a.vertices))
    path = tmp_path / "two.obj"
    path.write_text(text)
    obj = load_object(path)
    assert len(obj.faces) == 24
    assert obj.volume == pytest.approx(2 * 100.0 * 60.0 * 40.0)
    np.testing.assert_allclose(obj.center_mesh, [150.0, 0.0, 0.0], atol=1e-9)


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


def test_open_box_is_refused(tmp_path):
    box = _box()
    normals = box.face_normals
    keep = ~((normals[:, 2] > 0.5) | (normals[:, 0] > 0.5))  # two adjacent faces missing
    path = _write(tmp_path, "open.stl", trimesh.Trimesh(box.vertices, box.faces[keep]))
    with pytest.raises(MeshError, match=r"not watertight \(6 open"):
        load_object(path)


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
