<?xml version="1.0"?>
<!--
  The JLO stack on hardware: the ADS bridge (the plant on the graph, a TwinCAT 3 PLC behind it), the
  torque reference, PD* and feedback linearization (FL+FF) and the manager that makes one of them drive
  jlo/command; controller:=preview adds the preview controller, with late_plan fall_back (the device
  runs on its own clock: a pulse whose plan is not done in time is driven by FL+FF and counted, a
  cycle never waits for the planner). With emulator:=true the PLC emulator (real ADS over TCP, the
  simulated JLO behind it) stands in for the PLC, on the given address.

    ros2 launch jlo_hw hardware.launch.xml ams_net_id:=5.12.34.56.1.1 ip_address:=192.168.1.10
    ros2 launch jlo_hw hardware.launch.xml emulator:=true
    ros2 launch jlo_hw hardware.launch.xml emulator:=true controller:=preview
    ros2 service call /jlo/drive/enable std_srvs/srv/SetBool "{data: true}"   # never automatic

  The drive starts disabled: nothing moves until jlo/drive/enable is called. docs/hardware.md.
  Every node is required (on_exit="shutdown"): when one exits, the launch stops all of them
  (docs/launch.md).
-->
<launch>
  <arg name="namespace" default="" description="namespace of the whole stack ('' = none: /jlo/state ...)"/>
  <arg name="emulator" default="false" description="true: start plc_emulator in place of a real PLC"/>
  <arg name="ams_net_id" default="127.0.0.1.1.1" description="the PLC's AMS Net ID"/>
  <arg name="ip_address" default="127.0.0.1" description="the PLC's IP address"/>
  <arg name="tcp_port" default="48898" description="ADS TCP port (48898)"/>
  <arg name="ams_port" default="851" description="AMS port of the PLC runtime (851)"/>
  <arg name="symbol_map" default="$(find-pkg-share jlo_hw)/config/symbol_map.yaml" description="symbol map YAML"/>
  <arg name="connect_timeout_s" default="3.0"
       description="how long the bridge tries to reach the PLC at start-up (with emulator:=true: 120 s)"/>
  <let name="connect_timeout_s" value="120.0" if="$(var emulator)"/>
  <arg name="bridge_params" default="$(find-pkg-share jlo_hw)/config/ads_bridge.yaml"
       description="the bridge's params file"/>
  <arg name="controller" default="pd_star" description="controller that drives first">
    <choice value="pd_star"/>
    <choice value="feedback_linearizing"/>
    <choice value="preview"/>
  </arg>
  <arg name="reference_shape" default="trapezoid_pulses"
       description="torque reference: constant, trapezoid_pulses, logistic_pulses, step, sine, chirp or csv"/>
  <arg name="horizon_cycles" default="250"
       description="with controller:=preview: cycles of jlo/reference/horizon the reference publishes"/>
  <arg name="late_plan" default="fall_back"
       description="with controller:=preview: fall_back (a late plan's pulse is FL+FF, counted) or wait (blocks the cycle)"/>
  <let name="preview" value="$(equals $(var controller) preview)"/>
  <let name="controllers" value="[pd_star, feedback_linearizing]"/>
  <let name="controllers" value="[pd_star, feedback_linearizing, preview]" if="$(var preview)"/>
  <let name="reference_horizon" value="0"/>
  <let name="reference_horizon" value="$(var horizon_cycles)" if="$(var preview)"/>

  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <node pkg="jlo_hw" exec="plc_emulator" name="plc_emulator" on_exit="shutdown" if="$(var emulator)"
          args="--ip $(var ip_address) --port $(var tcp_port) --ams-net-id $(var ams_net_id) --ams-port $(var ams_port)"/>
    <node pkg="jlo_hw" exec="ads_bridge" name="ads_bridge" on_exit="shutdown">
      <param from="$(var bridge_params)"/>
      <param name="ads.ams_net_id" value="$(var ams_net_id)"/>
      <param name="ads.ip_address" value="$(var ip_address)"/>
      <param name="ads.tcp_port" value="$(var tcp_port)"/>
      <param name="ads.ams_port" value="$(var ams_port)"/>
      <param name="ads.symbol_map_file" value="$(var symbol_map)"/>
      <param name="ads.connect_timeout_s" value="$(var connect_timeout_s)"/>
    </node>
    <node pkg="jlo_controller" exec="reference" name="reference" on_exit="shutdown">
      <param name="shape" value="$(var reference_shape)"/>
      <param name="node.horizon_cycles" value="$(var reference_horizon)"/>
    </node>
    <node pkg="jlo_controller" exec="pd_star" name="pd_star" on_exit="shutdown">
      <param name="node.autostart" value="inactive"/>
    </node>
    <node pkg="jlo_controller" exec="feedback_linearizing" name="feedback_linearizing" on_exit="shutdown">
      <param name="node.autostart" value="inactive"/>
    </node>
    <node pkg="jlo_controller" exec="preview" name="preview" on_exit="shutdown" if="$(var preview)">
      <param name="node.autostart" value="inactive"/>
      <param name="late_plan" value="$(var late_plan)"/>
    </node>
    <node pkg="jlo_controller" exec="manager" name="jlo_manager" on_exit="shutdown">
      <param name="controllers" value="$(var controllers)"/>
      <param name="initial_controller" value="$(var controller)"/>
    </node>
  </group>
</launch>
