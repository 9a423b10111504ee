"""The 3D scene (``probe_cell.scene``, ``probe_cell.conversions``, ``probe-scene``).

Pure tests of the geometry (cones against their analytic surface, roles against the plan's
grasps, tick assembly against every arrival order), conversion tests of the markers
(object points placed by the marker pose land on ``R p + c``), and an in-process test: the
planner node plans with ``execute=true``, the driver executes, and every scene published on
the way is checked against the driver's own samples of the same stamp.
"""

from __future__ import annotations

import itertools
import math
import uuid

import numpy as np
import pytest
from helpers.imports import require_module
from helpers.ros import plan_service_handshake
from scipy.spatial.transform import Rotation

from probe_cell.scene import (
    MAX_DRAWN_FACES,
    ProbeRole,
    SceneModel,
    TickAssembler,
    cone_triangles,
    contact_hull_geometry,
    mesh_geometry,
    scene_view,
)
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import (
    GaitStep,
    Grasp,
    Plan,
    RotateStep,
    TranslateStep,
    plan_from_dict,
    plan_to_dict,
)

interfaces = require_module("probe_common.ros.interfaces")

# -- cones -------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(5))
def test_cone_triangles_lie_on_the_cone_and_face_outwards(seed):
    rng = np.random.default_rng(seed)
    tip = rng.uniform(-500, 500, 3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    phi, length, segments = rng.uniform(0.1, 0.8), rng.uniform(50, 2000), int(rng.integers(3, 40))
    tri = cone_triangles(tip, axis * rng.uniform(0.5, 3.0), phi, length, segments)
    assert tri.shape == (6 * segments, 3)
    tri = tri.reshape(-1, 3, 3)
    side, base = tri[:segments], tri[segments:]

    rel = tri.reshape(-1, 3) - tip
    height = rel @ axis
    radial = np.linalg.norm(rel - height[:, None] * axis, axis=1)
    assert np.all(height >= -1e-9) and np.all(height <= length + 1e-9)
    # Every vertex is on the cone's closed surface: the apex, the rim or the base centre.
    on_rim = np.isclose(height, length) & np.isclose(radial, length * math.tan(phi))
    at_apex = np.isclose(height, 0.0, atol=1e-9) & np.isclose(radial, 0.0, atol=1e-9)
    at_centre = np.isclose(height, length) & np.isclose(radial, 0.0, atol=1e-6)
    assert np.all(on_rim | at_apex | at_centre)

    def normals(t):
        return np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])

    centroid = tip + 0.75 * length * axis  # inside the solid cone
    for t in (side, base):
        outward = (t.mean(axis=1) - centroid) * normals(t)
        assert np.all(outward.sum(axis=1) > 0)
    assert np.allclose(normals(base) / np.linalg.norm(normals(base), axis=1)[:, None], axis)


def test_cone_area_converges_to_the_analytic_surface():
    phi, length = 0.5, 1000.0
    radius = length * math.tan(phi)
    exact = math.pi * radius * (radius + math.hypot(radius, length))  # lateral + base
    errors = []
    for segments in (8, 32, 128):
        t = cone_triangles(np.zeros(3), np.array([0, 0, 1.0]), phi, length, segments)
        t = t.reshape(-1, 3, 3)
        area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum()
        errors.append(abs(area - exact) / exact)
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-3


def test_cone_triangles_refuse_too_few_segments():
    with pytest.raises(ValueError, match="segments must be >= 3"):
        cone_triangles(np.zeros(3), np.array([0, 0, 1.0]), 0.5, 10.0, 2)


# -- object geometry ---------------------------------------------------------------------


