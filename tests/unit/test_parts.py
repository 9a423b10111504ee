"""The reach corpus (probe_tools.parts): closed, sized, walled, seeded parts.

(Every part loaded by the planner and hosting contacts: tests/integration/test_corpus_contacts.py.)
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
import trimesh
from shapely.geometry import box

from probe_planner.core.solids import difference, disc, extrude, finish_mesh, prism_xz, union
from probe_tools import parts as parts_module
from probe_tools.parts import (
    FAMILIES,
    FAMILY_MIN_WALL_UM,
    FAMILY_SIZE_RANGE_UM,
    MIN_WALL_UM,
    OPEN_FAMILIES,
    SIZE_RANGE_UM,
    corpus,
    family_names,
    family_rng,
    main,
    make_part,
    thinnest_wall,
    wall_thickness,
    write_corpus,
    write_part,
)

REPO = pathlib.Path(__file__).resolve().parents[2]
SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def parts_by_seed():
    return {seed: corpus(seed) for seed in SEEDS}


def test_families_cover_what_labs_handle():
    names = family_names()
    assert len(names) >= 14
    for required in (
        "block",
        "step_block",
        "l_profile",
        "t_profile",
        "u_profile",
        "thin_plate",
        "pierced_plate",
        "gear",
        "shaft",
        "wedge",
        "sensor_package",
        "channel",
        "angle_bracket",
    ):
        assert required in names
    for name, (generator, summary) in FAMILIES.items():
        assert generator.__name__ == f"make_{name}"
        assert getattr(parts_module, f"make_{name}") is generator
        assert summary and generator.__doc__


def test_corpus_names_and_order(parts_by_seed):
    for seed, parts in parts_by_seed.items():
        assert [p.family for p in parts] == list(family_names())
        assert all(p.seed == seed for p in parts)
        expected = [f if seed == 0 else f"{f}-s{seed}" for f in family_names()]
        assert [p.name for p in parts] == expected
        assert all(p.description for p in parts)


@pytest.mark.parametrize("seed", SEEDS)
def test_every_part_is_closed_sized_and_thick_enough(parts_by_seed, seed):
    problems = []
    for part in parts_by_seed[seed]:
        mesh = part.mesh
        lo, hi = FAMILY_SIZE_RANGE_UM.get(part.family, SIZE_RANGE_UM)
        if part.family in OPEN_FAMILIES:
            # Scan-like on purpose: open, but sized, and closed by the loader.
            if mesh.is_watertight:
                problems.append(f"{part.name}: a scan-like part should be open")
            if not lo <= part.size <= hi:
                problems.append(f"{part.name}: largest extent {part.size:.1f} µm outside {lo}–{hi}")
            continue
        if not (mesh.is_watertight and mesh.is_winding_consistent):
            problems.append(f"{part.name}: not a closed, consistently wound surface")
        if not mesh.volume > 0:
            problems.append(f"{part.name}: volume {mesh.volume} is not positive (inward normals)")
        if not lo <= part.size <= hi:
            problems.append(f"{part.name}: largest extent {part.size:.1f} µm outside {lo}–{hi}")
        # Origins every ~20 µm (and on every face): the generators' thinnest features
        # (10 µm foils, tooth tips, hole-to-edge ligaments) span more than that.
        wall, where = thinnest_wall(mesh, step=20.0)
        if wall < FAMILY_MIN_WALL_UM.get(part.family, MIN_WALL_UM) - 1e-3:
            problems.append(f"{part.name}: wall of {wall:.2f} µm at {where}")
        if not mesh.nondegenerate_faces().all():
            problems.append(f"{part.name}: degenerate triangles (the loader would drop them)")
    assert not problems, "\n".join(problems)


def test_the_corpus_has_a_10_um_foil_and_a_thin_pierced_plate(parts_by_seed):
    by_family = {p.family: p for p in parts_by_seed[0]}
    foil = by_family["thin_plate"]
    assert np.min(foil.extent) == pytest.approx(10.0, abs=1e-4)
    assert wall_thickness(foil.mesh) == pytest.approx(10.0, abs=1e-3)
    plate = by_family["pierced_plate"]
    assert 15.0 <= np.min(plate.extent) <= 30.0
    assert plate.mesh.euler_number < 2  # it has through-holes (genus ≥ 1)


def test_thin_and_slender_families_are_thin_and_slender(parts_by_seed):
    """Plates and foil parts 8–30 µm thick, pins with length / diameter 5–20."""
    for seed in SEEDS:
        by_family = {p.family: p for p in parts_by_seed[seed]}
        for family in ("mems_plate", "thin_gear", "spring"):
            part = by_family[family]
            thickness = float(np.min(part.extent))
            assert 8.0 - 1e-3 <= thickness <= 30.0 + 1e-3, (part.name, part.extent)
        plate = by_family["mems_plate"]
        assert 100.0 <= plate.size <= 500.0
        pin = by_family["pin"]
        ext = np.sort(pin.extent)
        head = "head" in pin.description
        ratio = ext[2] / (ext[0] if not head else float(pin.description.split("Ø")[1].split()[0]))
        assert 5.0 - 1e-6 <= ratio <= 20.0 + 1e-6, (pin.name, pin.description)


def test_same_seed_gives_identical_bytes(parts_by_seed):
    again = corpus(0)
    for first, second in zip(parts_by_seed[0], again, strict=True):
        assert first.ply_bytes() == second.ply_bytes(), first.name


def test_one_family_does_not_depend_on_the_others(parts_by_seed):
    """Each family draws from its own stream, whatever else is generated."""
    for seed in (0, 2):
        for part in parts_by_seed[seed][::4]:
            alone = corpus(seed, families=[part.family])[0]
            assert alone.ply_bytes() == part.ply_bytes()
    a = family_rng("gear", 1).random(4)
    np.testing.assert_array_equal(a, family_rng("gear", 1).random(4))
    assert not np.array_equal(a, family_rng("ring", 1).random(4))
    assert not np.array_equal(a, family_rng("gear", 2).random(4))


def test_different_seeds_give_genuinely_different_parts(parts_by_seed):
    for k, family in enumerate(family_names()):
        meshes = [parts_by_seed[s][k] for s in SEEDS]
        assert len({p.ply_bytes() for p in meshes}) == len(SEEDS), family
        assert len({p.description for p in meshes}) == len(SEEDS), family
    # Not jitter: over the held-out seeds, sizes move by tens of percent, not by a few.
    spreads = []
    for k in range(len(family_names())):
        sizes = [parts_by_seed[s][k].size for s in SEEDS]
        spreads.append(max(sizes) / min(sizes))
    assert np.median(spreads) > 1.2, spreads


def test_bad_seed_and_family_are_refused():
    with pytest.raises(ValueError, match="non-negative integer, got -1"):
        corpus(-1)
    with pytest.raises(ValueError, match=r"non-negative integer, got 1\.5"):
        make_part("gear", 1.5)
    with pytest.raises(ValueError, match="unknown part family 'sprocket'; families: block"):
        make_part("sprocket")


def test_part_arrays_are_read_only(parts_by_seed):
    part = parts_by_seed[0][0]
    with pytest.raises(ValueError):
        part.mesh.vertices[0, 0] = 1.0


def test_write_corpus_writes_one_ply_per_part(parts_by_seed, tmp_path):
    paths = write_corpus(tmp_path / "corpus", seed=1)
    assert [p.name for p in paths] == [f"{f}-s1.ply" for f in family_names()]
    for path, part in zip(paths, parts_by_seed[1], strict=True):
        assert path.read_bytes() == part.ply_bytes(), part.name
    gear = next(p for p in parts_by_seed[1] if p.family == "gear")
    loaded = trimesh.load(tmp_path / "corpus" / "gear-s1.ply", process=False)
    np.testing.assert_array_equal(np.asarray(loaded.vertices), np.asarray(gear.mesh.vertices))
    # A file that already holds the part's bytes is left alone (same inode, same mtime).
    before = paths[0].stat()
    assert write_part(parts_by_seed[1][0], tmp_path / "corpus") == paths[0]
    after = paths[0].stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert not list((tmp_path / "corpus").glob(".*tmp"))


# -- the wall-thickness measure against boxes of known thickness ----------------------


@pytest.mark.parametrize("thickness", [3.0, 10.0, 15.0])
def test_wall_thickness_of_a_plate(thickness):
    plate = finish_mesh(extrude(box(0, 0, 120, 80), 0, thickness))
    assert wall_thickness(plate) == pytest.approx(thickness, abs=1e-4)
    assert wall_thickness(plate, limit=2.0) == 2.0


def test_wall_thickness_between_a_hole_and_the_edge():
    # A hole of radius 20 whose edge comes within 6 µm of the plate's side.
    plan = box(0, 0, 150, 100).difference(disc(26, 50, 20))
    plate = finish_mesh(extrude(plan, 0, 40))
    wall, where = thinnest_wall(plate)
    assert wall == pytest.approx(6.0, abs=0.1)
    assert where[0] < 30
    thick = finish_mesh(extrude(box(0, 0, 150, 100).difference(disc(75, 50, 20)), 0, 40))
    assert wall_thickness(thick) == 2 * MIN_WALL_UM  # 30 µm walls: beyond the limit


def test_wall_thickness_ignores_corners_but_sees_knife_edges():
    # An L profile (90° corners) and a box cut by a slanted plane: an 84° corner.
    ell = finish_mesh(union(extrude(box(0, 0, 200, 15), 0, 50), extrude(box(0, 0, 15, 150), 0, 50)))
    assert wall_thickness(ell) == pytest.approx(15.0, abs=1e-4)
    cutter = extrude(box(-10, 0, 300, 100), -10, 100)
    cutter.apply_transform(trimesh.transformations.rotation_matrix(math.radians(6), [0, 0, 1]))
    corner = finish_mesh(difference(extrude(box(0, -100, 200, 100), 0, 50), cutter))
    assert wall_thickness(corner) == 2 * MIN_WALL_UM
    # A wedge running out to a 4 µm edge at 10°: a real thin wall, seen.
    wedge = prism_xz([(0, 0), (200, 0), (200, 4), (0, 39.3)], 0, 80)
    assert wall_thickness(finish_mesh(wedge)) < 5.0


# -- command line and docs --------------------------------------------------------------


def test_cli_writes_renders_and_lists(tmp_path, capsys):
    png = tmp_path / "sheet.png"
    args = ["--write", str(tmp_path / "ply"), "--seed", "2", "--family", "wedge"]
    assert main([*args, "--family", "cross", "--render", str(png), "--contacts"]) == 0
    out = capsys.readouterr()
    assert sorted(p.name for p in (tmp_path / "ply").iterdir()) == ["cross-s2.ply", "wedge-s2.ply"]
    assert png.stat().st_size > 5_000
    lines = out.out.strip().splitlines()
    assert lines[0].split()[:3] == ["name", "family", "extent"]
    assert lines[0].split()[-2:] == ["contacts", "drawn"]
    assert "vol/hull" in lines[0]
    assert lines[1].startswith("wedge-s2") and lines[2].startswith("cross-s2")
    assert "contact sheet" in out.err
    assert main(["--markdown", "--walls", "--family", "wedge"]) == 0
    table = capsys.readouterr().out
    assert "| `wedge` | wedge |" in table and "| wall [µm] |" in table
    with pytest.raises(SystemExit):
        main(["--seed", "-3"])
    assert "non-negative" in capsys.readouterr().err


def test_docs_list_every_family():
    doc = (REPO / "docs" / "reach-corpus.md").read_text()
    for name in family_names():
        assert f"`{name}`" in doc, name
    assert (REPO / "docs" / "img" / "reach-corpus.png").stat().st_size > 10_000
