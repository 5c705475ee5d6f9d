# Builds and runs tests/consumer (the README's embedding example in a host's own project).
#   cmake -DMODE=install|subdir -DHEMO_SOURCE=... -DHEMO_BUILD=... -DWORK=... -DGENERATOR=...
#         -DCXX=... "-DCXX_FLAGS=..." "-DLINK_FLAGS=..." -DMESH=... -P run.cmake
# install: `cmake --install` of the build under test into WORK/prefix, whose tree must hold the
# headers, the library, the CMake package and the CLI; the consumer finds it with find_package.
# subdir: the consumer vendors the source tree with add_subdirectory (a build of its own).
# WORK is the test's scratch folder under the build tree, made anew each run.
foreach(v MODE HEMO_SOURCE HEMO_BUILD WORK GENERATOR CXX MESH)
  if(NOT DEFINED ${v} OR "${${v}}" STREQUAL "")
    message(FATAL_ERROR "run.cmake: -D${v}=... is missing")
  endif()
endforeach()

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}")
set(cfg "")
if(MODE STREQUAL "install")
  set(prefix "${WORK}/prefix")
  run("cmake --install" ${CMAKE_COMMAND} --install "${HEMO_BUILD}" --prefix "${prefix}")
  file(GLOB_RECURSE config "${prefix}/*/hemoConfig.cmake")
  foreach(f "${prefix}/include/hemo/hemo.hpp" "${config}")
    if(NOT EXISTS "${f}")
      message(FATAL_ERROR "the install lacks ${f} (hemoConfig.cmake: '${config}')")
    endif()
  endforeach()
  if(EXISTS "${HEMO_BUILD}/hemo")  # the CLI, where the build made it
    run("the installed CLI" "${prefix}/bin/hemo" --version)
    if(NOT last_output MATCHES "^hemo [0-9]")
      message(FATAL_ERROR "the installed CLI printed '${last_output}' for --version")
    endif()
  endif()
  set(cfg "-DCMAKE_PREFIX_PATH=${prefix}")
elseif(MODE STREQUAL "subdir")
  set(cfg "-DHEMO_SOURCE_DIR=${HEMO_SOURCE}")
else()
  message(FATAL_ERROR "run.cmake: MODE must be install or subdir, not '${MODE}'")
endif()

run("configuring the consumer" ${CMAKE_COMMAND} -S "${HEMO_SOURCE}/tests/consumer" -B "${WORK}/build"
    -G "${GENERATOR}" "-DCMAKE_CXX_COMPILER=${CXX}" -DCMAKE_BUILD_TYPE=Release "-DCMAKE_CXX_FLAGS=${CXX_FLAGS}"
    "-DCMAKE_EXE_LINKER_FLAGS=${LINK_FLAGS}" "-DEMBED_SOURCE=${HEMO_SOURCE}/examples/embed.cpp" ${cfg})
run("building the consumer" ${CMAKE_COMMAND} --build "${WORK}/build")
run("the consumer's program" "${WORK}/build/my_sim" "${MESH}")
if(NOT last_output MATCHES "[1-9][0-9]* blood particles after 0\\.10 s in [1-9][0-9]* steps")
  message(FATAL_ERROR "the consumer's program printed '${last_output}'")
endif()
message(STATUS "consumer (${MODE}): ${last_output}")
