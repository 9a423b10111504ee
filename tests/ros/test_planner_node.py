"""The planner node in-process: a private rclpy context, one executor, no bare sleeps.

One ``PlannerNode`` serves the whole module (in its own namespace, with a temporary graph
cache and objects directory, generations 3 by default so its graph builds in a few
seconds); it preloads ``bracket`` so every request below plans on a graph in memory. A
client node in the same context calls ``plan`` and records what arrives on ``execute``.
``probe-plan-client`` runs in a thread with its own context while the test spins the node.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import threading
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers.imports import require_module
from helpers.ros import plan_service_handshake, wait_for
from scipy.spatial.transform import Rotation

interfaces = require_module("probe_common.ros.interfaces")

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

GENERATIONS = 3
# Goals tried, in order, to find one the planner reaches (with a gait, preferably) and one
# it cannot reach on bracket at N = 3: which is which depends on the core's sampling.
CANDIDATE_GOALS = [
    tuple(float(v) for v in Rotation.from_euler(axis, deg, degrees=True).as_quat())
    for deg in (90, 60, 180, 30, 120)
    for axis in "yxz"
]
CONFIG = (
    Path(__file__).resolve().parents[2]
    / "ros2_ws/src/probe_planner/probe_planner/config/planner.yaml"
)


@dataclasses.dataclass
class Cell:
    """The planner node, a client node and what the client received on ``execute``."""

    context: object
    executor: object
    node: object
    client: object
    namespace: str
    objects_dir: Path
    planners_at_start: int
    goal: tuple = ()
    unreachable: tuple | None = None
    executed: list = dataclasses.field(default_factory=list)

    def wait_for(self, condition, timeout=10.0, message="condition"):
        wait_for(condition, timeout, executor=self.executor, message=message)

    def call(self, request, timeout=60.0):
        future = self.client.call_async(request)
        self.wait_for(future.done, timeout, "the plan response")
        return future.result()


def plan_request(goal, **fields):
    from geometry_msgs.msg import Quaternion
    from probe_msgs.srv import Plan

    req = Plan.Request(object_name="bracket")
    req.goal_orientation = Quaternion(x=goal[0], y=goal[1], z=goal[2], w=goal[3])
    for key, value in fields.items():
        setattr(req, key, value)
    return req


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    rclpy = require_module("rclpy")
    require_module("probe_msgs.srv")
    from probe_msgs.msg import ManipulationPlan
    from probe_msgs.srv import Plan
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from probe_planner.conversions import PlanOverrides
    from probe_planner.core.errors import NoPathError
    from probe_planner.core.request import PlanRequest
    from probe_planner.node import PlannerNode

    objects_dir = tmp_path_factory.mktemp("objects")
    (objects_dir / "broken.stl").write_bytes(b"solid nothing\nendsolid nothing\n")
    outside = tmp_path_factory.mktemp("outside") / "secret.stl"
    outside.write_bytes(b"solid secret\nendsolid secret\n")
    (objects_dir / "link.stl").symlink_to(outside)
    cache_dir = tmp_path_factory.mktemp("cache")
    namespace = f"/planner_test_{uuid.uuid4().hex[:8]}"

    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    nodes = []
    try:
        node = PlannerNode(
            context=context,
            namespace=namespace,
            parameter_overrides=[
                Parameter("default_generations", value=GENERATIONS),
                Parameter("cache_dir", value=str(cache_dir)),
                Parameter("objects_dir", value=str(objects_dir)),
                Parameter("preload", value=["bracket"]),
                Parameter("default_time_limit", value=30.0),
            ],
        )
        nodes.append(node)
        client_node = Node("planner_test_client", context=context, namespace=namespace)
        nodes.append(client_node)
        for n in nodes:
            executor.add_node(n)
        c = Cell(
            context,
            executor,
            node,
            client_node.create_client(Plan, interfaces.PLAN_SERVICE),
            namespace,
            objects_dir,
            node.cached_planners,
        )
        planner = node.planner_for("bracket", PlanOverrides())
        reached = []
        for goal in CANDIDATE_GOALS:
            try:
                plan = planner.plan(PlanRequest((0.0, 0.0, 0.0, 1.0), goal))
                reached.append((plan.n_gaits == 0, goal))
            except NoPathError:
                c.unreachable = c.unreachable or goal
        assert reached, "bracket reaches none of the candidate goals at N = 3"
        with_gait = [goal for no_gait, goal in reached if not no_gait]
        c.goal = (with_gait or [goal for _, goal in reached])[0]
        client_node.create_subscription(
            ManipulationPlan, interfaces.EXECUTE_TOPIC, c.executed.append, 10
        )
        c.wait_for(
            lambda: c.client.service_is_ready() and node._execute_pub.get_subscription_count() > 0,
            10.0,
            "discovery of plan and execute",
        )
        plan_service_handshake(c.client, executor=executor)
        yield c
    finally:
        executor.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=context)


def _xyz(msg) -> np.ndarray:
    return np.array([msg.x, msg.y, msg.z])


def _xyzw(msg) -> np.ndarray:
    return np.array([msg.x, msg.y, msg.z, msg.w])


def _angle(qa, qb) -> float:
    return (Rotation.from_quat(qa).inv() * Rotation.from_quat(qb)).magnitude()


def _assert_valid_plan(cell, response):
    goal = cell.goal
    assert response.success, f"{response.error_code}: {response.message}"
    assert response.error_code == ""
    plan = response.plan
    assert plan.steps and plan.object_name == "bracket"
    assert _angle(_xyzw(plan.steps[-1].orientation_after), goal) < 1e-9
    return plan


# --------------------------------------------------------------------------------------


def test_preload_built_the_planner_before_any_request(cell):
    assert cell.planners_at_start == 1
    assert cell.node.settings.preload == ("bracket",)


def test_a_valid_request_returns_a_plan_whose_fields_match_its_json(cell, plan_checker):
    response = cell.call(plan_request(cell.goal, include_plan_json=True))
    plan = _assert_valid_plan(cell, response)
    assert response.planning_time > 0
    g = response.graph
    assert (g.sampling, g.generations, g.adhesion) == ("octa", GENERATIONS, "worst_case")
    assert g.source == g.SOURCE_MEMORY  # preloaded: the node held it before this request
    assert plan.mesh_uri == "package://probe_planner/objects/bracket.ply"
    assert g.contacts == len(plan.contacts) and g.nodes > 0 and g.rotation_edges > 0
    assert plan.header.frame_id == "world" and len(plan.plan_id) == 32

    doc = json.loads(plan.plan_json)
    assert doc["format"] == "probe-plan/1" and len(doc["steps"]) == len(plan.steps)
    kinds = {0: "rotate", 1: "gait", 2: "translate"}
    for step, d in zip(plan.steps, doc["steps"], strict=True):
        assert kinds[step.kind] == d["kind"]
        if d["kind"] == "rotate":
            assert step.cost == abs(d["angle"]) and step.angle == d["angle"]
            assert list(step.grasp_before) == d["grasp"] == list(step.grasp_after)
            assert _xyz(step.axis).tolist() == d["axis"]
            assert _xyzw(step.orientation_after).tolist() == d["orientation_after"]
        else:
            assert step.cost == d["cost"] == math.pi
            assert list(step.grasp_before) == d["grasp_before"]
            assert list(step.grasp_after) == d["grasp_after"]
            assert list(step.force_valid) == [f is not None for f in d["forces"]]
    assert plan.cost_total == doc["cost"]["total"] == pytest.approx(sum(s.cost for s in plan.steps))
    assert (plan.cost_rotation, plan.cost_gait) == (doc["cost"]["rotation"], doc["cost"]["gait"])
    assert _xyzw(plan.goal.orientation).tolist() == list(cell.goal)
    assert list(plan.start_grasp) == doc["start"]["grasp"]

    # grasping tips on c + R p (contacts from the message, metres)
    points = np.array([_xyz(c.point) for c in plan.contacts])
    for step in plan.steps:
        R = Rotation.from_quat(_xyzw(step.orientation_after)).as_matrix()
        c = _xyz(step.position_after)
        for k, cid in enumerate(step.grasp_after):
            if cid:
                np.testing.assert_allclose(
                    _xyz(step.tips_after[k]), c + R @ points[cid - 1], atol=1e-15
                )
    plan_checker(doc)


def test_the_message_fields_alone_describe_a_valid_plan(cell, plan_checker):
    from probe_planner.conversions import plan_from_plan_msg
    from probe_planner.core.plan import plan_to_dict

    plan = _assert_valid_plan(cell, cell.call(plan_request(cell.goal)))
    plan_checker(plan_to_dict(plan_from_plan_msg(plan, use_json=False)))


def test_the_simulated_driver_accepts_the_plan(cell):
    from probe_driver.conversions import driver_plan_from_msg
    from probe_driver.plan_records import DriverState
    from probe_driver.stages import home_tips_world
    from probe_driver.validation import plan_problems
    from probe_driver_sim.config import load_driver_settings, load_stages

    plan = _assert_valid_plan(cell, cell.call(plan_request(cell.goal)))
    stages = load_stages()
    settings = load_driver_settings()
    state = DriverState(home_tips_world(stages, settings.home_center_um, settings.home_distance_um))
    assert plan_problems(driver_plan_from_msg(plan), stages, state) == []


def test_the_plan_comes_as_a_joint_trajectory_when_asked(cell):
    """include_trajectory: the driver's motion for the plan from the default home, as a
    JointTrajectory of the twelve axes, with its markers; nothing when not asked."""
    import json

    import numpy as np

    from probe_driver.conversions import driver_plan_from_msg, joint_points_from_msg
    from probe_driver.joint_trajectory import joint_points_from_home
    from probe_driver.stages import default_home_tips
    from probe_driver_sim.config import load_stages

    plain = cell.call(plan_request(cell.goal))
    assert plain.success and not plain.trajectory.points and plain.trajectory_markers == ""
    response = cell.call(plan_request(cell.goal, include_trajectory=True))
    plan = _assert_valid_plan(cell, response)
    traj = response.trajectory
    assert list(traj.joint_names) == [f"probe{k}_{a}" for k in range(1, 5) for a in "xyz"]
    got = joint_points_from_msg(traj)
    stages = load_stages()
    want = joint_points_from_home(
        driver_plan_from_msg(plan), stages, default_home_tips(stages), 0.01
    )
    np.testing.assert_allclose(got.times, want.times, atol=1e-9)
    np.testing.assert_allclose(got.positions, want.positions, atol=1e-6)  # µm
    markers = json.loads(response.trajectory_markers)
    assert [m["phase"] for m in markers] == [m.phase for m in want.markers]
    assert markers[0]["step"] == -1 and markers[-1]["step"] == len(plan.steps) - 1


def _unreachable_goal(cell, monkeypatch):
    """A goal bracket cannot reach at N = 3; if every candidate was reachable, the planner
    is made to say NO_PATH (what is tested is the error's way back, not the search)."""
    if cell.unreachable is not None:
        return cell.unreachable
    from probe_planner.core.errors import NoPathError
    from probe_planner.core.planner import Planner

    def no_path(*_args, **_kwargs):
        raise NoPathError("the goal is not reachable (forced by the test)")

    monkeypatch.setattr(Planner, "plan", no_path)
    return cell.goal


BAD_REQUESTS = {
    "nan quaternion": (
        {"start_orientation": ("quat", (math.nan, 0.0, 0.0, 1.0))},
        "INVALID_REQUEST",
        "start_orientation must be finite",
    ),
    "zero quaternion": (
        {"goal_orientation": ("quat", (0.0, 0.0, 0.0, 0.0))},
        "INVALID_REQUEST",
        "goal_orientation is the zero quaternion",
    ),
    "non-unit quaternion": (
        {"goal_orientation": ("quat", (0.0, 0.0, 0.0, 1.1))},
        "INVALID_REQUEST",
        r"goal_orientation must be a unit quaternion: \|q\| = 1.1",
    ),
    "unknown object": (
        {"object_name": "teapot"},
        "UNKNOWN_OBJECT",
        "unknown object 'teapot'.*bracket",
    ),
    "path with ..": (
        {"object_name": "../outside/secret.stl"},
        "UNKNOWN_OBJECT",
        "contains '..'; it must stay inside the objects directory",
    ),
    "absolute path": (
        {"object_name": "/etc/passwd"},
        "UNKNOWN_OBJECT",
        "is absolute",
    ),
    "symlink out of objects_dir": (
        {"object_name": "link.stl"},
        "UNKNOWN_OBJECT",
        "leads outside the objects directory",
    ),
    "broken mesh": ({"object_name": "broken.stl"}, "BAD_MESH", "broken.stl"),
    "start_grasp of 3": (
        {"start_grasp": [1, 2, 3]},
        "INVALID_REQUEST",
        "start_grasp must be empty .* or 4 contact ids",
    ),
    "unknown sampling": (
        {"sampling": "cube"},
        "INVALID_REQUEST",
        "sampling must be .* got 'cube'",
    ),
    "negative generations": (
        {"generations": -2},
        "INVALID_REQUEST",
        "generations must be 0",
    ),
    "four-probe start grasp": (
        {"start_grasp": [1, 2, 3, 4]},
        "INELIGIBLE_GRASP",
        r"start grasp \[1, 2, 3, 4\] is not eligible: a grasp uses exactly three probes",
    ),
    "unreachable goal": ({"goal": "unreachable"}, "NO_PATH", "."),
}


@pytest.mark.parametrize("case", list(BAD_REQUESTS), ids=list(BAD_REQUESTS))
def test_a_bad_request_fails_with_its_code_and_the_node_keeps_serving(cell, case, monkeypatch):
    from geometry_msgs.msg import Quaternion

    fields, code, message = BAD_REQUESTS[case]
    fields = dict(fields)
    goal = cell.goal
    if fields.pop("goal", None) == "unreachable":
        goal = _unreachable_goal(cell, monkeypatch)
    for key, value in list(fields.items()):
        if isinstance(value, tuple) and value[0] == "quat":
            x, y, z, w = value[1]
            fields[key] = Quaternion(x=x, y=y, z=z, w=w)
    response = cell.call(plan_request(goal, **fields))
    assert not response.success
    assert response.error_code == code, response.message
    assert re.search(message, response.message), response.message
    assert len(response.plan.steps) == 0
    monkeypatch.undo()
    _assert_valid_plan(cell, cell.call(plan_request(cell.goal)))


def test_an_unexpected_exception_becomes_internal_and_the_node_keeps_serving(cell, monkeypatch):
    def boom(*_args, **_kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(cell.node, "planner_and_source", boom)
    response = cell.call(plan_request(cell.goal))
    assert (response.success, response.error_code) == (False, "INTERNAL")
    assert "RuntimeError: boom" in response.message
    monkeypatch.undo()
    _assert_valid_plan(cell, cell.call(plan_request(cell.goal)))


def test_execute_publishes_the_plan_and_only_when_asked(cell):
    quiet = _assert_valid_plan(cell, cell.call(plan_request(cell.goal, execute=False)))
    response = cell.call(plan_request(cell.goal, execute=True))
    sent = _assert_valid_plan(cell, response)
    assert "sent to" in response.message
    cell.wait_for(
        lambda: any(m.plan_id == sent.plan_id for m in cell.executed), 10.0, "the plan on execute"
    )
    # One reliable publisher delivers in order: a published quiet plan would be here first.
    assert all(m.plan_id != quiet.plan_id for m in cell.executed)
    (received,) = [m for m in cell.executed if m.plan_id == sent.plan_id]
    assert received.plan_json == sent.plan_json
    assert len(received.steps) == len(sent.steps) and received.cost_total == sent.cost_total


def test_request_overrides_pick_another_planner(cell):
    # generations 3 given explicitly is the same planner as the default: nothing new built.
    before = cell.node.cached_planners
    response = cell.call(
        plan_request(cell.goal, generations=GENERATIONS, sampling="octa", time_limit=5.0)
    )
    _assert_valid_plan(cell, response)
    assert cell.node.cached_planners == before and response.graph.generations == GENERATIONS


# --------------------------------------------------------------------------------------
# Parameters


def test_the_yaml_file_holds_the_declared_defaults():
    from probe_planner.settings import PARAMETERS

    values = yaml.safe_load(CONFIG.read_text())["probe_planner"]["ros__parameters"]
    assert values == {name: default for name, (default, _) in PARAMETERS.items()}


def _node_with(args=None, overrides=()):
    """The settings a PlannerNode reads from ``args`` / ``overrides``; the node is destroyed.

    The node lives for milliseconds, so its participant is destroyed while discovery of
    the module's other participant is still in flight; Fast DDS 2.14 then once hung in
    ``DomainParticipant::set_listener`` (busy-waiting on a discovery callback, cf.
    eProsima/Fast-DDS#6513). On a domain of its own there is nothing to discover.
    """
    rclpy = require_module("rclpy")
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from probe_planner.node import PlannerNode

    context = Context()
    run_domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    rclpy.init(context=context, args=args, domain_id=(run_domain + 50) % 101 + 1)
    try:
        node = PlannerNode(
            context=context,
            parameter_overrides=[Parameter(k, value=v) for k, v in overrides],
        )
        settings = node.settings
        node.destroy_node()
        return settings
    finally:
        rclpy.try_shutdown(context=context)


def test_the_params_file_is_read(tmp_path):
    from probe_planner.core.graph_cache import default_cache_dir
    from probe_planner.core.params import PlannerParams

    settings = _node_with(["probe-planner", "--ros-args", "--params-file", str(CONFIG)])
    assert settings.params == PlannerParams()  # octa, N = 8 × π/8, worst-case adhesion
    assert settings.cache_dir == default_cache_dir() and settings.objects_dir is None
    assert (settings.default_time_limit, settings.frame_id, settings.preload) == (10.0, "world", ())
    custom = tmp_path / "planner.yaml"
    custom.write_text(
        "/**:\n  ros__parameters:\n    default_sampling: ico\n    default_generations: 2\n"
        "    default_adhesion: none\n    frame_id: cell\n"
    )
    settings = _node_with(["probe-planner", "--ros-args", "--params-file", str(custom)])
    assert settings.params == PlannerParams(sampling="ico", generations=2, adhesion=False)
    assert settings.frame_id == "cell"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ([("default_sampling", "cube")], "default_sampling must be one of"),
        ([("default_adhesion", "sticky")], "default_adhesion must be one of"),
        ([("default_generations", 0)], "default_generations must be an integer 1..8"),
        ([("default_time_limit", -1.0)], "default_time_limit must be > 0"),
        ([("objects_dir", "/no/such/dir")], "objects_dir '/no/such/dir' is not a directory"),
        ([("probes_config", "/no/such.yaml")], "cannot read probe layout"),
        ([("theta_samp", 0.0)], r"theta_samp must be a number in \(0, π\]"),
        (
            [("theta_samp", math.pi / 6)],
            "default_generations 8 at theta_samp 0.5236 rad reach 240°",
        ),
    ],
)
def test_bad_parameters_stop_the_node_with_a_clear_message(overrides, message):
    from probe_planner.core.errors import ConfigError

    with pytest.raises(ConfigError, match=message):
        _node_with(overrides=overrides)


