"""Plan records (frozen dataclasses) and the ``probe-plan/1`` JSON form (docs/planning.md, "Plans").

A :class:`Plan` is self-contained: besides the steps it carries the object, the contact
points, the probe geometry and the parameters, so that anyone can re-check it without the
graph it came from. Units: µm, µN, rad; quaternions ``[x, y, z, w]``; orientations map
object-frame vectors to the world frame.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common.probes import N_PROBES
from probe_common.rotations import checked_quaternion
from probe_common.steps import StepKind
from probe_planner.core.errors import ConfigError, InvalidRequestError
from probe_planner.core.params import PlannerParams

FORMAT = "probe-plan/1"
#: The parameters a probe-plan/1 document names at the top of ``params``
#: (docs/planning.md, "Plans"); the complete set follows under ``params.all``. A document
#: without ``all`` is read from these.
DOCUMENT_PARAMS = (
    "half_angle",
    "margin",
    "mu",
    "f_max",
    "f_pulloff",
    "gait_cost",
    "adhesion",
    "sampling",
    "generations",
    "theta_samp",
)

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def checked_vec3(value: Any, name: str) -> Vec3:
    """Three finite numbers as a tuple of floats, or :class:`InvalidRequestError` naming them."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InvalidRequestError(f"{name} must be 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _quat(value: Any, name: str) -> Quat:
    """A document's quaternion, checked and normalised (:func:`checked_quaternion`)."""
    return checked_quaternion(value, name)


@dataclass(frozen=True)
class Grasp:
    """Contact id per probe 1..4 (``0`` = idle). A planner grasp has exactly one idle probe.

    Attributes
    ----------
    contacts : tuple of 4 int
        ``contacts[k]`` is the contact id (1..n_c) touched by probe ``k + 1``, or 0.
    """

    contacts: tuple[int, int, int, int]

    def __post_init__(self) -> None:
        c = tuple(int(x) for x in self.contacts)
        if len(c) != N_PROBES or any(x < 0 for x in c):
            raise InvalidRequestError(f"a grasp is 4 contact ids >= 0, got {self.contacts!r}")
        used = [x for x in c if x]
        if len(used) != len(set(used)):
            raise InvalidRequestError(f"a contact point holds one probe at most: {c}")
        object.__setattr__(self, "contacts", c)

    @property
    def active_probes(self) -> tuple[int, ...]:
        """0-based indices of the probes in contact."""
        return tuple(k for k, c in enumerate(self.contacts) if c)

    @property
    def idle_probes(self) -> tuple[int, ...]:
        """0-based indices of the idle probes."""
        return tuple(k for k, c in enumerate(self.contacts) if not c)

    def to_list(self) -> list[int]:
        return list(self.contacts)


@dataclass(frozen=True)
class RotateStep:
    """The three grasping probes rotate the object about a world-frame axis.

    ``orientation_after = rot(axis_world, angle) · orientation_before``.
    """

    grasp: Grasp
    axis_world: Vec3
    angle: float  # [rad], right-handed about axis_world
    orientation_before: Quat
    orientation_after: Quat
    position: Vec3  # object position c during the step, world [µm]
    kind: StepKind = field(default=StepKind.ROTATE, init=False)

    @property
    def cost(self) -> float:
        return abs(self.angle)


@dataclass(frozen=True)
class GaitStep:
    """Finger gait at fixed orientation: the idle probe attaches, one grasping probe detaches.

    ``forces[k]`` is the force set-point of probe ``k + 1`` on the object while the detaching
    probe pulls off (world frame [µN]), or ``None`` for probes without a set-point.
    """

    orientation: Quat
    grasp_before: Grasp
    grasp_after: Grasp
    forces: tuple[Vec3 | None, Vec3 | None, Vec3 | None, Vec3 | None]
    position: Vec3
    gait_cost: float = math.pi
    kind: StepKind = field(default=StepKind.GAIT, init=False)

    @property
    def attaching_probe(self) -> int:
        """0-based index of the probe that attaches."""
        (k,) = set(self.grasp_after.active_probes) - set(self.grasp_before.active_probes)
        return k

    @property
    def detaching_probe(self) -> int:
        """0-based index of the probe that detaches."""
        (k,) = set(self.grasp_before.active_probes) - set(self.grasp_after.active_probes)
        return k

    @property
    def cost(self) -> float:
        return self.gait_cost


