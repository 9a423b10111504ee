"""Plan acceptance off the driver's process: a child process reads and checks plans.

Accepting a plan means deserialising the ``/execute`` message, converting it, validating
it and building its trajectory (:func:`~probe_driver.validation.prepare_execution`,
the probe-probe interlock included): 0.2 s of CPU for the demo plan, seconds for plans of
hundreds of steps. In the driver's process that work stalls the control loop whatever
thread runs it: ``deserialize_message`` is C that holds the GIL for the whole message, and
a CPU-bound Python thread holds the GIL whenever the OS preempts it, which on a loaded
machine is for tens of milliseconds. So :class:`PlanAcceptor` hands the raw bytes and the
stages' state to a one-worker process pool (``forkserver``, this module preloaded, the
worker niced so that the control loop wins the CPU), and gets back the plan and its
trajectory as plain Python values (:func:`to_plain`: pickled numpy arrays cost a GIL-held
reconstructor call each, thousands for a long plan; lists of floats do not), which the
node's checker thread turns back into records.

Where no process can be started, plans are checked in the calling thread (the stall comes
back; the node logs why once).
"""

from __future__ import annotations

import dataclasses
import enum
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, NamedTuple

import numpy as np
from probe_msgs.msg import ManipulationPlan
from rclpy.serialization import deserialize_message

from probe_common.probes import Probe
from probe_common.steps import StepKind
from probe_driver.conversions import clip_plan_id, driver_plan_from_msg
from probe_driver.errors import PlanRejectedError
from probe_driver.plan_records import DriverPlan, DriverState, PlanStep
from probe_driver.profiles import TrapezoidProfile
from probe_driver.segments import LinearSegment, RotateSegment
from probe_driver.stages import check_stages
from probe_driver.trajectory import Trajectory
from probe_driver.validation import prepare_execution

__all__ = ["Accepted", "PlanAcceptor", "check_serialized", "from_plain", "to_plain"]

#: Classes :func:`from_plain` may rebuild (nothing else can come out of a worker).
_CLASSES = {
    cls.__name__: cls
    for cls in (
        DriverPlan,
        PlanStep,
        DriverState,
        Trajectory,
        LinearSegment,
        RotateSegment,
        TrapezoidProfile,
        StepKind,
        Probe,
    )
}


