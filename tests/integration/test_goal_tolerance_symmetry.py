"""Goal tolerance and goal symmetry: plans end where they say, the checker verifies it."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from shapely.geometry import Polygon

from probe_common.probes import default_probe_set
from probe_planner.analysis.reach import haar_pairs
from probe_planner.core.errors import InvalidRequestError, NoPathError
from probe_planner.core.mesh import load_object
from probe_planner.core.objects import load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import plan_from_json, plan_to_json
from probe_planner.core.planner import Planner
from probe_planner.core.request import PlanRequest
from probe_planner.core.solids import extrude, finish_mesh
from probe_tools.plan_check import PlanCheckError

SMALL = PlannerParams(generations=4, theta_samp=math.pi / 6, n_contacts=28)


@pytest.fixture(scope="module")
def cam_planner(tmp_path_factory):
    return Planner(load_bundled("cam"), default_probe_set(), SMALL,
                   cache_dir=tmp_path_factory.mktemp("tol-cache"))  # fmt: skip


@pytest.fixture(scope="module")
def hex_planner(tmp_path_factory):
    d = tmp_path_factory.mktemp("hex")
    a = np.arange(6) * np.pi / 3
    hexagon = Polygon(np.column_stack([90 * np.cos(a), 90 * np.sin(a)]))
    path = d / "hex.ply"
    path.write_bytes(finish_mesh(extrude(hexagon, 0, 60)).export(file_type="ply"))
    return Planner(load_object(path), default_probe_set(), SMALL, cache_dir=d)


def _solved(planner, pairs, **kw):
    out = []
    for s, g in pairs:
        try:
            out.append(planner.plan(PlanRequest(tuple(s), tuple(g), **kw)))
        except NoPathError:
            out.append(None)
    return out


def test_goal_tolerance_ends_within_it_cheaper_and_checks(cam_planner, plan_checker):
    pairs = haar_pairs(6, np.random.default_rng(3))
    tol = math.radians(10.0)
    exact = _solved(cam_planner, pairs)
    loose = _solved(cam_planner, pairs, goal_tolerance=tol)
    assert sum(p is not None for p in exact) >= 3
    for (_, g), p0, p1 in zip(pairs, exact, loose, strict=True):
        if p0 is None:
            continue
        assert p1 is not None  # a tolerance never loses a plan
        assert p1.cost_total <= p0.cost_total + 1e-9
        doc = json.loads(plan_to_json(p1))
        end = Rotation.from_quat(doc["goal"]["reached"])
        err = (end * Rotation.from_quat(g).inv()).magnitude()
        assert err <= tol + 1e-9
        assert doc["goal"]["error"] == pytest.approx(err, abs=1e-9)
        assert doc["goal"]["tolerance"] == tol
        plan_checker(doc)
        assert plan_to_json(plan_from_json(plan_to_json(p1))) == plan_to_json(p1)
        # The checker holds the plan to its tolerance: a tighter claim is refused.
        if err > 1e-6:
            tight = copy.deepcopy(doc)
            tight["goal"]["tolerance"] = err / 2
            with pytest.raises(PlanCheckError, match="away from the goal orientation"):
                plan_checker(tight)
    # Exact plans (tolerance 0) end at the goal.
    doc = json.loads(plan_to_json(next(p for p in exact if p is not None)))
    assert doc["goal"]["tolerance"] == 0.0 and doc["goal"]["error"] == pytest.approx(0, abs=1e-9)
    with pytest.raises(InvalidRequestError, match="goal_tolerance"):
        PlanRequest((0, 0, 0, 1), (0, 0, 0, 1), goal_tolerance=-0.1)


def test_goal_symmetry_plans_to_the_cheapest_equivalent_and_is_verified(hex_planner, plan_checker):
    sym = hex_planner.symmetry
    assert sym.n == 12, sym.describe()
    pairs = haar_pairs(4, np.random.default_rng(5))
    exact = _solved(hex_planner, pairs)
    auto = _solved(hex_planner, pairs, goal_symmetry="auto")
    source = hex_planner.obj.source
    cheaper = 0
    for p0, p1 in zip(exact, auto, strict=True):
        if p0 is None:
            continue
        assert p1 is not None and p1.cost_total <= p0.cost_total + 1e-9
        cheaper += p1.cost_total < p0.cost_total - 1e-9
        doc = json.loads(plan_to_json(p1))
        claim = doc["goal"]["symmetry"]
        if claim is None:  # the goal itself was the cheapest: an exact plan
            plan_checker(doc)
            continue
        assert claim["mode"] == "auto" and claim["equivalent_orientations"] == 12
        with pytest.raises(PlanCheckError, match="give the mesh"):
            plan_checker(doc)
        plan_checker(doc, mesh=source)
        # A rotation that is no symmetry of the part is refused, whatever the plan.
        forged = copy.deepcopy(doc)
        forged["goal"]["symmetry"]["rotation"] = list(Rotation.from_rotvec([0, 0, 0.4]).as_quat())
        with pytest.raises(PlanCheckError, match="claimed symmetry moves the surface"):
            plan_checker(forged, mesh=source)
        # An inflated tolerance is refused too.
        loose = copy.deepcopy(doc)
        loose["goal"]["symmetry"]["tolerance_um"] = 50.0
        with pytest.raises(PlanCheckError, match="exceeds"):
            plan_checker(loose, mesh=source)
    assert cheaper >= 1, "no pair got cheaper: the test shows nothing"
