"""ros2msg schema text, the in-memory MCAP round trip and crash recovery (pure, no rclpy).

Oracles: an independent parse of every schema section with the rosidl adapter parser that
mcap_ros2 vendors (closure and uniqueness), hand-written expected type sets, and for
recovery the chunk records of the intact file (a truncated file must give back exactly
the messages of the chunks that end before the cut).
"""

from __future__ import annotations

import io
import re
import struct

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
from mcap_ros2._vendor.rosidl_adapter.parser import parse_message_string

from probe_cell.errors import MessageDefinitionError, RecordingError
from probe_cell.mcap_io.reader import (
    iter_decoded_messages,
    iter_raw_messages,
    read_attachments,
    read_metadata,
)
from probe_cell.mcap_io.recover import main as recover_main
from probe_cell.mcap_io.recover import recover
from probe_cell.mcap_io.writer import CdrMcapWriter, run_metadata
from probe_cell.schemas import (
    SEPARATOR,
    field_types,
    find_msg_file,
    header_stamp_ns,
    message_definition,
    normalize_type_name,
    schema_name,
    split_definition,
    starts_with_header,
)

CELL_TYPES = [
    "probe_msgs/msg/ManipulationPlan",
    "probe_msgs/msg/ExecutionStatus",
    "geometry_msgs/msg/PoseArray",
    "geometry_msgs/msg/PoseStamped",
    "sensor_msgs/msg/JointState",
]

EXPECTED_DEPS = {
    "probe_msgs/msg/ManipulationPlan": {
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "geometry_msgs/Point",
        "geometry_msgs/Vector3",
        "geometry_msgs/Pose",
        "geometry_msgs/Quaternion",
        "probe_msgs/Probe",
        "probe_msgs/ContactPoint",
        "probe_msgs/ManipulationStep",
        "probe_msgs/PlannerParameters",
    },
    "probe_msgs/msg/ExecutionStatus": {"std_msgs/Header", "builtin_interfaces/Time"},
    "geometry_msgs/msg/PoseArray": {
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "geometry_msgs/Pose",
        "geometry_msgs/Point",
        "geometry_msgs/Quaternion",
    },
    "geometry_msgs/msg/PoseStamped": {
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "geometry_msgs/Pose",
        "geometry_msgs/Point",
        "geometry_msgs/Quaternion",
    },
    "sensor_msgs/msg/JointState": {"std_msgs/Header", "builtin_interfaces/Time"},
}


def _installed(type_name: str) -> None:
    try:
        find_msg_file(type_name)
    except MessageDefinitionError:
        pytest.skip(f"{type_name} is not installed (run scripts/setup.sh)")


# -- schema text ---------------------------------------------------------------------------


@pytest.mark.parametrize("type_name", CELL_TYPES)
def test_definition_is_complete_and_each_type_appears_once(type_name):
    _installed(type_name)
    text = message_definition(type_name)
    names = re.findall(r"^MSG: (\S+)$", text, flags=re.MULTILINE)
    assert len(names) == len(set(names)), f"duplicated sections: {names}"
    assert set(names) == EXPECTED_DEPS[type_name]
    # Every separator is exactly 80 '=' followed by a MSG line.
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if set(line) == {"="}:
            assert line == "=" * 80
            assert lines[i + 1].startswith("MSG: ")
    assert text.count(SEPARATOR) == len(names)
    # The top-level section is the .msg file verbatim.
    sections = split_definition(text)
    assert sections[""].rstrip("\n") == find_msg_file(type_name).read_text().rstrip("\n")
    # Closure, by an independent parser: every complex field type has a section.
    defined = {"/".join(normalize_type_name(type_name))} | set(names)
    for name, body in sections.items():
        pkg, msg = (name or "/".join(normalize_type_name(type_name))).split("/")
        spec = parse_message_string(pkg, msg, body)
        for fld in spec.fields:
            if not fld.type.is_primitive_type():
                assert f"{fld.type.pkg_name}/{fld.type.type}" in defined, (name, fld)


@pytest.mark.parametrize("type_name", CELL_TYPES)
def test_definition_builds_an_mcap_ros2_codec_that_round_trips_defaults(type_name):
    _installed(type_name)
    text = message_definition(type_name)
    encoder = serialize_dynamic(type_name, text)[type_name]
    decoder = generate_dynamic(type_name, text)[type_name]
    decoded = decoder(encoder({}))
    assert decoded.header.frame_id == ""


