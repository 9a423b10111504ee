"""The ``probe-planner`` node: serves ``/plan`` (probe_msgs/srv/Plan), sends plans to ``/execute``.

Translation only: parameters → :class:`~probe_planner.settings.PlannerSettings` (checked
in :mod:`probe_planner.settings`); a request is converted to core records by
:mod:`probe_planner.conversions`, its planner taken from the
:class:`~probe_planner.planner_pool.PlannerPool`, planned by
:class:`probe_planner.core.planner.Planner`, and converted back. Any
:class:`~probe_planner.core.errors.PlannerError` becomes ``success=false`` with its
``code`` and message; anything else becomes ``INTERNAL`` (logged with its traceback). The
node keeps serving either way.

Planners (object, contacts, stability tables, graph) are kept in memory by the pool, one
per (object file, sampling, generations, adhesion), least recently used first out; graphs
are also cached on disk, so a restarted node reloads instead of rebuilding.

Threading: the ``/plan`` service has its own mutually exclusive callback group, so requests
are planned one at a time (the core is CPU-bound and the GIL would serialise it anyway),
while :func:`main` spins a two-thread ``MultiThreadedExecutor`` so that the node's other
services (parameters, type description) answer while a request builds a graph.

Topics and services (relative names, so ``/plan`` and ``/execute`` in the root namespace):

- service ``plan`` (probe_msgs/srv/Plan);
- publishes ``execute`` (probe_msgs/msg/ManipulationPlan) when a request asks for it:
  reliable, keep-last 10, *volatile*. A plan on ``/execute`` is a command; a driver that
  starts later must not receive and run an old one, so there is no transient-local history.
"""

from __future__ import annotations

import sys
import time
import traceback
import uuid
from dataclasses import replace

from builtin_interfaces.msg import Time
from probe_msgs.msg import GraphStats, ManipulationPlan
from probe_msgs.srv import Plan as PlanSrv
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from probe_common.probes import ProbeSet, default_probe_set, load_probe_set
from probe_common.ros.diagnostics import DiagnosticsPublisher
from probe_common.ros.interfaces import EXECUTE_TOPIC, PLAN_SERVICE, TOPIC_QOS
from probe_common.ros.node_runner import spin_node
from probe_common.ros.parameters import ParameterSpec, declare_parameters
from probe_planner.conversions import (
    PlanOverrides,
    graph_stats_msg_from_stats,
    mesh_uri_from_resource,
    plan_msg_from_plan,
    plan_response_fields_from_diagnosis,
    request_from_plan_srv,
)
from probe_planner.core.errors import NoPathError, PlannerError
from probe_planner.core.objects import is_bundled
from probe_planner.core.plan import goal_summary
from probe_planner.core.planner import Planner
from probe_planner.health import PlannerHealth
from probe_planner.planner_pool import GraphSource, PlannerPool, log_name, params_label
from probe_planner.settings import PARAMETERS, PlannerSettings

#: Largest time between two points of a ``/plan`` joint trajectory [s] (the driver's
#: default control period).
TRAJECTORY_PERIOD = 0.01

#: ``GraphStats.source`` of each :class:`~probe_planner.planner_pool.GraphSource`.
_SOURCE_CODES = {
    GraphSource.MEMORY: GraphStats.SOURCE_MEMORY,
    GraphSource.DISK_CACHE: GraphStats.SOURCE_DISK_CACHE,
    GraphSource.BUILT: GraphStats.SOURCE_BUILT,
}