def test_mesh_geometry_keeps_small_meshes_and_decimates_big_ones(monkeypatch):
    import trimesh

    from probe_planner.core.objects import load_bundled

    small = trimesh.creation.icosphere(subdivisions=2)  # 320 faces
    g = mesh_geometry(small.vertices, small.faces, "ball")
    assert g.faces.shape == (320, 3) and g.source == "mesh ball"
    assert g.triangle_points_object_um.shape == (960, 3)
    # A non-convex part (the bracket, its holes and notches) with 10 688 faces.
    bracket = load_bundled("bracket").mesh
    big = bracket.subdivide().subdivide()
    g = mesh_geometry(big.vertices, big.faces, "bracket")
    assert g.source == f"mesh bracket decimated from {len(big.faces)} to {len(g.faces)} faces"
    assert 1000 <= len(g.faces) <= MAX_DRAWN_FACES
    drawn = trimesh.Trimesh(g.vertices_object_um, g.faces, process=False)
    assert drawn.is_winding_consistent and drawn.volume == pytest.approx(big.volume, rel=0.01)
    assert drawn.volume < 0.8 * big.convex_hull.volume  # the concavities are still there
    # Every drawn vertex lies on the part's surface (to 0.5 % of its size).
    _, distance, _ = trimesh.proximity.closest_point(bracket, g.vertices_object_um)
    assert distance.max() < 0.005 * bracket.scale

    # Without the decimator: the convex hull, faces outward, and the source says so.
    def unavailable(*args, **kwargs):
        raise ImportError("No module named 'fast_simplification'")

    monkeypatch.setattr(trimesh.Trimesh, "simplify_quadric_decimation", unavailable)
    g = mesh_geometry(big.vertices, big.faces, "bracket")
    assert g.source == "convex hull of mesh bracket"
    hull = trimesh.Trimesh(g.vertices_object_um, g.faces, process=False)
    assert hull.is_winding_consistent and hull.volume == pytest.approx(big.convex_hull.volume)
    cube = np.array(list(itertools.product((0.0, 1.0), repeat=3)))
    assert trimesh.Trimesh(*_geometry_arrays(contact_hull_geometry(cube))).volume > 0


def _geometry_arrays(g):
    return g.vertices_object_um, g.faces


def test_contact_hull_geometry_and_its_degenerate_cases():
    cube = np.array(list(itertools.product((0.0, 1.0), repeat=3)))
    assert contact_hull_geometry(cube).faces.shape == (12, 3)
    assert contact_hull_geometry(cube[:3]).source == "none"
    flat = np.c_[np.random.default_rng(0).random((10, 2)), np.zeros(10)]
    assert contact_hull_geometry(flat).source == "none"


# -- roles and captions ------------------------------------------------------------------


def _plan(n_contacts: int = 8) -> Plan:
    """A plan of three steps (rotate, gait, translate) on a contact row, four probes."""
    axes = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / math.sqrt(3)
    q0 = (0.0, 0.0, 0.0, 1.0)
    q1 = tuple(Rotation.from_rotvec([0.0, 0.0, 0.1]).as_quat())
    origin = (0.0, 0.0, 0.0)
    return Plan(
        object_name="thing",
        mesh="",
        center_mesh=origin,
        params=PlannerParams(),
        probe_axes_world=axes,
        probe_half_angles=np.full(4, 0.5),
        probe_lengths=np.full(4, 2000.0),
        contact_points=[[float(i), 0.0, 0.0] for i in range(n_contacts)],
        contact_normals=[[1.0, 0.0, 0.0]] * n_contacts,
        start_orientation=q0,
        start_position=origin,
        start_grasp=Grasp((1, 2, 3, 0)),
        goal_orientation=q1,
        goal_position=(10.0, 0.0, 0.0),
        steps=(
            RotateStep(Grasp((1, 2, 3, 0)), (0.0, 0.0, 1.0), 0.1, q0, q1, origin),
            GaitStep(q1, Grasp((1, 2, 3, 0)), Grasp((1, 0, 3, 4)), (None,) * 4, origin),
            TranslateStep(Grasp((1, 0, 3, 4)), q1, origin, (10.0, 0.0, 0.0)),
        ),
    )


def _plan_document(n_contacts: int = 8) -> dict:
    """:func:`_plan` as a probe-plan/1 document, its probes out of order on purpose."""
    doc = plan_to_dict(_plan(n_contacts))
    doc["probes"] = [doc["probes"][k] for k in (3, 1, 0, 2)]
    return doc


