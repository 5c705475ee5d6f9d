cmake_minimum_required(VERSION 3.20)
project(hemo VERSION 0.1.0 LANGUAGES CXX)

# Tests, benchmarks and the CLI are built only when Hemo is the top-level project,
# so that a host simulator's add_subdirectory(hemo) gets the library alone.
set(HEMO_TOP_LEVEL OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(HEMO_TOP_LEVEL ON)
endif()

option(HEMO_BUILD_TESTS "Build Hemo's unit tests" ${HEMO_TOP_LEVEL})
option(HEMO_BUILD_BENCHMARKS "Build Hemo's Google Benchmark programs" ${HEMO_TOP_LEVEL})
option(HEMO_BUILD_CLI "Build the hemo command-line tool" ${HEMO_TOP_LEVEL})
# Instruction set baseline. "auto" picks x86-64-v3 (AVX2+FMA) when the build machine has it,
# else x86-64-v2; "native" and any -march value are passed through; "none" adds no flag.
set(HEMO_ARCH "auto" CACHE STRING "Instruction-set baseline (auto, none, native, x86-64-v2, x86-64-v3, ...)")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(tinyobjloader REQUIRED)

set(HEMO_ARCH_FLAG "")
if(HEMO_ARCH STREQUAL "auto")
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
    set(HEMO_ARCH_FLAG "-march=x86-64-v2")
    if(EXISTS /proc/cpuinfo)
      file(READ /proc/cpuinfo _cpuinfo LIMIT 8192)
      if(_cpuinfo MATCHES " avx2" AND _cpuinfo MATCHES " fma" AND _cpuinfo MATCHES " bmi2")
        set(HEMO_ARCH_FLAG "-march=x86-64-v3")
      endif()
    endif()
  endif()
elseif(NOT HEMO_ARCH STREQUAL "none")
  set(HEMO_ARCH_FLAG "-march=${HEMO_ARCH}")
endif()
message(STATUS "Hemo instruction-set flag: '${HEMO_ARCH_FLAG}'")

add_library(hemo
  src/core/particles.cpp
  src/core/parallel.cpp
  src/grid/uniform_grid.cpp
  src/grid/neighbor_list.cpp
  src/sph/fluid_solver.cpp
  src/sph/wcsph.cpp
  src/sph/dfsph.cpp
  src/sph/pbf.cpp
  src/sph/boundary.cpp
  src/geometry/closest_point.cpp
  src/geometry/ccd.cpp
  src/tissue/surface.cpp
  src/tissue/mesh_io.cpp
  src/collision/narrow_phase.cpp
  src/collision/detectors.cpp
  src/collision/response.cpp
  src/collision/inside.cpp
  src/io/vtk_writer.cpp
  src/surface/fluid_surface.cpp
  src/scene/simulation.cpp
)
add_library(hemo::hemo ALIAS hemo)
target_include_directories(hemo
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(hemo PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX
  PRIVATE nlohmann_json::nlohmann_json tinyobjloader::tinyobjloader)
target_compile_options(hemo PRIVATE -Wall -Wextra -Wpedantic -ffp-contract=off ${HEMO_ARCH_FLAG})
# Without AVX (an x86-64-v2 build), GCC notes that the internal eight-lane vectors (simd.hpp)
# would be passed differently with AVX. No function that takes or returns one crosses the
# library's boundary: the whole library is built with one set of flags, so the note says nothing
# here. src/collision/simd.hpp's pragma cannot reach the notes for the copies GCC outlines.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(hemo PRIVATE -Wno-psabi)
endif()
target_compile_features(hemo PUBLIC cxx_std_20)
# The collision tests compare against margins far above rounding, and every detector runs the
# same code: fused multiply-add is safe there and halves the arithmetic of the reject loops.
# Elsewhere (neighbour search) it stays off so SIMD, scalar and brute-force paths agree bit for bit.
set_source_files_properties(src/collision/detectors.cpp src/collision/narrow_phase.cpp
  PROPERTIES COMPILE_OPTIONS "-ffp-contract=fast")

if(HEMO_BUILD_CLI OR HEMO_BUILD_BENCHMARKS OR HEMO_BUILD_TESTS)
  # Shared by the CLI, the benchmarks and the tests: scenes and workloads defined once.
  add_library(hemo_apps STATIC apps/common/workloads.cpp apps/common/bench_nnps.cpp
    apps/common/demo.cpp apps/common/contact_query.cpp
    apps/common/bench_collision.cpp apps/common/detect_cmd.cpp apps/common/validation.cpp
    apps/common/validate_cmd.cpp apps/common/bench_realtime.cpp apps/common/plot.cpp apps/common/font.cpp
    apps/common/scene_file.cpp apps/common/plane_cut.cpp apps/common/run_cmd.cpp apps/common/render.cpp
    apps/common/step_report.cpp)
  target_include_directories(hemo_apps PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/apps/common)
  find_package(ZLIB REQUIRED)
  target_link_libraries(hemo_apps PUBLIC hemo::hemo PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB)
  target_compile_options(hemo_apps PRIVATE -Wall -Wextra ${HEMO_ARCH_FLAG})
  target_compile_definitions(hemo_apps PUBLIC HEMO_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    HEMO_SCENES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenes")
endif()

if(HEMO_BUILD_CLI)
  find_package(CLI11 REQUIRED)
  add_executable(hemo_cli apps/hemo/main.cpp)
  set_target_properties(hemo_cli PROPERTIES OUTPUT_NAME hemo)
  target_link_libraries(hemo_cli PRIVATE hemo_apps CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_options(hemo_cli PRIVATE -Wall -Wextra ${HEMO_ARCH_FLAG})
  target_compile_definitions(hemo_cli PRIVATE HEMO_VERSION="${PROJECT_VERSION}")
endif()

if(HEMO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(HEMO_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# Install: headers, the library and a CMake package so that hosts can find_package(hemo).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS hemo EXPORT hemoTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/hemo DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT hemoTargets NAMESPACE hemo:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hemo)
configure_package_config_file(cmake/hemoConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/hemoConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hemo)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/hemoConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/hemoConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/hemoConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/hemo)
if(HEMO_BUILD_CLI)
  install(TARGETS hemo_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
