"""A recorded run as arrays, and what the review asks of them: poses, steps and roles at a time.

The run's plan is read once, by the planner's typed reader
(:func:`probe_planner.core.plan.plan_from_dict`): :attr:`RunRecording.plan` is a
:class:`~probe_planner.core.plan.Plan`; the document as recorded is kept beside it
(:attr:`RunRecording.plan_document`) only to be shown verbatim. The timeline's axis is in
:mod:`probe_cell.review.timeline`.

Pure Python (mcap + mcap_ros2 decoder, numpy, scipy): no rclpy, so a recording can be
reviewed on any machine.

Frames: ROS messages carry metres (REP 103); the review works in µm like the planner.
Tip positions and the object pose are in the world frame; the object geometry (mesh or
contact hull) is in the object frame O and is placed with the recorded object pose
(``x_world = R x_object + c``). Quaternions are [x, y, z, w]. Times are seconds from the
first sample, on the clock the recording names (:func:`clock_description`).

"At time t" means the last sample at or before t (a zero-order hold, as a status display
shows the last message received): the review never shows a pose that was not recorded.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.layout import PLAN_METADATA, RUN_METADATA, Source
from probe_cell.mcap_io.reader import iter_decoded_messages, read_metadata
from probe_cell.scene import SceneModel
from probe_common.execution import execution_state_name
from probe_common.stamps import stamp_ns_or
from probe_common.units import UM_PER_M
from probe_planner.core.plan import GaitStep, Plan, RotateStep, Step, plan_from_dict

__all__ = [
    "HEALTH_LEVEL_NAMES",
    "ROLE_COLOURS",
    "ROLE_NAMES",
    "RunRecording",
    "StepSegment",
    "clock_description",
    "contact_ids_at",
    "format_force_un",
    "gait_forces_un",
    "health_strip",
    "held_indices",
    "load_recording",
    "nearest_indices",
    "pose_at",
    "probe_roles",
    "run_outcome",
    "status_at",
    "step_label",
    "step_segments",
]

STATE_EXECUTING = 1
STATE_SUCCEEDED = 2

#: How :class:`probe_cell.scene.ProbeRole` values read in the review, and their colours
#: (the page draws the probe cones and the timeline's role rows in them; probes keep their
#: own colours for tips, labels, friction cones and forces).
ROLE_NAMES = ("idle", "holding", "attaching / detaching")
ROLE_COLOURS = ("#c7c7c7", "#455a64", "#e377c2")


@dataclass(frozen=True)
class RunRecording:
    """The arrays of one recorded run, times relative to the first sample.

    Attributes
    ----------
    t0_ns : int
        Time origin [ns since the epoch of the recording's clock].
    tip_time_s : ndarray, shape (N,)
        Sample times of ``/tip_poses`` [s] (header stamps).
    tips_world_um : ndarray, shape (N, 4, 3)
        Probe tip positions, probes 1..4, world frame [µm].
    object_time_s : ndarray, shape (M,)
        Sample times of ``/object_pose`` [s].
    object_position_um : ndarray, shape (M, 3)
        Origin of the object frame O, world [µm].
    object_quat : ndarray, shape (M, 4)
        Object → world orientation, [x, y, z, w].
    status_time_s : ndarray, shape (K,)
    status_state : ndarray of int, shape (K,)
        ``ExecutionStatus.state``.
    status_step : ndarray of int, shape (K,)
        ``ExecutionStatus.step_index`` (0-based, -1: none).
    plan : Plan or None
        The run's plan, if one was recorded and reads as ``probe-plan/1``.
    run : dict of str to str
        The ``probe_cell.run`` metadata record ({} if absent).
    topic_counts : dict of str to int
        Messages per topic in the recording.
    status_progress : ndarray, shape (K,)
        ``ExecutionStatus.step_progress`` (0..1).
    plan_document : dict or None
        The plan's JSON document as recorded (shown on the page as it is), if any.
    health_time_s : ndarray, shape (H,)
        Times of the ``/diagnostics`` reports [s] (header stamps).
    health_level : ndarray of int, shape (H,)
        The cell's health from then on: the worst level (0 OK, 1 WARN, 2 ERROR, 3 STALE)
        of the latest status of every component reported so far (:func:`health_strip`).
    health_detail : tuple of str, length H
        Who is at that level and why, for people (:func:`health_strip`): ``"OK: 5
        components"`` or ``"WARN: probe_driver_sim: control loop: jitter 3.1 ms"``.
    """

    t0_ns: int
    tip_time_s: np.ndarray
    tips_world_um: np.ndarray
    object_time_s: np.ndarray
    object_position_um: np.ndarray
    object_quat: np.ndarray
    status_time_s: np.ndarray
    status_state: np.ndarray
    status_step: np.ndarray
    plan: Plan | None
    run: dict[str, str] = field(default_factory=dict)
    topic_counts: dict[str, int] = field(default_factory=dict)
    status_progress: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plan_document: dict | None = None
    health_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    health_level: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    health_detail: tuple[str, ...] = ()

    @property
    def end_s(self) -> float:
        """Time of the last sample of any stream [s]."""
        return float(
            max(
                self.tip_time_s.max(initial=0.0),
                self.object_time_s.max(initial=0.0),
                self.status_time_s.max(initial=0.0),
            )
        )

    @property
    def object_name(self) -> str:
        """The plan's object name, else the run metadata's, else ``"run"``."""
        name = self.plan.object_name if self.plan is not None else ""
        return name or self.run.get("object") or "run"


def _parse_plan(text: str) -> dict | None:
    if not text:
        return None
    try:
        plan = json.loads(text)
    except json.JSONDecodeError:
        return None
    return plan if isinstance(plan, dict) else None


def _plan_record(document: dict | None) -> Plan | None:
    """The typed plan of a recorded document; None if it does not read as ``probe-plan/1``
    (the review then shows the poses without the plan's roles, steps and probes)."""
    if document is None:
        return None
    try:
        return plan_from_dict(document)
    except (ValueError, TypeError, AttributeError):  # InvalidRequestError is a ValueError
        return None


def load_recording(
    source: Source,
    *,
    tip_topic: str = "/tip_poses",
    object_topic: str = "/object_pose",
    status_topic: str = "/execution_status",
    plan_topic: str = "/execute",
    health_topic: str = "/diagnostics",
) -> RunRecording:
    """Read a recording into arrays (decoding with the ``mcap_ros2`` decoder).

    Parameters
    ----------
    source : path, bytes or IO[bytes]
        A complete MCAP recording.
    tip_topic, object_topic, status_topic, plan_topic, health_topic : str
        Topic names of the tip poses (PoseArray, 4 poses), object pose (PoseStamped),
        execution status, plans and health (DiagnosticArray).

    Returns
    -------
    RunRecording

    Raises
    ------
    RecordingError
        If the file is unreadable, or holds neither tip poses nor object poses.
    """
    tips_t: list[int] = []
    tips: list[list[list[float]]] = []
    obj_t: list[int] = []
    obj: list[list[float]] = []
    st_t: list[int] = []
    st: list[tuple[int, int, float]] = []
    plan_texts: list[str] = []
    health: list[tuple[int, str, int, str]] = []
    counts: dict[str, int] = {}
    for record, msg in iter_decoded_messages(source):
        counts[record.topic] = counts.get(record.topic, 0) + 1
        if record.topic == tip_topic:
            if len(msg.poses) != 4:
                continue  # not a four-probe sample; the contract says probes 1..4
            tips_t.append(stamp_ns_or(msg, record.log_time_ns))
            tips.append([[p.position.x, p.position.y, p.position.z] for p in msg.poses])
        elif record.topic == object_topic:
            obj_t.append(stamp_ns_or(msg, record.log_time_ns))
            p, q = msg.pose.position, msg.pose.orientation
            obj.append([p.x, p.y, p.z, q.x, q.y, q.z, q.w])
        elif record.topic == status_topic:
            st_t.append(stamp_ns_or(msg, record.log_time_ns))
            st.append((int(msg.state), int(msg.step_index), float(msg.step_progress)))
        elif record.topic == plan_topic:
            plan_texts.append(getattr(msg, "plan_json", ""))
        elif record.topic == health_topic:
            stamp = stamp_ns_or(msg, record.log_time_ns)
            health += [(stamp, s.name, _level(s.level), s.message) for s in msg.status]
    if not tips and not obj:
        raise RecordingError(
            f"the recording has no {tip_topic} (PoseArray) nor {object_topic} (PoseStamped) "
            f"messages to review; topics present: {sorted(counts)}"
        )
    meta = read_metadata(source)
    run = next((data for name, data in meta if name == RUN_METADATA), {})
    plan_candidates = [data.get("plan_json", "") for name, data in meta if name == PLAN_METADATA]
    plan = None
    # The last plan sent for execution is the one the motion shows.
    for text in [*reversed(plan_texts), *reversed(plan_candidates), run.get("plan", "")]:
        plan = _parse_plan(text)
        if plan is not None:
            break
    t0 = min(tips_t + obj_t + st_t)

    def rel(ts: list[int]) -> np.ndarray:
        return (np.asarray(ts, dtype=np.int64) - t0) / 1e9

    tip_order = np.argsort(np.asarray(tips_t, dtype=np.int64), kind="stable")
    obj_order = np.argsort(np.asarray(obj_t, dtype=np.int64), kind="stable")
    st_order = np.argsort(np.asarray(st_t, dtype=np.int64), kind="stable")
    obj_arr = np.asarray(obj, dtype=float).reshape(-1, 7)[obj_order]
    # An unset (all-zero) quaternion would stop the review; show it as the identity.
    unset = np.linalg.norm(obj_arr[:, 3:], axis=1) == 0
    obj_arr[unset, 3:] = [0.0, 0.0, 0.0, 1.0]
    st_arr = np.asarray(st, dtype=float).reshape(-1, 3)[st_order]
    health.sort(key=lambda h: h[0])
    health_t, health_level, health_detail = health_strip(health, detail=True)
    return RunRecording(
        t0_ns=int(t0),
        tip_time_s=rel(tips_t)[tip_order],
        tips_world_um=np.asarray(tips, dtype=float).reshape(-1, 4, 3)[tip_order] * UM_PER_M,
        object_time_s=rel(obj_t)[obj_order],
        object_position_um=obj_arr[:, :3] * UM_PER_M,
        object_quat=obj_arr[:, 3:],
        status_time_s=rel(st_t)[st_order],
        status_state=st_arr[:, 0].astype(np.int64),
        status_step=st_arr[:, 1].astype(np.int64),
        plan=_plan_record(plan),
        run=dict(run),
        topic_counts=counts,
        status_progress=st_arr[:, 2],
        plan_document=plan,
        health_time_s=rel(health_t),
        health_level=health_level,
        health_detail=tuple(health_detail),
    )


#: ``diagnostic_msgs/DiagnosticStatus`` level names (OK, WARN, ERROR, STALE).
HEALTH_LEVEL_NAMES = ("OK", "WARN", "ERROR", "STALE")


def _level(value) -> int:
    """A DiagnosticStatus level (a byte: ``b'\\x01'`` from some readers) as an int."""
    return value[0] if isinstance(value, bytes | bytearray) else int(value)


def health_strip(reports, *, detail: bool = False):
    """The cell's health over time from ``/diagnostics`` statuses.

    Parameters
    ----------
    reports : sequence of (int, str, int) or (int, str, int, str)
        (stamp [ns], status name, level[, message]) in stamp order.
    detail : bool
        Also say, at each time, which components are at the worst level and why.

    Returns
    -------
    times : list of int
        The distinct report stamps [ns].
    levels : ndarray of int, shape (len(times),)
        From each time on: the worst level of the latest status of every component seen
        so far (a component keeps its last level until it reports again).
    details : list of str, len(times)
        With ``detail``: ``"OK: 5 components"``, or the level and every component at it
        with its message (``"WARN: probe_driver_sim: control loop: jitter 3.1 ms"``).
    """
    latest: dict[str, tuple[int, str]] = {}
    times: list[int] = []
    levels: list[int] = []
    details: list[str] = []
    for stamp, name, level, *message in reports:
        latest[name] = (level, message[0] if message else "")
        worst = max(v for v, _ in latest.values())
        if times and times[-1] == stamp:
            levels[-1] = worst
        else:
            times.append(stamp)
            levels.append(worst)
            details.append("")
        if detail:
            label = HEALTH_LEVEL_NAMES[min(worst, len(HEALTH_LEVEL_NAMES) - 1)]
            if worst == 0:
                details[-1] = f"{label}: {len(latest)} component{'s' * (len(latest) != 1)}"
            else:
                who = [f"{n}: {m}" if m else n for n, (v, m) in latest.items() if v == worst]
                details[-1] = f"{label}: " + "; ".join(who)
    if detail:
        return times, np.asarray(levels, dtype=np.int64), details
    return times, np.asarray(levels, dtype=np.int64)


def clock_description(run: dict[str, str]) -> str:
    """Which clock the recording's stamps are on, for a person.

    Reads the ``clock`` key of the ``probe_cell.run`` metadata record (``"sim"``: the
    driver's simulated time, published on ``/clock``; ``"system"``: the wall clock).
    """
    clock = run.get("clock")
    if clock is None:
        return "system clock (recording has no clock record)"
    if clock == "sim":
        return "sim time (/clock of the driver)"
    if clock == "system":
        return "system clock"
    return f"unknown clock {clock!r}"


# -- samples at a time -----------------------------------------------------------------------


def held_indices(times_s: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Index of the last sample at or before each time (the first sample for earlier times).

    Parameters
    ----------
    times_s : ndarray, shape (N,), N ≥ 1
        Sorted sample times [s].
    at_s : ndarray, shape (F,)
        Query times [s].

    Returns
    -------
    ndarray of int, shape (F,)
    """
    times_s = np.asarray(times_s, dtype=float)
    if times_s.size == 0:
        raise ValueError("no samples to hold")
    idx = np.searchsorted(times_s, np.asarray(at_s, dtype=float), side="right") - 1
    return np.clip(idx, 0, times_s.size - 1)


def nearest_indices(times_s: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    """Index of the sample nearest to each time (ties to the earlier one)."""
    idx = np.clip(np.searchsorted(times_s, at_s), 1, max(times_s.size - 1, 1))
    left = np.maximum(idx - 1, 0)
    right = np.minimum(idx, times_s.size - 1)
    closer_left = np.abs(at_s - times_s[left]) <= np.abs(times_s[right] - at_s)
    return np.where(closer_left, left, right)


def pose_at(rec: RunRecording, at_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The recorded object pose at each time (last sample at or before it).

    Parameters
    ----------
    rec : RunRecording
    at_s : ndarray, shape (F,)
        Times [s].

    Returns
    -------
    position_um : ndarray, shape (F, 3)
        Origin of O, world [µm].
    quat : ndarray, shape (F, 4)
        Object → world [x, y, z, w].

    Raises
    ------
    ValueError
        If the recording has no object pose.
    """
    idx = held_indices(rec.object_time_s, at_s)
    return rec.object_position_um[idx], rec.object_quat[idx]


def status_at(rec: RunRecording, at_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The execution status at each time: ``(state, step_index, step_progress)``, each (F,).

    Before the first status (or without any), the state is idle (0) and the step -1.
    """
    at_s = np.asarray(at_s, dtype=float)
    if rec.status_time_s.size == 0:
        return (
            np.zeros(at_s.size, np.int64),
            np.full(at_s.size, -1, np.int64),
            np.zeros(at_s.size),
        )
    idx = held_indices(rec.status_time_s, at_s)
    before = at_s < rec.status_time_s[0]
    state = np.where(before, 0, rec.status_state[idx])
    step = np.where(before, -1, rec.status_step[idx])
    progress = rec.status_progress[idx] if rec.status_progress.size else np.zeros(at_s.size)
    return state, step, np.where(before, 0.0, progress)


def probe_roles(model: SceneModel, state: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Role of each probe (:class:`probe_cell.scene.ProbeRole` values) at each frame.

    The rule is :meth:`SceneModel.roles` (the ``/scene`` markers use it too); a run that
    succeeded holds its last grasp.

    Parameters
    ----------
    model : SceneModel
    state, step : ndarray of int, shape (F,)
        Execution state and 0-based step index per frame (:func:`status_at`).

    Returns
    -------
    ndarray of int, shape (F, 4)
    """
    finished = np.asarray(state) == STATE_SUCCEEDED
    pairs = np.stack([np.asarray(step, np.int64), finished.astype(np.int64)], axis=1)
    unique, inverse = np.unique(pairs.reshape(-1, 2), axis=0, return_inverse=True)
    table = np.array([model.roles(int(s), bool(f)) for s, f in unique]).reshape(-1, 4)
    return table[inverse.reshape(-1)].reshape(-1, 4)


def contact_ids_at(model: SceneModel, state: np.ndarray, step: np.ndarray) -> np.ndarray:
    """The contact id each probe is at or goes to (0: none) at each frame, shape (F, 4).

    During a gait the probe that attaches shows its new contact and the one that detaches
    its old one; the holding probes keep theirs.
    """
    step = np.asarray(step, np.int64)
    finished = np.asarray(state) == STATE_SUCCEEDED
    n = len(model.step_kinds)
    if n == 0:
        return np.broadcast_to(model.start_grasp, (step.size, 4)).copy()
    # grasp during step s: max(before, after) (a gait changes an entry from or to 0).
    during = np.max(model.step_grasps, axis=1)  # (S, 4)
    table = np.vstack([during, model.start_grasp[None, :], model.step_grasps[-1, 1][None, :]])
    row = np.where((step >= 0) & (step < n), step, n)
    row = np.where(finished, n + 1, row)
    return table[row]


# -- steps -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class StepSegment:
    """One executed step: ``[start_s, end_s]`` of plan step ``index`` (0-based) of ``kind``."""

    index: int
    kind: str
    start_s: float
    end_s: float

    @property
    def number(self) -> int:
        """The step's number as a person reads it (1-based)."""
        return self.index + 1


def step_segments(rec: RunRecording) -> list[StepSegment]:
    """Time intervals of the executed steps, from the ``/execution_status`` samples.

    A step runs from its first ``EXECUTING`` status to the next status that reports
    something else (the next step, or the end of execution); the last sample bounds a step
    that nothing follows.
    """
    if rec.status_time_s.size == 0:
        return []
    executing = (rec.status_state == STATE_EXECUTING) & (rec.status_step >= 0)
    key = np.where(executing, rec.status_step, -1)
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    ends = np.r_[starts[1:], key.size - 1]
    steps = rec.plan.steps if rec.plan is not None else ()
    segments = []
    for s, e in zip(starts, ends, strict=True):
        index = int(key[s])
        if index < 0:
            continue
        kind = steps[index].kind.value if index < len(steps) else "?"
        segments.append(
            StepSegment(index, kind, float(rec.status_time_s[s]), float(rec.status_time_s[e]))
        )
    return segments


def step_label(number: int, step: Step) -> str:
    """A short label of a plan step: ``"3 rot 23°"``, ``"4 gait"``, ``"5 translate"``.

    Parameters
    ----------
    number : int
        The step's 1-based number.
    step : RotateStep, GaitStep or TranslateStep
        The plan's step (a rotation's ``angle`` in rad).
    """
    if isinstance(step, RotateStep):
        return f"{number} rot {math.degrees(abs(float(step.angle))):.0f}°"
    return f"{number} {step.kind.value}"


def run_outcome(rec: RunRecording) -> str:
    """How the run ended, from its last ``/execution_status``: ``"succeeded"``, ``"cancelled
    in step 4"``, ``"still executing (recording ended)"``, ... or ``"no status recorded"``."""
    if rec.status_state.size == 0:
        return "no status recorded"
    state, step = int(rec.status_state[-1]), int(rec.status_step[-1])
    name = execution_state_name(state, unknown=f"state {state}")
    if state == STATE_EXECUTING:
        return "still executing (recording ended)"
    return f"{name} in step {step + 1}" if name in ("cancelled", "failed") and step >= 0 else name


def gait_forces_un(plan: Plan | None) -> np.ndarray:
    """The force set-points of every step, per probe, on the object, world frame [µN].

    Parameters
    ----------
    plan : Plan or None
        Gait steps carry ``forces`` (one per probe, or None); other steps none.

    Returns
    -------
    ndarray, shape (S, 4, 3)
        NaN where a step has no set-point for a probe (rotations, translations, and the
        probes of a gait without one).
    """
    steps = plan.steps if plan is not None else ()
    out = np.full((len(steps), 4, 3), np.nan)
    for i, step in enumerate(steps):
        if not isinstance(step, GaitStep):
            continue
        for k, force in enumerate(step.forces[:4]):
            if force is not None:
                out[i, k] = np.asarray(force, dtype=float)
    return out


def format_force_un(force_un: Sequence[float] | np.ndarray | None) -> str:
    """``"0.412 µN (0.120, -0.330, 0.200)"``, or ``"–"`` for no force (None or NaN)."""
    if force_un is None:
        return "–"
    f = np.asarray(force_un, dtype=float)
    if f.shape != (3,) or not np.all(np.isfinite(f)):
        return "–"
    return f"{np.linalg.norm(f):.3f} µN ({f[0]:.3f}, {f[1]:.3f}, {f[2]:.3f})"


def orientation_series(rec: RunRecording) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Per object sample: angle from the start [rad], unwrapped roll-pitch-yaw (extrinsic
    xyz) [rad], shape (M, 3), and the angle to the goal [rad] (None without a goal)."""
    rot = Rotation.from_quat(rec.object_quat)
    from_start = (rot[0].inv() * rot).magnitude()
    rpy = np.unwrap(rot.as_euler("xyz"), axis=0)
    to_goal = None
    if rec.plan is not None:
        goal = Rotation.from_quat(rec.plan.goal_orientation)
        to_goal = (goal.inv() * rot).magnitude()
    return from_start, rpy, to_goal
