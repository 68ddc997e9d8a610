<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>jlo_model</name>
  <version>0.1.0</version>
  <description>The JLO model: equations and nominal parameters shared by the simulator, the controllers and the identification (no ROS, no simulator).</description>
  <maintainer email="jlo@example.org">JLO stack developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>jlo_msgs_py</exec_depend>
  <!-- third-party Python imports, as rosdep keys (rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
