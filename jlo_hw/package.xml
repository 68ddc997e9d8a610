<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>jlo_hw</name>
  <version>0.1.0</version>
  <description>The JLO on hardware: the ADS bridge to a TwinCAT 3 PLC, the PLC template (Structured Text) and a PLC emulator that speaks real ADS.</description>
  <maintainer email="jlo@example.org">JLO stack developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>jlo_msgs_py</exec_depend>
  <exec_depend>jlo_model</exec_depend>
  <exec_depend>jlo_device</exec_depend>
  <!-- the emulator only (plc_emulator steps the simulated plant); the bridge does not import it -->
  <exec_depend>jlo_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <!-- third-party Python imports, as rosdep keys (rosdistro rosdep/python.yaml). pyads has no
       rosdep key: pip install pyads==3.6.0 (scripts/requirements.txt; docs/hardware.md) -->
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
