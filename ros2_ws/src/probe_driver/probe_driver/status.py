"""What every executor of a plan reports on ``execution_status`` (no ROS).

The simulator (:mod:`probe_driver_sim.driver`) and ``probe-trajectory-bridge``
(:mod:`probe_driver.bridge`) report the same statuses: :class:`DriverStatus` (the fields of
``probe_msgs/msg/ExecutionStatus``), :func:`running_status` (the step, the approach or a
re-seat, and the progress, from the nominal trajectory) and :func:`step_label` (how people
read a step). The message conversion is
:func:`probe_driver.conversions.status_msg_from_status`.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

from probe_common.execution import ExecutionPhase, ExecutionState
from probe_driver.plan_records import DriverPlan
from probe_driver.trajectory import Trajectory

__all__ = [
    "DriverStatus",
    "PlanDeliveries",
    "received_status",
    "rejected_status",
    "running_status",
    "step_label",
]


@dataclass(frozen=True)
class DriverStatus:
    """What ``/execution_status`` reports (see ExecutionStatus.msg).

    ``step_index`` is 0-based (an index into the plan's steps, -1 before the first step);
    every text a person reads numbers steps from 1 (:func:`step_label`).
    """

    state: ExecutionState
    plan_id: str = ""
    step_index: int = -1
    step_count: int = 0
    step_progress: float = 0.0
    progress: float = 0.0
    message: str = ""
    phase: ExecutionPhase = ExecutionPhase.NONE


def step_label(step_index: int, step_count: int, kind: str = "") -> str:
    """How people read a step: ``"step 3 of 10 (gait)"`` for index 2 (1-based), or
    ``"the approach"`` for index -1."""
    if step_index < 0:
        return "the approach"
    return f"step {step_index + 1} of {step_count}" + (f" ({kind})" if kind else "")


def running_status(plan: DriverPlan, trajectory: Trajectory, tau: float) -> DriverStatus:
    """The ``EXECUTING`` status of ``plan`` at trajectory time ``tau`` [s]: the step (or
    the approach, or a re-seat) and the progress, as every executor of a plan reports it."""
    progress = trajectory.progress_at(tau)
    i, n = progress.step_index, trajectory.step_count
    approach = i < 0
    reseat = approach and progress.phase == "reseat"
    return DriverStatus(
        ExecutionState.EXECUTING,
        trajectory.plan_id,
        i,
        n,
        progress.step_progress,
        progress.progress,
        "re-seating the grasp on the plan's start"
        if reseat
        else "approaching the start grasp"
        if approach
        else step_label(i, n, plan.steps[i].kind.name.lower()),
        ExecutionPhase.APPROACH if approach else ExecutionPhase.STEP,
    )


def received_status(plan_id: str) -> DriverStatus:
    """The ``IDLE`` status that names a plan received and being checked (nothing moves
    yet): ``plan 'x' received: checking it``. It tells the sender the plan arrived."""
    return DriverStatus(
        ExecutionState.IDLE, plan_id, message=f"plan {plan_id!r} received: checking it"
    )


def rejected_status(plan_id: str, step_count: int, reason: str) -> DriverStatus:
    """The ``REJECTED`` status of a refused plan: ``plan 'x' rejected: <reason>``."""
    return DriverStatus(
        ExecutionState.REJECTED,
        plan_id,
        step_count=step_count,
        message=f"plan {plan_id!r} rejected: {reason}",
    )


class PlanDeliveries:
    """The plan ids an executor of plans has taken: ``/execute`` is idempotent by plan id.

    The executive publishes a plan again until a status names it (a message sent before
    the publisher matched a just-started driver is lost, and DDS does not say so). A
    repeat of a plan that is being checked, runs, or ran must not start it twice nor be
    refused ("plan X is being checked" would end the goal that sent it), so an executor
    :meth:`take` s every plan it receives and drops a repeat. A plan that was refused is
    :meth:`release` d: its repeat is refused again, with the reason, for a sender that
    missed the first refusal. Plan ids are unique per plan (the planner's UUIDs).

    Parameters
    ----------
    capacity : int
        Ids remembered (the oldest is forgotten first): far more than the plans of one goal.
    """

    def __init__(self, capacity: int = 64) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity!r}")
        self._ids: OrderedDict[str, None] = OrderedDict()
        self._capacity = capacity

    def take(self, plan_id: str) -> bool:
        """True for a plan id not taken before (now taken); False for a repeat.

        An empty id (a hand-written message) is never a repeat.
        """
        if not plan_id:
            return True
        if plan_id in self._ids:
            return False
        self._ids[plan_id] = None
        while len(self._ids) > self._capacity:
            self._ids.popitem(last=False)
        return True

    def release(self, plan_id: str) -> None:
        """Forget ``plan_id`` (it was refused: a repeat is checked, and refused, again)."""
        self._ids.pop(plan_id, None)
