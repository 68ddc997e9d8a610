<?xml version="1.0"?>
<!--
  Two complete stacks side by side, one per ankle: /left/... and /right/... (stack.launch.xml twice).
  Nothing is shared but /clock, which only the left plant publishes.

    ros2 launch jlo_controller bilateral.launch.xml
    ros2 launch jlo_controller bilateral.launch.xml foxglove:=true   (one live view of both sides)
    ros2 run jlo_controller switch feedback_linearizing (option namespace /left): changes the left one only

  The nodes of both stacks are required (stack.launch.xml): when one exits, both stacks stop.
-->
<launch>
  <arg name="left_controller" default="pd_star" description="controller that drives the left stack first">
    <choice value="pd_star"/>
    <choice value="feedback_linearizing"/>
    <choice value="preview"/>
  </arg>
  <arg name="right_controller" default="pd_star" description="controller that drives the right stack first">
    <choice value="pd_star"/>
    <choice value="feedback_linearizing"/>
    <choice value="preview"/>
  </arg>
  <arg name="plant_params" default="$(find-pkg-share jlo_sim)/config/plant.yaml"
       description="params file of both plants (sections keyed /**/plant:, /left/plant: or /right/plant:)"/>
  <arg name="reference_shape" default="trapezoid_pulses" description="torque reference of both stacks"/>
  <arg name="use_sim_time" default="true" description="every node of both stacks on the left plant's /clock"/>
  <arg name="foxglove" default="false"
       description="also start one Foxglove bridge for both sides (/left/... and /right/... on ws://127.0.0.1:foxglove_port)"/>
  <arg name="foxglove_port" default="8765" description="port of the Foxglove bridge"/>
  <arg name="foxglove_max_rate_hz" default="1000.0"
       description="at most this many messages a second of each topic to the live view's clients (0 = all; docs/foxglove.md)"/>

  <group>
    <include file="$(find-pkg-share jlo_controller)/launch/stack.launch.xml">
      <arg name="namespace" value="left"/>
      <arg name="controller" value="$(var left_controller)"/>
      <arg name="plant_params" value="$(var plant_params)"/>
      <arg name="reference_shape" value="$(var reference_shape)"/>
      <arg name="use_sim_time" value="$(var use_sim_time)"/>
      <arg name="publish_clock" value="true"/>
      <arg name="foxglove" value="false"/>
    </include>
  </group>
  <group>
    <include file="$(find-pkg-share jlo_controller)/launch/stack.launch.xml">
      <arg name="namespace" value="right"/>
      <arg name="controller" value="$(var right_controller)"/>
      <arg name="plant_params" value="$(var plant_params)"/>
      <arg name="reference_shape" value="$(var reference_shape)"/>
      <arg name="use_sim_time" value="$(var use_sim_time)"/>
      <arg name="publish_clock" value="false"/>
      <arg name="foxglove" value="false"/>
    </include>
  </group>
  <node pkg="jlo_msgs_py" exec="foxglove_bridge" name="foxglove_bridge" if="$(var foxglove)">
    <param name="port" value="$(var foxglove_port)"/>
    <param name="max_rate_hz" value="$(var foxglove_max_rate_hz)"/>
    <param name="use_sim_time" value="$(var use_sim_time)"/>
  </node>
</launch>
