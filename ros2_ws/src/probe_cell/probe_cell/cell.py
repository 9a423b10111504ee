"""``probe-cell``: the whole cell in one process — plan, execute, record, review.

Runs the planner node, the simulated driver, the scene publisher (``/scene`` markers, see
:mod:`probe_cell.scene_node`) and the MCAP recorder in one process (one
private rclpy context; each node spins its own single-threaded executor in its own thread,
so that a graph build in the planner does not starve the driver's control ticks). It asks
``/plan`` for a reorientation of a bundled object with ``execute=true``, waits for the
driver to finish, closes the recording and renders the review. Everything goes over real
ROS topics and services, so the recording is the same as with separate processes.

Time: at ``--time-scale`` ≠ 1 the driver publishes ``/clock`` (sim time) and every other
node runs with ``use_sim_time:=true``, so the recording is on the motion's own time: its
span of motion (first ``EXECUTING`` status to the terminal one) equals the driver's
"... s of motion" (docs/driver.md, "Time"); ``probe_cell.run`` says ``clock: sim``.

Closed loop (docs/executive.md): ``--profile realistic`` runs the driver with that
disturbance profile and adds the simulated camera (``probe-vision-sim``); with
``--closed-loop`` the executive (``probe-executive``) joins and the reorientation is sent
as a ``/reorient`` action goal, so deviations are caught, the plan stopped and replanned
from the measured pose. Without ``--closed-loop`` the same profile runs open loop (the
baseline). Either way the last two lines are ``outcome: succeeded`` (or ``outcome:
failed: REASON``) and ``final orientation error: X.XX°`` (the driver's ground truth,
``/object_pose``, against the goal); ``--seed N`` makes a run reproducible.

Example::

    probe-cell --output out/demo            # cam, 120° about a tilted axis
    probe-cell --object cam --goal 0,0.7071068,0,0.7071068 --time-scale 20
    probe-cell --profile realistic --closed-loop --seed 3 --output out/closed
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import Point, PoseStamped, Quaternion
from probe_msgs.msg import ExecutionStatus
from probe_msgs.srv import Plan as PlanSrv
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from scipy.spatial.transform import Rotation
from std_msgs.msg import Empty

from probe_cell.recorder import CELL_TOPICS, LIVE_TOPICS, McapRecorder
from probe_cell.review.render import render_review
from probe_common.execution import ExecutionState
from probe_common.ros.dds import apply_dds_defaults
from probe_common.ros.interfaces import (
    CANCEL_TOPIC,
    EXECUTION_STATUS_TOPIC,
    FOLLOWER_QOS,
    OBJECT_POSE_TOPIC,
    PLAN_SERVICE,
    REORIENT_ACTION,
    SCENE_TOPIC,
    TIP_POSES_TOPIC,
    TOPIC_QOS,
    absolute,
)
from probe_common.ros.node_runner import freeze_heap
from probe_common.stamps import ns_from_stamp
from probe_planner.cli.args import ArgumentParser, quaternion_arg

#: Default reorientation of the demo: 120° about a tilted axis (needs finger gaits).
DEFAULT_GOAL = tuple(
    float(v) for v in Rotation.from_rotvec(math.radians(120) * np.array([0.0, 0.6, 0.8])).as_quat()
)

#: The driver's terminal states, by value, and their names.
_TERMINAL = {
    int(state): state.label
    for state in (
        ExecutionState.SUCCEEDED,
        ExecutionState.CANCELLED,
        ExecutionState.REJECTED,
        ExecutionState.FAILED,
    )
}


#: Default ``--time-scale``: sim time 10× the wall clock, 5× with ``--closed-loop`` (the
#: executive, in this process beside a camera publishing 30 Hz of sim time, reads the
#: statuses late when a rotation lasts only tens of wall milliseconds; docs/executive.md).
DEFAULT_TIME_SCALE = 10.0
CLOSED_LOOP_TIME_SCALE = 5.0


def time_scale_of(args: argparse.Namespace) -> float:
    """The run's time scale: ``--time-scale`` if given, else the default for its mode."""
    if args.time_scale is not None:
        return float(args.time_scale)
    return CLOSED_LOOP_TIME_SCALE if args.closed_loop else DEFAULT_TIME_SCALE


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog="probe-cell",
        description="Plan, execute (simulated driver), record (MCAP) and review one run.",
    )
    p.add_argument("--object", default="cam", help="bundled object name")
    p.add_argument(
        "--start",
        type=quaternion_arg,
        default=(0.0, 0.0, 0.0, 1.0),
        help="start orientation x,y,z,w (a leading minus is fine)",
    )
    p.add_argument(
        "--goal", type=quaternion_arg, default=DEFAULT_GOAL, help="goal orientation x,y,z,w"
    )
    p.add_argument("--sampling", choices=("octa", "ico"), default="octa")
    p.add_argument(
        "--generations", type=int, default=0, help="generations N (default: the planner node's)"
    )
    p.add_argument("--adhesion", choices=("none", "worst_case"), default="worst_case")
    p.add_argument(
        "--time-scale",
        type=float,
        default=None,
        help="simulation speed factor of the driver (1 = real time; default 10, or 5 with "
        "--closed-loop: the executive shares this process and must read statuses in time, "
        "docs/executive.md)",
    )
    p.add_argument(
        "--output",
        type=Path,
        default=None,
        help="directory for run.mcap and review/ (default out/cell-<time>)",
    )
    p.add_argument("--timeout", type=float, default=600.0, help="give up after this many s")
    p.add_argument(
        "--profile",
        default=None,
        help="driver disturbance profile: ideal, realistic, harsh or a .yaml file; adds the "
        "simulated camera (default: ideal, no camera)",
    )
    p.add_argument(
        "--closed-loop",
        action="store_true",
        help="run the executive: send a /reorient goal, replan on deviations",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the disturbances and the camera")
    p.add_argument(
        "--inject-slip",
        action="append",
        default=[],
        metavar="STEP:PROGRESS:ANGLE_DEG",
        help="inject a slip (e.g. 2:0.5:6: at half of step 2, 6° about a contact normal); "
        "needs --profile; repeatable",
    )
    p.add_argument(
        "--tolerance-deg",
        type=float,
        default=1.0,
        help="closed loop: goal tolerance and replan threshold [deg]",
    )
    return p


def _log(line: str) -> None:
    print(f"[probe-cell] {line}", flush=True)


class _Stop(threading.Event):
    """Set by SIGINT/SIGTERM; ``reason`` and ``code`` say which."""

    reason = ""
    code = 0

    def trigger(self, signum: int, _frame: object = None) -> None:
        name = signal.Signals(signum).name
        self.reason, self.code = f"{name} received", 128 + signum
        self.set()


def _wait(event: threading.Event, stop: threading.Event, timeout: float) -> bool:
    """Wait for ``event`` or ``stop`` (whichever first) up to ``timeout`` [s]; True if
    ``event`` is set."""
    deadline = time.monotonic() + timeout
    while not event.is_set() and not stop.is_set():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            break
        event.wait(min(remaining, 0.05))
    return event.is_set()


def _plan_and_execute(args, client_node, status: dict, done: threading.Event, stop: _Stop) -> int:
    """Call /plan with ``execute=true`` and wait for the driver; the exit status."""
    cli = client_node.create_client(PlanSrv, PLAN_SERVICE)
    t0 = time.monotonic()
    while not cli.service_is_ready():
        if stop.is_set():
            return stop.code
        if time.monotonic() - t0 > 30.0:
            _log("the /plan service did not come up")
            return 1
        time.sleep(0.05)
    req = PlanSrv.Request()
    req.object_name = args.object
    req.start_orientation = Quaternion(
        x=args.start[0], y=args.start[1], z=args.start[2], w=args.start[3]
    )
    req.goal_orientation = Quaternion(
        x=args.goal[0], y=args.goal[1], z=args.goal[2], w=args.goal[3]
    )
    req.start_position = Point()
    req.goal_position = Point()
    req.sampling = args.sampling
    req.generations = args.generations
    req.adhesion = args.adhesion
    req.execute = True
    _log(
        f"planning {args.object}: start {args.start} -> goal "
        f"[{', '.join(f'{v:.4f}' for v in args.goal)}] (the first run builds the "
        "graph; later runs load it from the cache)"
    )
    status["state"] = "running"
    future = cli.call_async(req)
    planned = threading.Event()
    future.add_done_callback(lambda _: planned.set())
    if not _wait(planned, stop, args.timeout):
        if stop.is_set():
            return stop.code
        _log("planning timed out")
        return 1
    res = future.result()
    if not res.success:
        kind = f"/{res.failure_kind}" if res.failure_kind else ""
        _log(f"planning failed [{res.error_code}{kind}]: {res.message}")
        return 3
    plan = res.plan
    _log(
        f"plan: {len(plan.steps)} steps, cost {plan.cost_total:.3f} rad "
        f"(rotation {plan.cost_rotation:.3f} + gait {plan.cost_gait:.3f}), "
        f"planned in {res.planning_time:.2f} s on a graph of {res.graph.nodes} nodes"
    )
    if not _wait(done, stop, max(1.0, args.timeout - (time.monotonic() - t0))):
        if stop.is_set():
            return stop.code
        _log("execution did not finish in time")
        return 1
    detail = f": {status['message']}" if status.get("message") else ""
    _log(f"execution {status['state']}{detail}")
    return 0 if status["state"] == "succeeded" else 1


def _reorient(args, client_node, status: dict, stop: _Stop) -> int:
    """Send a /reorient goal and wait for its result; the exit status."""
    from probe_msgs.action import Reorient
    from rclpy.action import ActionClient

    from probe_common.ros.geometry_conversions import quaternion_msg_from_quat

    client = ActionClient(client_node, Reorient, REORIENT_ACTION)
    status["action_client"] = client
    t0 = time.monotonic()
    while not client.server_is_ready():
        if stop.is_set():
            return stop.code
        if time.monotonic() - t0 > 30.0:
            _log("the /reorient action server did not come up")
            return 1
        time.sleep(0.05)
    goal = Reorient.Goal(
        object_name=args.object,
        start_orientation=quaternion_msg_from_quat(args.start),
        goal_orientation=quaternion_msg_from_quat(args.goal),
        tolerance=math.radians(args.tolerance_deg),
    )
    seen = {"key": None}

    def on_feedback(msg) -> None:
        fb = msg.feedback
        key = (fb.message, fb.replans)
        if key != seen["key"]:
            seen["key"] = key
            _log(
                f"executive: {fb.message} (replans {fb.replans}, deviation "
                f"{math.degrees(fb.current_error):.2f}°)"
            )

    _log(
        f"reorienting {args.object} closed loop: goal "
        f"[{', '.join(f'{v:.4f}' for v in args.goal)}], tolerance {args.tolerance_deg:g}°"
    )
    sent = client.send_goal_async(goal, feedback_callback=on_feedback)
    accepted = threading.Event()
    sent.add_done_callback(lambda _: accepted.set())
    if not _wait(accepted, stop, 30.0):
        return stop.code if stop.is_set() else 1
    handle = sent.result()
    if not handle.accepted:
        status["outcome"] = ("failed", "the executive rejected the goal")
        return 1
    status["goal_handle"] = handle
    finished = threading.Event()
    result_future = handle.get_result_async()
    result_future.add_done_callback(lambda _: finished.set())
    if not _wait(finished, stop, args.timeout):
        if stop.is_set():
            return stop.code
        status["outcome"] = ("failed", f"no result in {args.timeout:g} s")
        return 1
    res = result_future.result().result
    status["outcome"] = ("succeeded", "") if res.success else ("failed", res.reason)
    status["measured_error"] = res.final_error
    # final_error < 0: nothing was measured (the action's convention for "none").
    measured = (
        f"measured error {math.degrees(res.final_error):.2f}°"
        if res.final_error >= 0
        else "no measured error"
    )
    _log(
        f"executive: {'succeeded' if res.success else 'failed'} after {res.replans} replans, "
        f"{measured}" + (f" ({res.reason})" if res.reason else "")
    )
    return 0 if res.success else 1


def _bring_up(client_node, driver, stop: threading.Event, timeout: float = 30.0) -> int:
    """Configure and activate the driver through its lifecycle services (``ChangeState``,
    what ``ros2 lifecycle set`` calls); 0, or the exit status after a failure."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    client = client_node.create_client(ChangeState, f"{driver.get_name()}/change_state")
    try:
        for label, transition in (
            ("configure", Transition.TRANSITION_CONFIGURE),
            ("activate", Transition.TRANSITION_ACTIVATE),
        ):
            t0 = time.monotonic()
            while not client.service_is_ready():
                if stop.is_set():
                    return stop.code
                if time.monotonic() - t0 > timeout:
                    _log("the driver's lifecycle service did not come up")
                    return 1
                time.sleep(0.02)
            future = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
            answered = threading.Event()
            future.add_done_callback(lambda _, done=answered: done.set())
            if not _wait(answered, stop, timeout):
                return stop.code if stop.is_set() else 1
            if not future.result().success:
                reason = driver.configure_error or "the transition failed"
                _log(f"driver {label} failed: {reason}")
                return 2
        _log("driver configured and active (lifecycle)")
        return 0
    finally:
        client_node.destroy_client(client)


def _spin_until(executor: SingleThreadedExecutor, stop: threading.Event) -> None:
    """Spin ``executor`` until ``stop`` is set (or the context shuts down)."""
    try:
        while not stop.is_set() and executor.context.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass


def _wait_for_clock(nodes, stop: threading.Event, timeout: float = 10.0) -> None:
    """Wait until every node's ROS time runs (its first ``/clock`` arrived), so that no
    plan is stamped, and nothing logged, at time 0. Logs, rather than fails, on timeout."""
    deadline = time.monotonic() + timeout
    while any(n.get_clock().now().nanoseconds == 0 for n in nodes):
        if stop.is_set():
            return
        if time.monotonic() > deadline:
            _log(f"no /clock from the driver in {timeout:g} s; stamps may start at 0")
            return
        time.sleep(0.01)


def _wait_recorded(recorder: McapRecorder, scene, status: dict, timeout: float = 5.0) -> None:
    """Wait until the recording holds the run's end: the driver's terminal status and a
    scene drawn from that tick or a later one (so the review and Foxglove show how it
    ended). Nothing to wait for if no plan ran. Logs, rather than fails, on timeout.
    """
    end_ns = status.get("stamp_ns")
    if end_ns is None:
        return

    def recorded() -> bool:
        got_status = recorder.latest_publish_ns(absolute(EXECUTION_STATUS_TOPIC)) or 0
        last_scene = scene.last_scene_ns
        scene_done = last_scene is not None and last_scene[0] >= end_ns
        scene_ns = recorder.latest_publish_ns(absolute(SCENE_TOPIC)) or 0
        got_scene = scene_done and scene_ns >= last_scene[1]
        return got_status >= end_ns and got_scene

    deadline = time.monotonic() + timeout
    while not recorded():
        if time.monotonic() > deadline:
            _log(f"the recorder did not get the run's last status and scene in {timeout:g} s")
            return
        time.sleep(0.02)


def _print_outcome(args, status: dict, code: int) -> None:
    """The last two lines: the outcome, and the true final orientation error."""
    if "outcome" in status:
        outcome, reason = status["outcome"]
    elif status.get("state") == "succeeded":
        outcome, reason = "succeeded", ""
    else:
        outcome = "failed"
        reason = status.get("message") or f"exit status {code}"
    print(f"outcome: {outcome}" + (f": {reason}" if outcome != "succeeded" else ""), flush=True)
    truth = status.get("truth")
    if truth is None:
        print("final orientation error: n/a (no object pose)", flush=True)
        return
    error = (Rotation.from_quat(truth).inv() * Rotation.from_quat(args.goal)).magnitude()
    print(f"final orientation error: {math.degrees(error):.2f}°", flush=True)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.time_scale = time_scale_of(args)
    # Imported here so that `probe-cell --help` stays fast.
    from probe_cell.scene_node import SceneNode
    from probe_driver_sim.node import DriverSimNode
    from probe_planner.node import PlannerNode

    live = args.closed_loop or args.profile is not None
    profile = args.profile or "ideal"

    out = args.output or Path("out") / datetime.now(UTC).strftime("cell-%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    mcap_path = out / "run.mcap"

    context = rclpy.Context()
    apply_dds_defaults()  # discovery stays on this host unless configured
    # Our own handlers: SIGINT/SIGTERM cancel the plan and close the recording cleanly
    # (rclpy's would shut the context down under the recorder, and SIGTERM killed the
    # process with the MCAP file unfinished).
    rclpy.init(args=None, context=context, signal_handler_options=SignalHandlerOptions.NO)
    stop = _Stop()
    previous = (
        {sig: signal.signal(sig, stop.trigger) for sig in (signal.SIGINT, signal.SIGTERM)}
        if threading.current_thread() is threading.main_thread()  # (only it may set them)
        else {}
    )
    executors: list[SingleThreadedExecutor] = []
    spinners: list[threading.Thread] = []
    spin_stop = threading.Event()
    recorder_stop = threading.Event()  # the recorder's executor: stopped first (below)
    nodes = []
    status = {"state": None, "last": None}
    done = threading.Event()
    # Faster than real time, the driver is the clock and everybody else follows /clock.
    sim = [Parameter("use_sim_time", value=args.time_scale != 1.0)]
    try:
        planner = PlannerNode(context=context, parameter_overrides=sim)
        # Managed: probe-cell brings the driver up through its lifecycle services, as a
        # launch file's lifecycle manager would (configure, then activate).
        driver = DriverSimNode(
            context=context,
            autostart=False,
            parameter_overrides=[
                Parameter("time_scale", value=float(args.time_scale)),
                Parameter("profile", value=profile),
                Parameter("seed", value=int(args.seed)),
                Parameter("inject_slips", value=",".join(args.inject_slip)),
            ],
        )
        scene = SceneNode(context=context, parameter_overrides=sim)
        extra = []
        if live:
            from probe_driver_sim.vision_node import VisionSimNode

            extra.append(
                VisionSimNode(
                    context=context,
                    parameter_overrides=[
                        *sim,
                        Parameter("profile", value=profile),
                        Parameter("seed", value=int(args.seed) + 1),
                    ],
                )
            )
        if args.closed_loop:
            from probe_executive.node import ExecutiveNode

            extra.append(
                ExecutiveNode(
                    context=context,
                    parameter_overrides=[
                        *sim,
                        Parameter("tolerance_rad", value=math.radians(args.tolerance_deg)),
                    ],
                )
            )
        rec_node = rclpy.create_node("probe_recorder", context=context, parameter_overrides=sim)
        client_node = rclpy.create_node(
            "probe_cell_client", context=context, parameter_overrides=sim
        )
        nodes = [planner, driver, scene, rec_node, client_node, *extra]
        for n in nodes:
            ex = SingleThreadedExecutor(context=context)
            ex.add_node(n)
            executors.append(ex)

        def on_status(msg: ExecutionStatus) -> None:
            key = (msg.state, msg.step_index)
            if key != status["last"]:
                status["last"] = key
                if msg.state == ExecutionStatus.STATE_EXECUTING:
                    what = (
                        f"step {msg.step_index + 1}/{msg.step_count}"
                        if msg.step_index >= 0
                        else "approach to the start grasp"
                    )
                    _log(f"executing {what} ({100 * msg.progress:.0f} %)")
            if msg.state == ExecutionStatus.STATE_EXECUTING and "start_ns" not in status:
                status["start_ns"] = ns_from_stamp(msg.header.stamp)
            if msg.state in _TERMINAL and status["state"] == "running":
                status["state"] = _TERMINAL[msg.state]
                status["message"] = msg.message
                status["stamp_ns"] = ns_from_stamp(msg.header.stamp)
                done.set()
            elif msg.state in _TERMINAL and status["state"] == "closed-loop":
                status["stamp_ns"] = ns_from_stamp(msg.header.stamp)  # the latest plan's end

        def on_truth(msg: PoseStamped) -> None:
            q = msg.pose.orientation
            status["truth"] = (q.x, q.y, q.z, q.w)

        client_node.create_subscription(
            ExecutionStatus, EXECUTION_STATUS_TOPIC, on_status, FOLLOWER_QOS
        )
        client_node.create_subscription(PoseStamped, OBJECT_POSE_TOPIC, on_truth, TOPIC_QOS)
        cancel_pub = client_node.create_publisher(Empty, CANCEL_TOPIC, TOPIC_QOS)
        # The recorder's executor stops before the recorder closes: close() destroys the
        # recorder's subscriptions and its /diagnostics publisher, and an executor still
        # waiting on them in its thread fails ("cannot use Destroyable because destruction
        # was requested", seen in a fresh-clone run).
        spinners = [
            threading.Thread(
                target=_spin_until,
                args=(ex, recorder_stop if n is rec_node else spin_stop),
                daemon=True,
            )
            for n, ex in zip(nodes, executors, strict=True)
        ]
        recorder_spinner = spinners[nodes.index(rec_node)]
        with open(mcap_path, "wb") as fh:
            recorder = McapRecorder(
                rec_node,
                fh,
                topics={**CELL_TOPICS, **LIVE_TOPICS} if live else CELL_TOPICS,
                run_metadata={"object": args.object, "command": " ".join(sys.argv)},
            )
            for t in spinners:
                t.start()
            try:
                bring_up = _bring_up(client_node, driver, stop)
                if bring_up:
                    return bring_up
                freeze_heap()  # this process holds its nodes until it exits
                if recorder.sim_time:
                    _wait_for_clock([planner, rec_node], stop)
                if args.closed_loop:
                    status["state"] = "closed-loop"
                    code = _reorient(args, client_node, status, stop)
                else:
                    code = _plan_and_execute(args, client_node, status, done, stop)
            finally:
                if stop.is_set():
                    _log(f"{stop.reason}: cancelling the plan and closing the recording")
                    if status.get("goal_handle") is not None:
                        status["goal_handle"].cancel_goal_async()
                    cancel_pub.publish(Empty())
                    if status["state"] == "running":
                        done.wait(2.0)  # the driver's CANCELLED status
                _wait_recorded(recorder, scene, status)
                recorder_stop.set()
                if recorder_spinner.ident is not None:
                    recorder_spinner.join(timeout=2.0)
                # On every path, so that even a failed or interrupted run leaves a
                # complete MCAP file.
                counts = recorder.close()
        _log(
            f"recorded {sum(counts.values())} messages: "
            + ", ".join(f"{t} {c}" for t, c in sorted(counts.items()))
        )
        _log(f"recording: {mcap_path} ({'sim' if recorder.sim_time else 'system'} clock)")
        if "start_ns" in status and "stamp_ns" in status:
            _log(
                f"recorded motion: {(status['stamp_ns'] - status['start_ns']) / 1e9:.3f} s "
                "(first executing status to the last status)"
            )
        if counts.get(absolute(TIP_POSES_TOPIC), 0) == 0:
            _log("nothing to review (no tip poses recorded)")
        else:
            files = render_review(mcap_path, out / "review")
            for path in (files.index_html, files.timeline_png, files.animation_gif):
                _log(f"review:    {path}")
        if live:
            _print_outcome(args, status, code)
        return code
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        # The spinner threads must be gone before the executors, the nodes and the context
        # are: a thread still inside rclpy's C++ wait when the interpreter exits aborts the
        # process ("terminate called without an active exception", exit status 134), one
        # still running a callback when the context goes fails its publish (RCLError), and
        # one still spinning while its executor shuts down can meet the executor's guard
        # condition already destroyed (AttributeError in wait_for_ready_callbacks; seen
        # with the closed loop's seven executors). So: stop the spin loops (each leaves
        # after at most one 0.1 s wait), then shut the executors; the context's shutdown
        # then wakes any thread still waiting.
        spin_stop.set()
        recorder_stop.set()
        for t in spinners:
            if t.ident is not None:
                t.join(timeout=2.0)
        for ex in executors:
            ex.shutdown(timeout_sec=2.0)
        rclpy.try_shutdown(context=context)
        for t in spinners:
            if t.ident is not None:
                t.join(timeout=5.0)
        for n in nodes:
            n.destroy_node()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":
    sys.exit(main())
