<?xml version="1.0"?>
<!--
  One complete JLO stack: the lock-step plant, the torque reference, both controllers (PD*, Eq. 5.12,
  and feedback linearization, Eqs. 5.3-5.11) and the manager that makes one of them drive jlo/command.
  controller:=preview adds the preview controller (plans each pulse from jlo/reference/horizon, FL+FF
  tracks) and makes the reference publish that horizon (horizon_cycles, default 250 = 0.25 s).

    ros2 launch jlo_controller stack.launch.xml
    ros2 launch jlo_controller stack.launch.xml namespace:=left controller:=feedback_linearizing
    ros2 launch jlo_controller stack.launch.xml controller:=preview
    ros2 launch jlo_controller stack.launch.xml foxglove:=true   (+ the live view on ws://127.0.0.1:8765)

  Every topic and service is relative (jlo/state ...), so under namespace:=left the stack is
  /left/jlo/state, /left/pd_star, /left/jlo_manager ... ; switch with
  `ros2 run jlo_controller switch feedback_linearizing` with the option namespace /left.

  Every node of the stack is required (on_exit="shutdown"): when one exits, e.g. a node that
  refuses its parameters with exit 2, the whole launch stops. An unknown controller:=... is refused
  before anything starts. docs/launch.md has the exit codes under the project's front and ros2launch.
-->
<launch>
  <arg name="namespace" default="" description="namespace of the whole stack ('' = none: /jlo/state ...)"/>
  <arg name="controller" default="pd_star" description="controller that drives first">
    <choice value="pd_star"/>
    <choice value="feedback_linearizing"/>
    <choice value="preview"/>
  </arg>
  <arg name="plant_params" default="$(find-pkg-share jlo_sim)/config/plant.yaml"
       description="plant params file (the shipped one is keyed /**/plant:, so it applies in any namespace)"/>
  <arg name="reference_shape" default="trapezoid_pulses"
       description="torque reference: constant, trapezoid_pulses, logistic_pulses, step, sine, chirp or csv"/>
  <arg name="publish_clock" default="true" description="the plant publishes /clock (only one plant of a graph may)"/>
  <arg name="use_sim_time" default="true"
       description="every node on the plant's /clock (simulated time), so /diagnostics shares the jlo/* stamps' time base"/>
  <arg name="horizon_cycles" default="250"
       description="with controller:=preview: cycles of jlo/reference/horizon the reference publishes"/>
  <arg name="foxglove" default="false"
       description="also start the Foxglove bridge (ws://127.0.0.1:foxglove_port, the stack's namespace; docs/foxglove.md)"/>
  <arg name="foxglove_port" default="8765" description="port of the Foxglove bridge"/>
  <arg name="foxglove_max_rate_hz" default="1000.0"
       description="at most this many messages a second of each topic to the live view's clients (0 = all; docs/foxglove.md)"/>
  <let name="preview" value="$(equals $(var controller) preview)"/>
  <let name="controllers" value="[pd_star, feedback_linearizing]"/>
  <let name="controllers" value="[pd_star, feedback_linearizing, preview]" if="$(var preview)"/>
  <let name="reference_horizon" value="0"/>
  <let name="reference_horizon" value="$(var horizon_cycles)" if="$(var preview)"/>

  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <node pkg="jlo_sim" exec="plant" name="plant" on_exit="shutdown">
      <!-- the file first: rclpy lets the node-name section that appeared first lose, so the
           values below override the file's /**/plant: section -->
      <param from="$(var plant_params)"/>
      <param name="use_sim_time" value="$(var use_sim_time)"/>
      <param name="node.publish_clock" value="$(var publish_clock)"/>
    </node>
    <node pkg="jlo_controller" exec="reference" name="reference" on_exit="shutdown">
      <param name="use_sim_time" value="$(var use_sim_time)"/>
      <param name="shape" value="$(var reference_shape)"/>
      <param name="node.horizon_cycles" value="$(var reference_horizon)"/>
    </node>
    <!-- both configured and inactive: the manager activates $(var controller) -->
    <node pkg="jlo_controller" exec="pd_star" name="pd_star" on_exit="shutdown">
      <param name="use_sim_time" value="$(var use_sim_time)"/>
      <param name="node.autostart" value="inactive"/>
    </node>
    <node pkg="jlo_controller" exec="feedback_linearizing" name="feedback_linearizing" on_exit="shutdown">
      <param name="use_sim_time" value="$(var use_sim_time)"/>
      <param name="node.autostart" value="inactive"/>
    </node>
    <node pkg="jlo_controller" exec="preview" name="preview" on_exit="shutdown" if="$(var preview)">
      <param name="use_sim_time" value="$(var use_sim_time)"/>
      <param name="node.autostart" value="inactive"/>
    </node>
    <node pkg="jlo_controller" exec="manager" name="jlo_manager" on_exit="shutdown">
      <param name="controllers" value="$(var controllers)"/>
      <param name="use_sim_time" value="$(var use_sim_time)"/>
      <param name="initial_controller" value="$(var controller)"/>
    </node>
    <node pkg="jlo_msgs_py" exec="foxglove_bridge" name="foxglove_bridge" if="$(var foxglove)">
      <param name="port" value="$(var foxglove_port)"/>
      <param name="max_rate_hz" value="$(var foxglove_max_rate_hz)"/>
      <param name="use_sim_time" value="$(var use_sim_time)"/>
    </node>
  </group>
</launch>
