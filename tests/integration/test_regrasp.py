"""Re-grasp from a grasp in hand that a slip left ineligible (``PlanRequest.regrasp``).

A cam plan's first grasp, held at orientations turned away from where it was planned,
becomes ineligible (a probe loses its access). Without ``regrasp`` the planner refuses it
(``INELIGIBLE_GRASP``); with it the plan starts at that grasp with one finger gait that
detaches the probe named by :meth:`Planner.explain_grasp` onto an eligible grasp, and the
rest (from that grasp on) passes the independent plan checker.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import CAM_GOAL
from scipy.spatial.transform import Rotation

from probe_planner.core.errors import IneligibleGraspError
from probe_planner.core.plan import GaitStep, plan_to_json
from probe_planner.core.planner import PlanRequest


def _ineligible_cases(planner, count: int):
    """(orientation, held grasp, reason) where a plan's start grasp lost its eligibility."""
    rng = np.random.default_rng(7)
    cases = []
    for _ in range(400):
        start = Rotation.random(random_state=rng)
        try:
            plan = planner.plan(
                PlanRequest(start_orientation=start.as_quat(), goal_orientation=CAM_GOAL)
            )
        except Exception:
            continue
        held = plan.start_grasp.contacts
        for _ in range(8):
            slip = Rotation.from_rotvec(rng.normal(size=3) * np.radians(8.0))
            q = (start * slip).as_quat()
            why = planner.explain_grasp(held, q)
            if why.startswith("probe") and "cannot access" in why:
                cases.append((q, held, why))
                break
        if len(cases) >= count:
            break
    return cases


def test_an_ineligible_grasp_in_hand_is_regrasped_by_a_first_gait(cam_planner, plan_checker):
    planner = cam_planner
    cases = _ineligible_cases(planner, 8)
    assert len(cases) >= 4, "no slipped grasp found to re-grasp"
    regrasped = 0
    for q, held, why in cases:
        request = PlanRequest(start_orientation=q, goal_orientation=CAM_GOAL, start_grasp=held)
        with pytest.raises(IneligibleGraspError, match="is not eligible"):
            planner.plan(request)
        try:
            plan = planner.plan(
                PlanRequest(
                    start_orientation=q,
                    goal_orientation=CAM_GOAL,
                    start_grasp=held,
                    regrasp=True,
                )
            )
        except IneligibleGraspError as exc:
            assert "no finger gait at this orientation reaches an eligible grasp" in str(exc)
            continue
        regrasped += 1
        assert plan.start_grasp.contacts == held
        first = plan.steps[0]
        assert isinstance(first, GaitStep) and first.grasp_before.contacts == held
        bad_probe = int(why.split()[1]) - 1
        (detached,) = set(first.grasp_before.active_probes) - set(first.grasp_after.active_probes)
        assert detached == bad_probe, (why, first)
        assert planner.explain_grasp(first.grasp_after.contacts, q) == ""
        # from the eligible grasp on, an ordinary plan: the independent checker agrees
        rest = planner.plan(
            PlanRequest(
                start_orientation=q,
                goal_orientation=CAM_GOAL,
                start_grasp=first.grasp_after.contacts,
            )
        )
        plan_checker(json.loads(plan_to_json(rest)))
        assert plan.cost_total == pytest.approx(rest.cost_total + first.gait_cost, abs=1e-6)
    assert regrasped >= 1
