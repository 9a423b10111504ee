"""Every node's parameters as ``ros2 param`` sees them, through the parameter services.

The client is what the ``ros2 param`` verbs do (rclpy's ``AsyncParameterClient`` on the
node's ``list_parameters`` / ``get_parameters`` / ``describe_parameters`` /
``set_parameters`` services, over DDS): ``ros2 param dump`` is a list and a get of every
name, so each must have a value; each parameter is either read-only (a set is refused,
not ignored) or applied live (a set changes what the node does, a bad value is refused
with its reason).
"""

from __future__ import annotations

import math

import pytest
from helpers.imports import require_module

interfaces = require_module("probe_common.ros.interfaces")

pytestmark = pytest.mark.ros

NOT_SET = 0  # rcl_interfaces ParameterType.PARAMETER_NOT_SET


def _nodes():
    """(node class path, live parameters, overrides) of every node of the cell."""
    return {
        "planner": ("probe_planner.node:PlannerNode", set()),
        "driver": ("probe_driver_sim.node:DriverSimNode", {"idle_status_rate"}),
        "vision": ("probe_driver_sim.vision_node:VisionSimNode", set()),
        "executive": (
            "probe_executive.node:ExecutiveNode",
            {
                "tolerance_rad",
                "max_replans",
                "confirm",
                "settle",
                "plan_timeout_s",
                "measurement_timeout_s",
                "status_timeout_s",
                "resend_period_s",
                "open_loop",
            },
        ),
        "scene": ("probe_cell.scene_node:SceneNode", set()),
    }


def _make(ros_context, path: str, namespace: str):
    import importlib

    module, cls = path.split(":")
    node = getattr(importlib.import_module(module), cls)(
        context=ros_context.context, namespace=namespace
    )
    ros_context.nodes.append(node)
    ros_context.executor.add_node(node)
    return node


class ParamCli:
    """``ros2 param`` verbs against one node, waiting on the executor."""

    def __init__(self, ros_context, node_name: str) -> None:
        from rclpy.parameter_client import AsyncParameterClient

        self.ros = ros_context
        self.client = AsyncParameterClient(ros_context.create_node("param_cli"), node_name)
        ros_context.wait_for(self.client.services_are_ready, 30, f"{node_name}'s parameters")

    def _wait(self, future):
        self.ros.wait_for(future.done, 30, "a parameter service answer")
        return future.result()

    def list(self) -> list[str]:
        return list(self._wait(self.client.list_parameters()).result.names)

    def get(self, names):
        return list(self._wait(self.client.get_parameters(list(names))).values)

    def describe(self, names):
        return list(self._wait(self.client.describe_parameters(list(names))).descriptors)

    def set(self, name: str, value):
        from rclpy.parameter import Parameter

        return self._wait(self.client.set_parameters([Parameter(name, value=value)])).results[0]

    def dump(self) -> dict:
        """name → ParameterValue, as ``ros2 param dump`` gathers them (list, then get)."""
        names = self.list()
        return dict(zip(names, self.get(names), strict=True))


@pytest.mark.parametrize("which", sorted(_nodes()))
def test_every_parameter_has_a_value_and_is_read_only_or_live(ros_context, which, tmp_path):
    import uuid

    path, live = _nodes()[which]
    namespace = f"/p{uuid.uuid4().hex[:10]}"
    node = _make(ros_context, path, namespace)
    cli = ParamCli(ros_context, f"{namespace}/{node.get_name()}")
    dump = cli.dump()
    unset = sorted(name for name, value in dump.items() if value.type == NOT_SET)
    assert not unset, f"ros2 param dump would print no value for {unset}"
    assert "use_sim_time" in dump and len(dump) >= 3
    descriptors = dict(zip(dump, cli.describe(dump), strict=True))
    ours = set(dump) - {"use_sim_time", "start_type_description_service"}
    for name in ours:
        assert descriptors[name].description, f"{name} has no description"
        assert descriptors[name].read_only == (name not in live), name
    assert live <= ours, f"live parameters not declared: {live - ours}"
    # a read-only parameter is refused, not ignored: its value stays
    fixed = sorted(ours - live)
    if fixed:
        name = fixed[0]
        result = cli.set(name, _other_value(dump[name]))
        assert not result.successful and "read-only" in result.reason, (name, result)
        assert cli.get([name])[0] == dump[name]


