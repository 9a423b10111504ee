<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <!-- The directory is probe_msgs_py; the ROS package (and so the type names) is probe_msgs. -->
  <name>probe_msgs</name>
  <version>0.1.0</version>
  <description>
    ROS 2 interfaces of the four-probe micromanipulation cell: the /plan service
    (srv/Plan), manipulation plans and steps, execution status, probe and contact geometry.
  </description>
  <maintainer email="dev@example.invalid">Probe cell developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>
  <depend>action_msgs</depend>
  <depend>trajectory_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
