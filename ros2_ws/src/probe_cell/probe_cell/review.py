"""Review of a recorded run: ``timeline.png``, ``animation.gif`` and a self-contained page.

Pure Python (mcap + mcap_ros2 decoder, numpy, scipy, matplotlib, Pillow, trimesh): no
rclpy, so a recording can be reviewed on any machine. Figures are drawn on Agg canvases
directly (no pyplot), so the review is headless and never changes the caller's backend.

Frames: ROS messages carry metres (REP 103); the review works in µm like the planner.
Tip positions and the object pose are in the world frame; the object geometry (mesh or
contact hull) is in the object frame O and is placed with the recorded object pose
(``x_world = R x_object + c``). Quaternions are [x, y, z, w].
"""

from __future__ import annotations

import argparse
import base64
import html
import json
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from PIL import Image
from scipy.spatial.transform import Rotation

from probe_cell.errors import RecordingError
from probe_cell.mcap_io import (
    PLAN_METADATA,
    RUN_METADATA,
    Source,
    iter_decoded_messages,
    read_metadata,
)
from probe_cell.scene import (
    PROBE_COLOURS,
    ObjectGeometry,
    cone_basis,
    execution_state_name,
    object_geometry,
)
from probe_planner.geometry_conversions import UM_PER_M

__all__ = [
    "ObjectGeometry",
    "ReviewFiles",
    "RunRecording",
    "frame_indices",
    "load_recording",
    "main",
    "object_geometry",
    "render_animation",
    "render_review",
    "render_timeline",
    "run_outcome",
    "step_segments",
]

STATE_EXECUTING = 1
KIND_COLOURS = {"rotate": "#4c72b0", "gait": "#dd8452", "translate": "#55a868"}
MESH_FACE = "#c8b27a"
MESH_EDGE = "#7a6a40"
MAX_GIF_BYTES = 3 * 1024 * 1024


@dataclass(frozen=True)
class RunRecording:
    """The arrays of one recorded run, times relative to the first sample.

    Attributes
    ----------
    t0_ns : int
        Time origin [ns since the Unix epoch].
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
        ``ExecutionStatus.step_index`` (-1: none).
    plan : dict or None
        The ``probe-plan/1`` document of the run, if recorded.
    run : dict of str to str
        The ``probe_cell.run`` metadata record ({} if absent).
    topic_counts : dict of str to int
        Messages per topic in the recording.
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
    plan: dict | None
    run: dict[str, str] = field(default_factory=dict)
    topic_counts: dict[str, int] = field(default_factory=dict)


def _stamp_ns(msg: Any, fallback_ns: int) -> int:
    stamp = msg.header.stamp
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return ns if ns > 0 else fallback_ns


def _parse_plan(text: str) -> dict | None:
    if not text:
        return None
    try:
        plan = json.loads(text)
    except json.JSONDecodeError:
        return None
    return plan if isinstance(plan, dict) else None


def load_recording(
    source: Source,
    *,
    tip_topic: str = "/tip_poses",
    object_topic: str = "/object_pose",
    status_topic: str = "/execution_status",
    plan_topic: str = "/execute",
) -> RunRecording:
    """Read a recording into arrays (decoding with the ``mcap_ros2`` decoder).

    Parameters
    ----------
    source : path, bytes or IO[bytes]
        A complete MCAP recording.
    tip_topic, object_topic, status_topic, plan_topic : str
        Topic names of the tip poses (PoseArray, 4 poses), object pose (PoseStamped),
        execution status and plans.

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
    st: list[tuple[int, int]] = []
    plan_texts: list[str] = []
    counts: dict[str, int] = {}
    for record, msg in iter_decoded_messages(source):
        counts[record.topic] = counts.get(record.topic, 0) + 1
        if record.topic == tip_topic:
            if len(msg.poses) != 4:
                continue  # not a four-probe sample; the contract says probes 1..4
            tips_t.append(_stamp_ns(msg, record.log_time_ns))
            tips.append([[p.position.x, p.position.y, p.position.z] for p in msg.poses])
        elif record.topic == object_topic:
            obj_t.append(_stamp_ns(msg, record.log_time_ns))
            p, q = msg.pose.position, msg.pose.orientation
            obj.append([p.x, p.y, p.z, q.x, q.y, q.z, q.w])
        elif record.topic == status_topic:
            st_t.append(_stamp_ns(msg, record.log_time_ns))
            st.append((int(msg.state), int(msg.step_index)))
        elif record.topic == plan_topic:
            plan_texts.append(msg.plan_json)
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
    all_t = tips_t + obj_t + st_t
    t0 = min(all_t)

    def rel(ts: list[int]) -> np.ndarray:
        return (np.asarray(ts, dtype=np.int64) - t0) / 1e9

    tip_order = np.argsort(np.asarray(tips_t, dtype=np.int64), kind="stable")
    obj_order = np.argsort(np.asarray(obj_t, dtype=np.int64), kind="stable")
    st_order = np.argsort(np.asarray(st_t, dtype=np.int64), kind="stable")
    obj_arr = np.asarray(obj, dtype=float).reshape(-1, 7)[obj_order]
    # An unset (all-zero) quaternion would stop the review; show it as the identity.
    unset = np.linalg.norm(obj_arr[:, 3:], axis=1) == 0
    obj_arr[unset, 3:] = [0.0, 0.0, 0.0, 1.0]
    st_arr = np.asarray(st, dtype=np.int64).reshape(-1, 2)[st_order]
    return RunRecording(
        t0_ns=int(t0),
        tip_time_s=rel(tips_t)[tip_order],
        tips_world_um=np.asarray(tips, dtype=float).reshape(-1, 4, 3)[tip_order] * UM_PER_M,
        object_time_s=rel(obj_t)[obj_order],
        object_position_um=obj_arr[:, :3] * UM_PER_M,
        object_quat=obj_arr[:, 3:],
        status_time_s=rel(st_t)[st_order],
        status_state=st_arr[:, 0],
        status_step=st_arr[:, 1],
        plan=plan,
        run=dict(run),
        topic_counts=counts,
    )


