<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>jlo_device</name>
  <version>0.1.0</version>
  <description>The device shell shared by the simulated plant and the ADS bridge: drive supervision, command arbitration by publisher GID, the enable/reset services, realtime pacing, drive status and diagnostics.</description>
  <maintainer email="jlo@example.org">JLO stack developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>jlo_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- third-party Python imports, as rosdep keys (rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
