"""The planner node's ROS-free logic: its settings (parameter checks) and its planner pool
(object intake with the node's limits, least-recently-used planners, graph source).

The node itself (``tests/ros/test_planner_node.py``) reads the parameters over ROS; here
the same checks run on plain values, and the pool runs with a stand-in planner so no graph
is built.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import pytest

from probe_common.probes import default_probe_set
from probe_planner import planner_pool
from probe_planner.core.errors import ConfigError, MeshError, UnknownObjectError
from probe_planner.core.graph_cache import default_cache_dir
from probe_planner.core.params import PlannerParams
from probe_planner.planner_pool import GraphSource, PlannerPool, log_name, params_label
from probe_planner.settings import (
    ADHESION_MODELS,
    PARAMETERS,
    PlannerSettings,
    adhesion_name,
)


def _defaults() -> dict:
    return {key: default for key, (default, _) in PARAMETERS.items()}


# --------------------------------------------------------------------------------------
# Settings


def test_the_declared_defaults_give_the_shipped_settings():
    settings = PlannerSettings.from_values(_defaults())
    assert settings.params == PlannerParams()
    assert settings.cache_dir == default_cache_dir() and settings.objects_dir is None
    assert (settings.default_time_limit, settings.frame_id, settings.preload) == (10.0, "world", ())
    assert settings.planner_cache_size == 8 and settings.probes_config is None


def test_values_are_converted():
    values = {
        **_defaults(),
        "default_sampling": "ico",
        "default_generations": 2,
        "default_adhesion": "none",
        "cache_dir": "~/graphs",
        "preload": ["cam"],
    }
    settings = PlannerSettings.from_values(values)
    assert settings.params == PlannerParams(sampling="ico", generations=2, adhesion=False)
    assert settings.cache_dir == Path("~/graphs").expanduser() and settings.preload == ("cam",)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"default_sampling": "cube"}, "default_sampling must be one of"),
        ({"default_adhesion": "sticky"}, "default_adhesion must be one of"),
        ({"default_generations": 0}, r"default_generations must be an integer 1\.\.8"),
        ({"default_generations": True}, r"default_generations must be an integer 1\.\.8"),
        ({"planner_cache_size": True}, "planner_cache_size must be an integer >= 1"),
        ({"default_time_limit": -1.0}, "default_time_limit must be > 0"),
        ({"default_time_limit": math.inf}, "default_time_limit must be > 0"),
        ({"planner_cache_size": 0}, "planner_cache_size must be an integer >= 1"),
        ({"objects_dir": "/no/such/dir"}, "objects_dir '/no/such/dir' is not a directory"),
        ({"frame_id": ""}, "frame_id must not be empty"),
        ({"objects_uri": "file:///srv/objects"}, "objects_uri must be a URI with a scheme"),
        ({"objects_uri": "objects"}, "objects_uri must be a URI with a scheme"),
        ({"theta_samp": 0.0}, r"theta_samp must be a number in \(0, π\]"),
        ({"theta_samp": True}, r"theta_samp must be a number in \(0, π\]"),
        ({"theta_samp": math.pi / 6}, "default_generations 8 at theta_samp 0.5236 rad reach 240°"),
    ],
)
def test_bad_values_are_refused_with_a_clear_message(changes, message):
    with pytest.raises(ConfigError, match=message):
        PlannerSettings.from_values({**_defaults(), **changes})


def test_adhesion_names_round_trip():
    assert {adhesion_name(flag): flag for flag in (False, True)} == ADHESION_MODELS


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("max_mesh_bytes", 0),
        ("max_mesh_bytes", 50_000_001),
        ("max_mesh_faces", -1),
        ("max_mesh_faces", 500_001),
        ("max_mesh_faces", 10.5),
        ("max_mesh_faces", True),
    ],
)
def test_mesh_limit_parameters_are_checked(name, value):
    """Limits can only tighten the loader's own caps (which bound reading a file)."""

    values = {key: default for key, (default, _) in PARAMETERS.items()}
    assert PlannerSettings.from_values(values).max_mesh_faces == 500_000
    with pytest.raises(ConfigError, match=rf"{name} must be an integer 1\.\.\d+, got {value!r}"):
        PlannerSettings.from_values({**values, name: value})


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"default_units": "ft"}, r"default_units must be one of nm, um, mm, cm, m, in, got 'ft'"),
        ({"min_extent_um": 6000.0}, r"must satisfy 0 <= min < max < inf, got 6000\.0 and 5000\.0"),
        ({"max_extent_um": "big"}, r"max_extent_um must be a number \[µm\], got 'big'"),
        ({"n_contacts": 2}, r"n_contacts must be an integer in 4\.\.200, got 2"),
    ],
)
def test_intake_parameters_are_checked(changes, message):

    values = {key: default for key, (default, _) in PARAMETERS.items()}
    settings = PlannerSettings.from_values(values)
    assert (settings.default_units, settings.extent_range) == ("um", (20.0, 5000.0))
    with pytest.raises(ConfigError, match=message):
        PlannerSettings.from_values({**values, **changes})


# --------------------------------------------------------------------------------------
# Planner pool


@dataclass
class _Stats:
    from_cache: bool
    nodes: int = 1
    rotation_edges: int = 0
    gait_edges: int = 0


@dataclass
class _Graph:
    stats: _Stats