def _fake_share(tmp_path, files: dict[str, str]):
    for rel, text in files.items():
        path = tmp_path / "share" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return [tmp_path]


def test_recursion_dedupe_and_same_package_names(tmp_path):
    paths = _fake_share(
        tmp_path,
        {
            "pa/msg/A.msg": "# A uses B twice, C directly and a Header\n"
            "std_msgs/Header header\nB b1\nB[] b2\npb/C[3] c\nint32 K=3  # constant\nstring<=5 s\n",
            "pa/msg/B.msg": "pb/C c\nfloat64 x 1.5\n",
            "pb/msg/C.msg": "uint8[<=4] data\n",
            "std_msgs/msg/Header.msg": "builtin_interfaces/Time stamp\nstring frame_id\n",
            "builtin_interfaces/msg/Time.msg": "int32 sec\nuint32 nanosec\n",
        },
    )
    text = message_definition("pa/msg/A", paths)
    names = re.findall(r"^MSG: (\S+)$", text, flags=re.MULTILINE)
    assert sorted(names) == ["builtin_interfaces/Time", "pa/B", "pb/C", "std_msgs/Header"]
    # Each dependency after the type that first uses it (depth first, first use first).
    assert names.index("std_msgs/Header") < names.index("builtin_interfaces/Time")
    assert names.index("pa/B") < names.index("pb/C")
    assert field_types("# c\nstd_msgs/Header h\nB b\nx/msg/Y[] y\nstring s\nB again\n", "pkg") == [
        "std_msgs/Header",
        "pkg/B",
        "x/Y",
    ]
    decoder = generate_dynamic("pa/msg/A", text)["pa/msg/A"]
    encoder = serialize_dynamic("pa/msg/A", text)["pa/msg/A"]
    msg = decoder(
        encoder(
            {
                "b1": {"c": {"data": [1, 2]}, "x": 2.0},
                "b2": [{"x": 3.0}],
                "c": [{}, {}, {"data": [9]}],
                "s": "abc",
            }
        )
    )
    assert msg.b1.x == 2.0 and list(msg.b1.c.data) == [1, 2]
    assert msg.b2[0].x == 3.0 and list(msg.c[2].data) == [9]


def test_missing_nested_definition_names_the_type_and_its_user(tmp_path):
    paths = _fake_share(tmp_path, {"pa/msg/A.msg": "pa/Missing m\n"})
    with pytest.raises(MessageDefinitionError, match=r"pa/msg/Missing.*a field type of pa/A"):
        message_definition("pa/msg/A", paths)
    with pytest.raises(MessageDefinitionError, match=r"no message definition for pa/msg/Nope"):
        message_definition("pa/msg/Nope", paths)


@pytest.mark.parametrize("bad", ["", "Pose", "geometry_msgs/srv/Pose", "a/b/c/D", "pkg/lower"])
def test_bad_type_names_are_refused(bad):
    with pytest.raises(MessageDefinitionError, match="not a message type name"):
        normalize_type_name(bad)


def test_type_name_forms():
    assert normalize_type_name("geometry_msgs/msg/Pose") == ("geometry_msgs", "Pose")
    assert normalize_type_name("geometry_msgs/Pose") == ("geometry_msgs", "Pose")
    assert schema_name("geometry_msgs/Pose") == "geometry_msgs/msg/Pose"


def test_header_detection_and_stamp_parsing():
    _installed("geometry_msgs/msg/PoseArray")
    assert starts_with_header("geometry_msgs/msg/PoseArray")
    assert starts_with_header("probe_msgs/msg/ExecutionStatus")
    assert not starts_with_header("geometry_msgs/msg/Pose")
    little = b"\x00\x01\x00\x00" + struct.pack("<iI", 12, 345)
    big = b"\x00\x00\x00\x00" + struct.pack(">iI", 12, 345)
    assert header_stamp_ns(little) == header_stamp_ns(big) == 12_000_000_345
    assert header_stamp_ns(b"\x00\x01\x00\x00" + struct.pack("<iI", 0, 0)) is None
    assert header_stamp_ns(b"\x00\x01") is None


# -- in-memory MCAP round trip -----------------------------------------------------------

POSE = "geometry_msgs/msg/PoseStamped"
STATUS = "probe_msgs/msg/ExecutionStatus"


def _codec(type_name):
    text = message_definition(type_name)
    return serialize_dynamic(type_name, text)[type_name]


