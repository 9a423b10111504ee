"""A "no plan" that helps the operator: kinds, counts, closest reachable orientation.

The closest reachable orientation is checked against brute force (every node scipy's
Dijkstra reaches from the query's source, angles by scipy's Rotation) and by planning to
it; the nearest graspable orientation against every sampled orientation; empty graphs
(no force-closure triple, no node) answer NO_PATH with their counts, never a traceback.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh
from scipy.sparse.csgraph import dijkstra
from scipy.spatial.transform import Rotation

from probe_common.probes import default_probe_set
from probe_planner.analysis.layouts import candidate_layouts, probe_set_with_axes
from probe_planner.core.contacts import ContactSet
from probe_planner.core.diagnosis import FailureKind, NoPathDiagnosis, no_plan_document
from probe_planner.core.errors import IneligibleGraspError, MeshError, NoPathError
from probe_planner.core.mesh import load_object
from probe_planner.core.objects import load_bundled
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import plan_to_json
from probe_planner.core.planner import Planner
from probe_planner.core.request import PlanRequest
from probe_planner.core.transitions import gait_pairs

IDENTITY = (0.0, 0.0, 0.0, 1.0)
#: Tried in order for a goal the two-generation (30°) tetrahedral cam graph cannot reach.
CANDIDATE_GOALS = [
    tuple(float(v) for v in Rotation.from_euler(axis, deg, degrees=True).as_quat())
    for deg in (30, 60, 90, 120, 180)
    for axis in "xyz"
]


def _angle(qa, qb) -> float:
    return float((Rotation.from_quat(qa).inv() * Rotation.from_quat(qb)).magnitude())


def _tetrahedral():
    (axes,) = [c.axes_world for c in candidate_layouts() if c.name == "tetrahedral"]
    return probe_set_with_axes(default_probe_set(), axes)


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    # Two generations on the tetrahedral layout: small, fast, and its components are small
    # (docs/reach.md), so some goals inside the sampled ball are out of the start's reach,
    # the case the closest reachable orientation is for. The square default reaches them.
    return Planner(
        load_bundled("cam"),
        _tetrahedral(),
        PlannerParams(generations=2, theta_samp=math.pi / 6),
        cache_dir=tmp_path_factory.mktemp("cache"),
    )


def _failure(planner, request) -> NoPathError:
    with pytest.raises(NoPathError) as info:
        planner.plan(request)
    return info.value


def _goal_of_kind(planner, kind: FailureKind, closer: bool = False):
    """A candidate goal failing with ``kind`` (and, with ``closer``, whose closest reachable
    orientation is nearer the goal than the start is)."""
    for goal in CANDIDATE_GOALS:
        try:
            planner.plan(PlanRequest(IDENTITY, goal))
        except NoPathError as exc:
            d = exc.diagnosis
            if d.kind is kind and (not closer or d.closest_angle < _angle(IDENTITY, goal) - 0.1):
                return goal
    pytest.fail(f"no candidate goal fails with {kind} on the two-generation tetrahedral cam graph")


def test_closest_reachable_orientation_is_reachable_and_closest_by_brute_force(
    planner, plan_checker
):
    goal = _goal_of_kind(planner, FailureKind.GOAL_UNREACHABLE, closer=True)
    request = PlanRequest(IDENTITY, goal)
    error = _failure(planner, request)
    d = error.diagnosis
    assert isinstance(d, NoPathDiagnosis) and d.closest_orientation is not None

    # Brute force: every node Dijkstra reaches from the source of the query graph that was
    # searched (the wider join of the retry), each one's orientation, each angle.
    k = max(planner.connect_k, planner.connect_k_retry)
    query = planner.build_query(request, connect_k=k)
    dist = dijkstra(query.graph.adjacency, directed=True, indices=query.graph.sources[0])
    reached = [v for v in np.flatnonzero(np.isfinite(dist)) if v != query.super_source]
    assert not set(reached) & set(query.graph.targets.tolist())  # indeed no plan
    angles = np.array([_angle(query.node_quat(v), goal) for v in reached])
    best = reached[int(np.argmin(angles))]
    assert d.reachable_nodes == len(reached)
    assert d.closest_angle == pytest.approx(float(angles.min()), abs=1e-9)
    assert _angle(d.closest_orientation, query.node_quat(best)) < 1e-9

    # Verified reachable: the planner plans to it, with the grasp reported holding it.
    assert planner.explain_grasp(d.closest_grasp, np.array(d.closest_orientation)) == ""
    plan = planner.plan(PlanRequest(IDENTITY, d.closest_orientation))
    plan_checker(json.loads(plan_to_json(plan)))
    assert _angle(plan.steps[-1].orientation_after, d.closest_orientation) < 1e-9

    # The message names the kind's reason, the counts and the orientation, on one line.
    text = str(error)
    assert "\n" not in text and text.startswith("the goal is not reachable")
    assert f"{d.contacts} contacts" in text and "closest reachable orientation" in text
    assert f"{np.degrees(d.closest_angle):.1f}° from the goal" in text
    assert d.start_grasps == len(planner.eligible_at(np.array(IDENTITY)))
    assert d.goal_grasps == len(planner.eligible_at(np.array(goal)))
    assert d.force_closure_triples == int(planner.cell.stability.is_fc.sum())


def test_ungraspable_start_reports_the_nearest_graspable_orientation(tmp_path):
    # A box at the identity faces the tetrahedral probes with its edges: nothing is eligible.
    planner = Planner(_box(tmp_path), _tetrahedral(), PlannerParams(generations=1))
    start = np.array(IDENTITY)
    assert len(planner.eligible_at(start)) == 0, "the box is now graspable at the identity"
    d = _failure(planner, PlanRequest(IDENTITY, CANDIDATE_GOALS[0])).diagnosis
    assert d.kind is FailureKind.START_UNGRASPABLE and d.start_grasps == 0
    assert d.closest_orientation is None and d.reachable_nodes == 0
    q = np.array(d.graspable_orientation)
    assert len(planner.eligible_at(q)) > 0
    assert d.graspable_angle == pytest.approx(_angle(start, q), abs=1e-9)
    # No farther than the nearest sampled orientation with an eligible grasp (brute force).
    sampled = [
        _angle(start, s)
        for s in planner.oset.quaternions
        if len(planner.eligible_at(np.asarray(s))) > 0
    ]
    assert sampled and d.graspable_angle <= min(sampled) + 1e-12
    assert f"{np.degrees(d.graspable_angle):.1f}° from the start" in d.message()


def test_no_plan_document_is_json_with_the_diagnosis(planner):
    goal = _goal_of_kind(planner, FailureKind.GOAL_UNREACHABLE)
    request = PlanRequest(IDENTITY, goal)
    error = _failure(planner, request)
    doc = json.loads(
        json.dumps(no_plan_document(error, request, object_name="cam", mesh="cam.ply"))
    )
    assert doc["format"] == "probe-no-plan/1" and doc["error_code"] == "NO_PATH"
    assert doc["failure_kind"] == "GOAL_UNREACHABLE"
    assert doc["diagnosis"]["closest_angle_deg"] == pytest.approx(
        np.degrees(error.diagnosis.closest_angle)
    )
    assert len(doc["diagnosis"]["closest_orientation"]) == 4


def _box(tmp_path, size=(300.0, 200.0, 150.0)):
    path = tmp_path / "box.stl"
    path.write_bytes(trimesh.creation.box(size).export(file_type="stl"))
    return load_object(path)


def test_no_force_closure_triple_is_a_clean_no_path(tmp_path):
    """Four contacts on one face: no triple is force closure, the graph is empty."""
    obj = _box(tmp_path)
    points = np.array([[x, y, 75.0] for x in (-50.0, 50.0) for y in (-40.0, 40.0)])
    contacts = ContactSet(
        points=points,
        normals=np.tile([0.0, 0.0, 1.0], (4, 1)),
        face_index=np.zeros(4, dtype=int),
        kind=["flat"] * 4,
        region=np.zeros(4, dtype=int),
        n_target=4,
    )
    planner = Planner(obj, default_probe_set(), PlannerParams(generations=1), contacts=contacts)
    assert planner.graph.n_nodes == 0 and len(planner.catalogue) == 0
    d = _failure(planner, PlanRequest(IDENTITY, CANDIDATE_GOALS[0])).diagnosis
    assert d.kind is FailureKind.NO_FORCE_CLOSURE
    assert (d.contacts, d.triples, d.force_closure_triples, d.graph_nodes) == (4, 4, 0, 0)
    assert "no three of the 4 contacts form a force-closure grasp" in d.message()
    # A given start grasp is explained, not looked up in an empty catalogue.
    with pytest.raises(IneligibleGraspError, match="not a force-closure grasp"):
        planner.plan(PlanRequest(IDENTITY, CANDIDATE_GOALS[0], start_grasp=(1, 2, 3, 0)))


def test_a_graph_without_nodes_is_a_clean_no_path(tmp_path):
    """The thin plate of the issue (355 × 3 × 355 µm): no node at one generation."""
    planner = Planner(
        _box(tmp_path, (355.0, 3.0, 355.0)), default_probe_set(), PlannerParams(generations=1)
    )
    assert planner.graph.n_nodes == 0, "the plate now has nodes: pick a harder part"
    d = _failure(planner, PlanRequest(IDENTITY, CANDIDATE_GOALS[0])).diagnosis
    assert d.kind is FailureKind.EMPTY_GRAPH
    assert d.graph_nodes == 0 and d.force_closure_triples > 0
    assert "no grasp is eligible at any sampled orientation" in d.message()


def test_gait_pairs_of_no_nodes_is_empty(planner):
    """The traceback of the issue: add.reduceat on zero entries."""
    empty = np.zeros(0, dtype=np.int64)
    free = np.zeros((1, 6, planner.cell.n_contacts, planner.cell.n_contacts), dtype=bool)
    src, dst = gait_pairs(planner.cell, planner.catalogue, empty, empty, free)
    assert len(src) == len(dst) == 0


def test_a_part_without_usable_contacts_is_bad_mesh_naming_it(tmp_path):
    obj = _box(tmp_path)
    contacts = ContactSet(
        points=np.zeros((0, 3)),
        normals=np.zeros((0, 3)),
        face_index=[],
        kind=[],
        region=[],
        n_target=44,
    )
    with pytest.raises(MeshError, match=r"object 'box' .* offers 0 usable contact points"):
        Planner(obj, default_probe_set(), PlannerParams(generations=1), contacts=contacts)
