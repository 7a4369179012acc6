<!-- Ch. 5.2.1's ground robot (ch5_ground_robot: Robust EPC at 200 Hz on the skid-steer robot,
     from a UKF on laser localization) on the simulator:
       ROS_PACKAGE_PATH=<build>/ros roslaunch epc_ros ch5_ground_robot.launch
     For a real robot, leave out the sim node (sim:=false), remap `odometry` to its state
     estimate, `wheel_speeds` to its wheel speeds and `command` to its velocity input
     (geometry_msgs/Twist; README.md, "ROS"). -->
<launch>
  <arg name="scenario" default="@EPC_ROS_SCENARIO_DIR@/ch5_ground_robot.yaml"/>
  <arg name="variant" default="robust_epc"/>
  <!-- The loop's controller plug-in; the `epc` row needs controller:=epc_ros/epc. -->
  <arg name="controller" default="epc_ros/robust_epc"/>
  <arg name="seed" default="1"/>
  <arg name="extra_override" default="duration_s=90"/>
  <arg name="sim" default="true"/>
  <arg name="start_delay_s" default="1.0"/>
  <arg name="hold_for_s" default="1.0"/>

  <group ns="epc">
    <node pkg="epc_ros" type="epc_sim_node" name="sim" if="$(arg sim)" output="screen">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="variant" value="$(arg variant)"/>
      <param name="seed" value="$(arg seed)"/>
      <rosparam param="overrides" subst_value="true">[$(arg extra_override)]</rosparam>
    </node>
    <!-- The window covers the loop's ten 50 ms prediction steps (0.55 s) and the transport. -->
    <node pkg="epc_ros" type="epc_trajectory_node" name="trajectory" output="screen">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="variant" value="$(arg variant)"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="start_delay_s" value="$(arg start_delay_s)"/>
      <param name="window_s" value="0.7"/>
      <rosparam param="overrides" subst_value="true">[$(arg extra_override)]</rosparam>
    </node>
    <!-- The database updates run on their own thread (worker.mode=thread): the control tick
         never waits for them. -->
    <node pkg="epc_ros" type="epc_controller_node" name="controller" output="screen">
      <param name="controller" value="$(arg controller)"/>
      <param name="scenario" value="$(arg scenario)"/>
      <param name="variant" value="$(arg variant)"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="hold_for_s" value="$(arg hold_for_s)"/>
      <rosparam param="overrides" subst_value="true">
        [control.loop.settings.worker.mode=thread, $(arg extra_override)]
      </rosparam>
    </node>
  </group>
</launch>
