"""Probe layout records, the shipped default layout and YAML validation."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from probe_common.probes import (
    AXIS_SEPARATION_MARGIN,
    Probe,
    ProbeSet,
    default_probe_set,
    load_probe_set,
)
from probe_planner.core.errors import ConfigError

SQUARE = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, -1.0, 0]])


def default_dict() -> dict:
    return copy.deepcopy(default_probe_set().to_dict())


def write(tmp_path: Path, data, name: str = "probes.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return path


def conventional_layout(half_angle: float) -> dict:
    """All four probes from above at 45° elevation, azimuths 0, 90, 180, 270°."""
    data = default_dict()
    for k, entry in enumerate(data["probes"]):
        azimuth = math.radians(90.0 * k)
        entry["axis"] = [
            math.cos(azimuth) / math.sqrt(2.0),
            math.sin(azimuth) / math.sqrt(2.0),
            1.0 / math.sqrt(2.0),
        ]
        entry["half_angle"] = half_angle
    return data


def test_default_layout_is_the_square_with_documented_values():
    probes = default_probe_set()
    assert probes.ids == (1, 2, 3, 4) and len(probes) == 4
    np.testing.assert_allclose(probes.axes_world, SQUARE, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(probes.axes_world, axis=1), 1.0, atol=1e-15)
    angles = np.degrees(np.arccos(np.clip(probes.axes_world @ probes.axes_world.T, -1, 1)))
    # Two opposed pairs (1–3, 2–4), neighbours 90° apart, all in the horizontal plane.
    np.testing.assert_allclose(angles[[0, 1], [2, 3]], 180.0, atol=1e-9)
    np.testing.assert_allclose(angles[[0, 0, 1, 2], [1, 3, 2, 3]], 90.0, atol=1e-9)
    np.testing.assert_array_equal(probes.axes_world[:, 2], 0.0)
    np.testing.assert_array_equal(probes.half_angles, np.full(4, math.pi / 6))
    np.testing.assert_array_equal(probes.lengths, np.full(4, 2000.0))
    for probe in probes:
        np.testing.assert_array_equal(probe.stage_min, [-5000.0] * 3)
        np.testing.assert_array_equal(probe.stage_max, [5000.0] * 3)
        assert (probe.max_speed, probe.max_accel, probe.retract_distance) == (200.0, 1000.0, 150.0)
    assert default_probe_set() is probes  # cached, immutable


def test_to_list_is_the_plan_json_form():
    entries = default_probe_set().to_list()
    assert [sorted(entry) for entry in entries] == [["axis", "half_angle", "id", "length"]] * 4
    assert json.loads(json.dumps(entries)) == entries
    assert entries[2]["id"] == 3
    np.testing.assert_allclose(entries[2]["axis"], SQUARE[2])


def test_yaml_round_trip(tmp_path):
    probes = default_probe_set()
    path = write(tmp_path, probes.to_dict())
    again = load_probe_set(path)
    assert again == probes
    assert ProbeSet.from_dict(probes.to_dict()) == probes
    assert hash(again) == hash(probes)
    # Entries in any order come back in id order.
    data = default_dict()
    data["probes"].reverse()
    assert load_probe_set(write(tmp_path, data, "reversed.yaml")) == probes


def test_records_are_immutable():
    probe = default_probe_set()[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        probe.half_angle = 0.1
    with pytest.raises(ValueError, match="read-only"):
        probe.axis_world[0] = 0.0
    with pytest.raises(ValueError, match="read-only"):
        probe.stage_min[0] = 0.0


def test_small_axis_deviation_is_normalised_large_is_refused(tmp_path):
    data = default_dict()
    data["probes"][0]["axis"] = [0.99999, 0.0, 0.0]  # written to 5 digits
    probes = load_probe_set(write(tmp_path, data))
    assert np.linalg.norm(probes[0].axis_world) == pytest.approx(1.0, abs=1e-15)
    data["probes"][0]["axis"] = [1.0, 1.0, 1.0]
    with pytest.raises(ConfigError, match=r"probe 1 axis must be a unit vector.*norm 1\.73205"):
        load_probe_set(write(tmp_path, data))


@pytest.mark.parametrize(
    ("axis", "match"),
    [
        ([0.0, 0.0, 0.0], "probe 2 axis must be a non-zero unit vector"),
        ([float("nan"), 0.0, 1.0], "probe 2 axis must be finite"),
        ([0.0, 1.0], "probe 2 axis must be a list of 3 numbers"),
        ("up", "probe 2 axis must be a list of 3 numbers"),
    ],
)
def test_bad_axes_are_refused(tmp_path, axis, match):
    data = default_dict()
    data["probes"][1]["axis"] = axis
    with pytest.raises(ConfigError, match=match):
        load_probe_set(write(tmp_path, data))


def test_nan_written_in_yaml_is_refused(tmp_path):
    text = write(tmp_path, default_dict()).read_text()
    text = text.replace("- 1.0\n", "- .nan\n", 1)
    with pytest.raises(ConfigError, match="probe 1 axis must be finite"):
        load_probe_set(write(tmp_path, text, "nan.yaml"))


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("half_angle", 1.6, "probe 3 half_angle must be < π/2"),
        ("half_angle", 0.0, "probe 3 half_angle must be finite and > 0"),
        ("length", -1.0, "probe 3 length must be finite and > 0"),
        ("max_speed", 0.0, "probe 3 max_speed"),
        ("max_accel", "fast", "probe 3 max_accel must be a number"),
        ("max_accel", True, "probe 3 max_accel must be a number"),
        ("retract_distance", -5.0, "probe 3 retract_distance must be finite and >= 0"),
        ("stage_min", [0.0, -5000.0, -5000.0], None),  # valid: still below stage_max
        ("stage_max", [5000.0, -6000.0, 5000.0], "probe 3 stage_min must be < stage_max"),
        ("id", 7, "probe id must be an integer 1..4, got 7"),
        ("id", 2.5, "probe id must be an integer"),
    ],
)
def test_bad_values_name_the_probe_and_key(tmp_path, key, value, match):
    data = default_dict()
    data["probes"][2][key] = value
    path = write(tmp_path, data)
    if match is None:
        assert load_probe_set(path)[2].stage_min[0] == 0.0
        return
    with pytest.raises(ConfigError, match=match):
        load_probe_set(path)


def test_retract_distance_zero_is_allowed(tmp_path):
    data = default_dict()
    data["probes"][0]["retract_distance"] = 0
    assert load_probe_set(write(tmp_path, data))[0].retract_distance == 0.0


def test_missing_and_unknown_keys(tmp_path):
    data = default_dict()
    del data["probes"][3]["max_accel"]
    del data["probes"][3]["length"]
    with pytest.raises(ConfigError, match=r"probe 4: missing key.*length, max_accel"):
        load_probe_set(write(tmp_path, data))
    data = default_dict()
    data["probes"][0]["colour"] = "red"
    with pytest.raises(ConfigError, match=r"probe 1: unknown key.*colour"):
        load_probe_set(write(tmp_path, data))
    with pytest.raises(ConfigError, match=r"unknown key.*layout_name"):
        load_probe_set(write(tmp_path, {**default_dict(), "layout_name": "x"}))
    with pytest.raises(ConfigError, match="missing key probes"):
        load_probe_set(write(tmp_path, {}))


@pytest.mark.parametrize("count", [0, 3, 5])
def test_wrong_probe_count(tmp_path, count):
    data = default_dict()
    entries = data["probes"]
    data["probes"] = (entries * 2)[:count]
    with pytest.raises(ConfigError, match=f"need exactly 4 probes, got {count}"):
        load_probe_set(write(tmp_path, data))


def test_duplicate_ids(tmp_path):
    data = default_dict()
    data["probes"][3]["id"] = 1
    with pytest.raises(ConfigError, match=r"ids must be 1..4 once each, got \[1, 2, 3, 1\]"):
        load_probe_set(write(tmp_path, data))


def test_axes_too_close_are_refused_naming_the_pair(tmp_path):
    data = default_dict()
    # Probe 3 at 50° from probe 1: less than 2·30° + margin.
    a1 = SQUARE[0]
    helper = np.cross(a1, [0.0, 0.0, 1.0])
    helper /= np.linalg.norm(helper)
    data["probes"][2]["axis"] = (
        math.cos(math.radians(50)) * a1 + math.sin(math.radians(50)) * helper
    ).tolist()
    with pytest.raises(ConfigError, match=r"probes 1 and 3: axes are 50\.00° apart"):
        load_probe_set(write(tmp_path, data))


def test_conventional_layout_from_above_is_refused_at_pi_over_6(tmp_path):
    # Neighbouring axes 60° apart = φ1 + φ2: the cones share a generator.
    with pytest.raises(ConfigError, match=r"probes 1 and 2: axes are 60\.00° apart"):
        load_probe_set(write(tmp_path, conventional_layout(math.pi / 6)))
    # With thinner probes it is a valid (if poorer) layout.
    thin = load_probe_set(write(tmp_path, conventional_layout(0.4), "thin.yaml"))
    cosines = thin.axes_world @ thin.axes_world.T
    assert sorted(np.round(np.degrees(np.arccos(np.clip(cosines[0, 1:], -1, 1))), 6)) == [
        60.0,
        60.0,
        90.0,
    ]


def test_axis_margin_is_configurable(tmp_path):
    path = write(tmp_path, conventional_layout(math.radians(28.0)))  # 60° vs 56° + margin
    with pytest.raises(ConfigError, match="probes 1 and 2"):
        load_probe_set(path)
    assert AXIS_SEPARATION_MARGIN > math.radians(4.0)
    assert len(load_probe_set(path, axis_margin=math.radians(2.0))) == 4
    with pytest.raises(ConfigError, match="axis_margin"):
        load_probe_set(path, axis_margin=-1.0)


def test_probe_set_constructor_checks():
    probes = default_probe_set().probes
    with pytest.raises(ConfigError, match="exactly 4 probes, got 3"):
        ProbeSet(probes[:3])
    with pytest.raises(ConfigError, match=r"ids must be 1..4 in order, got \[2, 1, 3, 4\]"):
        ProbeSet((probes[1], probes[0], probes[2], probes[3]))
    # Even without a margin, axes at most φ_i + φ_j apart are refused.
    overlapping = dataclasses.replace(probes[1], axis_world=probes[0].axis_world)
    with pytest.raises(ConfigError, match=r"probes 1 and 2: axes are 0\.00° apart"):
        ProbeSet((probes[0], overlapping, probes[2], probes[3]))
    assert Probe.from_dict(probes[0].to_dict()) == probes[0]


def test_file_and_syntax_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read probe layout"):
        load_probe_set(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_probe_set(write(tmp_path, "probes: [\n  - id: 1\n   axis: {", "broken.yaml"))
    with pytest.raises(ConfigError, match="must be a mapping"):
        load_probe_set(write(tmp_path, "- 1\n- 2\n", "list.yaml"))
    with pytest.raises(ConfigError, match="a probe entry must be a mapping"):
        load_probe_set(write(tmp_path, "probes: [1, 2, 3, 4]\n", "scalars.yaml"))
    # Messages name the file.
    with pytest.raises(ConfigError, match=r"scalars\.yaml"):
        load_probe_set(tmp_path / "scalars.yaml")


def test_shipped_yaml_is_package_data():
    import probe_common

    path = Path(probe_common.__file__).parent / "config" / "probes.yaml"
    assert load_probe_set(path) == default_probe_set()
