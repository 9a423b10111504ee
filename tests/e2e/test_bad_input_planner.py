"""Bad-input corpus against a running planner node (``/plan``) in its own OS process.

One ``probe-planner`` process serves the whole module (its own namespace, a temporary graph
cache and objects directory, N = 3, ``cam`` preloaded, small mesh limits), so a crash on a
bad request shows as a dead process. Each corpus case sends one bad request from this
process, asserts the specific ``error_code`` and a message naming the problem (and bounded
in length, however big the bad value), and then that the node still plans a valid request.

Fixture-time choices, so the corpus does not depend on the core's sampling details: the
goals (one reachable with a gait, one answering ``NO_PATH``) are found by asking the node;
a non-force-closure triple and an inaccessible one are found with the core's own
``Planner.explain_grasp`` on the graph the node cached.
"""

from __future__ import annotations

import itertools
import math
import re
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from helpers.ros import PlannerProcess, planner_process
from scipy.spatial.transform import Rotation

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

OBJECT = "cam"
GENERATIONS = 3
#: Node limits on user meshes: cam (17.5 kB, 912 triangles) fits, big.obj / dense.stl don't.
MAX_MESH_BYTES = 100_000
MAX_MESH_FACES = 1000
#: Every error message stays short, whatever the size of the bad value.
MAX_MESSAGE_LENGTH = 2000
#: Tried in order at fixture time for a reachable goal (with a gait) and a NO_PATH one.
CANDIDATE_GOALS = [
    tuple(float(v) for v in Rotation.from_euler(axis, deg, degrees=True).as_quat())
    for deg in (90, 120, 60, 150, 180)
    for axis in "yxz"
]
IDENTITY = (0.0, 0.0, 0.0, 1.0)


# --------------------------------------------------------------------------------------
# Objects directory


def _mesh(vertices, faces):
    import trimesh

    return trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), process=False)


