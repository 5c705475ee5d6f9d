#include <omp.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <ostream>

#include "commands.hpp"
#include "hemo/neighbors.hpp"
#include "hemo/sph.hpp"
#include "workloads.hpp"

namespace hemo::apps {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

namespace {

/// Runs f repeatedly for at least min_seconds and 3 times; returns the per-call times (s).
template <class F>
std::vector<double> repeat(double min_seconds, F&& f) {
  std::vector<double> t;
  const double start = omp_get_wtime();
  while (t.size() < 3 || omp_get_wtime() - start < min_seconds) {
    const double a = omp_get_wtime();
    f();
    t.push_back(omp_get_wtime() - a);
    if (t.size() >= 1000) break;
  }
  return t;
}

}  // namespace

int bench_nnps(const NnpsBenchOptions& o, std::ostream& out, std::ostream& err) {
  // Spacing d = 2r, support h = 2d = 4r: about 33 neighbours within h on a lattice.
  const float r = 0.001f, d = 2 * r, h = 4 * r;
  nlohmann::json rows = nlohmann::json::array();
  if (!o.json) {
    out << "| particles | threads | build ns/p | query ns/p | build+query ns/p | avg neighbours | SPH step ms |\n"
           "|---:|---:|---:|---:|---:|---:|---:|\n";
  }
  for (std::size_t n : o.sizes) {
    const PointCloud cloud = jittered_lattice(n, d, 0.1f, 12345u, true);
    for (int threads : o.threads) {
      UniformGrid grid;
      NeighborList nl;
      GridSettings gs;
      gs.cell_size = h;
      gs.threads = threads;
      std::vector<double> tb, tq;
      std::vector<double> total = repeat(o.min_seconds, [&] {
        const double a = omp_get_wtime();
        (void)grid.build(cloud.x.data(), cloud.y.data(), cloud.z.data(), cloud.size(), gs);
        const double b = omp_get_wtime();
        nl.build(grid, h, threads);
        const double c = omp_get_wtime();
        tb.push_back(b - a);
        tq.push_back(c - b);
      });
      const double avg_nb = static_cast<double>(nl.total()) / static_cast<double>(cloud.size());

      // One full WCSPH step on the same particles, in a box that holds them.
      FluidSettings fs;
      fs.particle_radius = r;
      fs.threads = threads;
      fs.domain.enabled = true;
      fs.domain.box.lo = Vec3f::Constant(-2 * d);
      fs.domain.box.hi = Vec3f::Constant(d * (std::cbrt(static_cast<float>(n)) + 2));
      ParticleSet ps;
      ps.reserve(n);
      for (std::size_t i = 0; i < cloud.size(); ++i)
        ps.add(Vec3f(cloud.x[i], cloud.y[i], cloud.z[i]), Vec3f::Zero(), fs.particle_mass());
      WcsphSolver solver(fs);
      StepStats st;
      (void)solver.step(ps, 1e-4f, st);  // warm-up: first sort of the random order
      std::vector<double> steps = repeat(o.min_seconds, [&] {
        StepStats s2;
        (void)solver.step(ps, 1e-4f, s2);
      });
      const double ns = 1e9 / static_cast<double>(n);
      const double mb = median(tb) * ns, mq = median(tq) * ns, mt = median(total) * ns;
      const double sph_ms = 1e3 * median(steps);
      rows.push_back({{"particles", n},
                      {"threads", threads},
                      {"ns_per_particle", mt},
                      {"build_ns_per_particle", mb},
                      {"query_ns_per_particle", mq},
                      {"avg_neighbors", avg_nb},
                      {"sph_step_ms", sph_ms},
                      {"repetitions", total.size()}});
      if (!o.json) {
        char line[256];
        std::snprintf(line, sizeof line, "| %zu | %d | %.1f | %.1f | %.1f | %.2f | %.3f |\n", n,
                      threads, mb, mq, mt, avg_nb, sph_ms);
        out << line << std::flush;
      } else {
        err << "nnps: " << n << " particles, " << threads << " threads: " << mt << " ns/particle\n";
      }
    }
  }
  if (o.json) out << rows.dump(2) << "\n";
  return 0;
}

}  // namespace hemo::apps
