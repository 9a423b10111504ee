"""The closed loop in a review: planned vs measured orientation, replans, disturbances.

A recording of a live run (``probe-cell --profile ... [--closed-loop]``) holds the camera's
``/object_pose_measured``, the driver's ``/disturbances`` (JSON) and every plan sent on
``/execute`` (the first, then one per replan). From them, :func:`load_closed_loop` gives
over time the deviation of the measured orientation from the plan that was running (the
executive's own test, :func:`probe_executive.core.plan_deviation`, against the step the
status named), the same for the driver's ground truth (``/object_pose``), and the
measured error to the goal. This module only loads them: the figure
(``closed_loop.png``, :func:`probe_cell.review.figures.render_closed_loop`) and the page's
table (:func:`probe_cell.review.page.closed_loop_table`) are drawn where the review's other
figures and HTML are. Times in seconds from the recording's first sample, as the rest of
the review.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from probe_cell.mcap_io.layout import Source
from probe_cell.mcap_io.reader import iter_decoded_messages
from probe_cell.review.data import RunRecording
from probe_common.stamps import NS_PER_S, stamp_ns_or
from probe_executive.core import plan_deviation

MEASURED_TOPIC = "/object_pose_measured"
DISTURBANCE_TOPIC = "/disturbances"


@dataclass(frozen=True)
class StepView:
    """What :func:`plan_deviation` reads of a plan step (world frame, rad)."""

    kind: int
    angle: float
    axis_world: np.ndarray
    orientation_before: np.ndarray


@dataclass(frozen=True)
class PlanView:
    """A plan as sent on ``/execute``: its id, when, and its orientations."""

    plan_id: str
    time_s: float
    start_orientation: np.ndarray
    goal_orientation: np.ndarray
    steps: tuple[StepView, ...]


@dataclass(frozen=True)
class ClosedLoopSeries:
    """The closed-loop figures of one recording.

    Attributes
    ----------
    measured_time_s : ndarray, shape (L,)
        Stamps of the measurements (when the image was taken) [s].
    measured_deviation : ndarray, shape (L,)
        Measured orientation vs the running plan near its current step [rad] (NaN: no plan).
    measured_to_goal : ndarray, shape (L,)
        Measured orientation vs the last plan's goal [rad].
    true_time_s : ndarray, shape (M,)
    true_deviation : ndarray, shape (M,)
        The ground truth vs the running plan [rad].
    plans : tuple of PlanView
        In the order sent; every one after the first is a replan.
    disturbances : tuple of (float, str)
        Time [s] and message of each disturbance that fired.
    """

    measured_time_s: np.ndarray
    measured_deviation: np.ndarray
    measured_to_goal: np.ndarray
    true_time_s: np.ndarray
    true_deviation: np.ndarray
    plans: tuple[PlanView, ...]
    disturbances: tuple[tuple[float, str], ...]

    @property
    def replan_times_s(self) -> list[float]:
        return [p.time_s for p in self.plans[1:]]


def _quat(q) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w], dtype=float)


def _plan_view(msg, time_s: float) -> PlanView:
    steps = tuple(
        StepView(
            int(s.kind),
            float(s.angle),
            np.array([s.axis.x, s.axis.y, s.axis.z], dtype=float),
            _quat(s.orientation_before),
        )
        for s in msg.steps
    )
    return PlanView(
        msg.plan_id, time_s, _quat(msg.start.orientation), _quat(msg.goal.orientation), steps
    )


def _stamp_s(msg, t0_ns: int, fallback_ns: int) -> float:
    """The message's stamp (its log time when unset) in seconds after ``t0_ns``."""
    return (stamp_ns_or(msg, fallback_ns) - t0_ns) / NS_PER_S


def load_closed_loop(source: Source, rec: RunRecording) -> ClosedLoopSeries | None:
    """The closed-loop series of a recording, or None when it holds no measurements."""
    if not rec.topic_counts.get(MEASURED_TOPIC):
        return None
    t0 = rec.t0_ns
    plans: list[PlanView] = []
    statuses: list[tuple[float, str, int]] = []
    measured: list[tuple[float, np.ndarray]] = []
    disturbances: list[tuple[float, str]] = []
    for record, msg in iter_decoded_messages(source):
        topic = record.topic
        if topic == "/execute":
            plans.append(_plan_view(msg, _stamp_s(msg, t0, record.log_time_ns)))
        elif topic == "/execution_status":
            statuses.append(
                (_stamp_s(msg, t0, record.log_time_ns), msg.plan_id, int(msg.step_index))
            )
        elif topic == MEASURED_TOPIC:
            measured.append(
                (_stamp_s(msg, t0, record.log_time_ns), _quat(msg.pose.pose.orientation))
            )
        elif topic == DISTURBANCE_TOPIC:
            try:
                doc = json.loads(msg.data)
                when = (int(doc.get("stamp_ns", record.log_time_ns)) - t0) / 1e9
                disturbances.append((when, str(doc.get("message", msg.data))))
            except (ValueError, TypeError, AttributeError):
                disturbances.append(((record.log_time_ns - t0) / 1e9, str(msg.data)))
    plans.sort(key=lambda p: p.time_s)
    statuses.sort(key=lambda s: s[0])
    measured.sort(key=lambda m: m[0])
    by_id = {p.plan_id: p for p in plans}
    status_t = np.array([s[0] for s in statuses])

    def deviation(times: np.ndarray, quats: np.ndarray) -> np.ndarray:
        out = np.full(len(times), np.nan)
        if not len(status_t):
            return out
        idx = np.searchsorted(status_t, times, side="right") - 1
        for j, (i, q) in enumerate(zip(idx, quats, strict=True)):
            if i < 0:
                continue
            _, plan_id, step = statuses[i]
            plan = by_id.get(plan_id)
            if plan is not None:
                out[j] = plan_deviation(plan, step, q)
        return out

    m_t = np.array([m[0] for m in measured])
    m_q = np.array([m[1] for m in measured]).reshape(-1, 4)
    goal = plans[-1].goal_orientation if plans else None
    to_goal = (
        (Rotation.from_quat(goal).inv() * Rotation.from_quat(m_q)).magnitude()
        if goal is not None and len(m_q)
        else np.full(len(m_t), np.nan)
    )
    return ClosedLoopSeries(
        m_t,
        deviation(m_t, m_q),
        to_goal,
        rec.object_time_s,
        deviation(rec.object_time_s, rec.object_quat),
        tuple(plans),
        tuple(sorted(disturbances)),
    )
