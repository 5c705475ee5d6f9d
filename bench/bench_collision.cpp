// Google Benchmark: one detection call per iteration, every detector, the paper's largest case
// (8,100 particles on the 13,070-triangle liver) and the smallest, and a million particles on the
// full liver. `hemo bench collision` prints the full tables with the paper's figures.
#include <benchmark/benchmark.h>

#include "contact_query.hpp"
#include "workloads.hpp"

namespace {

/// The timed loop: the NNPS grid built once over the particles (r = 1 mm, h = 4 mm, moved
/// 0.2 mm over the step), then one detection call per iteration.
void time_detection(benchmark::State& state, hemo::DetectorKind kind, const hemo::TissueSurface& surface,
                    const hemo::apps::ParticleArrays& p) {
  hemo::apps::ContactQuery q;
  (void)q.build_grid(p, surface, 0.004f, kind);
  hemo::DetectSettings ds;
  ds.radius = 0.001f;
  ds.max_displacement = 0.0002f;
  std::vector<hemo::Contact> contacts;
  for (auto _ : state) {
    hemo::DetectStats st;
    (void)q.detect(kind, surface, ds, contacts, st);
    benchmark::DoNotOptimize(contacts.data());
  }
  state.counters["contacts"] = static_cast<double>(contacts.size());
}

void BM_Detect(benchmark::State& state) {
  const auto kind = static_cast<hemo::DetectorKind>(state.range(0));
  const auto n = static_cast<std::size_t>(state.range(1));
  const char* mesh_file = state.range(2) == 13070   ? "liver_openhelp_13070.stl"
                          : state.range(2) == 30726 ? "liver_openhelp.stl"
                                                    : "liver_openhelp_2052.stl";
  hemo::SurfaceMesh mesh;
  if (!hemo::apps::load_data_mesh(mesh_file, mesh)) {
    state.SkipWithError("mesh not found");
    return;
  }
  hemo::TissueSurface surface;
  (void)surface.set_mesh(mesh);
  time_detection(state, kind, surface, hemo::apps::blood_on_organ(mesh, n, 0.001f));
}

/// The same film on the 13,070-triangle liver while it is squashed (the demo's scripted squash
/// at its fastest, one step of 0.33 ms): every triangle moves, so the continuous test matters.
void BM_DetectMoving(benchmark::State& state) {
  const auto kind = static_cast<hemo::DetectorKind>(state.range(0));
  hemo::apps::LiverPour scene;
  if (!hemo::apps::make_liver_pour("liver_openhelp_13070.stl", 0.001f, 0.004f, 1000, scene)) {
    state.SkipWithError("mesh not found");
    return;
  }
  hemo::SurfaceMesh start = scene.rest, end = scene.rest;
  scene.deformed(0.05, start.vertices);
  scene.deformed(0.05 + 3.3e-4, end.vertices);
  hemo::TissueSurface surface;
  (void)surface.set_mesh(start);
  (void)surface.set_positions(end.vertices);
  time_detection(state, kind, surface, hemo::apps::blood_on_organ(end, 8100, 0.001f));
}

}  // namespace

BENCHMARK(BM_DetectMoving)->Arg(0)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Detect)
    ->ArgsProduct({{0, 1, 2}, {2200, 8100}, {2052, 13070}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// The scaling goal: a million particles against the full 30,726-triangle liver (grid built once,
// outside the timed loop), after a warm-up: the first calls grow the detectors' buffers, which a
// simulation pays once.
BENCHMARK(BM_Detect)
    ->Args({0, 1000000, 30726})
    ->Args({2, 1000000, 30726})
    ->MinWarmUpTime(1.0)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_MAIN();
