# A program of your own against the installed epc: configure with
#   cmake -S examples/linear_mpc_epc -B build/example -DCMAKE_PREFIX_PATH=<epc's install prefix>
cmake_minimum_required(VERSION 3.22)
project(epc_linear_mpc_epc_example LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(epc 0.1 REQUIRED)  # epc::epc, with Eigen 3.4 and Boost as its public dependencies

add_executable(linear_mpc_epc main.cpp)
target_link_libraries(linear_mpc_epc PRIVATE epc::epc)
