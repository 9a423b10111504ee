"""Geometric symmetry detection (core.symmetry) against parts of known symmetry."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation
from shapely.geometry import Polygon

from probe_planner.core.mesh import load_object
from probe_planner.core.objects import load_bundled
from probe_planner.core.solids import difference, extrude, finish_mesh
from probe_planner.core.symmetry import detect_symmetry


def _load(tmp_path, mesh: trimesh.Trimesh, name: str):
    path = tmp_path / f"{name}.ply"
    path.write_bytes(finish_mesh(mesh).export(file_type="ply"))
    return load_object(path)


def _surface_distance(obj, rotation: Rotation, n: int = 3000) -> float:
    """Oracle: largest distance of turned surface samples to the surface (exact)."""
    pts, _ = trimesh.sample.sample_surface(obj.mesh, n, seed=7)
    _, d, _ = trimesh.proximity.closest_point(obj.mesh, rotation.apply(pts))
    return float(np.max(d))


def _cut_cube(tmp_path):
    cube = trimesh.creation.box((120.0, 120.0, 120.0))
    n = np.ones(3) / np.sqrt(3.0)
    cutter = trimesh.creation.box((400.0, 400.0, 400.0))
    T = trimesh.geometry.align_vectors([0, 0, 1], n)
    T[:3, 3] = n * (200.0 + 70.0)
    return _load(tmp_path, difference(cube, cutter.apply_transform(T)), "cut_cube")


def test_cube_with_a_cut_corner_is_threefold_not_radial(tmp_path):
    """trimesh calls it radial (equal principal moments); its surface says: 3-fold about
    the diagonal through the cut corner, nothing else."""
    obj = _cut_cube(tmp_path)
    sym = detect_symmetry(obj, np.random.default_rng(0))
    assert sym.kind == "cyclic" and sym.orders == (3,), sym.describe()
    axis = sym.axes[0]
    assert abs(abs(axis @ (np.ones(3) / np.sqrt(3.0))) - 1) < 1e-6
    for q in sym.rotations:
        assert _surface_distance(obj, Rotation.from_quat(q)) <= sym.tolerance + 1e-6
    # A quarter turn about a face normal is not one (it moves the cut corner).
    assert _surface_distance(obj, Rotation.from_rotvec([0, 0, np.pi / 2])) > 10 * sym.tolerance


def test_cube_has_the_24_rotations(tmp_path):
    obj = _load(tmp_path, trimesh.creation.box((100.0, 100.0, 100.0)), "cube")
    sym = detect_symmetry(obj, np.random.default_rng(0))
    assert sym.n == 24 and sym.kind == "group"
    for q in sym.rotations:
        assert _surface_distance(obj, Rotation.from_quat(q)) <= sym.tolerance + 1e-6


def test_hexagonal_prism_is_sixfold_and_a_cylinder_axial(tmp_path):
    a = np.arange(6) * np.pi / 3
    hexagon = Polygon(np.column_stack([80 * np.cos(a), 80 * np.sin(a)]))
    hexagon_pierced = hexagon.difference(Polygon([(-5, -70), (5, -70), (5, -60), (-5, -60)]))
    obj = _load(tmp_path, extrude(hexagon, 0, 40), "hex")
    sym = detect_symmetry(obj, np.random.default_rng(0))
    sixth = Rotation.from_rotvec([0, 0, np.pi / 3]).as_quat()
    assert sym.n == 12, sym.describe()  # D6: six turns about the axis, six flips across it
    assert np.any(np.abs(sym.rotations @ sixth) > 1 - 1e-9), sym.describe()
    # A notch breaks it: nothing about the axis any more.
    notched = _load(tmp_path, extrude(hexagon_pierced, 0, 40), "hex_notch")
    sym = detect_symmetry(notched, np.random.default_rng(0))
    assert all(abs(ax[2]) < 0.99 for ax in sym.axes), sym.describe()
    # 48 facets: more than any order tested one by one (12), and within 0.05 µm of the
    # round surface (the tolerance is 1 % of the size: 2 µm), so a body of revolution.
    cyl = _load(tmp_path, trimesh.creation.cylinder(radius=20.0, height=200.0, sections=48), "pin")
    sym = detect_symmetry(cyl, np.random.default_rng(0))
    assert sym.orders[0] > 12 and abs(abs(sym.axes[0][2]) - 1) < 1e-6, sym.describe()


@pytest.mark.parametrize("name", ["cam", "lpart", "bracket"])
def test_bundled_parts_have_no_symmetry(name):
    sym = detect_symmetry(load_bundled(name), np.random.default_rng(0))
    assert sym.kind == "none" and sym.n == 1
