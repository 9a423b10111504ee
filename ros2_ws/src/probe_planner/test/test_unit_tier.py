"""``colcon test`` runs this package's share of the repository's unit tier.

The unit tests live with the others in the repository's ``tests/unit`` (one suite, one
conftest tree); ``tests/helpers/tiers.py`` lists which of them are this package's. They run
in a child pytest from the repository root, without colcon's ``PYTEST_ADDOPTS`` (its
result file is this test's).
"""

import os
import runpy
import subprocess
import sys
from pathlib import Path

PACKAGE = "probe_planner"
REPO = Path(__file__).resolve().parents[4]


def test_the_packages_unit_tier_passes():
    tests = REPO / "tests"
    assert (tests / "unit").is_dir(), f"run from the repository's workspace, not {REPO}"
    # The list is read from the file, not imported: the tests' helpers are not a package
    # of the workspace.
    unit_test_paths = runpy.run_path(str(tests / "helpers" / "tiers.py"))["unit_test_paths"]
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_ADDOPTS"}
    paths = [str(p) for p in unit_test_paths(PACKAGE)]
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *paths]
    result = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
