find_package(GTest REQUIRED)
include(GoogleTest)

set(HEMO_TEST_SOURCES
  core/test_particles.cpp
  core/test_parallel.cpp
  core/test_radix_sort.cpp
  core/test_simd.cpp
  grid/test_grid.cpp
  sph/test_kernels.cpp
  sph/test_wcsph.cpp
  sph/test_boundary.cpp
  sph/test_validation.cpp
  sph/test_viscosity.cpp
  sph/test_pbf.cpp
  io/test_io.cpp
  geometry/test_geometry.cpp
  collision/test_detectors.cpp
  tissue/test_mesh_io.cpp
  collision/test_response.cpp
  apps/test_cli.cpp
  apps/test_scene.cpp
  apps/test_plane_cut.cpp
  apps/test_render.cpp
  surface/test_fluid_surface.cpp
)
add_executable(hemo_tests ${HEMO_TEST_SOURCES})
target_link_libraries(hemo_tests PRIVATE hemo_apps hemo::hemo GTest::gtest_main ZLIB::ZLIB)
target_compile_options(hemo_tests PRIVATE -Wall -Wextra)
# ctest runs two tests at a time on CI's 2 cores: each test gets one OpenMP thread by default (tests
# that are about threading ask for their counts explicitly), and waiting threads sleep instead of
# spinning, so two tests never fight over the cores in barriers. Long physical runs get a generous
# timeout: CI machines are 2 shared cores.
gtest_discover_tests(hemo_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600
                     ENVIRONMENT OMP_NUM_THREADS=1 ENVIRONMENT_MODIFICATION OMP_WAIT_POLICY=set:PASSIVE)

# The README's embedding example must build and run.
add_executable(hemo_example_embed ${PROJECT_SOURCE_DIR}/examples/embed.cpp)
target_link_libraries(hemo_example_embed PRIVATE hemo::hemo)
add_test(NAME Example.Embed COMMAND hemo_example_embed ${PROJECT_SOURCE_DIR}/data/meshes/liver_openhelp_2052.stl)
set_tests_properties(Example.Embed PROPERTIES ENVIRONMENT OMP_NUM_THREADS=1 ENVIRONMENT_MODIFICATION OMP_WAIT_POLICY=set:PASSIVE)