class _FakePlanner:
    """Stands in for core.planner.Planner: records its inputs, builds no graph. The first
    planner of a test "builds" its graph, later ones "load" it (as from the disk cache)."""

    built: list[_FakePlanner] = []  # noqa: RUF012 (the test's record of planners made)

    def __init__(self, obj, probes, params, *, cache_dir, progress):
        self.obj, self.probes, self.params, self.cache_dir = obj, probes, params, cache_dir
        self.graph = _Graph(_Stats(from_cache=bool(_FakePlanner.built)))
        _FakePlanner.built.append(self)
        progress("stability: done")


@pytest.fixture
def pool(monkeypatch, tmp_path):
    monkeypatch.setattr(_FakePlanner, "built", [])
    monkeypatch.setattr(planner_pool, "Planner", _FakePlanner)
    values = {**_defaults(), "planner_cache_size": 2, "cache_dir": str(tmp_path)}
    lines: list[str] = []
    pool = PlannerPool(PlannerSettings.from_values(values), default_probe_set(), log=lines.append)
    pool.lines = lines
    return pool


def test_the_pool_holds_planners_least_recently_used_first_out(pool):
    cam, bracket = (pool.resolve(name, units=None, body=None) for name in ("cam", "bracket"))
    a = PlannerParams(generations=2)
    b = PlannerParams(generations=3)
    first, source = pool.planner_and_source(cam, a)
    assert source is GraphSource.BUILT and len(pool) == 1
    assert first.cache_dir == pool.settings.cache_dir and first.params == a
    assert pool.planner_and_source(cam, a) == (first, GraphSource.MEMORY)
    second, source = pool.planner_and_source(cam, b)
    assert source is GraphSource.DISK_CACHE and second is not first
    pool.planner_and_source(cam, a)  # a is now the most recently used
    pool.planner_and_source(bracket, a)  # over the size of 2: b goes
    assert len(pool) == 2
    assert pool.planner_and_source(cam, a)[1] is GraphSource.MEMORY
    assert pool.planner_and_source(cam, b)[1] is GraphSource.DISK_CACHE
    label = f"cam ({params_label(a)})"
    assert f"{label}: loading or building the graph" in pool.lines
    assert f"{label}: stability: done" in pool.lines
    assert any(line.startswith(f"{label}: ready in ") for line in pool.lines)


def test_the_pool_applies_the_node_mesh_limits(pool):
    cam = pool.resolve("cam", units=None, body=None)
    size = os.stat(cam.source).st_size
    with pytest.raises(MeshError, match=rf"too big: {size} bytes > max_mesh_bytes={size - 1}"):
        planner_pool.check_mesh_limits(cam, size - 1, len(cam.faces))
    faces = len(cam.faces)
    with pytest.raises(MeshError, match=rf"too many faces: {faces} > max_mesh_faces={faces - 1}"):
        planner_pool.check_mesh_limits(cam, size, faces - 1)
    planner_pool.check_mesh_limits(cam, size, faces)
    tight = PlannerPool(
        PlannerSettings.from_values({**_defaults(), "max_mesh_faces": faces - 1}),
        default_probe_set(),
    )
    with pytest.raises(MeshError, match="max_mesh_faces"):
        tight.resolve("cam", units=None, body=None)


def test_unknown_objects_are_named_and_long_names_elided(pool):
    with pytest.raises(UnknownObjectError, match="teapot"):
        pool.resolve("teapot", units=None, body=None)
    assert log_name("cam") == "'cam'"
    long = "x" * 500
    assert log_name(long) == f"{'x' * planner_pool.LOG_NAME_LENGTH!r}... (500 characters)"


def test_the_pool_parses_a_mesh_again_only_when_its_content_changes(pool, monkeypatch, tmp_path):
    from probe_planner.core import objects

    parts = tmp_path / "parts"
    parts.mkdir()
    mesh = parts / "part.ply"
    mesh.write_bytes(objects.bundled_object_path("lpart").read_bytes())
    pool.settings = PlannerSettings.from_values(
        {**_defaults(), "objects_dir": str(parts), "planner_cache_size": 2, "min_extent_um": 0.01}
    )
    loads: list[str] = []
    real_load = objects.load_object

    def counting_load(path, *args, **kwargs):
        loads.append(str(path))
        return real_load(path, *args, **kwargs)

    monkeypatch.setattr(objects, "load_object", counting_load)
    first = pool.resolve("part", units=None, body=None)
    assert pool.resolve("part.ply", units=None, body=None) is first  # same file, same bytes
    assert len(loads) == 1
    # Read in other units: another object (another scale), parsed once.
    in_nm = pool.resolve("part", units="nm", body=None)
    assert in_nm is not first and in_nm.scale != first.scale and len(loads) == 2
    # Same name, new content (an edited file): parsed again, a new digest for the pool key.
    mesh.write_bytes(objects.bundled_object_path("cam").read_bytes())
    edited = pool.resolve("part", units=None, body=None)
    assert len(loads) == 3 and edited.digest != first.digest
    assert len(edited.faces) != len(first.faces)
    # Limits are checked on every request, cached object or not.
    values = {**_defaults(), "objects_dir": str(parts), "min_extent_um": 0.01}
    pool.settings = PlannerSettings.from_values({**values, "max_mesh_faces": len(edited.faces) - 1})
    with pytest.raises(MeshError, match="max_mesh_faces"):
        pool.resolve("part", units=None, body=None)
    assert len(loads) == 3  # refused from the pool's copy, not by parsing the file again
    # A file that disappears is unknown, not served from memory.
    mesh.unlink()
    with pytest.raises(UnknownObjectError, match="no such mesh file"):
        pool.resolve("part", units=None, body=None)