def _write_objects(objects_dir: Path, outside_dir: Path) -> None:
    """The user mesh files of the corpus (and links out of the directory)."""
    import trimesh

    box = trimesh.creation.box((200.0, 150.0, 100.0))
    square = [(0, 0, 0), (100, 0, 0), (0, 100, 0), (100, 100, 0)]
    files = {
        # open and flat: no volume to hold, whatever the repair
        "open_sheet.stl": _mesh(square, [(0, 1, 2), (1, 3, 2)]),
        # degenerate: a closed tetrahedron whose four vertices are coplanar (zero volume)
        "flat_tet.stl": _mesh(square, [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]),
        # every triangle of zero area
        "collinear.stl": _mesh([(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)]),
        # valid but 1280 triangles > MAX_MESH_FACES (64 kB < MAX_MESH_BYTES)
        "dense.stl": trimesh.creation.icosphere(subdivisions=3, radius=150.0),
    }
    for name, mesh in files.items():
        (objects_dir / name).write_bytes(mesh.export(file_type="stl"))
    # valid box, 12 triangles, but more bytes than MAX_MESH_BYTES (comment lines)
    obj_text = box.export(file_type="obj")
    (objects_dir / "big.obj").write_text("# padding\n" * (MAX_MESH_BYTES // 10 + 1) + obj_text)
    (objects_dir / "empty.stl").write_bytes(b"")
    (objects_dir / "garbage.stl").write_bytes(np.random.default_rng(6).bytes(4096))
    (objects_dir / "text.stl").write_text("this is not a mesh\n" * 20)
    # escapes: a file link and a directory link pointing outside objects_dir
    secret = outside_dir / "secret.stl"
    secret.write_bytes(box.export(file_type="stl"))
    (objects_dir / "escape.stl").symlink_to(secret)
    (objects_dir / "outside").symlink_to(outside_dir, target_is_directory=True)
    (objects_dir / "loop.stl").symlink_to(objects_dir / "loop.stl")
    (objects_dir / "folder.stl").mkdir()


# --------------------------------------------------------------------------------------
# The planner process and a client


@dataclass
class Planner(PlannerProcess):
    """The planner process and its client, plus the fixture-time choices."""

    goal: tuple = ()
    unreachable: tuple = ()
    grasps: dict = field(default_factory=dict)


def plan_request(goal=None, **fields):
    """A ``Plan`` request for ``cam`` from the identity; ``fields`` override (tuples of 4
    become quaternions, tuples of 3 points)."""
    from geometry_msgs.msg import Point, Quaternion
    from probe_msgs.srv import Plan

    req = Plan.Request(object_name=OBJECT)
    if goal is not None:
        fields = {"goal_orientation": goal, **fields}
    for key, value in fields.items():
        if isinstance(value, tuple) and len(value) == 4:
            value = Quaternion(x=value[0], y=value[1], z=value[2], w=value[3])
        elif isinstance(value, tuple) and len(value) == 3:
            value = Point(x=value[0], y=value[1], z=value[2])
        setattr(req, key, value)
    return req


def _find_grasps(cache_dir: Path) -> dict:
    """A non-force-closure triple and an inaccessible (but force-closure) one at the
    identity, from the core's own explanation on the graph the node cached."""
    from probe_common.probes import default_probe_set
    from probe_planner.core.objects import load_bundled
    from probe_planner.core.params import PlannerParams
    from probe_planner.core.planner import Planner as CorePlanner

    core = CorePlanner(
        load_bundled(OBJECT),
        default_probe_set(),
        PlannerParams(generations=GENERATIONS),
        cache_dir=cache_dir,
    )
    found = {}
    identity = np.array(IDENTITY)
    for a, b, c in itertools.combinations(range(1, core.cell.n_contacts + 1), 3):
        for grasp in ((a, b, c, 0), (0, a, b, c)):
            why = core.explain_grasp(grasp, identity)
            if "force-closure" in why:
                found.setdefault("non_fc", list(grasp))
            elif "cannot access" in why:
                found.setdefault("inaccessible", list(grasp))
        if len(found) == 2:
            return found
    raise AssertionError(f"{OBJECT} has no non-force-closure or no inaccessible triple: {found}")


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    objects_dir = tmp_path_factory.mktemp("objects")
    _write_objects(objects_dir, tmp_path_factory.mktemp("outside"))
    cache_dir = tmp_path_factory.mktemp("cache")
    params = {
        "cache_dir": str(cache_dir),
        "objects_dir": str(objects_dir),
        "default_generations": str(GENERATIONS),
        "default_time_limit": "30.0",
        "preload": f"['{OBJECT}']",
        "max_mesh_bytes": str(MAX_MESH_BYTES),
        "max_mesh_faces": str(MAX_MESH_FACES),
    }
    with planner_process(
        params,
        tmp_path_factory.mktemp("log") / "planner.log",
        namespace=f"/bad_input_{uuid.uuid4().hex[:8]}",
        client_name="bad_input_client",
        cls=Planner,
    ) as p:
        reached = []
        for goal in CANDIDATE_GOALS:
            response = p.call(plan_request(goal))
            if response.success:
                reached.append((response.plan.cost_gait > 0, goal))
            elif response.error_code == "NO_PATH" and not p.unreachable:
                p.unreachable = goal
        assert reached and p.unreachable, f"reached {reached}, NO_PATH {p.unreachable}"
        p.goal = max(reached, key=lambda r: r[0])[1]  # with a gait if there is one
        p.grasps = _find_grasps(cache_dir)
        yield p


def _angle(qa, qb) -> float:
    return (Rotation.from_quat(qa).inv() * Rotation.from_quat(qb)).magnitude()


def assert_still_serving(planner: Planner) -> None:
    """The process is alive and plans a valid request to its goal."""
    assert planner.alive(), planner.output()[-4000:]
    response = planner.call(plan_request(planner.goal))
    assert response.success, f"{response.error_code}: {response.message}"
    last = response.plan.steps[-1].orientation_after
    assert _angle([last.x, last.y, last.z, last.w], planner.goal) < 1e-9


# --------------------------------------------------------------------------------------
# The corpus: case -> (request fields, error_code, message regex)

NAN, INF = math.nan, math.inf
LONG = 100 * 1024  # characters of the over-long strings

CASES = {
    # numbers
    "nan in start quaternion": (
        {"start_orientation": (NAN, 0.0, 0.0, 1.0)},
        "INVALID_REQUEST",
        r"start_orientation must be finite, got \(x, y, z, w\) = \(nan, 0, 0, 1\)",
    ),
    "nan in goal quaternion": (
        {"goal_orientation": (0.0, 0.0, NAN, NAN)},
        "INVALID_REQUEST",
        r"goal_orientation must be finite",
    ),
    "inf in start quaternion": (
        {"start_orientation": (INF, 0.0, 0.0, 1.0)},
        "INVALID_REQUEST",
        r"start_orientation must be finite, got \(x, y, z, w\) = \(inf, 0, 0, 1\)",
    ),
    "-inf in goal quaternion": (
        {"goal_orientation": (0.0, -INF, 0.0, 1.0)},
        "INVALID_REQUEST",
        r"goal_orientation must be finite.*-inf",
    ),
    "nan in start position": (
        {"start_position": (0.0, NAN, 0.0)},
        "INVALID_REQUEST",
        r"start_position must be finite, got \(x, y, z\) = \(0.0, nan, 0.0\) m",
    ),
    "inf in goal position": (
        {"goal_position": (INF, 0.0, 0.0)},
        "INVALID_REQUEST",
        r"goal_position must be finite.*inf",
    ),
    "non-unit quaternion": (
        {"goal_orientation": (0.0, 0.0, 0.0, 1.1)},
        "INVALID_REQUEST",
        r"goal_orientation must be a unit quaternion: \|q\| = 1.1 ",
    ),
    "quaternion just beyond the unit tolerance": (
        {"start_orientation": (0.0, 0.0, 0.0, 1.0 + 1e-5)},
        "INVALID_REQUEST",
        r"start_orientation must be a unit quaternion: \|q\| = 1.00001 \(tolerance 1e-06\)",
    ),
    "zero start quaternion": (
        {"start_orientation": (0.0, 0.0, 0.0, 0.0)},
        "INVALID_REQUEST",
        r"start_orientation is the zero quaternion",
    ),
    "zero goal quaternion": (
        {"goal_orientation": (0.0, 0.0, 0.0, 0.0)},
        "INVALID_REQUEST",
        r"goal_orientation is the zero quaternion",
    ),
    "every problem reported together": (
        {
            "start_orientation": (NAN, 0.0, 0.0, 1.0),
            "goal_orientation": (0.0, 0.0, 0.0, 0.0),
            "sampling": "cube",
            "time_limit": -1.0,
        },
        "INVALID_REQUEST",
        r"start_orientation must be finite.*goal_orientation is the zero quaternion.*"
        r"sampling must be.*time_limit must be",
    ),
    # object names and paths
    "unknown object": ({"object_name": "teapot"}, "UNKNOWN_OBJECT", r"unknown object 'teapot'"),
    "empty object name": ({"object_name": ""}, "INVALID_REQUEST", r"object_name is empty"),
    "blank object name": ({"object_name": "   "}, "INVALID_REQUEST", r"object_name is empty"),
    "relative path with ..": (
        {"object_name": "../x.stl"},
        "UNKNOWN_OBJECT",
        r"'\.\./x\.stl' contains '\.\.'; it must stay inside the objects directory",
    ),
    "path with .. in the middle": (
        {"object_name": "outside/../../x.stl"},
        "UNKNOWN_OBJECT",
        r"contains '\.\.'",
    ),
    "absolute path": (
        {"object_name": "/etc/passwd"},
        "UNKNOWN_OBJECT",
        r"'/etc/passwd' is absolute",
    ),
    "symlink out of objects_dir": (
        {"object_name": "escape.stl"},
        "UNKNOWN_OBJECT",
        r"'escape\.stl' leads outside the objects directory",
    ),
    "directory symlink out of objects_dir": (
        {"object_name": "outside/secret.stl"},
        "UNKNOWN_OBJECT",
        r"'outside/secret\.stl' leads outside the objects directory",
    ),
    "over-long object name": (
        {"object_name": "x" * LONG},
        "INVALID_REQUEST",
        rf"object_name is {LONG} characters long, more than 1024: 'x+'\.\.\. \({LONG} characters\)",
    ),
    "object name with an over-long path component": (
        {"object_name": "sub/" + "x" * 300},
        "INVALID_REQUEST",
        r"object_name has a path component of 300 characters, more than 255",
    ),
    "object name too long for the file system once .stl is added": (
        {"object_name": "x" * 253},
        "UNKNOWN_OBJECT",
        r"object 'x+'\.\.\. \(253 characters\) cannot be opened in the objects directory: "
        r"File name too long",
    ),
    "symlink loop": (
        {"object_name": "loop.stl"},
        "UNKNOWN_OBJECT",
        # pathlib raises RuntimeError (Python < 3.13) or OSError ELOOP (3.13+)
        r"object 'loop\.stl' (is a symbolic link loop in the objects directory|"
        r"cannot be opened in the objects directory: Too many levels of symbolic links)",
    ),
    "directory named like a mesh": (
        {"object_name": "folder.stl"},
        "UNKNOWN_OBJECT",
        r"unknown object 'folder\.stl': .* no such mesh file",
    ),
    # mesh files
    "empty mesh file": (
        {"object_name": "empty.stl"},
        "BAD_MESH",
        r"empty\.stl is empty \(0 bytes\)",
    ),
    "open mesh without volume": (
        {"object_name": "open_sheet.stl"},
        "BAD_MESH",
        r"open_sheet\.stl is not watertight \(4 open or non-manifold edges\) and is "
        r"degenerate: its convex hull has no volume",
    ),
    "zero-volume mesh": (
        {"object_name": "flat_tet.stl"},
        "BAD_MESH",
        r"flat_tet\.stl is degenerate: enclosed volume 0 µm³ is zero",
    ),
    "zero-area mesh": (
        {"object_name": "collinear.stl"},
        "BAD_MESH",
        r"collinear\.stl is degenerate: every triangle has zero area",
    ),
    "mesh file over max_mesh_bytes": (
        {"object_name": "big.obj"},
        "BAD_MESH",
        rf"big\.obj is too big: \d+ bytes > max_(mesh_)?bytes={MAX_MESH_BYTES}",
    ),
    "mesh over max_mesh_faces": (
        {"object_name": "dense"},  # no extension: .stl is tried
        "BAD_MESH",
        rf"dense\.stl has too many faces: 1280 > max_(mesh_)?faces={MAX_MESH_FACES}",
    ),
    "garbage bytes with .stl extension": (
        {"object_name": "garbage.stl"},
        "BAD_MESH",
        # (the parse error's text depends on trimesh and its optional text decoders)
        r"cannot parse mesh file \S*garbage\.stl|"
        r"mesh file \S*garbage\.stl (holds no triangle geometry|is not a triangle mesh|is empty)",
    ),
    "text with .stl extension": (
        {"object_name": "text.stl"},
        "BAD_MESH",
        r"mesh file \S*text\.stl holds no triangle geometry|cannot parse mesh file \S*text\.stl",
    ),
    # goals and start grasps
    "goal no plan reaches": (
        {"goal": "unreachable"},
        "NO_PATH",
        r"the goal is not reachable|no sampled orientation near the goal",
    ),
    "start grasp of 3 entries": (
        {"start_grasp": [1, 2, 3]},
        "INVALID_REQUEST",
        r"start_grasp must be empty \(the planner chooses\) or 4 contact ids.*got 3: \[1, 2, 3\]",
    ),
    "start grasp of 100 000 entries": (
        {"start_grasp": list(range(100_000))},
        "INVALID_REQUEST",
        r"start_grasp must be empty .* got 100000: \[0, 1, 2, 3, 4, 5, 6, 7\] \.\.\.",
    ),
    "start grasp with a negative id": (
        {"start_grasp": [1, -2, 3, 0]},
        "INVALID_REQUEST",
        r"start_grasp entries must be contact ids >= 0",
    ),
    "start grasp with a duplicate contact": (
        {"start_grasp": [5, 5, 9, 0]},
        "INVALID_REQUEST",
        r"start_grasp puts two probes on one contact: \[5, 5, 9, 0\]",
    ),
    "start grasp engaging 4 probes": (
        {"start_grasp": [1, 2, 3, 4]},
        "INELIGIBLE_GRASP",
        r"start grasp \[1, 2, 3, 4\] is not eligible: a grasp uses exactly three probes",
    ),
    "start grasp engaging 2 probes": (
        {"start_grasp": [1, 2, 0, 0]},
        "INELIGIBLE_GRASP",
        r"a grasp uses exactly three probes, \(1, 2, 0, 0\) uses 2",
    ),
    "start grasp with a contact id out of range": (
        {"start_grasp": [1, 2, 99, 0]},
        "INELIGIBLE_GRASP",
        r"unknown contact id\(s\) \[99\]: this object has contacts 1\.\.\d+",
    ),
    "start grasp with the largest int32 id": (
        {"start_grasp": [1, 2, 2**31 - 1, 0]},
        "INELIGIBLE_GRASP",
        rf"unknown contact id\(s\) \[{2**31 - 1}\]",
    ),
    "start grasp without force closure": (
        {"start_grasp": "non_fc"},
        "INELIGIBLE_GRASP",
        r"is not eligible: contacts \[\d+, \d+, \d+\] are not a force-closure grasp",
    ),
    "inaccessible start grasp": (
        {"start_grasp": "inaccessible"},
        "INELIGIBLE_GRASP",
        r"is not eligible: probe \d cannot access contact \d+ at this orientation",
    ),
    # planner parameters
    "unknown sampling": (
        {"sampling": "cube"},
        "INVALID_REQUEST",
        r"sampling must be .* got 'cube'",
    ),
    "over-long sampling string": (
        {"sampling": "y" * LONG},
        "INVALID_REQUEST",
        rf"sampling must be .* got 'y+'\.\.\. \({LONG} characters\)",
    ),
    "unknown adhesion": (
        {"adhesion": "sticky"},
        "INVALID_REQUEST",
        r"adhesion must be '' \(node default\), 'none' or 'worst_case', got 'sticky'",
    ),
    "negative generations": ({"generations": -1}, "INVALID_REQUEST", r"generations must be 0"),
    "huge generations": (
        {"generations": 2**31 - 1},
        "INVALID_REQUEST",
        rf"generations must be 0 \(node default\) or 1\.\.8, got {2**31 - 1}",
    ),
    "negative time limit": (
        {"time_limit": -1.0},
        "INVALID_REQUEST",
        r"time_limit must be 0 \(node default\) or in \(0, 3600\] s, got -1\.0",
    ),
    "nan time limit": ({"time_limit": NAN}, "INVALID_REQUEST", r"time_limit must be .* got nan"),
    "infinite time limit": (
        {"time_limit": INF},
        "INVALID_REQUEST",
        r"time_limit must be .* got inf",
    ),
    "time limit over the maximum": (
        {"time_limit": 1e9},
        "INVALID_REQUEST",
        r"time_limit must be .* got 1000000000\.0",
    ),
}


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_request_gets_its_error_code_and_the_node_keeps_serving(planner, case):
    fields, code, pattern = CASES[case]
    fields = dict(fields)
    goal = planner.unreachable if fields.pop("goal", None) == "unreachable" else planner.goal
    if isinstance(fields.get("start_grasp"), str):
        fields["start_grasp"] = planner.grasps[fields["start_grasp"]]
    response = planner.call(plan_request(goal, **fields))
    assert not response.success
    assert response.error_code == code, response.message[:MAX_MESSAGE_LENGTH]
    assert re.search(pattern, response.message), response.message[:MAX_MESSAGE_LENGTH]
    assert len(response.message) <= MAX_MESSAGE_LENGTH
    assert len(response.plan.steps) == 0 and response.plan.plan_id == ""
    assert_still_serving(planner)


def test_a_valid_start_grasp_is_kept(planner):
    """The control for the grasp cases: an eligible start grasp (the first grasp of a plan
    the node made) is accepted and starts the plan."""
    first = planner.call(plan_request(planner.goal))
    grasp = list(first.plan.start_grasp)
    response = planner.call(plan_request(planner.goal, start_grasp=grasp))
    assert response.success, f"{response.error_code}: {response.message}"
    assert list(response.plan.start_grasp) == grasp


def test_no_path_carries_the_failure_kind_and_the_closest_reachable_orientation(planner):
    response = planner.call(plan_request(planner.unreachable))
    assert response.error_code == "NO_PATH", response.message
    assert response.failure_kind in {"START_ISOLATED", "GOAL_ISOLATED", "GOAL_UNREACHABLE"}
    assert response.start_grasps > 0 and response.force_closure_triples > 0
    assert response.reachable_nodes > 0 and response.closest_angle >= 0.0
    q = response.closest_orientation
    assert math.isclose(math.hypot(q.x, q.y, q.z, q.w), 1.0, rel_tol=1e-9)
    assert response.closest_angle == pytest.approx(
        _angle([q.x, q.y, q.z, q.w], planner.unreachable)
    )
    assert len(response.closest_grasp) == 4 and list(response.closest_grasp).count(0) == 1
    assert f"{math.degrees(response.closest_angle):.1f}° from the goal" in response.message
    assert response.graspable_angle == -1.0  # the start was graspable
    assert_still_serving(planner)


def test_the_node_logged_no_internal_error(planner):
    """After the corpus (file order): every case was a deliberate error, none reached the
    INTERNAL path (which logs "unexpected error" and a traceback)."""
    assert_still_serving(planner)
    log = planner.output()
    assert "unexpected error" not in log and "Traceback" not in log, log[-4000:]
