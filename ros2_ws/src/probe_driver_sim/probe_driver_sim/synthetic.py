"""Synthetic plans on a cube, for tests and for trying the driver without the planner.

The plans are built independently of the driver's own motion code (poses composed with
scipy's ``Rotation``), with tips on ``c + R p`` for the grasping probes and idle probes
retracted along their axes, so they pass the driver's checks unless a test breaks them.
Units: µm, rad; quaternions ``[x, y, z, w]``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common.probes import N_PROBES
from probe_common.steps import StepKind
from probe_driver.plan_records import DriverPlan, PlanStep
from probe_driver.stages import check_stages


def cube_contacts(half_side: float = 100.0) -> tuple[np.ndarray, np.ndarray]:
    """Contact points on the faces of a cube centred on the object origin.

    Parameters
    ----------
    half_side : float
        Half the side length [µm] (100 → a 200 µm cube).

    Returns
    -------
    ids : ndarray of int, shape (12,)
        1..12.
    points_object : ndarray, shape (12, 3)
        Two points on each face, object frame [µm], 40 % of the half side off the face centre.
    """
    h, o = half_side, 0.4 * half_side
    points = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            for shift in ((o, o), (-o, -o)):
                p = np.empty(3)
                p[axis] = sign * h
                others = [j for j in range(3) if j != axis]
                p[others] = shift
                points.append(p)
    return np.arange(1, len(points) + 1), np.array(points)


def synthetic_plan(
    stages,
    steps: Sequence[tuple],
    *,
    plan_id: str = "synthetic",
    start_orientation=(0.0, 0.0, 0.0, 1.0),
    start_position=(0.0, 0.0, 0.0),
    start_grasp=(1, 3, 6, 0),
    half_side: float = 100.0,
) -> DriverPlan:
    """Build a consistent plan from step specifications.

    Parameters
    ----------
    stages : sequence of Probe, length 4
        Probe axes and retract distances (idle tips are ``contact + d a`` after a detach,
        and ``c + (half_side·√3 + d) a`` at the start).
    steps : sequence of tuple
        ``("rotate", axis_world, angle)``, ``("gait", grasp_after)`` or
        ``("translate", delta_world)``.
    plan_id : str
    start_orientation : array_like, shape (4,)
    start_position : array_like, shape (3,)
        World [µm].
    start_grasp : tuple of 4 int
        Contact ids of :func:`cube_contacts` (0 = idle).
    half_side : float
        Cube half side [µm].

    Returns
    -------
    DriverPlan
    """
    stages = check_stages(stages)
    axes = np.array([s.axis_world for s in stages])
    retract = np.array([s.retract_distance for s in stages])
    ids, points = cube_contacts(half_side)
    rot = Rotation.from_quat(start_orientation)
    c = np.array(start_position, dtype=float)
    grasp = tuple(start_grasp)

    def grasp_tips(rotation, position, grasp, tips):
        tips = tips.copy()
        for k, cid in enumerate(grasp):
            if cid:
                tips[k] = position + rotation.apply(points[cid - 1])
        return tips

    idle_start = c + (half_side * np.sqrt(3.0) + retract)[:, None] * axes
    tips = grasp_tips(rot, c, grasp, idle_start)
    records = []
    for spec in steps:
        kind = spec[0]
        q_before, c_before, tips_before, g_before = rot.as_quat(), c.copy(), tips.copy(), grasp
        axis, angle, delta = np.zeros(3), 0.0, np.zeros(3)
        if kind == "rotate":
            axis = np.asarray(spec[1], dtype=float)
            axis = axis / np.linalg.norm(axis)
            angle = float(spec[2])
            rot = Rotation.from_rotvec(angle * axis) * rot
            tips = grasp_tips(rot, c, grasp, tips)
            step_kind = StepKind.ROTATE
        elif kind == "gait":
            new = tuple(spec[1])
            for k in range(N_PROBES):
                if grasp[k] and not new[k]:  # detaching: backs off along its axis
                    tips[k] = tips[k] + retract[k] * axes[k]
            grasp = new
            tips = grasp_tips(rot, c, grasp, tips)
            step_kind = StepKind.GAIT
        elif kind == "translate":
            delta = np.asarray(spec[1], dtype=float)
            c = c + delta
            tips = tips + delta  # idle probes move with the object (they keep clear of it)
            step_kind = StepKind.TRANSLATE
        else:
            raise ValueError(f"unknown step kind {kind!r}")
        records.append(
            PlanStep(
                step_kind, g_before, grasp, axis, angle, q_before, rot.as_quat(), delta,
                c_before, c.copy(), tips_before, tips.copy(),
            )
        )  # fmt: skip
    return DriverPlan(
        plan_id=plan_id,
        probe_ids=tuple(range(1, N_PROBES + 1)),
        probe_axes_world=axes,
        contact_ids=ids,
        contact_points_object=points,
        start_orientation=np.asarray(start_orientation, dtype=float),
        start_position=np.asarray(start_position, dtype=float),
        start_grasp=tuple(start_grasp),
        goal_orientation=rot.as_quat(),
        goal_position=c,
        steps=tuple(records),
        object_name="cube",
        object_radius=half_side * np.sqrt(3.0),  # the cube's corners
    )


#: A rotate, a gait, a rotate and a translate, on the contacts of :func:`cube_contacts`.
DEFAULT_STEPS = (
    ("rotate", (0.3, -0.5, 0.8), 0.5),
    ("gait", (1, 3, 0, 10)),
    ("rotate", (1.0, 0.2, -0.1), -0.4),
    ("translate", (40.0, -25.0, 15.0)),
)


def default_synthetic_plan(stages, plan_id: str = "synthetic") -> DriverPlan:
    """:func:`synthetic_plan` with :data:`DEFAULT_STEPS` from the identity at the origin."""
    return synthetic_plan(stages, DEFAULT_STEPS, plan_id=plan_id)