def _write_session(buf, n: int, rng: np.random.Generator, **writer_kwargs):
    """Write n pose + n status messages with random content; return what was written."""
    pose_enc, status_enc = _codec(POSE), _codec(STATUS)
    written = []
    with CdrMcapWriter(buf, **writer_kwargs) as writer:
        writer.add_channel("/object_pose", POSE)
        writer.add_channel("/execution_status", STATUS)
        writer.add_metadata(
            "probe_cell.run", run_metadata(topics=["/object_pose"], object_name="cube")
        )
        for i in range(n):
            xyz = rng.normal(size=3)
            stamp = {"sec": 100 + i, "nanosec": int(rng.integers(0, 10**9))}
            data = pose_enc(
                {
                    "header": {"stamp": stamp, "frame_id": "world"},
                    "pose": {"position": dict(zip("xyz", xyz, strict=True))},
                }
            )
            writer.write("/object_pose", data, log_time_ns=10**9 * (100 + i) + 7, sequence=i)
            written.append(("/object_pose", data, i, xyz))
            data = status_enc(
                {"header": {"stamp": stamp}, "state": 1, "step_index": i, "message": f"m{i}"}
            )
            writer.write("/execution_status", data, log_time_ns=10**9 * (100 + i) + 8, sequence=i)
            written.append(("/execution_status", data, i, None))
        if n:
            writer.add_attachment("plan/p1.json", "application/json", b'{"format": "probe-plan/1"}')
        counts = writer.message_counts
    return written, counts


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_round_trip_through_bytesio_keeps_every_message(compression):
    _installed(STATUS)
    buf = io.BytesIO()
    written, counts = _write_session(
        buf, 300, np.random.default_rng(1), chunk_size=4096, compression=compression
    )
    assert counts == {"/object_pose": 300, "/execution_status": 300}
    data = buf.getvalue()
    raw = list(iter_raw_messages(data))
    assert [(m.topic, m.data, m.sequence) for m in raw] == [(t, d, s) for t, d, s, _ in written]
    decoded = list(iter_decoded_messages(data, topics=["/object_pose"]))
    xyz = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, m in decoded])
    np.testing.assert_array_equal(xyz, np.array([w[3] for w in written if w[0] == "/object_pose"]))
    assert raw[0].schema_name == POSE
    assert raw[0].publish_time_ns == raw[0].log_time_ns  # no explicit publish time given
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary.statistics.message_count == 600
    assert summary.statistics.chunk_count > 5
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert {c.compression for c in summary.chunk_indexes} == {
        "" if compression == "none" else compression
    }
    assert make_reader(io.BytesIO(data)).get_header().profile == "ros2"
    # rosbag2's own record first (its MCAP storage reads ROS_DISTRO from it), then ours.
    ((name0, meta0), (name, meta)) = read_metadata(data)
    assert name0 == "rosbag2" and meta0["ROS_DISTRO"]
    assert name == "probe_cell.run" and meta["object"] == "cube"
    assert read_attachments(data) == [
        ("plan/p1.json", "application/json", b'{"format": "probe-plan/1"}')
    ]


def test_writer_refuses_misuse():
    _installed(POSE)
    buf = io.BytesIO()
    writer = CdrMcapWriter(buf)
    writer.add_channel("/a", POSE)
    assert writer.add_channel("/a", "geometry_msgs/PoseStamped") == 1  # same type: same channel
    with pytest.raises(
        RecordingError, match=r"'/a' is already recorded as geometry_msgs/msg/PoseStamped"
    ):
        writer.add_channel("/a", STATUS)
    with pytest.raises(RecordingError, match=r"topic '/b' has no channel"):
        writer.write("/b", b"", 0)
    writer.finish()
    writer.finish()  # idempotent
    with pytest.raises(RecordingError, match="finished"):
        writer.write("/a", b"", 0)
    with pytest.raises(RecordingError, match="compression 'brotli' is not available"):
        CdrMcapWriter(io.BytesIO(), compression="brotli")