class PlannerNode(Node):
    """Serves ``/plan``; publishes requested plans on ``/execute``.

    Parameters
    ----------
    node_name : str
    **kwargs
        Passed to ``rclpy.node.Node`` (``context``, ``namespace``, ``parameter_overrides``,
        ``cli_args``...).

    Raises
    ------
    ConfigError
        Invalid parameters or probe layout.
    PlannerError
        An object of ``preload`` that cannot be loaded (e.g. ``UnknownObjectError``).
    """

    def __init__(self, node_name: str = "probe_planner", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.settings = self._read_settings()
        self.probes: ProbeSet = (
            load_probe_set(self.settings.probes_config)
            if self.settings.probes_config
            else default_probe_set()
        )
        self._pool = PlannerPool(self.settings, self.probes, log=self.get_logger().info)
        self._plan_group = MutuallyExclusiveCallbackGroup()
        self._execute_pub = self.create_publisher(ManipulationPlan, EXECUTE_TOPIC, TOPIC_QOS)
        for name in self.settings.preload:
            self.get_logger().info(f"preloading {name!r} ({params_label(self.settings.params)})")
            self.planner_for(name, PlanOverrides())
        self._service = self.create_service(
            PlanSrv, PLAN_SERVICE, self._on_plan, callback_group=self._plan_group
        )
        self.health = PlannerHealth()
        self._diagnostics = DiagnosticsPublisher(
            self,
            lambda: [
                self.health.status(f"{self.get_name()}: planner", "planner", self.cached_planners)
            ],
        )
        where = self.settings.objects_dir or "bundled objects only"
        service = self.resolve_service_name(self._service.srv_name)
        self.get_logger().info(
            f"serving {service} ({params_label(self.settings.params)} by default; "
            f"objects: {where}; graph cache: {self.settings.cache_dir})"
        )

    # ----------------------------------------------------------------------------------

    def _read_settings(self) -> PlannerSettings:
        # All read once at start-up: read-only (docs/planner-node.md, "Parameters").
        specs = [
            ParameterSpec(
                name,
                default,
                description,
                array_type=Parameter.Type.STRING_ARRAY if name == "preload" else None,
            )
            for name, (default, description) in PARAMETERS.items()
        ]
        return PlannerSettings.from_values(declare_parameters(self, specs))

    def planner_for(self, object_name: str, overrides: PlanOverrides) -> Planner:
        """The planner of an object and a request's parameters, built (or loaded) on first use.

        Raises
        ------
        UnknownObjectError, MeshError, InvalidRequestError
            As :meth:`planner_and_source`.
        """
        return self.planner_and_source(object_name, overrides)[0]

    def planner_and_source(self, object_name: str, overrides: PlanOverrides) -> tuple[Planner, int]:
        """:meth:`planner_for`, and where its graph came from for this call
        (``GraphStats.SOURCE_MEMORY`` for a planner held since an earlier request, else
        ``SOURCE_DISK_CACHE`` or ``SOURCE_BUILT``).

        Raises
        ------
        UnknownObjectError, MeshError
            From :meth:`probe_planner.planner_pool.PlannerPool.resolve` (and ``MeshError``
            from ``planner_and_source``: a mesh without three usable contacts).
        InvalidRequestError
            The overrides reach beyond the half-turn (``PlanOverrides.resolve``).
        """
        obj = self._pool.resolve(object_name, units=overrides.units, body=overrides.body)
        planner, source = self._pool.planner_and_source(
            obj, overrides.resolve(self.settings.params)
        )
        return planner, _SOURCE_CODES[source]

    @property
    def cached_planners(self) -> int:
        """Number of planners held in memory."""
        return len(self._pool)

    def _fill_trajectory(self, response, plan_msg: ManipulationPlan, planner: Planner) -> None:
        """The plan's motion from the stages' home as a joint trajectory, with its markers
        (docs/driver.md, "Joint trajectories"); a plan the driver would refuse from home
        gets none, and the response's message says why."""
        from probe_driver.conversions import (
            driver_plan_from_msg,
            joint_trajectory_msg_from_points,
            markers_json_from_points,
        )
        from probe_driver.errors import PlanRejectedError
        from probe_driver.joint_trajectory import joint_points_from_home
        from probe_driver.stages import default_home_tips

        stages = tuple(planner.probes)
        try:
            points = joint_points_from_home(
                driver_plan_from_msg(plan_msg), stages, default_home_tips(stages), TRAJECTORY_PERIOD
            )
        except PlanRejectedError as exc:
            response.message += f"; no trajectory: {exc}"
            return
        response.trajectory = joint_trajectory_msg_from_points(
            points, Time(), self.settings.frame_id
        )
        response.trajectory_markers = markers_json_from_points(points)

    def _on_plan(self, request: PlanSrv.Request, response: PlanSrv.Response) -> PlanSrv.Response:
        t0 = time.perf_counter()
        name = log_name(request.object_name)
        log = self.get_logger()
        query_s = None
        source = None
        try:
            object_name, plan_request, overrides = request_from_plan_srv(request)
            planner, source = self.planner_and_source(object_name, overrides)
            response.graph = graph_stats_msg_from_stats(planner.graph.stats, source)
            if plan_request.time_limit is None:
                plan_request = replace(plan_request, time_limit=self.settings.default_time_limit)
            t_query = time.perf_counter()
            try:
                plan = planner.plan(plan_request)
            finally:
                query_s = time.perf_counter() - t_query
            plan_msg = plan_msg_from_plan(
                plan,
                self.settings.frame_id,
                self.get_clock().now().to_msg(),
                uuid.uuid4().hex,
                object_radius=planner.obj.radius,
                retract_distances=[p.retract_distance for p in planner.probes],
                mesh_uri=mesh_uri_from_resource(
                    planner.obj.resource,
                    bundled=is_bundled(planner.obj),
                    objects_uri=self.settings.objects_uri,
                ),
                include_json=overrides.include_json,
            )
            response.plan = plan_msg
            response.success = True
            response.error_code = ""
            response.message = (
                f"{len(plan.steps)} steps ({plan.n_gaits} gaits), cost {plan.cost_total:.4f} rad"
            )
            for repair in plan.mesh_repairs:
                response.message += f"; mesh: {repair}"
            response.message += goal_summary(plan)
            if request.include_trajectory:
                self._fill_trajectory(response, plan_msg, planner)
            if overrides.execute:
                self._execute_pub.publish(plan_msg)
                response.message += f"; sent to {self._execute_pub.topic_name}"
        except PlannerError as exc:
            response.success = False
            response.error_code = exc.code
            response.message = str(exc)
            if isinstance(exc, NoPathError) and exc.diagnosis is not None:
                for field, value in plan_response_fields_from_diagnosis(exc.diagnosis).items():
                    setattr(response, field, value)
        except Exception as exc:  # the node keeps serving whatever goes wrong
            log.error(f"plan {name}: unexpected error\n{traceback.format_exc()}")
            response.success = False
            response.error_code = "INTERNAL"
            response.message = f"internal error: {type(exc).__name__}: {exc}"
        response.planning_time = time.perf_counter() - t0
        self.health.record(
            success=response.success,
            error_code=response.error_code,
            query_s=query_s,
            graph_built=None if source is None else source == GraphStats.SOURCE_BUILT,
        )
        outcome = "ok" if response.success else response.error_code
        line = f"plan {name}: {outcome}, {response.message}, {response.planning_time:.3f} s"
        # rclpy ties a logging call site to one severity: one call per severity.
        if response.success:
            log.info(line)
        elif is_handshake(request):
            # Clients prove both directions of the service with it (docs/testing.md): not
            # a client's mistake, so not a warning.
            log.debug(f"{line} (handshake)")
        else:
            log.warning(line)
        return response


def is_handshake(request: PlanSrv.Request) -> bool:
    """A request with an empty ``object_name``: refused at once, the clients' handshake."""
    return not request.object_name


_USAGE = """usage: probe-planner [--ros-args ...]

Serves /plan (probe_msgs/srv/Plan) for the bundled objects (and the mesh files of the
objects_dir parameter). Parameters: --ros-args --params-file planner.yaml, or
--ros-args -p default_generations:=3 (see docs/planner-node.md)."""


def main(args=None) -> int:
    """Console script ``probe-planner``; with no arguments it serves the bundled objects."""
    argv = sys.argv if args is None else args
    extra = remove_ros_args(argv)[1:]
    if extra and extra[0] in ("-h", "--help"):
        print(_USAGE)
        return 0
    if extra:
        print(
            f"{_USAGE}\nprobe-planner: unrecognised arguments: {' '.join(extra)}", file=sys.stderr
        )
        return 2
    return spin_node(
        "probe-planner",
        PlannerNode,
        argv,
        config_errors=PlannerError,
        describe=lambda exc: f"[{exc.code}] {exc}",
        make_executor=lambda: MultiThreadedExecutor(num_threads=2),
    )


if __name__ == "__main__":
    sys.exit(main())
