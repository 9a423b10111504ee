"""Every package declares exactly what it imports at run time (package.xml), no more, no less.

A package's imports are the top-level modules its ``*.py`` files import (``ast``, absolute
imports) plus the packages of the ROS type names it names as strings (``"sensor_msgs/msg/
JointState"``: the recorder imports those by name). Its declarations are the rosdep keys of
``<exec_depend>`` and, for the Python libraries without a rosdep key, the PyPI names of
``<export><pip_depend>`` (requirements-core.txt pins them). The product packages must not
carry the tooling's needs (benchmarks, plots of tooling, load tools): those live in
probe_tools, which is checked by the same rule.
"""

from __future__ import annotations

import ast
import functools
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
PRODUCT = [
    "probe_common",
    "probe_planner",
    "probe_driver",
    "probe_driver_sim",
    "probe_cell",
    "probe_executive",
]
PACKAGES = [*PRODUCT, "probe_tools"]
#: Tooling-only libraries (benchmarks, plots, load tools): never in the planner's manifest.
TOOLING = {
    "networkx": "python3-networkx",
    "matplotlib": "python3-matplotlib",
    "psutil": "python3-psutil",
    "imageio": "python3-imageio",
    "PIL": "python3-pil",
}
#: Import names of declarations whose import name is not the key's (``python3-X`` imports
#: ``X``, a ROS package imports its own name, a PyPI name with ``-`` imports ``_``).
IMPORT_NAME = {
    "python3-yaml": "yaml",
    "python3-pil": "PIL",
    "mcap-ros2-support": "mcap_ros2",
}
#: Modules that belong to another import's declaration.
PROVIDED_BY = {"mpl_toolkits": "matplotlib"}
#: Declared without an import: a library the package imports loads them at run time.
LOADED_BY = {
    "rtree": ("trimesh", "spatial index of mesh.contains and ray queries"),
    "manifold3d": ("trimesh", 'booleans and extrusions, engine="manifold"'),
    "fast_simplification": ("trimesh", "simplify_quadric_decimation"),
}
ROS_TYPE = re.compile(r"([a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z]\w*")


@functools.cache
def _imports(package: Path) -> frozenset[str]:
    """Top-level modules imported or named as ROS types under ``package`` (scanned once)."""
    tops = set()
    for path in package.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                tops |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                tops.add(node.module.split(".")[0])
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                if m := ROS_TYPE.fullmatch(node.value):
                    tops.add(m.group(1))
    return frozenset(tops)


def _import_name(key: str) -> str:
    if key in IMPORT_NAME:
        return IMPORT_NAME[key]
    return key.removeprefix("python3-").replace("-", "_")


def _declared(package: str) -> dict[str, str]:
    """{import name: declaration} of ``<exec_depend>`` and ``<export><pip_depend>``."""
    root = ET.parse(SRC / package / "package.xml").getroot()
    keys = [e.text.strip() for e in root.iter("exec_depend")]
    keys += [e.text.strip() for e in root.iter("pip_depend")]
    return {_import_name(k): k for k in keys}


def _third_party(package: str) -> set[str]:
    """Imported modules that are not the standard library's or the package's own."""
    imported = {PROVIDED_BY.get(m, m) for m in _imports(SRC / package / package)}
    return imported - set(sys.stdlib_module_names) - {package, "__future__"}


@pytest.mark.parametrize("package", PACKAGES)
def test_every_import_is_declared(package):
    undeclared = sorted(_third_party(package) - set(_declared(package)))
    assert not undeclared, f"{package} imports {undeclared} without declaring them (package.xml)"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_declaration_is_imported(package):
    imported = _third_party(package)
    unused = sorted(
        key
        for name, key in _declared(package).items()
        if name not in imported and not (name in LOADED_BY and LOADED_BY[name][0] in imported)
    )
    assert not unused, f"{package}/package.xml declares {unused}, which it never imports"


@pytest.mark.parametrize("package", PACKAGES)
def test_setup_py_requires_only_setuptools(package):
    """Run-time dependencies come from package.xml (rosdep) and requirements-core.txt."""
    tree = ast.parse((SRC / package / "setup.py").read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "")]
    setup = next(c for c in calls if c.func.id == "setup")
    kw = {k.arg: k.value for k in setup.keywords}
    assert ast.literal_eval(kw["install_requires"]) == ["setuptools"]


@pytest.mark.parametrize("package", PRODUCT)
def test_product_manifest_and_imports_leave_tooling_out(package):
    declared = set(_declared(package).values())
    imported = _imports(SRC / package / package)
    for module, key in TOOLING.items():
        if package == "probe_cell" and module in ("matplotlib", "PIL"):
            continue  # the review's figures and GIF are the cell's own output
        assert key not in declared, f"{package}/package.xml declares {key}"
        assert module not in imported, f"{package} imports {module}"


def test_the_scan_sees_imports_and_type_names():
    assert {"numpy", "scipy", "trimesh"} <= _imports(SRC / "probe_planner" / "probe_planner")
    # The recorder subscribes to /joint_states by type name only.
    assert "sensor_msgs" in _imports(SRC / "probe_cell" / "probe_cell")
    assert _import_name("mcap-ros2-support") == "mcap_ros2"
    assert _import_name("python3-yaml") == "yaml" and _import_name("rclpy") == "rclpy"
