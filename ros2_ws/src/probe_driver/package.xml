<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>probe_driver</name>
  <version>0.1.0</version>
  <description>
    The driver interface of the four-probe micromanipulation cell, apart from any
    implementation: plans as a driver sees them, the checks a plan must pass before the
    stages move, trajectories and their segments, plan acceptance off the control loop,
    the plan and state message conversions and the driver's errors. The simulator
    (probe_driver_sim) is one implementation; the executive depends on this package only.
  </description>
  <maintainer email="dev@example.invalid">Probe cell developers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the package imports at run time, and nothing else
       (tests/unit/test_package_manifests.py). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>probe_msgs</exec_depend>
  <exec_depend>probe_common</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
