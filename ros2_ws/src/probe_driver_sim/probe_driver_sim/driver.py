"""The driver's state machine, without ROS: plans in, samples and statuses out.

:class:`SimulatedDriver` owns what the stages hold
(:class:`~probe_driver.plan_records.DriverState`), the running trajectory and the
execution status. The node calls :meth:`SimulatedDriver.execute` on ``/execute``,
:meth:`SimulatedDriver.cancel` on ``/cancel`` and :meth:`SimulatedDriver.tick` from its
control timer, and publishes what ``tick`` returns. Times are node-clock seconds;
trajectory time runs ``time_scale`` times faster.

:class:`DriverSnapshot` is what the node persists (its ``state_file`` parameter) so that a
driver restarted after a crash comes back idle with the probes at their last published
positions instead of at home (see docs/robustness.md, "Faults").
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from probe_common.execution import ExecutionPhase, ExecutionState
from probe_driver.errors import DriverConfigError, PlanRejectedError
from probe_driver.plan_records import DriverPlan, DriverState
from probe_driver.segments import MotionSample
from probe_driver.stages import check_stages
from probe_driver.status import DriverStatus, rejected_status, running_status, step_label
from probe_driver.trajectory import Trajectory, static_sample
from probe_driver.validation import prepare_execution
from probe_driver_sim.disturbances import DisturbanceEvent, Disturbances


class Tick(NamedTuple):
    """One control tick: the sample to publish, the status, and lines worth logging.

    Attributes
    ----------
    sample : MotionSample
        Unbatched (tips (4, 3) [µm], ...).
    status : DriverStatus
    has_object : bool
        False until an object was placed (the node then does not publish its pose).
    events : tuple of str
        Step starts and the end of a plan, for the log.
    disturbances : tuple of DisturbanceEvent
        Disturbances that fired this tick (empty without a disturbance profile).
    """

    sample: MotionSample
    status: DriverStatus
    has_object: bool
    events: tuple[str, ...]
    disturbances: tuple[DisturbanceEvent, ...] = ()


class PreparedPlan(NamedTuple):
    """A plan checked by :meth:`SimulatedDriver.check`, ready for :meth:`SimulatedDriver.start`.

    Attributes
    ----------
    plan : DriverPlan
    state : DriverState
        The stages' state it was checked against (it must still hold to start).
    trajectory : Trajectory or None
        None when the plan is refused.
    reason : str
        Why it is refused ("" when not).
    """

    plan: DriverPlan
    state: DriverState
    trajectory: Trajectory | None
    reason: str


#: Status message of a driver started without a usable state file.
STARTED_MESSAGE = "started: idle at home, no plan, no object held"

#: ``format`` of a state file (:meth:`DriverSnapshot.to_json`).
SNAPSHOT_FORMAT = "probe-driver-state/1"


@dataclass(frozen=True, eq=False)
class DriverSnapshot:
    """The last published tips and status, persisted so a restart knows where the probes are.

    Attributes
    ----------
    tips_world : ndarray, shape (4, 3)
        Tips of the last published sample, world [µm].
    state : ExecutionState
        Execution state at that sample (``EXECUTING`` means a plan was interrupted if this is
        the last snapshot a crashed process wrote).
    plan_id : str
    step_index : int
        -1 during the approach or when no plan ran.
    step_count : int
    """

    tips_world: np.ndarray
    state: ExecutionState
    plan_id: str = ""
    step_index: int = -1
    step_count: int = 0

    @classmethod
    def from_tick(cls, tick: Tick) -> DriverSnapshot:
        """The snapshot of a published tick (its sample's tips and its status)."""
        st = tick.status
        return cls(tick.sample.tips_world, st.state, st.plan_id, st.step_index, st.step_count)

    def same_as(self, other: DriverSnapshot | None) -> bool:
        """True when ``other`` holds exactly the same tips and status (nothing to rewrite)."""
        return (
            other is not None
            and np.array_equal(self.tips_world, other.tips_world)
            and (self.state, self.plan_id, self.step_index, self.step_count)
            == (other.state, other.plan_id, other.step_index, other.step_count)
        )

    def to_json(self) -> str:
        """One JSON object: ``format``, ``tips_world_um`` (4 × 3), ``state`` (name), ..."""
        return json.dumps(
            {
                "format": SNAPSHOT_FORMAT,
                "tips_world_um": np.asarray(self.tips_world, dtype=float).tolist(),
                "state": self.state.name,
                "plan_id": self.plan_id,
                "step_index": int(self.step_index),
                "step_count": int(self.step_count),
            }
        )

    @classmethod
    def from_json(cls, text: str, stages) -> DriverSnapshot:
        """Parse and check a state file against the stages.

        Raises
        ------
        DriverConfigError
            Not JSON, wrong format, tips not a finite (4, 3) array, a tip outside its stage
            box, an unknown state. The message names the bad value.
        """
        stages = check_stages(stages)
        try:
            doc = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise DriverConfigError(f"state file is not JSON ({exc})") from None
        if not isinstance(doc, dict) or doc.get("format") != SNAPSHOT_FORMAT:
            got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
            raise DriverConfigError(f"state file format must be {SNAPSHOT_FORMAT!r}, got {got!r}")
        try:
            tips = np.array(doc["tips_world_um"], dtype=float)
            state = ExecutionState[str(doc["state"])]
            plan_id = str(doc.get("plan_id", ""))
            step_index = int(doc.get("step_index", -1))
            step_count = int(doc.get("step_count", 0))
        except (KeyError, TypeError, ValueError) as exc:
            raise DriverConfigError(f"state file lacks or mangles a field: {exc!r}") from None
        if tips.shape != (len(stages), 3) or not np.all(np.isfinite(tips)):
            raise DriverConfigError(
                f"state file tips_world_um must be 4 × 3 finite numbers, got {tips.tolist()}"
            )
        for s, tip in zip(stages, tips, strict=True):
            if np.any(tip < s.stage_min) or np.any(tip > s.stage_max):
                raise DriverConfigError(
                    f"state file puts probe {s.id} at {tip.tolist()} µm, outside its "
                    f"stage [{s.stage_min.tolist()}, {s.stage_max.tolist()}]"
                )
        return cls(tips, state, plan_id, step_index, step_count)


def restart_message(snapshot: DriverSnapshot, source: str) -> str:
    """Status message of a driver restored from ``snapshot`` (read from ``source``).

    Says that the driver restarted, that it holds no plan and no object, where the probes
    are, and which plan (and step) was abandoned if the last snapshot was mid-plan.
    """
    base = (
        f"restarted: idle, no plan, no object held; probes at their last recorded "
        f"positions ({source})"
    )
    if snapshot.state != ExecutionState.EXECUTING:
        return f"{base}; last state {snapshot.state.name}"
    where = (
        "during the approach"
        if snapshot.step_index < 0
        else f"in {step_label(snapshot.step_index, snapshot.step_count)}"
    )
    return f"{base}; plan {snapshot.plan_id!r} was interrupted {where} and is abandoned"


class SimulatedDriver:
    """Four simulated XYZ stages executing one plan at a time.

    Parameters
    ----------
    stages : sequence of Probe, length 4
    home_tips_world : array_like, shape (4, 3)
        Start-up tip positions, world [µm] (see :func:`~probe_driver.stages.home_tips_world`;
        a restarted node passes the tips of its :class:`DriverSnapshot`).
    control_period : float
        Control period [s] (validation samples trajectories at this period).
    time_scale : float
        Trajectory seconds per node-clock second.
    status_message : str
        Message of the initial ``IDLE`` status (:data:`STARTED_MESSAGE`, or
        :func:`restart_message` after a restart).
    disturbances : Disturbances, optional
        The disturbance model of a non-``ideal`` profile. None (``ideal``): samples are
        exactly the trajectory's. With one, every sample is disturbed (what really
        happens: tips, the object's true pose), the held state carries the true pose so a
        plan made from the measured pose is accepted with a re-seat
        (:func:`~probe_driver.trajectory.reseated_state`), and a part lost fails the
        execution with the reason.
    """

    def __init__(
        self,
        stages,
        home_tips_world,
        control_period: float,
        time_scale: float = 1.0,
        *,
        status_message: str = STARTED_MESSAGE,
        disturbances: Disturbances | None = None,
    ):
        self.stages = check_stages(stages)
        self.control_period = float(control_period)
        self.time_scale = float(time_scale)
        # Start-up never assumes a held object: whatever held it before a restart is unknown.
        self._state = DriverState(np.asarray(home_tips_world, dtype=float))
        self._status = DriverStatus(ExecutionState.IDLE, message=status_message)
        self._plan: DriverPlan | None = None
        self._trajectory: Trajectory | None = None
        self._t_start = 0.0
        self._tau = 0.0
        self._reported_step = -2
        self._disturbances = disturbances

    @property
    def disturbances(self) -> Disturbances | None:
        return self._disturbances

    def _held(self, state: DriverState) -> DriverState:
        """``state`` with the true pose and the re-seat limits when disturbed and holding."""
        dist = self._disturbances
        if dist is None or not state.holding or dist.true_orientation is None:
            return state
        return replace(
            state,
            true_position=dist.true_position,
            true_orientation=dist.true_orientation,
            reseat_angle=math.radians(dist.profile.reseat_max_deg),
            reseat_distance=dist.profile.reseat_max_um,
        )

    @property
    def state(self) -> DriverState:
        """What the stages hold now (as of the last tick)."""
        return self._state

    @property
    def status(self) -> DriverStatus:
        return self._status

    @property
    def executing(self) -> bool:
        return self._trajectory is not None

    @property
    def trajectory(self) -> Trajectory | None:
        """The running trajectory, or None."""
        return self._trajectory

    def execute(self, plan: DriverPlan, now: float) -> DriverStatus:
        """Check ``plan`` and start it at node time ``now`` [s], or refuse it without moving.

        :meth:`check` then :meth:`start` in one call (the node runs :meth:`check` off its
        control thread instead).

        Returns
        -------
        DriverStatus
            ``EXECUTING``, or ``REJECTED`` with the reasons. A plan arriving while another
            runs is rejected and the running one continues (its status is unchanged).
        """
        return self.start(self.check(plan, self._state), now)

    def check(self, plan: DriverPlan, state: DriverState) -> PreparedPlan:
        """Validate ``plan`` from ``state`` and build its trajectory; changes nothing.

        Pure (it reads only ``plan``, ``state`` and the stages), so it may run on another
        thread while the control loop ticks; :meth:`start` then takes the result.

        Parameters
        ----------
        plan : DriverPlan
        state : DriverState
            What the stages held when the plan arrived (:attr:`state`).
        """
        if self._trajectory is not None:
            return PreparedPlan(plan, state, None, f"plan {self._plan.plan_id!r} is executing")
        try:
            trajectory = prepare_execution(plan, self.stages, state, self.control_period)
        except PlanRejectedError as exc:
            return PreparedPlan(plan, state, None, str(exc))
        return PreparedPlan(plan, state, trajectory, "")

    def start(self, prepared: PreparedPlan, now: float) -> DriverStatus:
        """Start a plan checked by :meth:`check` at node time ``now`` [s], or refuse it.

        Refused (and nothing moves) when the check failed, when a plan runs, or when the
        stages no longer hold the state the plan was checked against.
        """
        plan = prepared.plan
        reason = prepared.reason
        if not reason and self._trajectory is not None:
            reason = f"plan {self._plan.plan_id!r} is executing"
        if not reason and prepared.state is not self._state:
            reason = "the stages moved while the plan was being checked"
        if reason:
            status = rejected_status(plan.plan_id, len(plan.steps), reason)
            if self._trajectory is None:  # a running plan keeps its status
                self._status = status
            return status
        self._plan, self._trajectory = plan, prepared.trajectory
        self._t_start, self._tau, self._reported_step = float(now), 0.0, -2
        if self._disturbances is not None:
            if not prepared.state.holding:
                self._disturbances.new_object()
            elif prepared.trajectory.segments[0].phase == "reseat":
                self._disturbances.rebase(plan.start_orientation, plan.start_position)
        self._status = self._running_status(0.0)
        return self._status

    def refuse(self, plan_id: str, step_count: int, reason: str) -> DriverStatus:
        """Reject a plan that could not even be read (the running plan, if any, goes on)."""
        status = rejected_status(plan_id, step_count, reason)
        if self._trajectory is None:
            self._status = status
        return status

    def move_stages(self, tips_world) -> None:
        """The stages moved under a joint command while no plan runs (the controller
        interface, docs/driver.md "Joint trajectories"): they are at ``tips_world``
        (4, 3) [µm] and hold no object (the joint command knows none).

        Raises
        ------
        RuntimeError
            While a plan runs (the node refuses joint commands then).
        """
        if self._trajectory is not None:
            raise RuntimeError("the stages follow a plan")
        self._state = DriverState(np.array(tips_world, dtype=float).reshape(-1, 3))

    def cancel(self, now: float) -> DriverStatus | None:
        """Stop where the stages are (the last ticked sample); None if nothing runs.

        The object stays held if the probes held it at that instant.
        """
        if self._trajectory is None:
            return None
        progress = self._trajectory.progress_at(self._tau)
        self._state = self._held(self._trajectory.state_at(self._tau))
        where = step_label(progress.step_index, self._trajectory.step_count)
        self._status = replace(
            self._running_status(self._tau),
            state=ExecutionState.CANCELLED,
            phase=ExecutionPhase.NONE,
            message=f"cancelled in {where} ({progress.phase}) at t = {self._tau:.3f} s",
        )
        self._trajectory = None
        return self._status

    def fail(self, message: str) -> DriverStatus:
        """Stop on an internal error where the stages are; status FAILED with ``message``."""
        if self._trajectory is not None:
            self._state = self._trajectory.state_at(self._tau)
            self._status = replace(
                self._running_status(self._tau),
                state=ExecutionState.FAILED,
                phase=ExecutionPhase.NONE,
                message=message,
            )
            self._trajectory = None
        else:
            self._status = replace(self._status, state=ExecutionState.FAILED, message=message)
        return self._status

    def tick(self, now: float) -> Tick:
        """Advance to node time ``now`` [s]; return what to publish."""
        events: list[str] = []
        trajectory = self._trajectory
        dist = self._disturbances
        fired: list[DisturbanceEvent] = []
        if trajectory is None:
            sample = static_sample(self._state)
            if dist is not None:
                sample, fired = dist.apply(
                    sample, plan=None, trajectory=None, tau=0.0, dtau=0.0, grasp=self._state.grasp
                )
        else:
            tau_before = min(self._tau, trajectory.duration)
            # never run backwards, even if the clock does
            self._tau = max(self._tau, (float(now) - self._t_start) * self.time_scale)
            tau = min(self._tau, trajectory.duration)
            sample = trajectory.sample(tau)
            if dist is not None:
                grasp = trajectory.segments[trajectory.segment_at(tau)].grasp
                sample, fired = dist.apply(
                    sample,
                    plan=self._plan,
                    trajectory=trajectory,
                    tau=tau,
                    dtau=tau - tau_before,
                    grasp=grasp,
                )
                events += [e.message for e in fired]
                lost = next((e for e in fired if e.lost), None)
                if lost is not None:
                    return self._lose(trajectory, tau, sample, lost, events, fired)
            events += self._step_events(trajectory, tau)
            if self._tau >= trajectory.duration:
                self._state = self._held(trajectory.state_at(trajectory.duration))
                self._status = replace(
                    self._running_status(trajectory.duration),
                    state=ExecutionState.SUCCEEDED,
                    phase=ExecutionPhase.NONE,
                    message=f"plan {trajectory.plan_id!r} finished "
                    f"({trajectory.duration:.3f} s of motion)",
                )
                self._trajectory = None
                events.append(self._status.message)
            else:
                self._state = self._held(trajectory.state_at(tau))
                self._status = self._running_status(tau)
        return Tick(
            sample,
            self._status,
            self._state.object_position is not None,
            tuple(events),
            tuple(fired),
        )

    def _lose(self, trajectory, tau, sample, lost, events, fired) -> Tick:
        """The part is lost: stop, hold nothing, fail with the reason."""
        nominal = trajectory.state_at(tau)
        # The part lies where it fell; the next plan approaches it afresh.
        self._state = DriverState(
            nominal.tips_world, sample.object_position, sample.object_orientation, None
        )
        self._disturbances.new_object()
        self._status = replace(
            self._running_status(tau),
            state=ExecutionState.FAILED,
            phase=ExecutionPhase.NONE,
            message=lost.message,
        )
        self._trajectory = None
        return Tick(sample, self._status, True, tuple(events), tuple(fired))

    def _running_status(self, tau: float) -> DriverStatus:
        return running_status(self._plan, self._trajectory, tau)

    def _step_events(self, trajectory: Trajectory, tau: float) -> list[str]:
        current = trajectory.progress_at(tau).step_index
        events = []
        if self._reported_step == -2:
            events.append(
                f"plan {trajectory.plan_id!r}: {trajectory.step_count} steps, "
                f"{trajectory.duration:.3f} s of motion"
                + (
                    ", approaching the start grasp first"
                    if trajectory.segments[0].step_index < 0
                    else ""
                )
            )
            self._reported_step = -1
        for i in range(self._reported_step + 1, current + 1):
            kind = self._plan.steps[i].kind.name.lower()
            events.append(
                f"plan {trajectory.plan_id!r}: {step_label(i, trajectory.step_count, kind)} started"
            )
        self._reported_step = max(self._reported_step, current)
        return events
