# Configures, builds and runs the C++ example EXAMPLE_DIR against the epc installed in PREFIX,
# as a project of its own (find_package(epc)); the example checks its own claims and prints
# "example ok".
include(${CMAKE_CURRENT_LIST_DIR}/run_checked.cmake)
file(REMOVE_RECURSE ${WORK_DIR})
run_checked(NAME "configuring the example"
            COMMAND ${CMAKE_COMMAND} -S ${EXAMPLE_DIR} -B ${WORK_DIR} -DCMAKE_PREFIX_PATH=${PREFIX}
                    -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=${CXX_COMPILER})
run_checked(NAME "building the example" COMMAND ${CMAKE_COMMAND} --build ${WORK_DIR})
run_checked(NAME "running the example" COMMAND ${WORK_DIR}/linear_mpc_epc
            OUTPUT_MATCHES "\nexample ok\n")
message("${RUN_OUTPUT}")
