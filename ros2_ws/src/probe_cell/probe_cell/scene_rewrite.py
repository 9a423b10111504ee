"""Offline: add the ``/scene`` a live ``probe-scene`` node would have published to a copy
of a recording (``probe-scene --recording IN.mcap --output OUT.mcap``; no ROS graph).

Every message, metadata record and attachment is copied as it is; the scenes are drawn by
the same :class:`~probe_cell.scene_builder.SceneBuilder` as live, from the recorded
``/execute``, ``/tip_poses``, ``/object_pose`` and ``/execution_status``, so live and
offline scenes pick the same ticks (the builder's grid of stamps) whatever the order the
messages arrived in.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from geometry_msgs.msg import PoseArray, PoseStamped
from probe_msgs.msg import ExecutionStatus
from rclpy.serialization import deserialize_message, serialize_message

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.layout import Source
from probe_cell.mcap_io.reader import (
    iter_decoded_messages,
    iter_raw_messages,
    read_attachments,
    read_metadata,
    read_topic_types,
)
from probe_cell.mcap_io.writer import CdrMcapWriter
from probe_cell.recorder import PLAN_TYPE
from probe_cell.scene_builder import SceneBuilder, SceneSettings
from probe_common.ros.interfaces import (
    EXECUTION_STATUS_TOPIC,
    OBJECT_POSE_TOPIC,
    SCENE_TOPIC,
    TIP_POSES_TOPIC,
    absolute,
)
from probe_common.stamps import ns_from_stamp

__all__ = ["SceneReport", "add_scene", "main"]


@dataclass(frozen=True)
class SceneReport:
    """What :func:`add_scene` wrote.

    Attributes
    ----------
    messages : int
        Messages copied from the input (an input ``/scene`` is not copied: it is redrawn).
    scenes : int
        ``/scene`` messages added.
    warnings : tuple of str
    """

    messages: int
    scenes: int
    warnings: tuple[str, ...]


_INPUTS = {
    absolute(TIP_POSES_TOPIC): ("geometry_msgs/msg/PoseArray", PoseArray),
    absolute(OBJECT_POSE_TOPIC): ("geometry_msgs/msg/PoseStamped", PoseStamped),
    absolute(EXECUTION_STATUS_TOPIC): ("probe_msgs/msg/ExecutionStatus", ExecutionStatus),
}


def add_scene(
    source: Source,
    output: IO[bytes],
    settings: SceneSettings | None = None,
    *,
    progress: Callable[[int], None] | None = None,
) -> SceneReport:
    """Copy a recording and add the ``/scene`` a live
    :class:`~probe_cell.scene_node.SceneNode` would have published.

    Every message, metadata record and attachment of ``source`` is copied as it is; the
    scenes are drawn from the recorded ``/execute``, ``/tip_poses``, ``/object_pose`` and
    ``/execution_status`` exactly as live (same :class:`SceneBuilder`), each logged at the
    receive time of the message that completed its tick and published at its stamp.

    Parameters
    ----------
    source : path, bytes or IO[bytes]
        A complete MCAP recording.
    output : IO[bytes]
        Where the new file goes (left open).
    settings : SceneSettings, optional
    progress : callable, optional
        Called with the number of messages read, about every 10 000.

    Raises
    ------
    RecordingError
        If the recording is unreadable or holds none of the cell's tip poses.
    """
    settings = settings or SceneSettings()
    warnings: list[str] = []
    builder = SceneBuilder(settings, warn=warnings.append)
    if isinstance(source, (str, os.PathLike)):
        source = Path(source).read_bytes()
    elif not isinstance(source, bytes):
        source = source.read()
    # Plans are decoded with the recording's own schema: a recording made before a field
    # was added to ManipulationPlan still gives its plan_id, object_name and plan_json.
    plan_topics = [t for t, name in read_topic_types(source).items() if name == PLAN_TYPE]
    plans = (
        {
            (m.topic, m.log_time_ns, m.sequence): msg
            for m, msg in iter_decoded_messages(source, topics=plan_topics)
        }
        if plan_topics
        else {}
    )
    copied = scenes = tips = 0
    # The input's own rosbag2 record is copied with its other metadata.
    with CdrMcapWriter(output, rosbag2_record=False) as writer:
        for name, record in read_metadata(source):
            writer.add_metadata(name, record)
        for name, media_type, data in read_attachments(source):
            writer.add_attachment(name, media_type, data)
        writer.add_channel(absolute(SCENE_TOPIC), "visualization_msgs/msg/MarkerArray")
        for i, message in enumerate(iter_raw_messages(source), start=1):
            if progress is not None and i % 10_000 == 0:
                progress(i)
            if message.topic == absolute(SCENE_TOPIC):
                continue
            if message.topic not in writer.topic_types:
                writer.add_channel(message.topic, message.schema_name)
            writer.write(
                message.topic,
                message.data,
                message.log_time_ns,
                message.publish_time_ns,
                message.sequence,
            )
            copied += 1
            if message.schema_name == PLAN_TYPE:
                plan = plans[(message.topic, message.log_time_ns, message.sequence)]
                builder.add_plan_message(plan)
                continue
            type_name, cls = _INPUTS.get(message.topic, ("", None))
            if cls is None or message.schema_name != type_name:
                continue
            tips += message.topic == absolute(TIP_POSES_TOPIC)
            scene = builder.add(deserialize_message(message.data, cls))
            if scene is not None:
                writer.write(
                    absolute(SCENE_TOPIC),
                    serialize_message(scene),
                    message.log_time_ns,
                    ns_from_stamp(scene.markers[0].header.stamp),
                    scenes,
                )
                scenes += 1
    if tips == 0:
        raise RecordingError(
            "the recording has no geometry_msgs/msg/PoseArray on /tip_poses: nothing to draw"
        )
    return SceneReport(copied, scenes, tuple(warnings))


def main(argv: list[str]) -> int:
    """``probe-scene --recording IN.mcap --output OUT.mcap [--rate HZ] [--scale S]
    [--cone-length UM] [--objects-dir DIR]``: add ``/scene`` to a recording (no ROS graph).

    Parameters
    ----------
    argv : list of str
        The command line without the program name (and without ``--ros-args``).

    Returns
    -------
    int
        0 on success, 2 for an unreadable recording or an unwritable output (argparse
        exits with 2 itself on bad arguments).
    """
    parser = argparse.ArgumentParser(
        prog="probe-scene",
        description="Without arguments: publish /scene live (ROS parameters via --ros-args). "
        "With --recording: add /scene to a recording.",
    )
    parser.add_argument("--recording", required=True, type=Path, help="input MCAP file")
    parser.add_argument("--output", required=True, type=Path, help="output MCAP file")
    defaults = SceneSettings()
    parser.add_argument("--rate", type=float, default=defaults.rate, help="scenes per second")
    parser.add_argument("--scale", type=float, default=defaults.scale, help="magnification")
    parser.add_argument(
        "--cone-length",
        type=float,
        default=defaults.cone_length_um,
        help="drawn cone height [µm] (0: modelled)",
    )
    parser.add_argument("--objects-dir", help="directory of user meshes (default: bundled)")
    parsed = parser.parse_args(argv)
    try:
        settings = SceneSettings(
            rate=parsed.rate,
            scale=parsed.scale,
            cone_length_um=parsed.cone_length,
            objects_dir=parsed.objects_dir,
        )
    except ValueError as exc:
        parser.error(str(exc))
    if parsed.output.resolve() == parsed.recording.resolve():
        parser.error("--output must differ from --recording (the input is read while writing)")
    tmp = parsed.output.with_name(parsed.output.name + ".part")
    try:
        with tmp.open("wb") as out:
            report = add_scene(
                parsed.recording,
                out,
                settings,
                progress=lambda n: print(f"probe-scene: {n} messages read", flush=True),
            )
        os.replace(tmp, parsed.output)  # no half-written output under the final name
    except (OSError, RecordingError) as exc:
        tmp.unlink(missing_ok=True)
        print(f"probe-scene: {exc}", file=sys.stderr)
        return 2
    for line in report.warnings:
        print(f"probe-scene: warning: {line}", file=sys.stderr)
    print(
        f"probe-scene: wrote {parsed.output}: {report.messages} messages copied, "
        f"{report.scenes} scenes added",
        flush=True,
    )
    return 0
