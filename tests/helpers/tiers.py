"""Where the tests live: the repository root and the tier folders with their markers."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


#: Test tiers are folders (docs/testing.md); each folder's tests get its markers, so
#: ``-m unit`` or ``scripts/test.sh --unit`` selects by where a test lives.
TIER_MARKERS = {
    "unit": ("unit",),
    "integration": ("integration", "slow"),
    "ros": ("ros",),
    "e2e": ("ros", "e2e", "slow"),
    "packaging": ("packaging", "slow"),
}


def mark_tier(items, conftest_file: str) -> None:
    """Give every collected test under the folder of ``conftest_file`` its tier's markers.

    Each tier folder's conftest calls it from ``pytest_collection_modifyitems`` (which sees
    the whole session's items, hence the folder test), so ``-m unit`` or
    ``scripts/test.sh --unit`` selects by where a test lives.
    """
    folder = Path(conftest_file).resolve().parent
    markers = TIER_MARKERS[folder.name]
    for item in items:
        if folder in Path(str(item.path)).resolve().parents:
            for name in markers:
                item.add_marker(name)


#: The unit tier by package: what ``colcon test`` runs for each package (its
#: ``test/test_unit_tier.py``). Tests of the repository as a whole (docs, manifests, the
#: tier folders, the import graph) are in :data:`REPOSITORY_UNIT_TESTS`, run by pytest only.
#: ``tests/unit/test_tiers.py`` checks that every unit test file is listed exactly once.
UNIT_TESTS_BY_PACKAGE: dict[str, tuple[str, ...]] = {
    "probe_common": (
        "test_collision",
        "test_dds_defaults",
        "test_memory",
        "test_probes",
        "test_validators",
    ),
    "probe_planner": (
        "test_accessibility",
        "test_cli_args",
        "test_contacts",
        "test_graph_build",
        "test_graph_cache",
        "test_layouts",
        "test_mesh",
        "test_objects",
        "test_parallel_build",
        "test_plan_json",
        "test_planner_settings",
        "test_query_join",
        "test_search",
        "test_solids",
        "test_stability",
        "test_symmetry",
    ),
    "probe_driver": ("test_driver_motion", "test_driver_no_planner"),
    "probe_driver_sim": ("test_disturbances", "test_joint_trajectory"),
    "probe_executive": ("test_executive_core",),
    # The health of all five nodes: the cell is the package that depends on them all.
    "probe_cell": ("test_health",),
    "probe_tools": ("test_bench_ab", "test_cli_bench", "test_networkx_reference", "test_parts"),
}
REPOSITORY_UNIT_TESTS = (
    "test_doc_references",
    "test_docs_paths",
    "test_import_rules",
    "test_package_manifests",
    "test_tiers",
)


def unit_test_paths(package: str) -> list[Path]:
    """The unit test files of ``package`` (:data:`UNIT_TESTS_BY_PACKAGE`)."""
    return [REPO_ROOT / "tests" / "unit" / f"{name}.py" for name in UNIT_TESTS_BY_PACKAGE[package]]


def run_package_unit_tier(package: str) -> tuple[int, str]:
    """Run ``package``'s unit test files in a child pytest from the repository root.

    What each package's ``test/test_unit_tier.py`` calls under ``colcon test`` (which reads
    this file by path: the helpers are no package of the workspace). colcon's
    ``PYTEST_ADDOPTS`` (its result file) are not passed on.

    Returns
    -------
    (int, str)
        The child's exit status and the end of its output.
    """
    if not (REPO_ROOT / "tests" / "unit").is_dir():
        return 4, f"not the repository's workspace: {REPO_ROOT}"
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_ADDOPTS"}
    paths = [str(p) for p in unit_test_paths(package)]
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *paths]
    done = subprocess.run(command, cwd=REPO_ROOT, env=env, capture_output=True, text=True)
    return done.returncode, done.stdout[-4000:] + done.stderr[-2000:]
