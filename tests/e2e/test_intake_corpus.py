"""The mesh intake corpus: a plan or a one-line error with its kind, never a traceback.

The corpus and its outcomes are described in docs/robustness.md.

The corpus is generated at test time, seeded, into a temporary directory: the bundled cam
written in every supported format and dialect (binary and ASCII STL and PLY, OBJ plain,
with groups and materials, indented faces, CRLF, vertex normals, negative indices), and
the files users bring: empty, point clouds, lines, open, inverted, duplicated vertices and
faces, a filled hole, two bodies, a hollow part, thin and sliver plates, a tube, a sphere,
parts drawn in mm and inches, tiny and huge parts, far-away coordinates, NaN and inf
vertices, random bytes alone and behind valid STL/PLY/OBJ headers, truncated files, text,
an unsupported extension, non-manifold and degenerate meshes, out-of-range indices.

Each file goes through ``probe-plan`` (in process) and over ``/plan`` of one
``probe-planner`` in its own OS process (so a crash shows as a dead process). Every answer
must be what the case expects: a plan (re-simulated by the plan checker), or ``NO_PATH``
with its failure kind, or the error code the case names (with a message pattern), and
every error is one line. After each request the node must still plan, and at the end its
log must hold no traceback and no ``unexpected error``.
"""

from __future__ import annotations

import json
import re
import struct
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import trimesh
from helpers.ros import planner_process

from probe_planner.cli.plan import main as probe_plan
from probe_planner.core.objects import make_cam

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]

#: One generation keeps every graph small; the cam reaches this goal on it (30° about z).
GENERATIONS = 1
#: Fewer contacts than the paper's 44: the stability tables (C(n, 3) triples) dominate the
#: build of a one-generation graph, and every corpus file that plans builds its own.
CONTACTS = 20
GOAL = (0.0, 0.0, 0.25881904510252074, 0.9659258262890683)
GOAL_TEXT = ",".join(repr(v) for v in GOAL)

#: What a case may answer: a plan, NO_PATH (with a failure kind), or an error code.
PLAN, NO_PATH = "plan", "NO_PATH"
ANY_PLAN_OR_NO_PATH = (PLAN, NO_PATH)


@dataclass(frozen=True)
class Case:
    """One corpus file and what it must give.

    Attributes
    ----------
    file : str
        File name in the corpus directory.
    expect : tuple of str
        Accepted outcomes: ``"plan"``, ``"NO_PATH"`` or error codes (``"BAD_MESH"``...).
    pattern : str
        Regex the message must match when the outcome is an error (not a plan).
    units : str
        Units to read the file in ("" = µm).
    body : int
        Body to plan for (0 = the file must hold one).
    """

    file: str
    expect: tuple[str, ...]
    pattern: str = ""
    units: str = ""
    body: int = 0

    @property
    def id(self) -> str:
        extra = (f"-{self.units}" if self.units else "") + (
            f"-body{self.body}" if self.body else ""
        )
        return self.file + extra


# --------------------------------------------------------------------------------------
# The corpus


