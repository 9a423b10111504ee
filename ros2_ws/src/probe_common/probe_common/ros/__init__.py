"""The ROS layer of the shared vocabulary: what every node does around its node.

May import rclpy, ``geometry_msgs`` and ``rcl_interfaces`` (nothing else of ROS).
:mod:`.node_runner` (the Jazzy ``main()`` of every console script), :mod:`.dds` (localhost
discovery unless configured), :mod:`.geometry_conversions` (``geometry_msgs`` ↔ µm / µN
leaves), :mod:`.interfaces` (the cell's topic, service and action names and their QoS)
and :mod:`.parameters` (read-only or live parameters).
"""