def to_plain(obj: Any) -> Any:
    """The driver's records (plans, states, trajectories, stages) → tuples, lists, scalars.

    Arrays become ``("a", dtype, shape, values)``, dataclasses ``("d", name, {field: ...})``
    (fields set by ``__post_init__`` are left out and recomputed), tuples ``("t", [...])``
    and enums ``("e", name, value)``.
    """
    if isinstance(obj, np.ndarray):
        return ("a", obj.dtype.str, obj.shape, obj.ravel().tolist())
    if isinstance(obj, enum.Enum):
        return ("e", type(obj).__name__, obj.value)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        values = {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
        return ("d", type(obj).__name__, values)
    if isinstance(obj, tuple):
        return ("t", [to_plain(x) for x in obj])
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def from_plain(value: Any) -> Any:
    """Inverse of :func:`to_plain` (only the classes of :data:`_CLASSES`)."""
    if not isinstance(value, tuple):
        return value
    tag = value[0]
    if tag == "a":
        _, dtype, shape, values = value
        return np.array(values, dtype=np.dtype(dtype)).reshape(shape)
    if tag == "t":
        return tuple(from_plain(x) for x in value[1])
    if tag == "e":
        return _CLASSES[value[1]](value[2])
    if tag == "d":
        cls = _CLASSES[value[1]]
        return cls(**{k: from_plain(v) for k, v in value[2].items()})
    raise ValueError(f"not a plain record: {value[:1]!r}")


class Accepted(NamedTuple):
    """What checking one plan message gave.

    Attributes
    ----------
    plan_id : str
        Clipped for statuses (``""`` if unreadable).
    step_count : int
    plan : DriverPlan or None
        None when the message cannot be read as a plan.
    trajectory : Trajectory or None
        None when the plan is refused.
    reason : str
        Why it is refused ("" when not).
    """

    plan_id: str
    step_count: int
    plan: DriverPlan | None
    trajectory: Trajectory | None
    reason: str


_STAGES: tuple | None = None


def _init_worker(stages_plain: Any) -> None:
    global _STAGES
    _STAGES = from_plain(stages_plain)
    # The control loop of the parent comes first: a driver run at real-time priority must
    # not hand it to a CPU-bound worker.
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        os.nice(10)
    except OSError:
        pass


def check_serialized(data: bytes, state: DriverState, stages, control_period: float):
    """Read and check one serialised ``ManipulationPlan`` (CDR) against ``state``.

    Returns
    -------
    Accepted
    """
    msg = deserialize_message(data, ManipulationPlan)
    plan_id, n_steps = clip_plan_id(msg.plan_id), len(msg.steps)
    try:
        plan = driver_plan_from_msg(msg)
    except PlanRejectedError as exc:
        return Accepted(plan_id, n_steps, None, None, str(exc))
    try:
        trajectory = prepare_execution(plan, stages, state, control_period)
    except PlanRejectedError as exc:
        return Accepted(plan_id, n_steps, plan, None, str(exc))
    return Accepted(plan_id, n_steps, plan, trajectory, "")


def _check_in_worker(data: bytes, state_plain: Any, control_period: float) -> tuple:
    result = check_serialized(data, from_plain(state_plain), _STAGES, control_period)
    return (
        result.plan_id,
        result.step_count,
        None if result.plan is None else to_plain(result.plan),
        None if result.trajectory is None else to_plain(result.trajectory),
        result.reason,
    )


def _warm_up() -> bool:
    """Import what the checks need (run once in a new worker)."""
    import probe_msgs.msg  # noqa: F401
    import rclpy.serialization  # noqa: F401

    import probe_driver.conversions
    import probe_driver.validation  # noqa: F401

    return True


class PlanAcceptor:
    """Reads and checks plan messages in a child process (see the module docstring).

    Parameters
    ----------
    stages : sequence of Probe, length 4
    control_period : float
        Sampling period of the trajectory checks [s].
    in_process : bool
        Check in the calling thread instead (no child process).
    """

    def __init__(self, stages, control_period: float, *, in_process: bool = False) -> None:
        self._stages = check_stages(stages)
        self._period = float(control_period)
        self._pool: ProcessPoolExecutor | None = None
        #: Why plans are checked in-process ("" while a child process does it).
        self.fallback_reason = "requested" if in_process else ""
        if not in_process:
            try:
                context = multiprocessing.get_context("forkserver")
                context.set_forkserver_preload([__name__])
                self._pool = ProcessPoolExecutor(
                    max_workers=1,
                    mp_context=context,
                    initializer=_init_worker,
                    initargs=(to_plain(self._stages),),
                )
                self._pool.submit(_warm_up)  # start the worker now, not with the first plan
            except (OSError, ValueError, RuntimeError) as exc:
                self._pool = None
                self.fallback_reason = f"{type(exc).__name__}: {exc}"

    def check(self, data: bytes, state: DriverState) -> Accepted:
        """Read and check one plan message from ``state`` (blocks the calling thread)."""
        if self._pool is not None:
            try:
                future = self._pool.submit(
                    _check_in_worker, bytes(data), to_plain(state), self._period
                )
                plan_id, n_steps, plan, trajectory, reason = future.result()
                return Accepted(plan_id, n_steps, from_plain(plan), from_plain(trajectory), reason)
            except BrokenProcessPool as exc:  # the worker died (OOM killer...): carry on
                self._pool = None
                self.fallback_reason = f"the plan-checking process died ({exc})"
        return check_serialized(data, state, self._stages, self._period)

    def shutdown(self) -> None:
        if self._pool is not None:
            # wait=True: a pool left running until interpreter exit races
            # concurrent.futures' own atexit hook, which then writes to the manager
            # thread's already closed wake-up pipe ("Bad file descriptor" on stderr, seen in
            # probe-cell's output). Pending checks are cancelled; a running one is bounded.
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
