"""``ros2 run`` on the venv: every ROS package of the workspace is in the venv's ament
index, with its console scripts where ``ros2 run`` looks for them (``<prefix>/lib/<pkg>/``),
as scripts/setup.sh registers them (scripts/register_ament_index.py). Read back with
ament_index_python, as the ROS 2 CLI reads it, and started through the path it names."""

from __future__ import annotations

import configparser
import os
import re
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from helpers.ros import wait_for
from helpers.tiers import REPO_ROOT

pytestmark = [pytest.mark.packaging]

SRC = REPO_ROOT / "ros2_ws" / "src"
VENV = Path(sys.prefix)


def _python_packages() -> dict[str, Path]:
    """``{package name: directory}`` of the ament_python packages of the workspace."""
    out = {}
    for xml in sorted(SRC.glob("*/package.xml")):
        root = ET.parse(xml).getroot()
        if root.findtext("export/build_type") == "ament_python":
            out[root.findtext("name").strip()] = xml.parent
    return out


def _console_scripts(package_dir: Path) -> set[str]:
    """The console scripts a package's setup.py declares (by reading its source)."""
    text = (package_dir / "setup.py").read_text(encoding="utf-8")
    return set(re.findall(r"[\"']([\w-]+) *= *[\w.]+:\w+[\"']", text))


@pytest.fixture
def index(monkeypatch):
    """ament_index_python reading the venv's index (``AMENT_PREFIX_PATH`` = the venv, as
    a ROS 2 CLI pointed at the venv has it)."""
    ament = pytest.importorskip("ament_index_python")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(VENV))
    return ament


def test_every_package_is_indexed_with_its_executables(index):
    packages = _python_packages()
    assert {"probe_planner", "probe_driver_sim", "probe_cell"} <= set(packages)
    indexed = index.get_packages_with_prefixes()
    for name, directory in packages.items():
        assert name in indexed, f"{name} is not in the venv's ament index"
        prefix = Path(index.get_package_prefix(name))
        assert prefix.resolve() == VENV.resolve(), (name, prefix)
        share = Path(index.get_package_share_directory(name))
        assert (share / "package.xml").read_text() == (directory / "package.xml").read_text()
        # what `ros2 run` lists: the executable files of <prefix>/lib/<pkg>
        lib = prefix / "lib" / name
        found = {p.name for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK)}
        assert found == _console_scripts(directory), name
    # probe_msgs (built by CMake) stays indexed too
    assert "probe_msgs" in indexed


def test_setup_cfg_and_index_agree_on_the_script_dir():
    """colcon installs scripts where setup.cfg says: the same lib/<pkg> the index uses."""
    for name, directory in _python_packages().items():
        cfg = configparser.ConfigParser()
        cfg.read(directory / "setup.cfg")
        assert cfg["install"]["install_scripts"] == f"$base/lib/{name}", name


@pytest.mark.ros
def test_the_indexed_executable_runs(index, tmp_path, ros_import):
    """`ros2 run probe_driver_sim probe-driver-sim` and `ros2 run probe_planner probe-planner
    --help`: the executables the index names start (and stop on SIGINT)."""
    ros_import("probe_msgs.msg")
    from probe_tools.processes import child_env

    prefix = Path(index.get_package_prefix("probe_planner"))
    planner = prefix / "lib" / "probe_planner" / "probe-planner"
    done = subprocess.run(
        [str(planner), "--help"], capture_output=True, text=True, timeout=60, env=child_env()
    )
    assert done.returncode == 0 and "usage: probe-planner" in done.stdout, done

    driver = Path(index.get_package_prefix("probe_driver_sim")) / "lib" / "probe_driver_sim"
    log = tmp_path / "driver.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [str(driver / "probe-driver-sim"), "--ros-args", "-r", "__ns:=/ament_index_test"],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=child_env(),
        )
    try:
        wait_for(
            lambda: "ready:" in log.read_text() or proc.poll() is not None, 60, message="ready"
        )
        assert proc.poll() is None, log.read_text()
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0, log.read_text()