def test_flush_interval_puts_old_data_on_the_stream():
    _installed(POSE)
    now = [0.0]
    buf = io.BytesIO()
    writer = CdrMcapWriter(buf, chunk_size=10**9, flush_interval_s=0.5, clock=lambda: now[0])
    writer.add_channel("/a", POSE)
    enc = _codec(POSE)
    writer.write("/a", enc({}), 1)
    writer.write("/a", enc({}), 2)
    # Nothing but the header is on the stream while the chunk is young...
    assert recover(buf.getvalue(), io.BytesIO()).messages == 0
    now[0] = 0.6
    assert writer.maybe_flush()
    # ...and the two messages are once it is older than the interval.
    assert recover(buf.getvalue(), io.BytesIO()).messages == 2
    assert not writer.maybe_flush()  # nothing open any more


# -- recovery ----------------------------------------------------------------------------


def _chunks_with_end_offsets(data: bytes):
    """(end offset, [(topic-less channel id, sequence, data)]) per chunk of an intact file."""
    summary = make_reader(io.BytesIO(data)).get_summary()
    out = []
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        record_bytes = data[
            index.chunk_start_offset : index.chunk_start_offset + index.chunk_length
        ]
        reader = StreamReader(io.BytesIO(record_bytes), skip_magic=True, emit_chunks=True)
        chunk = next(iter(reader.records))
        assert isinstance(chunk, Chunk)
        msgs = [(r.sequence, r.data) for r in breakup_chunk(chunk) if hasattr(r, "sequence")]
        out.append((index.chunk_start_offset + index.chunk_length, msgs))
    return out


