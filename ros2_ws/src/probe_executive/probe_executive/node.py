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

Parameters: ``tolerance_deg`` (1.0), ``max_replans`` (5), ``confirm`` (3), ``settle`` (5),
``plan_timeout`` (120 s of the node clock's wall time). ``ros2 action send_goal /reorient
probe_msgs/action/Reorient "{object_name: cam, goal_orientation: {...}, tolerance: 0.0175}"
--feedback`` works on a ROS install; here ``probe-cell --closed-loop`` and the tests send
goals with rclpy's ActionClient.
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import PoseWithCovarianceStamped
from probe_msgs.action import Reorient
from probe_msgs.msg import ExecutionStatus, ManipulationPlan
from probe_msgs.srv import Plan as PlanSrv
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Empty

from probe_common.ros.interfaces import (
    CANCEL_TOPIC,
    EXECUTE_TOPIC,
    EXECUTION_STATUS_TOPIC,
    FOLLOWER_QOS,
    OBJECT_POSE_MEASURED_TOPIC,
    PLAN_SERVICE,
    REORIENT_ACTION,
    TOPIC_QOS,
)
from probe_common.ros.node_runner import spin_node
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

#: Resend period of the handshake request to /plan [s].
HANDSHAKE_PERIOD = 2.0


class ExecutiveNode(Node):
    """The closed-loop executive (module docstring)."""

    def __init__(self, node_name: str = "probe_executive", **kwargs) -> None:
        super().__init__(node_name, **kwargs)

        def param(name, default, text):
            return self.declare_parameter(
                name, default, ParameterDescriptor(description=text)
            ).value

        try:
            self.settings = ExecutiveSettings(
                tolerance=math.radians(
                    float(param("tolerance_deg", 1.0, "default tolerance [deg]"))
                ),
                max_replans=int(param("max_replans", 5, "default bound on replans per goal")),
                confirm=int(param("confirm", 3, "measurements beyond tolerance for a deviation")),
                settle=int(param("settle", 5, "measurements averaged after a stop")),
            )
        except ValueError as exc:
            raise ExecutiveConfigError(str(exc)) from exc
        self.plan_timeout = float(param("plan_timeout", 120.0, "give up on a /plan call [s]"))
        self._plan_client = self.create_client(PlanSrv, PLAN_SERVICE)
        self._execute_pub = self.create_publisher(ManipulationPlan, EXECUTE_TOPIC, TOPIC_QOS)
        self._cancel_pub = self.create_publisher(Empty, CANCEL_TOPIC, TOPIC_QOS)
        self.create_subscription(
            ExecutionStatus, EXECUTION_STATUS_TOPIC, self._on_status, FOLLOWER_QOS
        )
        self.create_subscription(
            PoseWithCovarianceStamped, OBJECT_POSE_MEASURED_TOPIC, self._on_measured, FOLLOWER_QOS
        )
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
        self._pending_since = 0.0
        self._handshake_sent = 0.0
        self._request_id = 0
        self._last_feedback = None
        self._retry = self.create_timer(0.2, self._on_retry)
        self.get_logger().info(
            f"ready: /reorient, tolerance {math.degrees(self.settings.tolerance):g}°, "
            f"at most {self.settings.max_replans} replans"
        )

    # -- action --------------------------------------------------------------------------

    def _on_goal(self, _request) -> GoalResponse:
        if self._exe is not None:
            self.get_logger().warning("goal rejected: a reorientation is running")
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
            return Reorient.Result(success=False, final_error=-1.0, reason=f"bad goal: {exc}")
        self._goal_handle = goal_handle
        self._done = Future()
        self._exe = Executive(goal, self.settings, held=self._held, measured=self._measured)
        self.get_logger().info(f"goal: {goal.object_name} to {list(goal.goal_orientation)}")
        self._run(self._exe.start())
        result = await self._done
        exe, self._exe, self._goal_handle = self._exe, None, None
        self._held = exe.held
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
        return result_msg_from_result(result)

    # -- commands ------------------------------------------------------------------------

    def _run(self, commands) -> None:
        for cmd in commands:
            if isinstance(cmd, RequestPlan):
                self._pending, self._pending_since = cmd, time.monotonic()
                self._request_id += 1
                self._try_plan()
            elif isinstance(cmd, Execute):
                self.get_logger().info(f"executing plan {cmd.plan_id!r}")
                self._execute_pub.publish(self._plan_msgs.pop(cmd.plan_id))
            elif isinstance(cmd, Cancel):
                self._cancel_pub.publish(Empty())
            elif isinstance(cmd, Finish) and self._done is not None:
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

    def _on_retry(self) -> None:
        if self._pending is None or self._exe is None:
            return
        waited = time.monotonic() - self._pending_since
        if waited > self.plan_timeout:
            self._pending = None
            self._run(self._exe.on_plan(None, f"/plan did not answer in {self.plan_timeout:g} s"))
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
            self._run(self._exe.on_status(status_from_msg(msg)))

    def _on_measured(self, msg: PoseWithCovarianceStamped) -> None:
        stamp, position, orientation = measurement_from_msg(msg)
        self._measured = (position, orientation)
        if self._exe is not None:
            self._run(self._exe.on_measurement(stamp, position, orientation))

    def _publish_feedback(self) -> None:
        if self._exe is None or self._goal_handle is None:
            return
        fb = self._exe.feedback
        key = (fb.step_index, fb.replans, fb.message, round(fb.progress, 2))
        if key != self._last_feedback:
            self._last_feedback = key
            self._goal_handle.publish_feedback(feedback_msg_from_feedback(fb))

    def destroy_node(self) -> None:
        self._server.destroy()
        super().destroy_node()


def main(args=None) -> int:
    """Console script ``probe-executive`` (``--ros-args -p tolerance_deg:=0.5``)."""
    return spin_node("probe-executive", ExecutiveNode, args, config_errors=ExecutiveConfigError)


if __name__ == "__main__":
    sys.exit(main())
