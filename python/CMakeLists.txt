# The Python module `epc` (pybind11): a package folder python/epc/ in the build tree holding the
# pure-Python layer (python/epc/*.py, the type stubs) beside the compiled extension `_epc`, so
# `PYTHONPATH=build/release/python python3 -c "import epc"` works without installing.

# Debian's interpreter, which has python3-numpy and python3-pytest (a pyenv shim on PATH may not).
set(EPC_PYTHON "/usr/bin/python3" CACHE FILEPATH "Python interpreter the module is built for")
if(NOT EXISTS ${EPC_PYTHON})
  message(FATAL_ERROR "EPC_PYTHON=${EPC_PYTHON} does not exist: install python3 (make deps), "
                      "pass -DEPC_PYTHON=/path/to/python3, or -DEPC_BUILD_PYTHON=OFF")
endif()
set(Python_EXECUTABLE ${EPC_PYTHON})
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT pybind11_FOUND)
  # The interpreter's own pybind11 (pip's, for a wheel built where pybind11-dev is absent).
  execute_process(COMMAND ${EPC_PYTHON} -c "import pybind11; print(pybind11.get_cmake_dir())"
                  OUTPUT_VARIABLE EPC_PYBIND11_DIR OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(EPC_PYBIND11_DIR)
    find_package(pybind11 2.6 CONFIG QUIET PATHS ${EPC_PYBIND11_DIR} NO_DEFAULT_PATH)
  endif()
endif()
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "pybind11 not found: install Debian's pybind11-dev python3-pybind11 "
                      "(make deps), or configure with -DEPC_BUILD_PYTHON=OFF")
endif()

set(EPC_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/epc)
file(GLOB EPC_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# NO_EXTRAS: no link-time optimization (a slow link for calls that are not the hot path).
pybind11_add_module(epc_python MODULE NO_EXTRAS ${EPC_PYTHON_SOURCES})
target_link_libraries(epc_python PRIVATE epc yaml-cpp)
target_compile_definitions(epc_python PRIVATE EPC_VERSION="${PROJECT_VERSION}")
set_target_properties(epc_python PROPERTIES OUTPUT_NAME _epc
                                            LIBRARY_OUTPUT_DIRECTORY ${EPC_PYTHON_PACKAGE_DIR})
epc_set_warnings(epc_python)

# The pure-Python files, copied next to the extension (re-copied when they change).
file(GLOB EPC_PYTHON_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/epc/*)
set(EPC_PYTHON_COPIES)
foreach(f ${EPC_PYTHON_FILES})
  get_filename_component(name ${f} NAME)
  add_custom_command(OUTPUT ${EPC_PYTHON_PACKAGE_DIR}/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${f} ${EPC_PYTHON_PACKAGE_DIR}/${name}
                     DEPENDS ${f} VERBATIM)
  list(APPEND EPC_PYTHON_COPIES ${EPC_PYTHON_PACKAGE_DIR}/${name})
endforeach()
add_custom_target(epc_python_files ALL DEPENDS ${EPC_PYTHON_COPIES})
add_dependencies(epc_python epc_python_files)
# `make python` builds this target.
add_custom_target(python DEPENDS epc_python epc_python_files)

# Installed into the interpreter's site directory (for the default prefix /usr/local on Debian:
# /usr/local/lib/python3.X/dist-packages), or the same path below another --prefix.
execute_process(COMMAND ${EPC_PYTHON} -c "import sysconfig; print(sysconfig.get_path('platlib'))"
                OUTPUT_VARIABLE EPC_PYTHON_SITE OUTPUT_STRIP_TRAILING_WHITESPACE)
string(REGEX REPLACE "^/usr/local/" "" EPC_PYTHON_SITE_DEFAULT "${EPC_PYTHON_SITE}")
set(EPC_PYTHON_INSTALL_DIR "${EPC_PYTHON_SITE_DEFAULT}" CACHE STRING
    "Where `make install` puts the Python package (relative: below the install prefix)")
install(TARGETS epc_python LIBRARY DESTINATION ${EPC_PYTHON_INSTALL_DIR}/epc)
install(FILES ${EPC_PYTHON_FILES} DESTINATION ${EPC_PYTHON_INSTALL_DIR}/epc)
# Where the module finds the scenarios (src/scenario_directory.cpp): in its wheel's data/, in
# share/epc relative to the installed package, or in the source tree (the build tree's module);
# on this one file, so the other objects do not depend on the checkout's path.
epc_relative_install_path(EPC_DATA_DIR_FROM_MODULE ${EPC_PYTHON_INSTALL_DIR}/epc
                          ${EPC_INSTALL_DATADIR})
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/scenario_directory.cpp
  PROPERTIES COMPILE_DEFINITIONS
  "EPC_DATA_DIR_FROM_MODULE=\"${EPC_DATA_DIR_FROM_MODULE}\";EPC_SOURCE_SCENARIO_DIR=\"${CMAKE_SOURCE_DIR}/scenarios\"")

# pytest, with Debian's interpreter; numpy or pytest missing is a failure, not a skip.
# (The tests compare with the epc tool's results, so they need it.)
if(EPC_BUILD_TESTS AND TARGET epc_cli)
  file(GLOB EPC_PYTHON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
  foreach(t ${EPC_PYTHON_TESTS})
    get_filename_component(stem ${t} NAME_WE)
    add_test(NAME python.${stem}
             COMMAND ${EPC_PYTHON} -m pytest -q -p no:cacheprovider ${t}
             WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    set_tests_properties(python.${stem} PROPERTIES
      TIMEOUT 600
      ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;EPC_CLI=$<TARGET_FILE:epc_cli>;EPC_SOURCE_DIR=${PROJECT_SOURCE_DIR};PYTHONDONTWRITEBYTECODE=1;MPLBACKEND=Agg")
  endforeach()
  # The stubs against the built module: a class, method or property added to the module without
  # its stub (or removed from it) fails here (mypy's stubtest; Debian's python3-mypy).
  add_test(NAME python.stubtest
           COMMAND ${EPC_PYTHON} -m mypy.stubtest epc
                   --allowlist ${CMAKE_CURRENT_SOURCE_DIR}/stubtest_allowlist.txt
           WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  set_tests_properties(python.stubtest PROPERTIES
    TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;MYPY_CACHE_DIR=${CMAKE_BINARY_DIR}/python/.mypy_cache")
endif()
