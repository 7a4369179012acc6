# run_checked(NAME <what> COMMAND <cmd...> [WORKING_DIRECTORY dir] [EXPECT_FAILURE]
#             [OUTPUT_MATCHES regex]): runs a command, fails the test naming <what> and showing the
# command's output if it exits otherwise than expected or its output does not match. The output
# (stdout and stderr) is left in RUN_OUTPUT.
function(run_checked)
  cmake_parse_arguments(arg "EXPECT_FAILURE" "NAME;WORKING_DIRECTORY;OUTPUT_MATCHES" "COMMAND"
                        ${ARGN})
  if(NOT arg_WORKING_DIRECTORY)
    set(arg_WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  endif()
  execute_process(COMMAND ${arg_COMMAND} WORKING_DIRECTORY ${arg_WORKING_DIRECTORY}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  string(REPLACE ";" " " shown "${arg_COMMAND}")
  if(arg_EXPECT_FAILURE AND rc EQUAL 0)
    message(FATAL_ERROR "${arg_NAME}: expected to fail, exited 0\n  ${shown}\n${out}")
  elseif(NOT arg_EXPECT_FAILURE AND NOT rc EQUAL 0)
    message(FATAL_ERROR "${arg_NAME}: exited ${rc}\n  ${shown}\n${out}")
  endif()
  if(arg_OUTPUT_MATCHES AND NOT out MATCHES "${arg_OUTPUT_MATCHES}")
    message(FATAL_ERROR "${arg_NAME}: output does not match '${arg_OUTPUT_MATCHES}'\n  ${shown}\n"
                        "${out}")
  endif()
  message(STATUS "${arg_NAME}: ok")
  set(RUN_OUTPUT "${out}" PARENT_SCOPE)
endfunction()
