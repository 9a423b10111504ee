<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>probe_common</name>
  <version>0.1.0</version>
  <description>
    The vocabulary every package of the four-probe micromanipulation cell shares: rotations
    and quaternion checks, units, step kinds, execution states, stamps, validators, the probe
    layout and its cone collision test (ROS-free), and the ROS layer every node uses (node
    runner, DDS defaults, geometry_msgs leaf conversions).
  </description>
  <maintainer email="dev@example.invalid">Probe cell developers</maintainer>
  <license>Apache-2.0</license>

  <!-- rclpy, geometry_msgs: only the probe_common.ros subpackage imports them. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
