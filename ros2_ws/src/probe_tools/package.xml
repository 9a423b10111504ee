<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>probe_tools</name>
  <version>0.1.0</version>
  <description>
    Tooling of the four-probe micromanipulation cell, kept out of the product packages:
    generators of test parts (the reach corpus: seeded CAD-like micro-parts), their
    contact sheets, the benchmarks (planner, reach, closed loop, load), the sampling-quality
    evaluation and the process harness that the load benchmark and the tests share.
  </description>
  <maintainer email="dev@example.invalid">Probe cell developers</maintainer>
  <license>Apache-2.0</license>

  <!-- What the tooling imports (tests/unit/test_package_manifests.py). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>probe_msgs</exec_depend>
  <exec_depend>probe_common</exec_depend>
  <exec_depend>probe_planner</exec_depend>
  <exec_depend>probe_driver</exec_depend>
  <exec_depend>probe_driver_sim</exec_depend>
  <exec_depend>probe_executive</exec_depend>
  <exec_depend>probe_cell</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-trimesh</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-networkx</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
    <!-- No rosdep key: from PyPI (requirements-core.txt); trimesh's boolean engine. -->
    <pip_depend>manifold3d</pip_depend>
  </export>
</package>
