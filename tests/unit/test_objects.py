"""Bundled objects: reproducible, sized, non-convex, asymmetric; safe name resolution."""

from __future__ import annotations

import math
import os
import pathlib

import numpy as np
import pytest
import trimesh

from probe_planner.cli.objects import main
from probe_planner.core.contacts import (
    CLEARANCE_FRACTION,
    DEFAULT_FLAT_TOLERANCE,
    DEFAULT_SHARP_ANGLE,
    PLANE_TOL_FRACTION,
    SUPPORT_TOL_FRACTION,
    analyse_surface,
)
from probe_planner.core.errors import InvalidRequestError, MeshError, UnknownObjectError
from probe_planner.core.objects import (
    GENERATORS,
    OBJECTS_DIR,
    bundled_object_names,
    bundled_object_path,
    load_bundled,
    resolve_object,
)

NAMES = bundled_object_names()
REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def generated():
    return {name: GENERATORS[name]() for name in NAMES}


def test_names_and_paths():
    assert NAMES == ("bracket", "cam", "lpart")
    for name in NAMES:
        path = bundled_object_path(name)
        assert path.parent == OBJECTS_DIR
        assert path.is_file()
        assert path.stat().st_size < 100_000  # small committed files
        assert name in (OBJECTS_DIR / "README.md").read_text()


def test_unknown_bundled_name_lists_known_names():
    with pytest.raises(UnknownObjectError, match="bundled objects: bracket, cam, lpart"):
        bundled_object_path("gear")
    with pytest.raises(UnknownObjectError):
        load_bundled("gear")


@pytest.mark.parametrize("name", NAMES)
def test_committed_file_matches_generator(name, generated):
    mesh = generated[name]
    obj = load_bundled(name)
    assert len(obj.vertices) == len(mesh.vertices)
    assert len(obj.faces) == len(mesh.faces)
    assert obj.volume == pytest.approx(mesh.volume, rel=1e-6)
    assert obj.area == pytest.approx(mesh.area, rel=1e-6)
    np.testing.assert_allclose(obj.center_mesh, mesh.center_mass, atol=1e-6 * obj.radius)
    np.testing.assert_allclose(obj.bounds + obj.center_mesh, mesh.bounds, atol=1e-3)


@pytest.mark.parametrize("name", NAMES)
def test_size_and_face_budget(name):
    obj = load_bundled(name)
    assert 100.0 <= obj.size <= 500.0
    assert np.min(obj.extent) >= 50.0
    assert len(obj.faces) < 5000
    assert obj.mesh.is_watertight and obj.repairs == ()


@pytest.mark.parametrize("name", NAMES)
def test_non_convex(name):
    obj = load_bundled(name)
    assert obj.volume / obj.mesh.convex_hull.volume < 0.9


@pytest.mark.parametrize("name", NAMES)
def test_no_rotational_symmetry(name):
    """A rotation symmetry fixes the centre of mass and maps the inertia tensor to itself.

    With three distinct principal moments it must map each principal axis to ± itself,
    so the only candidates besides the identity are the half-turns about the principal
    axes; none of them may map the solid onto itself.
    """
    obj = load_bundled(name)
    moments = np.sort(obj.mesh.principal_inertia_components)
    gaps = np.diff(moments) / moments[-1]
    assert np.all(gaps > 0.01), f"principal moments too close: {moments}"
    solid = obj.mesh.copy()
    for axis in obj.mesh.principal_inertia_vectors:
        turned = solid.copy()
        turned.apply_transform(trimesh.transformations.rotation_matrix(math.pi, axis))
        common = trimesh.boolean.intersection([solid, turned], engine="manifold")
        assert common.volume / solid.volume < 0.97


def _surface(obj):
    r = obj.radius
    return analyse_surface(
        obj.mesh,
        flat_tolerance=DEFAULT_FLAT_TOLERANCE,
        sharp_angle=DEFAULT_SHARP_ANGLE,
        min_flat_width=2 * CLEARANCE_FRACTION * r,
        support_tol=SUPPORT_TOL_FRACTION * r,
        plane_tol=PLANE_TOL_FRACTION * r,
    )


