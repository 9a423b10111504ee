"""The cell's ROS interfaces in one place: topic, service and action names, and QoS.

Every node, the recorder and the tests take their names and profiles from here, so a name
or a depth cannot drift between a publisher and its subscribers (docs/recording.md lists
the topics and their types; the recorder's table of types is keyed by these names). Names
are relative, as the nodes create them (resolved in the node's namespace; ``/execute`` in
the default one), except ``/clock``, which ROS fixes.

QoS: every cell topic is reliable, keep-last, volatile, depth 10 (:data:`TOPIC_QOS`).
Volatile because nothing is latched: a plan on ``/execute`` is a command, and a late
subscriber must never receive a stale one. ``/clock`` is reliable too, so recorders match
it (rclpy's best-effort clock subscriptions match it as well). A subscriber that follows a
control-rate stream and must not drop while its executor lags (the executive on
``execution_status`` and ``object_pose_measured``, the cell's client) uses
:data:`FOLLOWER_QOS` (depth 50). The one exception to volatile is the executive's event
stream (:data:`EVENTS_QOS`, transient local): records of what happened, not commands.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    "CANCEL_TOPIC",
    "CLOCK_TOPIC",
    "DEFAULT_CONTROLLER",
    "DIAGNOSTICS_TOPIC",
    "DISTURBANCES_TOPIC",
    "EVENTS_DEPTH",
    "EVENTS_QOS",
    "EXECUTE_TOPIC",
    "EXECUTION_STATUS_TOPIC",
    "EXECUTIVE_EVENTS_TOPIC",
    "FOLLOWER_QOS",
    "FOLLOWER_QOS_DEPTH",
    "JOINT_STATES_TOPIC",
    "JOINT_TRAJECTORY_TOPIC",
    "LATCHED_TOPICS",
    "OBJECT_POSE_MEASURED_TOPIC",
    "OBJECT_POSE_TOPIC",
    "PLAN_SERVICE",
    "QOS_DEPTH",
    "REORIENT_ACTION",
    "SCENE_TOPIC",
    "TIP_POSES_TOPIC",
    "TOPIC_QOS",
    "absolute",
    "latched_qos",
    "reliable_qos",
]

# -- services and actions ---------------------------------------------------------------------

#: ``probe_msgs/srv/Plan``, served by the planner.
PLAN_SERVICE = "plan"
#: ``probe_msgs/action/Reorient``, served by the executive.
REORIENT_ACTION = "reorient"

# -- topics -----------------------------------------------------------------------------------

#: ``probe_msgs/msg/ManipulationPlan``: plans to execute (planner, executive → driver).
EXECUTE_TOPIC = "execute"
#: ``std_msgs/msg/Empty``: stop the plan being executed.
CANCEL_TOPIC = "cancel"
#: ``probe_msgs/msg/ExecutionStatus``: the driver's state, phase and progress.
EXECUTION_STATUS_TOPIC = "execution_status"
#: ``geometry_msgs/msg/PoseArray``: the four probe tips, probes 1..4 in order.
TIP_POSES_TOPIC = "tip_poses"
#: ``sensor_msgs/msg/JointState``: the twelve stage axes.
JOINT_STATES_TOPIC = "joint_states"
#: ``geometry_msgs/msg/PoseStamped``: the object's pose as the driver moves it (ground truth
#: in simulation).
OBJECT_POSE_TOPIC = "object_pose"
#: ``geometry_msgs/msg/PoseWithCovarianceStamped``: the object's pose as the camera measures it.
OBJECT_POSE_MEASURED_TOPIC = "object_pose_measured"
#: ``std_msgs/msg/String`` (one JSON object each): what a disturbance profile did.
DISTURBANCES_TOPIC = "disturbances"
#: ``std_msgs/msg/String`` (one JSON object each): the executive's goals, replans and results.
EXECUTIVE_EVENTS_TOPIC = "executive_events"
#: ``visualization_msgs/msg/MarkerArray``: the live 3D scene.
SCENE_TOPIC = "scene"
#: ``rosgraph_msgs/msg/Clock``: simulated time, when a node runs faster than real time.
CLOCK_TOPIC = "/clock"
#: ``diagnostic_msgs/msg/DiagnosticArray``: every node's health, ~1 Hz (absolute, as
#: diagnostic_updater publishes it: one per ROS graph).
DIAGNOSTICS_TOPIC = "/diagnostics"
#: ``trajectory_msgs/msg/JointTrajectory`` under a controller's name: joint_trajectory_
#: controller's topic interface (the simulator takes it; the bridge sends on it).
JOINT_TRAJECTORY_TOPIC = "joint_trajectory"
#: The default controller name of that interface.
DEFAULT_CONTROLLER = "joint_trajectory_controller"


def absolute(name: str) -> str:
    """``name`` in the default namespace (``"execute"`` → ``"/execute"``)."""
    return name if name.startswith("/") else "/" + name


# -- QoS --------------------------------------------------------------------------------------

#: Depth of the cell's topics, publishers and subscribers alike.
QOS_DEPTH = 10
#: Depth of a subscriber that follows a control-rate stream and must not drop while its
#: executor lags (0.1 s of statuses at 500 Hz).
FOLLOWER_QOS_DEPTH = 50


def _reliable_keep_last(depth: int, durability: DurabilityPolicy) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
    )


def reliable_qos(depth: int) -> QoSProfile:
    """Reliable, keep-last ``depth``, volatile: the profile of every cell topic."""
    return _reliable_keep_last(depth, DurabilityPolicy.VOLATILE)


def latched_qos(depth: int) -> QoSProfile:
    """Reliable, keep-last ``depth``, transient local: a subscriber that matches late still
    receives the last ``depth`` messages (a volatile subscriber is compatible with it)."""
    return _reliable_keep_last(depth, DurabilityPolicy.TRANSIENT_LOCAL)


#: The cell's topics (publishers and subscribers).
TOPIC_QOS = reliable_qos(QOS_DEPTH)
#: Depth of the event streams' history (:data:`EVENTS_QOS`): a goal's events, many times over.
EVENTS_DEPTH = 100
#: The executive's events. Few, and each one matters: transient local so that a recorder
#: whose subscription the executive has not matched yet when a goal starts (discovery is
#: asynchronous and per pair of processes: a fresh-clone run lost a goal's first event so)
#: still receives it once matched. The recorder subscribes to these transient local too
#: and drops what was published before it started (:data:`LATCHED_TOPICS`).
EVENTS_QOS = latched_qos(EVENTS_DEPTH)
#: The relative names of the cell's topics published with :data:`EVENTS_QOS`, in any
#: namespace.
LATCHED_TOPICS = frozenset({EXECUTIVE_EVENTS_TOPIC})
#: A subscriber that follows a control-rate stream (see :data:`FOLLOWER_QOS_DEPTH`).
FOLLOWER_QOS = reliable_qos(FOLLOWER_QOS_DEPTH)
