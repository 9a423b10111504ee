"""The root of the tests: DDS isolation, the plan checker, fixtures every tier shares.

Helpers are plain modules of the ``tests/helpers`` package (``from helpers.ros import
wait_for``), never imported from a conftest; each tier folder's own conftest marks its
tests (:mod:`helpers.tiers`) and holds the fixtures only that tier uses.

DDS isolation: every test run talks on its own ROS domain, over localhost only. The
variables are taken from the environment when set, else derived from the PID of this
pytest process by :mod:`probe_tools.processes` (the harness the load benchmark uses too),
so ``scripts/test.sh`` and a bare ``pytest`` are isolated alike. Child processes started
with :func:`python_process` (or the harness) inherit the same values.

ROS tests skip cleanly when rclpy (or the built ``probe_msgs``) is missing, so the pure-core
tests run anywhere; with ``PROBE_REQUIRE_ROS=1`` (set by ``scripts/test.sh``) a missing ROS
stack is an error instead of a skip.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import Any

import pytest
from helpers.driver import DriverCell
from helpers.imports import require_module
from helpers.plans import CAM_GOAL, driver_plan_of
from helpers.ros import (
    RosTestContext,
)

from probe_tools.processes import DDS_VARIABLES, isolate

# The independent plan checker (tests/plan_checker.py) provides the `plan_checker` fixture.
pytest_plugins = ("plan_checker",)


# This run's DDS isolation (probe_tools.processes): the pytest process and every child it
# starts use the same domain (from the PID unless set) and discover over localhost only.
isolate()


def pytest_report_header(config):
    return "DDS: " + ", ".join(f"{k}={os.environ.get(k, '')}" for k in DDS_VARIABLES)


@pytest.fixture
def ros_import() -> Callable[[str], ModuleType]:
    """Return :func:`require_module`: ``ros_import("probe_msgs.srv")`` imports or skips."""
    return require_module


@pytest.fixture
def ros_context() -> Iterator[RosTestContext]:
    """Yield a :class:`RosTestContext`; shut down its nodes, executor and context after."""
    rclpy = require_module("rclpy")
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    ros = RosTestContext(rclpy=rclpy, context=context, executor=executor)
    try:
        yield ros
    finally:
        executor.shutdown()
        for node in ros.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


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


@pytest.fixture(scope="module")
def stages():
    """The driver's four stages from the shipped probe layout."""
    from probe_driver_sim.config import load_stages

    return load_stages()


@pytest.fixture(scope="module")
def home(stages):
    """The driver's home tips, shape (4, 3), world [µm], from the shipped settings."""
    from probe_driver.stages import home_tips_world
    from probe_driver_sim.config import load_driver_settings

    settings = load_driver_settings()
    return home_tips_world(stages, settings.home_center_um, settings.home_distance_um)


@pytest.fixture
def driver_cell(ros_context: RosTestContext, ros_import: Callable[[str], ModuleType]):
    """Yield ``make(time_scale, control_rate=100.0) -> DriverCell`` (a fresh driver each)."""
    ros_import("probe_msgs.msg")

    def make(time_scale: float, control_rate: float = 100.0) -> DriverCell:
        import uuid

        import numpy as np
        from geometry_msgs.msg import PoseArray, PoseStamped
        from probe_msgs.msg import ExecutionStatus, ManipulationPlan
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Empty

        from probe_common.ros import interfaces
        from probe_common.ros.geometry_conversions import point_from_msg
        from probe_common.stamps import ns_from_stamp
        from probe_driver_sim.node import DriverSimNode

        namespace = f"/driver_test_{uuid.uuid4().hex[:8]}"
        driver = DriverSimNode(
            context=ros_context.context,
            namespace=namespace,
            parameter_overrides=[
                Parameter("time_scale", value=float(time_scale)),
                Parameter("control_rate", value=float(control_rate)),
            ],
        )
        ros_context.nodes.append(driver)
        ros_context.executor.add_node(driver)
        client = ros_context.create_node("driver_test_client", namespace=namespace)
        c = DriverCell(
            ros_context,
            driver,
            client.create_publisher(
                ManipulationPlan, interfaces.EXECUTE_TOPIC, interfaces.TOPIC_QOS
            ),
            client.create_publisher(Empty, interfaces.CANCEL_TOPIC, interfaces.TOPIC_QOS),
        )
        client.create_subscription(
            PoseArray,
            interfaces.TIP_POSES_TOPIC,
            lambda m: c.tips.append(
                (
                    ns_from_stamp(m.header.stamp),
                    np.array([point_from_msg(p.position) for p in m.poses]),
                )
            ),
            1000,
        )

        def on_object(m: Any) -> None:
            o = m.pose.orientation
            c.objects.append(
                (
                    ns_from_stamp(m.header.stamp),
                    point_from_msg(m.pose.position),
                    np.array([o.x, o.y, o.z, o.w]),
                )
            )

        client.create_subscription(PoseStamped, interfaces.OBJECT_POSE_TOPIC, on_object, 1000)
        client.create_subscription(JointState, interfaces.JOINT_STATES_TOPIC, c.joints.append, 1000)
        client.create_subscription(
            ExecutionStatus, interfaces.EXECUTION_STATUS_TOPIC, c.statuses.append, 1000
        )
        c.wait_for(
            lambda: (
                c.execute.get_subscription_count() > 0
                and c.cancel.get_subscription_count() > 0
                and bool(c.tips)
                and bool(c.statuses)
            ),
            10.0,
            "discovery",
        )
        return c

    return make
