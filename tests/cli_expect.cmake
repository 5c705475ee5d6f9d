# Runs the hemo binary as a user would and checks its exit status and what it printed:
#   cmake -DHEMO=<binary> "-DARGS=<arguments;...>" -DRC=zero|nonzero "-DREGEX=<expected output>" -P cli_expect.cmake
# The output checked is stdout and stderr together.
execute_process(COMMAND ${HEMO} ${ARGS} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err TIMEOUT 60)
set(all "${out}${err}")
if(RC STREQUAL "zero" AND NOT rc EQUAL 0)
  message(FATAL_ERROR "hemo ${ARGS}: exit status ${rc}, expected 0\n${all}")
elseif(RC STREQUAL "nonzero" AND (rc EQUAL 0 OR NOT rc MATCHES "^[0-9]+$"))
  message(FATAL_ERROR "hemo ${ARGS}: exit status '${rc}', expected a non-zero status (and no crash)\n${all}")
endif()
if(NOT all MATCHES "${REGEX}")
  message(FATAL_ERROR "hemo ${ARGS}: output does not match '${REGEX}'\n${all}")
endif()
message(STATUS "hemo ${ARGS}: status ${rc}, output as expected")
