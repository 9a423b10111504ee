"""The closed-loop cell in one thread, without DDS: planner, driver, camera and executive.

The same core objects the nodes run — :class:`~probe_planner.core.planner.Planner`,
:class:`~probe_driver_sim.driver.SimulatedDriver` with its
:class:`~probe_driver_sim.disturbances.Disturbances`, the camera's
:class:`~probe_driver_sim.vision.VisionModel` and :class:`~probe_driver_sim.vision.DelayLine`,
and the :class:`~probe_executive.core.Executive` — stepped on one simulated clock at the
driver's control period, with plans crossing through the same message conversions as over
``/plan`` and ``/execute``. Planning takes no simulated time (the stages hold still
meanwhile; in a cell it takes ~0.1–1 s). Deterministic for a seed, and hundreds of times
faster than real time, so ``probe-bench closed-loop`` runs its dozens of runs in minutes.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from probe_common.execution import ExecutionState
from probe_common.probes import Probe
from probe_common.rotations import angle_between
from probe_driver.stages import home_tips_world
from probe_driver.status import DriverStatus
from probe_driver_sim.disturbances import DisturbanceProfile, Disturbances
from probe_driver_sim.driver import SimulatedDriver
from probe_driver_sim.vision import DelayLine, VisionModel
from probe_executive.core import (
    Cancel,
    Execute,
    Executive,
    ExecutiveSettings,
    Finish,
    Outcome,
    ReorientGoal,
    RequestPlan,
    Status,
)
from probe_planner.core.errors import PlannerError
from probe_planner.core.planner import Planner
from probe_planner.core.request import PlanRequest
from probe_tools.driver_plans import driver_plan_from_plan

_TERMINAL = {
    ExecutionState.SUCCEEDED,
    ExecutionState.CANCELLED,
    ExecutionState.REJECTED,
    ExecutionState.FAILED,
}


@dataclass(frozen=True)
class LoopResult:
    """One simulated run.

    Attributes
    ----------
    closed_loop : bool
    outcome : str
        ``succeeded`` / ``failed`` / ``cancelled`` (closed loop: the executive's; open
        loop: ``succeeded`` when the plan ran to its end).
    reason : str
    final_error : float
        True orientation error at the end (ground truth, not the camera) [rad].
    measured_error : float
        The executive's final (measured) error [rad]; NaN open loop.
    replans : int
    disturbances : tuple of str
        Messages of the disturbances that fired.
    recover_s : tuple of float
        For each slip followed by a replan: sim time from the slip to the replanned
        plan's start [s].
    sim_s : float
        Simulated time of the run [s].
    wall_s : float
        Wall time [s].
    """

    closed_loop: bool
    outcome: str
    reason: str
    final_error: float
    measured_error: float
    replans: int
    disturbances: tuple[str, ...]
    recover_s: tuple[float, ...]
    sim_s: float
    wall_s: float


def _status(st: DriverStatus, t: float) -> Status:
    return Status(
        int(st.state),
        st.plan_id,
        st.step_index,
        st.step_count,
        st.step_progress,
        st.progress,
        st.message,
        round(t * 1e9),
    )


@dataclass
class _Loop:
    planner: Planner
    stages: tuple[Probe, ...]
    plan_index: int = 0
    plans: dict = field(default_factory=dict)

    def plan(self, cmd: RequestPlan):
        """Plan as the planner node would, through the plan message to a DriverPlan."""
        request = PlanRequest(
            start_orientation=cmd.start_orientation,
            goal_orientation=cmd.goal_orientation,
            start_position=cmd.start_position,
            goal_position=cmd.start_position,
            start_grasp=cmd.start_grasp,
            regrasp=cmd.regrasp,
        )
        try:
            plan = self.planner.plan(request)
        except PlannerError as exc:
            return None, f"{exc.code}: {exc}"
        self.plan_index += 1
        driver_plan = driver_plan_from_plan(
            plan,
            f"run-{self.plan_index}",
            object_radius=self.planner.obj.radius,
            retract_distances=[s.retract_distance for s in self.stages],
        )
        self.plans[driver_plan.plan_id] = driver_plan
        return driver_plan, ""


def simulate(
    planner: Planner,
    stages,
    profile: DisturbanceProfile,
    goal: ReorientGoal,
    seed: int,
    *,
    closed_loop: bool = True,
    settings: ExecutiveSettings | None = None,
    control_period: float = 0.01,
    max_sim_s: float = 1800.0,
) -> LoopResult:
    """Run one reorientation, closed loop (the executive) or open loop (one plan).

    Parameters
    ----------
    planner : Planner
        For the goal's object.
    stages : sequence of Probe
    profile : DisturbanceProfile
    goal : ReorientGoal
    seed : int
        Seeds the driver's and the camera's generators (the same seed gives the same
        disturbances to the open and the closed loop until their paths part).
    closed_loop : bool
    settings : ExecutiveSettings, optional
    control_period : float
        [s] of sim time per tick.
    max_sim_s : float
        A run still going after this much sim time fails.
    """
    wall0 = time.perf_counter()
    settings = settings or ExecutiveSettings()
    driver_rng, vision_rng = np.random.default_rng(seed).spawn(2)
    disturbances = None if profile.is_ideal else Disturbances(profile, driver_rng)
    driver = SimulatedDriver(
        stages,
        home_tips_world(stages, (0.0, 0.0, 0.0), 1000.0),
        control_period,
        1.0,
        disturbances=disturbances,
    )
    camera = VisionModel(profile, vision_rng)
    delay = DelayLine(profile.vision_latency_s)
    loop = _Loop(planner, tuple(stages))
    executive = Executive(goal, settings)
    fired: list[tuple[float, str, bool]] = []  # (t, message, is a slip)
    executed: list[tuple[float, int]] = []  # (t, replan index) of each plan sent
    result = None
    t = 0.0
    current_plan = None
    last_sample = None

    def run(commands) -> None:
        nonlocal result, current_plan
        queue = list(commands)
        while queue:
            cmd = queue.pop(0)
            if isinstance(cmd, RequestPlan):
                plan, reason = loop.plan(cmd)
                current_plan = plan
                queue += executive.on_plan(plan, reason)
            elif isinstance(cmd, Execute):
                executed.append((t, len(executive.replans)))
                queue += executive.on_status(_status(driver.execute(current_plan, t), t))
            elif isinstance(cmd, Cancel):
                st = driver.cancel(t)
                if st is not None:
                    queue += executive.on_status(_status(st, t))
            elif isinstance(cmd, Finish):
                result = cmd.result

    if closed_loop:
        run(executive.start())
    else:
        plan, reason = loop.plan(
            RequestPlan(
                goal.object_name,
                goal.start_orientation,
                (0.0, 0.0, 0.0),
                goal.goal_orientation,
                None,
                0,
            )
        )
        if plan is None:
            return LoopResult(
                False,
                "failed",
                f"no plan: {reason}",
                math.nan,
                math.nan,
                0,
                (),
                (),
                0.0,
                time.perf_counter() - wall0,
            )
        driver.execute(plan, 0.0)
    vision_period = 1.0 / profile.vision_rate_hz
    next_vision = 0.0
    last_measured = -1
    open_status = None
    while t < max_sim_s:
        t += control_period
        tick = driver.tick(t)
        last_sample = tick.sample
        stamp = round(t * 1e9)
        for e in tick.disturbances:
            fired.append((t, e.message, True))
        if tick.has_object:
            delay.push(stamp, (tick.sample.object_position, tick.sample.object_orientation))
        if closed_loop:
            run(executive.on_status(_status(tick.status, t)))
            if result is None and t >= next_vision:
                next_vision += vision_period
                newest = delay.newest_before(stamp)
                if newest is not None and newest[0] > last_measured:
                    last_measured = newest[0]
                    m = camera.measure(newest[0], *newest[1])
                    run(executive.on_measurement(m.stamp_ns, m.position, m.orientation))
            if result is not None:
                break
        elif tick.status.state in _TERMINAL:
            open_status = tick.status
            break
    true_error = (
        float(angle_between(last_sample.object_orientation, goal.goal_orientation))
        if last_sample is not None
        else math.nan
    )
    recover = []
    starts = [te for te, n in executed if n > 0]
    for ts, _, _ in fired:
        later = [te for te in starts if te >= ts]
        if later:
            recover.append(later[0] - ts)
    messages = tuple(m for _, m, _ in fired)
    wall = time.perf_counter() - wall0
    if closed_loop:
        if result is None:
            return LoopResult(
                True,
                "failed",
                f"no result in {max_sim_s:g} s",
                true_error,
                math.nan,
                len(executive.replans),
                messages,
                tuple(recover),
                t,
                wall,
            )
        return LoopResult(
            True,
            result.outcome.value,
            result.reason,
            true_error,
            result.final_error,
            result.replans,
            messages,
            tuple(recover),
            t,
            wall,
        )
    st = open_status
    outcome = "succeeded" if st is not None and st.state == ExecutionState.SUCCEEDED else "failed"
    reason = (
        "" if outcome == "succeeded" else (st.message if st else f"not done in {max_sim_s:g} s")
    )
    return LoopResult(False, outcome, reason, true_error, math.nan, 0, messages, (), t, wall)


__all__ = ["LoopResult", "Outcome", "simulate"]
