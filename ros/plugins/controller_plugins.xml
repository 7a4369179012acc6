<!-- epc's controllers as pluginlib plug-ins (registry_controller_plugins.cpp), loaded by
     epc_controller_node's ~controller (e.g. "epc_ros/epc"). Exported by package.xml's
     <export><epc_ros plugin="${prefix}/controller_plugins.xml"/></export>; the library path is
     relative to the package directory (<build>/ros/epc_ros). -->
<library path="lib/libepc_ros_controllers">
  <class name="epc_ros/pd" type="epc_ros::plugins::Pd" base_class_type="epc_ros::ControllerPlugin">
    <description>static gain (PD / LQR first-step gain), saturated</description>
  </class>
  <class name="epc_ros/lqr" type="epc_ros::plugins::Lqr" base_class_type="epc_ros::ControllerPlugin">
    <description>finite-horizon LQR about the nominal point</description>
  </class>
  <class name="epc_ros/linear_mpc" type="epc_ros::plugins::LinearMpc" base_class_type="epc_ros::ControllerPlugin">
    <description>linear MPC, soft state and hard input constraints (3.12)-(3.13)</description>
  </class>
  <class name="epc_ros/l1_adaptive" type="epc_ros::plugins::L1Adaptive" base_class_type="epc_ros::ControllerPlugin">
    <description>L1 adaptive augmentation of a nominal controller</description>
  </class>
  <class name="epc_ros/epc" type="epc_ros::plugins::Epc" base_class_type="epc_ros::ControllerPlugin">
    <description>experience-driven predictive control (Alg. 4.1), with model adaptation when the loop's settings have a learner</description>
  </class>
  <class name="epc_ros/robust_epc" type="epc_ros::plugins::RobustEpc" base_class_type="epc_ros::ControllerPlugin">
    <description>Robust EPC (Alg. 5.1): chance-constrained tube from the estimate's covariance</description>
  </class>
  <class name="epc_ros/robust_mpc" type="epc_ros::plugins::RobustMpc" base_class_type="epc_ros::ControllerPlugin">
    <description>R-MPC (Sect. 5.2.2): the robust QP on the same tube, solved online</description>
  </class>
  <class name="epc_ros/online_nmpc" type="epc_ros::plugins::OnlineNmpc" base_class_type="epc_ros::ControllerPlugin">
    <description>NMPC by SQP every step (12-state quadrotor)</description>
  </class>
  <class name="epc_ros/npe" type="epc_ros::plugins::Npe" base_class_type="epc_ros::ControllerPlugin">
    <description>nonlinear partial enumeration (Alg. 3.1/3.2)</description>
  </class>
  <class name="epc_ros/explicit_nmpc" type="epc_ros::plugins::ExplicitNmpc" base_class_type="epc_ros::ControllerPlugin">
    <description>explicit NMPC</description>
  </class>
</library>
