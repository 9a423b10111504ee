"""The simulator's health for ``/diagnostics`` (pure; docs/driver.md, "Health").

The driver reports two statuses, the control loop and the stages; the camera one
(:func:`camera_health`). Thresholds (``T`` = control period):

- control loop: ERROR ``control loop stalled`` when no tick came for more than
  :data:`STALL_PERIODS` periods or the largest gap of the last seconds exceeds that; WARN
  when the largest gap exceeds :data:`GAP_WARN_PERIODS` periods (the "No stall" bound);
- stages: ERROR when a tip is outside its stage box or the following error (the real tips
  against the commanded ones: disturbances, calibration) exceeds
  :data:`FOLLOWING_ERROR_UM` [1]; WARN above [0], or with a tip closer than
  :data:`LIMIT_MARGIN_WARN_UM` to a limit, or when the last plan was refused or failed.
"""

from __future__ import annotations

import numpy as np

from probe_common.execution import ExecutionState
from probe_common.health import HealthStatus, Level, TickMeter, level_from_thresholds

__all__ = [
    "CAMERA_STALE_S",
    "FOLLOWING_ERROR_UM",
    "GAP_WARN_PERIODS",
    "LIMIT_MARGIN_WARN_UM",
    "STALL_PERIODS",
    "camera_health",
    "control_loop_health",
    "limit_margin_um",
    "stages_health",
]

#: WARN above this largest gap between control ticks [control periods].
GAP_WARN_PERIODS = 2.0
#: ERROR (stalled) above this gap, or this long without a tick [control periods].
STALL_PERIODS = 5.0
#: Following error thresholds (WARN, ERROR) [µm].
FOLLOWING_ERROR_UM = (2.0, 10.0)
#: WARN when a tip is closer than this to a stage limit [µm].
LIMIT_MARGIN_WARN_UM = 10.0


def limit_margin_um(tips_world: np.ndarray, stages) -> float:
    """Smallest distance of a tip to its stage box's faces [µm]; negative outside.

    Parameters
    ----------
    tips_world : ndarray, shape (4, 3) [µm]
    stages : sequence of Probe, length 4
    """
    tips = np.asarray(tips_world, dtype=float)
    lo = np.array([s.stage_min for s in stages])
    hi = np.array([s.stage_max for s in stages])
    return float(np.minimum(tips - lo, hi - tips).min())


def control_loop_health(
    name: str, hardware_id: str, meter: TickMeter, now: float, period: float, rate: float
) -> HealthStatus:
    """The control loop's status from its tick times (``now`` on the meter's clock) [s]."""
    s = meter.summary(now)
    gap_periods = s["max_gap"] / period
    level = level_from_thresholds(gap_periods, GAP_WARN_PERIODS, STALL_PERIODS)
    if meter.count == 0:
        level, message = Level.STALE, "no control tick yet"
    elif level == Level.ERROR:
        message = (
            f"control loop stalled: no tick for {s['age'] * 1e3:.0f} ms"
            if (s["age"] / period > STALL_PERIODS)
            else f"control loop stalled: a gap of {gap_periods:.1f} periods"
        )
    elif level == Level.WARN:
        message = f"control loop late: a gap of {gap_periods:.1f} periods"
    else:
        message = f"{1 / s['period']:.0f} Hz" if s["period"] > 0 else "running"
    return HealthStatus.of(
        name,
        hardware_id,
        level,
        message,
        {
            "rate_hz": rate,
            "period_ms": s["period"] * 1e3,
            "jitter_ms": s["jitter"] * 1e3,
            "max_gap_ms": s["max_gap"] * 1e3,
            "max_gap_periods": gap_periods,
            "since_last_tick_ms": s["age"] * 1e3,
            "ticks": meter.count,
        },
    )


