<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>probe_executive</name>
  <version>0.1.0</version>
  <description>
    The executive of the four-probe micromanipulation cell: serves the /reorient action
    (probe_msgs/action/Reorient), plans through /plan, executes through /execute, watches
    the measured object pose and replans from it when the part deviates from the plan.
  </description>
  <maintainer email="dev@example.invalid">Probe cell developers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the package imports at run time, and nothing else
       (tests/unit/test_package_manifests.py). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>probe_common</exec_depend>
  <exec_depend>probe_msgs</exec_depend>
  <exec_depend>probe_driver</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
