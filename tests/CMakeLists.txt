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
# Two seconds on the 13,070-triangle liver: the blood reaches the tray (without it, on the domain
# box's floor, DFSPH blew up at 1.74 s).
add_test(NAME Example.EmbedTwoSeconds COMMAND hemo_example_embed ${PROJECT_SOURCE_DIR}/data/meshes/liver_openhelp_13070.stl 120)
set_tests_properties(Example.Embed PROPERTIES ENVIRONMENT OMP_NUM_THREADS=1 ENVIRONMENT_MODIFICATION OMP_WAIT_POLICY=set:PASSIVE)

# The same example in a host's own CMake project (tests/consumer), both ways the README's
# "Embedding" section offers: find_package of this build installed into a scratch prefix, and the
# source tree vendored with add_subdirectory (a library build of its own, ~40 s on 2 cores).
foreach(mode install subdir)
  add_test(NAME Embedding.${mode}
           COMMAND ${CMAKE_COMMAND} -DMODE=${mode} -DHEMO_SOURCE=${PROJECT_SOURCE_DIR} -DHEMO_BUILD=${PROJECT_BINARY_DIR}
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_${mode} "-DGENERATOR=${CMAKE_GENERATOR}"
                   -DCXX=${CMAKE_CXX_COMPILER} "-DCXX_FLAGS=${CMAKE_CXX_FLAGS}" "-DLINK_FLAGS=${CMAKE_EXE_LINKER_FLAGS}"
                   -DMESH=${PROJECT_SOURCE_DIR}/data/meshes/liver_openhelp_2052.stl
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
  set_tests_properties(Embedding.${mode} PROPERTIES TIMEOUT 1200 ENVIRONMENT OMP_NUM_THREADS=1)
endforeach()

# The command line as a user meets it: the binary's own argument parsing (main.cpp), which the
# in-process command tests (apps/test_cli.cpp) do not reach. Each runs hemo and checks its exit
# status and message.
if(TARGET hemo_cli)
  function(hemo_cli_test name rc regex)
    add_test(NAME Cli.${name}
             COMMAND ${CMAKE_COMMAND} -DHEMO=$<TARGET_FILE:hemo_cli> "-DARGS=${ARGN}" -DRC=${rc} "-DREGEX=${regex}"
                     -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_expect.cmake)
  endfunction()
  hemo_cli_test(NoArgumentsPrintsTheHelp zero "Usage: hemo .*demo.*bench.*detect.*run.*validate")
  hemo_cli_test(VersionIsTheProjects zero "hemo ${PROJECT_VERSION}" --version)
  hemo_cli_test(AnUnknownCommandIsNamedWithTheCommandsThereAre nonzero
                "hemo: unknown command 'frobnicate' \\(demo, bench, detect, run, validate\\)" frobnicate)
  hemo_cli_test(AnUnknownBenchmarkIsNamedWithTheBenchmarksThereAre nonzero
                "hemo bench: unknown command 'foo' \\(nnps, collision, realtime\\)" bench foo)
  hemo_cli_test(AnOptionBeforeTheCommandIsSaidToBeACommands nonzero
                "hemo: option '--threads' before a command: options follow the command they are for \\(demo, bench, detect, run, validate\\)"
                --threads 2)
  hemo_cli_test(BenchAloneAsksWhichBenchmark nonzero "hemo bench: which one\\? \\(nnps, collision, realtime\\)" bench)
  hemo_cli_test(DetectWithoutItsRequiredOptionsNamesTheFirstMissing nonzero "--mesh is required" detect)
  hemo_cli_test(DetectRefusesARadiusThatIsNotANumber nonzero "Could not convert: --radius = abc"
                detect --mesh m.stl --particles p.csv --radius abc)
  hemo_cli_test(DetectRefusesANegativeRadius nonzero "--radius must be a positive length"
                detect --mesh ${PROJECT_SOURCE_DIR}/data/meshes/liver_openhelp_2052.stl --particles p.csv --radius -1)
  hemo_cli_test(DetectNamesAMissingMeshFile nonzero "hemo detect: mesh 'no_such.stl': no such file"
                detect --mesh no_such.stl --particles p.csv --radius 0.001)
  hemo_cli_test(ValidateRefusesAnIterationCapOutsideItsRange nonzero "--iterations: Value 1 not in range 2 to 1000"
                validate --iterations 1)
  hemo_cli_test(ValidateNamesAResolutionListThatDoesNotIncrease nonzero
                "hemo validate: --dam-resolutions must increase \\(40 then 32\\)" validate --dam-resolutions 40,32)
  hemo_cli_test(ValidateNamesAnUnknownCase nonzero "hemo validate: unknown case 'tanks' \\(tank, dam_break, plate\\)"
                validate --cases tanks)
  hemo_cli_test(RunNamesAMissingSceneFile nonzero "File does not exist: no_such_scene.json" run no_such_scene.json)
  hemo_cli_test(AnUnexpectedOptionIsNamed nonzero "argument was not expected: --bogus" bench collision --bogus)
endif()
