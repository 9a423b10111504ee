"""The ``probe-driver-sim`` node: ``/execute`` and ``/cancel`` in, the cell's state out.

Thin: parameters → :class:`~probe_driver_sim.driver.SimulatedDriver`; messages are turned
into core records (and back) by :mod:`probe_driver_sim.conversions`. One control timer
drives the motion and the publishing; no callback blocks it. Accepting a plan
(deserialising, validating, the probe-probe interlock) runs on a worker thread
(:meth:`SimulatedDriver.check`); the next control tick starts the checked plan or
publishes its rejection, so the topics keep their rate while plans are sent, accepted or
rejected (tests/e2e/test_driver_stall.py; docs/driver.md, "No stall").

Clocks (docs/driver.md, "Time"): at ``time_scale`` 1 the stamps are the node clock. At any
other scale the driver is the cell's clock: it publishes ``/clock``
(rosgraph_msgs/msg/Clock, every control tick) with *sim time* (:class:`SimClock`: it
starts at the system time of the node's start and advances one control period times
``time_scale`` per tick), and stamps every message with it; nodes run with
``use_sim_time:=true`` then agree with it. With
``use_sim_time:=true`` on the driver itself, it follows an external ``/clock`` instead
(and publishes none); ``time_scale`` still scales trajectory time against that clock.

Topics (relative names, so ``/execute`` etc. in the root namespace):

- subscribes ``execute`` (probe_msgs/msg/ManipulationPlan), ``cancel`` (std_msgs/msg/Empty);
- publishes ``disturbances`` (std_msgs/msg/String, one JSON object per disturbance that
  fired) when a disturbance profile other than ``ideal`` is selected (``profile``,
  ``seed``, ``inject_slips`` parameters; docs/driver.md, "Disturbance profiles"); the
  ground truth stays on ``object_pose``;
- publishes at ``control_rate``: ``tip_poses`` (geometry_msgs/msg/PoseArray),
  ``joint_states`` (sensor_msgs/msg/JointState) and ``object_pose``
  (geometry_msgs/msg/PoseStamped, once an object has been placed); the samples of one
  tick share one header stamp. ``execution_status`` (probe_msgs/msg/ExecutionStatus) goes
  out every tick while a plan executes, at once on every change (a plan's acceptance,
  rejection, cancel, end; a new step or message), and at ``idle_status_rate`` otherwise.

Parameters are read-only (read at start-up) except ``idle_status_rate``, applied live
(:mod:`probe_common.ros.parameters`).

A plan beyond the size limits of :mod:`probe_driver_sim.conversions` (``MAX_PLAN_BYTES``
serialised, ``MAX_PLAN_STEPS``...) is rejected with a size reason; the byte limit is checked
on the raw message, before it is deserialised.

With the ``state_file`` parameter set, every tick whose tips or status changed is written
to that file (atomically: a temporary file, then ``os.replace``), and a restarted node
starts idle with the probes at the tips it finds there instead of at home, holding no
object and no plan, its status message saying so (see docs/robustness.md, "Faults").
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseArray, PoseStamped
from probe_msgs.msg import ExecutionStatus, ManipulationPlan
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, String
from trajectory_msgs.msg import JointTrajectory

from probe_common.health import TickMeter
from probe_common.ros.diagnostics import DiagnosticsPublisher
from probe_common.ros.interfaces import (
    CANCEL_TOPIC,
    CLOCK_TOPIC,
    DEFAULT_CONTROLLER,
    DISTURBANCES_TOPIC,
    EXECUTE_TOPIC,
    EXECUTION_STATUS_TOPIC,
    JOINT_STATES_TOPIC,
    JOINT_TRAJECTORY_TOPIC,
    OBJECT_POSE_TOPIC,
    TIP_POSES_TOPIC,
    TOPIC_QOS,
)
from probe_common.ros.node_runner import freeze_heap, spin_node, split_ros_args
from probe_common.ros.parameters import ParameterSpec, declare_parameters
from probe_common.rotations import probe_quaternion_from_axis
from probe_common.stamps import ns_from_stamp, sec_nanosec_from_ns
from probe_driver.acceptance import PlanAcceptor
from probe_driver.conversions import (
    MAX_PLAN_BYTES,
    joint_points_from_msg,
    joint_state_from_sample,
    plan_id_from_serialized,
    pose_array_from_tips,
    pose_stamped_from_object,
    status_msg_from_status,
)
from probe_driver.errors import DriverConfigError
from probe_driver.joint_trajectory import JointPoints, JointPointsFollower
from probe_driver.segments import sample_from
from probe_driver.stages import home_tips_world
from probe_driver.status import PlanDeliveries, received_status
from probe_driver_sim.config import DriverSettings, load_driver_settings, load_stages
from probe_driver_sim.conversions import disturbance_msg_from_event
from probe_driver_sim.disturbances import Disturbances
from probe_driver_sim.driver import (
    STARTED_MESSAGE,
    DriverSnapshot,
    ExecutionState,
    PreparedPlan,
    SimulatedDriver,
    restart_message,
)
from probe_driver_sim.health import control_loop_health, limit_margin_um, stages_health


class SimClock:
    """Stepped sim time of a driver running ``scale`` times faster than real time.

    As a simulator's clock: every control tick advances sim time by exactly one step,
    ``period · scale``, whenever the tick actually runs; between ticks it follows the
    steady clock (scaled), capped below the next step, so events between ticks get
    their own, increasing stamps. The stamps of ticks are thus exactly one step apart,
    and a plan's motion spans exactly its duration in sim time (rounded up to a tick),
    whatever the load of the machine; a late tick makes sim time run slower than
    ``scale`` for a moment (a real-time factor below 1), never jump. ``origin_ns`` is the
    system time at start, so recordings keep real dates.

    Parameters
    ----------
    scale : float
        Sim seconds per real second.
    period : float
        Control period, real time [s].
    origin_ns : int, optional
        Sim time of the first tick [ns]; default the system time now.
    """

    def __init__(self, scale: float, period: float, origin_ns: int | None = None) -> None:
        self.scale = float(scale)
        self.step_ns = max(1, round(float(period) * self.scale * 1e9))
        self._tick_ns = time.time_ns() if origin_ns is None else int(origin_ns)
        #: Sim time of the first tick [ns].
        self.origin_ns = self._tick_ns
        self._steady_at_tick = time.monotonic_ns()
        self._ticks = 0

    def tick(self) -> int:
        """Advance one step (at a control tick) and return the new sim time [ns]."""
        if self._ticks:
            self._tick_ns += self.step_ns
        self._ticks += 1
        self._steady_at_tick = time.monotonic_ns()
        return self._tick_ns

    def now_ns(self) -> int:
        """Sim time now [ns]: the last tick's, plus the scaled time since, below a step."""
        since = round((time.monotonic_ns() - self._steady_at_tick) * self.scale)
        return self._tick_ns + min(since, self.step_ns - 1)


