<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>probe_cell</name>
  <version>0.1.0</version>
  <description>
    Recording, replay and review of the four-probe micromanipulation cell: an MCAP recorder
    (ros2msg schemas, raw CDR messages, run metadata, crash recovery), a timed replay and a
    review renderer (plots, 3D animation, self-contained HTML page).
  </description>
  <maintainer email="dev@example.invalid">Probe cell developers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the package imports at run time, and nothing else
       (tests/unit/test_package_manifests.py); the recorder imports the message packages
       of the cell's topics by type name (sensor_msgs, rosgraph_msgs). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>probe_common</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>probe_msgs</exec_depend>
  <exec_depend>probe_planner</exec_depend>
  <exec_depend>probe_driver</exec_depend>
  <exec_depend>probe_driver_sim</exec_depend>
  <exec_depend>probe_executive</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-trimesh</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
    <!-- No rosdep keys we rely on: from PyPI (requirements-core.txt, constraints.txt).
         fast-simplification is trimesh's decimation (scene.py). -->
    <pip_depend>mcap</pip_depend>
    <pip_depend>mcap-ros2-support</pip_depend>
    <pip_depend>zstandard</pip_depend>
    <pip_depend>lz4</pip_depend>
    <pip_depend>fast-simplification</pip_depend>
  </export>
</package>
