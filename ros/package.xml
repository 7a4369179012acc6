<?xml version="1.0"?>
<!-- The epc ROS 1 package: roslaunch finds the nodes through this file in <build>/ros/epc_ros
     (ROS_PACKAGE_PATH=<build>/ros). Built by epc's own CMake (option EPC_BUILD_ROS). -->
<package format="2">
  <name>epc_ros</name>
  <version>0.1.0</version>
  <description>Experience-driven predictive control on ROS 1: simulator, trajectory and
    controller nodes configured from epc scenario files.</description>
  <maintainer email="epc@localhost">epc</maintainer>
  <license>BSD-3-Clause</license>
  <depend>roscpp</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>pluginlib</depend>
  <export>
    <!-- The controller plug-ins (plugins/controller_plugins.xml), for pluginlib's ClassLoader. -->
    <epc_ros plugin="${prefix}/controller_plugins.xml"/>
  </export>
</package>
