"""Why there is no plan, in terms an operator can act on.

When :meth:`Planner.plan <probe_planner.core.planner.Planner.plan>` finds no plan, it
raises a :class:`~probe_planner.core.errors.NoPathError` whose ``diagnosis`` is a
:class:`NoPathDiagnosis`, computed here and only then (nothing of it costs a successful
query anything):

- the failure kind (:class:`FailureKind`), decided in this order: no force-closure triple
  among the contacts; no node in the graph; no eligible grasp at the start; none at the
  goal; no start grasp can rotate into a sampled orientation (nor straight into the goal);
  no sampled node near the goal can rotate into it; the start's part of the graph does
  not reach the goal;
- the counts that explain it: contacts, contact triples and force-closure triples, graph
  nodes, eligible grasps at the start and at the goal, nodes that rotate into the goal,
  nodes and orientations reachable from the start;
- the **closest reachable orientation**: among the orientations of the nodes reachable
  from the start layer in the query graph (breadth-first order from the search's source,
  read off the base graph in place), the one nearest the goal by geodesic angle, with that angle
  and a grasp that holds the part there. Planning to it gives the best the cell can do;
- for an ungraspable start (or goal), the **nearest graspable orientation**: the nearest
  orientation that has an eligible grasp, among the sampled orientations that have one
  and points along the geodesics from the start towards the nearest of them (so it can be
  nearer than any sample); when no sampled orientation has one, among a fixed, seeded
  Haar-uniform sample of SO(3).

The query graph searched is rebuilt for this (with the wider join of the planner's retry,
``connect_k_retry``), so the diagnosis describes exactly the graph whose search failed.
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from probe_common.rotations import geodesic_angle
from probe_planner.core import eligibility, search
from probe_planner.core.cell_model import CellModel
from probe_planner.core.errors import NoPathError
from probe_planner.core.graph import ManipulationGraph
from probe_planner.core.grasp_catalogue import GraspCatalogue
from probe_planner.core.request import PlanRequest
from probe_planner.core.sampling import OrientationSet

#: Format tag of the JSON document of a failed plan (``probe-plan --output`` on exit 3).
NO_PLAN_FORMAT = "probe-no-plan/1"

#: Graspable sampled orientations nearest the start whose geodesics from it are refined.
REFINE_NEAREST = 8
#: Points per refined geodesic (excluding the start, including the sample).
REFINE_STEPS = 16
#: Size and seed of the Haar-uniform sample searched when no sampled orientation is graspable.
RANDOM_ORIENTATIONS = 512
RANDOM_SEED = 0


class FailureKind(enum.Enum):
    """Why no plan joins the start to the goal (the ``failure_kind`` of ``/plan``)."""

    #: No three contact points form a force-closure grasp: the graph is empty.
    NO_FORCE_CLOSURE = "NO_FORCE_CLOSURE"
    #: Force-closure triples exist, but no grasp is eligible at any sampled orientation.
    EMPTY_GRAPH = "EMPTY_GRAPH"
    #: No grasp is eligible (accessible, cones apart, force closure) at the start.
    START_UNGRASPABLE = "START_UNGRASPABLE"
    #: No grasp is eligible at the goal orientation.
    GOAL_UNGRASPABLE = "GOAL_UNGRASPABLE"
    #: No start grasp can rotate into a nearby sampled orientation, nor into the goal.
    START_ISOLATED = "START_ISOLATED"
    #: No node at the sampled orientations near the goal can rotate into it.
    GOAL_ISOLATED = "GOAL_ISOLATED"
    #: Both ends are joined to the graph, in parts that do not meet.
    GOAL_UNREACHABLE = "GOAL_UNREACHABLE"


Quat = tuple[float, float, float, float]


class Planner(Protocol):
    """What the diagnosis reads of a :class:`probe_planner.core.planner.Planner`.

    Named here, not imported: the planner calls the diagnosis when it finds no plan, so an
    import the other way would make a cycle.
    """

    cell: CellModel
    catalogue: GraspCatalogue
    graph: ManipulationGraph
    oset: OrientationSet
    connect_k: int
    connect_k_retry: int

    def eligible_at(self, quat: np.ndarray) -> np.ndarray: ...

    def build_query(self, request: PlanRequest, *, connect_k: int | None = ...) -> Any: ...


@dataclass(frozen=True)
class NoPathDiagnosis:
    """What an operator needs to know about a failed plan.

    Attributes
    ----------
    kind : FailureKind
    reason : str
        The search's own explanation (the first part of the error message).
    contacts, triples, force_closure_triples : int
        Contact points, contact triples, and triples that are force-closure grasps.
    graph_nodes : int
        (Orientation, grasp) nodes of the graph.
    start_grasps, goal_grasps : int
        Grasps eligible at the start and at the goal orientation.
    goal_targets : int
        Nodes of the query graph that can rotate into the goal.
    reachable_nodes, reachable_orientations : int
        Nodes and distinct orientations reachable from the start (start layer included).
    closest_orientation : tuple of 4 float or None
        Reachable orientation nearest the goal, ``[x, y, z, w]`` (None: nothing reachable).
    closest_angle : float or None
        Its geodesic angle to the goal [rad].
    closest_grasp : tuple of 4 int or None
        A grasp (contact id per probe, 0 = idle) that holds the part there.
    graspable_orientation : tuple of 4 float or None
        For ``START_UNGRASPABLE`` (``GOAL_UNGRASPABLE``): the nearest orientation to the
        start (goal) with an eligible grasp; None otherwise or when none was found.
    graspable_angle : float or None
        Its geodesic angle from the start (goal) [rad].
    """

    kind: FailureKind
    reason: str
    contacts: int
    triples: int
    force_closure_triples: int
    graph_nodes: int
    start_grasps: int
    goal_grasps: int
    goal_targets: int = 0
    reachable_nodes: int = 0
    reachable_orientations: int = 0
    closest_orientation: Quat | None = None
    closest_angle: float | None = None
    closest_grasp: tuple[int, int, int, int] | None = None
    graspable_orientation: Quat | None = None
    graspable_angle: float | None = None

    def counts(self) -> str:
        """The counts as one phrase."""
        return (
            f"{self.contacts} contacts, {self.force_closure_triples} of {self.triples} "
            f"triples force closure, {self.graph_nodes} graph nodes, {self.start_grasps} "
            f"eligible grasps at the start and {self.goal_grasps} at the goal, "
            f"{self.reachable_nodes} nodes reachable from the start"
        )

    def hints(self) -> list[str]:
        """What the operator can do, as short phrases (closest / graspable orientation)."""
        out = []
        if self.kind is FailureKind.NO_FORCE_CLOSURE:
            out.append(f"no three of the {self.contacts} contacts form a force-closure grasp")
        elif self.kind is FailureKind.EMPTY_GRAPH:
            where = "any sampled orientation"
            if self.graspable_orientation is None:
                where += f" nor at {RANDOM_ORIENTATIONS} random ones"
            out.append(f"no grasp is eligible at {where}")
        if self.graspable_orientation is not None:
            end = "goal" if self.kind is FailureKind.GOAL_UNGRASPABLE else "start"
            out.append(
                f"the nearest orientation with an eligible grasp is "
                f"{_quat_text(self.graspable_orientation)}, "
                f"{math.degrees(self.graspable_angle):.1f}° from the {end}"
            )
        if self.closest_orientation is not None:
            out.append(
                f"the closest reachable orientation is {_quat_text(self.closest_orientation)}, "
                f"{math.degrees(self.closest_angle):.1f}° from the goal (grasp "
                f"{list(self.closest_grasp)})"
            )
        return out

    def message(self) -> str:
        """One line: reason; counts; hints."""
        return "; ".join([self.reason, self.counts(), *self.hints()])

    def to_dict(self) -> dict:
        """Plain-JSON dict (angles in rad and degrees, kind by name)."""
        d = asdict(self)
        d["kind"] = self.kind.value
        for key in ("closest", "graspable"):
            angle = d[f"{key}_angle"]
            d[f"{key}_angle_deg"] = None if angle is None else math.degrees(angle)
            for field in (f"{key}_orientation", f"{key}_grasp"):
                if d.get(field) is not None:
                    d[field] = list(d[field])
        return d


def _quat_text(q) -> str:
    return "[" + ", ".join(f"{v:.4f}" for v in q) + "]"


def _eligible_any(planner: Planner, quats: np.ndarray) -> np.ndarray:
    """Whether each orientation (M, 4) has an eligible grasp, shape (M,)."""
    if len(quats) == 0 or len(planner.catalogue) == 0:
        return np.zeros(len(quats), dtype=bool)
    R = Rotation.from_quat(quats).as_matrix()
    acc = eligibility.accessible_contacts(planner.cell, R)
    free = eligibility.cones_free_static(planner.cell, R, acc)
    return eligibility.eligible_grasps(planner.cell, planner.catalogue, acc, free).any(axis=1)


def nearest_graspable(planner: Planner, q: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The nearest orientation to ``q`` that has an eligible grasp, and its angle [rad].

    Candidates: the sampled orientations that hold graph nodes, and points along the
    geodesics from ``q`` towards the :data:`REFINE_NEAREST` nearest of them; when no
    sampled orientation has a node, a seeded Haar-uniform sample of
    :data:`RANDOM_ORIENTATIONS` orientations (and the geodesics towards its nearest
    graspable ones). None when no candidate is graspable.
    """
    quats = np.asarray(planner.oset.quaternions)
    has_node = np.bincount(planner.graph.node_orient, minlength=len(quats)) > 0
    candidates = quats[has_node]
    if len(candidates) == 0:
        rng = np.random.default_rng(RANDOM_SEED)
        sample = Rotation.random(RANDOM_ORIENTATIONS, rng=rng).as_quat()
        candidates = sample[_eligible_any(planner, sample)]
    if len(candidates) == 0:
        return None
    angles = geodesic_angle(candidates, q[None, :])
    order = np.argsort(angles, kind="stable")[:REFINE_NEAREST]
    # Points along each geodesic from q to a graspable candidate: the first graspable one
    # can be nearer than the candidate itself.
    t = np.linspace(0.0, 1.0, REFINE_STEPS + 1)[1:]
    points = []
    for i in order:
        slerp = Slerp([0.0, 1.0], Rotation.from_quat(np.stack([q, candidates[i]])))
        points.append(slerp(t).as_quat())
    refined = np.concatenate(points) if points else np.zeros((0, 4))
    ok = _eligible_any(planner, refined)
    pool = np.concatenate([candidates[order], refined[ok]])
    pool_angles = geodesic_angle(pool, q[None, :])
    best = int(np.argmin(pool_angles))
    return pool[best], float(pool_angles[best])


