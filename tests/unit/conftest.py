"""Fixtures of the unit tier: a small cam planner and its plan as the driver sees it."""

from __future__ import annotations

import pytest
from helpers.plans import CAM_GOAL, driver_plan_of
from helpers.tiers import mark_tier


@pytest.fixture(scope="session")
def cam_planner(tmp_path_factory):
    """A planner on the bundled cam, default parameters (its graph builds in ~7 s)."""
    from probe_common.probes import default_probe_set
    from probe_planner.core.objects import load_bundled
    from probe_planner.core.params import PlannerParams
    from probe_planner.core.planner import Planner

    cache = tmp_path_factory.mktemp("cam-cache")
    return Planner(load_bundled("cam"), default_probe_set(), PlannerParams(), cache_dir=cache)


@pytest.fixture(scope="session")
def cam_driver_plan(cam_planner):
    """The cam's 120° reorientation from home, as a DriverPlan."""
    from probe_planner.core.request import PlanRequest

    plan = cam_planner.plan(PlanRequest(start_orientation=(0, 0, 0, 1), goal_orientation=CAM_GOAL))
    return driver_plan_of(cam_planner, plan, "cam-120")


def pytest_collection_modifyitems(items):
    mark_tier(items, __file__)
