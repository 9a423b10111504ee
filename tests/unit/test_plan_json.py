"""probe-plan/1 records: validation, JSON round trip, clear errors for malformed input."""

import json
import math

import numpy as np
import pytest

from probe_common.steps import StepKind
from probe_planner.core.errors import InvalidRequestError
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import (
    GaitStep,
    Grasp,
    Plan,
    RotateStep,
    TranslateStep,
    plan_from_json,
    plan_to_dict,
    plan_to_json,
)


def _plan() -> Plan:
    q0 = (0.0, 0.0, 0.0, 1.0)
    s = math.sin(0.25)
    q1 = (0.0, 0.0, s, math.cos(0.25))
    g0 = Grasp((1, 2, 3, 0))
    g1 = Grasp((1, 2, 0, 4))
    return Plan(
        object_name="cube",
        mesh="cube.stl",
        center_mesh=(1.0, 2.0, 3.0),
        params=PlannerParams(),
        probe_axes_world=np.eye(4, 3),
        probe_half_angles=np.full(4, math.pi / 6),
        probe_lengths=np.full(4, 2000.0),
        contact_points=np.arange(12.0).reshape(4, 3),
        contact_normals=np.tile([0.0, 0.0, 1.0], (4, 1)),
        start_orientation=q0,
        start_position=(0.0, 0.0, 0.0),
        start_grasp=g0,
        goal_orientation=q1,
        goal_position=(10.0, 0.0, 0.0),
        steps=(
            RotateStep(g0, (0.0, 0.0, 1.0), 0.5, q0, q1, (0.0, 0.0, 0.0)),
            GaitStep(q1, g0, g1, ((0.1, 0.0, 0.0), None, None, (0.0, 0.2, 0.0)), (0.0, 0.0, 0.0)),
            TranslateStep(g1, q1, (0.0, 0.0, 0.0), (10.0, 0.0, 0.0)),
        ),
        stats={"planning_time_s": 0.01},
    )


def test_round_trip_preserves_everything():
    plan = _plan()
    text = plan_to_json(plan)
    back = plan_from_json(text)
    assert plan_to_dict(back) == plan_to_dict(plan)
    assert back.steps == plan.steps
    assert back.cost_rotation == pytest.approx(0.5)
    assert back.cost_gait == pytest.approx(math.pi)
    assert back.final_grasp == Grasp((1, 2, 0, 4))


def test_required_keys_of_the_design_are_present():
    doc = json.loads(plan_to_json(_plan()))
    assert doc["format"] == "probe-plan/1"
    assert set(doc["object"]) >= {"name", "mesh", "center"}
    assert set(doc["params"]) >= {
        "half_angle",
        "margin",
        "mu",
        "f_max",
        "f_pulloff",
        "gait_cost",
        "adhesion",
        "sampling",
        "generations",
        "theta_samp",
    }
    assert [p["id"] for p in doc["probes"]] == [1, 2, 3, 4]
    assert set(doc["probes"][0]) >= {"id", "axis", "half_angle", "length"}
    assert doc["contacts"][0]["id"] == 1
    assert [s["kind"] for s in doc["steps"]] == ["rotate", "gait", "translate"]
    assert set(doc["steps"][0]) >= {
        "grasp",
        "axis",
        "angle",
        "orientation_before",
        "orientation_after",
    }
    assert set(doc["steps"][1]) >= {"orientation", "grasp_before", "grasp_after", "forces"}
    assert doc["steps"][1]["forces"][1] is None
    assert doc["cost"]["total"] == pytest.approx(0.5 + math.pi)


def test_summary_mentions_steps_and_costs():
    text = _plan().summary()
    assert "3 steps" in text and "1 gaits" in text and "rotate" in text
    assert f"{0.5 + math.pi:.4f}" in text


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.pop("format"), "not a probe-plan/1"),
        (lambda d: d.pop("goal"), "lacks the key 'goal'"),
        (lambda d: d["steps"][0].update(kind="jump"), "rotate, gait or translate"),
        (lambda d: d["steps"][0].update(orientation_after=[0, 0, 0, 2]), "unit quaternion"),
        (lambda d: d["steps"][0].update(axis=[0, float("nan"), 1]), "finite"),
        (lambda d: d["steps"][1].update(grasp_after=[1, 1, 0, 4]), "one probe at most"),
        (lambda d: d["steps"][1].update(grasp_before=[1, 2]), "4 contact ids"),
        (lambda d: d["contacts"].pop(0), "contact ids must be 1..n_c"),
        (lambda d: d["params"]["all"].update(sampling="cube"), "sampling must be"),
    ],
)
def test_malformed_documents_are_refused_with_a_clear_message(mutate, message):
    doc = json.loads(plan_to_json(_plan()))
    mutate(doc)
    with pytest.raises(InvalidRequestError, match=message):
        plan_from_json(json.dumps(doc))


@pytest.mark.parametrize("text", ["[1, 2]", "42", '"plan"', "null"])
def test_json_that_is_not_an_object_is_refused(text):
    with pytest.raises(InvalidRequestError, match=r"not a probe-plan/1 document \(a JSON"):
        plan_from_json(text)


def test_truncated_json_is_refused():
    with pytest.raises(InvalidRequestError, match="malformed"):
        plan_from_json(plan_to_json(_plan())[:-20])


def test_step_kinds_and_gait_probes():
    plan = _plan()
    assert [s.kind for s in plan.steps] == [StepKind.ROTATE, StepKind.GAIT, StepKind.TRANSLATE]
    gait = plan.steps[1]
    assert gait.attaching_probe == 3 and gait.detaching_probe == 2
    assert plan.steps[2].position_after == (10.0, 0.0, 0.0)
