"""``probe-cell``, the README's demo command, as a user runs it: a separate process.

It must exit 0 (an abort at interpreter exit once went unnoticed because nothing ran it as
a process), print where the recording and the review are, and leave a recording that holds
every cell topic, ``/scene`` included, with the scenes drawn from the run's own plan.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys

import numpy as np
import pytest
from helpers.imports import require_module
from helpers.ros import wait_for
from helpers.tiers import REPO_ROOT

from probe_tools.processes import child_env

interfaces = require_module("probe_common.ros.interfaces")


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    """One graph cache for the module: the first run builds the graph, the others reload."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def demo(tmp_path_factory, cache_dir):
    """One run of the demo command, as a user starts it: ``(output dir, its output)``."""
    require_module("visualization_msgs.msg")
    out = tmp_path_factory.mktemp("demo") / "demo"
    log = out.parent / "probe-cell.log"
    with log.open("wb") as fh:
        rc = subprocess.call(
            [sys.executable, "-m", "probe_cell.cell", "--output", str(out), "--time-scale", "10"],
            env=child_env({"PROBE_PLANNER_CACHE": str(cache_dir)}),
            cwd=REPO_ROOT,
            stdin=subprocess.DEVNULL,
            stdout=fh,
            stderr=subprocess.STDOUT,
            timeout=300,
        )
    text = log.read_text(errors="replace")
    assert rc == 0, text[-4000:]
    return out, text


def test_probe_cell_runs_records_and_reviews(demo):
    from probe_cell.mcap_io.reader import iter_decoded_messages, read_metadata
    from probe_cell.recorder import CELL_TOPICS

    out, text = demo
    assert "terminate called" not in text
    assert "Traceback" not in text, text[text.find("Traceback") :][:2000]
    assert re.search(r"execution succeeded: plan '\w+' finished", text), text[-3000:]
    for path in ("run.mcap", "review/index.html", "review/timeline.png", "review/animation.gif"):
        assert (out / path).stat().st_size > 0, path
        assert str(out / path) in text  # printed for the user

    data = (out / "run.mcap").read_bytes()
    counts = {topic: 0 for topic in CELL_TOPICS}
    captions = []
    health = set()
    for record, msg in iter_decoded_messages(data):
        counts[record.topic] += 1
        if record.topic == "/scene":
            captions += [m.text for m in msg.markers if m.ns == "caption"]
        if record.topic == "/diagnostics":
            health |= {s.name for s in msg.status}
    assert all(n > 0 for n in counts.values()), counts
    # the open-loop demo's three nodes (camera and executive join with --closed-loop)
    assert {"probe_planner: planner", "probe_recorder: recorder"} <= health, health
    assert {"probe_driver_sim: control loop", "probe_driver_sim: stages"} <= health, health
    assert "driver configured and active (lifecycle)" in text
    from probe_cell.review.data import load_recording

    rec = load_recording(data)  # the review's health strip reads them
    assert rec.health_time_s.size > 3 and set(rec.health_level.tolist()) <= {0, 1, 2, 3}
    plan_id = dict(read_metadata(data))["probe_cell.plan"]["plan_id"]
    assert plan_id in text
    assert any(
        re.fullmatch(r"cam: step \d+/\d+ (rotate|gait|translate) \(\d+ %\)", c) for c in captions
    )
    assert captions[-1].startswith("cam: succeeded")


