cmake_minimum_required(VERSION 3.22)
project(epc VERSION 0.1.0 LANGUAGES C CXX)

# Experience-driven predictive control: library, command-line tool, tests and benchmarks.
# Source files are collected per folder (one concept per folder), so adding a file needs no edit here.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(EPC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(EPC_BUILD_BENCH "Build the Google Benchmark binary" ON)
option(EPC_BUILD_APPS "Build the epc command-line tool" ON)
option(EPC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(EPC_TSAN "Build with ThreadSanitizer" OFF)
option(EPC_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (clang)" OFF)
option(EPC_BUILD_PYTHON "Build the Python module epc (python/, pybind11)" ON)
# The ROS 1 nodes (ros/): on when Debian's roscpp is installed; off in the sanitizer builds, whose
# instrumented nodes cannot hold the loop's real-time rate (the bridge and its tests stay in).
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(ROSCPP QUIET IMPORTED_TARGET roscpp)
endif()
if(ROSCPP_FOUND AND NOT EPC_SANITIZE AND NOT EPC_TSAN)
  option(EPC_BUILD_ROS "Build the ROS 1 nodes (ros/, Debian's roscpp)" ON)
else()
  option(EPC_BUILD_ROS "Build the ROS 1 nodes (ros/, Debian's roscpp)" OFF)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(EpcWarnings)
include(EpcSanitizers)
include(GNUInstallDirs)
include(EpcInstallLayout)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(NLopt REQUIRED)
# nanoflann (header-only, Debian libnanoflann-dev): the CL-RRT's nearest-node queries.
# MPI (Debian's OpenMPI, libopenmpi-dev): `epc reproduce` and `epc explicit-build` under mpirun
# (include/epc/distributed/). Off, or run without mpirun, both work in one process as before.
# The C API from C++ (MPI_CXX_SKIP_MPICXX: not OpenMPI's deprecated C++ bindings); the CXX
# component lets a consumer of the installed library find it with only C++ enabled.
set(MPI_CXX_SKIP_MPICXX ON CACHE BOOL "MPI's C API only")
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND)
  option(EPC_WITH_MPI "Run epc reproduce and explicit-build on MPI ranks (OpenMPI)" ON)
else()
  option(EPC_WITH_MPI "Run epc reproduce and explicit-build on MPI ranks (OpenMPI)" OFF)
endif()
if(EPC_WITH_MPI AND NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "EPC_WITH_MPI=ON but no MPI was found: install Debian's libopenmpi-dev "
                      "(scripts/install_deps.sh) or configure with -DEPC_WITH_MPI=OFF")
endif()
find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp)
if(NOT NANOFLANN_INCLUDE_DIR)
  message(FATAL_ERROR "nanoflann.hpp not found: install Debian's libnanoflann-dev (make deps)")
endif()

