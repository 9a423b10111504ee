"""Executing a plan on stages driven by a joint trajectory controller (pure; no ROS).

:class:`TrajectoryBridge` is what ``probe-trajectory-bridge`` does between its messages
(docs/driver.md, "Real stages"). A plan is checked exactly as the simulator checks it
(:func:`~probe_driver.validation.prepare_execution`: every validation, the stage
boxes, the probe–probe interlock) against what the stages hold now: the tips read on
``/joint_states``, and the object held since the last plan that ended holding it. The
plan's motion is sent as one :class:`~probe_driver.joint_trajectory.JointPoints`
command, to start at a given time; the statuses are the simulator's, computed from the
nominal trajectory at the time since that start (:func:`~probe_driver.status.running_status`),
and the feedback is watched:

- **path tolerance**: a measured tip farther than ``path_tolerance_um`` from where the
  trajectory has it (at the feedback's own stamp) fails the plan and stops the stages;
- **goal tolerance**: after the nominal end, the plan succeeds once every measured tip is
  within ``goal_tolerance_um`` of the last point, and fails if that has not happened
  ``goal_time_s`` later;
- **cancel** stops the stages (an empty trajectory: the controller holds where it is) and
  keeps holding the object if the probes held it at that instant, as the simulator does.

Times are seconds on one clock (the node's: sim time under ``/clock``); tips µm.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from probe_common.execution import ExecutionPhase, ExecutionState
from probe_common.probes import N_PROBES
from probe_driver.errors import PlanRejectedError
from probe_driver.joint_trajectory import JointPoints, joint_points_from_trajectory
from probe_driver.plan_records import DriverPlan, DriverState
from probe_driver.stages import check_stages
from probe_driver.status import DriverStatus, rejected_status, running_status, step_label
from probe_driver.trajectory import Trajectory
from probe_driver.validation import prepare_execution

__all__ = ["BridgeCommand", "BridgeTolerances", "TrajectoryBridge"]


@dataclass(frozen=True)
class BridgeTolerances:
    """How closely the stages must follow [µm] and how long the goal may take [s]."""

    path_tolerance_um: float = 50.0
    goal_tolerance_um: float = 1.0
    goal_time_s: float = 5.0

    def __post_init__(self) -> None:
        for name in ("path_tolerance_um", "goal_tolerance_um", "goal_time_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class BridgeCommand:
    """What to send to the controller: ``points`` to start at ``start_time`` [s], or
    ``points = None``: stop and hold where the stages are (an empty trajectory)."""

    points: JointPoints | None
    start_time: float = 0.0


class TrajectoryBridge:
    """One plan at a time on controller-driven stages (module docstring).

    Parameters
    ----------
    stages : sequence of Probe, length 4
        The cell's stages (limits, speeds; the probe layout file).
    point_period : float
        Largest time between two trajectory points [s].
    tolerances : BridgeTolerances
    lead_time : float
        The command starts this long after it is sent [s], so the controller has it
        before its first point is due.
    """

    def __init__(
        self, stages, point_period: float, tolerances: BridgeTolerances, lead_time: float = 0.1
    ) -> None:
        self.stages = check_stages(stages)
        self.point_period = float(point_period)
        self.tolerances = tolerances
        self.lead_time = float(lead_time)
        self._measured: np.ndarray | None = None
        self._held = DriverState(np.zeros((N_PROBES, 3)))
        self._plan: DriverPlan | None = None
        self._trajectory: Trajectory | None = None
        self._points: JointPoints | None = None
        self._start = 0.0
        self._status = DriverStatus(ExecutionState.IDLE, message="bridge started: no plan")

    # -- state --------------------------------------------------------------------------
    @property
    def status(self) -> DriverStatus:
        return self._status

    @property
    def executing(self) -> bool:
        return self._trajectory is not None

    @property
    def has_feedback(self) -> bool:
        return self._measured is not None

    @property
    def state(self) -> DriverState:
        """What the stages hold: the measured tips, and the object if one is held."""
        tips = self._held.tips_world if self._measured is None else self._measured
        return replace(self._held, tips_world=tips)

    def on_feedback(self, tips_world: np.ndarray, stamp: float) -> DriverStatus | None:
        """Measured tips (4, 3) [µm] at ``stamp`` [s]; a status when this ends the plan
        (path tolerance broken: FAILED, and the caller stops the stages)."""
        self._measured = np.asarray(tips_world, dtype=float).reshape(N_PROBES, 3)
        if self._trajectory is None or stamp < self._start:
            return None
        tau = min(stamp - self._start, self._trajectory.duration)
        nominal = self._trajectory.sample(tau).tips_world
        error = float(np.linalg.norm(self._measured - nominal, axis=1).max())
        if error > self.tolerances.path_tolerance_um:
            return self._end(
                ExecutionState.FAILED,
                tau,
                f"the stages left the path by {error:.1f} µm "
                f"(path tolerance {self.tolerances.path_tolerance_um:g} µm)",
            )
        return None

    # -- commands -----------------------------------------------------------------------
    def execute(self, plan: DriverPlan, now: float) -> tuple[DriverStatus, BridgeCommand | None]:
        """Check ``plan`` from what the stages hold and start it ``lead_time`` from ``now``.

        Returns the status (``EXECUTING`` or ``REJECTED`` with the reasons) and the command
        to send (None when refused; nothing moves then).
        """
        reason = ""
        if self._trajectory is not None:
            reason = f"plan {self._plan.plan_id!r} is executing"
        elif self._measured is None:
            reason = "no feedback from the stages yet (joint_states)"
        if not reason:
            try:
                trajectory = prepare_execution(plan, self.stages, self.state, self.point_period)
            except PlanRejectedError as exc:
                reason = str(exc)
        if reason:
            status = rejected_status(plan.plan_id, len(plan.steps), reason)
            if self._trajectory is None:
                self._status = status
            return status, None
        self._plan, self._trajectory = plan, trajectory
        self._points = joint_points_from_trajectory(trajectory, self.point_period)
        self._start = float(now) + self.lead_time
        self._status = running_status(plan, trajectory, 0.0)
        return self._status, BridgeCommand(self._points, self._start)

    def reschedule(self, start_time: float) -> None:
        """Start the running plan's command at ``start_time`` [s] instead (the node stamps
        the command when it is built, which takes a while for a long plan)."""
        if self._trajectory is not None:
            self._start = float(start_time)

    def tick(self, now: float) -> DriverStatus:
        """The status at ``now`` [s] (success once the goal is reached, or a timeout)."""
        if self._trajectory is None:
            return self._status
        tau = float(now) - self._start
        duration = self._trajectory.duration
        if tau < duration:
            self._status = running_status(self._plan, self._trajectory, max(tau, 0.0))
            return self._status
        final = self._points.positions[-1].reshape(N_PROBES, 3)
        error = float(np.linalg.norm(self._measured - final, axis=1).max())
        if error <= self.tolerances.goal_tolerance_um:
            return self._end(
                ExecutionState.SUCCEEDED,
                duration,
                f"plan {self._trajectory.plan_id!r} finished ({duration:.3f} s of motion)",
            )
        if tau > duration + self.tolerances.goal_time_s:
            return self._end(
                ExecutionState.FAILED,
                duration,
                f"the stages did not reach the goal: {error:.2f} µm off "
                f"{self.tolerances.goal_time_s:g} s after the end "
                f"(goal tolerance {self.tolerances.goal_tolerance_um:g} µm)",
            )
        self._status = running_status(self._plan, self._trajectory, duration - 1e-9)
        return self._status

    def cancel(self, now: float) -> DriverStatus | None:
        """Stop the running plan (the caller sends the stop); None if nothing runs."""
        if self._trajectory is None:
            return None
        tau = min(max(float(now) - self._start, 0.0), self._trajectory.duration)
        progress = self._trajectory.progress_at(tau)
        where = step_label(progress.step_index, self._trajectory.step_count)
        return self._end(
            ExecutionState.CANCELLED,
            tau,
            f"cancelled in {where} ({progress.phase}) at t = {tau:.3f} s",
        )

    def refuse(self, plan_id: str, reason: str) -> DriverStatus:
        """A plan that could not even be read (the running one, if any, goes on)."""
        status = rejected_status(plan_id, 0, reason)
        if self._trajectory is None:
            self._status = status
        return status

    def _end(self, state: ExecutionState, tau: float, message: str) -> DriverStatus:
        trajectory = self._trajectory
        held = trajectory.state_at(tau)
        # What the probes hold stays held (the object moved with them); nothing else.
        self._held = held if held.holding else DriverState(held.tips_world)
        self._status = replace(
            running_status(self._plan, trajectory, min(tau, trajectory.duration - 1e-9)),
            state=state,
            phase=ExecutionPhase.NONE,
            message=message,
        )
        if state == ExecutionState.SUCCEEDED:
            self._status = replace(self._status, step_progress=1.0, progress=1.0)
        self._trajectory = self._plan = self._points = None
        return self._status
