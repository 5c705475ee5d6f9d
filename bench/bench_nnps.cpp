// Google Benchmark: NNPS grid build + full neighbour query, and one WCSPH step.
// Jittered lattice (+-0.1 d) in random order, spacing d = 2 mm, support h = 2d.
// Arguments: particle count, threads. `hemo bench nnps` prints the same figures as a table/JSON.
#include <benchmark/benchmark.h>

#include "hemo/neighbors.hpp"
#include "hemo/sph.hpp"
#include "workloads.hpp"

namespace {

void BM_GridBuildAndQuery(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const auto cloud = hemo::apps::jittered_lattice(n, 0.002f, 0.1f, 12345u, true);
  hemo::UniformGrid grid;
  hemo::NeighborList nl;
  hemo::GridSettings gs{0.004f, 0, threads};
  for (auto _ : state) {
    (void)grid.build(cloud.x.data(), cloud.y.data(), cloud.z.data(), n, gs);
    nl.build(grid, 0.004f, threads);
    benchmark::DoNotOptimize(nl.total());
  }
  state.counters["ns_per_particle"] = benchmark::Counter(
      static_cast<double>(n), benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.counters["avg_neighbors"] = static_cast<double>(nl.total()) / static_cast<double>(n);
}

void BM_WcsphStep(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  hemo::FluidSettings fs;
  fs.threads = static_cast<int>(state.range(1));
  const auto cloud = hemo::apps::jittered_lattice(n, fs.spacing(), 0.1f, 12345u, true);
  hemo::ParticleSet ps;
  for (std::size_t i = 0; i < n; ++i)
    ps.add(hemo::Vec3f(cloud.x[i], cloud.y[i], cloud.z[i]), hemo::Vec3f::Zero(), fs.particle_mass());
  hemo::WcsphSolver solver(fs);
  for (auto _ : state) {
    hemo::StepStats st;
    (void)solver.step(ps, 1e-4f, st);
  }
}

}  // namespace

BENCHMARK(BM_GridBuildAndQuery)
    ->ArgsProduct({{4800, 100000, 1000000}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_WcsphStep)
    ->ArgsProduct({{4800, 100000, 1000000}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_MAIN();