def _canonical(q: np.ndarray) -> Quat:
    """``q`` with w ≥ 0 (q and −q are one orientation), as plain floats."""
    q = np.asarray(q, dtype=float)
    q = -q if q[3] < 0 else q
    x, y, z, w = (float(v) for v in q)
    return (x, y, z, w)


def diagnose(planner: Planner, request: PlanRequest, error: NoPathError) -> NoPathDiagnosis:
    """Explain a failed :meth:`Planner.plan` (see the module docstring).

    Parameters
    ----------
    planner : Planner
        The planner whose search failed (its lock held by the caller: the query buffers
        are reused).
    request : PlanRequest
    error : NoPathError
        The search's error; its text becomes :attr:`NoPathDiagnosis.reason`.
    """
    cell, cat, g = planner.cell, planner.catalogue, planner.graph
    q_s = np.asarray(request.start_orientation, dtype=float)
    q_g = np.asarray(request.goal_orientation, dtype=float)
    start_rows = planner.eligible_at(q_s)
    goal_rows = planner.eligible_at(q_g)
    table = cell.stability
    base = {
        "reason": str(error),
        "contacts": int(cell.n_contacts),
        "triples": len(table.triples),
        "force_closure_triples": int(np.count_nonzero(table.is_fc)),
        "graph_nodes": int(g.n_nodes),
        "start_grasps": len(start_rows),
        "goal_grasps": len(goal_rows),
    }
    if base["force_closure_triples"] == 0:
        return NoPathDiagnosis(kind=FailureKind.NO_FORCE_CLOSURE, **base)
    if len(start_rows) == 0:
        kind = FailureKind.EMPTY_GRAPH if g.n_nodes == 0 else FailureKind.START_UNGRASPABLE
        found = nearest_graspable(planner, q_s)
        if found is None:
            return NoPathDiagnosis(kind=kind, **base)
        return NoPathDiagnosis(
            kind=kind,
            graspable_orientation=_canonical(found[0]),
            graspable_angle=found[1],
            **base,
        )

    k = max(planner.connect_k, planner.connect_k_retry)
    query = planner.build_query(request, connect_k=k)
    qg = query.graph
    (source,) = qg.sources
    reached = search.breadth_first_order(qg, int(source))
    reached = reached[reached != query.super_source]
    n_base = g.n_nodes
    in_base = reached[reached < n_base]
    orient = np.unique(g.node_orient[in_base])
    candidates = [np.asarray(planner.oset.quaternions)[orient]]
    # Temporary nodes: the start layer and the local patch (one orientation per layer).
    temp = reached[reached >= n_base]
    _, first = np.unique(query.node_orient_key[temp], return_index=True)
    if len(temp):
        candidates.append(np.array([query.node_quat(int(temp[i])) for i in first]))
    quats = np.concatenate(candidates).reshape(-1, 4)
    angles = geodesic_angle(quats, q_g[None, :])
    best = int(np.argmin(angles))
    if best < len(orient):
        at = in_base[g.node_orient[in_base] == orient[best]][0]
    else:
        at = temp[first[best - len(orient)]]
    grasp = tuple(int(c) for c in cat.contacts[int(query.node_grasp[at])])
    reach = {
        "goal_targets": len(np.unique(qg.targets)),
        "reachable_nodes": len(reached),
        "reachable_orientations": len(quats),
        "closest_orientation": _canonical(quats[best]),
        "closest_angle": float(angles[best]),
        "closest_grasp": grasp,
    }
    start_layer_only = bool(np.all(reached >= n_base))
    if len(goal_rows) == 0:
        kind = FailureKind.GOAL_UNGRASPABLE
        if g.n_nodes == 0:
            kind = FailureKind.EMPTY_GRAPH
        found = nearest_graspable(planner, q_g)
        if found is not None:
            reach["graspable_orientation"] = _canonical(found[0])
            reach["graspable_angle"] = found[1]
    elif g.n_nodes == 0:
        kind = FailureKind.EMPTY_GRAPH
    elif start_layer_only:
        kind = FailureKind.START_ISOLATED
    elif len(qg.targets) == 0:
        kind = FailureKind.GOAL_ISOLATED
    else:
        kind = FailureKind.GOAL_UNREACHABLE
    return NoPathDiagnosis(kind=kind, **base, **reach)


