"""The data of the review page's 3D view and timeline, as one JSON-ready dict.

Pure numpy: everything the page shows is computed here (and tested here); the page's
script (``web/review.js``) only draws it. Units and frames as in
:mod:`probe_cell.review.data`: µm, world frame for tips and poses, object frame O for the
mesh, contacts and friction cones, quaternions [x, y, z, w], times in seconds from the
first sample.

Frames are recorded samples, never interpolated: frame *i* shows the tips, object pose and
status last recorded at or before ``frames.t[i]``. They are spread evenly over the
timeline's axis (:class:`~probe_cell.review.data.TimeWarp`), so the squeezed approach gets
few frames and the steps many.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from probe_cell.review.data import (
    ROLE_COLOURS,
    ROLE_NAMES,
    RunRecording,
    clock_description,
    contact_ids_at,
    format_force_un,
    gait_forces_un,
    held_indices,
    orientation_series,
    pose_at,
    probe_roles,
    run_outcome,
    status_at,
    step_label,
    step_segments,
)
from probe_cell.review.timeline import TimeWarp, frame_indices
from probe_cell.scene import PROBE_COLOURS, ObjectGeometry, ProbeRole, SceneModel
from probe_planner.core.plan import GaitStep, RotateStep, Step, TranslateStep

__all__ = ["CONTACT_TOLERANCE_UM", "DEFAULT_FRICTION", "MAX_VIEW_FRAMES", "view_payload"]

#: Frames of the 3D view (a few hundred kB of JSON for the demo).
MAX_VIEW_FRAMES = 800

#: A holding probe whose tip is this close to its contact point is drawn touching it (its
#: friction cone shown) [µm].
CONTACT_TOLERANCE_UM = 5.0

#: μ used when a plan does not say (the paper's value).
DEFAULT_FRICTION = 0.5

#: Drawn cone height, as a multiple of the object's radius (the modelled 2000 µm cones
#: would dwarf a 300 µm part); never longer than the modelled length.
CONE_LENGTH_RADII = 1.8

#: Drawn length of a 1 µN force arrow, as a multiple of the object's radius.
FORCE_ARROW_RADII = 0.9


def _round(a: np.ndarray, decimals: int) -> list:
    """A nested list of rounded floats (NaN → None), small in JSON."""
    a = np.round(np.asarray(a, dtype=float), decimals)
    out = a.tolist()
    if np.isnan(a).any():

        def clean(v: Any) -> Any:
            if isinstance(v, list):
                return [clean(x) for x in v]
            return None if isinstance(v, float) and math.isnan(v) else v

        out = clean(out)
    return out


def _grasp_text(grasp: np.ndarray) -> str:
    return "  ".join(f"P{k + 1}:{int(c) if c else '–'}" for k, c in enumerate(grasp))


def _step_detail(step: Step, before: np.ndarray, after: np.ndarray) -> str:
    """One line on a step: a rotation's angle [°] and axis (world), a translation [µm], or
    which probes a gait attaches and detaches (``before``/``after``: contact id per probe)."""
    if isinstance(step, RotateStep):
        axis = np.asarray(step.axis_world, dtype=float)
        return (
            f"{math.degrees(abs(float(step.angle))):.1f}° about "
            f"({axis[0]:.2f}, {axis[1]:.2f}, {axis[2]:.2f})"
        )
    if isinstance(step, TranslateStep):
        d = np.asarray(step.delta, dtype=float)
        return f"by ({d[0]:.1f}, {d[1]:.1f}, {d[2]:.1f}) µm"
    if isinstance(step, GaitStep):
        attach = [k for k in range(4) if after[k] and not before[k]]
        detach = [k for k in range(4) if before[k] and not after[k]]
        parts = [f"probe {k + 1} attaches at contact {int(after[k])}" for k in attach]
        parts += [f"probe {k + 1} detaches from contact {int(before[k])}" for k in detach]
        return ", ".join(parts) or "grasp unchanged"
    return ""


def view_payload(
    rec: RunRecording,
    geometry: ObjectGeometry,
    *,
    max_frames: int = MAX_VIEW_FRAMES,
) -> dict[str, Any]:
    """Everything the review page draws, JSON-ready (lists, numbers, strings, None).

    Parameters
    ----------
    rec : RunRecording
    geometry : ObjectGeometry
        The object to draw (object frame O [µm]; already decimated).
    max_frames : int
        Upper bound of the 3D view's frames.

    Returns
    -------
    dict
        Keys ``object``, ``contacts``, ``probes``, ``goal``, ``mu``, ``roles``, ``frames``,
        ``steps``, ``warp``, ``series``, ``health``, ``summary`` (see docs/recording.md, "Review").
        ``frames`` is column-wise: ``t`` [s], ``x`` (timeline axis 0..1), ``tips``
        (F, 4, 3) [µm], ``position`` (F, 3) [µm] or None, ``quat`` (F, 4) or None,
        ``state``, ``step`` (0-based, -1: none), ``progress``, ``roles`` (F, 4)
        (:class:`~probe_cell.scene.ProbeRole`), ``contact`` (F, 4) contact id per probe
        (0: none), ``touching`` (F, 4) bool.
    """
    plan = rec.plan
    segments = step_segments(rec)
    end_s = rec.end_s
    warp = TimeWarp.for_run(segments, end_s)

    # Frames: samples of the densest stream, spread evenly along the timeline's axis.
    base_t = rec.tip_time_s if rec.tip_time_s.size else rec.object_time_s
    frames_t = base_t[frame_indices(warp.to_axis(base_t), max_frames)]
    state, step, progress = status_at(rec, frames_t)
    has_tips = rec.tip_time_s.size > 0
    tips = rec.tips_world_um[held_indices(rec.tip_time_s, frames_t)] if has_tips else None
    has_object = rec.object_time_s.size > 0
    position, quat = pose_at(rec, frames_t) if has_object else (None, None)

    model = None
    try:
        model = SceneModel.from_plan(plan, geometry) if plan is not None else None
    except ValueError:
        model = None  # not four probes: draw the poses without roles
    if model is not None:
        roles = probe_roles(model, state, step)
        contact = contact_ids_at(model, state, step)
    else:
        roles = np.zeros((frames_t.size, 4), np.int64)
        contact = np.zeros((frames_t.size, 4), np.int64)

    # Contact ids are 1..n_c in row order (the typed reader checks them).
    points = plan.contact_points if plan is not None else np.zeros((0, 3))
    normals = plan.contact_normals if plan is not None else np.zeros((0, 3))
    contact_ids = list(range(1, len(points) + 1))

    # Touching: the tip is at its contact point, placed with the recorded object pose.
    touching = np.zeros((frames_t.size, 4), dtype=bool)
    if tips is not None and position is not None and points.size:
        from scipy.spatial.transform import Rotation

        lookup = {cid: i for i, cid in enumerate(contact_ids)}
        row = np.vectorize(lambda c: lookup.get(int(c), -1))(contact) if contact.size else contact
        safe = np.where(row >= 0, row, 0)
        rot = Rotation.from_quat(quat).as_matrix()  # (F, 3, 3)
        p_world = np.einsum("fij,fkj->fki", rot, points[safe]) + position[:, None, :]
        gap = np.linalg.norm(p_world - tips, axis=2)
        touching = (row >= 0) & (gap <= CONTACT_TOLERANCE_UM)

    # Object size: for the camera, the drawn cone length and the friction cone length.
    verts = geometry.vertices_object_um
    cloud = verts if verts.size else points
    radius = float(np.max(np.linalg.norm(cloud, axis=1))) if cloud.size else 100.0

    if plan is not None and len(plan.probe_axes_world) == 4:
        probe_rows = zip(
            plan.probe_axes_world, plan.probe_half_angles, plan.probe_lengths, strict=True
        )
    else:
        # No plan (or not four probes): the tips are still drawn, without cones.
        probe_rows = [(np.zeros(3), 0.0, 0.0)] * 4
    probes = []
    for k, (probe_axis, half_angle, probe_length) in enumerate(probe_rows):
        axis = np.asarray(probe_axis, dtype=float)
        norm = float(np.linalg.norm(axis))
        length = float(probe_length) or CONE_LENGTH_RADII * radius
        probes.append(
            {
                "id": k + 1,
                "axis": _round(axis / norm, 6) if norm > 0 else None,
                "half_angle": float(half_angle),
                "length_um": length,
                "draw_length_um": min(length, CONE_LENGTH_RADII * radius),
                "colour": PROBE_COLOURS[k],
            }
        )

    mu = float(plan.params.mu) if plan is not None else None

    plan_steps = plan.steps if plan is not None else ()
    forces = gait_forces_un(plan)
    by_index = {s.index: s for s in segments}
    steps = []
    for i, s in enumerate(plan_steps):
        if model is not None and i < len(model.step_kinds):
            before, after = model.step_grasps[i]
        else:
            before = after = np.zeros(4, np.int64)
        seg = by_index.get(i)
        step_forces = [None if np.isnan(f).any() else _round(f, 4) for f in forces[i]]
        steps.append(
            {
                "number": i + 1,
                "kind": s.kind.value,
                "label": step_label(i + 1, s),
                "detail": _step_detail(s, before, after),
                "grasp": _grasp_text(np.maximum(before, after)),
                "start_s": None if seg is None else round(seg.start_s, 4),
                "end_s": None if seg is None else round(seg.end_s, 4),
                "x0": None if seg is None else round(float(warp.to_axis(seg.start_s)), 5),
                "x1": None if seg is None else round(float(warp.to_axis(seg.end_s)), 5),
                "attaching": [k + 1 for k in range(4) if after[k] and not before[k]],
                "detaching": [k + 1 for k in range(4) if before[k] and not after[k]],
                "forces": step_forces,
                "force_text": [format_force_un(f) for f in forces[i]],
            }
        )

    series: dict[str, Any] = {}
    if has_object:
        from_start, _, to_goal = orientation_series(rec)
        obj_idx = held_indices(rec.object_time_s, frames_t)
        series["from_start_deg"] = _round(np.degrees(from_start[obj_idx]), 2)
        if to_goal is not None:
            series["to_goal_deg"] = _round(np.degrees(to_goal[obj_idx]), 2)

    goal_doc = None
    if plan is not None:
        goal_doc = {
            "position": list(plan.goal_position),
            "orientation": list(plan.goal_orientation),
        }

    summary = {
        "object": rec.object_name,
        "outcome": run_outcome(rec),
        "steps": f"{len(segments)} of {len(plan_steps)} executed",
        "cost": (
            f"{plan.cost_total:.3f} rad (rotation {plan.cost_rotation:.3f} + gait "
            f"{plan.cost_gait:.3f})"
            if plan is not None
            else "–"
        ),
        "recorded": (
            f"{end_s:.2f} s, {rec.tip_time_s.size} tip and {rec.object_time_s.size} object "
            "pose samples"
        ),
        "clock": clock_description(rec.run),
    }
    if segments:
        summary["manipulation"] = (
            f"{segments[0].start_s:.2f} s to {segments[-1].end_s:.2f} s "
            f"(approach {segments[0].start_s:.2f} s before it)"
        )

    return {
        "summary": summary,
        "object": {
            "name": rec.object_name,
            "source": geometry.source,
            "positions": _round(verts.reshape(-1), 3),
            "indices": geometry.faces.reshape(-1).astype(int).tolist(),
            "radius_um": round(radius, 3),
        },
        "contacts": {
            "ids": contact_ids,
            "points": _round(points, 3),
            "normals": _round(normals, 5),
        },
        "probes": probes,
        "mu": mu if mu is not None else DEFAULT_FRICTION,
        "mu_source": "plan params" if mu is not None else "default (plan has no params.mu)",
        "goal": goal_doc,
        "force_scale_um_per_un": round(FORCE_ARROW_RADII * radius, 3),
        "roles": {
            "names": list(ROLE_NAMES),
            "colours": list(ROLE_COLOURS),
            "holding": int(ProbeRole.HOLDING),
            "moving": int(ProbeRole.MOVING),
            "idle": int(ProbeRole.IDLE),
        },
        "frames": {
            "t": _round(frames_t, 4),
            "x": _round(warp.to_axis(frames_t), 5),
            "tips": None if tips is None else _round(tips, 3),
            "position": None if position is None else _round(position, 3),
            "quat": None if quat is None else _round(quat, 6),
            "state": state.astype(int).tolist(),
            "step": step.astype(int).tolist(),
            "progress": _round(progress, 3),
            "roles": roles.astype(int).tolist(),
            "contact": contact.astype(int).tolist(),
            "touching": touching.tolist(),
        },
        "steps": steps,
        "warp": {"t": _round(warp.knots_s, 4), "x": _round(warp.knots_x, 5)},
        "series": series,
        "health": _health_runs(rec, warp),
        "end_s": round(end_s, 4),
    }


def _health_runs(rec: RunRecording, warp: TimeWarp) -> dict[str, list]:
    """The health strip as runs of one level and one detail: ``t`` [s] and ``x`` (the
    timeline's axis) where each begins, ``level`` (0 OK .. 3 STALE) and ``detail`` (who
    and why, :func:`probe_cell.review.data.health_strip`). Empty lists without
    ``/diagnostics`` in the recording."""
    level, detail = rec.health_level, rec.health_detail
    keep = [
        i
        for i in range(rec.health_time_s.size)
        if i == 0 or (level[i], detail[i]) != (level[i - 1], detail[i - 1])
    ]
    t = rec.health_time_s[keep]
    return {
        "t": _round(t, 4),
        "x": _round(warp.to_axis(t), 5),
        "level": [int(level[i]) for i in keep],
        "detail": [detail[i] for i in keep],
    }
