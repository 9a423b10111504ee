"""The ``probe-executive`` node: the ``/reorient`` action (probe_msgs/action/Reorient).

Thin: messages → :class:`~probe_executive.core.Executive` inputs, its commands → calls and
messages (:mod:`probe_executive.conversions`). One goal at a time (another is rejected
while one runs). Event-driven, no blocking callback: the action's execute callback is a
coroutine that waits for the core's :class:`~probe_executive.core.Finish`, while the
subscriptions and the ``/plan`` answers drive the core on the same executor.

- calls ``plan`` (probe_msgs/srv/Plan, ``execute=false``; a handshake request first, as
  every client of ours does, docs/testing.md) and publishes the plan on ``execute``;
- subscribes ``execution_status`` and ``object_pose_measured``
  (geometry_msgs/msg/PoseWithCovarianceStamped, from ``probe-vision-sim``);
- publishes ``cancel`` (std_msgs/msg/Empty) to stop a plan, on a deviation or when the
  action is cancelled.

- publishes ``executive_events`` (std_msgs/msg/String, one JSON object per event: a goal
  accepted or rejected, a replan, a goal's end with its outcome and reason), so that a
  recording holds why a goal ended; transient local (``EVENTS_QOS``), so that a recorder
  matched late still records a goal's first events.

Parameters (:data:`PARAMETERS`, all applied live: the timeouts and ``open_loop`` at once,
the others from the next goal on; docs/executive.md): ``tolerance_rad``, ``max_replans``,
``confirm``, ``settle``, ``plan_timeout_s``, ``measurement_timeout_s``,
``status_timeout_s``, ``resend_period_s``, ``open_loop``. Timeouts run on a monotonic clock
(wall time, so that they fire even when a stopped driver stops the sim clock).
``ros2 action send_goal /reorient probe_msgs/action/Reorient "{object_name: cam,
goal_orientation: {...}, tolerance: 0.0175}" --feedback`` works on a ROS install; here
``probe-cell --closed-loop`` and the tests send goals with rclpy's ActionClient.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Mapping
from dataclasses import replace

from geometry_msgs.msg import PoseWithCovarianceStamped
from probe_msgs.action import Reorient
from probe_msgs.msg import ExecutionStatus, ManipulationPlan
from probe_msgs.srv import Plan as PlanSrv
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Empty, String

from probe_common.ros.diagnostics import DiagnosticsPublisher
from probe_common.ros.interfaces import (
    CANCEL_TOPIC,
    EVENTS_QOS,
    EXECUTE_TOPIC,
    EXECUTION_STATUS_TOPIC,
    EXECUTIVE_EVENTS_TOPIC,
    FOLLOWER_QOS,
    OBJECT_POSE_MEASURED_TOPIC,
    PLAN_SERVICE,
    REORIENT_ACTION,
    TOPIC_QOS,
)
from probe_common.ros.node_runner import spin_node
from probe_common.ros.parameters import ParameterSpec, declare_parameters
from probe_driver.conversions import driver_plan_from_msg
from probe_driver.errors import PlanRejectedError
from probe_executive.conversions import (
    feedback_msg_from_feedback,
    goal_from_msg,
    measurement_from_msg,
    plan_request_from_command,
    result_msg_from_result,
    status_from_msg,
)
from probe_executive.core import (
    Cancel,
    Execute,
    Executive,
    ExecutiveSettings,
    Finish,
    Held,
    Outcome,
    RequestPlan,
)
from probe_executive.errors import ExecutiveConfigError
from probe_executive.health import executive_health

#: Resend period of the handshake request to /plan [s].
HANDSHAKE_PERIOD = 2.0
#: Period of the timer that resends the handshake and checks the timeouts [s].
TIMER_PERIOD = 0.2

_DEFAULTS = ExecutiveSettings()

#: The node's parameters (all live) and the :class:`ExecutiveSettings` field of each.
PARAMETERS: dict[str, tuple[ParameterSpec, str]] = {
    spec.name: (spec, field)
    for spec, field in (
        (
            ParameterSpec(
                "tolerance_rad",
                _DEFAULTS.tolerance,
                "default goal tolerance and replan threshold [rad] (a goal's tolerance "
                "overrides it)",
                live=True,
            ),
            "tolerance",
        ),
        (
            ParameterSpec(
                "max_replans", _DEFAULTS.max_replans, "default bound on replans per goal", live=True
            ),
            "max_replans",
        ),
        (
            ParameterSpec(
                "confirm",
                _DEFAULTS.confirm,
                "measurements in a row beyond tolerance that make a deviation",
                live=True,
            ),
            "confirm",
        ),
        (
            ParameterSpec(
                "settle", _DEFAULTS.settle, "measurements averaged after a stop", live=True
            ),
            "settle",
        ),
        (
            ParameterSpec(
                "plan_timeout_s", _DEFAULTS.plan_timeout, "give up on a /plan call [s]", live=True
            ),
            "plan_timeout",
        ),
        (
            ParameterSpec(
                "measurement_timeout_s",
                _DEFAULTS.measurement_timeout,
                "no measured pose for this long while a plan runs: the camera is missing [s]",
                live=True,
            ),
            "measurement_timeout",
        ),
        (
            ParameterSpec(
                "status_timeout_s",
                _DEFAULTS.status_timeout,
                "no status of the running plan for this long: the driver is missing [s]",
                live=True,
            ),
            "status_timeout",
        ),
        (
            ParameterSpec(
                "resend_period_s",
                _DEFAULTS.resend_period,
                "a plan no status names yet is sent again this often (drivers drop repeats) [s]",
                live=True,
            ),
            "resend_period",
        ),
        (
            ParameterSpec(
                "open_loop",
                _DEFAULTS.open_loop,
                "without measurements, run the plan open loop and succeed unverified "
                "(false: stop it and fail)",
                live=True,
            ),
            "open_loop",
        ),
    )
}


class ExecutiveNode(Node):
    """The closed-loop executive (module docstring)."""

    def __init__(self, node_name: str = "probe_executive", **kwargs) -> None:
        super().__init__(node_name, **kwargs)

        values = declare_parameters(
            self, [spec for spec, _ in PARAMETERS.values()], apply=self._apply_parameters
        )
        self._event_pub = self.create_publisher(String, EXECUTIVE_EVENTS_TOPIC, EVENTS_QOS)
        self._status_sub = self.create_subscription(
            ExecutionStatus, EXECUTION_STATUS_TOPIC, self._on_status, FOLLOWER_QOS
        )
        self._measured_sub = self.create_subscription(
            PoseWithCovarianceStamped, OBJECT_POSE_MEASURED_TOPIC, self._on_measured, FOLLOWER_QOS
        )
        try:
            self.settings = self._settings_with(ExecutiveSettings(), values)
        except ValueError as exc:
            raise ExecutiveConfigError(str(exc)) from exc
        self._plan_client = self.create_client(PlanSrv, PLAN_SERVICE)
        self._execute_pub = self.create_publisher(ManipulationPlan, EXECUTE_TOPIC, TOPIC_QOS)
        self._cancel_pub = self.create_publisher(Empty, CANCEL_TOPIC, TOPIC_QOS)
        self._server = ActionServer(
            self,
            Reorient,
            REORIENT_ACTION,
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=self._on_cancel,
        )
        self._exe: Executive | None = None
        self._goal_handle = None
        self._done: Future | None = None
        self._held: Held | None = None
        self._measured: tuple | None = None
        self._plan_msgs: dict[str, ManipulationPlan] = {}
        self._last_plan_id = ""
        self._handshaken = False
        self._pending: RequestPlan | None = None
        self._handshake_sent = 0.0
        self._request_id = 0
        self._last_feedback = None
        # A steady clock: on sim time a dead driver stops /clock, and the timeouts must fire.
        self._timer = self.create_timer(
            TIMER_PERIOD, self._on_timer, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        # Health: the wall time of the newest measurement, goals run, the last outcome.
        self._measured_wall = -math.inf
        self._goals = 0
        self._last_replans = 0
        self._last_outcome = ""
        self._diagnostics = DiagnosticsPublisher(self, self._health)
        self.get_logger().info(
            f"ready: /reorient, tolerance {self.settings.tolerance:g} rad "
            f"({math.degrees(self.settings.tolerance):g}°), at most "
            f"{self.settings.max_replans} replans, "
            + ("open loop" if self.settings.open_loop else "stopping")
            + f" after {self.settings.measurement_timeout:g} s without measurements"
        )

    # -- parameters ----------------------------------------------------------------------

    def _settings_with(self, base: ExecutiveSettings, values: Mapping) -> ExecutiveSettings:
        """``base`` with parameter values (raises ValueError naming a bad one)."""
        fields = {PARAMETERS[name][1]: value for name, value in values.items()}
        return replace(
            base,
            **fields,
            measurement_topic=self._measured_sub.topic_name,
            status_topic=self._status_sub.topic_name,
        )

    def _apply_parameters(self, changes: Mapping) -> None:
        """Live parameters: the next goal takes them; the running one its timeouts."""
        self.settings = self._settings_with(self.settings, changes)
        if self._exe is not None:
            self._exe.settings = self.settings
        self.get_logger().info(f"parameters applied: {dict(changes)}")

    def _event(self, event: str, **fields) -> None:
        """One JSON object on ``executive_events`` (recorded with the run)."""
        self._event_pub.publish(String(data=json.dumps({"event": event, **fields})))

    # -- action --------------------------------------------------------------------------

    def _on_goal(self, _request) -> GoalResponse:
        if self._exe is not None:
            # One goal at a time (docs/executive.md): a second client is told at once.
            reason = f"a reorientation of {self._exe.goal.object_name!r} is running"
            self.get_logger().warning(f"goal rejected: {reason}")
            self._event("rejected", reason=reason)
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, _handle) -> CancelResponse:
        if self._exe is not None:
            self._run(self._exe.cancel())
        return CancelResponse.ACCEPT

    async def _execute(self, goal_handle):
        try:
            goal = goal_from_msg(goal_handle.request)
        except ValueError as exc:
            goal_handle.abort()
            self._event("result", outcome="failed", reason=f"bad goal: {exc}")
            return Reorient.Result(success=False, final_error=-1.0, reason=f"bad goal: {exc}")
        self._goal_handle = goal_handle
        self._done = Future()
        self._exe = Executive(goal, self.settings, held=self._held, measured=self._measured)
        self.get_logger().info(f"goal: {goal.object_name} to {list(goal.goal_orientation)}")
        self._event(
            "goal", object_name=goal.object_name, goal_orientation=list(goal.goal_orientation)
        )
        self._exe.on_time(time.monotonic())
        self._run(self._exe.start())
        result = await self._done
        exe, self._exe, self._goal_handle = self._exe, None, None
        self._pending = None
        # Kept across goals, also failed ones and other objects' (Executive.held_after).
        self._held = exe.held_after
        self._measured = exe.pose_after
        self._goals += 1
        self._last_replans = result.replans
        self._last_outcome = result.outcome.value + (f": {result.reason}" if result.reason else "")
        if result.outcome == Outcome.SUCCEEDED:
            goal_handle.succeed()
        elif result.outcome == Outcome.CANCELLED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        self.get_logger().info(
            f"goal {result.outcome.value}: error {math.degrees(result.final_error):.2f}°, "
            f"{result.replans} replans{': ' + result.reason if result.reason else ''}"
        )
        self._event(
            "result",
            outcome=result.outcome.value,
            reason=result.reason,
            final_error_rad=None if math.isnan(result.final_error) else result.final_error,
            replans=result.replans,
        )
        return result_msg_from_result(result)

    # -- commands ------------------------------------------------------------------------

    def _run(self, commands) -> None:
        for cmd in commands:
            if isinstance(cmd, RequestPlan):
                self._pending = cmd
                self._request_id += 1
                if cmd.replan:
                    self._event("replan", index=cmd.replan, reason=self._exe.replans[-1].reason)
                self._try_plan()
            elif isinstance(cmd, Execute):
                if cmd.repeat:
                    self.get_logger().info(
                        f"plan {cmd.plan_id!r}: no status names it yet, sent again "
                        f"({cmd.repeat}; {self._execute_pub.get_subscription_count()} "
                        f"subscriber(s) on {self._execute_pub.topic_name})"
                    )
                else:
                    self.get_logger().info(f"executing plan {cmd.plan_id!r}")
                # Kept (one plan: the last /plan answer) for repeats.
                self._execute_pub.publish(self._plan_msgs[cmd.plan_id])
            elif isinstance(cmd, Cancel):
                self._cancel_pub.publish(Empty())
            elif isinstance(cmd, Finish) and self._done is not None:
                self._pending = None
                if not self._done.done():
                    self._done.set_result(cmd.result)
        self._publish_feedback()

    def _try_plan(self) -> None:
        """Send the pending request once /plan is there and answered a handshake."""
        cmd = self._pending
        if cmd is None or not self._plan_client.service_is_ready():
            return
        if not self._handshaken:
            req = PlanSrv.Request()
            req.object_name = ""  # refused at once (INVALID_REQUEST): proves both directions
            self._plan_client.call_async(req).add_done_callback(self._on_handshake)
            self._handshake_sent = time.monotonic()
            return
        request_id = self._request_id
        self._pending = None
        if cmd.replan:
            self.get_logger().info(
                f"replan {cmd.replan}: from the measured orientation {list(cmd.start_orientation)}"
            )
        future = self._plan_client.call_async(plan_request_from_command(cmd))
        future.add_done_callback(lambda f: self._on_plan(f, request_id))

    def _on_handshake(self, _future) -> None:
        if not self._handshaken:
            self._handshaken = True
            self._try_plan()

    def _on_timer(self) -> None:
        if self._exe is None:
            return
        self._run(self._exe.on_time(time.monotonic()))
        if self._pending is None or self._exe is None:
            return
        if not self._handshaken and time.monotonic() - self._handshake_sent < HANDSHAKE_PERIOD:
            return
        self._try_plan()

    def _on_plan(self, future, request_id: int) -> None:
        if self._exe is None or request_id != self._request_id:
            return
        res = future.result()
        if not res.success:
            kind = f"/{res.failure_kind}" if res.failure_kind else ""
            self._run(self._exe.on_plan(None, f"{res.error_code}{kind}: {res.message}"))
            return
        try:
            plan = driver_plan_from_msg(res.plan)
        except PlanRejectedError as exc:
            self._run(self._exe.on_plan(None, f"unreadable plan: {exc}"))
            return
        self._plan_msgs = {res.plan.plan_id: res.plan}
        self._run(self._exe.on_plan(plan))

    # -- inputs --------------------------------------------------------------------------

    def _on_status(self, msg: ExecutionStatus) -> None:
        if self._exe is not None:
            self._run(self._exe.on_time(time.monotonic()))
            self._run(self._exe.on_status(status_from_msg(msg)))

    def _on_measured(self, msg: PoseWithCovarianceStamped) -> None:
        stamp, position, orientation = measurement_from_msg(msg)
        self._measured = (position, orientation)
        self._measured_wall = time.monotonic()
        if self._exe is not None:
            self._run(self._exe.on_time(time.monotonic()))
            self._run(self._exe.on_measurement(stamp, position, orientation))

    def _publish_feedback(self) -> None:
        if self._exe is None or self._goal_handle is None:
            return
        fb = self._exe.feedback
        key = (fb.step_index, fb.replans, fb.message, round(fb.progress, 2))
        if key != self._last_feedback:
            self._last_feedback = key
            self._goal_handle.publish_feedback(feedback_msg_from_feedback(fb))

    def _health(self):
        """The ``/diagnostics`` status of the closed loop."""
        exe = self._exe
        return [
            executive_health(
                f"{self.get_name()}: executive",
                "closed-loop executive",
                phase="idle" if exe is None else exe.phase.value,
                replans=self._last_replans if exe is None else exe.feedback.replans,
                goals=self._goals,
                measurement_age=time.monotonic() - self._measured_wall,
                last_outcome=self._last_outcome,
            )
        ]

    def destroy_node(self) -> None:
        self._server.destroy()
        super().destroy_node()


def main(args=None) -> int:
    """Console script ``probe-executive`` (``--ros-args -p tolerance_rad:=0.01``)."""
    return spin_node("probe-executive", ExecutiveNode, args, config_errors=ExecutiveConfigError)


if __name__ == "__main__":
    sys.exit(main())
