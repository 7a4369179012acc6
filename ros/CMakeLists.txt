# The ROS 1 side of epc (thesis App. A.1): the bridge, a C++20 library with a C++17-clean header
# (bridge/), and the roscpp nodes built as C++17 (nodes/, vehicle/, state_machine/), because
# Debian's ROS message headers do not compile as C++20. The bridge is built in every
# configuration (its tests run without ROS); the nodes only with EPC_BUILD_ROS.

# ---- bridge ----
file(GLOB EPC_ROS_BRIDGE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bridge/src/*.cpp)
add_library(epc_ros_bridge STATIC ${EPC_ROS_BRIDGE_SOURCES})
target_include_directories(epc_ros_bridge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bridge/include)
target_link_libraries(epc_ros_bridge PRIVATE epc yaml-cpp)
set_target_properties(epc_ros_bridge PROPERTIES POSITION_INDEPENDENT_CODE ON)
epc_set_warnings(epc_ros_bridge)
# The flight-mode supervisor: plain C++17, no ROS type (tested with the bridge).
add_library(epc_ros_supervisor STATIC ${CMAKE_CURRENT_SOURCE_DIR}/state_machine/flight_mode.cpp)
target_include_directories(epc_ros_supervisor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/state_machine)
set_target_properties(epc_ros_supervisor PROPERTIES CXX_STANDARD 17)
epc_set_warnings(epc_ros_supervisor)
if(TARGET epc_ros_bridge_tests)
  target_link_libraries(epc_ros_bridge_tests PRIVATE epc_ros_bridge epc_ros_supervisor)
endif()

if(NOT EPC_BUILD_ROS)
  return()
endif()

# ---- nodes (C++17, roscpp) ----
# A package tree in the build directory (package.xml, bin/, launch/), so roslaunch finds the
# nodes with ROS_PACKAGE_PATH=<build>/ros.
set(EPC_ROS_PACKAGE_DIR ${CMAKE_BINARY_DIR}/ros/epc_ros)
set(EPC_ROS_SCENARIO_DIR ${CMAKE_SOURCE_DIR}/scenarios)
configure_file(package.xml ${EPC_ROS_PACKAGE_DIR}/package.xml COPYONLY)
file(GLOB EPC_ROS_LAUNCH_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/launch/*.launch)
foreach(launch ${EPC_ROS_LAUNCH_FILES})
  get_filename_component(launch_name ${launch} NAME)
  configure_file(${launch} ${EPC_ROS_PACKAGE_DIR}/launch/${launch_name} @ONLY)
endforeach()

add_library(epc_ros_messages STATIC ${CMAKE_CURRENT_SOURCE_DIR}/messages/reference_window.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/vehicle/quadrotor_messages.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/nodes/node_parameters.cpp)
target_link_libraries(epc_ros_messages PUBLIC PkgConfig::ROSCPP epc_ros_bridge)
set_target_properties(epc_ros_messages PROPERTIES CXX_STANDARD 17)
epc_set_warnings(epc_ros_messages)

foreach(node sim trajectory controller)
  add_executable(epc_${node}_node ${CMAKE_CURRENT_SOURCE_DIR}/nodes/${node}_node.cpp)
  target_link_libraries(epc_${node}_node PRIVATE epc_ros_messages epc_ros_supervisor)
  set_target_properties(epc_${node}_node PROPERTIES CXX_STANDARD 17
                        RUNTIME_OUTPUT_DIRECTORY ${EPC_ROS_PACKAGE_DIR}/bin)
  epc_set_warnings(epc_${node}_node)
endforeach()
add_custom_target(epc_ros_nodes DEPENDS epc_sim_node epc_trajectory_node epc_controller_node)

# ---- closed-loop test on a real roscore (test/closed_loop_test.py) ----
# /usr/bin/python3: Debian installs rospy and rosbag for the system interpreter only.
if(EPC_BUILD_TESTS AND TARGET epc_cli)
  add_test(NAME ros.ClosedLoopAgainstEpcRun
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test/closed_loop_test.py
                   --package-path ${CMAKE_BINARY_DIR}/ros --epc $<TARGET_FILE:epc_cli>
                   --scenario ${EPC_ROS_SCENARIO_DIR}/ch4_ellipse_torque_region.yaml
                   --work ${CMAKE_BINARY_DIR}/ros_test)
  set_tests_properties(ros.ClosedLoopAgainstEpcRun PROPERTIES TIMEOUT 300)
endif()
