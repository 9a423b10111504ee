"""Messages ↔ core records (probe_planner.conversions): units, every field, round trips, checks.

No spinning: messages are plain Python objects. Plans are synthetic (seeded random contacts
on a sphere, a rotate, a gait, a rotate and a translate) so that every step kind and every
field is exercised without building a graph.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from helpers.imports import require_module
from scipy.spatial.transform import Rotation

pytestmark = pytest.mark.ros

require_module("probe_msgs.srv")

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point, Quaternion, Vector3  # noqa: E402
from probe_msgs.msg import GraphStats as GraphStatsMsg  # noqa: E402
from probe_msgs.msg import ManipulationStep  # noqa: E402
from probe_msgs.srv import Plan as PlanSrv  # noqa: E402

from probe_common.ros.geometry_conversions import (  # noqa: E402
    direction_from_msg,
    displacement_from_msg,
    force_from_msg,
    point_from_msg,
    point_msg_from_point,
    pose_from_msg,
    pose_msg_from_pose,
    quat_from_msg,
    quaternion_msg_from_quat,
    vector3_msg_from_direction,
    vector3_msg_from_displacement,
    vector3_msg_from_force,
)
from probe_common.rotations import checked_quaternion  # noqa: E402
from probe_common.steps import StepKind  # noqa: E402
from probe_planner.conversions import (  # noqa: E402
    DEFAULT_RETRACT_DISTANCE,
    PlanOverrides,
    graph_stats_msg_from_stats,
    mesh_uri_from_resource,
    params_from_msg,
    plan_document_from_msg,
    plan_from_plan_msg,
    plan_msg_from_plan,
    plan_srv_request_from_request,
    request_from_plan_srv,
    resource_from_mesh_uri,
)
from probe_planner.core.errors import InvalidRequestError  # noqa: E402
from probe_planner.core.graph import GraphStats  # noqa: E402
from probe_planner.core.params import PlannerParams  # noqa: E402
from probe_planner.core.plan import (  # noqa: E402
    GaitStep,
    Grasp,
    Plan,
    RotateStep,
    TranslateStep,
    plan_from_json,
    plan_to_dict,
)
from probe_planner.core.request import PlanRequest  # noqa: E402

TETRA = np.array([[1, 1, 1], [-1, -1, 1], [-1, 1, -1], [1, -1, -1]], dtype=float) / math.sqrt(3)


def _q(rot: Rotation) -> tuple[float, ...]:
    return tuple(float(v) for v in rot.as_quat())


def synthetic_plan(seed: int) -> Plan:
    """A consistent plan: rotate, gait, rotate, translate, on 6 random sphere contacts."""
    rng = np.random.default_rng(seed)
    n = 6
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = normals * rng.uniform(80.0, 120.0, size=(n, 1))
    c0 = tuple(rng.uniform(-500.0, 500.0, size=3))
    r0 = Rotation.random(random_state=rng)
    axis1 = rng.normal(size=3)
    axis1 /= np.linalg.norm(axis1)
    r1 = Rotation.from_rotvec(axis1 * 0.4) * r0
    axis2 = rng.normal(size=3)
    axis2 /= np.linalg.norm(axis2)
    r2 = Rotation.from_rotvec(axis2 * -0.7) * r1
    g0, g1 = Grasp((1, 2, 3, 0)), Grasp((1, 2, 0, 4))
    forces = tuple(
        None if k == 2 else tuple(float(v) for v in rng.uniform(-1.0, 1.0, 3)) for k in range(4)
    )
    delta = tuple(rng.uniform(-50.0, 50.0, size=3))
    goal_c = tuple(a + b for a, b in zip(c0, delta, strict=True))
    return Plan(
        object_name="sphere",
        mesh="/objects/sphere.ply",
        center_mesh=tuple(rng.uniform(0.0, 300.0, size=3)),
        params=PlannerParams(gait_cost=2.5),
        probe_axes_world=TETRA,
        probe_half_angles=np.full(4, math.pi / 6),
        probe_lengths=np.full(4, 2000.0),
        contact_points=points,
        contact_normals=normals,
        start_orientation=_q(r0),
        start_position=c0,
        start_grasp=g0,
        goal_orientation=_q(r2),
        goal_position=goal_c,
        steps=(
            RotateStep(g0, tuple(axis1), 0.4, _q(r0), _q(r1), c0),
            GaitStep(_q(r1), g0, g1, forces, c0, gait_cost=2.5),
            RotateStep(g1, tuple(axis2), -0.7, _q(r1), _q(r2), c0),
            TranslateStep(g1, _q(r2), c0, delta),
        ),
        mesh_sha256="ab" * 32,
        stats={"planning_time_s": 0.25, "graph": {"nodes": 7}},
    )


def _um(msg) -> np.ndarray:
    return np.array([msg.x, msg.y, msg.z]) * 1e6


def _xyz(msg) -> np.ndarray:
    return np.array([msg.x, msg.y, msg.z])


def _xyzw(msg) -> np.ndarray:
    return np.array([msg.x, msg.y, msg.z, msg.w])


STAMP = Time(sec=12, nanosec=345)


# --------------------------------------------------------------------------------------
# Leaves


def test_leaves_scale_micrometres_and_micronewtons_to_si():
    p = point_msg_from_point((1.0, -250.0, 3e6))
    assert (p.x, p.y, p.z) == (1e-6, -250e-6, 3.0)
    assert point_from_msg(p) == pytest.approx((1.0, -250.0, 3e6), rel=1e-15)
    d = vector3_msg_from_displacement((10.0, 0.0, -2.0))
    assert (d.x, d.z) == (1e-5, -2e-6)
    assert displacement_from_msg(d) == pytest.approx((10.0, 0.0, -2.0), rel=1e-15)
    f = vector3_msg_from_force((0.5, -1.0, 0.0))  # µN
    assert (f.x, f.y) == (0.5e-6, -1e-6)
    assert force_from_msg(f) == pytest.approx((0.5, -1.0, 0.0), rel=1e-15)
    a = vector3_msg_from_direction((0.0, 0.6, -0.8))  # unitless: not scaled
    assert (a.y, a.z) == (0.6, -0.8) and direction_from_msg(a) == (0.0, 0.6, -0.8)


def test_the_unit_boundary_loads_no_planner():
    # Every package uses the leaves; importing them must not load the planner at all.
    code = (
        "import sys, probe_common.ros.geometry_conversions; "
        "print(sorted(m for m in sys.modules if m.startswith('probe_planner')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_quaternions_keep_the_xyzw_order_and_poses_carry_both():
    q = quaternion_msg_from_quat((0.1, 0.2, 0.3, 0.9))
    assert (q.x, q.y, q.z, q.w) == (0.1, 0.2, 0.3, 0.9)
    assert quat_from_msg(q) == (0.1, 0.2, 0.3, 0.9)
    pose = pose_msg_from_pose((100.0, 200.0, 300.0), (0.0, 0.0, 1.0, 0.0))
    assert pose.position.x == pytest.approx(1e-4) and pose.orientation.z == 1.0
    position, quat = pose_from_msg(pose)
    assert position == pytest.approx((100.0, 200.0, 300.0), rel=1e-15)
    assert quat == (0.0, 0.0, 1.0, 0.0)


@pytest.mark.parametrize(
    ("quat", "message"),
    [
        ((math.nan, 0.0, 0.0, 1.0), "q must be finite"),
        ((0.0, math.inf, 0.0, 1.0), "q must be finite"),
        ((0.0, 0.0, 0.0, 0.0), "q is the zero quaternion"),
        ((0.0, 0.0, 0.0, 1.001), r"q must be a unit quaternion: \|q\| = 1.001"),
        ((0.0, 0.0, 0.0, 1.0 + 2e-6), "tolerance 1e-06"),
    ],
)
def test_unit_quat_refuses_bad_quaternions_naming_the_field(quat, message):
    with pytest.raises(InvalidRequestError, match=message):
        checked_quaternion(quat, "q")


def test_unit_quat_normalises_within_tolerance_and_keeps_exact_values_exact():
    q = checked_quaternion((0.0, 0.0, 0.0, 1.0 + 5e-7), "q")
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    s = math.sqrt(0.5)
    assert checked_quaternion((s, 0.0, 0.0, s), "q") == (s, 0.0, 0.0, s)


# --------------------------------------------------------------------------------------
# Plans → messages


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_plan_message_fills_every_field_in_si(seed):
    plan = synthetic_plan(seed)
    msg = plan_msg_from_plan(plan, "cell", STAMP, f"id-{seed}", include_json=True)
    assert msg.header.frame_id == "cell" and msg.header.stamp == STAMP
    assert msg.plan_id == f"id-{seed}"
    # The plan names its mesh by a host path: the message carries only the file name.
    assert (msg.object_name, msg.mesh_uri, msg.mesh_sha256) == ("sphere", "sphere.ply", "ab" * 32)
    assert params_from_msg(msg.params) == plan.params
    assert msg.params.max_force == pytest.approx(plan.params.f_max / 1e6, rel=1e-15)
    assert msg.params.adhesion == ("worst_case" if plan.params.adhesion else "none")
    np.testing.assert_allclose(_um(msg.object_center), plan.center_mesh, rtol=1e-15)
    assert [p.id for p in msg.probes] == [1, 2, 3, 4]
    np.testing.assert_array_equal([_xyz(p.axis) for p in msg.probes], TETRA)
    assert [p.half_angle for p in msg.probes] == [math.pi / 6] * 4
    assert [p.length for p in msg.probes] == pytest.approx([2e-3] * 4, rel=1e-15)
    assert [c.id for c in msg.contacts] == list(range(1, 7))
    np.testing.assert_allclose(
        [_um(c.point) for c in msg.contacts], plan.contact_points, rtol=1e-15
    )
    np.testing.assert_array_equal([_xyz(c.normal) for c in msg.contacts], plan.contact_normals)
    np.testing.assert_allclose(_um(msg.start.position), plan.start_position, rtol=1e-15)
    np.testing.assert_array_equal(_xyzw(msg.start.orientation), plan.start_orientation)
    np.testing.assert_allclose(_um(msg.goal.position), plan.goal_position, rtol=1e-15)
    np.testing.assert_array_equal(_xyzw(msg.goal.orientation), plan.goal_orientation)
    assert list(msg.start_grasp) == [1, 2, 3, 0]

    kinds = [s.kind for s in msg.steps]
    assert kinds == [
        ManipulationStep.KIND_ROTATE,
        ManipulationStep.KIND_GAIT,
        ManipulationStep.KIND_ROTATE,
        ManipulationStep.KIND_TRANSLATE,
    ]
    for step, m in zip(plan.steps, msg.steps, strict=True):
        assert m.cost == pytest.approx(step.cost, abs=0)
        if step.kind is StepKind.ROTATE:
            assert list(m.grasp_before) == list(m.grasp_after) == step.grasp.to_list()
            np.testing.assert_array_equal(_xyz(m.axis), step.axis_world)
            assert m.angle == step.angle
            np.testing.assert_array_equal(_xyzw(m.orientation_before), step.orientation_before)
            np.testing.assert_array_equal(_xyzw(m.orientation_after), step.orientation_after)
            assert _xyz(m.translation).tolist() == [0.0, 0.0, 0.0]
            assert list(m.force_valid) == [False] * 4
        elif step.kind is StepKind.GAIT:
            assert list(m.grasp_before) == step.grasp_before.to_list()
            assert list(m.grasp_after) == step.grasp_after.to_list()
            assert (m.angle, _xyz(m.axis).tolist()) == (0.0, [0.0, 0.0, 0.0])
            assert _xyzw(m.orientation_before).tolist() == list(step.orientation)
            assert _xyzw(m.orientation_after).tolist() == list(step.orientation)
            assert list(m.force_valid) == [f is not None for f in step.forces]
            for f, v, ok in zip(step.forces, m.forces, m.force_valid, strict=True):
                expected = np.zeros(3) if f is None else np.asarray(f) * 1e-6  # µN → N
                np.testing.assert_allclose(_xyz(v), expected, rtol=1e-15, atol=0)
                assert ok == (f is not None)
        else:
            np.testing.assert_allclose(_um(m.translation), step.delta, rtol=1e-15)
            np.testing.assert_allclose(_um(m.position_after), step.position_after, rtol=1e-15)
        if step.kind is not StepKind.TRANSLATE:
            np.testing.assert_array_equal(_xyz(m.position_before), _xyz(m.position_after))
    assert msg.cost_rotation == pytest.approx(1.1, rel=1e-15)
    assert msg.cost_gait == 2.5
    assert msg.cost_total == pytest.approx(3.6, rel=1e-15)
    assert sum(s.cost for s in msg.steps) == pytest.approx(msg.cost_total, rel=1e-15)
    doc = json.loads(msg.plan_json)
    assert doc["format"] == "probe-plan/1" and doc == plan_to_dict(plan)
    assert "\n" not in msg.plan_json  # compact
    # Without the request's include_plan_json, no JSON copy travels.
    assert plan_msg_from_plan(plan, "cell", STAMP, "y").plan_json == ""


@pytest.mark.parametrize(
    ("resource", "bundled", "base", "uri"),
    [
        ("cam.ply", True, "", "package://probe_planner/objects/cam.ply"),
        (
            "cam.ply",
            True,
            "https://cell.example/objects",
            "package://probe_planner/objects/cam.ply",
        ),
        ("parts/gear.stl", False, "", "parts/gear.stl"),
        (
            "parts/gear.stl",
            False,
            "https://cell.example/obj/",
            "https://cell.example/obj/parts/gear.stl",
        ),
    ],
)
def test_mesh_uri_names_no_host_path(resource, bundled, base, uri):
    assert mesh_uri_from_resource(resource, bundled=bundled, objects_uri=base) == uri
    if not base:
        assert resource_from_mesh_uri(uri) == resource


def test_every_step_ends_where_the_next_begins():
    msg = plan_msg_from_plan(synthetic_plan(3), "world", STAMP, "x")
    for a, b in zip(msg.steps[:-1], msg.steps[1:], strict=True):
        assert list(a.grasp_after) == list(b.grasp_before)
        np.testing.assert_array_equal(_xyzw(a.orientation_after), _xyzw(b.orientation_before))
        np.testing.assert_array_equal(_xyz(a.position_after), _xyz(b.position_before))
        for ta, tb in zip(a.tips_after, b.tips_before, strict=True):
            np.testing.assert_allclose(_um(ta), _um(tb), atol=1e-9)
    last = msg.steps[-1]
    np.testing.assert_allclose(_um(last.position_after), _um(msg.goal.position), atol=1e-9)
    np.testing.assert_array_equal(_xyzw(last.orientation_after), _xyzw(msg.goal.orientation))


@pytest.mark.parametrize(("radius", "retract"), [(None, None), (250.0, (10.0, 20.0, 30.0, 40.0))])
def test_tips_are_c_plus_r_p_when_grasping_and_retracted_on_the_axis_when_idle(radius, retract):
    plan = synthetic_plan(4)
    msg = plan_msg_from_plan(
        plan, "world", STAMP, "x", object_radius=radius, retract_distances=retract
    )
    r = radius if radius is not None else np.max(np.linalg.norm(plan.contact_points, axis=1))
    d = np.array(retract if retract is not None else [DEFAULT_RETRACT_DISTANCE] * 4)
    checked_grasping = checked_idle = 0
    for m in msg.steps:
        for grasp, quat, c, tips in (
            (m.grasp_before, m.orientation_before, m.position_before, m.tips_before),
            (m.grasp_after, m.orientation_after, m.position_after, m.tips_after),
        ):
            R = Rotation.from_quat(_xyzw(quat)).as_matrix()
            for k in range(4):
                if grasp[k]:
                    expected = _um(c) + R @ plan.contact_points[grasp[k] - 1]
                    checked_grasping += 1
                else:
                    expected = _um(c) + (r + d[k]) * TETRA[k]
                    checked_idle += 1
                np.testing.assert_allclose(_um(tips[k]), expected, atol=1e-9)
    assert checked_grasping == 3 * 8 and checked_idle == 8


# --------------------------------------------------------------------------------------
# Messages → plans


def test_plan_from_message_with_json_is_exact():
    plan = synthetic_plan(5)
    back = plan_from_plan_msg(plan_msg_from_plan(plan, "world", STAMP, "x", include_json=True))
    assert plan_to_dict(back) == plan_to_dict(plan)
    assert back.steps == plan.steps and back.stats == plan.stats


@pytest.mark.parametrize("clear_json", [False, True])
def test_plan_rebuilt_from_the_fields_matches_the_plan(clear_json):
    plan = synthetic_plan(6)
    msg = plan_msg_from_plan(plan, "world", STAMP, "x", include_json=not clear_json)
    back = plan_from_plan_msg(msg, use_json=False)
    assert back.stats == {}
    assert back.params == plan.params  # carried by the message (PlannerParameters)
    assert back.params.gait_cost == 2.5 and back.params.half_angle == math.pi / 6
    assert back.mesh == "sphere.ply" and back.mesh_sha256 == plan.mesh_sha256
    doc = plan_document_from_msg(msg)
    assert doc["params"] == plan_to_dict(plan)["params"]
    assert back.start_grasp == plan.start_grasp and back.object_name == plan.object_name
    np.testing.assert_allclose(back.contact_points, plan.contact_points, rtol=1e-14)
    np.testing.assert_allclose(back.probe_lengths, plan.probe_lengths, rtol=1e-14)
    np.testing.assert_allclose(back.center_mesh, plan.center_mesh, rtol=1e-14)
    assert back.cost_total == pytest.approx(plan.cost_total, rel=1e-15)
    assert [s.kind for s in back.steps] == [s.kind for s in plan.steps]
    da, db = plan_to_dict(plan)["steps"], plan_to_dict(back)["steps"]
    for sa, sb in zip(da, db, strict=True):
        assert sa.keys() == sb.keys()
        for key in sa:
            if key == "forces":
                for fa, fb in zip(sa[key], sb[key], strict=True):
                    assert (fa is None) == (fb is None)
                    if fa is not None:
                        np.testing.assert_allclose(fb, fa, rtol=1e-14)
            elif isinstance(sa[key], list) and sa[key] and isinstance(sa[key][0], float):
                np.testing.assert_allclose(sb[key], sa[key], rtol=1e-14, atol=1e-12)
            else:
                assert sb[key] == sa[key], key


def test_malformed_plan_messages_are_refused_with_a_reason():
    msg = plan_msg_from_plan(synthetic_plan(7), "world", STAMP, "x")
    msg.steps[1].kind = 7
    with pytest.raises(InvalidRequestError, match=r"steps\[1\].kind must be"):
        plan_from_plan_msg(msg, use_json=False)
    msg = plan_msg_from_plan(synthetic_plan(7), "world", STAMP, "x")
    msg.probes[3].id = 9
    with pytest.raises(InvalidRequestError, match=r"probes must be ids 1\.\.4"):
        plan_from_plan_msg(msg, use_json=False)
    msg = plan_msg_from_plan(synthetic_plan(7), "world", STAMP, "x")
    msg.steps[0].orientation_before = Quaternion(x=0.0, y=0.0, z=0.0, w=2.0)
    with pytest.raises(InvalidRequestError, match=r"steps\[0\].orientation_before"):
        plan_from_plan_msg(msg, use_json=False)
    msg.plan_json = "{not json"
    with pytest.raises(InvalidRequestError, match="malformed"):
        plan_from_plan_msg(msg)
    with pytest.raises(InvalidRequestError, match="malformed"):
        plan_document_from_msg(msg)
    msg = plan_msg_from_plan(synthetic_plan(7), "world", STAMP, "x")
    msg.params.adhesion = "sometimes"
    with pytest.raises(InvalidRequestError, match=r"params\.adhesion"):
        plan_from_plan_msg(msg)


# --------------------------------------------------------------------------------------
# Plan.srv requests


def _request(**fields) -> PlanSrv.Request:
    req = PlanSrv.Request(object_name="bracket")
    req.goal_orientation = Quaternion(x=0.0, y=math.sqrt(0.5), z=0.0, w=math.sqrt(0.5))
    for key, value in fields.items():
        setattr(req, key, value)
    return req


def test_request_converts_metres_to_micrometres_and_zero_values_to_defaults():
    name, request, overrides = request_from_plan_srv(
        _request(start_position=Point(x=1e-4, y=0.0, z=-2e-6), goal_position=Point(x=1e-4))
    )
    assert name == "bracket"
    assert request.start_orientation == (0.0, 0.0, 0.0, 1.0)  # the message's default
    assert request.goal_orientation == (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))
    assert request.start_position == pytest.approx((100.0, 0.0, -2.0), rel=1e-15)
    assert request.goal_position == pytest.approx((100.0, 0.0, 0.0), rel=1e-15)
    assert request.start_grasp is None and request.time_limit is None
    assert overrides == PlanOverrides()


def test_request_carries_overrides_and_a_start_grasp():
    _, request, overrides = request_from_plan_srv(
        _request(
            object_name="  sub/part.stl ",
            start_grasp=[3, 17, 0, 29],
            sampling="ico",
            generations=3,
            adhesion="none",
            time_limit=2.5,
            execute=True,
        )
    )
    assert request.start_grasp == (3, 17, 0, 29) and request.time_limit == 2.5
    assert overrides == PlanOverrides(sampling="ico", generations=3, adhesion=False, execute=True)
    params = overrides.resolve(PlannerParams())
    assert (params.sampling, params.generations, params.adhesion) == ("ico", 3, False)
    assert PlanOverrides(adhesion=True).resolve(PlannerParams(adhesion=False)).adhesion is True
    assert PlanOverrides().resolve(PlannerParams(generations=5)).generations == 5


def test_request_round_trips_through_the_service_message():
    request = PlanRequest(
        start_orientation=(0.0, 0.0, 1.0, 0.0),
        goal_orientation=(0.5, 0.5, 0.5, 0.5),
        start_position=(10.0, -20.0, 30.0),
        goal_position=(0.0, 5.0, 0.0),
        start_grasp=(1, 2, 3, 0),
        time_limit=4.0,
    )
    overrides = PlanOverrides(
        sampling="octa", generations=2, adhesion=True, execute=True, units="mm", body=2
    )
    name, back, back_overrides = request_from_plan_srv(
        plan_srv_request_from_request("cam", request, overrides)
    )
    assert name == "cam" and back_overrides == overrides
    assert back.start_position == pytest.approx(request.start_position, rel=1e-15)
    assert back.goal_position == pytest.approx(request.goal_position, rel=1e-15)
    assert (back.start_orientation, back.goal_orientation) == (
        request.start_orientation,
        request.goal_orientation,
    )
    assert (back.start_grasp, back.time_limit) == (request.start_grasp, request.time_limit)
    _, _, plain = request_from_plan_srv(plan_srv_request_from_request("cam", request))
    assert plain == PlanOverrides()


NAN = math.nan


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"object_name": ""}, "object_name is empty"),
        ({"object_name": "   "}, "object_name is empty"),
        ({"start_orientation": Quaternion(x=NAN, w=1.0)}, "start_orientation must be finite"),
        ({"goal_orientation": Quaternion(z=math.inf, w=1.0)}, "goal_orientation must be finite"),
        ({"goal_orientation": Quaternion(w=0.0)}, "goal_orientation is the zero quaternion"),
        ({"start_orientation": Quaternion(x=1.0, w=1.0)}, "start_orientation must be a unit"),
        ({"start_position": Point(y=NAN)}, "start_position must be finite"),
        ({"goal_position": Point(z=-math.inf)}, "goal_position must be finite"),
        ({"start_grasp": [1, 2, 3]}, "start_grasp must be empty .* or 4 contact ids.*got 3"),
        ({"start_grasp": [1, 2, 3, 4, 5]}, "start_grasp must be empty .*got 5"),
        ({"start_grasp": [1, -2, 3, 0]}, r"start_grasp entries must be contact ids >= 0"),
        ({"sampling": "cube"}, "sampling must be '' .*'octa' or 'ico', got 'cube'"),
        ({"sampling": "OCTA"}, "got 'OCTA'"),
        ({"adhesion": "always"}, "adhesion must be '' .*'none' or 'worst_case', got 'always'"),
        ({"generations": -1}, r"generations must be 0 \(node default\) or 1..8, got -1"),
        ({"generations": 9}, "generations must be .* got 9"),
        ({"time_limit": -1.0}, "time_limit must be 0 .* got -1.0"),
        ({"time_limit": NAN}, "time_limit must be .* got nan"),
        ({"time_limit": math.inf}, "time_limit must be .* got inf"),
        ({"units": "ft"}, r"units must be '' \(node default\) or one of nm, um, mm, .* got 'ft'"),
        ({"body": -1}, r"body must be 0 \(a single-body file\) or K >= 1 .* got -1"),
    ],
)
def test_bad_requests_are_refused_naming_the_field(fields, message):
    with pytest.raises(InvalidRequestError, match=message) as info:
        request_from_plan_srv(_request(**fields))
    assert info.value.code == "INVALID_REQUEST"


def test_all_problems_of_a_request_are_reported_together():
    with pytest.raises(InvalidRequestError) as info:
        request_from_plan_srv(
            _request(goal_orientation=Quaternion(w=0.0), sampling="x", start_grasp=[1])
        )
    text = str(info.value)
    assert "goal_orientation" in text and "sampling" in text and "start_grasp" in text


# --------------------------------------------------------------------------------------
# Why there is no plan


def _diagnosis(**changes):
    from probe_planner.core.diagnosis import FailureKind, NoPathDiagnosis

    fields = {
        "kind": FailureKind.GOAL_UNREACHABLE,
        "reason": "the goal is not reachable",
        "contacts": 44,
        "triples": 13244,
        "force_closure_triples": 1660,
        "graph_nodes": 7291,
        "start_grasps": 355,
        "goal_grasps": 155,
        "reachable_nodes": 595,
        "closest_orientation": (0.0, 0.3535534, 0.3535534, 0.8660254),
        "closest_angle": 1.065,
        "closest_grasp": (3, 0, 13, 40),
    }
    return NoPathDiagnosis(**{**fields, **changes})


def test_no_path_fields_of_the_response():
    from probe_planner.conversions import plan_response_fields_from_diagnosis

    response = PlanSrv.Response()
    assert response.closest_angle == -1.0 and response.graspable_angle == -1.0  # "none"
    for name, value in plan_response_fields_from_diagnosis(_diagnosis()).items():
        setattr(response, name, value)
    assert response.failure_kind == "GOAL_UNREACHABLE"
    q = response.closest_orientation
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.3535534, 0.3535534, 0.8660254)
    assert response.closest_angle == 1.065 and list(response.closest_grasp) == [3, 0, 13, 40]
    assert (response.force_closure_triples, response.start_grasps) == (1660, 355)
    assert (response.goal_grasps, response.reachable_nodes) == (155, 595)
    assert response.graspable_angle == -1.0  # the start was graspable


def test_no_path_fields_when_nothing_is_reachable():
    from probe_planner.conversions import plan_response_fields_from_diagnosis
    from probe_planner.core.diagnosis import FailureKind

    d = _diagnosis(
        kind=FailureKind.START_UNGRASPABLE,
        start_grasps=0,
        reachable_nodes=0,
        closest_orientation=None,
        closest_angle=None,
        closest_grasp=None,
        graspable_orientation=(0.0491, 0.0, 0.0, 0.9988),
        graspable_angle=0.098,
    )
    response = PlanSrv.Response()
    for name, value in plan_response_fields_from_diagnosis(d).items():
        setattr(response, name, value)
    assert response.failure_kind == "START_UNGRASPABLE"
    assert response.closest_angle == -1.0 and list(response.closest_grasp) == []
    assert response.graspable_angle == 0.098 and response.graspable_orientation.x == 0.0491


# --------------------------------------------------------------------------------------
# Graph statistics


def test_graph_stats_message_from_stats_record_and_dict():
    stats = GraphStats(
        sampling="ico",
        generations=3,
        adhesion=False,
        contacts=44,
        orientations=91,
        elementary_rotations=804,
        grasps=31032,
        nodes=20653,
        rotation_edges=35590,
        gait_edges=21182,
        build_time_s=1.5,
        from_cache=True,
    )
    for source in (stats, stats.to_dict()):
        m = graph_stats_msg_from_stats(source)
        assert (m.sampling, m.generations, m.adhesion) == ("ico", 3, "none")
        assert (m.contacts, m.orientations, m.elementary_rotations) == (44, 91, 804)
        assert (m.nodes, m.rotation_edges, m.gait_edges) == (20653, 35590, 21182)
        assert (m.build_time, m.source) == (1.5, GraphStatsMsg.SOURCE_DISK_CACHE)
    held = graph_stats_msg_from_stats(stats, GraphStatsMsg.SOURCE_MEMORY)
    assert held.source == GraphStatsMsg.SOURCE_MEMORY
    assert (
        graph_stats_msg_from_stats({**stats.to_dict(), "adhesion": True}).adhesion == "worst_case"
    )


def test_vector3_of_an_axis_is_not_scaled():
    msg = plan_msg_from_plan(synthetic_plan(8), "world", STAMP, "x", include_json=True)
    axis = msg.steps[0].axis
    assert isinstance(axis, Vector3)
    assert np.linalg.norm(_xyz(axis)) == pytest.approx(1.0, abs=1e-12)
    back = plan_from_json(msg.plan_json)
    assert back.steps[0].axis_world == tuple(_xyz(axis))


def test_shared_step_kinds_and_states_follow_the_messages():
    from probe_msgs.msg import ExecutionStatus

    from probe_common.execution import ExecutionPhase, ExecutionState

    for kind in StepKind:
        assert getattr(ManipulationStep, f"KIND_{kind.name}") == kind.code
        assert StepKind.from_code(kind.code) is kind
    for state in ExecutionState:
        assert getattr(ExecutionStatus, f"STATE_{state.name}") == state.value
    for phase in ExecutionPhase:
        assert getattr(ExecutionStatus, f"PHASE_{phase.name}") == phase.value
