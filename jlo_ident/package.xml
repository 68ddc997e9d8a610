<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>jlo_ident</name>
  <version>0.1.0</version>
  <description>Identification of the JLO motor, stiffness and friction models from recorded bags.</description>
  <maintainer email="jlo@example.org">JLO stack developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>jlo_msgs_py</exec_depend>
  <exec_depend>jlo_model</exec_depend>
  <exec_depend>jlo_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <!-- third-party Python imports, as rosdep keys (rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
