"""Every test file lives in a tier folder that pytest collects (docs/testing.md)."""

from __future__ import annotations

from pathlib import Path

from helpers.tiers import (
    REPOSITORY_UNIT_TESTS,
    TIER_MARKERS,
    UNIT_TESTS_BY_PACKAGE,
    unit_test_paths,
)

TESTS = Path(__file__).resolve().parents[1]


def test_every_test_file_is_in_a_collected_tier(pytestconfig):
    skipped = set(pytestconfig.getini("norecursedirs"))
    folders = {p.parent.name for p in TESTS.rglob("test_*.py")}
    assert folders == set(TIER_MARKERS), "a test file outside the tier folders"
    assert not folders & skipped, f"pytest does not collect {folders & skipped}"
    assert not list(TESTS.glob("test_*.py")), "test files belong in a tier folder"


def test_every_unit_test_file_belongs_to_one_package_or_the_repository():
    listed = [n for names in UNIT_TESTS_BY_PACKAGE.values() for n in names]
    listed += list(REPOSITORY_UNIT_TESTS)
    files = sorted(p.stem for p in (TESTS / "unit").glob("test_*.py"))
    assert sorted(listed) == files  # each once, none missing, none stale


def test_every_package_with_unit_tests_runs_them_under_colcon_test():
    src = TESTS.parent / "ros2_ws" / "src"
    for package in UNIT_TESTS_BY_PACKAGE:
        runner = src / package / "test" / "test_unit_tier.py"
        assert runner.is_file(), f"{package} has no {runner.relative_to(src)}"
        assert f'run_package_unit_tier"]("{package}")' in runner.read_text()
        setup = (src / package / "setup.py").read_text()
        assert 'tests_require=["pytest"]' in setup, f"colcon test skips {package} without it"
        assert all(path.is_file() for path in unit_test_paths(package))


def test_no_unit_test_builds_a_planner():
    """The unit tier stays under a minute (docs/testing.md): planners and their plans are
    the integration tier's (real graphs), never a unit test's."""
    for path in sorted((TESTS / "unit").glob("test_*.py")):
        if path.name == Path(__file__).name:
            continue
        text = path.read_text()
        for word in ("Planner(", "cam_planner", "cam_driver_plan"):
            assert word not in text, f"{path.name} uses {word}: it belongs in tests/integration"
