"""What a module loads, seen in a fresh interpreter (``sys.modules`` after the imports).

- every module of ``probe_driver`` (the driver interface) and ``probe_driver_sim`` (the
  simulator) loads no ``probe_planner`` module (docs/driver.md: the driver depends on
  probe_common only; tests/unit/test_driver_no_planner.py checks the manifests);
- the driver's pure modules load no ROS (no rclpy, rosidl or message package);
- ``probe-plan --help`` and a bad argument answer before numpy's heavy neighbours are
  imported (docs/benchmarks.md, "CLI").

Each child interpreter imports a good part of the stack, which is why these are not in the
unit tier; the core's own imports are checked in test_foundation_core_no_ros.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
DRIVER_PACKAGES = ("probe_driver", "probe_driver_sim")


def driver_modules() -> list[str]:
    """Dotted names of every module of probe_driver and probe_driver_sim."""
    names = []
    for package in DRIVER_PACKAGES:
        root = SRC / package
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _loaded_after_import(names: list[str]) -> list[str]:
    code = (
        "import importlib, json, sys\n"
        "for name in json.loads(sys.argv[1]):\n"
        "    importlib.import_module(name)\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, json.dumps(names)],
        capture_output=True,
        text=True,
        timeout=90,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_every_driver_module_imports_without_the_planner():
    names = driver_modules()
    assert {"probe_driver_sim.node", "probe_driver.validation"} <= set(names)
    loaded = _loaded_after_import(names)
    assert set(names) <= set(loaded)  # the check did import them all
    assert "probe_common.cones" in loaded  # and sees what they pulled in
    assert [m for m in loaded if m.split(".")[0] == "probe_planner"] == []


def test_core_modules_import_no_ros():
    code = (
        "import sys, json\n"
        "import probe_driver.stages, probe_driver.profiles, probe_driver.plan_records\n"
        "import probe_driver.segments, probe_driver.trajectory\n"
        "import probe_driver.validation, probe_driver_sim.driver\n"
        "import probe_driver_sim.config, probe_driver_sim.synthetic\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith(('rclpy', 'rosidl'))"
        " or m.endswith('_msgs') or '_msgs.' in m)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []


def test_help_and_argument_errors_load_no_planning_stack():
    """`probe-plan --help` (and a bad argument) answer before numpy and the planning stack
    are imported: the parser needs only light modules (docs/benchmarks.md, "CLI")."""
    import subprocess
    import sys

    heavy = ("numpy", "trimesh", "scipy", "numba", "shapely", "osqp", "manifold3d")
    code = (
        "import sys\n"
        "from probe_planner.cli.plan import build_parser\n"
        "p = build_parser()\n"
        "p.format_help()\n"
        "try:\n"
        "    p.parse_args(['--object', 'cam', '--goal', '1,2'])\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print(','.join(m for m in {heavy!r} if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert out.stdout.strip() == "", f"--help imported {out.stdout.strip()}"
