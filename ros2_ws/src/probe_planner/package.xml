<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>probe_planner</name>
  <version>0.1.0</version>
  <description>
    In-hand reorientation planning for a four-probe micromanipulation cell with adhesion:
    the planning core (no ROS), the planner node serving /plan, and the offline CLI.
  </description>
  <maintainer email="dev@example.invalid">Probe cell developers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the package imports at run time, and nothing else
       (tests/unit/test_package_manifests.py). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>probe_common</exec_depend>
  <exec_depend>probe_driver</exec_depend>
  <exec_depend>probe_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-trimesh</exec_depend>
  <!-- trimesh's spatial index (mesh.contains). -->
  <exec_depend>python3-rtree</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
    <!-- No rosdep keys: from PyPI (requirements-core.txt), also on a system ROS install.
         manifold3d is trimesh's boolean engine (core/solids.py). -->
    <pip_depend>osqp</pip_depend>
    <pip_depend>numba</pip_depend>
    <pip_depend>manifold3d</pip_depend>
  </export>
</package>