def test_demo_review_page_in_a_headless_browser(demo):
    """The demo's review page, in Chromium: the cam's mesh drawn, no console error, no
    request leaving the file, step labels apart, and under 3 MB."""
    import json

    from helpers.review import boxes_overlap, check_review_page, mesh_colour_share

    page = demo[0] / "review" / "index.html"
    assert page.stat().st_size < 3 * 1024 * 1024
    text = page.read_text(encoding="utf-8")
    data = re.search(r'<script type="application/json" id="review-data">(.*?)</script>', text)
    payload = json.loads(data.group(1))
    assert payload["object"]["source"].startswith("mesh cam.ply")
    planned = int(re.search(r"plan: (\d+) steps", demo[1]).group(1))
    assert len(payload["steps"]) == planned and payload["mu"] == 0.5
    check = check_review_page(page)
    assert check.errors == []
    assert all(u.split(":", 1)[0] in ("file", "data", "blob") for u in check.requests), (
        check.requests
    )
    assert len(check.canvas.getcolors(maxcolors=1 << 20)) > 200, "the 3D canvas is blank"
    assert mesh_colour_share(check.canvas) > 0.01, "the part's mesh is not in the view"
    assert check.canvas.tobytes() != check.canvas_after_seek.tobytes()
    # One label per executed step (at --time-scale 40 a short step can fall between two
    # status samples and go unseen) and one for the approach.
    executed = sum(s["x0"] is not None for s in payload["steps"])
    assert executed >= 1
    assert len(check.label_boxes) == executed + (len(payload["warp"]["t"]) == 4)
    assert boxes_overlap(check.label_boxes) == []
    assert check.played


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_probe_cell_stopped_by_a_signal_cancels_and_leaves_a_complete_recording(
    python_process, ros_import, tmp_path, cache_dir, signum
):
    ros_import("probe_msgs.msg")
    from probe_cell.mcap_io.reader import iter_decoded_messages

    out = tmp_path / "stopped"
    child = python_process(
        ["-m", "probe_cell.cell", "--output", str(out), "--time-scale", "1"],
        env={"PROBE_PLANNER_CACHE": str(cache_dir)},
    )
    wait_for(
        lambda: "executing step 1/" in child.output() or not child.alive(),
        240.0,
        message="the first step",
    )
    assert child.alive(), child.output()[-3000:]
    child.popen.send_signal(signum)
    assert child.popen.wait(timeout=60) == 128 + signum, child.output()[-3000:]
    text = child.output()
    assert f"{signal.Signals(signum).name} received: cancelling the plan" in text
    # The file is complete (summary and footer: the standard reader opens it) and ends
    # with the driver's CANCELLED status; the review of the partial run is there too.
    statuses = [
        m for r, m in iter_decoded_messages((out / "run.mcap").read_bytes())
        if r.topic == "/execution_status"
    ]  # fmt: skip
    assert statuses[-1].state == 3 and "cancelled" in statuses[-1].message
    assert (out / "review" / "index.html").stat().st_size > 0


def _pose(marker) -> tuple[float, ...]:
    p, q = marker.pose.position, marker.pose.orientation
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)


def _scenes_by_stamp(data: bytes) -> dict[int, object]:
    from probe_cell.mcap_io.reader import iter_decoded_messages
    from probe_common.stamps import ns_from_stamp as stamp_ns

    out = {}
    for _, msg in iter_decoded_messages(data, topics=["/scene"]):
        stamp = msg.markers[0].header.stamp
        out[stamp_ns(stamp)] = msg
    return out


