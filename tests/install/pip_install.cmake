# `pip install --no-build-isolation .` of SOURCE_DIR, offline, into a virtual environment of
# PYTHON with the system's site packages (numpy, setuptools, wheel and pybind11 from Debian), then
# the installed module's checks (check_module.py) from outside the source folder. Prints the
# time the install took.
include(${CMAKE_CURRENT_LIST_DIR}/run_checked.cmake)
file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})
unset(ENV{EPC_SCENARIO_DIR})
unset(ENV{PYTHONPATH})
set(ENV{PYTHONDONTWRITEBYTECODE} 1)
if(NOT DEFINED ENV{CMAKE_BUILD_PARALLEL_LEVEL})
  set(ENV{CMAKE_BUILD_PARALLEL_LEVEL} 2)
endif()
set(venv ${WORK_DIR}/venv)
run_checked(NAME "python -m venv --system-site-packages"
            COMMAND ${PYTHON} -m venv --system-site-packages ${venv})
string(TIMESTAMP start "%s")
run_checked(NAME "pip install ."
            COMMAND ${venv}/bin/python -m pip install --no-build-isolation --no-index
                    --no-cache-dir --disable-pip-version-check ${SOURCE_DIR}
            WORKING_DIRECTORY ${WORK_DIR})
string(TIMESTAMP end "%s")
math(EXPR seconds "${end} - ${start}")
message("pip install took ${seconds} s")
run_checked(NAME "import epc (pip)"
            COMMAND ${venv}/bin/python ${CMAKE_CURRENT_LIST_DIR}/check_module.py ${venv}
            WORKING_DIRECTORY ${WORK_DIR})
message("${RUN_OUTPUT}")
