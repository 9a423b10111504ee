"""Review rendering from a synthetic recording (pure: no rclpy).

The recording is made with the project's writer and CDR encoded from the recorded schemas
by the mcap_ros2 encoder, so the review reads exactly what a real recorder would write.
"""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest
from mcap_ros2._dynamic import serialize_dynamic
from PIL import Image
from scipy.spatial.transform import Rotation

from probe_cell.errors import RecordingError
from probe_cell.mcap_io import CdrMcapWriter, run_metadata
from probe_cell.review import (
    frame_indices,
    load_recording,
    object_geometry,
    render_review,
    run_outcome,
    step_segments,
)
from probe_cell.schemas import message_definition

TYPES = {
    "/tip_poses": "geometry_msgs/msg/PoseArray",
    "/object_pose": "geometry_msgs/msg/PoseStamped",
    "/execution_status": "probe_msgs/msg/ExecutionStatus",
    "/execute": "probe_msgs/msg/ManipulationPlan",
}
T0_NS = 1_700_000_000 * 10**9
RATE_HZ = 40.0


def _encoders() -> dict[str, object]:
    out = {}
    for topic, type_name in TYPES.items():
        out[topic] = serialize_dynamic(type_name, message_definition(type_name))[type_name]
    return out


def _stamp(t_s: float) -> dict:
    ns = T0_NS + round(t_s * 1e9)
    return {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": "world"}


def _synthetic_plan(mesh: str = "") -> dict:
    """A cube object (side 100 µm), rotate 90° about z, gait, rotate 45° about x."""
    corners = np.array(np.meshgrid([-50, 50], [-50, 50], [-50, 50])).reshape(3, -1).T
    contacts = [
        {"id": i + 1, "point": c.tolist(), "normal": (c / np.linalg.norm(c)).tolist()}
        for i, c in enumerate(corners.astype(float))
    ]
    q0 = [0.0, 0.0, 0.0, 1.0]
    q1 = Rotation.from_rotvec([0, 0, np.pi / 2]).as_quat().tolist()
    q2 = (Rotation.from_rotvec([np.pi / 4, 0, 0]) * Rotation.from_quat(q1)).as_quat().tolist()
    axes = [[1, 0, 1], [-1, 0, 1], [0, 1, 1], [0, -1, 1]]
    return {
        "format": "probe-plan/1",
        "object": {"name": "cube", "mesh": mesh, "center": [0.0, 0.0, 0.0]},
        "probes": [
            {
                "id": k + 1,
                "axis": (np.asarray(a) / np.linalg.norm(a)).tolist(),
                "half_angle": 0.2,
                "length": 300.0,
            }
            for k, a in enumerate(axes)
        ],
        "contacts": contacts,
        "start": {"orientation": q0, "position": [0, 0, 0], "grasp": [1, 2, 3, 0]},
        "goal": {"orientation": q2, "position": [0, 0, 0]},
        "steps": [
            {
                "kind": "rotate",
                "grasp": [1, 2, 3, 0],
                "axis": [0, 0, 1],
                "angle": np.pi / 2,
                "orientation_before": q0,
                "orientation_after": q1,
            },
            {
                "kind": "gait",
                "orientation": q1,
                "grasp_before": [1, 2, 3, 0],
                "grasp_after": [0, 2, 3, 4],
                "forces": [None, [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]],
            },
            {
                "kind": "rotate",
                "grasp": [0, 2, 3, 4],
                "axis": [1, 0, 0],
                "angle": np.pi / 4,
                "orientation_before": q1,
                "orientation_after": q2,
            },
        ],
        "cost": {"rotation": 3 * np.pi / 4, "gait": 0.5, "total": 3 * np.pi / 4 + 0.5},
    }


def _orientation(t_s: np.ndarray) -> Rotation:
    """Object orientation over time: step 0 in [0, 2] s, gait [2, 3] s, step 2 [3, 5] s."""
    a0 = np.clip(t_s / 2.0, 0, 1) * np.pi / 2
    a2 = np.clip((t_s - 3.0) / 2.0, 0, 1) * np.pi / 4
    rz = Rotation.from_rotvec(np.outer(a0, [0, 0, 1]))
    rx = Rotation.from_rotvec(np.outer(a2, [1, 0, 0]))
    return rx * rz


def _synthetic_recording(plan: dict, duration_s: float = 5.5) -> tuple[bytes, np.ndarray]:
    """Bytes of an MCAP recording and the tip positions written, shape (N, 4, 3) [µm]."""
    enc = _encoders()
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    rot = _orientation(t)
    contact_points = np.array([c["point"] for c in plan["contacts"]])
    centre_um = np.array([10.0, -20.0, 30.0])
    tips_um = rot.as_matrix() @ contact_points[[0, 1, 2, 3]].T  # (N, 3, 4)
    tips_um = np.transpose(tips_um, (0, 2, 1)) + centre_um
    buf = io.BytesIO()
    with CdrMcapWriter(buf, chunk_size=16 * 1024) as writer:
        for topic, type_name in TYPES.items():
            writer.add_channel(topic, type_name)
        writer.add_metadata(
            "probe_cell.run",
            run_metadata(topics=list(TYPES), object_name="cube", parameters={"mu": 0.3}),
        )
        writer.write(
            "/execute",
            enc["/execute"](
                {"header": _stamp(0.0), "plan_id": "p1", "plan_json": json.dumps(plan)}
            ),
            T0_NS,
        )
        quats = rot.as_quat()
        for i, ti in enumerate(t):
            log = T0_NS + int(ti * 1e9) + 1000
            poses = [
                {"position": dict(zip("xyz", tips_um[i, k] / 1e6, strict=True))} for k in range(4)
            ]
            writer.write(
                "/tip_poses", enc["/tip_poses"]({"header": _stamp(ti), "poses": poses}), log
            )
            pose = {
                "position": dict(zip("xyz", centre_um / 1e6, strict=True)),
                "orientation": dict(zip("xyzw", quats[i], strict=True)),
            }
            writer.write(
                "/object_pose", enc["/object_pose"]({"header": _stamp(ti), "pose": pose}), log
            )
            step = 0 if ti < 2.0 else (1 if ti < 3.0 else 2)
            state = 1 if ti < 5.0 else 2
            writer.write(
                "/execution_status",
                enc["/execution_status"](
                    {
                        "header": _stamp(ti),
                        "state": state,
                        "plan_id": "p1",
                        "step_index": step if state == 1 else -1,
                        "step_count": 3,
                    }
                ),
                log,
            )
    return buf.getvalue(), tips_um


@pytest.fixture(scope="module")
def recording() -> tuple[bytes, np.ndarray, dict]:
    plan = _synthetic_plan()
    data, tips = _synthetic_recording(plan)
    return data, tips, plan


def test_load_recording_arrays_match_what_was_written(recording):
    data, tips, plan = recording
    rec = load_recording(data)
    n = tips.shape[0]
    assert rec.tips_world_um.shape == (n, 4, 3)
    np.testing.assert_allclose(rec.tips_world_um, tips, atol=1e-6)
    np.testing.assert_allclose(np.diff(rec.tip_time_s), 1.0 / RATE_HZ, atol=1e-6)
    assert rec.tip_time_s[0] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(rec.object_position_um, np.tile([10.0, -20.0, 30.0], (n, 1)))
    expected_q = _orientation(rec.object_time_s).as_quat()
    # q and -q are the same rotation: compare |<q, q'>| = 1.
    np.testing.assert_allclose(np.abs(np.sum(expected_q * rec.object_quat, axis=1)), 1.0)
    assert rec.plan == json.loads(json.dumps(plan))
    assert rec.run["object"] == "cube"
    assert rec.topic_counts == {
        "/execute": 1,
        "/tip_poses": n,
        "/object_pose": n,
        "/execution_status": n,
    }


def test_run_outcome_reads_the_last_status(recording):
    import dataclasses

    rec = load_recording(recording[0])
    assert run_outcome(rec) == "succeeded"

    def ending(state: int, step: int) -> str:
        states = np.append(rec.status_state[:-1], state)
        steps = np.append(rec.status_step[:-1], step)
        return run_outcome(dataclasses.replace(rec, status_state=states, status_step=steps))

    assert ending(3, 1) == "cancelled in step 2"
    assert ending(5, -1) == "failed"
    assert ending(1, 2) == "still executing (recording ended)"
    assert ending(9, -1) == "state 9"
    empty = dataclasses.replace(rec, status_state=np.zeros(0, int), status_step=np.zeros(0, int))
    assert run_outcome(empty) == "no status recorded"


def test_step_segments_follow_status_and_plan_kinds(recording):
    rec = load_recording(recording[0])
    segments = step_segments(rec)
    assert [(s.index, s.kind) for s in segments] == [(0, "rotate"), (1, "gait"), (2, "rotate")]
    assert segments[0].start_s == pytest.approx(0.0)
    assert segments[0].end_s == pytest.approx(2.0, abs=1 / RATE_HZ)
    assert segments[1].end_s == pytest.approx(3.0, abs=1 / RATE_HZ)
    assert segments[2].end_s == pytest.approx(5.0, abs=1 / RATE_HZ)


@pytest.mark.parametrize(("n", "max_frames"), [(0, 5), (3, 5), (500, 120), (121, 120), (1000, 7)])
def test_frame_indices_bound_and_cover(n, max_frames):
    times = np.sort(np.random.default_rng(n).uniform(0, 10, n))
    idx = frame_indices(times, max_frames)
    assert idx.size <= min(n, max_frames)
    assert np.all(np.diff(idx) > 0)
    if n:
        assert idx[0] == 0 and idx[-1] == n - 1
        assert idx.size >= min(n, max_frames) // 2


def test_frame_indices_rejects_zero_frames():
    with pytest.raises(ValueError, match="max_frames must be >= 1, got 0"):
        frame_indices(np.arange(3.0), 0)


@pytest.fixture(scope="module")
def review(recording, tmp_path_factory):
    """The review of the synthetic run with the default frame bound (rendered once)."""
    out = tmp_path_factory.mktemp("review")
    path = out / "run.mcap"
    path.write_bytes(recording[0])
    return render_review(path, out / "review")


def test_review_writes_three_files(recording, review):
    plan = recording[2]
    files = review
    png = Image.open(files.timeline_png)
    assert png.format == "PNG"
    assert png.size == (1000, 1200)
    # A real plot, not a blank canvas: many distinct colours (lines, shading, text).
    assert len(png.convert("RGB").getcolors(maxcolors=1 << 20)) > 50

    gif = Image.open(files.animation_gif)
    assert gif.format == "GIF"
    # 220 samples, default bound of 120 frames.
    assert gif.n_frames == files.frames
    assert 60 <= files.frames <= 120
    assert files.animation_gif.stat().st_size < 3 * 1024 * 1024
    assert files.geometry == "contact hull"
    # Frames differ: the object rotates.
    gif.seek(0)
    first = np.asarray(gif.convert("RGB"))
    gif.seek(gif.n_frames - 1)
    last = np.asarray(gif.convert("RGB"))
    assert np.mean(first != last) > 0.001

    page = files.index_html.read_text(encoding="utf-8")
    images = re.findall(r'src="data:image/(png|gif);base64,([A-Za-z0-9+/=]+)"', page)
    assert [kind for kind, _ in images] == ["png", "gif"]
    assert '<table class="steps">' in page
    assert page.count("<tr><td>") == len(plan["steps"])
    assert "<h1>Probe cell run: cube</h1>" in page
    assert "<tr><th>outcome</th><td>succeeded</td></tr>" in page
    assert "<tr><th>steps</th><td>3 of 3 executed</td></tr>" in page
    assert f"<td>{3 * np.pi / 4 + 0.5:.3f} rad (rotation {3 * np.pi / 4:.3f} + gait 0.500)" in page
    # Self-contained: nothing is fetched from elsewhere.
    assert not re.search(r'(src|href)="(?!data:)', page)


def test_review_draws_the_mesh_when_the_plan_names_one(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    mesh_path = tmp_path / "cube.stl"
    trimesh.creation.box(extents=(100.0, 100.0, 100.0)).export(mesh_path)
    plan = _synthetic_plan(mesh=str(mesh_path))
    geometry = object_geometry(plan)
    assert geometry.source == "mesh cube.stl"
    assert geometry.faces.shape == (12, 3)
    data, _ = _synthetic_recording(plan, duration_s=1.0)
    files = render_review(data, tmp_path / "review", max_frames=4)
    assert files.geometry == "mesh cube.stl"
    assert files.index_html.is_file()


def test_recording_without_poses_is_refused():
    buf = io.BytesIO()
    with CdrMcapWriter(buf) as writer:
        writer.add_channel("/execute", TYPES["/execute"])
    with pytest.raises(RecordingError, match=r"no /tip_poses \(PoseArray\) nor /object_pose"):
        load_recording(buf.getvalue())


def test_review_cli(recording, tmp_path, capsys):
    from probe_cell.review import main

    path = tmp_path / "run.mcap"
    path.write_bytes(recording[0])
    assert main([str(path), "--output", str(tmp_path / "out"), "--max-frames", "3"]) == 0
    out = capsys.readouterr().out
    assert "index.html" in out
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "animation.gif",
        "index.html",
        "timeline.png",
    ]
    assert main([str(tmp_path / "missing.mcap"), "--output", str(tmp_path)]) == 2
    assert "cannot open recording" in capsys.readouterr().err


def test_review_plan_falls_back_to_metadata():
    # No /execute message: the plan comes from the run metadata.
    plan = _synthetic_plan()
    enc = _encoders()
    buf = io.BytesIO()
    with CdrMcapWriter(buf) as writer:
        writer.add_channel("/tip_poses", TYPES["/tip_poses"])
        writer.add_metadata(
            "probe_cell.run", run_metadata(topics=["/tip_poses"], plan_json=json.dumps(plan))
        )
        for i in range(3):
            poses = [{"position": {"x": i * 1e-6, "y": 0.0, "z": 0.0}}] * 4
            writer.write(
                "/tip_poses", enc["/tip_poses"]({"header": _stamp(i), "poses": poses}), T0_NS + i
            )
    rec = load_recording(buf.getvalue())
    assert rec.plan["object"]["name"] == "cube"
    np.testing.assert_allclose(rec.tips_world_um[:, 0, 0], [0.0, 1.0, 2.0])