@pytest.mark.parametrize("name", NAMES)
def test_flat_and_curved_contact_surfaces(name):
    obj = load_bundled(name)
    regions = _surface(obj)
    flat = regions.region_flat
    assert flat.sum() >= 4
    assert (~flat).sum() >= 1
    assert regions.region_area[~flat].max() > 5000.0  # µm², a real curved surface
    # Flat faces facing opposite ways exist (for grasps).
    n = regions.region_normal[flat]
    assert np.min(n @ n.T) < -0.99


@pytest.mark.parametrize("name", NAMES)
def test_resolve_bundled_name(name):
    obj = resolve_object(name)
    assert obj.name == name
    assert obj.digest == load_bundled(name).digest


@pytest.fixture
def objects_dir(tmp_path):
    root = tmp_path / "objects"
    (root / "sub").mkdir(parents=True)
    data = bundled_object_path("cam").read_bytes()
    (root / "widget.ply").write_bytes(data)
    (root / "sub" / "part.ply").write_bytes(data)
    (root / "broken.stl").write_text("not a mesh\n")
    outside = tmp_path / "outside.ply"
    outside.write_bytes(data)
    return root


@pytest.mark.parametrize(
    ("request_name", "expected"),
    [
        ("widget.ply", "widget"),
        ("widget", "widget"),
        ("sub/part.ply", "part"),
        ("sub/part", "part"),
    ],
)
def test_resolve_inside_objects_dir(objects_dir, request_name, expected):
    obj = resolve_object(request_name, objects_dir=objects_dir)
    assert obj.name == expected
    assert pathlib.Path(obj.source).is_relative_to(objects_dir.resolve())


@pytest.mark.parametrize(
    ("request_name", "match"),
    [
        ("../outside.ply", r"contains '\.\.'"),
        ("sub/../../outside.ply", r"contains '\.\.'"),
        ("..\\outside.ply", r"contains '\.\.'"),
        ("/etc/passwd", "absolute"),
        ("C:\\objects\\x.stl", "absolute"),
        ("nothing.ply", "no such mesh file"),
        ("gear", "no such mesh file"),
        ("", "non-empty"),
        ("a\0b.ply", "NUL"),
        (".", "does not name a file"),
        ("sub/.", "no such mesh file"),  # a directory is not a mesh file
    ],
)
def test_resolve_refuses(objects_dir, request_name, match):
    with pytest.raises(UnknownObjectError, match=match):
        resolve_object(request_name, objects_dir=objects_dir)


def test_resolve_absolute_path_even_if_inside(objects_dir):
    with pytest.raises(UnknownObjectError, match="absolute"):
        resolve_object(str(objects_dir / "widget.ply"), objects_dir=objects_dir)


def test_resolve_refuses_symlink_escape(objects_dir):
    link = objects_dir / "link.ply"
    try:
        os.symlink(objects_dir.parent / "outside.ply", link)
    except OSError:
        pytest.skip("no symlinks on this filesystem")
    with pytest.raises(UnknownObjectError, match="outside the objects directory"):
        resolve_object("link.ply", objects_dir=objects_dir)


def test_resolve_without_objects_dir():
    with pytest.raises(UnknownObjectError, match="no objects directory is configured"):
        resolve_object("widget.ply")
    with pytest.raises(InvalidRequestError):  # UnknownObjectError is an InvalidRequestError
        resolve_object("widget.ply")


def test_resolve_broken_file_is_mesh_error(objects_dir):
    with pytest.raises(MeshError):
        resolve_object("broken.stl", objects_dir=objects_dir)


def test_cli_write_regenerates_same_files(tmp_path, generated):
    assert main(["--write", "--out", str(tmp_path)]) == 0
    for name in NAMES:
        mesh = trimesh.load(tmp_path / f"{name}.ply")
        assert len(mesh.faces) == len(generated[name].faces)
        assert mesh.volume == pytest.approx(generated[name].volume, rel=1e-6)


def test_cli_needs_an_action():
    with pytest.raises(SystemExit):
        main([])


@pytest.mark.parametrize("name", NAMES)
def test_docs_images_exist_and_are_small(name):
    path = REPO / "docs" / "img" / f"{name}.png"
    assert path.is_file()
    assert path.stat().st_size < 150_000


def test_the_bundled_names_known_before_loading_are_the_generators():
    """intake.BUNDLED_OBJECTS (what --help lists without trimesh) names every generator."""
    from probe_planner.core.intake import BUNDLED_OBJECTS

    assert BUNDLED_OBJECTS == tuple(sorted(GENERATORS)) == bundled_object_names()