def test_roles_follow_the_steps_grasps():
    model = SceneModel.from_plan(
        plan_from_dict(_plan_document()), contact_hull_geometry(np.zeros((0, 3)))
    )
    H, M, I = ProbeRole.HOLDING, ProbeRole.MOVING, ProbeRole.IDLE  # noqa: E741
    assert list(model.roles(0)) == [H, H, H, I]
    assert list(model.roles(1)) == [H, M, H, M]
    assert list(model.roles(2)) == [H, I, H, H]
    assert list(model.roles(-1)) == [H, H, H, I]  # before the first step: the start grasp
    assert list(model.roles(-1, finished=True)) == [H, I, H, H]  # after the last
    assert list(model.roles(1, finished=True)) == [H, I, H, H]  # whatever the step
    # Probes sorted by id whatever the document's order.
    assert np.allclose(model.probe_axes[0], np.ones(3) / math.sqrt(3))


def test_malformed_plans_are_refused():
    """A scene is drawn from a plan read by the typed reader (core.plan.plan_from_dict):
    what it refuses, and a plan without four probes, never reach the scene."""
    geometry = contact_hull_geometry(np.zeros((0, 3)))
    doc = _plan_document()
    doc["probes"] = doc["probes"][:3]
    with pytest.raises(ValueError, match="4 probes, this one 3"):
        SceneModel.from_plan(plan_from_dict(doc), geometry)
    doc = _plan_document()
    doc["steps"].append({"kind": "jump"})
    with pytest.raises(
        ValueError, match=r"steps\[3\]\.kind must be rotate, gait or translate, got 'jump'"
    ):
        SceneModel.from_plan(plan_from_dict(doc), geometry)


def test_scene_view_caption_and_cones():
    model = SceneModel.from_plan(
        _plan(), contact_hull_geometry(np.eye(4)[:, :3]), cone_length_um=300.0
    )
    tips = np.arange(12.0).reshape(4, 3)
    view = scene_view(model, tips, step_index=1, step_progress=0.426, state="executing")
    assert view.caption == "thing: step 2/3 gait (43 %)"
    assert view.probe_triangles_world_um.shape == (4, 6 * 16, 3)
    for k in range(4):  # each cone's apex is its tip, its height the requested 300 µm
        cone = view.probe_triangles_world_um[k]
        assert np.allclose(cone[0], tips[k])
        assert np.max((cone - tips[k]) @ model.probe_axes[k]) == pytest.approx(300.0)
    assert view.object_position_um is None
    approach = scene_view(model, tips, step_index=-1, step_progress=0.3, state="executing")
    assert approach.caption == "thing: approach to the start grasp (30 %)"
    stopped = scene_view(model, tips, step_index=1, state="cancelled")
    assert stopped.caption == "thing: cancelled at step 2/3"
    done = scene_view(model, tips, step_index=2, state="succeeded", finished=True)
    assert done.caption == "thing: succeeded (3 steps)"
    assert list(done.roles) == list(model.roles(-1, finished=True))
    bare = scene_view(None, tips)
    assert bare.caption == "no plan" and bare.probe_triangles_world_um.shape == (4, 0, 3)


# -- tick assembly -----------------------------------------------------------------------


def _tick_messages(stamp: int, with_object: bool) -> list[tuple[int, str, object]]:
    msgs = [(stamp, "tips", f"tips{stamp}"), (stamp, "status", f"status{stamp}")]
    if with_object:
        msgs.append((stamp, "object", f"object{stamp}"))
    return msgs


@pytest.mark.parametrize("order", list(itertools.permutations(range(3))))
def test_ticks_are_complete_whatever_the_arrival_order(order):
    assembler = TickAssembler(period_ns=0)
    # The first object pose announces that objects now belong to every tick.
    assert assembler.add(0, "object", "object0") is None
    out = []
    for stamp in (10, 20, 30):
        msgs = _tick_messages(stamp, with_object=True)
        for i in order:
            tick = assembler.add(*msgs[i])
            if tick is not None:
                out.append(tick)
    assert [(t.stamp_ns, t.tips_world_um, t.status, t.object_pose) for t in out] == [
        (s, f"tips{s}", f"status{s}", f"object{s}") for s in (10, 20, 30)
    ]


def test_ticks_without_an_object_and_throttling():
    assembler = TickAssembler(period_ns=100)
    got = []
    for stamp in range(0, 1000, 10):  # a 100 Hz driver in ns units of 10
        for msg in _tick_messages(stamp, with_object=False):
            tick = assembler.add(*msg)
            if tick is not None:
                got.append(tick.stamp_ns)
    assert got == list(range(0, 1000, 100))  # exactly every 10th tick, none missed
    assert all(t is None for t in [assembler.add(995, "tips", "x")])  # incomplete