@dataclass(frozen=True)
class TranslateStep:
    """All engaged probes translate the object by ``delta`` (world frame [µm])."""

    grasp: Grasp
    orientation: Quat
    position_before: Vec3
    delta: Vec3
    kind: StepKind = field(default=StepKind.TRANSLATE, init=False)

    @property
    def position_after(self) -> Vec3:
        return tuple(float(a + b) for a, b in zip(self.position_before, self.delta, strict=True))

    @property
    def cost(self) -> float:
        return 0.0


Step = RotateStep | GaitStep | TranslateStep


@dataclass(frozen=True)
class Plan:
    """A complete manipulation plan.

    Attributes
    ----------
    object_name : str
        Object name (bundled name or mesh file stem).
    mesh : str
        Portable name of the mesh file: its path relative to the objects directory it
        came from (``"cam.ply"``, ``"parts/gear.stl"``), never a host path
        (:attr:`probe_planner.core.mesh.ObjectModel.resource`).
    center_mesh : Vec3
        Origin of the object frame O (centre of mass) in mesh coordinates [µm].
    params : PlannerParams
    probe_axes_world : ndarray, shape (4, 3)
        Unit probe axes, tip → body, world frame.
    probe_half_angles, probe_lengths : ndarray, shape (4,)
        Cone half-angles [rad] and modelled cone heights [µm].
    contact_points, contact_normals : ndarray, shape (n_c, 3)
        Contact points [µm] and unit outward normals, object frame; contact id = row + 1.
    start_orientation, goal_orientation : Quat
    start_position, goal_position : Vec3
        Object position c, world frame [µm].
    start_grasp : Grasp
    steps : tuple of Step
    mesh_sha256 : str
        SHA-256 (hex) of the mesh file's bytes; "" when unknown.
    mesh_repairs : tuple of str
        What the loader repaired or assumed about the mesh (``ObjectModel.repairs``: a
        filled hole, an open surface planned with its centre of mass bounded); JSON
        ``object.repairs``.
    goal_tolerance : float
        The request's goal tolerance [rad]: the plan ends within it of the goal (or of the
        equivalent goal below); JSON ``goal.tolerance``.
    goal_reached : Quat or None
        The orientation the plan ends at (None: exactly the goal); JSON ``goal.reached``,
        with its angle to the goal as ``goal.error`` [rad].
    goal_symmetry : dict or None
        When the plan ends at an orientation equivalent to the goal under the part's
        symmetry: ``{"mode", "kind", "rotation": [x, y, z, w] (object frame S; the plan
        ends at R_goal · S), "equivalent_orientations", "tolerance_um", "description"}``
        (JSON ``goal.symmetry``), so that a checker can verify the claim on the mesh.
    stats : dict
        Planning statistics (time, nodes expanded, graph sizes).
    """

    object_name: str
    mesh: str
    center_mesh: Vec3
    params: PlannerParams
    probe_axes_world: np.ndarray
    probe_half_angles: np.ndarray
    probe_lengths: np.ndarray
    contact_points: np.ndarray
    contact_normals: np.ndarray
    start_orientation: Quat
    start_position: Vec3
    start_grasp: Grasp
    goal_orientation: Quat
    goal_position: Vec3
    steps: tuple[Step, ...]
    mesh_sha256: str = ""
    mesh_repairs: tuple[str, ...] = ()
    goal_tolerance: float = 0.0
    goal_reached: Quat | None = None
    goal_symmetry: dict | None = None
    stats: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        for name in (
            "probe_axes_world",
            "probe_half_angles",
            "probe_lengths",
            "contact_points",
            "contact_normals",
        ):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def cost_rotation(self) -> float:
        """Sum of rotation angles [rad]."""
        return float(sum(s.cost for s in self.steps if s.kind is StepKind.ROTATE))

    @property
    def cost_gait(self) -> float:
        """Sum of finger-gaiting costs [rad]."""
        return float(sum(s.cost for s in self.steps if s.kind is StepKind.GAIT))

    @property
    def cost_total(self) -> float:
        return self.cost_rotation + self.cost_gait

    @property
    def n_gaits(self) -> int:
        return sum(1 for s in self.steps if s.kind is StepKind.GAIT)

    @property
    def final_grasp(self) -> Grasp:
        grasp = self.start_grasp
        for s in self.steps:
            if s.kind is StepKind.GAIT:
                grasp = s.grasp_after
        return grasp

    def summary(self) -> str:
        """A few human-readable lines: steps, costs, time."""
        lines = [
            f"plan for {self.object_name!r}: {len(self.steps)} steps "
            f"({sum(1 for s in self.steps if s.kind is StepKind.ROTATE)} rotations, "
            f"{self.n_gaits} gaits, "
            f"{sum(1 for s in self.steps if s.kind is StepKind.TRANSLATE)} translations)",
            f"  cost: rotation {self.cost_rotation:.4f} rad + gait {self.cost_gait:.4f} rad"
            f" = {self.cost_total:.4f} rad",
        ]
        if "planning_time_s" in self.stats:
            lines.append(f"  planning time: {self.stats['planning_time_s'] * 1e3:.1f} ms")
        for repair in self.mesh_repairs:
            lines.append(f"  mesh: {repair}")
        if self.goal_symmetry is not None:
            q = ", ".join(f"{v:+.4f}" for v in self.goal_symmetry["rotation"])
            lines.append(
                f"  goal reached up to symmetry: R_goal · S, S = [{q}] "
                f"({self.goal_symmetry['description']})"
            )
        if self.goal_tolerance > 0:
            err = math.degrees(_goal_error(self))
            lines.append(
                f"  goal tolerance {math.degrees(self.goal_tolerance):.2f} deg: "
                f"ends {err:.2f} deg from the goal"
            )
        lines.append(f"  start grasp {self.start_grasp.to_list()}")
        for i, s in enumerate(self.steps, 1):
            if s.kind is StepKind.ROTATE:
                ax = ", ".join(f"{v:+.3f}" for v in s.axis_world)
                lines.append(
                    f"  {i:3d}. rotate {math.degrees(s.angle):7.2f} deg about [{ax}]"
                    f"  grasp {s.grasp.to_list()}"
                )
            elif s.kind is StepKind.GAIT:
                lines.append(
                    f"  {i:3d}. gait   probe {s.attaching_probe + 1} attaches, "
                    f"probe {s.detaching_probe + 1} detaches -> {s.grasp_after.to_list()}"
                )
            else:
                d = ", ".join(f"{v:+.1f}" for v in s.delta)
                lines.append(f"  {i:3d}. translate by [{d}] um")
        return "\n".join(lines)


