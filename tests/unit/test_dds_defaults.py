"""Discovery defaults to localhost in every entry point, and stays overridable."""

import ast
from pathlib import Path

import pytest

from probe_common.ros.dds import apply_dds_defaults

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"


def test_unset_range_becomes_localhost():
    env = {}
    assert apply_dds_defaults(env) == "LOCALHOST"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


@pytest.mark.parametrize("value", ["SUBNET", "SYSTEM_DEFAULT", "OFF"])
def test_an_explicit_range_is_kept(value):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": value}
    assert apply_dds_defaults(env) == value
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == value


def test_network_opt_in_leaves_the_variable_unset():
    env = {"PROBE_DDS_ALLOW_NETWORK": "1"}
    assert apply_dds_defaults(env) == "SYSTEM_DEFAULT"
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in env


def _calls(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            out.append((node.lineno, name))
    return sorted(out)


def test_every_rclpy_init_is_preceded_by_the_defaults():
    inits = 0
    for path in SRC.rglob("*.py"):
        if "core" in path.parts:
            continue
        calls = _calls(ast.parse(path.read_text()))
        for lineno, name in calls:
            if name != "init":
                continue
            inits += 1
            before = [n for ln, n in calls if ln < lineno]
            assert "apply_dds_defaults" in before, f"{path}:{lineno} initialises rclpy first"
    assert inits >= 5