def test_recover_intact_file_is_lossless():
    _installed(STATUS)
    buf = io.BytesIO()
    _write_session(buf, 50, np.random.default_rng(2), chunk_size=2048)
    fixed = io.BytesIO()
    report = recover(buf.getvalue(), fixed)
    assert report.complete and report.truncated_at is None
    # metadata: rosbag2's record (ROS_DISTRO) and the session's
    assert report.messages == 100 and report.metadata == 2 and report.attachments == 1
    assert [
        (m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
        for m in iter_raw_messages(fixed.getvalue())
    ] == [
        (m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
        for m in iter_raw_messages(buf.getvalue())
    ]


def test_recover_truncated_file_keeps_every_complete_chunk():
    _installed(STATUS)
    buf = io.BytesIO()
    _write_session(buf, 200, np.random.default_rng(3), chunk_size=3000)
    data = buf.getvalue()
    chunks = _chunks_with_end_offsets(data)
    data_end = make_reader(io.BytesIO(data)).get_summary().chunk_indexes[-1]
    rng = np.random.default_rng(4)
    # Cuts at chunk boundaries (±1 byte) and at random places inside the data section.
    cuts = {end + d for end, _ in chunks for d in (-1, 0, 1)}
    cuts |= set(rng.integers(20, data_end.chunk_start_offset + data_end.chunk_length, 30).tolist())
    for cut in sorted(cuts):
        expected = [m for end, msgs in chunks if end <= cut for m in msgs]
        fixed = io.BytesIO()
        report = recover(data[:cut], fixed)
        got = [(m.sequence, m.data) for m in iter_raw_messages(fixed.getvalue())]
        # Log-time order in the reader: compare as multisets of (sequence, bytes).
        assert sorted(got) == sorted(expected), f"cut at {cut}"
        assert report.messages == len(expected)
        assert not report.complete and report.truncated_at <= cut
        assert report.metadata == 2  # rosbag2's and the session's, before the first chunk
        # The repaired file is complete: summary and statistics are present.
        summary = make_reader(io.BytesIO(fixed.getvalue())).get_summary()
        assert summary is not None and summary.statistics.message_count == len(expected)


def test_recover_skips_a_corrupt_chunk_and_goes_on():
    _installed(STATUS)
    buf = io.BytesIO()
    _write_session(buf, 100, np.random.default_rng(5), chunk_size=3000, compression="none")
    data = bytearray(buf.getvalue())
    chunks = _chunks_with_end_offsets(bytes(data))
    (victim_end, victim_msgs) = chunks[2]
    data[victim_end - 10] ^= 0xFF  # inside the chunk's records: the CRC no longer matches
    report = recover(bytes(data), io.BytesIO())
    assert report.bad_chunks == 1
    assert report.messages == 200 - len(victim_msgs)
    assert report.complete


def test_recover_refuses_a_non_mcap_file():
    with pytest.raises(RecordingError, match="not an MCAP file"):
        recover(b"hello world, not a recording", io.BytesIO())


def test_reading_a_truncated_file_points_to_recover():
    _installed(STATUS)
    buf = io.BytesIO()
    _write_session(buf, 50, np.random.default_rng(6), chunk_size=2048)
    with pytest.raises(RecordingError, match="probe-mcap-recover"):
        list(iter_raw_messages(buf.getvalue()[: len(buf.getvalue()) // 2]))


def test_recover_cli(tmp_path, capsys):
    _installed(STATUS)
    buf = io.BytesIO()
    _write_session(buf, 40, np.random.default_rng(7), chunk_size=2048)
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(buf.getvalue()[: len(buf.getvalue()) * 2 // 3])
    fixed = tmp_path / "fixed.mcap"
    assert recover_main([str(broken), str(fixed)]) == 0
    out = capsys.readouterr().out
    assert "truncated at byte" in out and "recovered" in out
    assert len(list(iter_raw_messages(fixed))) > 0
    assert recover_main([str(tmp_path / "none.mcap"), str(tmp_path / "x.mcap")]) == 2
    assert "cannot open recording" in capsys.readouterr().err


# -- against rclpy's serialiser ----------------------------------------------------------------


def test_schema_decodes_what_rclpy_serialises(ros_import):
    serialization = ros_import("rclpy.serialization")
    probe_msgs = ros_import("probe_msgs.msg")
    geometry_msgs = ros_import("geometry_msgs.msg")
    sensor_msgs = ros_import("sensor_msgs.msg")
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    plan = probe_msgs.ManipulationPlan()
    plan.header.stamp.sec, plan.header.stamp.nanosec = 7, 11
    plan.header.frame_id = "world"
    plan.plan_id = "p-42"
    plan.start_grasp = [1, 2, 3, 0]
    plan.probes = [probe_msgs.Probe(id=k + 1, half_angle=0.1 * k, length=1e-4) for k in range(4)]
    plan.contacts = [probe_msgs.ContactPoint(id=5) for _ in range(3)]
    plan.contacts[1].point.y = 2.5e-6
    step = probe_msgs.ManipulationStep(kind=1, angle=0.25, cost=0.5)
    step.tips_after[2].z = -1.0
    step.force_valid = [True, False, True, False]
    plan.steps = [probe_msgs.ManipulationStep(), step]
    plan.goal.orientation.w = 0.5
    plan.plan_json = '{"format": "probe-plan/1"}'
    joints = sensor_msgs.JointState(name=["a", "b"], position=[1.0, 2.0], velocity=[], effort=[3.0])
    poses = geometry_msgs.PoseArray(poses=[geometry_msgs.Pose() for _ in range(4)])
    poses.poses[3].position.x = 0.125
    status = probe_msgs.ExecutionStatus(state=4, step_index=-1, message="rejected: limits")
    factory = DecoderFactory()
    for sid, (type_name, msg) in enumerate(
        [
            ("probe_msgs/msg/ManipulationPlan", plan),
            ("sensor_msgs/msg/JointState", joints),
            ("geometry_msgs/msg/PoseArray", poses),
            ("probe_msgs/msg/ExecutionStatus", status),
        ],
        start=1,
    ):
        schema = Schema(
            id=sid, name=type_name, encoding="ros2msg", data=message_definition(type_name).encode()
        )
        decoded = factory.decoder_for("cdr", schema)(serialization.serialize_message(msg))
        if type_name.endswith("ManipulationPlan"):
            assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (7, 11)
            assert decoded.plan_id == "p-42" and list(decoded.start_grasp) == [1, 2, 3, 0]
            assert [p.id for p in decoded.probes] == [1, 2, 3, 4]
            assert decoded.probes[3].half_angle == pytest.approx(0.3)
            assert decoded.contacts[1].point.y == 2.5e-6
            assert decoded.steps[1].kind == 1 and decoded.steps[1].tips_after[2].z == -1.0
            assert list(decoded.steps[1].force_valid) == [True, False, True, False]
            assert decoded.goal.orientation.w == 0.5
            assert decoded.plan_json == plan.plan_json
        elif type_name.endswith("JointState"):
            assert decoded.name == ["a", "b"] and list(decoded.position) == [1.0, 2.0]
            assert list(decoded.effort) == [3.0] and list(decoded.velocity) == []
        elif type_name.endswith("PoseArray"):
            assert len(decoded.poses) == 4 and decoded.poses[3].position.x == 0.125
            assert decoded.poses[0].orientation.w == 1.0
        else:
            assert decoded.state == 4 and decoded.step_index == -1
            assert decoded.message == "rejected: limits"