def stages_health(
    name: str,
    hardware_id: str,
    *,
    following_error_um: float,
    margin_um: float,
    status,
    interlock: str,
    lifecycle: str = "active",
) -> HealthStatus:
    """The stages' status: following error, limits, interlock and the plan in hand.

    Parameters
    ----------
    following_error_um : float
        Largest distance of a real tip to its commanded position over the last window [µm].
    margin_um : float
        :func:`limit_margin_um` of the last sample [µm].
    status : DriverStatus
        The driver's status now.
    interlock : str
        What the probe–probe interlock does, for the figures.
    lifecycle : str
        The node's lifecycle state label.
    """
    warn_fe, error_fe = FOLLOWING_ERROR_UM
    level = level_from_thresholds(following_error_um, warn_fe, error_fe)
    state = ExecutionState(status.state)
    problems = []
    if level != Level.OK:
        problems.append(f"following error {following_error_um:.2f} µm")
    if margin_um < 0:
        level = Level.ERROR
        problems.append(f"a tip is {-margin_um:.1f} µm beyond its stage limit")
    elif margin_um < LIMIT_MARGIN_WARN_UM:
        level = max(level, Level.WARN)
        problems.append(f"a tip is {margin_um:.1f} µm from its stage limit")
    if state in (ExecutionState.REJECTED, ExecutionState.FAILED):
        level = max(level, Level.WARN)
        problems.append(f"last plan {state.label}: {status.message}")
    if lifecycle != "active":
        level = max(level, Level.WARN)
        problems.append(f"{lifecycle}: plans are refused")
    if problems:
        message = "; ".join(problems)
    elif state == ExecutionState.EXECUTING:
        message = f"executing plan {status.plan_id!r}"
    else:
        message = f"{state.label}, holding position"
    return HealthStatus.of(
        name,
        hardware_id,
        level,
        message,
        {
            "lifecycle": lifecycle,
            "state": state.label,
            "plan_id": status.plan_id,
            "step": f"{status.step_index + 1}/{status.step_count}" if status.step_count else "",
            "progress": status.progress,
            "following_error_um": following_error_um,
            "limit_margin_um": margin_um,
            "interlock": interlock,
        },
    )


#: The camera is STALE after this long without a measurement [s, wall clock].
CAMERA_STALE_S = 1.0


def camera_health(
    name: str,
    hardware_id: str,
    *,
    meter: TickMeter,
    now: float,
    wall_age: float,
    latency: float,
    nominal_rate: float,
    nominal_latency: float,
) -> HealthStatus:
    """The camera's status (docs/driver.md, "Health").

    STALE when no measurement went out for :data:`CAMERA_STALE_S` of wall time (its input,
    the driver's ``object_pose``, stopped or never came); WARN when the rate is below half
    the nominal one or the latency exceeds the nominal latency by more than three frame
    periods.

    Parameters
    ----------
    meter : TickMeter
        Times of the measurements on the node clock [s].
    now : float
        Node clock now [s].
    wall_age : float
        Wall time since the last measurement [s] (``inf`` before the first).
    latency : float
        Node-clock time from the last measured image to its publication [s].
    nominal_rate, nominal_latency : float
        The profile's rate [Hz] and latency [s].
    """
    rate = meter.rate()
    values = {
        "rate_hz": rate,
        "nominal_rate_hz": nominal_rate,
        "latency_ms": latency * 1e3,
        "nominal_latency_ms": nominal_latency * 1e3,
        "since_last_measurement_s": wall_age,
        "measurements": meter.count,
    }
    if wall_age > CAMERA_STALE_S:
        what = (
            "no measurement yet" if meter.count == 0 else (f"no measurement for {wall_age:.1f} s")
        )
        return HealthStatus.of(name, hardware_id, Level.STALE, f"{what} (no object pose?)", values)
    problems = []
    if rate < 0.5 * nominal_rate:
        problems.append(f"rate {rate:.1f} Hz, below half of {nominal_rate:g} Hz")
    if latency > nominal_latency + 3.0 / nominal_rate:
        problems.append(f"latency {latency * 1e3:.0f} ms")
    if problems:
        return HealthStatus.of(name, hardware_id, Level.WARN, "; ".join(problems), values)
    return HealthStatus.of(
        name, hardware_id, Level.OK, f"{rate:.0f} Hz, latency {latency * 1e3:.0f} ms", values
    )
