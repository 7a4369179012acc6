# Installs the build tree BINARY_DIR into WORK_DIR/staging, then moves the installed tree to
# PREFIX: what the tests run afterwards must find everything relative to itself.
include(${CMAKE_CURRENT_LIST_DIR}/run_checked.cmake)
file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})
run_checked(NAME "cmake --install"
            COMMAND ${CMAKE_COMMAND} --install ${BINARY_DIR} --prefix ${WORK_DIR}/staging)
file(RENAME ${WORK_DIR}/staging ${PREFIX})
foreach(f lib/cmake/epc/epcConfig.cmake include/epc/controllers/epc/epc.hpp
          share/epc/scenarios/pendulum_swing.yaml share/epc/scripts/plot_run.py
          share/epc/embedded/include/epc_embedded/epc_query.h share/epc/embedded/src/epc_query.c
          share/epc/embedded/scripts/replay.sh share/doc/epc/LICENSE)
  if(NOT EXISTS ${PREFIX}/${f})
    message(FATAL_ERROR "the install has no ${f}")
  endif()
endforeach()
