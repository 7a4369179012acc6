# What a user gets from an install (CTest install.*; `make test-sanitize` leaves them out): the
# build tree installed into a scratch prefix that is then moved, so the install can depend neither
# on its path nor on the source clone; the C++ example built against it with find_package(epc);
# the installed tool and module run from it; and `pip install .` into a virtual environment.
set(EPC_INSTALL_TEST_DIR ${CMAKE_BINARY_DIR}/install_test)
set(EPC_INSTALLED_PREFIX ${EPC_INSTALL_TEST_DIR}/prefix)

add_test(NAME install.Prefix
         COMMAND ${CMAKE_COMMAND} -DBINARY_DIR=${CMAKE_BINARY_DIR}
                 -DWORK_DIR=${EPC_INSTALL_TEST_DIR} -DPREFIX=${EPC_INSTALLED_PREFIX}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install_prefix.cmake)
set_tests_properties(install.Prefix PROPERTIES FIXTURES_SETUP epc_installed_prefix TIMEOUT 300)

# The consumer test: examples/linear_mpc_epc, configured and built as a separate project.
add_test(NAME install.CppExample
         COMMAND ${CMAKE_COMMAND} -DPREFIX=${EPC_INSTALLED_PREFIX}
                 -DEXAMPLE_DIR=${PROJECT_SOURCE_DIR}/examples/linear_mpc_epc
                 -DWORK_DIR=${EPC_INSTALL_TEST_DIR}/example
                 -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/build_example.cmake)
set_tests_properties(install.CppExample PROPERTIES FIXTURES_REQUIRED epc_installed_prefix
                                                   TIMEOUT 600)

if(TARGET epc_cli)
  # The Python package, when the module is built and installed below the prefix.
  set(installed_python_dir "")
  if(TARGET epc_python AND NOT IS_ABSOLUTE "${EPC_PYTHON_INSTALL_DIR}")
    set(installed_python_dir ${EPC_PYTHON_INSTALL_DIR})
  endif()
  add_test(NAME install.SelfContained
           COMMAND ${CMAKE_COMMAND} -DPREFIX=${EPC_INSTALLED_PREFIX}
                   -DWORK_DIR=${EPC_INSTALL_TEST_DIR}/self_contained -DPYTHON=${EPC_PYTHON}
                   -DPYTHON_DIR=${installed_python_dir}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/check_installed.cmake)
  set_tests_properties(install.SelfContained PROPERTIES FIXTURES_REQUIRED epc_installed_prefix
                                                        TIMEOUT 300)
endif()

if(TARGET epc_python)
  # Builds the module again through setup.py (CMake below the source folder's build/), reusing
  # the objects of this build through ccache when it is the compiler launcher.
  add_test(NAME install.PipInstall
           COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DPYTHON=${EPC_PYTHON}
                   -DWORK_DIR=${CMAKE_BINARY_DIR}/pip_test
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/pip_install.cmake)
  set_tests_properties(install.PipInstall PROPERTIES TIMEOUT 1800)
endif()
