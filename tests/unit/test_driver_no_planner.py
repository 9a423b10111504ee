"""The driver loads no planner module (docs/driver.md): it depends on probe_common only.

Every module of ``probe_driver`` (the driver interface) and ``probe_driver_sim`` (the
simulator) is imported in a fresh interpreter; afterwards no ``probe_planner`` module may be
in ``sys.modules``. The manifests say the same.
"""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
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


def test_manifests_declare_probe_common_not_the_planner():
    for package in DRIVER_PACKAGES:
        root = ET.parse(SRC / package / "package.xml").getroot()
        declared = {e.text for e in root.iter("exec_depend")}
        assert "probe_common" in declared, package
        assert "probe_planner" not in declared, package
