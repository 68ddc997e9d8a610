<?xml version="1.0"?>
<!--
  One complete JLO stack: the lock-step plant, the torque reference, both controllers (PD*, Eq. 5.12,
  and feedback linearization, Eqs. 5.3-5.11) and the manager that makes one of them drive jlo/command.

    ros2 launch jlo_controller stack.launch.xml
    ros2 launch jlo_controller stack.launch.xml namespace:=left controller:=feedback_linearizing

  Every topic and service is relative (jlo/state ...), so under namespace:=left the stack is
  /left/jlo/state, /left/pd_star, /left/jlo_manager ... ; switch with
  `ros2 run jlo_controller switch feedback_linearizing` with the option namespace /left.
-->
<launch>
  <arg name="namespace" default="" description="namespace of the whole stack ('' = none: /jlo/state ...)"/>
  <arg name="controller" default="pd_star" description="controller that drives first: pd_star or feedback_linearizing"/>
  <arg name="plant_params" default="$(find-pkg-share jlo_sim)/config/plant.yaml"
       description="plant params file; under a namespace its section must be keyed /**/plant: (or /NS/plant:)"/>
  <arg name="reference_shape" default="trapezoid_pulses"
       description="torque reference: constant, trapezoid_pulses, logistic_pulses, step, sine, chirp or csv"/>
  <arg name="publish_clock" default="true" description="the plant publishes /clock (only one plant of a graph may)"/>

  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <node pkg="jlo_sim" exec="plant" name="plant">
      <param from="$(var plant_params)"/>
      <param name="node.publish_clock" value="$(var publish_clock)"/>
    </node>
    <node pkg="jlo_controller" exec="reference" name="reference">
      <param name="shape" value="$(var reference_shape)"/>
    </node>
    <!-- both configured and inactive: the manager activates $(var controller) -->
    <node pkg="jlo_controller" exec="pd_star" name="pd_star">
      <param name="node.autostart" value="inactive"/>
    </node>
    <node pkg="jlo_controller" exec="feedback_linearizing" name="feedback_linearizing">
      <param name="node.autostart" value="inactive"/>
    </node>
    <node pkg="jlo_controller" exec="manager" name="jlo_manager">
      <param name="initial_controller" value="$(var controller)"/>
    </node>
  </group>
</launch>
