# The ROS 1 side of epc (thesis App. A.1): the bridge, a C++20 library with a C++17-clean header
# (bridge/), and the roscpp nodes built as C++17 (nodes/, vehicle/, state_machine/), because
# Debian's ROS message headers do not compile as C++20. The bridge is built in every
# configuration (its tests run without ROS); the nodes only with EPC_BUILD_ROS.

# ---- bridge ----
# The interface (bridge/include, C++17, no library code but the status names) and the bridge
# proper (C++20, the library). The controller node links the interface only: it reaches the
# library through a plug-in, and linking the bridge's archive would let it resolve C++17
# references to the standard library's inline functions into the archive's C++20 objects.
add_library(epc_ros_interface STATIC ${CMAKE_CURRENT_SOURCE_DIR}/bridge/interface/command_status.cpp)
target_include_directories(epc_ros_interface PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bridge/include)
set_target_properties(epc_ros_interface PROPERTIES CXX_STANDARD 17 POSITION_INDEPENDENT_CODE ON)
epc_set_warnings(epc_ros_interface)
file(GLOB EPC_ROS_BRIDGE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bridge/src/*.cpp)
add_library(epc_ros_bridge STATIC ${EPC_ROS_BRIDGE_SOURCES})
target_link_libraries(epc_ros_bridge PUBLIC epc_ros_interface PRIVATE epc yaml-cpp)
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

# ---- pluginlib (Debian's pluginlib-dev: ROS 1's rospack lookup next to ament's) ----
find_path(EPC_PLUGINLIB_INCLUDE pluginlib/class_loader.hpp PATH_SUFFIXES pluginlib)
find_path(EPC_CLASS_LOADER_INCLUDE class_loader/class_loader.hpp PATH_SUFFIXES class_loader)
set(EPC_PLUGINLIB_LIBS class_loader roslib ament_index_cpp rcpputils rcutils tinyxml2
    console_bridge)
foreach(lib ${EPC_PLUGINLIB_LIBS})
  find_library(EPC_LIB_${lib} ${lib})
  if(NOT EPC_LIB_${lib})
    message(FATAL_ERROR "EPC_BUILD_ROS: lib${lib} not found (scripts/install_deps.sh installs "
                        "pluginlib-dev and its dependencies), or configure with -DEPC_BUILD_ROS=OFF")
  endif()
  list(APPEND EPC_PLUGINLIB_LINK ${EPC_LIB_${lib}})
endforeach()
if(NOT EPC_PLUGINLIB_INCLUDE OR NOT EPC_CLASS_LOADER_INCLUDE)
  message(FATAL_ERROR "EPC_BUILD_ROS: pluginlib/class_loader headers not found "
                      "(pluginlib-dev, libclass-loader-dev)")
endif()
add_library(epc_ros_pluginlib INTERFACE)
target_include_directories(epc_ros_pluginlib SYSTEM INTERFACE ${EPC_PLUGINLIB_INCLUDE}
  ${EPC_CLASS_LOADER_INCLUDE} /usr/include/rcpputils /usr/include/rcutils
  /usr/include/ament_index_cpp)
target_link_libraries(epc_ros_pluginlib INTERFACE ${EPC_PLUGINLIB_LINK})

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
                                    ${CMAKE_CURRENT_SOURCE_DIR}/vehicle/skid_steer_messages.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/vehicle/vehicle_links.cpp
                                    ${CMAKE_CURRENT_SOURCE_DIR}/nodes/node_parameters.cpp)
target_link_libraries(epc_ros_messages PUBLIC PkgConfig::ROSCPP epc_ros_interface)
set_target_properties(epc_ros_messages PROPERTIES CXX_STANDARD 17)
epc_set_warnings(epc_ros_messages)

configure_file(plugins/controller_plugins.xml ${EPC_ROS_PACKAGE_DIR}/controller_plugins.xml
               COPYONLY)

# The controller plug-ins: the library and its registries, reached through ControllerPlugin.
add_library(epc_ros_controllers MODULE
            ${CMAKE_CURRENT_SOURCE_DIR}/plugins/registry_controller_plugins.cpp)
target_link_libraries(epc_ros_controllers PRIVATE epc_ros_bridge epc_ros_pluginlib)
set_target_properties(epc_ros_controllers PROPERTIES CXX_STANDARD 17
                      LIBRARY_OUTPUT_DIRECTORY ${EPC_ROS_PACKAGE_DIR}/lib)
epc_set_warnings(epc_ros_controllers)

foreach(node sim trajectory controller)
  add_executable(epc_${node}_node ${CMAKE_CURRENT_SOURCE_DIR}/nodes/${node}_node.cpp)
  target_link_libraries(epc_${node}_node PRIVATE epc_ros_messages epc_ros_supervisor)
  set_target_properties(epc_${node}_node PROPERTIES CXX_STANDARD 17
                        RUNTIME_OUTPUT_DIRECTORY ${EPC_ROS_PACKAGE_DIR}/bin)
  epc_set_warnings(epc_${node}_node)
endforeach()
# The simulator and trajectory nodes run the library through the bridge; the controller node
# knows it only through the plug-in interface.
target_link_libraries(epc_sim_node PRIVATE epc_ros_bridge)
target_link_libraries(epc_trajectory_node PRIVATE epc_ros_bridge)
target_link_libraries(epc_controller_node PRIVATE epc_ros_pluginlib)
add_dependencies(epc_controller_node epc_ros_controllers)
add_custom_target(epc_ros_nodes DEPENDS epc_sim_node epc_trajectory_node epc_controller_node
                                        epc_ros_controllers)

# ---- the plug-ins through pluginlib's ClassLoader, the vehicle messages (test/*_test.cpp) ----
if(EPC_BUILD_TESTS)
  add_executable(epc_ros_plugin_tests ${CMAKE_CURRENT_SOURCE_DIR}/test/controller_plugin_test.cpp
                                      ${CMAKE_CURRENT_SOURCE_DIR}/test/skid_steer_messages_test.cpp)
  target_link_libraries(epc_ros_plugin_tests PRIVATE epc_ros_bridge epc_ros_messages
                                                     epc_ros_pluginlib GTest::gtest GTest::gtest_main)
  set_target_properties(epc_ros_plugin_tests PROPERTIES CXX_STANDARD 17)
  target_compile_definitions(epc_ros_plugin_tests PRIVATE
    EPC_SOURCE_DIR="${CMAKE_SOURCE_DIR}" EPC_ROS_PACKAGE_PATH="${CMAKE_BINARY_DIR}/ros"
    EPC_ROS_TEST_HOME="${CMAKE_BINARY_DIR}/ros_test")
  file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/ros_test)
  add_dependencies(epc_ros_plugin_tests epc_ros_controllers)
  epc_set_warnings(epc_ros_plugin_tests)
  gtest_discover_tests(epc_ros_plugin_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endif()

# ---- closed-loop test on a real roscore (test/closed_loop_test.py) ----
# /usr/bin/python3: Debian installs rospy and rosbag for the system interpreter only.
if(EPC_BUILD_TESTS AND TARGET epc_cli)
  add_test(NAME ros.ClosedLoopAgainstEpcRun
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test/closed_loop_test.py
                   --package-path ${CMAKE_BINARY_DIR}/ros --epc $<TARGET_FILE:epc_cli>
                   --scenario ${EPC_ROS_SCENARIO_DIR}/ch4_ellipse_torque_region.yaml
                   --work ${CMAKE_BINARY_DIR}/ros_test)
  set_tests_properties(ros.ClosedLoopAgainstEpcRun PROPERTIES TIMEOUT 300)
  # The ground robot, its worker as epc run runs it (test/closed_loop_test.py says why).
  add_test(NAME ros.GroundRobotClosedLoopAgainstEpcRun
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test/closed_loop_test.py
                   --package-path ${CMAKE_BINARY_DIR}/ros --epc $<TARGET_FILE:epc_cli>
                   --scenario ${EPC_ROS_SCENARIO_DIR}/ch5_ground_robot.yaml
                   --work ${CMAKE_BINARY_DIR}/ros_test/ground_robot --vehicle ground_robot
                   --set control.loop.settings.worker.mode=deterministic)
  set_tests_properties(ros.GroundRobotClosedLoopAgainstEpcRun PROPERTIES TIMEOUT 300)
  add_test(NAME ros.NodeFaults
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test/node_faults_test.py
                   --package-path ${CMAKE_BINARY_DIR}/ros
                   --scenario ${EPC_ROS_SCENARIO_DIR}/ch4_ellipse_torque_region.yaml
                   --work ${CMAKE_BINARY_DIR}/ros_test/faults)
  set_tests_properties(ros.NodeFaults PROPERTIES TIMEOUT 180)
endif()