def test_theta_samp_sets_the_sampling_and_bounds_the_requests_generations():
    from probe_planner.conversions import PlanOverrides
    from probe_planner.core.errors import InvalidRequestError

    # The paper's sampling: 4 generations of 30° (the 120° ball).
    settings = _node_with(overrides=[("theta_samp", math.pi / 6), ("default_generations", 4)])
    assert (settings.params.theta_samp, settings.params.generations) == (math.pi / 6, 4)
    assert PlanOverrides(generations=6).resolve(settings.params).generations == 6  # to π
    with pytest.raises(InvalidRequestError, match="at most 6"):
        PlanOverrides(generations=7).resolve(settings.params)


def test_an_unknown_preload_object_stops_the_node():
    from probe_planner.core.errors import UnknownObjectError

    with pytest.raises(UnknownObjectError, match="teapot"):
        _node_with(overrides=[("preload", ["teapot"])])


# --------------------------------------------------------------------------------------
# probe-plan-client


def _run_client(cell, argv):
    from probe_planner import client

    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("status", client.main(argv)))
    thread.start()
    cell.wait_for(lambda: not thread.is_alive(), 60.0, "probe-plan-client to exit")
    thread.join()
    return result["status"]


def test_client_prints_the_plan_and_writes_json(cell, tmp_path, capsys):
    out = tmp_path / "plan.json"
    goal = ",".join(repr(v) for v in cell.goal)
    argv = ["--object", "bracket", "--goal", goal, "--output", str(out)]
    status = _run_client(cell, [*argv, "--service", f"{cell.namespace}/plan"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert "plan for 'bracket'" in captured.out and f"octa N={GENERATIONS}" in captured.out
    doc = json.loads(out.read_text())
    assert doc["format"] == "probe-plan/1"
    assert _angle(doc["steps"][-1]["orientation_after"], cell.goal) < 1e-9


@pytest.mark.parametrize(
    ("argv", "status", "text"),
    [
        (["--object", "teapot", "--goal", "0,0,0,1"], 2, "UNKNOWN_OBJECT: unknown object"),
        (
            ["--object", "bracket", "--goal", "0,0,0,1", "--start-grasp", "5,5,9,0"],
            2,
            "INVALID_REQUEST: invalid Plan",
        ),
        (["--object", "bracket", "--goal", "0,0,0,2"], 2, "must be a unit quaternion"),
        (["--object", "bracket", "--goal", "unreachable"], 3, "NO_PATH"),
    ],
)
def test_client_exit_status_follows_the_error_code(cell, capsys, monkeypatch, argv, status, text):
    if argv[-1] == "unreachable":
        argv = [*argv[:-1], ",".join(repr(v) for v in _unreachable_goal(cell, monkeypatch))]
    assert _run_client(cell, [*argv, "--service", f"{cell.namespace}/plan"]) == status
    assert text in capsys.readouterr().err


def test_client_without_a_service_fails_after_its_timeout(cell, capsys):
    argv = ["--object", "bracket", "--goal", "0,0,0,1", "--service", "/nobody", "--timeout", "0.3"]
    assert _run_client(cell, argv) == 1
    assert "no /nobody service after 0.3 s" in capsys.readouterr().err


def test_client_refuses_malformed_arguments(capsys):
    from probe_planner import client

    assert client.main(["--object", "bracket", "--goal", "1,2"]) == 2
    assert "a quaternion x,y,z,w must be 4 comma-separated numbers" in capsys.readouterr().err
