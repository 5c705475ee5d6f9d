#include <omp.h>

#include <cmath>
#include <ostream>

#include "commands.hpp"
#include "hemo/fluid_surface.hpp"
#include "hemo/io.hpp"
#include "hemo/sph.hpp"
#include "hemo/simulation.hpp"
#include "render.hpp"
#include "step_report.hpp"
#include "validation.hpp"
#include "workloads.hpp"

namespace hemo::apps {
namespace {

/// Prints a failed step's message the same way for both demos and returns the exit code.
int fail(std::ostream& err, const Status& s, int code) {
  err << "hemo demo: " << s.message() << "\n";
  return code;
}

}  // namespace

int demo_column(const DemoOptions& o, std::ostream& out, std::ostream& err) {
  if (Status s = prepare_output_dir(o.out_dir, o.overwrite); !s) return fail(err, s, 2);
  // A 5 x 5 x 10 cm column of blood collapsing in a 20 x 5 x 15 cm box whose walls are tissue:
  // the dam break `hemo validate` checks against Martin & Moyce, with the main demo's solver.
  // (Until the ninth session this ran WCSPH against the domain's clamp alone.)
  const float r = 0.002f;
  const Vec3f lo = Vec3f::Zero(), hi(0.2f, 0.05f, 0.15f);
  SimulationSettings settings = tank_settings(SolverKind::Dfsph, r, lo, hi, o.threads);
  if (Status s = settings.validate(); !s) return fail(err, s, 2);
  const SurfaceMesh walls = open_box(lo, hi);
  Simulation sim(settings);
  if (Status s = sim.tissue().set_mesh(walls); !s) return fail(err, s, 2);
  add_fluid_block(sim.particles(), settings.fluid, lo + Vec3f::Constant(r), Vec3f(0.05f, 0.05f, 0.1f) - Vec3f::Constant(r));
  const std::size_t initial = sim.particles().size();
  const std::filesystem::path dir(o.out_dir);
  if (Status s = write_surface_vtp(dir / "walls.vtp", walls.vertices, walls.triangles); !s) return fail(err, s, 1);
  PvdSeries series;
  const int frames = static_cast<int>(std::lround(o.seconds * o.fps));
  SimulationStepStats total;
  double sim_wall = 0.0;
  for (int f = 0; f <= frames; ++f) {
    if (f > 0) {
      const double a = omp_get_wtime();
      if (Status s = sim.advance(1.0 / o.fps, {}, total); !s) {
        err << "hemo demo: frame " << f << ": " << s.message() << "\n";
        return 1;
      }
      sim_wall += omp_get_wtime() - a;
    }
    char name[64];
    std::snprintf(name, sizeof name, "blood_%04d.vtp", f);
    if (Status s = write_particles_vtp(dir / name, sim.particles()); !s) return fail(err, s, 1);
    series.add(sim.time(), name);
  }
  if (Status s = series.write(dir / "blood.pvd"); !s) return fail(err, s, 1);
  const double steps = std::max(1, total.steps);
  const std::size_t lost = initial - sim.particles().size();
  float front = 0.0f;  // the foremost particle: how far the surge has run along the floor
  for (std::size_t i = 0; i < sim.particles().size(); ++i) front = std::max(front, sim.particles().get(Field::X, i));
  out << "Hemo demo: blood column collapsing in a box whose walls are tissue (DFSPH, walls as SPH boundary)\n"
      << "  particles        " << sim.particles().size() << " (started with " << initial << ", lost " << lost << ")\n"
      << "  steps            " << total.steps << ", dt " << 1e3 * sim.time() / steps << " ms on average\n"
      << "  simulated time   " << sim.time() << " s in " << sim_wall << " s of simulation wall time ("
      << sim.time() / std::max(sim_wall, 1e-9) << "x real time)\n"
      << step_phases_line(total) << "  DFSPH            " << total.fluid.pressure_iterations / steps << " density and "
      << total.fluid.divergence_iterations / steps << " divergence iterations per step; fastest particle "
      << total.fluid.max_speed << " m/s\n"
      << "  surge front      x = " << front << " m (the column stood 0.05 m wide; the box is 0.2 m long)\n"
      << "  frames           " << frames + 1 << " in " << o.out_dir
      << "/ (open blood.pvd and walls.vtp in ParaView)\n";
  return lost == 0 && total.fluid.removed_non_finite == 0 ? 0 : 1;
}

int demo_liver(const DemoOptions& o, std::ostream& out, std::ostream& err) {
  if (Status s = prepare_output_dir(o.out_dir, o.overwrite); !s) return fail(err, s, 2);
  LiverPour scene;
  if (Status s = make_liver_pour("liver_openhelp_13070.stl", 0.002f, 0.01f, 8000, scene); !s) return fail(err, s, 2);
  scene.settings.fluid.threads = o.threads;
  // The implicit solver at large steps (CFL 2 on the particle size), the liver and a tray under
  // it as an SPH boundary, the collision detection as the guarantee: what `hemo bench realtime`
  // measures. (WCSPH without a boundary took 21,350 steps of 0.09 ms for these 2 s, 35 s of wall
  // time; this takes ~1,000.)
  scene.settings.fluid.solver = SolverKind::Dfsph;
  scene.settings.fluid.cfl = 2.0f;
  scene.settings.tissue_boundary = true;
  if (Status s = scene.settings.validate(); !s) return fail(err, s, 2);
  const SurfaceMesh tissue = scene.in_tray();
  Simulation sim(scene.settings);
  if (Status s = sim.tissue().set_mesh(tissue); !s) return fail(err, s, 2);
  TissueSurface liver_only;  // for the inside check: the tray is open, ray parity needs a closed surface
  if (Status s = liver_only.set_mesh(scene.rest); !s) return fail(err, s, 2);
  const std::size_t liver_vertices = scene.rest.vertices.size();
  const std::filesystem::path dir(o.out_dir);
  PvdSeries blood, liver;
  const int frames = static_cast<int>(std::lround(o.seconds * o.fps));
  SimulationStepStats total;
  std::vector<Vec3f> target;
  // Pictures (--images): the blood's reconstructed surface on the liver, one camera for the run.
  const Camera camera = camera_for_box(scene.settings.fluid.domain.box);
  const PicturePart liver_part{0, scene.rest.triangles.size(), true, Vec3f::Zero()};
  const FluidSurfaceSettings surface_settings = picture_surface_settings(scene.settings.fluid, o.threads);
  SurfaceMesh blood_surface;
  double picture_s = 0.0;
  std::size_t max_inside = 0, inside_checks = 0;
  float max_vertex_speed = 0.0f;
  const double wall0 = omp_get_wtime();
  double sim_wall = 0.0;
  for (int f = 0; f <= frames; ++f) {
    if (f > 0) {
      scene.deformed_in_tray(f / o.fps, tissue, target);
      for (std::size_t v = 0; v < target.size(); ++v)
        max_vertex_speed = std::max(max_vertex_speed, (target[v] - sim.tissue().vertices()[v]).norm() * static_cast<float>(o.fps));
      const double a = omp_get_wtime();
      if (Status s = sim.advance(1.0 / o.fps, target, total); !s) {
        err << "hemo demo: frame " << f << ": " << s.message() << "\n";
        return 1;
      }
      sim_wall += omp_get_wtime() - a;
    }
    // Independent check (ray parity), once per frame: no blood inside the liver.
    const ParticleSet& ps = sim.particles();
    std::size_t inside = 0;
    if (Status s = scene.count_inside_liver(sim, liver_only, inside); !s) return fail(err, s, 1);
    max_inside = std::max(max_inside, inside);
    ++inside_checks;
    char name[64];
    std::snprintf(name, sizeof name, "blood_%04d.vtp", f);
    if (Status s = write_particles_vtp(dir / name, ps); !s) return fail(err, s, 1);
    blood.add(sim.time(), name);
    if (o.images) {
      const double a = omp_get_wtime();
      if (Status s = reconstruct_fluid_surface(ps, surface_settings, blood_surface); !s)
        return fail(err, s, 1);
      std::snprintf(name, sizeof name, "frame_%04d.png", f);
      char caption[96];
      std::snprintf(caption, sizeof caption, "Hemo demo   t = %.2f s   %zu blood particles", sim.time(), ps.size());
      if (Status s = write_picture(camera, sim.tissue().vertices(), sim.tissue().triangles(),
                                   std::span<const PicturePart>(&liver_part, 1), blood_surface, dir / name,
                                   &scene.settings.fluid.domain.box, caption); !s)
        return fail(err, s, 1);
      picture_s += omp_get_wtime() - a;
    }
    std::snprintf(name, sizeof name, "liver_%04d.vtp", f);
    if (Status s = write_surface_vtp(dir / name, sim.tissue().vertices().first(liver_vertices), scene.rest.triangles); !s)
      return fail(err, s, 1);
    liver.add(sim.time(), name);
  }
  const double wall = omp_get_wtime() - wall0;
  for (const auto& [series, file] : {std::pair{&blood, "blood.pvd"}, std::pair{&liver, "liver.pvd"}})
    if (Status s = series->write(dir / file); !s) return fail(err, s, 1);
  const double steps = std::max(1, total.steps);
  out << "Hemo demo: blood poured onto a deforming liver (" << scene.rest.triangles.size()
      << " triangles, OpenHELP CT liver) in a tray: DFSPH, tissue as SPH boundary, reused-grid collision detection\n"
      << "  particles        " << sim.particles().size() << " (emitted " << total.emitted << ", removed "
      << total.fluid.removed_non_finite + total.fluid.removed_out_of_domain << ")\n"
      << "  steps            " << total.steps << ", dt " << 1e3 * sim.time() / steps << " ms on average\n"
      << "  simulated time   " << sim.time() << " s in " << sim_wall << " s of simulation wall time ("
      << sim.time() / sim_wall << "x real time; " << wall << " s with output)\n"
      << step_phases_line(total) << "  contacts         " << static_cast<double>(total.contacts) / steps << " per step on average\n"
      << "  DFSPH            " << total.fluid.pressure_iterations / steps << " density and "
      << total.fluid.divergence_iterations / steps << " divergence iterations per step\n"
      << "  liver            squash " << scene.amplitude * 100 << "% at " << scene.frequency
      << " Hz, vertex speed up to " << max_vertex_speed << " m/s\n"
      << "  inside the liver " << max_inside << " particles at most over " << inside_checks
      << " frame checks (ray parity, independent of the detector)\n"
      << "  frames           " << frames + 1 << " in " << o.out_dir
      << "/ (open blood.pvd and liver.pvd in ParaView)\n";
  if (o.images)
    out << "  pictures         frame_NNNN.png: blood surface and picture " << 1e3 * picture_s / (frames + 1)
        << " ms per frame (last surface: " << blood_surface.triangles.size() << " triangles)\n";
  return max_inside == 0 && total.fluid.removed_non_finite == 0 ? 0 : 1;
}

}  // namespace hemo::apps