_DESCRIPTIONS = {
    "driver_config": "driver YAML read for the defaults of the other parameters ('' = shipped)",
    "control_rate": "control loop and publishing rate [Hz]",
    "time_scale": "simulation speed factor (trajectory seconds per node-clock second)",
    "probes_config": "probe layout YAML ('' = probe_common/config/probes.yaml)",
    "frame_id": "frame of every published header",
    "home_center_um": "where objects are expected, world [µm]",
    "home_distance_um": "home tip = home_center_um + home_distance_um * axis [µm]",
    "idle_status_rate": "execution_status rate while no plan executes [Hz] (live)",
    "state_file": "file keeping the last tips across restarts ('' = none: restart at home)",
    "profile": "disturbance profile: ideal | realistic | harsh | a profile .yaml file",
    "seed": "seed of the disturbance profile's random generator",
    "inject_slips": "extra slips 'STEP:PROGRESS:ANGLE_DEG[:PROBE],...' ('' = none)",
    "controller_name": "joint trajectory controller interface: <name>/joint_trajectory "
    "(trajectory_msgs/JointTrajectory) moves the idle stages",
}


#: Parameters applied while the node runs (the others are read-only).
_LIVE = frozenset({"idle_status_rate"})


class DriverSimNode(LifecycleNode):
    """Simulated four-probe driver.

    Parameters
    ----------
    node_name : str
    **kwargs
        Passed to ``rclpy.node.Node`` (``context``, ``namespace``, ``parameter_overrides``...).

    Raises
    ------
    DriverConfigError
        Invalid parameters, driver YAML or probe layout.
    """

    def __init__(
        self, node_name: str = "probe_driver_sim", *, autostart: bool = True, **kwargs
    ) -> None:
        super().__init__(node_name, **kwargs)
        self._configured = False
        self._active = False
        self._params: dict | None = None  # declared at the first configure
        #: Why the last configure failed ("" when it did not).
        self.configure_error: DriverConfigError | None = None
        if autostart:
            # Launch-free: configure and activate now, as today's users expect; a bad
            # parameter is still an error at construction (the console script's exit 2).
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise self.configure_error or DriverConfigError("configure failed")
            self.trigger_activate()

    # -- lifecycle (docs/driver.md, "Lifecycle") ------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Read the parameters (limits, home, profile), start the control loop: inactive."""
        try:
            self._configure()
        except DriverConfigError as exc:
            self.configure_error = exc
            self.get_logger().error(f"configure failed: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.configure_error = None
        self._configured = True
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Accept plans on ``execute``."""
        self._active = True
        self.get_logger().info("active: accepting plans")
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop any motion where the stages are and hold; refuse plans from now on."""
        self._active = False
        stamp, seconds = self._now()
        status = self.driver.cancel(seconds)
        if status is not None:
            self.get_logger().info(f"deactivated: plan {status.plan_id!r} {status.message}")
            self._publish_status(status, stamp)
        self.get_logger().info("inactive: holding position, plans are refused")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the control loop and drop every publisher: back to unconfigured."""
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    @property
    def lifecycle_label(self) -> str:
        """``unconfigured``, ``inactive`` or ``active`` (what the health reports)."""
        if not self._configured:
            return "unconfigured"
        return "active" if self._active else "inactive"

    def _teardown(self) -> None:
        if not self._configured:
            return
        self._configured = False
        self._diagnostics.destroy()
        self.destroy_timer(self._timer)
        for sub in self._subscriptions_owned:
            self.destroy_subscription(sub)
        pubs = [self._tip_pub, self._joint_pub, self._object_pub, self._status_pub]
        pubs += [p for p in (self._disturbance_pub, self._clock_pub) if p is not None]
        for pub in pubs:
            self.destroy_publisher(pub)
        self._checker.shutdown(wait=False, cancel_futures=True)
        self._acceptor.shutdown()

    def _configure(self) -> None:
        """What a configure builds (the driver, its publishers, the control loop).

        Raises
        ------
        DriverConfigError
            Invalid parameters, driver YAML or probe layout.
        """
        self.settings = self._read_settings()
        stages = load_stages(self.settings.probes_config)
        home = home_tips_world(stages, self.settings.home_center_um, self.settings.home_distance_um)
        state_file = self._params["state_file"]
        self._state_path = Path(state_file).expanduser() if state_file else None
        self._saved: DriverSnapshot | None = None
        self._save_failed = False
        tips, message = self._restore(stages, home)
        # Which clock stamps the messages (module docstring): the node's, or our sim clock.
        follows_ros_time = self.get_parameter("use_sim_time").value
        self._sim_clock = (
            SimClock(self.settings.time_scale, self.settings.control_period)
            if self.settings.time_scale != 1.0 and not follows_ros_time
            else None
        )
        self.clock_kind = (
            "sim (publishing /clock)"
            if self._sim_clock
            else ("ROS time (/clock)" if follows_ros_time else "system")
        )
        self.profile = self.settings.disturbance_profile()
        # ideal: no disturbance model at all, so the driver is exactly the undisturbed one.
        disturbances = (
            None
            if self.profile.is_ideal
            else Disturbances(self.profile, np.random.default_rng(self.settings.seed))
        )
        self.driver = SimulatedDriver(
            stages,
            tips,
            self.settings.control_period,
            # Sim time already runs time_scale times faster: trajectory time = sim time.
            1.0 if self._sim_clock else self.settings.time_scale,
            status_message=message,
            disturbances=disturbances,
        )
        self._probe_orientations = [probe_quaternion_from_axis(s.axis_world) for s in stages]
        self._frame = self.settings.frame_id
        self._last_status = None  # (DriverStatus, monotonic time [s]) last published

        self._tip_pub = self.create_publisher(PoseArray, TIP_POSES_TOPIC, TOPIC_QOS)
        self._joint_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, TOPIC_QOS)
        self._object_pub = self.create_publisher(PoseStamped, OBJECT_POSE_TOPIC, TOPIC_QOS)
        self._status_pub = self.create_publisher(ExecutionStatus, EXECUTION_STATUS_TOPIC, TOPIC_QOS)
        # Only a disturbed driver has disturbances to tell (ideal: no such topic at all).
        self._disturbance_pub = (
            self.create_publisher(String, DISTURBANCES_TOPIC, TOPIC_QOS) if disturbances else None
        )
        self._clock_pub = (
            self.create_publisher(Clock, CLOCK_TOPIC, TOPIC_QOS) if self._sim_clock else None
        )
        # Plans are read and checked in a child process (acceptance.py: in this process the
        # work would hold the GIL against the control thread); the checker thread waits for
        # it and rebuilds the records (Python, ~0.4 ms per step): a GIL switch interval of
        # 1 ms (default 5) lets the control thread in sooner meanwhile.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.001))
        self._acceptor = PlanAcceptor(stages, self.settings.control_period)
        if self._acceptor.fallback_reason:
            self.get_logger().warning(
                f"plans are checked in-process ({self._acceptor.fallback_reason}): accepting "
                "a plan may delay control ticks"
            )
        self._checker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="plan-check")
        self._deliveries = PlanDeliveries()  # /execute is idempotent by plan id
        self._checking: tuple[str, Future] | None = None  # (plan id, future)
        self._check_lock = threading.Lock()
        # Raw: a plan's size is checked before rclpy spends seconds deserialising a huge one.
        self._subscriptions_owned = [
            self.create_subscription(
                ManipulationPlan, EXECUTE_TOPIC, self._on_execute, TOPIC_QOS, raw=True
            ),
            self.create_subscription(Empty, CANCEL_TOPIC, self._on_cancel, TOPIC_QOS),
            # The controller interface of ros2_control's joint_trajectory_controller, so
            # probe-trajectory-bridge runs against this simulator as against real stages.
            self.create_subscription(
                JointTrajectory,
                f"{self._params['controller_name']}/{JOINT_TRAJECTORY_TOPIC}",
                self._on_joint_trajectory,
                TOPIC_QOS,
            ),
        ]
        self._follower: tuple[JointPointsFollower, float] | None = None
        self._origin_ns = self._sim_clock.origin_ns if self._sim_clock else self._now_ns()
        self._timer = self.create_timer(self.settings.control_period, self._on_tick)
        # Health (docs/driver.md "Health"): the control ticks on the steady clock, and the
        # largest following error and smallest limit margin since the last report.
        self._tick_meter = TickMeter(window=2.0)
        self._following_um = 0.0
        self._margin_um = limit_margin_um(tips, stages)
        self._diagnostics = DiagnosticsPublisher(self, self._health)
        self.get_logger().info(
            f"ready: {len(stages)} stages ({self.settings.probes_config or 'default layout'}), "
            f"{self.settings.control_rate:g} Hz, time scale {self.settings.time_scale:g}, "
            f"clock {self.clock_kind}, frame {self._frame!r}, disturbance profile "
            f"{self.profile.name!r} (seed {self.settings.seed}); {message}"
        )

    def _read_settings(self) -> DriverSettings:
        """Declare the parameters (docs/driver.md, "Parameters") at the first configure
        and check them; a later configure reads them again.

        All are read at configure and read-only, but ``idle_status_rate`` (applied live);
        rclpy's ``use_sim_time`` too is read at configure only (it chooses the clock).
        """
        if self._params is not None:  # declared by an earlier configure: read again
            self._params = {name: self.get_parameter(name).value for name in self._params}
            defaults = load_driver_settings(self._params["driver_config"] or None).to_dict()
            values = {k: v for k, v in self._params.items() if k in defaults}
            try:
                return DriverSettings.from_dict(values)
            except TypeError as exc:
                raise DriverConfigError(f"bad driver parameter: {exc}") from exc
        config = declare_parameters(
            self, [ParameterSpec("driver_config", "", _DESCRIPTIONS["driver_config"])]
        )["driver_config"]
        defaults = load_driver_settings(config or None).to_dict()
        specs = [
            ParameterSpec(
                name,
                [float(x) for x in default] if isinstance(default, tuple) else default,
                _DESCRIPTIONS[name],
                live=name in _LIVE,
            )
            for name, default in defaults.items()
        ]
        specs.append(ParameterSpec("state_file", "", _DESCRIPTIONS["state_file"]))
        specs.append(
            ParameterSpec("controller_name", DEFAULT_CONTROLLER, _DESCRIPTIONS["controller_name"])
        )
        self._params = declare_parameters(
            self, specs, apply=self._apply_parameters, fixed=("use_sim_time",)
        )
        self._params["driver_config"] = config
        values = {k: v for k, v in self._params.items() if k in defaults}
        try:
            return DriverSettings.from_dict(values)
        except TypeError as exc:
            raise DriverConfigError(f"bad driver parameter: {exc}") from exc

    def _apply_parameters(self, changes) -> None:
        """Live parameters (``idle_status_rate``): checked as at start-up, then used."""
        try:
            self.settings = DriverSettings.from_dict({**self.settings.to_dict(), **changes})
        except (DriverConfigError, TypeError) as exc:
            raise ValueError(str(exc)) from exc

    def _restore(self, stages, home):
        """Tips and initial status message: from the state file if usable, else home."""
        path = self._state_path
        if path is None or not path.exists():
            return home, STARTED_MESSAGE
        try:
            snapshot = DriverSnapshot.from_json(path.read_text(encoding="utf-8"), stages)
        except (OSError, DriverConfigError) as exc:
            # A damaged file must not stop the driver; home is a known, safe place.
            self.get_logger().warning(f"ignoring state file {str(path)!r}: {exc}")
            return home, f"{STARTED_MESSAGE} (state file {str(path)!r} unusable: {exc})"
        self._saved = snapshot
        return snapshot.tips_world, restart_message(snapshot, f"state file {str(path)!r}")

    def _save(self, tick) -> None:
        """Persist the tick's tips and status when they changed (atomic replace)."""
        snapshot = DriverSnapshot.from_tick(tick)
        if self._state_path is None or snapshot.same_as(self._saved):
            return
        tmp = self._state_path.with_name(self._state_path.name + ".tmp")
        try:
            tmp.write_text(snapshot.to_json(), encoding="utf-8")
            os.replace(tmp, self._state_path)
        except OSError as exc:
            if not self._save_failed:  # once, not at every tick
                self.get_logger().error(f"cannot write state file {str(tmp)!r}: {exc}")
            self._save_failed = True
            return
        self._saved = snapshot

    def _health(self):
        """The ``/diagnostics`` statuses: the control loop and the stages."""
        following, self._following_um = self._following_um, 0.0
        name = self.get_name()
        return [
            control_loop_health(
                f"{name}: control loop",
                "probe stages (simulated)",
                self._tick_meter,
                time.monotonic(),
                self.settings.control_period,
                self._tick_meter.rate(),
            ),
            stages_health(
                f"{name}: stages",
                "probe stages (simulated)",
                following_error_um=following,
                margin_um=self._margin_um,
                status=self.driver.status,
                interlock="probe-probe cones checked before every plan",
                lifecycle=self.lifecycle_label,
            ),
        ]

    def _now_ns(self) -> int:
        return self._sim_clock.now_ns() if self._sim_clock else self.get_clock().now().nanoseconds

    def _now(self) -> tuple[Time, float]:
        """The stamp of now and the driver's time [s since the node started]."""
        ns = self._now_ns()
        sec, nanosec = sec_nanosec_from_ns(ns)
        return Time(sec=sec, nanosec=nanosec), (ns - self._origin_ns) * 1e-9

    def _publish_status(self, status, stamp: Time) -> None:
        self._status_pub.publish(status_msg_from_status(status, stamp, self._frame))
        self._last_status = (status, time.monotonic())

    def _status_due(self, status) -> bool:
        """Publish this tick's status? Every tick while executing, every change at once,
        else at ``idle_status_rate`` (a heartbeat of the idle driver)."""
        if status.state == ExecutionState.EXECUTING or self._last_status is None:
            return True
        last, when = self._last_status
        if (last.state, last.plan_id, last.step_index, last.message) != (
            status.state,
            status.plan_id,
            status.step_index,
            status.message,
        ):
            return True
        return time.monotonic() - when >= 1.0 / self.settings.idle_status_rate

    def _reject_now(self, plan_id: str, step_count: int, reason: str) -> None:
        stamp, _ = self._now()
        with self._check_lock:
            self._deliveries.release(plan_id)  # refused: a repeat is refused again
        status = self.driver.refuse(plan_id, step_count, reason)
        self.get_logger().warning(status.message)
        self._publish_status(status, stamp)

    def _on_execute(self, data: bytes) -> None:
        # Cheap checks only: this runs on the executor thread the control timer shares.
        plan_id = plan_id_from_serialized(data)
        with self._check_lock:
            fresh = self._deliveries.take(plan_id)
        if not fresh:
            # The executive sends a plan again until a status names it (PlanDeliveries).
            self.get_logger().debug(f"plan {plan_id!r} received again: dropped (a repeat)")
            return
        if not self._active:
            self._reject_now(
                plan_id, 0, "the driver is inactive (lifecycle): activate it to accept plans"
            )
            return
        if len(data) > MAX_PLAN_BYTES:
            self._reject_now(
                plan_id, 0, f"plan message is {len(data)} bytes, more than {MAX_PLAN_BYTES}"
            )
            return
        with self._check_lock:
            if self._checking is not None:
                refused = f"plan {self._checking[0]!r} is being checked"
            elif self.driver.executing:  # the running plan goes on, untouched
                refused = f"plan {self.driver.status.plan_id!r} is executing"
            else:
                future = self._checker.submit(self._check, data, self.driver.state)
                self._checking = (plan_id, future)
                refused = ""
        if refused:
            self._reject_now(plan_id, 0, refused)
            return
        # Received: say so at once, naming the plan (the executive stops sending it again;
        # the check takes a while for a long plan).
        stamp, _ = self._now()
        self._publish_status(received_status(plan_id), stamp)

    def _check(self, data: bytes, state) -> tuple[PreparedPlan | None, str, int, str]:
        """Checker thread: read and validate a plan (child process); no driver state changes.

        Returns (prepared plan or None, plan id, step count, reason when unreadable).
        """
        result = self._acceptor.check(data, state)
        if result.plan is None:
            return None, result.plan_id, result.step_count, result.reason
        prepared = PreparedPlan(result.plan, state, result.trajectory, result.reason)
        return prepared, result.plan_id, result.step_count, ""

    def _take_checked(self, stamp: Time, seconds: float) -> None:
        """Control thread: start (or reject) a plan whose check has finished."""
        with self._check_lock:
            if self._checking is None or not self._checking[1].done():
                return
            _, future = self._checking
            self._checking = None
        try:
            prepared, plan_id, n_steps, unreadable = future.result()
        except Exception as exc:  # a bug in the checks must not kill the node
            prepared, plan_id, n_steps = None, "", 0
            unreadable = f"internal error while checking: {type(exc).__name__}: {exc}"
        if prepared is None:
            status = self.driver.refuse(plan_id, n_steps, unreadable)
        else:
            status = self.driver.start(prepared, seconds)
        if status.state == ExecutionState.REJECTED:
            with self._check_lock:
                self._deliveries.release(plan_id)
            self.get_logger().warning(status.message)
        else:
            self.get_logger().info(f"executing plan {plan_id!r} ({n_steps} steps)")
        self._publish_status(status, stamp)

    def _on_cancel(self, _msg: Empty) -> None:
        stamp, seconds = self._now()
        status = self.driver.cancel(seconds)
        if status is None:
            if self._follower is not None:
                self._follower = None
                self.get_logger().info("cancel: joint trajectory stopped, holding position")
                return
            self.get_logger().info("cancel: no plan is executing")
            return
        self.get_logger().info(f"plan {status.plan_id!r} {status.message}")
        self._publish_status(status, stamp)

    def _on_joint_trajectory(self, msg: JointTrajectory) -> None:
        """A joint command (as joint_trajectory_controller takes it): follow it while idle.

        Empty: stop and hold where the stages are. Otherwise the points, in any joint order
        (all twelve axes), start at ``header.stamp`` (zero: now); a first point after 0 is
        reached from where the stages are, as the controller does.
        """
        log = self.get_logger()
        if not self._active:
            log.warning("joint trajectory ignored: the driver is inactive (lifecycle)")
            return
        if self.driver.executing or self._checking is not None:
            log.warning("joint trajectory ignored: a plan is executing")
            return
        _, seconds = self._now()
        if not msg.points:
            if self._follower is not None:
                log.info("joint trajectory: stop, holding position")
            self._follower = None
            return
        try:
            points = joint_points_from_msg(msg)
        except ValueError as exc:
            log.warning(f"joint trajectory ignored: {exc}")
            return
        start_ns = ns_from_stamp(msg.header.stamp)
        start = (start_ns - self._origin_ns) * 1e-9 if start_ns > 0 else seconds
        if points.times[0] > 0:
            here = self.driver.state.tips_world.reshape(-1)
            points = JointPoints(
                np.concatenate([[0.0], points.times]),
                np.vstack([here, points.positions]),
                np.vstack([np.zeros_like(here), points.velocities]),
            )
        self._follower = (JointPointsFollower(points), start)
        log.info(
            f"joint trajectory: {len(points.times)} points, {points.duration:.3f} s, "
            f"starting at t = {start:.3f} s"
        )

    def _follow(self, sample, seconds: float):
        """The tick's sample under a joint command (idle stages only)."""
        follower, start = self._follower
        positions, velocities = follower.sample(seconds - start)
        tips = positions.reshape(-1, 3)
        self.driver.move_stages(tips)
        if seconds - start >= follower.duration:
            self._follower = None
        return sample_from(
            tips, velocities.reshape(-1, 3), sample.object_position, sample.object_orientation
        )

    def _on_tick(self) -> None:
        self._tick_meter.tick(time.monotonic())
        if self._sim_clock is not None:
            self._sim_clock.tick()  # one step of sim time per control tick
        stamp, seconds = self._now()
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=stamp))
        self._take_checked(stamp, seconds)
        try:
            tick = self.driver.tick(seconds)
        except Exception as exc:  # a bug must not kill the node: stop and report FAILED
            status = self.driver.fail(f"internal error: {type(exc).__name__}: {exc}")
            self.get_logger().error(status.message)
            tick = self.driver.tick(seconds)
        sample = tick.sample
        if self._follower is not None and not self.driver.executing:
            sample = self._follow(sample, seconds)
        following = float(
            np.linalg.norm(sample.tips_world - self.driver.state.tips_world, axis=1).max()
        )
        self._following_um = max(self._following_um, following)
        self._margin_um = limit_margin_um(sample.tips_world, self.driver.stages)
        self._tip_pub.publish(
            pose_array_from_tips(sample.tips_world, self._probe_orientations, stamp, self._frame)
        )
        self._joint_pub.publish(joint_state_from_sample(sample, stamp, self._frame))
        if tick.has_object:
            self._object_pub.publish(
                pose_stamped_from_object(
                    sample.object_position, sample.object_orientation, stamp, self._frame
                )
            )
        if self._status_due(tick.status):
            self._publish_status(tick.status, stamp)
        for event in tick.disturbances:
            self._disturbance_pub.publish(disturbance_msg_from_event(event, stamp))
        self._save(tick)
        for event in tick.events:
            self.get_logger().info(event)

    def destroy_node(self) -> None:
        self._active = False
        self._teardown()
        super().destroy_node()


def main(args=None) -> int:
    """Console script ``probe-driver-sim`` (ROS arguments: ``--ros-args -p time_scale:=20``).

    ``--no-autostart`` leaves the node unconfigured, for a lifecycle manager (or
    ``ros2 lifecycle set /probe_driver_sim configure``) to bring up; the default,
    ``--autostart``, configures and activates it at once.
    """
    argv = list(sys.argv if args is None else args)
    own, ros_args = split_ros_args(argv[1:])
    parser = argparse.ArgumentParser(
        prog="probe-driver-sim",
        description="Simulated four-probe driver (a managed node: docs/driver.md, Lifecycle).",
    )
    parser.add_argument(
        "--autostart",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="configure and activate at start (default); --no-autostart waits unconfigured "
        "for lifecycle transitions",
    )
    opts = parser.parse_args(own)

    def make_node() -> DriverSimNode:
        node = DriverSimNode(autostart=opts.autostart)
        freeze_heap()  # this process holds the driver until it exits
        return node

    return spin_node(
        "probe-driver-sim",
        make_node,
        [argv[0] if argv else "probe-driver-sim", *ros_args],
        config_errors=DriverConfigError,
    )


if __name__ == "__main__":
    sys.exit(main())