def with_diagnosis(planner: Planner, request: PlanRequest, error: NoPathError) -> NoPathError:
    """A :class:`NoPathError` with the one-line message and ``diagnosis`` of ``error``."""
    try:
        d = diagnose(planner, request, error)
    except Exception as exc:  # a failed explanation must not turn NO_PATH into INTERNAL
        return NoPathError(f"{error} (no diagnosis: {type(exc).__name__}: {exc})")
    return NoPathError(d.message(), diagnosis=d)


def no_plan_document(
    error: NoPathError, request: PlanRequest, *, object_name: str, mesh: str
) -> dict:
    """The JSON document (``probe-no-plan/1``) of a failed plan.

    Keys: ``format``, ``error_code`` (``NO_PATH``), ``failure_kind``, ``message``,
    ``object`` (name, mesh), ``start`` and ``goal`` (orientation ``[x, y, z, w]``,
    position [µm]), ``diagnosis`` (:meth:`NoPathDiagnosis.to_dict`, or null).
    """
    d = error.diagnosis
    return {
        "format": NO_PLAN_FORMAT,
        "error_code": error.code,
        "failure_kind": None if d is None else d.kind.value,
        "message": str(error),
        "object": {"name": object_name, "mesh": mesh},
        "start": {
            "orientation": list(request.start_orientation),
            "position": list(request.start_position),
            "grasp": None if request.start_grasp is None else list(request.start_grasp),
        },
        "goal": {
            "orientation": list(request.goal_orientation),
            "position": list(request.goal_position),
        },
        "diagnosis": None if d is None else d.to_dict(),
    }


def no_plan_to_json(error: NoPathError, request: PlanRequest, *, object_name: str, mesh: str):
    """:func:`no_plan_document` as indented JSON text."""
    return json.dumps(
        no_plan_document(error, request, object_name=object_name, mesh=mesh), indent=1
    )