def _rule(status: str) -> bool | None:  # statuses here are strings: "idle", "exec", "done"
    return {"exec": True, "idle": False}.get(status)


@pytest.mark.parametrize("order", list(itertools.permutations(range(3))))
def test_the_first_tick_of_a_plan_waits_for_its_object_whatever_the_order(order):
    assembler = TickAssembler(period_ns=0, object_rule=_rule)
    # Idle ticks have no object and need none.
    assert assembler.add(10, "tips", "t10") is None
    assert assembler.add(10, "status", "idle").object_pose is None
    # The first executing tick: tips, object, status in any order; it comes with its object.
    msgs = [(20, "tips", "t20"), (20, "object", "o20"), (20, "status", "exec")]
    out = [t for i in order if (t := assembler.add(*msgs[i])) is not None]
    assert [(t.stamp_ns, t.object_pose) for t in out] == [(20, "o20")]


def test_a_driver_restarted_without_an_object_is_not_waited_for():
    assembler = TickAssembler(period_ns=0, object_rule=_rule)
    for stamp, status in ((10, "exec"), (20, "done")):
        for kind, value in (("tips", "t"), ("object", "o"), ("status", status)):
            tick = assembler.add(stamp, kind, value)
        assert tick is not None and tick.object_pose == "o"
    # After a plan ended the object stays: a tick without its pose waits for it.
    assert assembler.add(30, "tips", "t") is None
    assert assembler.add(30, "status", "done") is None
    assert assembler.add(30, "object", "o").stamp_ns == 30
    # Restarted: idle, no object published; every tick is drawn, and none waits after.
    for stamp in (40, 50):
        assert assembler.add(stamp, "tips", "t") is None
        assert assembler.add(stamp, "status", "idle").object_pose is None
    assert assembler.add(60, "tips", "t") is None
    assert assembler.add(60, "status", "done").object_pose is None  # no object seen since


def _drawn(assembler, messages) -> list[int]:
    return [t.stamp_ns for m in messages if (t := assembler.add(*m)) is not None]


def test_a_lost_or_late_tick_moves_no_other_scene():
    # A jittery 100 Hz driver (stamps in ns units of 10, up to 3 late).
    rng = np.random.default_rng(7)
    stamps = [0] + [10 * i + int(j) for i, j in enumerate(rng.integers(0, 4, 199), start=1)]
    ticks = [_tick_messages(s, with_object=False) for s in stamps]
    reference = _drawn(TickAssembler(period_ns=100), [m for t in ticks for m in t])
    assert reference == [stamps[10 * k] for k in range(20)]  # the first tick of each cell
    # Tick 50 loses its status; tick 120's messages arrive after tick 121's, so tick 121
    # completes first in cell 12 (a spacing rule would shift every later scene by a tick).
    ticks[50] = [m for m in ticks[50] if m[1] != "status"]
    ticks[120], ticks[121] = ticks[121], ticks[120]
    got = _drawn(TickAssembler(period_ns=100), [m for t in ticks for m in t])
    assert got == [stamps[51 if k == 5 else 121 if k == 12 else 10 * k] for k in range(20)]


def test_ticks_drop_the_stale_and_restart_when_time_goes_back():
    assembler = TickAssembler(period_ns=0, keep=3, reset_ns=1000)
    assert assembler.add(10, "tips", "a") is None  # never completed
    assert assembler.add(20, "tips", "b") is None
    assert assembler.add(20, "status", "s").stamp_ns == 20
    # Tick 10 is older than a delivered tick: its late status completes nothing.
    assert assembler.add(10, "tips", "a") is None
    assert assembler.add(10, "status", "late") is None
    assert assembler._pending == {}
    # Time going back by more than reset_ns (a replay starting over) starts afresh.
    for msg in _tick_messages(5000, with_object=False):
        assembler.add(*msg)
    got = [assembler.add(*m) for m in _tick_messages(100, with_object=False)]
    assert got[-1] is not None and got[-1].stamp_ns == 100
    # Never more than `keep` pending ticks.
    assembler = TickAssembler(period_ns=0, keep=3)
    for stamp in range(10):
        assembler.add(stamp, "tips", stamp)
    assert sorted(assembler._pending) == [7, 8, 9]
    with pytest.raises(ValueError, match="unknown kind"):
        assembler.add(1, "joints", None)
    with pytest.raises(ValueError, match="keep >= 1"):
        TickAssembler(period_ns=10, keep=0)


