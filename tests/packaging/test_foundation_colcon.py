"""`colcon build` of the workspace succeeds inside the venv (colcon from PyPI).

This is what a user with a system ROS 2 Jazzy install does (``colcon build``, then
``source install/setup.bash`` and ``ros2 run``); here the ROS underlay is the venv itself.
A copy of ros2_ws/src is built into a temporary directory, so the tree is left untouched.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
WS_SRC = REPO_ROOT / "ros2_ws" / "src"
VENV = Path(sys.prefix)

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


def _colcon() -> Path:
    colcon = VENV / "bin" / "colcon"
    if not colcon.exists():
        found = shutil.which("colcon")
        if found is None:
            pytest.skip("colcon is not installed (pip install colcon-common-extensions)")
        colcon = Path(found)
    return colcon


def _venv_env() -> dict[str, str]:
    """The environment of a shell that activated the venv as its ROS underlay."""
    env = dict(os.environ)
    env["PATH"] = f"{VENV / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env["VIRTUAL_ENV"] = str(VENV)
    env["AMENT_PREFIX_PATH"] = str(VENV)
    env["CMAKE_PREFIX_PATH"] = str(VENV)
    env.pop("PYTHONPATH", None)
    return env


def test_colcon_build_of_the_workspace(tmp_path: Path) -> None:
    colcon = _colcon()
    ws = tmp_path / "ws"
    shutil.copytree(
        WS_SRC,
        ws / "src",
        ignore=shutil.ignore_patterns("*.egg-info", "__pycache__", "build", "install", "log"),
    )
    packages = sorted(p.parent.name for p in (ws / "src").glob("*/package.xml"))
    expected = {
        "probe_msgs_py",
        "probe_common",
        "probe_planner",
        "probe_driver",
        "probe_driver_sim",
    }
    assert expected <= set(packages)

    result = subprocess.run(
        [
            str(colcon),
            "--log-base",
            str(ws / "log"),
            "build",
            "--base-paths",
            str(ws / "src"),
            "--build-base",
            str(ws / "build"),
            "--install-base",
            str(ws / "install"),
            "--event-handlers",
            "console_cohesion+",
            "--cmake-args",
            "-DBUILD_TESTING=OFF",
            f"-DPython3_EXECUTABLE={VENV / 'bin' / 'python'}",
        ],
        cwd=ws,
        env=_venv_env(),
        capture_output=True,
        text=True,
        timeout=540,
        check=False,
    )
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-6000:]

    install = ws / "install"
    # ros2 run's layout: executables in lib/<package>, from setup.cfg's install_scripts.
    assert (install / "probe_planner" / "lib" / "probe_planner" / "probe-plan").is_file()
    assert (install / "probe_driver" / "share" / "probe_driver" / "package.xml").is_file()
    assert (install / "probe_driver_sim" / "share" / "probe_driver_sim" / "package.xml").is_file()
    index = install / "probe_msgs" / "share" / "ament_index" / "resource_index"
    assert (index / "rosidl_interfaces" / "probe_msgs").is_file()
    assert (install / "setup.bash").is_file()

    # The built overlay works: sourcing it puts its probe_msgs and probe_planner first.
    probe = (
        f"source {install / 'setup.bash'} && "
        f"{VENV / 'bin' / 'python'} -c "
        "'import probe_msgs.srv, probe_planner; "
        "print(probe_msgs.srv.__file__); print(probe_planner.__file__); "
        "print(probe_msgs.srv.Plan.Request().start_orientation.w)'"
    )
    sourced = subprocess.run(
        ["bash", "-c", probe],
        env=_venv_env(),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert sourced.returncode == 0, sourced.stdout + sourced.stderr
    msgs_file, planner_file, w = sourced.stdout.strip().splitlines()[-3:]
    assert Path(msgs_file).is_relative_to(install), msgs_file
    assert Path(planner_file).is_relative_to(install), planner_file
    assert float(w) == 1.0
