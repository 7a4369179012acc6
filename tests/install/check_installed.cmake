# Runs the epc tool, the plotting script (with PYTHON) and the Python module (with PYTHON_DIR, the
# package's folder below the prefix) installed in PREFIX, from an empty folder and without
# $EPC_SCENARIO_DIR, and checks that they read what was installed with them, not the source
# clone's files.
include(${CMAKE_CURRENT_LIST_DIR}/run_checked.cmake)
file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})
unset(ENV{EPC_SCENARIO_DIR})
unset(ENV{PYTHONPATH})
set(epc ${PREFIX}/bin/epc)
set(installed_scenarios ${PREFIX}/share/epc/scenarios)

run_checked(NAME "epc list" COMMAND ${epc} list WORKING_DIRECTORY ${WORK_DIR}
            OUTPUT_MATCHES "(^|\n)pendulum_swing ")
# The folder a name is looked up in, as the tool reports it.
run_checked(NAME "epc run of an unknown name" EXPECT_FAILURE
            COMMAND ${epc} run no_such_scenario WORKING_DIRECTORY ${WORK_DIR}
            OUTPUT_MATCHES "not in ${installed_scenarios};")
run_checked(NAME "epc run pendulum_swing"
            COMMAND ${epc} run pendulum_swing --set duration_s=1 --out run
            WORKING_DIRECTORY ${WORK_DIR})
foreach(f summary.json log.csv)
  if(NOT EXISTS ${WORK_DIR}/run/${f})
    message(FATAL_ERROR "epc run wrote no ${f}")
  endif()
endforeach()
# The plotting script, as installed, on that run (with the interpreter that has matplotlib).
if(PYTHON)
  set(ENV{MPLBACKEND} Agg)
  run_checked(NAME "the installed plot_run.py"
              COMMAND ${PYTHON} ${PREFIX}/share/epc/scripts/plot_run.py run
              WORKING_DIRECTORY ${WORK_DIR})
  file(GLOB plots ${WORK_DIR}/run/*.png)
  if(NOT plots)
    message(FATAL_ERROR "the installed plot_run.py drew no plot into ${WORK_DIR}/run")
  endif()
endif()

if(PYTHON_DIR)
  set(ENV{PYTHONPATH} ${PREFIX}/${PYTHON_DIR})
  set(ENV{PYTHONDONTWRITEBYTECODE} 1)
  run_checked(NAME "import epc (installed)"
              COMMAND ${PYTHON} ${CMAKE_CURRENT_LIST_DIR}/check_module.py ${PREFIX}
              WORKING_DIRECTORY ${WORK_DIR})
  message("${RUN_OUTPUT}")
endif()
