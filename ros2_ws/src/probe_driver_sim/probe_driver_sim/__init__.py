"""probe_driver_sim: simulated XYZ stages of the four-probe cell that execute manipulation plans.

The node subscribes to ``/execute`` (``probe_msgs/msg/ManipulationPlan``), moves four
simulated stages within their speed and acceleration limits and publishes ``/tip_poses``,
``/joint_states``, ``/object_pose`` and ``/execution_status``.
"""

__version__ = "0.1.0"