def object_rotation(q: Quat) -> Rotation:
    """scipy Rotation of an ``[x, y, z, w]`` quaternion (object→world)."""
    return Rotation.from_quat(np.asarray(q, dtype=float))


def tip_positions(plan: Plan, grasp: Grasp, orientation: Quat, position: Vec3) -> np.ndarray:
    """Tip positions of the grasping probes (NaN rows for idle ones).

    Returns
    -------
    tips_world : ndarray, shape (4, 3) [µm]
        ``c + R p`` for each probe in contact; NaN for idle probes (the driver decides
        where an idle probe waits).
    """
    rot = object_rotation(orientation)
    tips = np.full((N_PROBES, 3), np.nan)
    for k, cid in enumerate(grasp.contacts):
        if cid:
            tips[k] = np.asarray(position) + rot.apply(plan.contact_points[cid - 1])
    return tips


# --------------------------------------------------------------------------------------
# JSON (probe-plan/1)


def _step_to_dict(step: Step) -> dict:
    if step.kind is StepKind.ROTATE:
        return {
            "kind": "rotate",
            "grasp": step.grasp.to_list(),
            "axis": list(step.axis_world),
            "angle": step.angle,
            "orientation_before": list(step.orientation_before),
            "orientation_after": list(step.orientation_after),
            "position": list(step.position),
        }
    if step.kind is StepKind.GAIT:
        return {
            "kind": "gait",
            "orientation": list(step.orientation),
            "grasp_before": step.grasp_before.to_list(),
            "grasp_after": step.grasp_after.to_list(),
            "forces": [None if f is None else list(f) for f in step.forces],
            "position": list(step.position),
            "cost": step.gait_cost,
        }
    return {
        "kind": "translate",
        "delta": list(step.delta),
        "grasp": step.grasp.to_list(),
        "orientation": list(step.orientation),
        "position_before": list(step.position_before),
    }


