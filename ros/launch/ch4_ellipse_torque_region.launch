<!-- Ch. 4.2.1's flight (ch4_ellipse_torque_region: cascade of an outer EPC at 100 Hz and an
     attitude EPC-LWPR at 200 Hz, through a torque region) on the simulator, as App. A.1 runs it:
       ROS_PACKAGE_PATH=<build>/ros roslaunch epc_ros ch4_ellipse_torque_region.launch
     For a real vehicle, leave out the sim node (sim:=false) and remap `odometry` to its state
     estimate and `command` to its wrench input (README.md, "ROS"). -->
<launch>
  <arg name="scenario" default="@EPC_ROS_SCENARIO_DIR@/ch4_ellipse_torque_region.yaml"/>
  <arg name="variant" default="epc_lwpr"/>
  <!-- The controller plug-in of the attitude loop (plugins/controller_plugins.xml). -->
  <arg name="controller" default="epc_ros/epc"/>
  <arg name="seed" default="1"/>
  <!-- e.g. "duration_s=5" -->
  <arg name="extra_override" default="duration_s=60"/>
  <arg name="sim" default="true"/>
  <arg name="start_delay_s" default="1.0"/>
  <arg name="hold_for_s" default="1.0"/>

  <group ns="epc">
    <!-- The controller's database updates run on their own threads (worker.mode=thread): the
         control tick never waits for them. -->
    <node pkg="epc_ros" type="epc_sim_node" name="sim" if="$(arg sim)" output="screen">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="variant" value="$(arg variant)"/>
      <param name="seed" value="$(arg seed)"/>
      <rosparam param="overrides" subst_value="true">[$(arg extra_override)]</rosparam>
    </node>
    <node pkg="epc_ros" type="epc_trajectory_node" name="trajectory" output="screen">
      <param name="scenario" value="$(arg scenario)"/>
      <param name="variant" value="$(arg variant)"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="start_delay_s" value="$(arg start_delay_s)"/>
      <rosparam param="overrides" subst_value="true">[$(arg extra_override)]</rosparam>
    </node>
    <node pkg="epc_ros" type="epc_controller_node" name="controller" output="screen">
      <param name="controller" value="$(arg controller)"/>
      <param name="scenario" value="$(arg scenario)"/>
      <param name="variant" value="$(arg variant)"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="hold_for_s" value="$(arg hold_for_s)"/>
      <rosparam param="overrides" subst_value="true">
        [control.outer.settings.worker.mode=thread, control.inner.settings.worker.mode=thread,
         $(arg extra_override)]
      </rosparam>
    </node>
  </group>
</launch>