def _other_value(value):
    """A value of the same ROS type as ``value`` (a ParameterValue) but different."""
    from rclpy.parameter import parameter_value_to_python

    current = parameter_value_to_python(value)
    if isinstance(current, bool):
        return not current
    if isinstance(current, int | float):
        return current + 1
    if isinstance(current, str):
        return current + "x"
    return list(current) + (["x"] if not current or isinstance(current[0], str) else [1.0])


def test_the_planner_dump_is_complete(ros_context):
    import uuid

    namespace = f"/p{uuid.uuid4().hex[:10]}"
    node = _make(ros_context, "probe_planner.node:PlannerNode", namespace)
    cli = ParamCli(ros_context, f"{namespace}/{node.get_name()}")
    from rclpy.parameter import parameter_value_to_python

    from probe_planner.settings import PARAMETERS

    dump = cli.dump()
    assert set(PARAMETERS) <= set(dump)
    assert parameter_value_to_python(cli.get(["preload"])[0]) == []
    assert parameter_value_to_python(dump["default_generations"]) == 8


def test_the_executive_applies_its_parameters_live_and_refuses_bad_values(ros_context):
    import uuid

    namespace = f"/p{uuid.uuid4().hex[:10]}"
    node = _make(ros_context, "probe_executive.node:ExecutiveNode", namespace)
    cli = ParamCli(ros_context, f"{namespace}/{node.get_name()}")
    assert cli.set("tolerance_rad", 0.01).successful
    assert node.settings.tolerance == pytest.approx(0.01)
    assert cli.set("open_loop", True).successful and node.settings.open_loop
    assert cli.set("measurement_timeout_s", 2.5).successful
    assert node.settings.measurement_timeout == 2.5
    bad = cli.set("tolerance_rad", -1.0)
    assert not bad.successful and "tolerance must be > 0 rad" in bad.reason
    assert node.settings.tolerance == pytest.approx(0.01)
    bad = cli.set("settle", 0)
    assert not bad.successful and "settle must be an integer >= 1" in bad.reason
    assert math.isclose(node.settings.tolerance, 0.01)


def test_the_driver_applies_its_idle_status_rate_live(ros_context):
    import uuid

    from probe_msgs.msg import ExecutionStatus

    namespace = f"/p{uuid.uuid4().hex[:10]}"
    node = _make(ros_context, "probe_driver_sim.node:DriverSimNode", namespace)
    cli = ParamCli(ros_context, f"{namespace}/{node.get_name()}")
    statuses: list = []
    listener = ros_context.create_node("status_listener", namespace=namespace)
    listener.create_subscription(
        ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, statuses.append, 100
    )
    ros_context.wait_for(lambda: len(statuses) >= 2, 30, "two idle statuses")
    # idle at 1 Hz: 20 statuses would take 20 s; at 50 Hz they take 0.4 s
    assert cli.set("idle_status_rate", 50.0).successful
    assert node.settings.idle_status_rate == 50.0
    count = len(statuses)
    ros_context.wait_for(lambda: len(statuses) >= count + 20, 8, "idle statuses at 50 Hz")
    assert all(s.state == ExecutionStatus.STATE_IDLE for s in statuses)
    bad = cli.set("idle_status_rate", -1.0)
    assert not bad.successful and "idle_status_rate" in bad.reason
    refused = cli.set("use_sim_time", True)
    assert not refused.successful and "read at start-up only" in refused.reason
    refused = cli.set("control_rate", 5.0)
    assert not refused.successful and "read-only" in refused.reason


@pytest.mark.parametrize("name", [*_nodes(), "bridge"])
def test_a_destroyed_node_is_freed_with_its_participant(name):
    # A node kept alive after destroy_node and shutdown keeps its context, and with it a DDS
    # participant: enough of those in one process (tests, probe-cell) and a participant
    # created later gets an id outside the localhost discovery range and nobody discovers
    # it (the driver's gc.freeze() at configure did that to every driver of a process).
    import gc
    import importlib
    import weakref

    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    rclpy = require_module("rclpy")
    path = (
        "probe_driver.bridge_node:TrajectoryBridgeNode" if name == "bridge" else _nodes()[name][0]
    )
    module, cls = path.split(":")
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    node = getattr(importlib.import_module(module), cls)(context=context, namespace="/freed")
    executor.add_node(node)
    executor.spin_once(timeout_sec=0.05)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    alive = weakref.ref(node), weakref.ref(context)
    del node, executor, context
    gc.collect()
    assert alive[0]() is None, f"the {name} node outlives destroy_node and shutdown"
    assert alive[1]() is None, "its context (the DDS participant) outlives the node"