def test_probe_scene_adds_the_same_scenes_to_a_recording_offline(demo, tmp_path):
    from probe_cell.mcap_io.reader import iter_raw_messages, read_attachments, read_metadata
    from probe_cell.scene_node import main

    out, _ = demo
    source = (out / "run.mcap").read_bytes()
    target = tmp_path / "again.mcap"
    assert main(["--recording", str(out / "run.mcap"), "--output", str(target)]) == 0
    assert not target.with_name("again.mcap.part").exists()
    data = target.read_bytes()
    # Everything else copied as it was (the input's /scene is redrawn, not copied).
    key = lambda m: (m.topic, m.log_time_ns, m.data)  # noqa: E731
    before = [key(m) for m in iter_raw_messages(source) if m.topic != "/scene"]
    after = [key(m) for m in iter_raw_messages(data) if m.topic != "/scene"]
    assert sorted(after) == sorted(before)
    assert read_metadata(data) == read_metadata(source)
    assert read_attachments(data) == read_attachments(source)
    # The scenes drawn offline are those drawn live, tick for tick.
    live, offline = _scenes_by_stamp(source), _scenes_by_stamp(data)
    common = sorted(set(live) & set(offline))
    assert len(common) >= 0.8 * len(live) and len(offline) > 0

    def with_plan(scene) -> bool:
        return any(m.ns == "probes" for m in scene.markers)

    # The plan (/execute) and the driver's first statuses race on separate topics, so the
    # live node may draw a first tick or two before it has the plan, where the recorder
    # (and so the offline pass) got the plan first. From the first scene both drew with
    # the plan on, they must agree.
    first = next(i for i, t in enumerate(common) if with_plan(live[t]) or with_plan(offline[t]))
    both = next(i for i, t in enumerate(common) if with_plan(live[t]) and with_plan(offline[t]))
    window = [(with_plan(live[t]), with_plan(offline[t])) for t in common[first : both + 1]]
    assert both - first <= 3, window
    for stamp in common[:first] + common[both:]:
        a = {(m.ns, m.id): m for m in live[stamp].markers}
        b = {(m.ns, m.id): m for m in offline[stamp].markers}
        assert a.keys() == b.keys()
        for k in a:
            pa = np.array([(p.x, p.y, p.z) for p in a[k].points])
            pb = np.array([(p.x, p.y, p.z) for p in b[k].points])
            assert np.array_equal(pa, pb), (stamp, k)
            assert _pose(a[k]) == _pose(b[k]), (stamp, k)
            assert (a[k].text, a[k].action, a[k].color.a) == (b[k].text, b[k].action, b[k].color.a)


def test_probe_scene_offline_refuses_bad_input(demo, tmp_path, capsys):
    from probe_cell.mcap_io.writer import CdrMcapWriter
    from probe_cell.scene_node import main

    out, _ = demo
    run = out / "run.mcap"
    with pytest.raises(SystemExit) as exc:
        main(["--recording", str(run), "--output", str(run)])
    assert exc.value.code == 2 and "--output must differ" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--recording", str(run), "--output", str(tmp_path / "x.mcap"), "--rate", "0"])
    assert "rate must be positive" in capsys.readouterr().err
    # A recording without tip poses: a clear error, and no output file left behind.
    empty = tmp_path / "empty.mcap"
    with empty.open("wb") as fh, CdrMcapWriter(fh) as writer:
        writer.add_channel("/chatter", "std_msgs/msg/String")
    target = tmp_path / "never.mcap"
    assert main(["--recording", str(empty), "--output", str(target)]) == 2
    assert "no geometry_msgs/msg/PoseArray on /tip_poses" in capsys.readouterr().err
    assert not target.exists() and not target.with_name("never.mcap.part").exists()
    assert main(["--recording", str(tmp_path / "missing.mcap"), "--output", str(target)]) == 2
    assert "missing.mcap" in capsys.readouterr().err


def test_demo_recording_is_rosbag2_complete_and_on_the_motions_time(demo):
    """QoS on every channel (read by the mcap reader and by
    rosbags as a rosbag2 storage), ``clock: sim``, and the recorded span of motion equals
    the driver's reported motion time within 2 %."""
    from probe_cell.mcap_io.reader import (
        iter_decoded_messages,
        read_channel_metadata,
        read_metadata,
    )
    from probe_cell.rosbag2_qos import parse_offered_qos_profiles
    from probe_common.stamps import ns_from_stamp as stamp_ns

    out, _ = demo
    path = out / "run.mcap"
    data = path.read_bytes()
    channels = read_channel_metadata(data)
    assert "/clock" in channels
    for topic, meta in channels.items():
        profiles = parse_offered_qos_profiles(meta["offered_qos_profiles"])
        assert profiles, f"{topic} has no offered QoS"
        assert all(p.reliability == "reliable" for p in profiles), topic
        assert meta["topic_type_hash"].startswith("RIHS01_"), topic
    run = dict(read_metadata(data))["probe_cell.run"]
    assert run["clock"] == "sim"

    statuses = [
        (record.log_time_ns, msg)
        for record, msg in iter_decoded_messages(data, topics=["/execution_status"])
    ]
    executing = [(t, m) for t, m in statuses if m.state == 1]
    (done_t, done), *_ = [(t, m) for t, m in statuses if m.state == 2]
    reported = float(re.search(r"\(([\d.]+) s of motion\)", done.message).group(1))
    stamped = (stamp_ns(done.header.stamp) - stamp_ns(executing[0][1].header.stamp)) / 1e9
    logged = (done_t - executing[0][0]) / 1e9
    assert stamped == pytest.approx(reported, rel=0.02)
    assert logged == pytest.approx(reported, rel=0.02)
    assert executing[0][1].phase == 1 and executing[0][1].message == "approaching the start grasp"
    assert any(
        m.phase == 2 and re.fullmatch(r"step \d+ of \d+ \(\w+\)", m.message) for _, m in executing
    )

    import rosbags.rosbag2 as rosbag2

    with rosbag2.Reader(path) as reader:
        assert {c.topic for c in reader.connections} == set(channels)
        assert all(c.ext.offered_qos_profiles for c in reader.connections)
        assert reader.message_count == sum(1 for _ in iter_decoded_messages(data))


