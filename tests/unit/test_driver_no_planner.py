"""The driver loads no planner module (docs/driver.md): it depends on probe_common only.

The manifests of ``probe_driver`` (the driver interface) and ``probe_driver_sim`` (the
simulator) declare probe_common and not the planner. (Every driver module imported in a
fresh interpreter loads no ``probe_planner`` module: tests/packaging/test_fresh_imports.py.)
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "ros2_ws" / "src"
DRIVER_PACKAGES = ("probe_driver", "probe_driver_sim")


def test_manifests_declare_probe_common_not_the_planner():
    for package in DRIVER_PACKAGES:
        root = ET.parse(SRC / package / "package.xml").getroot()
        declared = {e.text for e in root.iter("exec_depend")}
        assert "probe_common" in declared, package
        assert "probe_planner" not in declared, package
