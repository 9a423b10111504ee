"""The executive's decisions, without ROS: goal in, commands out (closed loop).

:class:`Executive` is a state machine fed with what the cell reports — plans from
``/plan``, statuses from ``/execution_status``, measured poses from
``/object_pose_measured`` — and answering with commands (:class:`RequestPlan`,
:class:`Execute`, :class:`Cancel`, :class:`Finish`) that the node (or the benchmark's
in-process loop) carries out. Units: rad, µm, ns; quaternions ``[x, y, z, w]``, object →
world; plans are :class:`probe_driver.plan_records.DriverPlan` (the driver's view, read with
the driver's conversions, so executive and driver agree on the plan).

The loop (docs/executive.md):

1. plan from where the part is: the measured orientation with the grasp in hand, or the
   goal's start orientation when nothing is held or measured;
2. execute; every measurement is compared with the orientations the plan passes through
   near the current step (:func:`plan_deviation`); ``confirm`` measurements in a row
   beyond the tolerance are a deviation;
3. on a deviation during a rotation (not near its end, where a stop could land in the next
   gait) cancel the plan, wait for ``settle`` measurements taken after the stop, and
   replan from their mean with the held grasp; a deviation seen during a gait or the
   approach waits for the next rotation, or for the end of the plan;
4. at the end of a plan, ``settle`` measurements decide: within the tolerance of the goal
   is success, else replan; more than ``max_replans`` replans, a rejected plan, a failed
   execution (a part lost) or no plan is a failure with its reason.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common.execution import PART_LOST, ExecutionState
from probe_common.rotations import HAND_TYPED_TOLERANCE, angle_between, checked_quaternion
from probe_common.steps import StepKind
from probe_common.validators import is_integer
from probe_driver.plan_records import DriverPlan

#: ``ExecutionStatus.STATE_*`` values.
EXECUTING, SUCCEEDED, CANCELLED, REJECTED, FAILED = (
    ExecutionState.EXECUTING,
    ExecutionState.SUCCEEDED,
    ExecutionState.CANCELLED,
    ExecutionState.REJECTED,
    ExecutionState.FAILED,
)


class Outcome(enum.Enum):
    """How a reorientation ended."""

    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


class Phase(enum.Enum):
    """What the executive waits for."""

    PLANNING = "planning"  # a /plan answer
    STARTING = "starting"  # the driver's first status of the plan sent
    EXECUTING = "executing"
    STOPPING = "stopping"  # the CANCELLED status after our /cancel
    SETTLING = "settling"  # measurements after the motion stopped
    DONE = "done"


@dataclass(frozen=True)
class ExecutiveSettings:
    """Settings of the executive (the node's parameters).

    Attributes
    ----------
    tolerance : float
        Default goal tolerance and replan threshold [rad] (1°).
    max_replans : int
        Default bound on replans per goal.
    confirm : int
        Measurements in a row beyond the tolerance that make a deviation (noise filter).
    settle : int
        Measurements after a stop averaged for a replan or the final check.
    stop_before_end : float
        A deviation in the last part of a rotation (progress above this) waits: a stop
        then may land in the next step.
    plan_timeout : float
        A ``/plan`` call not answered in this time ends the goal [s].
    measurement_timeout : float
        While a plan runs or its end is being measured, no measurement for this long is
        a missing camera [s]: the goal ends (or goes on open loop, below).
    status_timeout : float
        While a plan is sent, runs or stops, no status of it for this long is a missing
        driver [s]: the goal ends and nothing is known to be held.
    resend_period : float
        A plan sent and not yet heard of (no status names it) is sent again this often
        [s]. A message on a topic is lost when the publisher has not matched the
        subscriber yet (a driver just restarted); drivers ignore a plan id they already
        have (:class:`probe_driver.status.PlanDeliveries`), so a repeat is harmless.
    open_loop : bool
        False (the default): a missing camera stops the plan and ends the goal, FAILED.
        True: the plan runs to its end open loop, and the goal succeeds unverified
        (the result's reason says so).
    measurement_topic, status_topic : str
        Names the reasons give for the missing inputs.
    """

    tolerance: float = math.radians(1.0)
    max_replans: int = 5
    confirm: int = 3
    settle: int = 5
    stop_before_end: float = 0.85
    plan_timeout: float = 120.0
    measurement_timeout: float = 5.0
    status_timeout: float = 10.0
    resend_period: float = 2.0
    open_loop: bool = False
    measurement_topic: str = "/object_pose_measured"
    status_topic: str = "/execution_status"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ValueError(f"tolerance must be > 0 rad, got {self.tolerance!r}")
        for name in ("plan_timeout", "measurement_timeout", "status_timeout", "resend_period"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0 s, got {value!r}")
        if not isinstance(self.open_loop, bool):
            raise ValueError(f"open_loop must be true or false, got {self.open_loop!r}")
        for name in ("max_replans", "confirm", "settle"):
            value = getattr(self, name)
            if not is_integer(value) or value < (0 if name == "max_replans" else 1):
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")


@dataclass(frozen=True)
class ReorientGoal:
    """What to reach (the action's goal).

    Attributes
    ----------
    object_name : str
    start_orientation : ndarray, shape (4,)
        Where the part lies, used when nothing is held or measured.
    goal_orientation : ndarray, shape (4,)
    tolerance : float
        [rad]; 0 = the settings' default.
    max_replans : int
        0 = the settings' default.
    """

    object_name: str
    start_orientation: tuple[float, ...]
    goal_orientation: tuple[float, ...]
    tolerance: float = 0.0
    max_replans: int = 0

    def __post_init__(self) -> None:
        for name in ("start_orientation", "goal_orientation"):
            q = checked_quaternion(
                getattr(self, name), name, tolerance=HAND_TYPED_TOLERANCE, error=ValueError
            )
            object.__setattr__(self, name, q)
        if not math.isfinite(self.tolerance) or self.tolerance < 0:
            raise ValueError(f"tolerance must be >= 0 rad, got {self.tolerance!r}")
        if self.max_replans < 0:
            raise ValueError(f"max_replans must be >= 0, got {self.max_replans!r}")


@dataclass(frozen=True)
class Held:
    """What the executive knows the driver holds after a goal.

    Attributes
    ----------
    object_name : str
    grasp : tuple of 4 int
        Contact ids, probes 1..4 (0 = idle).
    """

    object_name: str
    grasp: tuple[int, ...]


class RequestPlan(NamedTuple):
    """Ask ``/plan`` (without execute) for a plan from this pose to the goal.

    ``start_grasp`` None: the planner chooses (nothing held). ``regrasp``: the grasp is
    the one in hand; if a slip left it ineligible at the measured orientation, the plan
    starts with a finger gait to an eligible grasp (``Plan.srv`` ``regrasp``).
    """

    object_name: str
    start_orientation: tuple[float, ...]
    start_position: tuple[float, ...]
    goal_orientation: tuple[float, ...]
    start_grasp: tuple[int, ...] | None
    replan: int  # 0 for the first plan, then 1, 2, ...
    regrasp: bool = False


class Execute(NamedTuple):
    """Send the plan last received on ``/execute`` (``repeat``: again, it was not heard of)."""

    plan_id: str
    repeat: int = 0


class Cancel(NamedTuple):
    """Publish ``/cancel``."""


class Finish(NamedTuple):
    """The goal is over."""

    result: ReorientResult


@dataclass(frozen=True)
class ReorientResult:
    """The action's result.

    Attributes
    ----------
    outcome : Outcome
    final_error : float
        Geodesic angle from the (mean) measured orientation to the goal [rad]; NaN when
        nothing was measured.
    replans : int
    reason : str
        "" on success.
    """

    outcome: Outcome
    final_error: float
    replans: int
    reason: str = ""


@dataclass(frozen=True)
class Feedback:
    """The action's feedback."""

    step_index: int = -1
    step_count: int = 0
    progress: float = 0.0
    replans: int = 0
    current_error: float = 0.0
    message: str = ""


class Status(NamedTuple):
    """The fields of an ``ExecutionStatus`` the executive reads."""

    state: int
    plan_id: str
    step_index: int
    step_count: int
    step_progress: float
    progress: float
    message: str
    stamp_ns: int


class Replan(NamedTuple):
    """One replan, for the log, the recording and the benchmark."""

    index: int
    stamp_ns: int
    reason: str
    deviation: float


def step_orientations(plan: DriverPlan, step_index: int, samples: int = 33) -> np.ndarray:
    """Orientations the plan passes through in one step, shape (m, 4).

    A rotation sweeps ``rot(u, s θ) q_before`` for ``s`` in [0, 1] (``samples`` points);
    a gait or translation holds ``q_before``; ``step_index`` -1 (approach, re-seat) is
    the plan's start. Out-of-range indices give the goal.
    """
    if step_index < 0:
        return np.asarray([plan.start_orientation])
    if step_index >= len(plan.steps):
        return np.asarray([plan.goal_orientation])
    step = plan.steps[step_index]
    if step.kind != StepKind.ROTATE:
        return np.asarray([step.orientation_before])
    s = np.linspace(0.0, 1.0, samples)
    turns = Rotation.from_rotvec(np.outer(s * step.angle, step.axis_world))
    return (turns * Rotation.from_quat(step.orientation_before)).as_quat()


def plan_deviation(plan: DriverPlan, step_index: int, orientation) -> float:
    """How far a measured orientation is from the plan near ``step_index`` [rad].

    The smallest geodesic angle to the orientations of steps ``step_index - 1`` to
    ``step_index + 1`` (:func:`step_orientations`): the measurement is older than the
    status (camera latency) or newer (topics do not arrive in order), so the
    neighbouring steps count as on plan. A sampled arc is within ``θ / 64`` of the exact
    distance (33 points), well under any tolerance used.
    """
    candidates = np.concatenate(
        [step_orientations(plan, i) for i in range(step_index - 1, step_index + 2)]
    )
    rel = Rotation.from_quat(candidates).inv() * Rotation.from_quat(orientation)
    return float(np.min(rel.magnitude()))


def mean_orientation(orientations) -> np.ndarray:
    """Chordal L2 mean of orientations (m, 4) → (4,) (scipy's ``Rotation.mean``)."""
    return Rotation.from_quat(np.asarray(orientations, dtype=float)).mean().as_quat()


def held_grasp_after(plan: DriverPlan, status: Status) -> tuple[int, ...]:
    """The grasp the driver holds once ``plan`` stopped with ``status``.

    Succeeded: the last step's ``grasp_after``. Cancelled in step i: a rotation's (or
    translation's) grasp; a gait's ``grasp_before`` unless it stopped in its ``detach``
    phase (the status message names the phase: ``cancelled in step 4 of 10 (detach)``).
    """
    if status.state == SUCCEEDED or status.step_index >= len(plan.steps):
        return tuple(plan.steps[-1].grasp_after) if plan.steps else tuple(plan.start_grasp)
    if status.step_index < 0:
        return tuple(plan.start_grasp)
    step = plan.steps[status.step_index]
    if step.kind == StepKind.GAIT and "(detach)" in status.message:
        return tuple(step.grasp_after)
    return tuple(step.grasp_before)


@dataclass
class _Run:
    plan: DriverPlan | None = None
    over: int = 0  # measurements in a row beyond the tolerance
    pending: bool = False  # a deviation waits for a rotation
    settle_after_ns: int = 0
    settling: list = field(default_factory=list)
    grasp: tuple[int, ...] | None = None
    lost: str = ""  # the driver's message when the part was lost (to pick it up again)


class Executive:
    """One goal, closed loop (module docstring).

    Parameters
    ----------
    goal : ReorientGoal
    settings : ExecutiveSettings
    held : Held, optional
        What the driver holds from an earlier goal (None: nothing known to be held). Used
        when it is the goal's object; kept for later goals (:attr:`held_after`) when this
        goal sends nothing to the driver (another object unknown to the planner, no plan).
    measured : tuple (position (3,) [µm], orientation (4,)), optional
        The latest measurement before the goal (where the part lies).

    Timeouts (:meth:`on_time`) are in the seconds of the clock the caller feeds it
    (the node: a monotonic clock); without :meth:`on_time` calls none fires.
    """

    def __init__(
        self,
        goal: ReorientGoal,
        settings: ExecutiveSettings,
        held: Held | None = None,
        measured: tuple | None = None,
    ) -> None:
        self.goal = goal
        self.settings = settings
        self.tolerance = goal.tolerance or settings.tolerance
        self.max_replans = goal.max_replans or settings.max_replans
        self.phase = Phase.PLANNING
        self.replans: list[Replan] = []
        self.feedback = Feedback(message="planning")
        self.result: ReorientResult | None = None
        self.held: Held | None = held if held and held.object_name == goal.object_name else None
        self._held_before = held
        #: True once a plan was sent to the driver (what it holds may have changed).
        self.touched = False
        self._measured = measured
        self._now: float | None = None
        self._since: float | None = None  # when the current phase began [s]
        self._last_status_s = -math.inf  # of the running plan
        self._last_any_status_s = -math.inf  # of any plan (the driver's heartbeat)
        self._sent: tuple[float | None, int] = (None, 0)  # last time the plan was sent, repeats
        self._last_measurement_s = -math.inf
        self._measuring_since: float | None = None  # the plan's first step began
        self._abort_reason = ""  # a stop that ends the goal FAILED with this reason
        self._open_loop_reason = ""
        self._run = _Run()
        self._last_error = math.nan
        self._cancel_requested = False
        self._step_progress = 0.0
        self._deviation: tuple[int, float] = (0, 0.0)  # (stamp [ns], angle [rad]) of the last

    @property
    def pose_after(self) -> tuple | None:
        """Where the part is once this goal is over (position [µm], orientation): the last
        measurement, or after an open-loop plan its nominal end (nothing measured it)."""
        return self._measured

    @property
    def held_after(self) -> Held | None:
        """What the driver holds once this goal is over, as far as the executive knows."""
        return self.held if self.touched else self._held_before

    # -- inputs ------------------------------------------------------------------------

    def start(self) -> list:
        """The first command: a plan from where the part is."""
        if self._measured is not None:
            position, orientation = self._measured
            grasp = self.held.grasp if self.held else None
            return [self._request(tuple(orientation), tuple(position), grasp)]
        return [self._request(self.goal.start_orientation, (0.0, 0.0, 0.0), None)]

    def on_plan(self, plan: DriverPlan | None, reason: str = "") -> list:
        """The answer of ``/plan``: a plan to execute, or None with the planner's reason."""
        if self.phase != Phase.PLANNING:
            return []
        if self._cancel_requested:
            return self._finish(Outcome.CANCELLED, "cancelled before the plan was executed")
        if plan is None:
            where = "the measured orientation" if self.replans else "the start"
            return self._finish(Outcome.FAILED, f"no plan from {where}: {reason}")
        if not plan.steps:
            # The planner found the part at the goal: nothing to execute, nothing to wait for.
            error = float(angle_between(plan.start_orientation, self.goal.goal_orientation))
            self._feedback(-1, 0, 1.0, "already at the goal: nothing to execute")
            return self._finish(Outcome.SUCCEEDED, "", error)
        self._run = _Run(plan=plan)
        self._enter(Phase.STARTING)
        self._measuring_since = None
        self.touched = True
        self._feedback(-1, len(plan.steps), 0.0, f"executing plan {plan.plan_id!r}")
        self._sent = (self._now, 0)
        return [Execute(plan.plan_id)]

    def on_status(self, status: Status) -> list:
        """A status of the driver (others' plans are ignored)."""
        run = self._run
        if self._now is not None:
            self._last_any_status_s = self._now
        if (
            self.phase in (Phase.EXECUTING, Phase.STOPPING)
            and status.state == ExecutionState.IDLE
            and not status.plan_id
        ):
            # Only a driver (re)starting says IDLE: the plan and the grasp are gone.
            self.held = None
            return self._finish(
                Outcome.FAILED, f"the driver restarted during the plan: {status.message}"
            )
        if run.plan is None or status.plan_id != run.plan.plan_id:
            return []
        if self.phase in (Phase.PLANNING, Phase.SETTLING, Phase.DONE):
            return []
        if self._now is not None:
            self._last_status_s = self._now
        state = status.state
        if state == REJECTED:
            return self._finish(Outcome.FAILED, f"the driver rejected the plan: {status.message}")
        if state == FAILED:
            self.held = None
            if PART_LOST in status.message and not self._cancel_requested:
                # The part lies where it fell and the camera still sees it: measure it and
                # pick it up again from there (a replan with nothing held).
                run.grasp, run.lost = None, status.message
                self._enter(Phase.SETTLING)
                run.settle_after_ns = status.stamp_ns
                run.settling = []
                self._feedback(
                    -1, status.step_count, status.progress, f"{status.message}, measuring"
                )
                return []
            return self._finish(Outcome.FAILED, status.message)
        if state == ExecutionState.IDLE and self.phase == Phase.STARTING:
            # The driver received the plan and checks it ("plan 'x' received: checking it").
            fb = self.feedback
            self._feedback(fb.step_index, fb.step_count, fb.progress, status.message)
            return []
        if state == EXECUTING:
            if self.phase == Phase.STARTING:
                self._enter(Phase.EXECUTING)
            if status.step_index >= 0 and self._measuring_since is None:
                self._measuring_since = self._now  # the part is held: the camera sees it
            self._feedback(
                status.step_index, status.step_count, status.progress, self._step_text(status)
            )
            if self.phase == Phase.EXECUTING and self._cancel_requested:
                self._enter(Phase.STOPPING)
                return [Cancel()]
            if self.phase == Phase.EXECUTING and run.pending and self._may_stop_now():
                return self._stop()
            return []
        if state in (SUCCEEDED, CANCELLED):
            run.grasp = held_grasp_after(run.plan, status)
            self.held = Held(self.goal.object_name, run.grasp)
            if self._cancel_requested:
                return self._finish(Outcome.CANCELLED, "cancelled")
            if self._abort_reason:
                return self._finish(Outcome.FAILED, self._abort_reason)
            if self._open_loop_reason and state == SUCCEEDED:
                self._assume_plan_end()
                return self._finish(Outcome.SUCCEEDED, self._open_loop_reason, math.nan)
            self._enter(Phase.SETTLING)
            run.settle_after_ns = status.stamp_ns
            run.settling = []
            what = "plan finished" if state == SUCCEEDED else "plan stopped"
            self._feedback(
                status.step_index, status.step_count, status.progress, f"{what}, measuring"
            )
        return []

    def on_measurement(self, stamp_ns: int, position, orientation) -> list:
        """A measured pose (``position`` (3,) [µm], ``orientation`` (4,))."""
        self._measured = (tuple(float(v) for v in position), tuple(float(v) for v in orientation))
        if self._now is not None:
            self._last_measurement_s = self._now
        run = self._run
        if self.phase == Phase.SETTLING:
            if stamp_ns > run.settle_after_ns:
                run.settling.append((np.asarray(position, float), np.asarray(orientation, float)))
            if len(run.settling) >= self.settings.settle:
                return self._settled()
            return []
        if self.phase != Phase.EXECUTING or run.plan is None:
            return []
        step = self.feedback.step_index
        deviation = plan_deviation(run.plan, step, orientation)
        self._last_error = deviation
        self.feedback = Feedback(
            self.feedback.step_index,
            self.feedback.step_count,
            self.feedback.progress,
            len(self.replans),
            deviation,
            self.feedback.message,
        )
        run.over = run.over + 1 if deviation > self.tolerance else 0
        if run.over >= self.settings.confirm and not run.pending:
            run.pending = True
            self._deviation = (stamp_ns, deviation)
        if run.pending and self._may_stop_now():
            return self._stop()
        return []

    def cancel(self) -> list:
        """The action was cancelled: stop the motion (the goal ends when it stopped)."""
        self._cancel_requested = True
        if self.phase in (Phase.EXECUTING, Phase.STARTING):
            if self.phase == Phase.EXECUTING:
                self._enter(Phase.STOPPING)
                return [Cancel()]
            return []  # the plan's first status will be answered with a cancel
        if self.phase == Phase.SETTLING:
            return self._finish(Outcome.CANCELLED, "cancelled")
        return []

    # -- internals ---------------------------------------------------------------------

    def _may_stop_now(self) -> bool:
        """In a rotation, before its last part (a stop there could land in the next gait)."""
        fb = self.feedback
        run = self._run
        if fb.step_index < 0 or fb.step_index >= len(run.plan.steps):
            return False
        return (
            run.plan.steps[fb.step_index].kind == StepKind.ROTATE
            and self._step_progress <= self.settings.stop_before_end
        )

    def on_time(self, now_s: float) -> list:
        """The caller's clock [s] (monotonic): ends a goal whose inputs stopped coming.

        ``/plan`` silent for ``plan_timeout``; a plan sent but neither started nor refused
        in ``plan_timeout``; no status at all while the driver checks a plan, or none of the
        running plan, for ``status_timeout`` (the driver is gone: nothing is known to be
        held); no
        measurement for ``measurement_timeout`` once the plan's first step began or while
        its end is measured (the camera is gone: the plan is stopped and the goal fails,
        or with ``open_loop`` it runs on and succeeds unverified). A plan sent and not yet
        started, and that no status names yet, is sent again every ``resend_period``
        (:class:`Execute` with ``repeat``).
        Call it before every input too, so that the inputs are timed.
        """
        self._now = now_s
        if self._since is None:
            self._since = now_s
        s = self.settings
        waited = now_s - self._since
        if self.phase == Phase.PLANNING and waited > s.plan_timeout:
            return self.on_plan(None, f"/plan did not answer in {s.plan_timeout:g} s")
        if self.phase == Phase.STARTING and waited > s.plan_timeout:
            # the driver is alive (its heartbeat) but never started nor refused the plan
            self.held = None
            return self._finish(
                Outcome.FAILED,
                f"the driver did not start plan {self._run.plan.plan_id!r} in "
                f"{s.plan_timeout:g} s (nothing is known to be held)",
            )
        if self.phase in (Phase.STARTING, Phase.EXECUTING, Phase.STOPPING):
            # While the driver checks a plan it sends only its idle heartbeat; once the plan
            # runs, a status of it every control tick.
            heard = self._last_any_status_s if self.phase == Phase.STARTING else self._last_status_s
            silent = now_s - max(self._since, heard)
            if silent > s.status_timeout:
                self.held = None
                return self._finish(
                    Outcome.FAILED,
                    f"no status of plan {self._run.plan.plan_id!r} on {s.status_topic} for "
                    f"{silent:.1f} s: the driver is not running or lost the plan (nothing is "
                    "known to be held)",
                )
        if self.phase == Phase.STARTING and self._last_status_s < self._since:
            # Not heard of yet (a driver names a plan it checks at once): the plan may have
            # been lost to discovery (sent before the publisher matched a just-started
            # driver). Send it again; drivers drop repeats.
            last, repeats = self._sent
            if last is None or now_s - last >= s.resend_period:
                self._sent = (now_s, repeats + 1)
                return [Execute(self._run.plan.plan_id, repeats + 1)]
            return []
        if self._open_loop_reason or self.phase not in (Phase.EXECUTING, Phase.SETTLING):
            return []
        if self.phase == Phase.EXECUTING and self._measuring_since is None:
            return []  # approaching: the part is not held yet, nothing to see
        began = self._since if self.phase == Phase.SETTLING else self._measuring_since
        blind = now_s - max(began, self._last_measurement_s)
        if blind <= s.measurement_timeout:
            return []
        missing = f"no measurement on {s.measurement_topic} for {blind:.1f} s"
        fb = self.feedback
        if s.open_loop:
            self._open_loop_reason = (
                f"open loop: {missing}; the plan ran to its end, the orientation is not verified"
            )
            self._feedback(fb.step_index, fb.step_count, fb.progress, self._open_loop_reason)
            if self.phase == Phase.SETTLING:
                self._assume_plan_end()
                return self._finish(Outcome.SUCCEEDED, self._open_loop_reason, math.nan)
            return []
        if self.phase == Phase.SETTLING:
            return self._finish(Outcome.FAILED, f"{missing}: is the camera running?")
        self._abort_reason = f"{missing}: is the camera running? The plan was stopped"
        self._enter(Phase.STOPPING)
        self._feedback(fb.step_index, fb.step_count, fb.progress, f"{missing}: stopping")
        return [Cancel()]

    def _assume_plan_end(self) -> None:
        """Open loop: the part is taken to be where the plan ended (nominal)."""
        plan = self._run.plan
        self._measured = (
            tuple(float(v) for v in plan.goal_position),
            tuple(float(v) for v in plan.goal_orientation),
        )

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self._since = self._now

    def _stop(self) -> list:
        self._enter(Phase.STOPPING)
        self._feedback(
            self.feedback.step_index,
            self.feedback.step_count,
            self.feedback.progress,
            f"deviation {math.degrees(self._last_error):.2f}° > "
            f"{math.degrees(self.tolerance):.2f}°: stopping to replan",
        )
        return [Cancel()]

    def _settled(self) -> list:
        run = self._run
        positions = np.array([p for p, _ in run.settling])
        q = mean_orientation([o for _, o in run.settling])
        error = float(angle_between(q, self.goal.goal_orientation))
        self._last_error = error
        if error <= self.tolerance:
            return self._finish(Outcome.SUCCEEDED, "", error)
        if len(self.replans) >= self.max_replans:
            if run.lost:
                return self._finish(Outcome.FAILED, run.lost, error)
            return self._finish(
                Outcome.FAILED,
                f"gave up after {len(self.replans)} replans: orientation error "
                f"{math.degrees(error):.2f}° > tolerance {math.degrees(self.tolerance):.2f}°",
                error,
            )
        if run.lost:
            reason = f"{run.lost}: picking it up again"
        elif run.pending:
            reason = f"deviation {math.degrees(self._deviation[1]):.2f}° from the plan"
        else:
            reason = f"ended {math.degrees(error):.2f}° from the goal"
        deviation = self._deviation[1] if run.pending else error
        self.replans.append(Replan(len(self.replans) + 1, run.settle_after_ns, reason, deviation))
        return [self._request(tuple(q), tuple(positions.mean(axis=0)), run.grasp)]

    def _request(self, orientation, position, grasp) -> RequestPlan:
        self._enter(Phase.PLANNING)
        n = len(self.replans)
        self._feedback(-1, 0, 0.0, "replanning from the measured pose" if n else "planning")
        return RequestPlan(
            self.goal.object_name,
            tuple(float(v) for v in orientation),
            tuple(float(v) for v in position),
            self.goal.goal_orientation,
            None if grasp is None else tuple(int(c) for c in grasp),
            n,
            regrasp=grasp is not None,
        )

    def _finish(self, outcome: Outcome, reason: str, error: float | None = None) -> list:
        if error is None:
            error = (
                float(angle_between(self._measured[1], self.goal.goal_orientation))
                if self._measured is not None
                else math.nan
            )
        self._enter(Phase.DONE)
        self.result = ReorientResult(outcome, float(error), len(self.replans), reason)
        return [Finish(self.result)]

    def _feedback(self, step_index: int, step_count: int, progress: float, message: str) -> None:
        self.feedback = Feedback(
            step_index,
            step_count,
            progress,
            len(self.replans),
            self.feedback.current_error,
            message,
        )

    def _step_text(self, status: Status) -> str:
        self._step_progress = status.step_progress
        if status.step_index < 0:
            return "approaching the start grasp"
        return f"executing step {status.step_index + 1} of {status.step_count}"