# -- markers -----------------------------------------------------------------------------


@pytest.fixture
def conversions(ros_import):
    ros_import("visualization_msgs.msg")
    import probe_cell.conversions as conv

    return conv


def _points(marker) -> np.ndarray:
    return np.array([(p.x, p.y, p.z) for p in marker.points])


@pytest.mark.parametrize("scale", [1.0, 1000.0])
def test_markers_place_the_object_where_the_pose_says(conversions, scale):
    import trimesh
    from std_msgs.msg import Header
    from visualization_msgs.msg import Marker

    box = trimesh.creation.box(extents=(200.0, 100.0, 50.0))
    model = SceneModel.from_plan(_plan(), mesh_geometry(box.vertices, box.faces, "box"))
    rot = Rotation.from_rotvec([0.3, -0.2, 1.1])
    center = np.array([10.0, -20.0, 30.0])
    tips = np.array([[100.0, 0, 0], [0, 100.0, 0], [0, 0, 100.0], [50.0, 50, 50]])
    view = scene_view(
        model, tips, object_position_um=center, object_quat=rot.as_quat(), step_index=1
    )
    header = Header(frame_id="world")
    header.stamp.sec = 7
    msg = conversions.marker_array_from_view(view, header, scale=scale)
    by = {(m.ns, m.id): m for m in msg.markers}
    assert set(by) == {("object", 0), ("probes", 1), ("probes", 2), ("probes", 3),
                       ("probes", 4), ("tips", 0), ("caption", 0)}  # fmt: skip
    assert all(m.header.frame_id == "world" and m.header.stamp.sec == 7 for m in msg.markers)
    factor = scale / 1e6

    obj = by["object", 0]
    assert obj.type == Marker.TRIANGLE_LIST and obj.action == Marker.ADD
    p, q = obj.pose.position, obj.pose.orientation
    placed = Rotation.from_quat([q.x, q.y, q.z, q.w]).apply(_points(obj)) + np.array(
        [p.x, p.y, p.z]
    )
    expected = rot.apply(box.vertices[box.faces].reshape(-1, 3)) + center
    assert np.allclose(placed, expected * factor, atol=1e-12 * scale)

    tip_marker = by["tips", 0]
    assert np.allclose(_points(tip_marker), tips * factor)
    assert len(tip_marker.colors) == 4
    alphas = [by["probes", k].color.a for k in (1, 2, 3, 4)]
    roles = model.roles(1)
    assert [conversions.ROLE_ALPHA[ProbeRole(int(r))] for r in roles] == pytest.approx(alphas)
    assert np.allclose(_points(by["probes", 1])[0], tips[0] * factor)
    assert by["caption", 0].text == "thing: step 2/3 gait (0 %)"

    # Without a placed object the object marker is deleted, not left behind.
    gone = conversions.marker_array_from_view(scene_view(model, tips), header)
    assert [m.action for m in gone.markers if m.ns == "object"] == [Marker.DELETE]


def test_state_names_follow_the_message_constants(ros_import):
    ros_import("probe_msgs.msg")
    from probe_msgs.msg import ExecutionStatus

    from probe_common.execution import EXECUTION_STATE_NAMES, execution_state_name

    for value, name in enumerate(EXECUTION_STATE_NAMES):
        assert getattr(ExecutionStatus, f"STATE_{name.upper()}") == value
    assert execution_state_name(6) == "" and execution_state_name(-1, unknown="?") == "?"


def test_tips_um_refuses_a_wrong_pose_count(conversions):
    from geometry_msgs.msg import Pose, PoseArray

    with pytest.raises(ValueError, match="holds 4 poses, this message 3"):
        conversions.tips_um(PoseArray(poses=[Pose()] * 3))


# -- the node, in-process ----------------------------------------------------------------


