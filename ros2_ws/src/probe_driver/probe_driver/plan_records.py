"""Plans and held states as the driver sees them (no ROS): frozen, checked records.

:class:`DriverPlan` (a manipulation plan, world frame, µm; read from
``probe_msgs/ManipulationPlan`` by :mod:`probe_driver.conversions`), its
:class:`PlanStep` records, and :class:`DriverState` (what the stages hold still). Step
kinds are the cell's one :class:`probe_common.steps.StepKind`; quaternions ``[x, y, z, w]``
map object-frame vectors to the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from probe_common.probes import N_PROBES
from probe_common.steps import StepKind
from probe_common.validators import checked_array
from probe_driver.errors import DriverConfigError, PlanRejectedError

__all__ = ["DriverPlan", "DriverState", "PlanStep"]


def _grasp(value, name: str) -> tuple[int, ...]:
    arr = np.asarray(value)
    if arr.shape != (N_PROBES,):
        raise PlanRejectedError([f"{name} must hold 4 contact ids, got {value!r}"])
    return tuple(int(x) for x in arr)


@dataclass(frozen=True, eq=False)
class PlanStep:
    """One step of a plan as the driver sees it (world frame, µm; see ManipulationStep.msg).

    Attributes
    ----------
    kind : StepKind
    grasp_before, grasp_after : tuple of 4 int
        Contact id per probe 1..4 (0 = idle).
    axis_world : ndarray, shape (3,)
        Rotate: unit rotation axis, world frame.
    angle : float
        Rotate: right-handed angle about ``axis_world`` [rad].
    orientation_before, orientation_after : ndarray, shape (4,)
        Object→world quaternions ``[x, y, z, w]``.
    translation_world : ndarray, shape (3,)
        Translate: object displacement, world [µm].
    position_before, position_after : ndarray, shape (3,)
        Object position c, world [µm].
    tips_before, tips_after : ndarray, shape (4, 3)
        Tip positions stated by the planner, world [µm] (checked for grasping probes).
    forces_world : ndarray, shape (4, 3), or None
        Gait: force set-point of each probe on the object, world [µN]; NaN rows where a
        probe has none; None when the plan gives no set-points (read by the disturbance
        model's friction-cone test, :mod:`probe_driver_sim.disturbances`).
    """

    kind: StepKind
    grasp_before: tuple[int, ...]
    grasp_after: tuple[int, ...]
    axis_world: np.ndarray
    angle: float
    orientation_before: np.ndarray
    orientation_after: np.ndarray
    translation_world: np.ndarray
    position_before: np.ndarray
    position_after: np.ndarray
    tips_before: np.ndarray
    tips_after: np.ndarray
    forces_world: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.forces_world is not None:
            object.__setattr__(
                self,
                "forces_world",
                checked_array(self.forces_world, (N_PROBES, 3), "forces", error=DriverConfigError),
            )
        try:
            kind = StepKind.from_code(self.kind)
        except ValueError as exc:
            raise PlanRejectedError([str(exc)]) from None
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "grasp_before", _grasp(self.grasp_before, "grasp_before"))
        object.__setattr__(self, "grasp_after", _grasp(self.grasp_after, "grasp_after"))
        object.__setattr__(self, "angle", float(self.angle))
        for name, shape in (
            ("axis_world", (3,)),
            ("orientation_before", (4,)),
            ("orientation_after", (4,)),
            ("translation_world", (3,)),
            ("position_before", (3,)),
            ("position_after", (3,)),
            ("tips_before", (N_PROBES, 3)),
            ("tips_after", (N_PROBES, 3)),
        ):
            object.__setattr__(
                self, name, checked_array(getattr(self, name), shape, name, error=_rejected)
            )


def _rejected(message: str) -> PlanRejectedError:
    return PlanRejectedError([message])


@dataclass(frozen=True, eq=False)
class DriverPlan:
    """A manipulation plan as the driver executes it (world frame, µm).

    Attributes
    ----------
    plan_id : str
    probe_ids : tuple of int
        Ids of the plan's probes, in order (expected 1..4).
    probe_axes_world : ndarray, shape (n_p, 3)
        The plan's probe axes (checked against the driver's stages).
    contact_ids : ndarray of int, shape (n_c,)
    contact_points_object : ndarray, shape (n_c, 3)
        Contact points, object frame [µm].
    start_orientation, goal_orientation : ndarray, shape (4,)
        Object→world ``[x, y, z, w]``.
    start_position, goal_position : ndarray, shape (3,)
        Object position c, world [µm].
    start_grasp : tuple of 4 int
    steps : tuple of PlanStep
    object_name : str
    object_radius : float
        Bounding radius of the object about its centre O [µm] (0: unknown; the contacts'
        largest distance from O is used then, see :attr:`clearance_radius`).
    probe_half_angles : ndarray, shape (n_p,)
        The plan's probe cone half-angles φ_k [rad], in ``probe_ids`` order; empty (or any
        entry 0) when the plan does not give them, and then the cone interlock
        (:func:`~probe_driver.validation.cone_problems`) cannot run.
    contact_normals_object : ndarray, shape (n_c, 3)
        Unit outward normals of the contacts, object frame; empty when the plan gives none.
    mu, f_max, f_pulloff : float
        The plan's friction coefficient [-], largest grasp force and pull-off force [µN]
        (0: not given). Only the disturbance model reads them.
    """

    plan_id: str
    probe_ids: tuple[int, ...]
    probe_axes_world: np.ndarray
    contact_ids: np.ndarray
    contact_points_object: np.ndarray
    start_orientation: np.ndarray
    start_position: np.ndarray
    start_grasp: tuple[int, ...]
    goal_orientation: np.ndarray
    goal_position: np.ndarray
    steps: tuple[PlanStep, ...]
    object_name: str = ""
    object_radius: float = 0.0
    probe_half_angles: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contact_normals_object: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    mu: float = 0.0
    f_max: float = 0.0
    f_pulloff: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "probe_ids", tuple(int(x) for x in self.probe_ids))
        normals = np.array(self.contact_normals_object, dtype=float).reshape(-1, 3)
        object.__setattr__(self, "contact_normals_object", normals)
        for name in ("mu", "f_max", "f_pulloff"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "object_radius", float(self.object_radius))
        half = np.array(self.probe_half_angles, dtype=float).reshape(-1)
        object.__setattr__(self, "probe_half_angles", half)
        axes = np.array(self.probe_axes_world, dtype=float).reshape(-1, 3)
        object.__setattr__(self, "probe_axes_world", axes)
        ids = np.array(self.contact_ids, dtype=np.int64).reshape(-1)
        pts = np.array(self.contact_points_object, dtype=float).reshape(-1, 3)
        if ids.shape[0] != pts.shape[0]:
            raise PlanRejectedError([f"{ids.shape[0]} contact ids but {pts.shape[0]} points"])
        object.__setattr__(self, "contact_ids", ids)
        object.__setattr__(self, "contact_points_object", pts)
        object.__setattr__(self, "start_grasp", _grasp(self.start_grasp, "start_grasp"))
        for name, shape in (
            ("start_orientation", (4,)),
            ("start_position", (3,)),
            ("goal_orientation", (4,)),
            ("goal_position", (3,)),
        ):
            object.__setattr__(
                self, name, checked_array(getattr(self, name), shape, name, error=_rejected)
            )
        object.__setattr__(self, "steps", tuple(self.steps))

    @property
    def clearance_radius(self) -> float:
        """Radius [µm] of a ball about O that holds the object: ``object_radius``, and at
        least the farthest contact point (they lie on the surface)."""
        pts = self.contact_points_object
        farthest = float(np.max(np.linalg.norm(pts, axis=1))) if len(pts) else 0.0
        return max(self.object_radius, farthest)

    def contact_points(self, grasp) -> np.ndarray:
        """Object-frame points of a grasp's contacts, shape (4, 3) [µm]; rows of idle = 0.

        Raises
        ------
        KeyError
            When a contact id is not among ``contact_ids``.
        """
        index = {int(c): i for i, c in enumerate(self.contact_ids)}
        points = np.zeros((N_PROBES, 3))
        for k, cid in enumerate(grasp):
            if cid:
                points[k] = self.contact_points_object[index[cid]]
        return points

    def contact_normals(self, grasp) -> np.ndarray | None:
        """Object-frame normals of a grasp's contacts, shape (4, 3); rows of idle = 0.

        None when the plan gives no normals.
        """
        if len(self.contact_normals_object) != len(self.contact_ids):
            return None
        index = {int(c): i for i, c in enumerate(self.contact_ids)}
        normals = np.zeros((N_PROBES, 3))
        for k, cid in enumerate(grasp):
            if cid:
                normals[k] = self.contact_normals_object[index[cid]]
        return normals


@dataclass(frozen=True, eq=False)
class DriverState:
    """What the driver holds still: tips, the object pose, and the grasp if it holds one.

    Attributes
    ----------
    tips_world : ndarray, shape (4, 3)
        Tip positions, world [µm].
    object_position : ndarray, shape (3,), or None
        Object position c, world [µm]; None before any object was placed.
    object_orientation : ndarray, shape (4,), or None
        Object→world ``[x, y, z, w]``; None before any object was placed.
    grasp : tuple of 4 int, or None
        Contact ids of the probes holding the object; None when it holds no object.
    true_position : ndarray, shape (3,), or None
        Where the object really is, world [µm], when a disturbance profile moved it off
        the nominal pose above (None: it is exactly there, the ``ideal`` profile).
    true_orientation : ndarray, shape (4,), or None
        Object→world ``[x, y, z, w]`` of the real object (None as above).
    reseat_angle : float
        A plan starting within this angle [rad] (and ``reseat_distance`` [µm]) of the true
        pose, with the held grasp, is accepted: the grasp is re-seated on the plan's start
        contacts first (:func:`reseat_segment`). 0 (``ideal``): the plan must start exactly
        at the nominal held pose.
    reseat_distance : float
        [µm], see ``reseat_angle``.
    """

    tips_world: np.ndarray
    object_position: np.ndarray | None = None
    object_orientation: np.ndarray | None = None
    grasp: tuple[int, ...] | None = None
    true_position: np.ndarray | None = None
    true_orientation: np.ndarray | None = None
    reseat_angle: float = 0.0
    reseat_distance: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "tips_world",
            checked_array(self.tips_world, (N_PROBES, 3), "tips", error=DriverConfigError),
        )
        if self.object_position is not None:
            object.__setattr__(
                self,
                "object_position",
                checked_array(self.object_position, (3,), "c", error=DriverConfigError),
            )
        if self.object_orientation is not None:
            q = checked_array(self.object_orientation, (4,), "q", error=DriverConfigError)
            object.__setattr__(self, "object_orientation", q)
        if self.grasp is not None:
            object.__setattr__(self, "grasp", tuple(int(x) for x in self.grasp))

    @property
    def holding(self) -> bool:
        """True when the probes hold an object (a grasp is set)."""
        return self.grasp is not None
