find_package(benchmark REQUIRED)
add_executable(hemo_bench_nnps bench_nnps.cpp)
target_link_libraries(hemo_bench_nnps PRIVATE hemo_apps hemo::hemo benchmark::benchmark)
target_compile_options(hemo_bench_nnps PRIVATE ${HEMO_ARCH_FLAG})
