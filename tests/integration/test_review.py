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
from helpers.review import boxes_overlap, check_review_page, mesh_colour_share
from mcap_ros2._dynamic import serialize_dynamic
from PIL import Image
from scipy.spatial.transform import Rotation

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.writer import CdrMcapWriter, run_metadata
from probe_cell.review.data import (
    StepSegment,
    clock_description,
    format_force_un,
    gait_forces_un,
    held_indices,
    load_recording,
    pose_at,
    run_outcome,
    status_at,
    step_segments,
)
from probe_cell.review.render import render_review
from probe_cell.review.timeline import (
    APPROACH_SHARE,
    TAIL_SHARE,
    TimeWarp,
    frame_indices,
    label_lanes,
)
from probe_cell.review.view import view_payload
from probe_cell.scene import ProbeRole, object_geometry
from probe_cell.schemas import message_definition
from probe_planner.core.params import PlannerParams
from probe_planner.core.plan import DOCUMENT_PARAMS, plan_from_dict

TYPES = {
    "/tip_poses": "geometry_msgs/msg/PoseArray",
    "/object_pose": "geometry_msgs/msg/PoseStamped",
    "/execution_status": "probe_msgs/msg/ExecutionStatus",
    "/execute": "probe_msgs/msg/ManipulationPlan",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
#: The driver's control loop: WARN from 2 s to 3 s of the synthetic run, OK around it.
JITTER_WARN = "control loop: jitter 3.1 ms (WARN above 2 ms)"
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
        # Every parameter a probe-plan/1 document names; gait cost 0.5 (the steps say so).
        "params": {
            **{name: getattr(PlannerParams(), name) for name in DOCUMENT_PARAMS},
            "mu": 0.5,
            "f_max": 1.0,
            "f_pulloff": 0.5,
            "gait_cost": 0.5,
        },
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
                "cost": 0.5,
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


def _synthetic_recording(
    plan: dict, duration_s: float = 5.5, clock: str | None = None
) -> tuple[bytes, np.ndarray]:
    """Bytes of an MCAP recording and the tip positions written, shape (N, 4, 3) [µm].

    ``clock``: the ``clock`` key of the run metadata (None: no such key, as before sim
    time was recorded).
    """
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
        extra = {} if clock is None else {"clock": clock}
        writer.add_metadata(
            "probe_cell.run",
            run_metadata(
                topics=list(TYPES), object_name="cube", parameters={"mu": 0.3}, extra=extra
            ),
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
            if i % round(RATE_HZ / 2) == 0:  # health at 2 Hz, two components
                warn = 2.0 <= ti < 3.0
                status = [
                    {
                        "level": 1 if warn else 0,
                        "name": "probe_driver_sim: control loop",
                        "message": JITTER_WARN if warn else "100 Hz",
                        "hardware_id": "sim",
                        "values": [],
                    },
                    {
                        "level": 0,
                        "name": "probe_planner: planner",
                        "message": "1 graph",
                        "values": [],
                    },
                ]
                writer.write(
                    "/diagnostics",
                    enc["/diagnostics"]({"header": _stamp(ti), "status": status}),
                    log,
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
    assert rec.plan_document == json.loads(json.dumps(plan))
    assert rec.run["object"] == "cube"
    assert rec.topic_counts == {
        "/execute": 1,
        "/diagnostics": len(range(0, n, round(RATE_HZ / 2))),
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
    assert '<table class="steps">' in page
    assert page.count('<tr data-seek-step="') == len(plan["steps"])
    assert "<h1>Probe cell run: cube</h1>" in page
    assert "<tr><th>outcome</th><td>succeeded</td></tr>" in page
    assert "<tr><th>steps</th><td>3 of 3 executed</td></tr>" in page
    assert f"<td>{3 * np.pi / 4 + 0.5:.3f} rad (rotation {3 * np.pi / 4:.3f} + gait 0.500)" in page
    assert "<tr><th>clock</th><td>system clock (recording has no clock record)</td></tr>" in page
    # Self-contained: nothing is fetched from elsewhere; three.js comes as data: URLs.
    assert not re.search(r'(src|href)="(?!data:)', page)
    import_map = json.loads(re.search(r'<script type="importmap">(.*?)</script>', page).group(1))
    assert set(import_map["imports"]) == {"three", "three/addons/controls/OrbitControls.js"}
    assert all(u.startswith("data:text/javascript;base64,") for u in import_map["imports"].values())
    # Forces read as µN, never as Python's None or a raw list.
    assert "None" not in page
    assert "P2: 1.000 µN (1.000, 0.000, 0.000)" in page
    assert files.index_html.stat().st_size < 3 * 1024 * 1024


def _page_payload(page: str) -> dict:
    text = re.search(r'<script type="application/json" id="review-data">(.*?)</script>', page)
    return json.loads(text.group(1))


def test_the_health_strip_says_who_is_at_the_worst_level_and_why(recording, review):
    rec = load_recording(io.BytesIO(recording[0]))
    assert rec.health_time_s.size == len(rec.health_detail) > 0
    health = _page_payload(review.index_html.read_text(encoding="utf-8"))["health"]
    # runs of one level and one detail: OK, the WARN while the loop jitters, OK again
    assert health["level"] == [0, 1, 0], health
    assert health["detail"] == [
        "OK: 2 components",
        f"WARN: probe_driver_sim: control loop: {JITTER_WARN}",
        "OK: 2 components",
    ]
    assert health["t"][1] == pytest.approx(2.0, abs=1e-6)
    assert health["t"][2] == pytest.approx(3.0, abs=1e-6)
    assert health["x"] == sorted(health["x"]) and 0.0 <= health["x"][0] <= health["x"][-1] <= 1.0


def test_page_data_frames_are_the_recorded_samples(recording, review):
    """Every frame of the 3D view shows the tips and pose recorded at its time."""
    tips = recording[1]
    payload = _page_payload(review.index_html.read_text(encoding="utf-8"))
    frames = payload["frames"]
    t = np.asarray(frames["t"])
    assert review.view_frames == t.size == len(tips)  # 220 samples < the frame bound
    # Frame i is written sample i (the synthetic run samples at RATE_HZ from t = 0).
    idx = np.rint(t * RATE_HZ).astype(int)
    np.testing.assert_allclose(t, idx / RATE_HZ, atol=1e-4)
    np.testing.assert_allclose(np.asarray(frames["tips"]), tips[idx], atol=1e-3)
    expected_q = _orientation(idx / RATE_HZ).as_quat()
    dots = np.abs(np.sum(expected_q * np.asarray(frames["quat"]), axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-6)
    np.testing.assert_allclose(np.asarray(frames["position"]), [[10.0, -20.0, 30.0]] * t.size)
    assert np.all(np.diff(frames["x"]) >= 0)


def test_pose_and_status_at_hold_the_last_sample(recording):
    rec = load_recording(recording[0])
    ts = rec.object_time_s
    # At a sample time: that sample; just before the next one: still that sample.
    at = np.r_[ts[5], ts[5] + 0.5 / RATE_HZ, ts[6] - 1e-6, -1.0, ts[-1] + 10.0]
    pos, quat = pose_at(rec, at)
    np.testing.assert_array_equal(quat[:3], rec.object_quat[[5, 5, 5]])
    np.testing.assert_array_equal(quat[3], rec.object_quat[0])  # before the first: first
    np.testing.assert_array_equal(quat[4], rec.object_quat[-1])
    np.testing.assert_array_equal(pos, rec.object_position_um[[5, 5, 5, 0, -1]])
    state, step, _ = status_at(rec, np.array([-1.0, 0.0, 2.5, 4.9, 5.4]))
    assert state.tolist() == [0, 1, 1, 1, 2]
    assert step.tolist() == [-1, 0, 1, 2, -1]


def test_held_indices_against_brute_force():
    rng = np.random.default_rng(11)
    times = np.sort(rng.uniform(0, 10, 50))
    at = rng.uniform(-1, 11, 300)
    at[:10] = times[:10]  # exact hits
    brute = np.array([max([i for i, s in enumerate(times) if s <= a], default=0) for a in at])
    np.testing.assert_array_equal(held_indices(times, at), brute)
    with pytest.raises(ValueError, match="no samples"):
        held_indices(np.zeros(0), at)


def test_roles_contacts_and_touching_follow_the_plan(recording, review):
    """Roles come from probe_cell.scene's rule; the tips sit on contacts 1..4."""
    payload = _page_payload(review.index_html.read_text(encoding="utf-8"))
    frames = payload["frames"]
    t = np.asarray(frames["t"])
    roles = np.asarray(frames["roles"])
    contact = np.asarray(frames["contact"])
    touching = np.asarray(frames["touching"])
    holding, moving, idle = int(ProbeRole.HOLDING), int(ProbeRole.MOVING), int(ProbeRole.IDLE)
    rotate0, gait, rotate2, done = t < 1.9, (t > 2.1) & (t < 2.9), (t > 3.1) & (t < 4.9), t > 5.1
    assert (roles[rotate0] == [holding, holding, holding, idle]).all()
    assert (roles[gait] == [moving, holding, holding, moving]).all()
    assert (roles[rotate2] == [idle, holding, holding, holding]).all()
    assert (roles[done] == [idle, holding, holding, holding]).all()  # succeeded: last grasp
    assert (contact[rotate0] == [1, 2, 3, 0]).all()
    assert (contact[gait] == [1, 2, 3, 4]).all()
    assert (contact[rotate2] == [0, 2, 3, 4]).all()
    # Probe k's tip is at contact k + 1 throughout: touching wherever it has that contact.
    assert (touching == (contact == np.arange(1, 5))).all()
    assert payload["mu"] == 0.5 and payload["mu_source"] == "plan params"


def test_step_forces_are_micronewtons_with_units(recording):
    plan = recording[2]
    forces = gait_forces_un(plan_from_dict(plan))
    assert forces.shape == (3, 4, 3)
    assert np.isnan(forces[0]).all() and np.isnan(forces[1, 0]).all()
    np.testing.assert_array_equal(forces[1, 1:], [[1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert format_force_un(forces[1, 1]) == "1.000 µN (1.000, 0.000, 0.000)"
    assert format_force_un([0.3, -0.4, 0.0]) == "0.500 µN (0.300, -0.400, 0.000)"
    assert format_force_un(None) == format_force_un(forces[1, 0]) == "–"
    payload = view_payload(load_recording(recording[0]), object_geometry(plan_from_dict(plan)))
    gait = payload["steps"][1]
    assert gait["forces"][0] is None
    assert gait["force_text"][1] == "1.000 µN (1.000, 0.000, 0.000)"
    assert gait["detail"] == "probe 4 attaches at contact 4, probe 1 detaches from contact 1"
    assert payload["steps"][0]["label"] == "1 rot 90°"


@pytest.mark.parametrize(
    ("clock", "text"),
    [
        (None, "system clock (recording has no clock record)"),
        ("sim", "sim time (/clock of the driver)"),
        ("system", "system clock"),
        ("tai", "unknown clock 'tai'"),
    ],
)
def test_summary_names_the_clock(clock, text):
    data, _ = _synthetic_recording(_synthetic_plan(), duration_s=0.5, clock=clock)
    rec = load_recording(data)
    assert clock_description(rec.run) == text
    assert view_payload(rec, object_geometry(rec.plan))["summary"]["clock"] == text


def test_time_warp_squeezes_the_approach(recording):
    rec = load_recording(recording[0])
    approach = [StepSegment(0, "rotate", 30.0, 35.0), StepSegment(1, "gait", 35.0, 40.0)]
    warp = TimeWarp.for_run(approach, 41.0)
    assert warp.to_axis(30.0) == pytest.approx(APPROACH_SHARE)
    assert warp.to_axis(41.0) == pytest.approx(1.0)
    # Inside the steps equal times get equal widths.
    x = warp.to_axis(np.array([30.0, 32.5, 35.0, 37.5, 40.0]))
    np.testing.assert_allclose(np.diff(x), np.diff(x)[0])
    t = np.linspace(0, 41, 97)
    np.testing.assert_allclose(warp.to_time(warp.to_axis(t)), t, atol=1e-9)
    # No approach, no squeeze at the start; the 0.475 s after the last step (9 % of the
    # run) get TAIL_SHARE.
    segments = step_segments(rec)
    plain = TimeWarp.for_run(segments, rec.end_s)
    assert plain.approach_s == 0 and plain.to_axis(0.0) == 0.0
    assert plain.to_axis(segments[-1].end_s) == pytest.approx(1 - TAIL_SHARE)
    # Short phases keep their true share.
    short = TimeWarp.for_run([StepSegment(0, "rotate", 1.0, 99.0)], 100.0)
    np.testing.assert_allclose(short.to_axis([1.0, 99.0]), [0.01, 0.99])
    assert TimeWarp.for_run([], 10.0).to_axis(5.0) == pytest.approx(0.5)


def test_label_lanes_never_overlap_and_use_the_fewest_rows():
    rng = np.random.default_rng(5)
    for _ in range(50):
        n = int(rng.integers(1, 30))
        x0 = rng.uniform(0, 100, n)
        x1 = x0 + rng.uniform(1, 20, n)
        lanes = label_lanes(list(x0), list(x1), gap=1.0)
        for i in range(n):
            for j in range(i + 1, n):
                if lanes[i] == lanes[j]:
                    assert x1[i] + 1.0 <= x0[j] or x1[j] + 1.0 <= x0[i]
        # Fewest rows: the largest number of labels (widened by the gap) over one point.
        pile = max(int(np.sum((x0 <= a) & (a < x1 + 1.0))) for a in x0)
        assert max(lanes) + 1 == pile


def test_a_tampered_three_js_is_refused(tmp_path, monkeypatch):
    import shutil

    from probe_cell.review import page as review_page

    copy = tmp_path / "three"
    shutil.copytree(review_page.THREE_DIR, copy)
    (copy / "OrbitControls.js").write_text("// not the published file\n")
    monkeypatch.setattr(review_page, "THREE_DIR", copy)
    review_page.vendored_three.cache_clear()
    try:
        with pytest.raises(
            RecordingError, match=r"OrbitControls.js has sha256 .*scripts/fetch-three.sh"
        ):
            review_page.vendored_three()
    finally:
        review_page.vendored_three.cache_clear()


def test_review_page_in_a_headless_browser(review):
    """The page loads in Chromium with no console error, draws the part, and scrubs."""
    check = check_review_page(review.index_html)
    assert check.errors == []
    assert all(u.split(":", 1)[0] in ("file", "data", "blob") for u in check.requests), (
        check.requests
    )
    colours = check.canvas.getcolors(maxcolors=1 << 20)
    assert len(colours) > 200, "the 3D canvas is (nearly) blank"
    assert mesh_colour_share(check.canvas) > 0.005
    assert check.canvas.tobytes() != check.canvas_after_seek.tobytes()
    assert len(check.label_boxes) >= 3
    assert boxes_overlap(check.label_boxes) == []
    assert check.played
    # the health row: one run per level and detail, each saying who and why on hover
    assert [level for level, _ in check.health_runs] == [0, 1, 0]
    assert check.health_runs[1][1] == f"2.00 s: WARN: probe_driver_sim: control loop: {JITTER_WARN}"
    assert check.health_info == "health: OK: 2 components"  # the slider's time: the start


def test_review_draws_the_mesh_when_the_plan_names_one(tmp_path):
    import trimesh

    mesh_path = tmp_path / "cube.stl"
    trimesh.creation.box(extents=(100.0, 100.0, 100.0)).export(mesh_path)
    plan = _synthetic_plan(mesh=str(mesh_path))
    geometry = object_geometry(plan_from_dict(plan))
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
    from probe_cell.review.render import main

    path = tmp_path / "run.mcap"
    path.write_bytes(recording[0])
    assert main([str(path), "--output", str(tmp_path / "out"), "--max-frames", "3"]) == 0
    out = capsys.readouterr().out
    assert "index.html" in out
    assert re.search(r"index.html \(\d+ kB, \d+ frames, contact hull\)", out)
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
    assert rec.plan.object_name == "cube"
    np.testing.assert_allclose(rec.tips_world_um[:, 0, 0], [0.0, 1.0, 2.0])