# -- step timeline ---------------------------------------------------------------------------


@dataclass(frozen=True)
class StepSegment:
    """One executed step: ``[start_s, end_s]`` of plan step ``index`` of ``kind``."""

    index: int
    kind: str
    start_s: float
    end_s: float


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
    steps = (rec.plan or {}).get("steps") or []
    segments = []
    for s, e in zip(starts, ends, strict=True):
        index = int(key[s])
        if index < 0:
            continue
        kind = str(steps[index].get("kind", "?")) if index < len(steps) else "?"
        segments.append(
            StepSegment(index, kind, float(rec.status_time_s[s]), float(rec.status_time_s[e]))
        )
    return segments


def _orientation_series(rec: RunRecording) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(angle from start [rad], unwrapped roll-pitch-yaw [rad] (M, 3), angle to goal or None)."""
    rot = Rotation.from_quat(rec.object_quat)
    from_start = (rot[0].inv() * rot).magnitude()
    rpy = np.unwrap(rot.as_euler("xyz"), axis=0)
    goal = ((rec.plan or {}).get("goal") or {}).get("orientation")
    to_goal = None
    if goal is not None and len(goal) == 4 and np.linalg.norm(goal) > 0:
        to_goal = (Rotation.from_quat(goal).inv() * rot).magnitude()
    return from_start, rpy, to_goal


def render_timeline(rec: RunRecording, path: str | os.PathLike) -> Path:
    """Plot tip X/Y/Z of the four probes and the object orientation over time.

    Step intervals from ``/execution_status`` are shaded by kind and labelled with their
    index. Written as PNG (1000 × 1200 px).

    Returns
    -------
    Path
        ``path``.
    """
    segments = step_segments(rec)
    fig = Figure(figsize=(10, 12), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(5, 1, sharex=True)
    for k, label in enumerate(("X", "Y", "Z")):
        ax = axes[k]
        for probe in range(4):
            ax.plot(
                rec.tip_time_s,
                rec.tips_world_um[:, probe, k],
                color=PROBE_COLOURS[probe],
                label=f"probe {probe + 1}",
                lw=1.2,
            )
        ax.set_ylabel(f"tip {label} [µm]")
    axes[0].legend(loc="upper right", ncol=4, fontsize=8)
    ax_angle, ax_rpy = axes[3], axes[4]
    if rec.object_time_s.size:
        from_start, rpy, to_goal = _orientation_series(rec)
        ax_angle.plot(rec.object_time_s, np.degrees(from_start), color="k", label="from start")
        if to_goal is not None:
            ax_angle.plot(rec.object_time_s, np.degrees(to_goal), "k--", label="to goal")
        for j, (name, colour) in enumerate(
            zip("rpy", ("#d62728", "#2ca02c", "#1f77b4"), strict=True)
        ):
            label = {"r": "roll (x)", "p": "pitch (y)", "y": "yaw (z)"}[name]
            ax_rpy.plot(rec.object_time_s, np.degrees(rpy[:, j]), color=colour, label=label)
        ax_angle.legend(loc="upper right", fontsize=8)
        ax_rpy.legend(loc="upper right", ncol=3, fontsize=8)
    ax_angle.set_ylabel("rotation angle [°]")
    ax_rpy.set_ylabel("roll / pitch / yaw [°]\n(extrinsic xyz)")
    ax_rpy.set_xlabel("time [s]")
    for seg in segments:
        colour = KIND_COLOURS.get(seg.kind, "#999999")
        for ax in axes:
            ax.axvspan(seg.start_s, seg.end_s, color=colour, alpha=0.15, lw=0)
        axes[0].text(
            (seg.start_s + seg.end_s) / 2,
            1.02,
            f"{seg.index} {seg.kind}",
            transform=axes[0].get_xaxis_transform(),
            ha="center",
            va="bottom",
            fontsize=7,
            color=colour,
        )
    handles = [Rectangle((0, 0), 1, 1, color=c, alpha=0.3) for c in KIND_COLOURS.values()]
    fig.legend(handles, list(KIND_COLOURS), loc="lower center", ncol=3, title="step kind")
    name = (rec.plan or {}).get("object", {}).get("name") or rec.run.get("object") or "run"
    fig.suptitle(f"{name}: tips and object orientation (steps numbered from 0)")
    fig.tight_layout(rect=(0, 0.04, 1, 0.98))
    path = Path(path)
    fig.savefig(path, format="png")
    return path


# -- 3D animation ------------------------------------------------------------------------


def frame_indices(times_s: np.ndarray, max_frames: int) -> np.ndarray:
    """Indices of at most ``max_frames`` samples evenly spread in time (first and last kept).

    Parameters
    ----------
    times_s : ndarray, shape (N,)
        Sorted sample times [s].
    max_frames : int
        Upper bound of the frame count (≥ 1).

    Returns
    -------
    ndarray of int, shape (F,)
        Strictly increasing indices into ``times_s``, ``F <= min(N, max_frames)``.
    """
    if max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames!r}")
    n = times_s.size
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if n <= max_frames:
        return np.arange(n)
    targets = np.linspace(times_s[0], times_s[-1], max_frames)
    idx = np.clip(np.searchsorted(times_s, targets), 0, n - 1)
    return np.unique(idx)


def _nearest(times_s: np.ndarray, at_s: np.ndarray) -> np.ndarray:
    idx = np.clip(np.searchsorted(times_s, at_s), 1, max(times_s.size - 1, 1))
    left = np.maximum(idx - 1, 0)
    closer_left = np.abs(at_s - times_s[left]) <= np.abs(
        times_s[np.minimum(idx, times_s.size - 1)] - at_s
    )
    return np.where(closer_left, left, np.minimum(idx, times_s.size - 1))


def _cone_lines(tip_um: np.ndarray, axis: np.ndarray, half_angle: float, length: float) -> list:
    """Polylines of a cone (tip → base circle, 4 generators, base circle) [µm]."""
    axis, u, v = cone_basis(axis)
    radius = length * np.tan(half_angle)
    ang = np.linspace(0, 2 * np.pi, 25)
    circle = tip_um + length * axis + radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    lines = [np.vstack([tip_um, circle[k]]) for k in (0, 6, 12, 18)]
    lines.append(circle)
    return lines


def _gif_palette(first_frame: Image.Image) -> Image.Image:
    """A 128-colour palette from the first frame plus swatches of every drawing colour.

    The swatches (each colour and its blends with white) make sure thin probe lines keep
    their own colours, which a palette of the first frame alone would merge.
    """
    from matplotlib.colors import to_rgb

    colours = [*PROBE_COLOURS, MESH_FACE, MESH_EDGE, "#000000"]
    blocks = []
    for colour in colours:
        rgb = np.asarray(to_rgb(colour))
        for w in (0.0, 0.25, 0.5, 0.75):
            blocks.append(np.full((16, 16, 3), (1 - w) * rgb + w, dtype=float))
    swatch = (np.concatenate(blocks, axis=1) * 255).astype(np.uint8)
    width = max(first_frame.width, swatch.shape[1])
    sheet = Image.new("RGB", (width, first_frame.height + swatch.shape[0]), "white")
    sheet.paste(first_frame, (0, 0))
    sheet.paste(Image.fromarray(swatch), (0, first_frame.height))
    return sheet.quantize(colors=128, method=Image.Quantize.MEDIANCUT)


def render_animation(
    rec: RunRecording,
    path: str | os.PathLike,
    *,
    max_frames: int = 120,
    mesh_search_dirs: Sequence[Path] = (),
    max_bytes: int = MAX_GIF_BYTES,
    size_px: int = 400,
) -> tuple[Path, int, str]:
    """Render a 3D GIF of the object and the four probes (cones at their tips).

    Frames are drawn with matplotlib (Agg), quantised to one 128-colour palette and written
    with Pillow. If the GIF exceeds ``max_bytes``, every other frame is dropped (and the
    frame duration doubled, so the playback time stays) until it fits.

    Parameters
    ----------
    rec : RunRecording
    path : path-like
        Output ``.gif``.
    max_frames : int
        Upper bound on the number of frames.
    mesh_search_dirs : sequence of Path
        Where a relative mesh path of the plan is also looked for.
    max_bytes : int
        Size bound of the GIF [bytes].
    size_px : int
        Frame width and height [px].

    Returns
    -------
    (Path, int, str)
        The path, the number of frames written, and what object geometry was drawn.
    """
    geometry = object_geometry(rec.plan, mesh_search_dirs)
    base_t = rec.tip_time_s if rec.tip_time_s.size else rec.object_time_s
    frames_t = base_t[frame_indices(base_t, max_frames)]
    tip_idx = _nearest(rec.tip_time_s, frames_t) if rec.tip_time_s.size else None
    obj_idx = _nearest(rec.object_time_s, frames_t) if rec.object_time_s.size else None
    probes = {int(p["id"]): p for p in (rec.plan or {}).get("probes") or [] if "id" in p}

    # World-frame object vertices for every frame, vectorised: (F, V, 3).
    if obj_idx is not None and geometry.faces.size:
        rot = Rotation.from_quat(rec.object_quat[obj_idx]).as_matrix()  # (F, 3, 3)
        verts_world = np.einsum("fij,vj->fvi", rot, geometry.vertices_object_um)
        verts_world += rec.object_position_um[obj_idx][:, None, :]
    else:
        verts_world = np.zeros((frames_t.size, 0, 3))

    # Fixed, equal-aspect limits covering the object and the tips over the whole run.
    pts = [verts_world.reshape(-1, 3)]
    if tip_idx is not None:
        pts.append(rec.tips_world_um[tip_idx].reshape(-1, 3))
    if obj_idx is not None:
        pts.append(rec.object_position_um[obj_idx])
    cloud = np.vstack([p for p in pts if p.size]) if any(p.size for p in pts) else np.zeros((1, 3))
    lo, hi = cloud.min(axis=0), cloud.max(axis=0)
    span = float(max(np.max(hi - lo), 1.0))
    mid = (lo + hi) / 2
    extent = span * 0.75
    cone_length = span * 0.45

    dpi = 100
    fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    ax.set_xlim(mid[0] - extent, mid[0] + extent)
    ax.set_ylim(mid[1] - extent, mid[1] + extent)
    ax.set_zlim(mid[2] - extent, mid[2] + extent)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [µm]", fontsize=7)
    ax.set_ylabel("y [µm]", fontsize=7)
    ax.set_zlabel("z [µm]", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.view_init(elev=25, azim=-60)
    ax.set_title(" ", fontsize=8)  # room for the frame time drawn by fig.text below
    # Blitting: the axes (panes, ticks, labels) are drawn once, then each frame restores
    # that background and draws only the moving artists (5x faster than full redraws;
    # the view and limits are fixed, so the background never changes).
    poly = Poly3DCollection(
        [], facecolor=MESH_FACE, edgecolor=MESH_EDGE, linewidths=0.2, alpha=0.85, animated=True
    )
    ax.add_collection3d(poly)
    cone_artists = [
        [ax.plot([], [], [], color=PROBE_COLOURS[k], lw=1.2, animated=True)[0] for _ in range(5)]
        for k in range(4)
    ]
    tip_marks = ax.plot([], [], [], "o", color="k", ms=3, animated=True)[0]
    title = fig.text(0.5, 0.96, "", ha="center", va="top", fontsize=8, animated=True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    moving = [a for group in cone_artists for a in group] + [tip_marks]

    images: list[Image.Image] = []
    palette: Image.Image | None = None
    for f, t in enumerate(frames_t):
        canvas.restore_region(background)
        if geometry.faces.size:
            poly.set_verts(verts_world[f][geometry.faces])
            poly.do_3d_projection()  # depth-sorts the faces; Axes3D.draw would do it
            ax.draw_artist(poly)
        if tip_idx is not None:
            tips = rec.tips_world_um[tip_idx[f]]
            tip_marks.set_data_3d(tips[:, 0], tips[:, 1], tips[:, 2])
            for k in range(4):
                probe = probes.get(k + 1)
                if probe is None:
                    continue
                lines = _cone_lines(
                    tips[k],
                    np.asarray(probe["axis"], dtype=float),
                    float(probe.get("half_angle", 0.2)),
                    min(float(probe.get("length", cone_length)), cone_length),
                )
                for artist, line in zip(cone_artists[k], lines, strict=True):
                    artist.set_data_3d(line[:, 0], line[:, 1], line[:, 2])
            for artist in moving:
                ax.draw_artist(artist)
        title.set_text(f"t = {t:6.2f} s   ({geometry.source})")
        fig.draw_artist(title)
        frame = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])
        # One palette for all frames: fast, and no palette flicker between frames.
        if palette is None:
            palette = _gif_palette(frame)
        images.append(frame.quantize(palette=palette, dither=Image.Dither.NONE))

    total_s = float(frames_t[-1] - frames_t[0]) if frames_t.size > 1 else 1.0
    path = Path(path)
    while True:
        # GIF durations are in ms; keep 20..500 ms per frame whatever the run length.
        duration = int(np.clip(1000 * total_s / max(len(images), 1), 20, 500))
        images[0].save(
            path, save_all=True, append_images=images[1:], duration=duration, loop=0, optimize=True
        )
        if path.stat().st_size <= max_bytes or len(images) <= 2:
            break
        images = images[::2]
    return path, len(images), geometry.source


# -- HTML page ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ReviewFiles:
    """Paths written by :func:`render_review`."""

    timeline_png: Path
    animation_gif: Path
    index_html: Path
    frames: int
    geometry: str


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _steps_table(plan: dict | None) -> str:
    steps = (plan or {}).get("steps") or []
    if not steps:
        return "<p>No plan was recorded.</p>"
    rows = []
    for i, step in enumerate(steps):
        kind = step.get("kind", "?")
        grasp = step.get("grasp") or (
            f"{_fmt(step.get('grasp_before'))} → {_fmt(step.get('grasp_after'))}"
        )
        if kind == "rotate":
            detail = (
                f"axis {_fmt(step.get('axis'))}, angle {np.degrees(step.get('angle', 0.0)):.2f}°"
            )
        elif kind == "translate":
            detail = f"delta {_fmt(step.get('delta'))} µm"
        else:
            detail = f"forces {_fmt(step.get('forces'))} µN"
        rows.append(
            f"<tr><td>{i}</td><td>{html.escape(kind)}</td><td>{html.escape(_fmt(grasp))}</td>"
            f"<td>{html.escape(detail)}</td></tr>"
        )
    return (
        '<table class="steps"><thead><tr><th>#</th><th>kind</th><th>grasp</th><th>motion</th>'
        "</tr></thead><tbody>" + "".join(rows) + "</tbody></table>"
    )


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


def _kv_table(items: dict[str, Any], css: str) -> str:
    rows = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_fmt(v))}</td></tr>"
        for k, v in items.items()
    )
    return f'<table class="{css}">{rows}</table>'


def render_html(
    rec: RunRecording, png: bytes, gif: bytes, path: str | os.PathLike, *, title: str
) -> Path:
    """Write a self-contained page: images as base64 data URIs, run and plan tables."""
    plan = rec.plan or {}
    run = {k: v for k, v in rec.run.items() if k != "plan"}
    cost = plan.get("cost") or {}
    n_steps = len(plan.get("steps") or [])
    summary = {
        "object": (plan.get("object") or {}).get("name", rec.run.get("object", "")),
        "outcome": run_outcome(rec),
        "steps": f"{len(step_segments(rec))} of {n_steps} executed",
        "cost": (
            f"{cost['total']:.3f} rad (rotation {cost.get('rotation', 0.0):.3f} + gait "
            f"{cost.get('gait', 0.0):.3f})"
            if "total" in cost
            else "-"
        ),
        "recorded": (
            f"{max(rec.tip_time_s.max(initial=0), rec.object_time_s.max(initial=0)):.2f} s "
            f"(wall clock), {rec.tip_time_s.size} tip and {rec.object_time_s.size} object "
            "pose samples"
        ),
    }
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }}
th, td {{ border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; vertical-align: top; }}
td {{ font-family: monospace; white-space: pre-wrap; word-break: break-all; max-width: 60em; }}
img {{ max-width: 100%; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<h2>Summary</h2>
{_kv_table(summary, "summary")}
<h2>Timeline</h2>
<img alt="timeline" src="data:image/png;base64,{base64.b64encode(png).decode()}">
<h2>Animation</h2>
<img alt="animation" src="data:image/gif;base64,{base64.b64encode(gif).decode()}">
<h2>Plan steps</h2>
{_steps_table(rec.plan)}
<h2>Run metadata</h2>
{_kv_table(run, "run")}
<h2>Messages per topic</h2>
{_kv_table(rec.topic_counts, "topics")}
<details><summary>Plan JSON</summary><pre>{html.escape(json.dumps(plan, indent=1))}</pre></details>
</body></html>
"""
    path = Path(path)
    path.write_text(page, encoding="utf-8")
    return path


