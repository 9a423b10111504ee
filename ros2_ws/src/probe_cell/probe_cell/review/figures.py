"""The review's static figures: ``timeline.png`` (matplotlib), ``animation.gif`` (Pillow)
and, for a live run, ``closed_loop.png``.

Figures are drawn on Agg canvases directly (no pyplot), so the review is headless and
never changes the caller's backend. The interactive page (:mod:`probe_cell.review.page`)
is the main review; these two files are for reports and for viewers without a browser.
Units and frames as in :mod:`probe_cell.review.data`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import FixedLocator, FormatStrFormatter, MaxNLocator
from matplotlib.transforms import offset_copy
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from PIL import Image
from scipy.spatial.transform import Rotation

from probe_cell.review.data import (
    RunRecording,
    clock_description,
    nearest_indices,
    orientation_series,
    step_label,
    step_segments,
)
from probe_cell.review.timeline import TimeWarp, frame_indices, label_lanes
from probe_cell.scene import PROBE_COLOURS, ObjectGeometry, cone_basis, object_geometry
from probe_planner.core.plan import Step

if TYPE_CHECKING:
    from probe_cell.review.closed_loop import ClosedLoopSeries

__all__ = [
    "KIND_COLOURS",
    "MAX_GIF_BYTES",
    "render_animation",
    "render_closed_loop",
    "render_timeline",
]

KIND_COLOURS = {"rotate": "#4c72b0", "gait": "#dd8452", "translate": "#55a868"}
APPROACH_COLOUR = "#bbbbbb"
MESH_FACE = "#c8b27a"
MESH_EDGE = "#7a6a40"
MAX_GIF_BYTES = 3 * 1024 * 1024


def render_timeline(rec: RunRecording, path: str | os.PathLike) -> Path:
    """Plot tip X/Y/Z of the four probes and the object orientation over time.

    Step intervals from ``/execution_status`` are shaded by kind and labelled with their
    number (1-based), in as many rows as it takes for no two labels to overlap. The time
    axis squeezes the approach before the first step (grey, labelled) and the time after
    the last one (:class:`~probe_cell.review.data.TimeWarp`), so the steps get the width.
    Written as PNG (1000 × 1200 px).

    Returns
    -------
    Path
        ``path``.
    """
    segments = step_segments(rec)
    warp = TimeWarp.for_run(segments, rec.end_s)
    fig = Figure(figsize=(10, 12), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(5, 1, sharex=True)
    axes[0].set_xscale("function", functions=(warp.to_axis, warp.to_time))
    axes[0].set_xlim(0.0, max(rec.end_s, 1e-6))
    axes[0].xaxis.set_major_locator(FixedLocator(_time_ticks(warp, segments, rec.end_s)))
    axes[-1].xaxis.set_major_formatter(FormatStrFormatter("%.1f"))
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
        from_start, rpy, to_goal = orientation_series(rec)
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
    ax_rpy.set_xlabel(f"time [s], {clock_description(rec.run)}; approach squeezed")
    if warp.approach_s > 0:
        for ax in axes:
            ax.axvspan(0.0, warp.approach_s, color=APPROACH_COLOUR, alpha=0.25, lw=0)
    for seg in segments:
        colour = KIND_COLOURS.get(seg.kind, "#999999")
        for ax in axes:
            ax.axvspan(seg.start_s, seg.end_s, color=colour, alpha=0.15, lw=0)
    _health_strip(ax_rpy, rec)
    handles = [Rectangle((0, 0), 1, 1, color=c, alpha=0.3) for c in KIND_COLOURS.values()]
    handles.append(Rectangle((0, 0), 1, 1, color=APPROACH_COLOUR, alpha=0.4))
    fig.legend(handles, [*KIND_COLOURS, "approach"], loc="lower center", ncol=4, title="step kind")
    fig.suptitle(f"{rec.object_name}: tips and object orientation (steps numbered from 1)")
    # One layout (it is the slow part of the figure), leaving room above the top axes for
    # a few rows of step labels; the labels are placed after it and kept out of it.
    fig.tight_layout(rect=(0, 0.04, 1, 0.955))
    _step_labels(fig, axes[0], segments, rec.plan.steps if rec.plan is not None else (), warp)
    path = Path(path)
    fig.savefig(path, format="png")
    return path


#: Colours of the health strip by ``/diagnostics`` level (OK, WARN, ERROR, STALE).
HEALTH_COLOURS = ("#2ca02c", "#ff7f0e", "#d62728", "#7f7f7f")


def _health_strip(ax, rec: RunRecording) -> None:
    """The cell's health (worst ``/diagnostics`` level of all components) as a band along
    the bottom of ``ax``: green OK, orange WARN, red ERROR, grey STALE."""
    if not rec.health_time_s.size:
        return
    ends = np.append(rec.health_time_s[1:], max(rec.end_s, rec.health_time_s[-1]))
    for start, end, level in zip(rec.health_time_s, ends, rec.health_level, strict=True):
        colour = HEALTH_COLOURS[min(int(level), len(HEALTH_COLOURS) - 1)]
        ax.axvspan(start, end, ymin=0.0, ymax=0.05, color=colour, lw=0)
    ax.text(0.005, 0.06, "health (/diagnostics)", transform=ax.transAxes, fontsize=7, va="bottom")


def _time_ticks(warp: TimeWarp, segments, end_s: float) -> list[float]:
    """Round ticks inside the steps, plus the start and the end of the run [s]."""
    if not segments:
        return list(MaxNLocator(8).tick_values(0.0, end_s))
    a, b = segments[0].start_s, segments[-1].end_s
    inner = [t for t in MaxNLocator(8).tick_values(a, b) if a <= t <= b]
    # Drop ticks that would crowd the ends (under 4 % of the axis away).
    x_end = [warp.to_axis(0.0), warp.to_axis(end_s)]
    inner = [t for t in inner if min(abs(warp.to_axis(t) - x) for x in x_end) > 0.04]
    return [0.0, *inner, end_s]


def _step_labels(fig: Figure, ax, segments, steps: Sequence[Step], warp: TimeWarp) -> None:
    """Step labels above the top axes, stacked in rows so that none overlap (call after the
    figure's layout: the rows are computed from the labels' extents on the canvas)."""
    labels = [
        step_label(seg.number, steps[seg.index]) if seg.index < len(steps) else str(seg.number)
        for seg in segments
    ]
    if warp.approach_s > 0:
        labels.insert(0, "approach")
        centres = [warp.approach_s / 2]
    else:
        centres = []
    centres += [(seg.start_s + seg.end_s) / 2 for seg in segments]
    colours = [APPROACH_COLOUR] * (len(labels) - len(segments)) + [
        KIND_COLOURS.get(seg.kind, "#999999") for seg in segments
    ]
    renderer = fig.canvas.get_renderer()
    texts = [
        ax.text(c, 1.01, s, transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                fontsize=8, color=col, fontweight="bold")
        for c, s, col in zip(centres, labels, colours, strict=True)
    ]  # fmt: skip
    extents = [t.get_window_extent(renderer) for t in texts]
    lanes = label_lanes([e.x0 for e in extents], [e.x1 for e in extents], gap=2.0)
    line_h = max((e.height for e in extents), default=0.0) + 1.0
    for text, lane in zip(texts, lanes, strict=True):
        text.set_in_layout(False)
        # Rows stack upwards from the axes' top edge.
        if lane:
            text.set_transform(
                offset_copy(ax.get_xaxis_transform(), fig=fig, y=lane * line_h, units="dots")
            )


def _cone_lines(
    tip_um: np.ndarray, axis: np.ndarray, half_angle: float, length: float
) -> np.ndarray:
    """A cone's outline (4 generators tip → base, then the base circle) as one polyline with
    NaN rows between the pieces, shape (33, 3) [µm]: one line artist per cone instead of
    five, which is most of the GIF's drawing time."""
    axis, u, v = cone_basis(axis)
    radius = length * np.tan(half_angle)
    ang = np.linspace(0, 2 * np.pi, 25)
    circle = tip_um + length * axis + radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    gap = np.full((1, 3), np.nan)
    pieces = []
    for k in (0, 6, 12, 18):
        pieces += [tip_um[None, :], circle[k][None, :], gap]
    return np.vstack([*pieces, circle])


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
    geometry: ObjectGeometry | None = None,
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
    geometry : ObjectGeometry, optional
        The object to draw; default :func:`probe_cell.scene.object_geometry` of the plan.

    Returns
    -------
    (Path, int, str)
        The path, the number of frames written, and what object geometry was drawn.
    """
    if geometry is None:
        geometry = object_geometry(rec.plan, mesh_search_dirs)
    base_t = rec.tip_time_s if rec.tip_time_s.size else rec.object_time_s
    # Frames evenly along the squeezed axis of the timeline: few for the approach, the rest
    # for the steps.
    segments = step_segments(rec)
    warp = TimeWarp.for_run(segments, rec.end_s)
    frames_t = base_t[frame_indices(warp.to_axis(base_t), max_frames)]
    # The view frames the manipulation (tips and part while steps run), not the approach's
    # whole workspace, in which the part would be a few pixels.
    if segments:
        in_steps = (frames_t >= segments[0].start_s) & (frames_t <= segments[-1].end_s)
    else:
        in_steps = np.ones(frames_t.size, dtype=bool)
    tip_idx = nearest_indices(rec.tip_time_s, frames_t) if rec.tip_time_s.size else None
    obj_idx = nearest_indices(rec.object_time_s, frames_t) if rec.object_time_s.size else None
    # Probe k + 1: (axis tip → body, world; half-angle [rad]; modelled length [µm]).
    probes = (
        {
            k + 1: (axis, float(half_angle), float(length))
            for k, (axis, half_angle, length) in enumerate(
                zip(
                    rec.plan.probe_axes_world,
                    rec.plan.probe_half_angles,
                    rec.plan.probe_lengths,
                    strict=True,
                )
            )
        }
        if rec.plan is not None
        else {}
    )

    # World-frame object vertices for every frame, vectorised: (F, V, 3).
    if obj_idx is not None and geometry.faces.size:
        rot = Rotation.from_quat(rec.object_quat[obj_idx]).as_matrix()  # (F, 3, 3)
        verts_world = np.einsum("fij,vj->fvi", rot, geometry.vertices_object_um)
        verts_world += rec.object_position_um[obj_idx][:, None, :]
    else:
        verts_world = np.zeros((frames_t.size, 0, 3))

    # Fixed, equal-aspect limits covering the object and the tips while the steps run.
    pts = [verts_world[in_steps].reshape(-1, 3)]
    if tip_idx is not None:
        pts.append(rec.tips_world_um[tip_idx[in_steps]].reshape(-1, 3))
    if obj_idx is not None:
        pts.append(rec.object_position_um[obj_idx[in_steps]])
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
        ax.plot([], [], [], color=PROBE_COLOURS[k], lw=1.2, animated=True)[0] for k in range(4)
    ]
    tip_marks = ax.plot([], [], [], "o", color="k", ms=3, animated=True)[0]
    title = fig.text(0.5, 0.96, "", ha="center", va="top", fontsize=8, animated=True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    moving = [*cone_artists, tip_marks]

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
                axis, half_angle, length = probe
                line = _cone_lines(
                    tips[k], np.asarray(axis, dtype=float), half_angle, min(length, cone_length)
                )
                cone_artists[k].set_data_3d(line[:, 0], line[:, 1], line[:, 2])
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


def render_closed_loop(
    series: ClosedLoopSeries, path: str | os.PathLike, title: str = "closed loop"
) -> Path:
    """Deviation from the plan (measured and true) and error to the goal over time, the
    replans (vertical lines) and the disturbances (triangles); PNG, 1000 × 600 px."""
    fig = Figure(figsize=(10, 6), dpi=100)
    FigureCanvasAgg(fig)
    ax, ax_goal = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    ax.plot(
        series.true_time_s,
        np.degrees(series.true_deviation),
        color="k",
        lw=1.0,
        label="true vs plan (/object_pose)",
    )
    ax.plot(
        series.measured_time_s,
        np.degrees(series.measured_deviation),
        ".",
        ms=2.5,
        color="#1f77b4",
        label="measured vs plan (/object_pose_measured)",
    )
    ax_goal.plot(
        series.measured_time_s,
        np.degrees(series.measured_to_goal),
        color="#7f7f7f",
        lw=1.0,
        label="measured vs goal",
    )
    ax.set_ylim(bottom=0.0)
    top = ax.get_ylim()[1]
    for k, t in enumerate(series.replan_times_s, start=1):
        for a in (ax, ax_goal):
            a.axvline(t, color="#d62728", lw=1.2)
        ax.text(t, top, f" replan {k}", color="#d62728", va="top", fontsize=8)
    if series.disturbances:
        times = [t for t, _ in series.disturbances]
        ax.plot(times, [0.0] * len(times), "v", color="#ff7f0e", ms=8, label="disturbance")
    ax.set_ylabel("deviation from the plan [°]")
    ax_goal.set_ylabel("error to the goal [°]")
    ax_goal.set_xlabel("time [s]")
    ax_goal.set_ylim(bottom=0.0)
    ax.legend(loc="upper right", fontsize=8)
    ax_goal.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{title}: planned vs measured orientation, replans and disturbances")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, format="png")
    return path