def _strings(msg, where="") -> list[tuple[str, str]]:
    """Every string field of a ROS message, recursively: (path, value)."""
    if isinstance(msg, str):
        return [(where, msg)]
    if isinstance(msg, (list, tuple)):
        return [s for i, m in enumerate(msg) for s in _strings(m, f"{where}[{i}]")]
    if hasattr(msg, "get_fields_and_field_types"):
        return [
            s
            for name in msg.get_fields_and_field_types()
            for s in _strings(getattr(msg, name), f"{where}.{name}")
        ]
    return []


def test_the_demo_plan_response_is_small_and_names_no_host_path(demo, cache_dir, ros_context):
    """The /plan response for the demo plan is at most 16 kB by
    default, and no string of it (nor of the JSON copy, when asked for) is a host path."""
    from geometry_msgs.msg import Quaternion
    from probe_msgs.msg import GraphStats
    from probe_msgs.srv import Plan
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from probe_planner.node import PlannerNode

    node = PlannerNode(
        context=ros_context.context,
        parameter_overrides=[Parameter("cache_dir", value=str(cache_dir))],
    )
    ros_context.nodes.append(node)
    ros_context.executor.add_node(node)
    client = ros_context.create_node("size_client").create_client(Plan, interfaces.PLAN_SERVICE)
    ros_context.wait_for(client.service_is_ready, 30.0, message="/plan")
    sizes = {}
    for include in (False, True):
        req = Plan.Request(object_name="cam", include_plan_json=include)
        req.goal_orientation = Quaternion(x=0.0, y=0.5196152, z=0.6928203, w=0.5)
        future = client.call_async(req)
        ros_context.wait_for(future.done, 120.0, message="the demo plan")
        res = future.result()
        assert res.success, res.message
        assert len(res.plan.steps) >= 5  # rotations and gaits
        sizes[include] = len(serialize_message(res))
        if not include:
            # The bound is for a 10-step plan: this one's fixed part plus ten of
            # its largest step.
            steps = [len(serialize_message(step)) for step in res.plan.steps]
            ten_steps = sizes[include] - sum(steps) + 10 * max(steps)
        texts = _strings(res)
        if include:
            texts.append(("plan_json", res.plan.plan_json))
        for where, text in texts:
            assert str(cache_dir) not in text and "/home/" not in text, where
            assert not re.search(r"(^|[\"' ])/(?!/)[\w.-]+/", text), (where, text[:200])
        assert res.plan.mesh_uri == "package://probe_planner/objects/cam.ply"
        assert len(res.plan.mesh_sha256) == 64
        assert (res.plan.plan_json != "") is include
        # Served from the node's memory the second time: said so.
        want = GraphStats.SOURCE_MEMORY if include else GraphStats.SOURCE_DISK_CACHE
        assert res.graph.source == want and res.graph.adhesion == "worst_case"
    print(
        f"/plan response for the demo plan: {sizes[False]} bytes, with JSON {sizes[True]}; "
        f"for 10 such steps {ten_steps} bytes"
    )
    assert sizes[False] <= ten_steps <= 16 * 1024