def test_scene_node_draws_every_tick_it_publishes_from_that_tick(
    ros_context, driver_cell, ros_import, tmp_path
):
    ros_import("probe_msgs.srv")
    ros_import("visualization_msgs.msg")
    from geometry_msgs.msg import Quaternion
    from probe_msgs.msg import ExecutionStatus
    from probe_msgs.srv import Plan
    from rclpy.parameter import Parameter
    from visualization_msgs.msg import Marker, MarkerArray

    from probe_cell.scene_node import SceneNode
    from probe_common.stamps import ns_from_stamp as stamp_ns
    from probe_planner.node import PlannerNode

    cell = driver_cell(time_scale=20.0)
    namespace = cell.driver.get_namespace()
    planner = PlannerNode(
        context=ros_context.context,
        namespace=namespace,
        parameter_overrides=[
            Parameter("default_generations", value=3),
            Parameter("cache_dir", value=str(tmp_path / "cache")),
        ],
    )
    scene = SceneNode(
        context=ros_context.context,
        namespace=namespace,
        parameter_overrides=[Parameter("rate", value=20.0)],
    )
    for node in (planner, scene):
        ros_context.nodes.append(node)
        ros_context.executor.add_node(node)
    client = ros_context.create_node(f"scene_test_{uuid.uuid4().hex[:6]}", namespace=namespace)
    scenes: list = []
    client.create_subscription(MarkerArray, interfaces.SCENE_TOPIC, scenes.append, 100)
    plan_client = client.create_client(Plan, interfaces.PLAN_SERVICE)
    ros_context.wait_for(plan_client.service_is_ready, 20.0, "/plan")
    plan_service_handshake(plan_client, executor=ros_context.executor)

    response = None
    for deg, axis in itertools.product((90, 60, 180, 30, 120), "yxz"):
        goal = Rotation.from_euler(axis, deg, degrees=True).as_quat()
        req = Plan.Request(object_name="bracket", execute=True)
        req.goal_orientation = Quaternion(x=goal[0], y=goal[1], z=goal[2], w=goal[3])
        future = plan_client.call_async(req)
        ros_context.wait_for(future.done, 120.0, "the plan")
        if future.result().success:
            response = future.result()
            break
    assert response is not None, "bracket reaches none of the goals at N = 3"
    plan_id = response.plan.plan_id
    cell.wait_state(plan_id, ExecutionStatus.STATE_SUCCEEDED, timeout=120.0)
    ros_context.wait_for(
        lambda: any("succeeded" in m.text for s in scenes for m in s.markers if m.ns == "caption"),
        10.0,
        "a scene of the finished plan",
    )
    # Stop the driver's ticks and let the subscribers catch up: a loaded executor may have
    # published scenes (and tips) that the client has not taken yet.
    ros_context.executor.remove_node(cell.driver)

    def caught_up() -> bool:
        tip_stamps = {stamp for stamp, _ in cell.tips}
        drawn = {stamp_ns(m.markers[0].header.stamp) for m in scenes}
        return len(scenes) == scene.published and drawn <= tip_stamps

    ros_context.wait_for(caught_up, 10.0, "every scene and its tips received")

    tips_by_stamp = dict(cell.tips)
    objects_by_stamp = {s: (p, q) for s, p, q in cell.objects}
    n_steps = len(response.plan.steps)
    stamps, captions = [], set()
    for msg in scenes:
        by = {(m.ns, m.id): m for m in msg.markers}
        stamp = stamp_ns(by["tips", 0].header.stamp)
        stamps.append(stamp)
        # The tips drawn are the driver's tips of that very tick.
        assert np.allclose(_points(by["tips", 0]) * 1e6, tips_by_stamp[stamp], atol=1e-6)
        obj = by["object", 0]
        if obj.action == Marker.ADD and stamp in objects_by_stamp:
            position, quat = objects_by_stamp[stamp]
            p, q = obj.pose.position, obj.pose.orientation
            assert np.allclose(np.array([p.x, p.y, p.z]) * 1e6, position, atol=1e-6)
            assert np.allclose([q.x, q.y, q.z, q.w], quat, atol=1e-12)
        captions.add(by["caption", 0].text)
    # At most one scene per 50 ms cell of the driver's stamps (20 Hz), and something while
    # executing.
    assert np.all(np.diff(np.array(stamps) // 50_000_000) > 0)
    assert any(f"/{n_steps} " in c for c in captions), captions
    assert scene.published == len(scenes)
    final = {(m.ns, m.id): m for m in scenes[-1].markers}
    assert final["object", 0].action == Marker.ADD and len(final["object", 0].points) > 0
    # After the last step the probes of the final grasp hold, the fourth is idle.
    final_grasp = np.array(response.plan.steps[-1].grasp_after)
    alphas = np.array([final["probes", k].color.a for k in (1, 2, 3, 4)])
    assert np.allclose(alphas, np.where(final_grasp > 0, 0.95, 0.2), atol=1e-6)
    assert np.count_nonzero(final_grasp) == 3


@pytest.mark.parametrize(
    ("parameter", "message"),
    [
        ("rate:=-1.0", "rate must be positive"),
        ("scale:=0.0", "scale must be positive"),
        ("cone_segments:=2", "cone_segments must be >= 3"),
    ],
)
def test_probe_scene_refuses_bad_parameters(python_process, ros_import, parameter, message):
    ros_import("visualization_msgs.msg")
    child = python_process(["-m", "probe_cell.scene_node", "--ros-args", "-p", parameter])
    assert child.popen.wait(timeout=60) == 2, child.output()
    assert f"probe-scene: {message}" in child.output()


def test_scene_node_survives_malformed_input(ros_context, ros_import):
    ros_import("probe_msgs.msg")
    ros_import("visualization_msgs.msg")
    from geometry_msgs.msg import Pose, PoseArray, PoseStamped
    from probe_msgs.msg import ExecutionStatus, ManipulationPlan
    from visualization_msgs.msg import MarkerArray

    from probe_cell.scene_node import SceneNode

    namespace = f"/scene_bad_{uuid.uuid4().hex[:6]}"
    scene = SceneNode(context=ros_context.context, namespace=namespace)
    ros_context.nodes.append(scene)
    ros_context.executor.add_node(scene)
    client = ros_context.create_node("scene_bad_client", namespace=namespace)
    got: list = []
    client.create_subscription(MarkerArray, interfaces.SCENE_TOPIC, got.append, 10)
    pubs = {
        "tips": client.create_publisher(
            PoseArray, interfaces.TIP_POSES_TOPIC, interfaces.TOPIC_QOS
        ),
        "status": client.create_publisher(
            ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, interfaces.TOPIC_QOS
        ),
        "object": client.create_publisher(
            PoseStamped, interfaces.OBJECT_POSE_TOPIC, interfaces.TOPIC_QOS
        ),
        "plan": client.create_publisher(
            ManipulationPlan, interfaces.EXECUTE_TOPIC, interfaces.TOPIC_QOS
        ),
    }
    ros_context.wait_for(
        lambda: (
            all(p.get_subscription_count() > 0 for p in pubs.values())
            and scene.count_subscribers("scene") > 0
        ),
        10.0,
        "discovery",
    )
    pubs["plan"].publish(ManipulationPlan(plan_id="broken", plan_json="{not json"))

    def tick(sec: int, n_poses: int) -> None:
        tips = PoseArray(poses=[Pose() for _ in range(n_poses)])
        status = ExecutionStatus(state=ExecutionStatus.STATE_EXECUTING, plan_id="broken")
        pose = PoseStamped()  # an executing driver places the object
        pose.pose.orientation.w = 1.0
        for msg in (tips, status, pose):
            msg.header.stamp.sec = sec
            msg.header.frame_id = "world"
        pubs["tips"].publish(tips)
        pubs["object"].publish(pose)
        pubs["status"].publish(status)

    tick(10, 3)  # three poses: ignored (warned), no scene
    tick(20, 4)
    ros_context.wait_for(lambda: len(got) >= 1, 10.0, "a scene after the bad input")
    assert len(got) == 1 and got[0].markers[0].header.stamp.sec == 20
    by = {(m.ns, m.id): m for m in got[0].markers}
    # The unreadable plan is not drawn: no cones, no object, the caption says so.
    assert ("probes", 1) not in by and by["object", 0].action == by["object", 0].DELETE
    assert by["caption", 0].text == "executing"