def _goal_error(plan: Plan) -> float:
    """Geodesic angle [rad] between where the plan ends and the goal it aims at (the
    equivalent goal ``R_goal · S`` when a symmetry is claimed)."""
    if plan.goal_reached is None:
        return 0.0
    goal = object_rotation(plan.goal_orientation)
    if plan.goal_symmetry is not None:
        goal = goal * object_rotation(plan.goal_symmetry["rotation"])
    return float((object_rotation(plan.goal_reached) * goal.inv()).magnitude())


def goal_summary(plan: Plan) -> str:
    """``"; ..."`` clauses saying how the plan meets its goal when not exactly ("" if it
    does): the symmetry rotation used, the final orientation error under a tolerance."""
    out = ""
    if plan.goal_symmetry is not None:
        q = ", ".join(f"{v:.4f}" for v in plan.goal_symmetry["rotation"])
        out += (
            f"; goal reached up to the part's symmetry: R_goal · S, S = [{q}] "
            f"({plan.goal_symmetry['description']})"
        )
    if plan.goal_tolerance > 0:
        out += (
            f"; ends {math.degrees(_goal_error(plan)):.2f} deg from the goal "
            f"(tolerance {math.degrees(plan.goal_tolerance):.2f} deg)"
        )
    return out


def plan_to_dict(plan: Plan) -> dict:
    """The ``probe-plan/1`` document of a plan (plain JSON types)."""
    p = plan.params
    return {
        "format": FORMAT,
        "object": {
            "name": plan.object_name,
            "mesh": plan.mesh,
            "mesh_sha256": plan.mesh_sha256,
            "center": list(plan.center_mesh),
            "repairs": list(plan.mesh_repairs),
        },
        "params": {
            **{name: getattr(p, name) for name in DOCUMENT_PARAMS},
            "all": p.to_dict(),
        },
        "probes": [
            {
                "id": k + 1,
                "axis": plan.probe_axes_world[k].tolist(),
                "half_angle": float(plan.probe_half_angles[k]),
                "length": float(plan.probe_lengths[k]),
            }
            for k in range(N_PROBES)
        ],
        "contacts": [
            {"id": i + 1, "point": pt.tolist(), "normal": nm.tolist()}
            for i, (pt, nm) in enumerate(
                zip(plan.contact_points, plan.contact_normals, strict=True)
            )
        ],
        "start": {
            "orientation": list(plan.start_orientation),
            "position": list(plan.start_position),
            "grasp": plan.start_grasp.to_list(),
        },
        "goal": {
            "orientation": list(plan.goal_orientation),
            "position": list(plan.goal_position),
            "tolerance": plan.goal_tolerance,
            **(
                {}
                if plan.goal_reached is None
                else {"reached": list(plan.goal_reached), "error": _goal_error(plan)}
            ),
            "symmetry": plan.goal_symmetry,
        },
        "steps": [_step_to_dict(s) for s in plan.steps],
        "cost": {
            "rotation": plan.cost_rotation,
            "gait": plan.cost_gait,
            "total": plan.cost_total,
        },
        "stats": plan.stats,
    }


def plan_to_json(plan: Plan, indent: int | None = 1) -> str:
    """Serialise to a ``probe-plan/1`` JSON string."""
    return json.dumps(plan_to_dict(plan), indent=indent, allow_nan=False)


def _grasp(value: Any, name: str) -> Grasp:
    if not isinstance(value, list | tuple) or len(value) != N_PROBES:
        raise InvalidRequestError(f"{name} must be a list of 4 contact ids, got {value!r}")
    return Grasp(tuple(int(v) for v in value))