def render_review(
    source: Source,
    output_dir: str | os.PathLike,
    *,
    max_frames: int = 120,
    mesh_search_dirs: Sequence[Path] = (),
) -> ReviewFiles:
    """Write ``timeline.png``, ``animation.gif`` and ``index.html`` for a recording.

    Parameters
    ----------
    source : path, bytes or IO[bytes]
        A complete MCAP recording.
    output_dir : path-like
        Created if missing.
    max_frames : int
        Upper bound on the GIF's frames.
    mesh_search_dirs : sequence of Path
        Extra directories for the plan's mesh (the recording's directory is always tried).

    Returns
    -------
    ReviewFiles
    """
    rec = load_recording(source)
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    dirs = list(mesh_search_dirs)
    if isinstance(source, str | os.PathLike):
        dirs.append(Path(source).resolve().parent)
    png = render_timeline(rec, out / "timeline.png")
    gif, frames, geometry = render_animation(
        rec, out / "animation.gif", max_frames=max_frames, mesh_search_dirs=dirs
    )
    name = (rec.plan or {}).get("object", {}).get("name") or rec.run.get("object") or "run"
    page = render_html(
        rec, png.read_bytes(), gif.read_bytes(), out / "index.html", title=f"Probe cell run: {name}"
    )
    return ReviewFiles(png, gif, page, frames, geometry)


def main(argv: Sequence[str] | None = None) -> int:
    """``probe-review FILE.mcap --output DIR [--max-frames N]``."""
    parser = argparse.ArgumentParser(
        prog="probe-review",
        description="Render timeline.png, animation.gif and index.html for a recording.",
    )
    parser.add_argument("recording", help="MCAP file")
    parser.add_argument("--output", "-o", required=True, help="output directory")
    parser.add_argument("--max-frames", type=int, default=120, help="GIF frame bound")
    parser.add_argument(
        "--mesh-dir", action="append", default=[], help="extra directory for the plan's mesh"
    )
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        files = render_review(
            args.recording,
            args.output,
            max_frames=args.max_frames,
            mesh_search_dirs=[Path(d) for d in args.mesh_dir],
        )
    except RecordingError as exc:
        print(f"probe-review: {exc}", file=sys.stderr)
        return 2
    print(f"probe-review: {files.timeline_png}")
    print(f"probe-review: {files.animation_gif} ({files.frames} frames, {files.geometry})")
    print(f"probe-review: {files.index_html}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
