// `hemo bench realtime`: blood poured on the 13,070-triangle liver while it is squashed, with the
// chosen solver, the tissue as SPH boundary and collision detection, stepped as a host would
// (60 Hz frames): real-time factor, time step and ms per step per phase.
#include <omp.h>

#include <algorithm>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "step_report.hpp"
#include "validation.hpp"
#include "workloads.hpp"

namespace hemo::apps {

namespace {

/// One run: pour, then measure o.seconds of simulated time. The row as `hemo bench realtime
/// --json` prints it; `limits` the time step's limits in words. 0 on success, else the exit code.
int run_once(const RealtimeBenchOptions& o, nlohmann::json& row, std::string& limits, std::ostream& err) {
  LiverPour scene;
  if (Status s = make_liver_pour("liver_openhelp_13070.stl", 0.001f, 0.008f, o.particles, scene); !s) {
    err << "hemo bench realtime: " << s.message() << "\n";
    return 2;
  }
  scene.amplitude = o.squash;
  SimulationSettings& s = scene.settings;
  if (!parse_solver(o.solver, s.fluid.solver)) {
    err << "hemo bench realtime: unknown solver '" << o.solver << "' (wcsph, dfsph or pbf)\n";
    return 2;
  }
  if (!parse_viscosity_model(o.viscosity, s.fluid.viscosity_model)) {
    err << "hemo bench realtime: unknown viscosity model '" << o.viscosity << "' (newtonian or carreau)\n";
    return 2;
  }
  s.fluid.threads = o.threads;
  if (s.fluid.solver == SolverKind::Pbf) set_realtime_pbf(s.fluid);
  if (o.cfl > 0.0f) s.fluid.cfl = o.cfl;
  if (o.max_dt > 0.0f) s.fluid.max_time_step = o.max_dt;
  if (o.iterations > 0) s.fluid.max_iterations = o.iterations;
  if (o.tolerance > 0.0f) s.fluid.density_tolerance = o.tolerance;
  if (o.relaxation > 0.0f) s.fluid.relaxation = o.relaxation;
  if (o.max_tissue_motion > 0.0f) s.max_tissue_motion = o.max_tissue_motion;
  if (Status st = s.validate(); !st) {
    err << "hemo bench realtime: " << st.message() << "\n";
    return 2;
  }
  if (!parse_boundary_model(o.boundary_model, s.fluid.boundary_model)) {
    err << "hemo bench realtime: unknown boundary model '" << o.boundary_model << "' (akinci or short)\n";
    return 2;
  }
  if (!parse_density_solver(o.density_solver, s.fluid.density_solver)) {
    err << "hemo bench realtime: unknown density solver '" << o.density_solver << "' (jacobi or gauss_seidel)\n";
    return 2;
  }
  s.tissue_boundary = o.boundary;
  s.fluid.adhesion = o.adhesion;
  s.fluid.surface_tension = o.surface_tension;
  // The tray under the liver is a boundary too (LiverPour::in_tray).
  const SurfaceMesh mesh = scene.in_tray();
  TissueSurface liver_only;  // for the inside count
  (void)liver_only.set_mesh(scene.rest);
  Simulation sim(s);
  if (Status st = sim.tissue().set_mesh(mesh); !st) {
    err << "hemo bench realtime: " << st.message() << "\n";
    return 2;
  }
  const double frame = 1.0 / 60.0;
  std::vector<Vec3f> target;
  auto deform = [&](double t) { scene.deformed_in_tray(t, mesh, target); };
  // Pour until the blood is all there (the nozzle stops at o.particles), then measure.
  std::size_t emitted = 0;
  while (sim.particles().size() < o.particles && sim.time() < 10.0) {
    SimulationStepStats warm;
    deform(sim.time() + frame);
    if (Status st = sim.advance(frame, target, warm); !st) {
      err << "hemo bench realtime: " << st.message() << "\n";
      return 1;
    }
    emitted += warm.emitted;
  }
  const double start_time = sim.time();
  SimulationStepStats total;
  const double t0 = omp_get_wtime();
  int frames = 0;
  while (sim.time() < start_time + o.seconds - 1e-9) {
    deform(sim.time() + frame);
    if (Status st = sim.advance(frame, target, total); !st) {
      err << "hemo bench realtime: " << st.message() << "\n";
      return 1;
    }
    ++frames;
    emitted += total.emitted;
    total.emitted = 0;
  }
  const double simulated = sim.time() - start_time;
  const double wall = omp_get_wtime() - t0;
  std::size_t inside = 0;
  if (Status st = scene.count_inside_liver(sim, liver_only, inside); !st) {
    err << "hemo bench realtime: " << st.message() << "\n";
    return 1;
  }
  const double steps = std::max(1, total.steps);
  const StepStats& f = total.fluid;
  row = nlohmann::json{{"solver", o.solver},
                     {"tissue_boundary", o.boundary},
                     {"boundary_model", o.boundary_model},
                     {"density_solver", o.density_solver},
                     {"viscosity_model", o.viscosity},
                     {"cfl", s.fluid.cfl},
                     {"max_time_step_ms", 1e3 * s.fluid.max_time_step},
                     {"max_iterations", s.fluid.max_iterations},
                     {"max_tissue_motion", s.max_tissue_motion},
                     {"density_tolerance", s.fluid.density_tolerance},
                     {"relaxation", s.fluid.relaxation},
                     {"squash_amplitude", o.squash},
                     {"particles", sim.particles().size()},
                     {"triangles", sim.tissue().triangle_count()},
                     {"simulated_s", simulated},
                     {"wall_s", wall},
                     {"realtime_factor", simulated / wall},
                     {"steps", total.steps},
                     {"max_speed", total.fluid.max_speed},
                     {"mean_dt_ms", 1e3 * simulated / steps},
                     {"ms_per_step", 1e3 * wall / steps},
                     {"grid_ms", f.grid_ms / steps},
                     {"neighbor_ms", f.neighbor_ms / steps},
                     {"boundary_ms", f.boundary.ms / steps},
                     {"density_ms", f.density_ms / steps},
                     {"force_ms", f.force_ms / steps},
                     {"pressure_ms", f.pressure_ms / steps},
                     {"integrate_ms", f.integrate_ms / steps},
                     {"collision_ms", total.detect_ms / steps},
                     {"collision_prepare_ms", total.detect.prepare_ms / steps},
                     {"collision_search_ms", total.detect.search_ms / steps},
                     {"collision_sort_ms", total.detect.sort_ms / steps},
                     {"response_ms", total.response_ms / steps},
                     {"collision_candidates_per_step", total.detect.candidates / steps},
                     {"collision_capped", total.detect.capped},
                     {"contacts_per_step", total.detect.contacts / steps},
                     {"pressure_iterations", f.pressure_iterations / steps},
                     {"divergence_iterations", f.divergence_iterations / steps},
                     {"density_error_max", f.density_error},
                     {"particle_compression_max", f.max_compression},
                     {"gauss_seidel_rescues", f.gauss_seidel_rescues},
                     {"divergence_runaways", f.divergence_runaways},
                     {"projection_rescues", f.projection_rescues},
                     {"pair_relistings", f.pair_relistings},
                     {"boundary_samples_active", f.boundary.active},
                     {"boundary_samples_binned", f.boundary.binned},
                     {"boundary_samples", f.boundary.samples},
                     {"boundary_binnings_reused", f.boundary.binnings_reused},
                     {"boundary_volumes_summed_per_step", f.boundary.volumes_computed / steps},
                     {"boundary_volumes_scaled_per_step", f.boundary.volumes_scaled / steps},
                     {"boundary_volumes_kept_per_step", f.boundary.volumes_kept / steps},
                     {"inside_at_end", inside},
                     {"lost", emitted - sim.particles().size()},
                     {"measured_from_s", start_time}};
  row["steps_limited_by"] = step_limits_json(f.limited_by);
  limits = describe_step_limits(f.limited_by);
  return 0;
}

}  // namespace

int bench_realtime(const RealtimeBenchOptions& o, std::ostream& out, std::ostream& err) {
  if (o.repeat < 1) {
    err << "hemo bench realtime: --repeat must be at least 1, got " << o.repeat << "\n";
    return 2;
  }
  // Each run starts from a fresh scene, so the runs simulate the same flow (their counters agree)
  // and differ only in how fast the machine ran them: the row gives each timing's median, and
  // the real-time factor of every run beside it.
  std::vector<nlohmann::json> rows;
  std::string limits;
  for (int r = 0; r < o.repeat; ++r) {
    nlohmann::json one;
    if (const int rc = run_once(o, one, limits, err); rc != 0) return rc;
    rows.push_back(std::move(one));
  }
  nlohmann::json row = rows.front();
  nlohmann::json factors = nlohmann::json::array();
  for (const nlohmann::json& r : rows) factors.push_back(r["realtime_factor"]);
  for (const char* key : {"wall_s", "ms_per_step", "grid_ms", "neighbor_ms", "boundary_ms", "density_ms", "force_ms",
                          "pressure_ms", "integrate_ms", "collision_ms", "collision_prepare_ms", "collision_search_ms",
                          "collision_sort_ms", "response_ms"}) {
    std::vector<double> v;
    for (const nlohmann::json& r : rows) v.push_back(r[key].get<double>());
    row[key] = median(v);
  }
  row["realtime_factor"] = row["simulated_s"].get<double>() / row["wall_s"].get<double>();
  row["runs"] = o.repeat;
  row["realtime_factor_runs"] = factors;
  // The flow's counters of every run against the first's (a difference would mean that the
  // result depends on the threads' timing); a particle inside or lost in any run shows.
  bool agree = true;
  for (const nlohmann::json& r : rows) {
    for (const char* key : {"steps", "pressure_iterations", "density_error_max", "contacts_per_step",
                            "collision_candidates_per_step", "max_speed"})
      agree = agree && r[key] == rows.front()[key];
    for (const char* key : {"inside_at_end", "lost"})
      row[key] = std::max(row[key].get<std::size_t>(), r[key].get<std::size_t>());
  }
  row["runs_agree"] = agree;
  if (o.json) {
    out << nlohmann::json::array({row}).dump(2) << "\n";
    return 0;
  }
  out << "| solver | cfl | particles | triangles | simulated s | wall s | real-time factor | dt ms | ms/step | "
         "grid | neighbours | boundary | density | forces | pressure | integrate | collision | response | "
         "pressure it. | inside | lost |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  auto ms = [&](const char* k) { return row[k].get<double>(); };
  out.precision(3);
  out << "| " << o.solver << " | " << ms("cfl") << " | " << row["particles"] << " | " << row["triangles"] << " | " << ms("simulated_s") << " | "
      << ms("wall_s") << " | " << ms("realtime_factor") << " | " << ms("mean_dt_ms") << " | " << ms("ms_per_step") << " | "
      << ms("grid_ms") << " | " << ms("neighbor_ms") << " | " << ms("boundary_ms") << " | " << ms("density_ms") << " | "
      << ms("force_ms") << " | " << ms("pressure_ms") << " | " << ms("integrate_ms") << " | " << ms("collision_ms")
      << " | " << ms("response_ms") << " | " << ms("pressure_iterations") << " | " << row["inside_at_end"] << " | " << row["lost"] << " |\n"
      << "\nmax speed " << ms("max_speed") << " m/s, worst mean compression at a solve's end "
      << 100.0 * ms("density_error_max") << "%, worst particle's " << 100.0 * ms("particle_compression_max")
      << "%, boundary model " << o.boundary_model << ", samples: " << row["boundary_samples"] << ", binned " << row["boundary_samples_binned"]
      << ", active " << row["boundary_samples_active"] << " (largest per step); binning reused in "
      << row["boundary_binnings_reused"] << " of " << row["steps"] << " steps; volumes per step: "
      << ms("boundary_volumes_summed_per_step") << " summed, " << ms("boundary_volumes_scaled_per_step")
      << " scaled by their triangle's area, " << ms("boundary_volumes_kept_per_step")
      << " kept (steady, nothing near them moved); collision per step: " << ms("collision_candidates_per_step")
      << " candidates, " << ms("contacts_per_step") << " contacts (" << row["collision_capped"]
      << " in all reported by the continuous test at its evaluation cap)\n"
      << "time step set by: " << limits << " steps\n";
  if (o.repeat > 1) {
    out << o.repeat << " runs, medians above; real-time factor of each run:";
    for (const nlohmann::json& x : factors) out << " " << x.get<double>();
    out << (agree ? "; every run's counters equal the first's\n"
                  : "; THE RUNS' COUNTERS DIFFER (the flow depends on the threads' timing)\n");
  }
  return 0;
}

}  // namespace hemo::apps