def _step_from_dict(d: dict, index: int) -> Step:
    where = f"steps[{index}]"
    try:
        kind = d["kind"]
        if kind == "rotate":
            return RotateStep(
                grasp=_grasp(d["grasp"], f"{where}.grasp"),
                axis_world=checked_vec3(d["axis"], f"{where}.axis"),
                angle=float(d["angle"]),
                orientation_before=_quat(d["orientation_before"], f"{where}.orientation_before"),
                orientation_after=_quat(d["orientation_after"], f"{where}.orientation_after"),
                position=checked_vec3(d.get("position", [0.0, 0.0, 0.0]), f"{where}.position"),
            )
        if kind == "gait":
            forces = d.get("forces", [None] * N_PROBES)
            if len(forces) != N_PROBES:
                raise InvalidRequestError(f"{where}.forces must have 4 entries")
            return GaitStep(
                orientation=_quat(d["orientation"], f"{where}.orientation"),
                grasp_before=_grasp(d["grasp_before"], f"{where}.grasp_before"),
                grasp_after=_grasp(d["grasp_after"], f"{where}.grasp_after"),
                forces=tuple(
                    None if f is None else checked_vec3(f, f"{where}.forces[{k}]")
                    for k, f in enumerate(forces)
                ),
                position=checked_vec3(d.get("position", [0.0, 0.0, 0.0]), f"{where}.position"),
                gait_cost=float(d.get("cost", math.pi)),
            )
        if kind == "translate":
            return TranslateStep(
                grasp=_grasp(d.get("grasp", [0, 0, 0, 0]), f"{where}.grasp"),
                orientation=_quat(d.get("orientation", [0, 0, 0, 1]), f"{where}.orientation"),
                position_before=checked_vec3(
                    d.get("position_before", [0, 0, 0]), f"{where}.position"
                ),
                delta=checked_vec3(d["delta"], f"{where}.delta"),
            )
    except KeyError as exc:
        raise InvalidRequestError(f"{where} lacks the key {exc.args[0]!r}") from None
    raise InvalidRequestError(f"{where}.kind must be rotate, gait or translate, got {kind!r}")


def plan_from_dict(doc: dict) -> Plan:
    """Parse a ``probe-plan/1`` document (as produced by :func:`plan_to_dict`)."""
    if not isinstance(doc, dict):
        raise InvalidRequestError(f"not a {FORMAT} document (a JSON {type(doc).__name__})")
    if doc.get("format") != FORMAT:
        raise InvalidRequestError(f"not a {FORMAT} document (format = {doc.get('format')!r})")
    try:
        params_doc = doc["params"]
        params = (
            PlannerParams.from_dict(params_doc["all"])
            if "all" in params_doc
            else (PlannerParams(**{k: params_doc[k] for k in DOCUMENT_PARAMS}))
        )
        probes = sorted(doc["probes"], key=lambda p: p["id"])
        contacts = sorted(doc["contacts"], key=lambda c: c["id"])
        if [c["id"] for c in contacts] != list(range(1, len(contacts) + 1)):
            raise InvalidRequestError("contact ids must be 1..n_c")
        return Plan(
            object_name=str(doc["object"]["name"]),
            mesh=str(doc["object"]["mesh"]),
            center_mesh=checked_vec3(doc["object"]["center"], "object.center"),
            params=params,
            probe_axes_world=np.array([p["axis"] for p in probes], dtype=float),
            probe_half_angles=np.array([p["half_angle"] for p in probes], dtype=float),
            probe_lengths=np.array([p["length"] for p in probes], dtype=float),
            contact_points=np.array([c["point"] for c in contacts], dtype=float).reshape(-1, 3),
            contact_normals=np.array([c["normal"] for c in contacts], dtype=float).reshape(-1, 3),
            start_orientation=_quat(doc["start"]["orientation"], "start.orientation"),
            start_position=checked_vec3(doc["start"]["position"], "start.position"),
            start_grasp=_grasp(doc["start"]["grasp"], "start.grasp"),
            goal_orientation=_quat(doc["goal"]["orientation"], "goal.orientation"),
            goal_position=checked_vec3(doc["goal"]["position"], "goal.position"),
            steps=tuple(_step_from_dict(s, i) for i, s in enumerate(doc["steps"])),
            mesh_sha256=str(doc["object"].get("mesh_sha256", "")),
            mesh_repairs=tuple(str(r) for r in doc["object"].get("repairs", ())),
            goal_tolerance=float(doc["goal"].get("tolerance", 0.0)),
            goal_reached=(
                _quat(doc["goal"]["reached"], "goal.reached") if "reached" in doc["goal"] else None
            ),
            goal_symmetry=doc["goal"].get("symmetry"),
            stats=dict(doc.get("stats", {})),
        )
    except KeyError as exc:
        raise InvalidRequestError(f"{FORMAT} document lacks the key {exc.args[0]!r}") from None
    except ConfigError as exc:
        raise InvalidRequestError(f"{FORMAT} document has bad params: {exc}") from None


def plan_from_json(text: str) -> Plan:
    """Parse a ``probe-plan/1`` JSON string."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidRequestError(f"plan JSON is malformed: {exc}") from None
    return plan_from_dict(doc)
