#pragma once
/// @file
/// The `main` of every epc node: init ROS under `name`, build the node from the public and the
/// private node handle, spin, and end with exit code 1 and a fatal log naming the node when its
/// construction (a bad parameter, an unknown controller) throws.

#include <ros/ros.h>

#include <exception>

namespace epc_ros {

template <class Node>
int RunNode(int argc, char** argv, const char* name) {
  ros::init(argc, argv, name);
  ros::NodeHandle nh, pnh("~");
  try {
    Node node(nh, pnh);
    ros::spin();
  } catch (const std::exception& e) {
    ROS_FATAL("%s: %s", name, e.what());
    return 1;
  }
  return 0;
}

}  // namespace epc_ros