# ---- library ----
file(GLOB_RECURSE EPC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# A partial library for builds of a few test binaries (make test-tsan leaves out the runner).
set(EPC_LIBRARY_EXCLUDE "" CACHE STRING "src/ folders left out of the library (partial builds)")
foreach(folder ${EPC_LIBRARY_EXCLUDE})
  list(FILTER EPC_SOURCES EXCLUDE REGEX "/src/${folder}/")
endforeach()
# The microcontroller runtime (embedded/, C99) is part of the library: the C export
# (codegen/) checks what it writes with the runtime's own validation.
add_library(epc ${EPC_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/embedded/src/epc_query.c)
# The readers of untrusted files, whose checks of exact values the fuzzers should see.
epc_fuzz_trace_comparisons(${CMAKE_CURRENT_SOURCE_DIR}/src/io/bounded_json.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/src/io/config.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/src/io/qp_sequence_json.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/src/io/read_file.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/src/io/table_file.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/src/learning/serialization.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/src/controllers/epc/database_file.cpp)
add_library(epc::epc ALIAS epc)
target_include_directories(epc PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(epc PUBLIC Eigen3::Eigen Boost::boost Threads::Threads
                          PRIVATE yaml-cpp nlohmann_json::nlohmann_json NLopt::nlopt)
target_include_directories(epc SYSTEM PRIVATE ${NANOFLANN_INCLUDE_DIR})
target_include_directories(epc PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/embedded/include)
set_target_properties(epc PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Only src/distributed/mpi_*.cpp sees <mpi.h>; without MPI the single-process fallback is built.
if(EPC_WITH_MPI)
  target_link_libraries(epc PRIVATE MPI::MPI_CXX)
  target_compile_definitions(epc PRIVATE EPC_WITH_MPI=1)
endif()
# The commit a run came from, recorded in every summary.json.
execute_process(COMMAND git rev-parse --short HEAD WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
                OUTPUT_VARIABLE EPC_GIT_HASH OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT EPC_GIT_HASH)
  set(EPC_GIT_HASH "unknown")
endif()
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/runner/run_output.cpp
                            PROPERTIES COMPILE_DEFINITIONS EPC_GIT_HASH="${EPC_GIT_HASH}")
epc_set_warnings(epc)

# ---- command-line tool ----
if(EPC_BUILD_APPS)
  file(GLOB_RECURSE EPC_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/apps/epc/*.cpp)
  if(EPC_APP_SOURCES)
    add_executable(epc_cli ${EPC_APP_SOURCES})
    # `epc explicit-replay-check` reads the runtime's status names.
    target_include_directories(epc_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/embedded/include)
    set_target_properties(epc_cli PROPERTIES OUTPUT_NAME epc)
    target_link_libraries(epc_cli PRIVATE epc yaml-cpp nlohmann_json::nlohmann_json)
    # Where the tool finds the scenarios: beside itself when installed, else in the source tree
    # (on this one file, so the other objects do not depend on the checkout's path).
    epc_relative_install_path(EPC_DATA_DIR_FROM_BINDIR ${CMAKE_INSTALL_BINDIR}
                              ${EPC_INSTALL_DATADIR})
    set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/apps/epc/scenario_directory.cpp
      PROPERTIES COMPILE_DEFINITIONS
      "EPC_DATA_DIR_FROM_BINDIR=\"${EPC_DATA_DIR_FROM_BINDIR}\";EPC_SOURCE_SCENARIO_DIR=\"${CMAKE_CURRENT_SOURCE_DIR}/scenarios\"")
    epc_set_warnings(epc_cli)
  endif()
endif()

# ---- tests ----
if(EPC_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # One test binary per concept folder (tests/<folder>/ -> epc_<folder>_tests), so a folder's tests
  # build and run on their own; tests/testing/ holds helpers shared by all of them.
  file(GLOB EPC_TEST_HELPERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/testing/*.cpp)
  file(GLOB EPC_TEST_DIRS LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/tests/*)
  foreach(dir ${EPC_TEST_DIRS})
    get_filename_component(folder ${dir} NAME)
    if(NOT IS_DIRECTORY ${dir} OR folder STREQUAL "testing" OR folder STREQUAL "install")
      continue()
    endif()
    # tests/distributed/ launches `mpirun`: only with MPI, and only in the release build (under
    # ASan/TSan OpenMPI's own allocations and progress threads would be reported as ours).
    if(folder STREQUAL "distributed" AND (NOT EPC_WITH_MPI OR EPC_SANITIZE OR EPC_TSAN))
      continue()
    endif()
    file(GLOB_RECURSE folder_sources CONFIGURE_DEPENDS ${dir}/*_test.cpp)
    if(NOT folder_sources)
      continue()
    endif()
    set(test_target epc_${folder}_tests)
    add_executable(${test_target} ${folder_sources} ${EPC_TEST_HELPERS})
    target_include_directories(${test_target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    target_link_libraries(${test_target} PRIVATE epc GTest::gtest GTest::gtest_main yaml-cpp
                                                 nlohmann_json::nlohmann_json NLopt::nlopt)
    target_compile_definitions(${test_target} PRIVATE EPC_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                                                      EPC_BINARY_DIR="${CMAKE_BINARY_DIR}")
    epc_set_warnings(${test_target})
    gtest_discover_tests(${test_target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
    if(TARGET epc_cli)
      add_dependencies(${test_target} epc_cli)
    endif()
  endforeach()
  # tests/embedded/ checks the C99 runtime itself, compiled for the host.
  if(TARGET epc_embedded_tests)
    target_sources(epc_embedded_tests PRIVATE
                   ${CMAKE_CURRENT_SOURCE_DIR}/embedded/src/epc_query.c)
    target_include_directories(epc_embedded_tests PRIVATE
                               ${CMAKE_CURRENT_SOURCE_DIR}/embedded/include)
  endif()
  # The microcontroller runtime (embedded/, Sect. 6.3): a quick Crazyflie database, a recorded
  # host run replayed through the runtime built for the host and, in QEMU, through the STM32F405
  # firmware (embedded/scripts/replay.sh; the QEMU tests fail naming the cross tools if absent).
  if(TARGET epc_cli)
    set(EPC_REPLAY_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/embedded/scripts/replay.sh)
    set(EPC_REPLAY_WORK ${CMAKE_BINARY_DIR}/embedded_replay)
    add_test(NAME embedded.BuildDatabase
             COMMAND bash ${EPC_REPLAY_SCRIPT} build-db $<TARGET_FILE:epc_cli> ${EPC_REPLAY_WORK})
    set_tests_properties(embedded.BuildDatabase PROPERTIES FIXTURES_SETUP epc_embedded_db
                                                           TIMEOUT 600)
    foreach(mode host qemu)
      add_test(NAME embedded.Replay_${mode}
               COMMAND bash ${EPC_REPLAY_SCRIPT} ${mode} $<TARGET_FILE:epc_cli> ${EPC_REPLAY_WORK})
      add_test(NAME embedded.Replay_${mode}_cached
               COMMAND bash ${EPC_REPLAY_SCRIPT} ${mode} $<TARGET_FILE:epc_cli> ${EPC_REPLAY_WORK}
                       --cached)
      set_tests_properties(embedded.Replay_${mode} embedded.Replay_${mode}_cached
                           PROPERTIES FIXTURES_REQUIRED epc_embedded_db TIMEOUT 600)
    endforeach()
    # A user's own problem (an (A, B) with no scenario, examples/user_problem/) the same way.
    set(EPC_USER_PROBLEM ${CMAKE_CURRENT_SOURCE_DIR}/examples/user_problem/double_integrator.yaml)
    set(EPC_USER_REPLAY_WORK ${CMAKE_BINARY_DIR}/embedded_replay_user)
    add_test(NAME embedded.BuildUserDatabase
             COMMAND bash ${EPC_REPLAY_SCRIPT} build-db $<TARGET_FILE:epc_cli>
                     ${EPC_USER_REPLAY_WORK})
    set_tests_properties(embedded.BuildUserDatabase PROPERTIES
                         FIXTURES_SETUP epc_embedded_user_db TIMEOUT 600
                         ENVIRONMENT "EPC_REPLAY_PROBLEM=${EPC_USER_PROBLEM}")
    foreach(mode host qemu)
      add_test(NAME embedded.ReplayUser_${mode}
               COMMAND bash ${EPC_REPLAY_SCRIPT} ${mode} $<TARGET_FILE:epc_cli>
                       ${EPC_USER_REPLAY_WORK})
      set_tests_properties(embedded.ReplayUser_${mode} PROPERTIES
                           FIXTURES_REQUIRED epc_embedded_user_db TIMEOUT 600
                           ENVIRONMENT "EPC_REPLAY_PROBLEM=${EPC_USER_PROBLEM};REPLAY_S=20")
    endforeach()
  endif()
endif()

# ---- ROS 1 bridge and nodes (ros/) ----
add_subdirectory(ros)

# ---- Python module (python/) ----
if(EPC_BUILD_PYTHON)
  add_subdirectory(python)
endif()

# ---- install tests (tests/install/: the install, the C++ example, pip) ----
if(EPC_BUILD_TESTS)
  add_subdirectory(tests/install)
endif()

# ---- benchmarks ----
if(EPC_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB_RECURSE EPC_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
  if(EPC_BENCH_SOURCES)
    add_executable(epc_bench ${EPC_BENCH_SOURCES})
    target_include_directories(epc_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/bench)
    target_link_libraries(epc_bench PRIVATE epc benchmark::benchmark nlohmann_json::nlohmann_json)
    target_compile_definitions(epc_bench PRIVATE EPC_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
    epc_set_warnings(epc_bench)
  endif()
endif()

# ---- fuzz targets ----
if(EPC_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

# ---- install (find_package(epc) -> epc::epc; the tool, the module and share/epc) ----
# `make install` builds this target only: what the install rules below (and python/'s) install.
add_custom_target(epc_installed)
add_dependencies(epc_installed epc)
include(CMakePackageConfigHelpers)
install(TARGETS epc EXPORT epcTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/epc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT epcTargets NAMESPACE epc:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
configure_package_config_file(cmake/epcConfig.cmake.in ${CMAKE_BINARY_DIR}/epcConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/epcConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/epcConfig.cmake ${CMAKE_BINARY_DIR}/epcConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/epc)
if(TARGET epc_cli)
  install(TARGETS epc_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  add_dependencies(epc_installed epc_cli)
endif()
if(TARGET epc_python)
  add_dependencies(epc_installed python)
endif()
# What the installed tool and module read at run time (cmake/EpcInstallLayout.cmake): the
# scenarios, the plotting scripts `epc reproduce` calls, and the microcontroller runtime with its
# replay script (`epc explicit-export` writes databases for it).
install(DIRECTORY scenarios DESTINATION ${EPC_INSTALL_DATADIR} FILES_MATCHING PATTERN "*.yaml")
install(PROGRAMS scripts/plot_run.py scripts/plot_overlay.py scripts/plot_calibration.py
        DESTINATION ${EPC_INSTALL_DATADIR}/scripts)
install(DIRECTORY embedded DESTINATION ${EPC_INSTALL_DATADIR} USE_SOURCE_PERMISSIONS)
install(FILES LICENSE CITATION.cff DESTINATION ${CMAKE_INSTALL_DOCDIR})
