"""``probe-plan-client``: call ``/plan`` from the shell (stands in for ``ros2 service call``).

Example::

    probe-plan-client --object bracket --goal 0.7071068,0,0,0.7071068 --output plan.json

The equivalent service call with the ROS 2 command line::

    ros2 service call /plan probe_msgs/srv/Plan "{object_name: bracket,
      start_orientation: {w: 1.0}, goal_orientation: {x: 0.7071068, w: 0.7071068}}"

Positions on the command line are in micrometres (the service takes metres). Orientations,
positions and grasps are read as ``probe-plan`` reads them (:mod:`probe_planner.cli.args`):
hand-typed quaternions (``0.7071,0,0,0.7071``) are normalised when their norm is within 1e-3
of 1 and refused otherwise, and values may start with a minus sign
(``--start -0.4477,0.3610,...``).

Exit status: 0 success; 2 bad request (INVALID_REQUEST, UNKNOWN_OBJECT, BAD_MESH,
INELIGIBLE_GRASP, or bad arguments); 3 no path (NO_PATH); 1 anything else (TIMEOUT,
INTERNAL, no service, no response).
"""

from __future__ import annotations

import argparse
import json
import sys
import uuid
from pathlib import Path

import rclpy
from geometry_msgs.msg import Point, Quaternion
from probe_msgs.msg import GraphStats
from probe_msgs.srv import Plan
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from probe_common.ros.dds import apply_dds_defaults
from probe_common.ros.interfaces import PLAN_SERVICE, absolute
from probe_planner.cli.args import ArgumentParser, add_mesh_arguments, add_query_arguments
from probe_planner.conversions import (
    UM_PER_M,
    plan_document_from_msg,
    plan_from_plan_msg,
)
from probe_planner.core.errors import PlannerError
from probe_planner.core.params import SAMPLINGS
from probe_planner.settings import ADHESION_MODELS

#: Error codes of a request the caller has to fix (exit status 2).
BAD_REQUEST_CODES = ("INVALID_REQUEST", "UNKNOWN_OBJECT", "BAD_MESH", "INELIGIBLE_GRASP")

EXIT_OK, EXIT_OTHER, EXIT_BAD_REQUEST, EXIT_NO_PATH = 0, 1, 2, 3


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``probe-plan-client``."""
    p = ArgumentParser(
        prog="probe-plan-client",
        description="Call the /plan service of a running probe-planner and print the plan.",
        epilog="ROS arguments go after --ros-args (e.g. --ros-args -r __ns:=/cell).",
    )
    p.add_argument(
        "--object", required=True, help="bundled object name or mesh file in objects_dir"
    )
    add_query_arguments(p)
    add_mesh_arguments(p)
    p.add_argument("--sampling", choices=SAMPLINGS, default="", help="default: the node's")
    p.add_argument("--generations", type=int, default=0, help="default: the node's")
    p.add_argument(
        "--adhesion", choices=tuple(ADHESION_MODELS), default="", help="default: the node's"
    )
    p.add_argument("--time-limit", type=float, default=0.0, help="search time limit [s]")
    p.add_argument("--execute", action="store_true", help="also send the plan to /execute")
    p.add_argument(
        "--timeout", type=float, default=10.0, help="how long to wait for the service [s]"
    )
    p.add_argument(
        "--response-timeout",
        type=float,
        default=300.0,
        help="how long to wait for the answer [s] (a first request may build a graph)",
    )
    p.add_argument(
        "--service",
        default=absolute(PLAN_SERVICE),
        help=f"service name (default {absolute(PLAN_SERVICE)})",
    )
    p.add_argument("--output", type=Path, default=None, help="write the probe-plan/1 JSON here")
    return p


def request_from_args(args: argparse.Namespace):
    """The ``probe_msgs/srv/Plan`` request of parsed arguments (positions µm → m)."""

    def point(xyz_um):
        x, y, z = (v / UM_PER_M for v in xyz_um)
        return Point(x=x, y=y, z=z)

    def quat(q):
        x, y, z, w = q
        return Quaternion(x=x, y=y, z=z, w=w)

    return Plan.Request(
        object_name=args.object,
        start_orientation=quat(args.start),
        start_position=point(args.start_position),
        goal_orientation=quat(args.goal),
        goal_position=point(args.goal_position or args.start_position),
        start_grasp=list(args.start_grasp or ()),
        sampling=args.sampling,
        generations=args.generations,
        adhesion=args.adhesion,
        time_limit=args.time_limit,
        # --output writes the planner's own document, statistics included.
        include_plan_json=args.output is not None,
        execute=args.execute,
        units=args.units or "",
        body=args.body or 0,
    )


#: How the summary names ``GraphStats.source``.
_GRAPH_SOURCES = {
    GraphStats.SOURCE_BUILT: "built",
    GraphStats.SOURCE_DISK_CACHE: "loaded from the disk cache",
    GraphStats.SOURCE_MEMORY: "held in memory; got",
}


def summary_from_response(response) -> str:
    """Readable lines of a successful response: steps, costs, planning time, graph."""
    lines = []
    try:
        lines.append(plan_from_plan_msg(response.plan).summary())
    except PlannerError as exc:  # still show what the fields say
        lines.append(f"(plan unreadable: {exc})")
    g = response.graph
    lines.append(f"  plan id {response.plan.plan_id}; service time {response.planning_time:.3f} s")
    lines.append(
        f"  graph: {g.sampling} N={g.generations} adhesion={g.adhesion}"
        f", {g.contacts} contacts, {g.orientations} orientations, {g.nodes} nodes, "
        f"{g.rotation_edges} rotation + {g.gait_edges} gait edges "
        f"({_GRAPH_SOURCES.get(g.source, f'source {g.source}')} in {g.build_time:.2f} s)"
    )
    return "\n".join(lines)


def exit_status_from_code(error_code: str) -> int:
    """Exit status of a failed response's ``error_code``."""
    if error_code in BAD_REQUEST_CODES:
        return EXIT_BAD_REQUEST
    if error_code == "NO_PATH":
        return EXIT_NO_PATH
    return EXIT_OTHER


