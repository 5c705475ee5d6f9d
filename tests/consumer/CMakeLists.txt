# A host simulator's project as the README's "Embedding" section describes it: the embedding
# example built against Hemo either found as an installed package (find_package) or vendored as
# a source tree (HEMO_SOURCE_DIR: add_subdirectory). Configured and built by run.cmake.
cmake_minimum_required(VERSION 3.20)
project(hemo_consumer CXX)
if(HEMO_SOURCE_DIR)
  add_subdirectory(${HEMO_SOURCE_DIR} hemo)
  # Vendored, Hemo builds the library alone: none of its tests, benchmarks or CLI.
  foreach(t hemo_tests hemo_cli hemo_apps)
    if(TARGET ${t})
      message(FATAL_ERROR "add_subdirectory(hemo) built ${t}: only the library belongs to a host")
    endif()
  endforeach()
else()
  find_package(hemo REQUIRED)
  message(STATUS "hemo ${hemo_VERSION} found in ${hemo_DIR}")
endif()
add_executable(my_sim ${EMBED_SOURCE})
target_link_libraries(my_sim PRIVATE hemo::hemo)
