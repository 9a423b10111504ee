"""The independent plan checker refuses plans that break a rule (it must be able to fail).

One real plan (cam, worst-case adhesion, with finger gaits) passes; each mutation below
breaks exactly one claim of the plan document and must be refused with a message naming it.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from probe_common.probes import default_probe_set
from probe_planner.core.objects import load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import plan_to_json
from probe_planner.core.planner import Planner
from probe_planner.core.request import PlanRequest
from probe_tools.plan_check import PlanCheckError, check_plan


@pytest.fixture(scope="module")
def doc(tmp_path_factory) -> dict:
    planner = Planner(
        load_bundled("cam"),
        default_probe_set(),
        PlannerParams(),
        cache_dir=tmp_path_factory.mktemp("cache"),
    )
    plan = planner.plan(PlanRequest((0, 0, 0, 1), (0, 0.5196152, 0.6928203, 0.5)))
    document = json.loads(plan_to_json(plan))
    kinds = [s["kind"] for s in document["steps"]]
    assert "gait" in kinds and "rotate" in kinds
    return document


def _first(doc: dict, kind: str) -> int:
    return next(i for i, s in enumerate(doc["steps"]) if s["kind"] == kind)


def test_the_real_plan_passes(doc):
    report = check_plan(doc)
    assert report["rotation_samples"] > 0 and report["cone_checks"] > 0 and report["lps"] > 0


def _mutate_angle(d):
    d["steps"][_first(d, "rotate")]["angle"] += 1e-3


def _mutate_rotate_grasp(d):
    step = d["steps"][_first(d, "rotate")]
    k = next(i for i, c in enumerate(step["grasp"]) if c)
    step["grasp"][k] = step["grasp"][k] % len(d["contacts"]) + 1


def _mutate_normal(d):
    # The start grasp's first contact faces the other way: its probe cannot reach it.
    c = next(c for c in d["start"]["grasp"] if c)
    d["contacts"][c - 1]["normal"] = [-x for x in d["contacts"][c - 1]["normal"]]


def _mutate_pulloff(d):
    d["params"]["f_pulloff"] = 50.0  # no grasp holds a 50 µN pull with 1 µN probes


def _mutate_cost(d):
    d["cost"]["total"] += 0.1


def _mutate_goal(d):
    d["goal"]["orientation"] = [0.0, 0.0, 0.0, 1.0]


def _mutate_cones(d):
    # Fatter cones in the probe–probe test only (accessibility unchanged): 60° half-angles
    # of probes whose axes are 90–180° apart overlap.
    d["params"].setdefault("all", {})["collision_margin"] = 0.52


def _mutate_gait(d):
    step = d["steps"][_first(d, "gait")]
    step["grasp_after"] = list(step["grasp_before"])  # nothing attaches or detaches


@pytest.mark.parametrize(
    "mutate, match",
    [
        (_mutate_angle, "orientation_after"),
        (_mutate_rotate_grasp, "grasp"),
        (_mutate_normal, "cannot access"),
        (_mutate_pulloff, "pull-off"),
        (_mutate_cost, "cost.total"),
        (_mutate_goal, "away from the goal"),
        (_mutate_cones, "cones of probes"),
        (_mutate_gait, "not one attach"),
    ],
)
def test_a_broken_plan_is_refused(doc, mutate, match):
    broken = copy.deepcopy(doc)
    mutate(broken)
    with pytest.raises(PlanCheckError, match=match):
        check_plan(broken)
    assert not np.array_equal(json.dumps(broken), json.dumps(doc))