def main(argv: list[str] | None = None) -> int:
    """Console script ``probe-plan-client``; returns the exit status."""
    full = list(sys.argv) if argv is None else ["probe-plan-client", *argv]
    try:
        args = build_parser().parse_args(remove_ros_args(full)[1:])
    except SystemExit as exc:  # argparse has printed the help or the problem
        return EXIT_OK if not exc.code else EXIT_BAD_REQUEST

    # A private context: the client may run next to other nodes in one process (tests).
    context = Context()
    apply_dds_defaults()  # discovery stays on this host unless configured
    rclpy.init(args=full, context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = None
    try:
        node = Node(f"probe_plan_client_{uuid.uuid4().hex[:8]}", context=context)
        client = node.create_client(Plan, args.service)
        if not client.wait_for_service(timeout_sec=args.timeout):
            print(
                f"probe-plan-client: no {args.service} service after {args.timeout:g} s; is "
                "probe-planner running (same ROS_DOMAIN_ID, discovery range)?",
                file=sys.stderr,
            )
            return EXIT_OTHER
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        future = client.call_async(request_from_args(args))
        executor.spin_until_future_complete(future, timeout_sec=args.response_timeout)
        if not future.done():
            print(
                f"probe-plan-client: no answer from {args.service} after "
                f"{args.response_timeout:g} s",
                file=sys.stderr,
            )
            return EXIT_OTHER
        response = future.result()
        if not response.success:
            kind = f"/{response.failure_kind}" if response.failure_kind else ""
            print(
                f"probe-plan-client: {response.error_code}{kind}: {response.message} "
                f"({response.planning_time:.3f} s)",
                file=sys.stderr,
            )
            return exit_status_from_code(response.error_code)
        print(summary_from_response(response))
        if args.output:
            args.output.parent.mkdir(parents=True, exist_ok=True)
            doc = plan_document_from_msg(response.plan)
            args.output.write_text(json.dumps(doc, indent=1))
            print(f"plan written to {args.output}")
        if args.execute:
            print("plan sent to /execute")
        return EXIT_OK
    except KeyboardInterrupt:
        return EXIT_OTHER
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


if __name__ == "__main__":
    sys.exit(main())