def _obj_lines(mesh: trimesh.Trimesh, *, negative: bool = False, normals: bool = False):
    v = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in mesh.vertices]
    n = len(mesh.vertices)
    if normals:
        v += [f"vn {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in mesh.vertex_normals]
    faces = []
    for a, b, c in mesh.faces:
        ids = [i - n if negative else i + 1 for i in (a, b, c)]
        faces.append("f " + " ".join(f"{i}//{i}" if normals else str(i) for i in ids))
    return v, faces


def _obj_text_lines(mesh: trimesh.Trimesh, **kw) -> list[str]:
    v, f = _obj_lines(mesh, **kw)
    return [*v, *f]


def _stl_binary(triangles: np.ndarray) -> bytes:
    """Binary STL of (n, 3, 3) float32 triangles (zero normals)."""
    out = [b"probe intake corpus".ljust(80, b" "), struct.pack("<I", len(triangles))]
    for tri in np.asarray(triangles, dtype=np.float32):
        out.append(struct.pack("<12fH", 0.0, 0.0, 0.0, *tri.reshape(-1), 0))
    return b"".join(out)


def build_corpus() -> tuple[dict[str, bytes], list[Case]]:
    """The corpus files (name → bytes) and the cases; deterministic (seeded)."""
    rng = np.random.default_rng(13)
    cam = make_cam()
    box = trimesh.creation.box((300.0, 200.0, 150.0))
    files: dict[str, bytes] = {}
    cases: list[Case] = []

    def add(name: str, data: bytes | str, *expect: str, pattern: str = "", **kw) -> None:
        files[name] = data.encode() if isinstance(data, str) else data
        cases.append(Case(name, tuple(expect), pattern, **kw))

    # Every supported format and dialect of one good part: each must plan.
    add("part.stl", cam.export(file_type="stl"), PLAN)
    add("part_ascii.stl", cam.export(file_type="stl_ascii"), PLAN)
    add("part.ply", cam.export(file_type="ply", encoding="binary"), PLAN)
    add("part_ascii.ply", cam.export(file_type="ply", encoding="ascii"), PLAN)
    add("part.obj", cam.export(file_type="obj"), PLAN)
    v, f = _obj_lines(cam)
    third = len(f) // 3
    grouped = ["mtllib part.mtl", "o cam", *v]
    for k, name in enumerate(("rim", "hub", "bore")):
        grouped += [f"g {name}", f"usemtl {name}_steel", *f[k * third : (k + 1) * third or None]]
    grouped += f[3 * third :]
    add("part_groups.obj", "\n".join(grouped) + "\n", PLAN)
    indented = ["g cam", *v, *("  " + line.replace(" ", "\t", 1) for line in f)]
    add("part_indented.obj", "\n".join(indented) + "\n", PLAN)
    add("part_crlf.obj", "\r\n".join([*v, *f]) + "\r\n", PLAN)
    add("part_vn.obj", "\n".join(_obj_text_lines(cam, normals=True)) + "\n", PLAN)
    add("part_neg.obj", "\n".join(_obj_text_lines(cam, negative=True)) + "\n", PLAN)
    # Repairable defects: each still plans.
    soup = cam.vertices[cam.faces].reshape(-1, 3)
    loose = trimesh.Trimesh(soup, np.arange(len(soup)).reshape(-1, 3), process=False)
    add("duplicated_vertices.obj", "\n".join(_obj_text_lines(loose)) + "\n", PLAN)
    twice = np.concatenate([cam.triangles, cam.triangles])
    add("duplicated_faces.stl", _stl_binary(twice), PLAN)
    inverted = cam.copy()
    inverted.invert()
    add("inverted.stl", inverted.export(file_type="stl"), PLAN)
    add("one_triangle_missing.stl", _stl_binary(cam.triangles[1:]), PLAN)
    bubble = trimesh.creation.icosphere(2, radius=15.0)
    bubble.apply_translation((100.0, 0.0, 50.0))  # inside the disc's material
    hollow = trimesh.util.concatenate([cam, bubble])
    add("hollow.stl", hollow.export(file_type="stl"), PLAN)  # a closed cavity: one body
    other = cam.copy()
    other.apply_translation((1000.0, 0.0, 0.0))
    two = trimesh.util.concatenate([cam, other]).export(file_type="stl")
    add("two_bodies.stl", two, "BAD_MESH", pattern=r"holds 2 separate bodies \(1: 410 × 300")
    cases.append(Case("two_bodies.stl", (PLAN,), body=1))
    cases.append(
        Case("two_bodies.stl", ("BAD_MESH",), r"holds 2 bodies, so there is no body 3", body=3)
    )
    # Units and sizes.
    for name, factor, units in (("part_mm.stl", 1e-3, "mm"), ("part_in.stl", 1 / 25_400, "in")):
        scaled = cam.copy()
        scaled.apply_scale(factor)
        add(name, scaled.export(file_type="stl"), "BAD_MESH", pattern=rf"smaller .*--units {units}")
        cases.append(Case(name, (PLAN,), units=units))
    tiny = cam.copy()
    tiny.apply_scale(0.01)
    add(
        "tiny.stl",
        tiny.export(file_type="stl"),
        "BAD_MESH",
        pattern=r"4\.1 × 3 × 1\.6 µm .*smaller",
    )
    huge = cam.copy()
    huge.apply_scale(100.0)
    add("huge.stl", huge.export(file_type="stl"), "BAD_MESH", pattern=r"larger than the parts")
    far = cam.copy()
    far.apply_translation((1e12, 0.0, 0.0))
    add("far.stl", far.export(file_type="stl"), "BAD_MESH", pattern=r"coordinates up to 1e\+12 µm")
    # Hard shapes: a plan or a NO_PATH that says why, never a crash.
    add(
        "thin_plate.stl",
        trimesh.creation.box((400.0, 300.0, 10.0)).export(file_type="stl"),
        *ANY_PLAN_OR_NO_PATH,
    )
    add(
        "sliver_plate.stl",
        trimesh.creation.box((355.0, 3.0, 355.0)).export(file_type="stl"),
        *ANY_PLAN_OR_NO_PATH,
    )
    add("box.stl", box.export(file_type="stl"), *ANY_PLAN_OR_NO_PATH)
    tube = trimesh.creation.annulus(r_min=40.0, r_max=60.0, height=400.0, sections=64)
    add("tube.stl", tube.export(file_type="stl"), PLAN, NO_PATH, "BAD_MESH")
    add(
        "sphere.stl",
        trimesh.creation.icosphere(4, radius=150.0).export(file_type="stl"),
        *ANY_PLAN_OR_NO_PATH,
    )
    # Files that cannot be a part: each a one-line BAD_MESH.
    for ext in ("stl", "obj", "ply"):
        add(f"empty.{ext}", b"", "BAD_MESH", pattern=r"is empty \(0 bytes\)")
    add(
        "comments.obj",
        "# nothing but comments\n" * 10,
        "BAD_MESH",
        pattern=r"no triangle|not a triangle mesh|empty",
    )
    cloud = trimesh.PointCloud(cam.vertices)
    add(
        "cloud.ply", cloud.export(file_type="ply"), "BAD_MESH", pattern=r"point cloud of \d+ points"
    )
    add(
        "cloud.obj",
        "\n".join(_obj_lines(cam)[0]) + "\n",
        "BAD_MESH",
        pattern=r"point cloud of \d+ points",
    )
    add(
        "lines.obj",
        "v 0 0 0\nv 100 0 0\nv 0 100 0\nl 1 2\nl 2 3\n",
        "BAD_MESH",
        pattern=r"not a triangle mesh|no triangle",
    )
    keep = (box.face_normals[:, 0] > -0.5) & (box.face_normals[:, 1] > -0.5)
    # Open surfaces are closed (a fan over the hole) or planned with a bounded centre of mass.
    add("open.stl", _stl_binary(box.triangles[keep]), *ANY_PLAN_OR_NO_PATH)
    shifted = box.copy()
    shifted.apply_translation((300.0, 200.0, 0.0))  # shares one edge with the box
    add(
        "non_manifold.stl",
        _stl_binary(np.concatenate([box.triangles, shifted.triangles])),
        *ANY_PLAN_OR_NO_PATH,
    )
    flat = np.array(
        [[[0, 0, 0], [100, 0, 0], [0, 100, 0]], [[0, 0, 0], [0, 100, 0], [100, 0, 0]]], float
    )
    add("flat.stl", _stl_binary(flat), "BAD_MESH", pattern=r"degenerate|not watertight")
    add(
        "coincident.obj",
        "v 1 1 1\nv 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n",
        "BAD_MESH",
        pattern=r"degenerate",
    )
    for bad, tag in ((np.nan, "nan"), (np.inf, "inf")):
        vv, ff = _obj_lines(cam)
        vv[5] = f"v {bad} 0 0"
        add(
            f"{tag}.obj",
            "\n".join([*vv, *ff]) + "\n",
            "BAD_MESH",
            pattern=r"NaN or infinite coordinates in 1 of",
        )
    tri = np.array(cam.triangles, dtype=np.float32)
    tri[3, 1, 2] = np.nan
    add("nan.stl", _stl_binary(tri), "BAD_MESH", pattern=r"NaN or infinite coordinates")
    add("bad_index.obj", "v 0 0 0\nv 100 0 0\nv 0 100 0\nf 1 2 99\n", "BAD_MESH", pattern=r".")
    # Random bytes, alone and behind valid headers; truncated and mislabelled files.
    add("garbage.stl", rng.bytes(4096), "BAD_MESH", pattern=r"garbage\.stl")
    header = b"binary STL".ljust(80, b" ") + struct.pack("<I", 100)
    add(
        "stl_header_garbage.stl",
        header + rng.bytes(100 * 50),
        "BAD_MESH",
        pattern=r"stl_header_garbage\.stl",
    )
    ply_header = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\n"
        "property float y\nproperty float z\nelement face 150\n"
        "property list uchar int vertex_indices\nend_header\n"
    )
    add(
        "ply_header_garbage.ply",
        ply_header.encode() + rng.bytes(3000),
        "BAD_MESH",
        pattern=r"ply_header_garbage\.ply",
    )
    add(
        "obj_header_garbage.obj",
        b"# OBJ\nv 0 0 0\nv 1 0 0\nv 0 1 0\n" + rng.bytes(3000),
        "BAD_MESH",
        pattern=r"obj_header_garbage\.obj",
    )
    whole = cam.export(file_type="stl")
    add("truncated.stl", whole[: len(whole) // 2], "BAD_MESH", pattern=r"truncated\.stl")
    add("text.stl", "this is not a mesh\n" * 20, "BAD_MESH", pattern=r"text\.stl")
    add(
        "part.off",
        "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        "BAD_MESH",
        pattern=r"unsupported mesh file extension '\.off'",
    )

    return files, cases


FILES, CASES = build_corpus()


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    """The corpus directory."""
    directory = tmp_path_factory.mktemp("intake")
    for name, data in FILES.items():
        (directory / name).write_bytes(data)
    return directory


# --------------------------------------------------------------------------------------
# probe-plan

#: The one line of a refusal: ``probe-plan: error [CODE]: ...`` or ``no plan [NO_PATH/KIND]``.
CLI_ERROR = re.compile(
    r"^probe-plan: (?:error \[([A-Z_]+)\]|no plan \[(NO_PATH)/([A-Z_]+)\]): (.+)$"
)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_probe_plan_answers_every_file(corpus, case, tmp_path_factory, capsys, plan_checker):
    directory = corpus
    cache = tmp_path_factory.getbasetemp() / "intake-cli-cache"
    out = tmp_path_factory.mktemp("out") / "out.json"
    argv = ["--object", str(directory / case.file), "--goal", GOAL_TEXT, "--generations"]
    argv += [str(GENERATIONS), "--contacts", str(CONTACTS), "--cache-dir", str(cache)]
    argv += ["--quiet", "--output", str(out), "--goal-symmetry", "none"]
    if case.units:
        argv += ["--units", case.units]
    if case.body:
        argv += ["--body", str(case.body)]
    code = probe_plan(argv)  # a traceback would fail the test right here
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    if code == 0:
        assert PLAN in case.expect, f"planned, expected {case.expect}"
        plan_checker(json.loads(out.read_text()))
        return
    lines = captured.err.strip().splitlines()
    assert lines, f"exit {code} without a message"
    match = CLI_ERROR.match(lines[0])
    assert match, lines[0]
    outcome = match.group(1) or match.group(2)
    assert outcome in case.expect, lines[0]
    assert re.search(case.pattern or ".", match.group(4)), lines[0]
    if outcome == NO_PATH:
        assert code == 3 and len(lines) == 2 and lines[1].startswith("no-plan report written")
        doc = json.loads(out.read_text())
        assert doc["format"] == "probe-no-plan/1" and doc["failure_kind"] == match.group(3)
    else:
        assert code == 2 and len(lines) == 1, captured.err


# --------------------------------------------------------------------------------------
# /plan of a running node


def _request(name: str, **fields):
    from geometry_msgs.msg import Quaternion
    from probe_msgs.srv import Plan

    x, y, z, w = GOAL
    return Plan.Request(
        object_name=name,
        goal_orientation=Quaternion(x=x, y=y, z=z, w=w),
        include_plan_json=True,  # the plan checker reads the JSON copy
        goal_symmetry="none",  # the goal as given: this corpus is about reading files
        **fields,
    )


@pytest.fixture(scope="module")
def node(corpus, tmp_path_factory):
    params = {
        "cache_dir": str(tmp_path_factory.mktemp("node-cache")),
        "objects_dir": str(corpus),
        "default_generations": str(GENERATIONS),
        "default_time_limit": "60.0",
        "preload": "['cam']",
        "n_contacts": str(CONTACTS),
    }
    with planner_process(
        params,
        tmp_path_factory.mktemp("node-log") / "planner.log",
        namespace=f"/intake_{uuid.uuid4().hex[:8]}",
        client_name="intake_client",
        ready_timeout=120.0,
        call_timeout=120.0,
    ) as planner:
        yield planner


@pytest.mark.ros
@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_plan_service_answers_every_file_and_keeps_serving(node, case, plan_checker):
    response = node.call(_request(case.file, units=case.units, body=case.body))
    assert "\n" not in response.message, response.message
    if response.success:
        assert PLAN in case.expect, f"planned, expected {case.expect}"
        plan_checker(json.loads(response.plan.plan_json))
    else:
        assert response.error_code in case.expect, f"{response.error_code}: {response.message}"
        assert re.search(case.pattern or ".", response.message), response.message
        if response.error_code == NO_PATH:
            assert response.failure_kind, response.message
        else:
            assert response.failure_kind == "" and response.closest_angle == -1.0
    # Still serving: the process is alive and plans the bundled cam.
    assert node.popen.poll() is None, node.output()[-4000:]
    check = node.call(_request("cam"))
    assert check.success, f"{check.error_code}: {check.message}"


@pytest.mark.ros
def test_the_node_logged_no_traceback(node):
    """After the corpus (file order): no request reached the INTERNAL path."""
    assert node.call(_request("cam")).success
    log = node.output()
    assert "unexpected error" not in log and "Traceback" not in log, log[-4000:]
