"""Messages ↔ planning-core records: the only place the two meet.

Functions are named ``<target>_from_<source>`` (``plan_msg_from_plan``,
``point_from_msg``). ROS messages are SI (REP 103): metres, newtons, radians; the core is
micrometres and micronewtons. Every quantity crosses the unit boundary here and nowhere
else: ``m = µm / 1e6``, ``µm = m · 1e6``, and likewise ``N = µN / 1e6``. Quaternions keep the
``[x, y, z, w]`` order of both ``geometry_msgs/Quaternion`` and scipy; orientations map
object-frame vectors to the world frame.

Idle-probe tips
---------------
``ManipulationStep.tips_before``/``tips_after`` give a tip position for every probe, but the
plan only fixes where the *grasping* probes are (``c + R p``). An idle probe's tip is put at
its retracted point on its own axis, outside the object's bounding sphere::

    tip_k = c + (r + d_k) · a_k

with ``c`` the object position, ``r`` the object's bounding radius about O, ``d_k`` the
probe's retract distance and ``a_k`` its axis (tip → body, world). The point depends on the
object position only, so it is the same before and after every rotation and gait: the idle
tips are continuous from step to step, and never inside the object whatever its
orientation.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import PurePosixPath, PureWindowsPath
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
from probe_msgs.msg import (
    ContactPoint,
    GraphStats,
    ManipulationPlan,
    ManipulationStep,
    PlannerParameters,
    Probe,
)
from probe_msgs.srv import Plan as PlanSrv
from scipy.spatial.transform import Rotation
from std_msgs.msg import Header

from probe_common.probes import N_PROBES
from probe_common.ros.geometry_conversions import (
    Quat,
    Vec3,
    direction_from_msg,
    displacement_from_msg,
    force_from_msg,
    point_from_msg,
    point_msg_from_point,
    pose_from_msg,
    pose_msg_from_pose,
    quat_from_msg,
    quaternion_msg_from_quat,
    vector3_msg_from_direction,
    vector3_msg_from_displacement,
    vector3_msg_from_force,
)
from probe_common.rotations import checked_quaternion
from probe_common.steps import StepKind
from probe_common.units import UM_PER_M, UN_PER_N
from probe_planner.core.diagnosis import NoPathDiagnosis
from probe_planner.core.errors import ConfigError, InvalidRequestError
from probe_planner.core.intake import UNITS
from probe_planner.core.params import SAMPLINGS, PlannerParams
from probe_planner.core.plan import (
    GaitStep,
    Grasp,
    Plan,
    RotateStep,
    TranslateStep,
    plan_from_json,
    plan_to_dict,
    plan_to_json,
)
from probe_planner.core.request import GOAL_SYMMETRY_MODES, PlanRequest
from probe_planner.settings import ADHESION_MODELS, GENERATIONS_RANGE, adhesion_name

#: ``mesh_uri`` prefix of the bundled objects: a ROS resource URI (``resource_retriever``,
#: RViz and Foxglove resolve it on any host where ``probe_planner`` is installed).
BUNDLED_MESH_URI_PREFIX = "package://probe_planner/objects/"

#: Retract distance [µm] assumed for idle tips when none is given (the shipped layout's).
DEFAULT_RETRACT_DISTANCE = 150.0

#: Longest accepted ``object_name`` [characters]: far beyond any real relative path, and it
#: keeps a hostile name from reaching the file system (ENAMETOOLONG) or the log in full.
MAX_OBJECT_NAME_LENGTH = 1024

#: Longest accepted component of an ``object_name`` path [characters] (Linux NAME_MAX).
MAX_OBJECT_NAME_PART = 255

#: Longest accepted search time limit [s]: requests are planned one at a time, so one
#: request must not hold the service for longer than this.
MAX_TIME_LIMIT = 3600.0

#: Characters of a bad request value echoed in an error message (the rest is elided).
_ECHO_LENGTH = 80

# --------------------------------------------------------------------------------------
# Boundary checks


def _clip(text: str, limit: int = _ECHO_LENGTH) -> str:
    """``repr(text)``, elided after ``limit`` characters (for echoing request values)."""
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}... ({len(text)} characters)"


def _finite_point(msg: Point, name: str) -> Vec3:
    values = (msg.x, msg.y, msg.z)
    if not all(math.isfinite(v) for v in values):
        raise InvalidRequestError(f"{name} must be finite, got (x, y, z) = {values} m")
    return point_from_msg(msg)


# --------------------------------------------------------------------------------------
# Plan service request


@dataclass(frozen=True)
class PlanOverrides:
    """What a ``Plan`` request changes in the node's defaults (None: keep the default).

    Attributes
    ----------
    sampling : str or None
        ``"octa"`` or ``"ico"``.
    generations : int or None
        Number of generations N (1..8).
    adhesion : bool or None
        Worst-case adhesion model on gait edges.
    execute : bool
        Publish the plan on ``/execute`` when planning succeeds.
    include_json : bool
        Fill ``plan_json`` of the plan message (probe-plan/1 JSON).
    units : str or None
        Length unit of a user mesh file (a key of ``core.intake.UNITS``).
    body : int or None
        Which body (1 = largest) of a mesh file holding several.
    """

    sampling: str | None = None
    generations: int | None = None
    adhesion: bool | None = None
    execute: bool = False
    include_json: bool = False
    units: str | None = None
    body: int | None = None

    def resolve(self, defaults: PlannerParams) -> PlannerParams:
        """The planner parameters of this request: ``defaults`` with the overrides applied."""
        changes = {
            key: value
            for key, value in (
                ("sampling", self.sampling),
                ("generations", self.generations),
                ("adhesion", self.adhesion),
            )
            if value is not None
        }
        params = defaults.with_(**changes) if changes else defaults
        reach = params.generations * params.theta_samp
        if reach > math.pi + 1e-9:
            most = int((math.pi + 1e-9) // params.theta_samp)
            raise InvalidRequestError(
                f"generations {params.generations} at theta_samp {params.theta_samp:.4f} rad "
                f"reach {math.degrees(reach):.0f}°, beyond the half-turn: at most {most}"
            )
        return params


def request_from_plan_srv(req: PlanSrv.Request) -> tuple[str, PlanRequest, PlanOverrides]:
    """Validate a ``probe_msgs/srv/Plan`` request and turn it into core records.

    Every field is checked; all problems are reported together in one message, each naming
    its field. Positions are converted m → µm; quaternions within
    :data:`probe_common.rotations.MACHINE_TOLERANCE` of unit norm are normalised.

    Parameters
    ----------
    req : probe_msgs.srv.Plan.Request

    Returns
    -------
    object_name : str
        The requested object (resolved later against the bundled objects / objects_dir).
    request : PlanRequest
        Orientations ``[x, y, z, w]``, positions [µm], start grasp (None: planner chooses),
        time limit [s] (None: the node's default).
    overrides : PlanOverrides
        Sampling, generations, adhesion and units (None: the node's default), the body
        (None: the file must hold one), and ``execute``.

    Raises
    ------
    InvalidRequestError
        NaN/inf values, zero or non-unit quaternions, a start_grasp that is not 0 or 4
        contact ids >= 0 (no contact twice), an unknown sampling or adhesion string,
        negative or too large generations, a negative, non-finite or too large
        (> :data:`MAX_TIME_LIMIT`) time limit, an empty or too long object name
        (> :data:`MAX_OBJECT_NAME_LENGTH`, or a path component > :data:`MAX_OBJECT_NAME_PART`),
        unknown units, a negative body.
    """
    problems: list[str] = []
    values: dict[str, Any] = {}

    def check(key: str, fn, *args) -> None:
        try:
            values[key] = fn(*args)
        except InvalidRequestError as exc:
            problems.append(str(exc))

    object_name = req.object_name.strip() if isinstance(req.object_name, str) else ""
    if not object_name:
        problems.append(
            "object_name is empty: give a bundled object name or a mesh file in the objects "
            "directory"
        )
    elif len(object_name) > MAX_OBJECT_NAME_LENGTH:
        problems.append(
            f"object_name is {len(object_name)} characters long, more than "
            f"{MAX_OBJECT_NAME_LENGTH}: {_clip(object_name)}"
        )
    else:
        longest = max(len(part) for part in object_name.replace("\\", "/").split("/"))
        if longest > MAX_OBJECT_NAME_PART:
            problems.append(
                f"object_name has a path component of {longest} characters, more than "
                f"{MAX_OBJECT_NAME_PART}: {_clip(object_name)}"
            )
    check(
        "start_orientation",
        checked_quaternion,
        quat_from_msg(req.start_orientation),
        "start_orientation",
    )
    check(
        "goal_orientation",
        checked_quaternion,
        quat_from_msg(req.goal_orientation),
        "goal_orientation",
    )
    check("start_position", _finite_point, req.start_position, "start_position")
    check("goal_position", _finite_point, req.goal_position, "goal_position")

    n_grasp = len(req.start_grasp)
    start_grasp = None
    if n_grasp == N_PROBES:
        grasp = [int(c) for c in req.start_grasp]
        used = [c for c in grasp if c]
        if any(c < 0 for c in grasp):
            problems.append(f"start_grasp entries must be contact ids >= 0 (0 = idle), got {grasp}")
        elif len(set(used)) != len(used):
            problems.append(f"start_grasp puts two probes on one contact: {grasp}")
        else:
            start_grasp = tuple(grasp)
    elif n_grasp:
        shown = [int(c) for c in req.start_grasp[: 2 * N_PROBES]]
        problems.append(
            f"start_grasp must be empty (the planner chooses) or 4 contact ids, one per probe; "
            f"got {n_grasp}: {shown}{' ...' if n_grasp > len(shown) else ''}"
        )

    sampling = req.sampling.strip() or None
    if sampling is not None and sampling not in SAMPLINGS:
        problems.append(
            f"sampling must be '' (node default), {' or '.join(repr(s) for s in SAMPLINGS)}, "
            f"got {_clip(req.sampling)}"
        )
    adhesion_text = req.adhesion.strip()
    adhesion = None
    if adhesion_text:
        if adhesion_text not in ADHESION_MODELS:
            problems.append(
                "adhesion must be '' (node default), 'none' or 'worst_case', "
                f"got {_clip(req.adhesion)}"
            )
        else:
            adhesion = ADHESION_MODELS[adhesion_text]
    lo, hi = GENERATIONS_RANGE
    generations = int(req.generations)
    if generations != 0 and not lo <= generations <= hi:
        problems.append(f"generations must be 0 (node default) or {lo}..{hi}, got {generations}")
    time_limit = float(req.time_limit)
    if not (math.isfinite(time_limit) and 0 <= time_limit <= MAX_TIME_LIMIT):
        problems.append(
            f"time_limit must be 0 (node default) or in (0, {MAX_TIME_LIMIT:g}] s, "
            f"got {time_limit!r}"
        )
    goal_symmetry = req.goal_symmetry.strip() or "auto"
    if goal_symmetry not in GOAL_SYMMETRY_MODES:
        problems.append(
            f"goal_symmetry must be '' (auto), 'auto' or 'none', got {_clip(req.goal_symmetry)}"
        )
    goal_tolerance = float(req.goal_tolerance)
    if not (math.isfinite(goal_tolerance) and 0 <= goal_tolerance < math.pi):
        problems.append(
            f"goal_tolerance must be an angle in [0, π) rad (0 = exact), got {goal_tolerance!r}"
        )
    units = req.units.strip() or None
    if units is not None and units not in UNITS:
        problems.append(
            f"units must be '' (node default) or one of {', '.join(UNITS)}, got {_clip(req.units)}"
        )
    body = int(req.body)
    if body < 0:
        problems.append(f"body must be 0 (a single-body file) or K >= 1 (1 = largest), got {body}")

    if problems:
        raise InvalidRequestError("invalid Plan request: " + "; ".join(problems))
    request = PlanRequest(
        start_orientation=values["start_orientation"],
        goal_orientation=values["goal_orientation"],
        start_position=values["start_position"],
        goal_position=values["goal_position"],
        start_grasp=start_grasp,
        time_limit=time_limit if time_limit > 0 else None,
        regrasp=bool(req.regrasp) and start_grasp is not None,
        goal_tolerance=goal_tolerance,
        goal_symmetry=goal_symmetry,
    )
    overrides = PlanOverrides(
        sampling=sampling,
        generations=generations or None,
        adhesion=adhesion,
        execute=bool(req.execute),
        include_json=bool(req.include_plan_json),
        units=units,
        body=body or None,
    )
    return object_name, request, overrides


def plan_srv_request_from_request(
    object_name: str, request: PlanRequest, overrides: PlanOverrides | None = None
) -> PlanSrv.Request:
    """The ``probe_msgs/srv/Plan`` request of core records (inverse of
    :func:`request_from_plan_srv`); None fields become the "node default" values."""
    overrides = overrides or PlanOverrides()
    adhesion = "" if overrides.adhesion is None else adhesion_name(overrides.adhesion)
    return PlanSrv.Request(
        object_name=object_name,
        start_orientation=quaternion_msg_from_quat(request.start_orientation),
        start_position=point_msg_from_point(request.start_position),
        goal_orientation=quaternion_msg_from_quat(request.goal_orientation),
        goal_position=point_msg_from_point(request.goal_position),
        start_grasp=[] if request.start_grasp is None else [int(c) for c in request.start_grasp],
        regrasp=bool(request.regrasp),
        sampling=overrides.sampling or "",
        generations=overrides.generations or 0,
        adhesion=adhesion,
        time_limit=float(request.time_limit or 0.0),
        goal_symmetry=request.goal_symmetry,
        goal_tolerance=float(request.goal_tolerance),
        include_plan_json=bool(overrides.include_json),
        execute=bool(overrides.execute),
        units=overrides.units or "",
        body=overrides.body or 0,
    )


# --------------------------------------------------------------------------------------
# Why there is no plan


def plan_response_fields_from_diagnosis(diagnosis: NoPathDiagnosis) -> dict[str, Any]:
    """The ``Plan`` response fields of a NO_PATH diagnosis (name → message value).

    Angles stay -1 (the message default) where the diagnosis has no orientation;
    ``closest_grasp`` is empty then.
    """
    d = diagnosis
    fields: dict[str, Any] = {
        "failure_kind": d.kind.value,
        "force_closure_triples": int(d.force_closure_triples),
        "start_grasps": int(d.start_grasps),
        "goal_grasps": int(d.goal_grasps),
        "reachable_nodes": int(d.reachable_nodes),
        "closest_grasp": [] if d.closest_grasp is None else [int(c) for c in d.closest_grasp],
    }
    if d.closest_orientation is not None:
        fields["closest_orientation"] = quaternion_msg_from_quat(d.closest_orientation)
        fields["closest_angle"] = float(d.closest_angle)
    if d.graspable_orientation is not None:
        fields["graspable_orientation"] = quaternion_msg_from_quat(d.graspable_orientation)
        fields["graspable_angle"] = float(d.graspable_angle)
    return fields


# --------------------------------------------------------------------------------------
# Graph statistics


def graph_stats_msg_from_stats(stats: Any, source: int | None = None) -> GraphStats:
    """Graph statistics (``core.graph.GraphStats`` or its ``to_dict()``) → ``GraphStats`` msg.

    Parameters
    ----------
    stats : GraphStats or dict
    source : int, optional
        ``GraphStats.SOURCE_*``: where this request's graph came from. Default: from the
        statistics' ``from_cache`` (``SOURCE_DISK_CACHE`` or ``SOURCE_BUILT``); the node
        passes ``SOURCE_MEMORY`` for a planner it already held.
    """
    d = stats.to_dict() if hasattr(stats, "to_dict") else dict(stats)
    if source is None:
        source = GraphStats.SOURCE_DISK_CACHE if d["from_cache"] else GraphStats.SOURCE_BUILT
    return GraphStats(
        sampling=str(d["sampling"]),
        generations=int(d["generations"]),
        adhesion=adhesion_name(bool(d["adhesion"])),
        contacts=int(d["contacts"]),
        orientations=int(d["orientations"]),
        elementary_rotations=int(d["elementary_rotations"]),
        nodes=int(d["nodes"]),
        rotation_edges=int(d["rotation_edges"]),
        gait_edges=int(d["gait_edges"]),
        build_time=float(d["build_time_s"]),
        source=int(source),
    )


# --------------------------------------------------------------------------------------
# Planner parameters and mesh references


def params_msg_from_params(params: PlannerParams) -> PlannerParameters:
    """:class:`PlannerParams` [µN] → ``probe_msgs/PlannerParameters`` [N]."""
    return PlannerParameters(
        half_angle=float(params.half_angle),
        margin=float(params.margin),
        friction_coefficient=float(params.mu),
        max_force=float(params.f_max) / UN_PER_N,
        pulloff_force=float(params.f_pulloff) / UN_PER_N,
        gait_cost=float(params.gait_cost),
        adhesion=adhesion_name(params.adhesion),
        sampling=params.sampling,
        generations=int(params.generations),
        theta_samp=float(params.theta_samp),
        target_contacts=int(params.n_contacts),
        pyramid_sides=int(params.pyramid_sides),
        collision_step=float(params.collision_step),
        collision_margin=float(params.collision_margin),
        contact_seed=int(params.contact_seed),
    )


def params_from_msg(msg: PlannerParameters) -> PlannerParams:
    """``probe_msgs/PlannerParameters`` [N] → :class:`PlannerParams` [µN].

    A message left at its defaults (``sampling == ""``: a plan made without the planner,
    e.g. by a test tool) gives the :class:`PlannerParams` defaults.

    Raises
    ------
    InvalidRequestError
        Values the planner would refuse (the message names them).
    """
    if not msg.sampling:
        return PlannerParams()
    if msg.adhesion not in ADHESION_MODELS:
        raise InvalidRequestError(
            f"plan params.adhesion must be 'none' or 'worst_case', got {_clip(msg.adhesion)}"
        )
    try:
        return PlannerParams(
            half_angle=float(msg.half_angle),
            margin=float(msg.margin),
            mu=float(msg.friction_coefficient),
            f_max=float(msg.max_force) * UN_PER_N,
            f_pulloff=float(msg.pulloff_force) * UN_PER_N,
            gait_cost=float(msg.gait_cost),
            adhesion=ADHESION_MODELS[msg.adhesion],
            sampling=str(msg.sampling),
            generations=int(msg.generations),
            theta_samp=float(msg.theta_samp),
            n_contacts=int(msg.target_contacts),
            pyramid_sides=int(msg.pyramid_sides),
            collision_step=float(msg.collision_step),
            collision_margin=float(msg.collision_margin),
            contact_seed=int(msg.contact_seed),
        )
    except ConfigError as exc:
        raise InvalidRequestError(f"plan message has bad parameters: {exc}") from None


def mesh_uri_from_resource(resource: str, *, bundled: bool, objects_uri: str = "") -> str:
    """The ``ManipulationPlan.mesh_uri`` of a mesh's portable name (never a host path).

    Parameters
    ----------
    resource : str
        The mesh file relative to its objects directory (``ObjectModel.resource``).
    bundled : bool
        The mesh is one of ``probe_planner``'s bundled objects: a ``package://`` URI.
    objects_uri : str
        Base URI where the planner's ``objects_dir`` is served (e.g.
        ``https://cell-7.example/objects/``); "" = none, and the relative path itself is
        the URI (a relative reference, to resolve in the receiver's objects directory).
    """
    if bundled:
        return BUNDLED_MESH_URI_PREFIX + resource
    if objects_uri:
        return objects_uri.rstrip("/") + "/" + resource
    return resource


def _portable_mesh(mesh: str) -> str:
    """A plan's mesh reference fit for a message: an absolute path (a plan built by hand
    or read from an old file) is cut to its file name, so no host path is sent."""
    if PurePosixPath(mesh).is_absolute() or PureWindowsPath(mesh).drive:
        return PurePosixPath(mesh.replace("\\", "/")).name
    return mesh


def resource_from_mesh_uri(mesh_uri: str) -> str:
    """The portable mesh name of a ``mesh_uri``: the file of a bundled-object URI, else the
    URI unchanged (inverse of :func:`mesh_uri_from_resource` without ``objects_uri``)."""
    if mesh_uri.startswith(BUNDLED_MESH_URI_PREFIX):
        return mesh_uri[len(BUNDLED_MESH_URI_PREFIX) :]
    return mesh_uri


# --------------------------------------------------------------------------------------
# Plans


def idle_tip_offsets(
    plan: Plan,
    object_radius: float | None = None,
    retract_distances: Sequence[float] | None = None,
) -> np.ndarray:
    """Offset of each probe's idle tip from the object position, world frame.

    Parameters
    ----------
    plan : Plan
    object_radius : float, optional
        Bounding radius of the object about O [µm]; default: the largest distance of a
        contact point from O (the contacts lie on the surface).
    retract_distances : sequence of 4 float, optional
        How far each idle probe backs off [µm]; default :data:`DEFAULT_RETRACT_DISTANCE`.

    Returns
    -------
    offsets_world : ndarray, shape (4, 3) [µm]
        ``(r + d_k) · a_k``: an idle tip sits at ``c + offsets_world[k]``.
    """
    if object_radius is None:
        points = np.asarray(plan.contact_points).reshape(-1, 3)
        object_radius = float(np.max(np.linalg.norm(points, axis=1))) if len(points) else 0.0
    retract = np.broadcast_to(
        np.asarray(
            DEFAULT_RETRACT_DISTANCE if retract_distances is None else retract_distances,
            dtype=float,
        ),
        (N_PROBES,),
    )
    return (float(object_radius) + retract)[:, None] * np.asarray(plan.probe_axes_world)


def _tips(plan: Plan, grasp: Grasp, quat: Quat, position: Vec3, idle_offsets: np.ndarray):
    """Tip of every probe, world [µm], shape (4, 3): ``c + R p`` or the idle point."""
    c = np.asarray(position, dtype=float)
    tips = c + idle_offsets
    active = list(grasp.active_probes)
    if active:
        ids = np.array([grasp.contacts[k] for k in active]) - 1
        tips[active] = c + Rotation.from_quat(quat).apply(plan.contact_points[ids])
    return [point_msg_from_point(t) for t in tips]


def step_msg_from_step(step, plan: Plan, idle_offsets: np.ndarray) -> ManipulationStep:
    """One core step → ``probe_msgs/ManipulationStep`` (SI), with tips and force set-points.

    Parameters
    ----------
    step : RotateStep, GaitStep or TranslateStep
    plan : Plan
        The plan the step belongs to (contact points for the tips).
    idle_offsets : ndarray, shape (4, 3) [µm]
        See :func:`idle_tip_offsets`.
    """
    zero = Vector3()
    forces = [zero] * N_PROBES
    valid = [False] * N_PROBES
    if step.kind is StepKind.ROTATE:
        before = after = step.grasp
        q_before, q_after = step.orientation_before, step.orientation_after
        c_before = c_after = step.position
        axis, angle, translation = vector3_msg_from_direction(step.axis_world), step.angle, zero
    elif step.kind is StepKind.GAIT:
        before, after = step.grasp_before, step.grasp_after
        q_before = q_after = step.orientation
        c_before = c_after = step.position
        axis, angle, translation = zero, 0.0, zero
        for k, f in enumerate(step.forces):
            if f is not None:
                forces[k], valid[k] = vector3_msg_from_force(f), True
    else:
        before = after = step.grasp
        q_before = q_after = step.orientation
        c_before, c_after = step.position_before, step.position_after
        axis, angle = zero, 0.0
        translation = vector3_msg_from_displacement(step.delta)
    return ManipulationStep(
        kind=step.kind.code,
        grasp_before=before.to_list(),
        grasp_after=after.to_list(),
        axis=axis,
        angle=float(angle),
        orientation_before=quaternion_msg_from_quat(q_before),
        orientation_after=quaternion_msg_from_quat(q_after),
        translation=translation,
        position_before=point_msg_from_point(c_before),
        position_after=point_msg_from_point(c_after),
        tips_before=_tips(plan, before, q_before, c_before, idle_offsets),
        tips_after=_tips(plan, after, q_after, c_after, idle_offsets),
        forces=forces,
        force_valid=valid,
        cost=float(step.cost),
    )


def plan_msg_from_plan(
    plan: Plan,
    frame_id: str,
    stamp: Time,
    plan_id: str,
    *,
    object_radius: float | None = None,
    retract_distances: Sequence[float] | None = None,
    mesh_uri: str | None = None,
    include_json: bool = False,
) -> ManipulationPlan:
    """A core :class:`Plan` → ``probe_msgs/ManipulationPlan`` (SI).

    Parameters
    ----------
    plan : Plan
    frame_id : str
        World frame name (``header.frame_id``).
    stamp : builtin_interfaces.msg.Time
        When the plan was made.
    plan_id : str
        Unique id of the plan.
    object_radius, retract_distances : optional
        Where idle tips are put (see the module docstring and :func:`idle_tip_offsets`).
    mesh_uri : str, optional
        Where the mesh is served (:func:`mesh_uri_from_resource`); default ``plan.mesh``,
        the portable relative name.
    include_json : bool
        Also fill ``plan_json`` with the compact ``probe-plan/1`` document (µm, µN, with
        the planning statistics); it roughly triples the message, so only on request.

    Returns
    -------
    ManipulationPlan
        Lengths in metres, forces in newtons; every field but ``plan_json`` filled.
    """
    offsets = idle_tip_offsets(plan, object_radius, retract_distances)
    if object_radius is None:  # the contacts' bound, as idle_tip_offsets uses
        points = np.asarray(plan.contact_points).reshape(-1, 3)
        object_radius = float(np.max(np.linalg.norm(points, axis=1))) if len(points) else 0.0
    return ManipulationPlan(
        header=Header(stamp=stamp, frame_id=frame_id),
        plan_id=plan_id,
        object_name=plan.object_name,
        mesh_uri=_portable_mesh(plan.mesh) if mesh_uri is None else mesh_uri,
        mesh_sha256=plan.mesh_sha256,
        object_center=point_msg_from_point(plan.center_mesh),
        object_radius=float(object_radius) / UM_PER_M,
        probes=[
            Probe(
                id=k + 1,
                axis=vector3_msg_from_direction(plan.probe_axes_world[k]),
                half_angle=float(plan.probe_half_angles[k]),
                length=float(plan.probe_lengths[k]) / UM_PER_M,
            )
            for k in range(N_PROBES)
        ],
        contacts=[
            ContactPoint(
                id=i + 1, point=point_msg_from_point(p), normal=vector3_msg_from_direction(n)
            )
            for i, (p, n) in enumerate(zip(plan.contact_points, plan.contact_normals, strict=True))
        ],
        start=pose_msg_from_pose(plan.start_position, plan.start_orientation),
        goal=pose_msg_from_pose(plan.goal_position, plan.goal_orientation),
        start_grasp=plan.start_grasp.to_list(),
        steps=[step_msg_from_step(s, plan, offsets) for s in plan.steps],
        cost_rotation=plan.cost_rotation,
        cost_gait=plan.cost_gait,
        cost_total=plan.cost_total,
        params=params_msg_from_params(plan.params),
        plan_json=plan_to_json(plan, indent=None) if include_json else "",
    )


def _grasp_from_msg(values, name: str) -> Grasp:
    ids = [int(v) for v in values]
    if len(ids) != N_PROBES or any(c < 0 for c in ids):
        raise InvalidRequestError(f"{name} must be 4 contact ids >= 0 (0 = idle), got {ids}")
    return Grasp(tuple(ids))


def _step_from_msg(msg: ManipulationStep, index: int):
    where = f"steps[{index}]"
    before = _grasp_from_msg(msg.grasp_before, f"{where}.grasp_before")
    q_before = checked_quaternion(
        quat_from_msg(msg.orientation_before), f"{where}.orientation_before"
    )
    c_before = point_from_msg(msg.position_before)
    if msg.kind == ManipulationStep.KIND_ROTATE:
        return RotateStep(
            grasp=before,
            axis_world=direction_from_msg(msg.axis),
            angle=float(msg.angle),
            orientation_before=q_before,
            orientation_after=checked_quaternion(
                quat_from_msg(msg.orientation_after), f"{where}.orientation_after"
            ),
            position=c_before,
        )
    if msg.kind == ManipulationStep.KIND_GAIT:
        return GaitStep(
            orientation=q_before,
            grasp_before=before,
            grasp_after=_grasp_from_msg(msg.grasp_after, f"{where}.grasp_after"),
            forces=tuple(
                force_from_msg(f) if ok else None
                for f, ok in zip(msg.forces, msg.force_valid, strict=True)
            ),
            position=c_before,
            gait_cost=float(msg.cost),
        )
    if msg.kind == ManipulationStep.KIND_TRANSLATE:
        return TranslateStep(
            grasp=before,
            orientation=q_before,
            position_before=c_before,
            delta=displacement_from_msg(msg.translation),
        )
    raise InvalidRequestError(
        f"{where}.kind must be 0 (rotate), 1 (gait) or 2 (translate), got {msg.kind}"
    )


def plan_from_plan_msg(msg: ManipulationPlan, *, use_json: bool = True) -> Plan:
    """A ``probe_msgs/ManipulationPlan`` → core :class:`Plan` [µm, µN].

    Parameters
    ----------
    msg : ManipulationPlan
    use_json : bool
        Parse ``plan_json`` when it is not empty (exact, and it carries the planning
        statistics). With False, or an empty ``plan_json``, the plan is rebuilt from the
        message fields, parameters included (``params``; a message whose ``params`` were
        left empty takes the :class:`PlannerParams` defaults, with ``half_angle`` from
        probe 1 and ``gait_cost`` from the first gait step); ``stats`` is empty; tips are
        not read (they are derived); ``mesh`` is :func:`resource_from_mesh_uri`.

    Raises
    ------
    InvalidRequestError
        Malformed JSON, probes that are not ids 1..4, contact ids that are not 1..n_c,
        non-unit quaternions, unknown step kinds.
    """
    if use_json and msg.plan_json:
        return plan_from_json(msg.plan_json)
    probes = sorted(msg.probes, key=lambda p: p.id)
    if [p.id for p in probes] != list(range(1, N_PROBES + 1)):
        raise InvalidRequestError(f"plan probes must be ids 1..4, got {[p.id for p in msg.probes]}")
    contacts = sorted(msg.contacts, key=lambda c: c.id)
    if [c.id for c in contacts] != list(range(1, len(contacts) + 1)):
        raise InvalidRequestError("plan contact ids must be 1..n_c")
    params = params_from_msg(msg.params)
    if not msg.params.sampling:  # no parameters sent: what the fields tell, defaults else
        gait_costs = [s.cost for s in msg.steps if s.kind == ManipulationStep.KIND_GAIT]
        try:
            params = params.with_(
                half_angle=float(probes[0].half_angle) or params.half_angle,
                gait_cost=float(gait_costs[0]) if gait_costs else params.gait_cost,
            )
        except ConfigError as exc:
            raise InvalidRequestError(f"plan message has bad parameters: {exc}") from None
    start_position, start_q = pose_from_msg(msg.start)
    goal_position, goal_q = pose_from_msg(msg.goal)
    return Plan(
        object_name=msg.object_name,
        mesh=resource_from_mesh_uri(msg.mesh_uri),
        center_mesh=point_from_msg(msg.object_center),
        params=params,
        probe_axes_world=np.array([direction_from_msg(p.axis) for p in probes]),
        probe_half_angles=np.array([p.half_angle for p in probes], dtype=float),
        probe_lengths=np.array([p.length * UM_PER_M for p in probes], dtype=float),
        contact_points=np.array([point_from_msg(c.point) for c in contacts]).reshape(-1, 3),
        contact_normals=np.array([direction_from_msg(c.normal) for c in contacts]).reshape(-1, 3),
        start_orientation=checked_quaternion(start_q, "start.orientation"),
        start_position=start_position,
        start_grasp=_grasp_from_msg(msg.start_grasp, "start_grasp"),
        goal_orientation=checked_quaternion(goal_q, "goal.orientation"),
        goal_position=goal_position,
        steps=tuple(_step_from_msg(s, i) for i, s in enumerate(msg.steps)),
        mesh_sha256=str(msg.mesh_sha256),
        stats={},
    )


def plan_document_from_msg(msg: ManipulationPlan) -> dict:
    """The ``probe-plan/1`` document (dict) of a plan message: ``plan_json`` parsed when it
    is there, else rebuilt from the fields (:func:`plan_from_plan_msg`; no statistics).

    What recorders and viewers use, so that they need no JSON copy on the wire.

    Raises
    ------
    InvalidRequestError
        As :func:`plan_from_plan_msg`.
    """
    if msg.plan_json:
        try:
            doc = json.loads(msg.plan_json)
        except json.JSONDecodeError as exc:
            raise InvalidRequestError(f"plan JSON is malformed: {exc}") from None
        if isinstance(doc, dict):
            return doc
    return plan_to_dict(plan_from_plan_msg(msg, use_json=False))
