"""Messages ↔ the driver interface's records, named ``<target>_from_<source>``.

The plan message read as the driver sees it (:func:`driver_plan_from_msg`, the one reader
of ``ManipulationPlan`` into a :class:`~probe_driver.plan_records.DriverPlan`), its size
limits, and the cell's state as every driver publishes it (tips, joints, object pose).

ROS messages are SI (REP 103): metres, metres per second. The core is in micrometres.
Points, vectors and quaternions cross with the planner's leaf conversions
(:mod:`probe_common.ros.geometry_conversions`, one unit boundary for every node); joint
positions and velocities are scaled here with the same ``UM_PER_M``.
"""

from __future__ import annotations

import json
import struct

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import PoseArray, PoseStamped
from probe_msgs.msg import (
    ContactPoint,
    ExecutionStatus,
    ManipulationPlan,
    ManipulationStep,
    Probe,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from probe_common.probes import N_PROBES
from probe_common.ros.geometry_conversions import (
    direction_from_msg,
    displacement_from_msg,
    force_from_msg,
    point_from_msg,
    point_msg_from_point,
    pose_msg_from_pose,
    quat_from_msg,
    quaternion_msg_from_quat,
    vector3_msg_from_direction,
    vector3_msg_from_displacement,
)
from probe_common.stamps import ns_from_stamp, sec_nanosec_from_ns
from probe_common.units import UM_PER_M, UN_PER_N
from probe_driver.errors import PlanRejectedError
from probe_driver.joint_trajectory import JointPoints
from probe_driver.plan_records import DriverPlan, PlanStep
from probe_driver.segments import MotionSample
from probe_driver.stages import JOINT_NAMES
from probe_driver.status import DriverStatus

# Size limits on a plan message. A plan is a command: one beyond these is a mistake or an
# attack, and reading and checking it would stall the control loop (rclpy needs ~6 s to
# deserialise 100 000 steps, validation ~0.6 ms per step). Planner plans have tens of steps.

#: Largest accepted serialised plan message [bytes] (checked before it is deserialised).
MAX_PLAN_BYTES = 8 * 1024 * 1024
#: Most steps a plan may have.
MAX_PLAN_STEPS = 1000
#: Most contact points a plan may list (the planner samples at most 200).
MAX_PLAN_CONTACTS = 10_000
#: Longest accepted ``plan_id`` [characters] (it is echoed in every status).
MAX_PLAN_ID_LENGTH = 256


def clip_plan_id(plan_id: str) -> str:
    """``plan_id`` cut to :data:`MAX_PLAN_ID_LENGTH` characters, for statuses and logs."""
    return plan_id if len(plan_id) <= MAX_PLAN_ID_LENGTH else plan_id[:MAX_PLAN_ID_LENGTH] + "..."


def plan_id_from_serialized(data: bytes) -> str:
    """The ``plan_id`` of a serialised ``ManipulationPlan`` (CDR), without deserialising it.

    Reads the encapsulation header, ``header.stamp`` (8 bytes), ``header.frame_id`` and
    ``plan_id`` (CDR strings: uint32 length including the NUL, then the bytes, 4-aligned).
    Used to name an oversized plan in its rejection.

    Parameters
    ----------
    data : bytes
        The message as a raw subscription delivers it.

    Returns
    -------
    str
        The id, clipped by :func:`clip_plan_id`; ``""`` if the bytes cannot be read so.
    """
    try:
        order = "<" if data[1] & 1 else ">"  # odd encapsulation ids are little-endian
        offset = 4 + 8  # encapsulation, then builtin_interfaces/Time
        (n,) = struct.unpack_from(order + "I", data, offset)
        offset += 4 + n
        offset = 4 + (offset - 4 + 3) // 4 * 4  # CDR alignment counts after encapsulation
        (n,) = struct.unpack_from(order + "I", data, offset)
        if n == 0 or offset + 4 + n > len(data):
            return ""
        raw = data[offset + 4 : offset + 4 + min(n - 1, MAX_PLAN_ID_LENGTH + 1)]
        return clip_plan_id(raw.decode("utf-8", errors="replace"))
    except (IndexError, struct.error):
        return ""


def plan_msg_size_problems(msg: ManipulationPlan) -> list[str]:
    """Size limits a plan message breaks (empty when none); cheap, so checked first.

    Limits: :data:`MAX_PLAN_STEPS` steps, :data:`MAX_PLAN_CONTACTS` contacts, four probes,
    :data:`MAX_PLAN_ID_LENGTH` characters of ``plan_id``.
    """
    problems = []
    if len(msg.steps) > MAX_PLAN_STEPS:
        problems.append(f"plan has {len(msg.steps)} steps, more than {MAX_PLAN_STEPS}")
    if len(msg.contacts) > MAX_PLAN_CONTACTS:
        problems.append(f"plan has {len(msg.contacts)} contacts, more than {MAX_PLAN_CONTACTS}")
    if len(msg.probes) > N_PROBES:
        problems.append(f"plan has {len(msg.probes)} probes, the driver has {N_PROBES}")
    if len(msg.plan_id) > MAX_PLAN_ID_LENGTH:
        problems.append(
            f"plan_id is {len(msg.plan_id)} characters long, more than {MAX_PLAN_ID_LENGTH}"
        )
    return problems


def plan_step_from_msg(msg: ManipulationStep) -> PlanStep:
    """probe_msgs/ManipulationStep [m] → :class:`PlanStep` [µm]."""
    return PlanStep(
        kind=int(msg.kind),
        grasp_before=np.asarray(msg.grasp_before),
        grasp_after=np.asarray(msg.grasp_after),
        axis_world=direction_from_msg(msg.axis),
        angle=float(msg.angle),
        orientation_before=quat_from_msg(msg.orientation_before),
        orientation_after=quat_from_msg(msg.orientation_after),
        translation_world=displacement_from_msg(msg.translation),
        position_before=point_from_msg(msg.position_before),
        position_after=point_from_msg(msg.position_after),
        tips_before=np.array([point_from_msg(p) for p in msg.tips_before]),
        tips_after=np.array([point_from_msg(p) for p in msg.tips_after]),
        forces_world=_forces_from_msg(msg),
    )


def _forces_from_msg(msg: ManipulationStep) -> np.ndarray | None:
    """Force set-points [µN], NaN rows where not valid; None when the step has none."""
    valid = [bool(v) for v in msg.force_valid]
    if not any(valid):
        return None
    return np.array(
        [
            force_from_msg(f) if ok else (np.nan,) * 3
            for f, ok in zip(msg.forces, valid, strict=True)
        ]
    )


def driver_plan_from_msg(msg: ManipulationPlan) -> DriverPlan:
    """probe_msgs/ManipulationPlan [m] → :class:`DriverPlan` [µm].

    Raises
    ------
    PlanRejectedError
        When the message breaks a size limit (:func:`plan_msg_size_problems`) or cannot
        even be read as a plan (e.g. an unknown step kind).
    """
    problems = plan_msg_size_problems(msg)
    if problems:
        raise PlanRejectedError(problems)
    return DriverPlan(
        plan_id=msg.plan_id,
        probe_ids=tuple(int(p.id) for p in msg.probes),
        probe_axes_world=np.array([direction_from_msg(p.axis) for p in msg.probes]).reshape(-1, 3),
        contact_ids=np.array([int(c.id) for c in msg.contacts], dtype=np.int64),
        contact_points_object=np.array([point_from_msg(c.point) for c in msg.contacts]).reshape(
            -1, 3
        ),
        start_orientation=quat_from_msg(msg.start.orientation),
        start_position=point_from_msg(msg.start.position),
        start_grasp=np.asarray(msg.start_grasp),
        goal_orientation=quat_from_msg(msg.goal.orientation),
        goal_position=point_from_msg(msg.goal.position),
        steps=tuple(plan_step_from_msg(s) for s in msg.steps),
        object_name=msg.object_name,
        object_radius=float(msg.object_radius) * UM_PER_M,
        probe_half_angles=np.array([float(p.half_angle) for p in msg.probes]),
        contact_normals_object=np.array([direction_from_msg(c.normal) for c in msg.contacts])
        if any(c.normal.x or c.normal.y or c.normal.z for c in msg.contacts)
        else np.zeros((0, 3)),
        mu=float(msg.params.friction_coefficient),
        f_max=float(msg.params.max_force) * UN_PER_N,
        f_pulloff=float(msg.params.pulloff_force) * UN_PER_N,
    )


def _half_angles(plan: DriverPlan) -> np.ndarray:
    """The plan's half-angles, or zeros (unknown) for each probe when it has none."""
    half = plan.probe_half_angles
    return half if len(half) == len(plan.probe_ids) else np.zeros(len(plan.probe_ids))


def step_msg_from_plan_step(step: PlanStep) -> ManipulationStep:
    """:class:`PlanStep` [µm] → probe_msgs/ManipulationStep [m] (no force set-points)."""
    return ManipulationStep(
        kind=step.kind.code,
        grasp_before=np.asarray(step.grasp_before, dtype=np.int32),
        grasp_after=np.asarray(step.grasp_after, dtype=np.int32),
        axis=vector3_msg_from_direction(step.axis_world),
        angle=float(step.angle),
        orientation_before=quaternion_msg_from_quat(step.orientation_before),
        orientation_after=quaternion_msg_from_quat(step.orientation_after),
        translation=vector3_msg_from_displacement(step.translation_world),
        position_before=point_msg_from_point(step.position_before),
        position_after=point_msg_from_point(step.position_after),
        tips_before=[point_msg_from_point(p) for p in step.tips_before],
        tips_after=[point_msg_from_point(p) for p in step.tips_after],
        cost=abs(float(step.angle)),
    )


def plan_msg_from_driver_plan(
    plan: DriverPlan, *, stamp: Time | None = None, frame_id: str = "world"
) -> ManipulationPlan:
    """:class:`DriverPlan` [µm] → probe_msgs/ManipulationPlan [m].

    For tests and tools that feed the driver without the planner: probe lengths, contact
    normals, force set-points and ``plan_json`` are left empty, half-angles 0 unless the
    plan has them.
    """
    return ManipulationPlan(
        header=Header(stamp=stamp or Time(), frame_id=frame_id),
        plan_id=plan.plan_id,
        object_name=plan.object_name,
        object_radius=float(plan.object_radius) / UM_PER_M,
        probes=[
            Probe(id=pid, axis=vector3_msg_from_direction(axis), half_angle=float(half))
            for pid, axis, half in zip(
                plan.probe_ids,
                plan.probe_axes_world,
                _half_angles(plan),
                strict=True,
            )
        ],
        contacts=[
            ContactPoint(id=int(cid), point=point_msg_from_point(p))
            for cid, p in zip(plan.contact_ids, plan.contact_points_object, strict=True)
        ],
        start=pose_msg_from_pose(plan.start_position, plan.start_orientation),
        goal=pose_msg_from_pose(plan.goal_position, plan.goal_orientation),
        start_grasp=np.asarray(plan.start_grasp, dtype=np.int32),
        steps=[step_msg_from_plan_step(s) for s in plan.steps],
        cost_rotation=float(sum(abs(s.angle) for s in plan.steps)),
    )


def pose_array_from_tips(tips_world, probe_orientations, stamp: Time, frame_id: str) -> PoseArray:
    """Tip positions [µm] → geometry_msgs/PoseArray [m], probes 1..4 in order.

    Parameters
    ----------
    tips_world : array_like, shape (4, 3)
        World [µm].
    probe_orientations : array_like, shape (4, 4)
        Each probe's fixed orientation ``[x, y, z, w]`` (taking +z to its axis).
    stamp : builtin_interfaces/Time
    frame_id : str
    """
    return PoseArray(
        header=Header(stamp=stamp, frame_id=frame_id),
        poses=[
            pose_msg_from_pose(t, q) for t, q in zip(tips_world, probe_orientations, strict=True)
        ],
    )


def joint_state_from_sample(sample: MotionSample, stamp: Time, frame_id: str) -> JointState:
    """One unbatched :class:`MotionSample` → sensor_msgs/JointState [m, m/s] (12 axes)."""
    return JointState(
        header=Header(stamp=stamp, frame_id=frame_id),
        name=list(JOINT_NAMES),
        position=[float(v) / UM_PER_M for v in sample.joint_positions],
        velocity=[float(v) / UM_PER_M for v in sample.joint_velocities],
    )


def pose_stamped_from_object(position, orientation, stamp: Time, frame_id: str) -> PoseStamped:
    """Object position [µm] and orientation ``[x, y, z, w]`` → geometry_msgs/PoseStamped [m]."""
    return PoseStamped(
        header=Header(stamp=stamp, frame_id=frame_id),
        pose=pose_msg_from_pose(position, orientation),
    )


# -- joint trajectories (trajectory_msgs/JointTrajectory; docs/driver.md, "Joint trajectories")


def _duration_msg(seconds: float) -> Duration:
    sec, nanosec = sec_nanosec_from_ns(round(float(seconds) * 1e9))
    return Duration(sec=sec, nanosec=nanosec)


def joint_trajectory_msg_from_points(
    points: JointPoints, stamp: Time, frame_id: str = ""
) -> JointTrajectory:
    """:class:`JointPoints` [µm] → trajectory_msgs/JointTrajectory [m, m/s] for the twelve
    stage axes; ``stamp`` is when the first point is due (zero: on receipt, as
    joint_trajectory_controller reads it)."""
    positions = points.positions / UM_PER_M
    velocities = points.velocities / UM_PER_M
    return JointTrajectory(
        header=Header(stamp=stamp, frame_id=frame_id),
        joint_names=list(JOINT_NAMES),
        points=[
            JointTrajectoryPoint(
                positions=positions[i].tolist(),
                velocities=velocities[i].tolist(),
                time_from_start=_duration_msg(points.times[i]),
            )
            for i in range(len(points.times))
        ],
    )


def joint_points_from_msg(msg: JointTrajectory) -> JointPoints:
    """trajectory_msgs/JointTrajectory [m, m/s] → :class:`JointPoints` [µm], in the stages'
    joint order (the message may order its joints otherwise; velocities default to 0).

    Raises
    ------
    ValueError
        A stage axis missing, an unknown joint, a point of the wrong length, times not
        increasing.
    """
    names = list(msg.joint_names)
    if sorted(names) != sorted(JOINT_NAMES) or len(set(names)) != len(names):
        raise ValueError(
            f"a stage trajectory names the 12 axes {', '.join(JOINT_NAMES)}; got {names}"
        )
    order = [names.index(j) for j in JOINT_NAMES]
    n = len(msg.points)
    times = np.empty(n)
    positions = np.empty((n, len(JOINT_NAMES)))
    velocities = np.zeros((n, len(JOINT_NAMES)))
    for i, point in enumerate(msg.points):
        if len(point.positions) != len(names):
            raise ValueError(f"point {i} has {len(point.positions)} positions, not {len(names)}")
        times[i] = ns_from_stamp(point.time_from_start) * 1e-9
        positions[i] = np.asarray(point.positions, dtype=float)[order]
        if len(point.velocities):
            if len(point.velocities) != len(names):
                raise ValueError(f"point {i} has {len(point.velocities)} velocities")
            velocities[i] = np.asarray(point.velocities, dtype=float)[order]
    return JointPoints(times, positions * UM_PER_M, velocities * UM_PER_M)


def tips_from_joint_state(msg: JointState) -> np.ndarray:
    """sensor_msgs/JointState [m] → tips, shape (4, 3), world [µm] (the stage axes read
    the tips' world coordinates; by name, any order).

    Raises
    ------
    ValueError
        A stage axis missing or without a position.
    """
    index = {name: i for i, name in enumerate(msg.name)}
    missing = [j for j in JOINT_NAMES if j not in index or index[j] >= len(msg.position)]
    if missing:
        raise ValueError(f"joint_states lacks the stage axes {missing}")
    values = np.array([msg.position[index[j]] for j in JOINT_NAMES], dtype=float)
    return values.reshape(N_PROBES, 3) * UM_PER_M


def trajectory_document_from_points(points: JointPoints) -> dict:
    """The ``probe-joint-trajectory/1`` document of ``--trajectory`` files (SI, JSON
    types): ``joint_names``, ``points`` (``positions`` [m], ``velocities`` [m/s],
    ``time_from_start`` [s]), ``markers`` (:class:`TrajectoryMarker` dicts), ``plan_id``."""
    positions = points.positions / UM_PER_M
    velocities = points.velocities / UM_PER_M
    return {
        "format": "probe-joint-trajectory/1",
        "plan_id": points.plan_id,
        "joint_names": list(JOINT_NAMES),
        "points": [
            {
                "positions": positions[i].tolist(),
                "velocities": velocities[i].tolist(),
                "time_from_start": float(points.times[i]),
            }
            for i in range(len(points.times))
        ],
        "markers": [m.to_dict() for m in points.markers],
    }


def markers_json_from_points(points: JointPoints) -> str:
    """The markers of ``points`` as the JSON list of ``Plan.srv``'s ``trajectory_markers``."""
    return json.dumps([m.to_dict() for m in points.markers])


def status_msg_from_status(status: DriverStatus, stamp: Time, frame_id: str) -> ExecutionStatus:
    """:class:`DriverStatus` → probe_msgs/ExecutionStatus."""
    return ExecutionStatus(
        header=Header(stamp=stamp, frame_id=frame_id),
        state=int(status.state),
        plan_id=status.plan_id,
        phase=int(status.phase),
        step_index=int(status.step_index),
        step_count=int(status.step_count),
        step_progress=float(status.step_progress),
        progress=float(status.progress),
        message=status.message,
    )
