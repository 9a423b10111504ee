"""Re-grasp from a grasp in hand that a slip left ineligible (``PlanRequest.regrasp``).

A cam plan's first grasp, held at orientations turned away from where it was planned,
becomes ineligible (a probe loses its access). Without ``regrasp`` the planner refuses it
(``INELIGIBLE_GRASP``); with it the plan starts at that grasp with one finger gait that
detaches the probe named by :meth:`Planner.explain_grasp` onto an eligible grasp (or two,
when a good probe must first make room), and the
rest (from that grasp on) passes the independent plan checker.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers.plans import CAM_GOAL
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
            assert (
                "no finger gaits at this orientation (one or two) reach an eligible grasp"
                in str(exc)
            )
            continue
        regrasped += 1
        assert plan.start_grasp.contacts == held
        first = plan.steps[0]
        assert isinstance(first, GaitStep) and first.grasp_before.contacts == held
        bad_probe = int(why.split()[1]) - 1
        gaits = [first]
        if planner.explain_grasp(first.grasp_after.contacts, q) != "":
            # Two gaits (docs/planning.md): a good probe first makes room, then the bad
            # one detaches from the intermediate onto an eligible grasp.
            second = plan.steps[1]
            assert isinstance(second, GaitStep), (why, plan.steps[:2])
            assert second.grasp_before.contacts == first.grasp_after.contacts
            gaits.append(second)
        last = gaits[-1]
        (detached,) = set(last.grasp_before.active_probes) - set(last.grasp_after.active_probes)
        assert detached == bad_probe, (why, gaits)
        assert planner.explain_grasp(last.grasp_after.contacts, q) == ""
        first = last
        # from the eligible grasp on, an ordinary plan: the independent checker agrees
        rest = planner.plan(
            PlanRequest(
                start_orientation=q,
                goal_orientation=CAM_GOAL,
                start_grasp=first.grasp_after.contacts,
            )
        )
        plan_checker(json.loads(plan_to_json(rest)))
        assert plan.cost_total == pytest.approx(
            rest.cost_total + len(gaits) * first.gait_cost, abs=1e-6
        )
    assert regrasped >= 1
