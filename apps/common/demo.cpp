#include <omp.h>

#include <cmath>
#include <ostream>

#include "commands.hpp"
#include "hemo/io.hpp"
#include "hemo/sph.hpp"
#include "workloads.hpp"

namespace hemo::apps {

int demo_column(const DemoOptions& o, std::ostream& out, std::ostream& err) {
  if (Status s = prepare_output_dir(o.out_dir, o.overwrite); !s) {
    err << "hemo demo: " << s.message() << "\n";
    return 2;
  }
  ParticleSet ps;
  FluidSettings fs = collapsing_column(ps, 0.002f, 0.05f, 0.05f, 0.1f, 0.2f);
  fs.threads = o.threads;
  if (Status s = fs.validate(); !s) {
    err << "hemo demo: " << s.message() << "\n";
    return 2;
  }
  WcsphSolver solver(fs);
  const std::size_t initial = ps.size();
  PvdSeries series;
  const int frames = static_cast<int>(std::lround(o.seconds * o.fps));
  std::size_t steps = 0;
  double sim_time = 0.0;
  StepStats total;
  const double wall0 = omp_get_wtime();
  for (int f = 0; f <= frames; ++f) {
    const double frame_end = f / o.fps;
    while (sim_time < frame_end - 1e-9) {
      StepStats st;
      if (Status s = solver.step(ps, static_cast<float>(frame_end - sim_time), st); !s) {
        err << "hemo demo: step " << steps << ": " << s.message() << "\n";
        return 1;
      }
      sim_time += st.dt;
      ++steps;
      total.grid_ms += st.grid_ms;
      total.neighbor_ms += st.neighbor_ms;
      total.density_ms += st.density_ms;
      total.force_ms += st.force_ms;
      total.integrate_ms += st.integrate_ms;
      total.removed_non_finite += st.removed_non_finite;
      total.max_speed = std::max(total.max_speed, st.max_speed);
    }
    char name[64];
    std::snprintf(name, sizeof name, "blood_%04d.vtp", f);
    if (Status s = write_particles_vtp(std::filesystem::path(o.out_dir) / name, ps); !s) {
      err << "hemo demo: " << s.message() << "\n";
      return 1;
    }
    series.add(sim_time, name);
  }
  const double wall = omp_get_wtime() - wall0;
  if (Status s = series.write(std::filesystem::path(o.out_dir) / "blood.pvd"); !s) {
    err << "hemo demo: " << s.message() << "\n";
    return 1;
  }
  out << "Hemo demo: blood column collapsing in a box (WCSPH)\n"
      << "  particles        " << ps.size() << " (started with " << initial << ")\n"
      << "  steps            " << steps << "\n"
      << "  simulated time   " << sim_time << " s\n"
      << "  wall time        " << wall << " s (" << 1e3 * wall / std::max<std::size_t>(steps, 1)
      << " ms per step; grid " << total.grid_ms / steps << ", neighbours "
      << total.neighbor_ms / steps << ", density " << total.density_ms / steps << ", forces "
      << total.force_ms / steps << ", integrate " << total.integrate_ms / steps << ")\n"
      << "  speed of sound   " << solver.speed_of_sound() << " m/s, max speed " << total.max_speed
      << " m/s\n"
      << "  frames           " << frames + 1 << " in " << o.out_dir
      << "/ (open blood.pvd in ParaView)\n";
  if (total.removed_non_finite) {
    err << "hemo demo: " << total.removed_non_finite << " particles became non-finite and were removed\n";
    return 1;
  }
  return 0;
}

}  // namespace hemo::apps
