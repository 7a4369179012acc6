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
if(TARGET epc_ros_bridge_tests)
  target_link_libraries(epc_ros_bridge_tests PRIVATE epc_ros_bridge)
endif()

if(NOT EPC_BUILD_ROS)
  return()
endif()
