// `hemo validate`: the physical validation cases with their pass/fail figures, as a markdown
// report and CSV series in an output folder.
#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "hemo/io.hpp"
#include "plot.hpp"
#include "validation.hpp"

namespace hemo::apps {
namespace {

const char* verdict(bool ok) { return ok ? "pass" : "FAIL"; }

constexpr const char* kCases[] = {"tank", "dam_break", "plate"};
constexpr int kMinPerA = 8, kMaxPerA = 96;

bool runs_case(const ValidateOptions& o, const std::string& name) {
  return o.cases.empty() || std::find(o.cases.begin(), o.cases.end(), name) != o.cases.end();
}

/// A dam break curve's colour: the solver's hue, darker at each finer resolution (q of count),
/// pale for the akinci boundary.
std::array<unsigned char, 3> dam_color(SolverKind k, std::size_t q, std::size_t count, bool akinci) {
  const std::array<float, 3> base = k == SolverKind::Dfsph ? std::array<float, 3>{40, 90, 230}
                                    : k == SolverKind::Pbf ? std::array<float, 3>{230, 130, 0}
                                                           : std::array<float, 3>{0, 150, 0};
  const float dark = count > 1 ? 1.0f - 0.55f * static_cast<float>(q) / static_cast<float>(count - 1) : 1.0f;
  std::array<unsigned char, 3> c{};
  for (int i = 0; i < 3; ++i) {
    float v = base[i] * dark;
    if (akinci) v += 0.5f * (255.0f - v);
    c[i] = static_cast<unsigned char>(std::clamp(v, 0.0f, 255.0f));
  }
  return c;
}

}  // namespace

std::string validate_options_problem(const ValidateOptions& o) {
  for (std::size_t k = 0; k < o.cases.size(); ++k) {
    const std::string& c = o.cases[k];
    if (std::find(std::begin(kCases), std::end(kCases), c) == std::end(kCases)) {
      std::string names;
      for (const char* name : kCases) names += (names.empty() ? "" : ", ") + std::string(name);
      return "unknown case '" + c + "' (" + names + ")";
    }
    if (std::find(o.cases.begin(), o.cases.begin() + static_cast<std::ptrdiff_t>(k), c) != o.cases.begin() + static_cast<std::ptrdiff_t>(k))
      return "case '" + c + "' named twice";
  }
  if (o.dam_resolutions.empty()) return "--dam-resolutions needs at least one resolution";
  for (std::size_t q = 0; q < o.dam_resolutions.size(); ++q) {
    const int n = o.dam_resolutions[q];
    if (n < kMinPerA || n > kMaxPerA)
      return "--dam-resolutions: " + std::to_string(n) + " particles per column width is outside " +
             std::to_string(kMinPerA) + ".." + std::to_string(kMaxPerA);
    if (q > 0 && n <= o.dam_resolutions[q - 1])
      return "--dam-resolutions must increase (" + std::to_string(o.dam_resolutions[q - 1]) + " then " + std::to_string(n) + ")";
  }
  return {};
}

int validate_command(const ValidateOptions& o, std::ostream& out, std::ostream& err) {
  if (const std::string problem = validate_options_problem(o); !problem.empty()) {
    err << "hemo validate: " << problem << "\n";
    return 2;
  }
  if (Status s = prepare_output_dir(o.out_dir, o.overwrite); !s) {
    err << "hemo validate: " << s.message() << "\n";
    return 2;
  }
  const std::filesystem::path dir(o.out_dir);
  ImplicitOverrides implicit{o.dfsph_cfl, o.relaxation, o.max_dt, o.iterations};
  implicit.pairs_at_prediction = !o.pairs_at_start;
  std::ostringstream md;
  bool all_ok = true;
  md << "# Hemo validation report\n\nSolvers: WCSPH (Becker & Teschner 2007), DFSPH (Bender & Koschier 2017) and PBF "
        "(Macklin & Mueller 2013). "
        "Walls and plates are triangle meshes sampled as Akinci et al. (2012) boundary particles; the "
        "collision response stays as the guarantee.\n\n";
  if (!o.cases.empty()) {
    md << "Cases run (`--cases`):";
    for (std::size_t k = 0; k < o.cases.size(); ++k) md << (k ? ", " : " ") << o.cases[k];
    md << "; the others were not run.\n\n";
  }
  if (implicit.any()) {
    std::vector<std::string> changed;
    auto text = [](auto v) {
      std::ostringstream t;
      t << v;
      return t.str();
    };
    if (o.dfsph_cfl > 0.0f) changed.push_back("CFL number " + text(o.dfsph_cfl) + " in every DFSPH and PBF run (`--dfsph-cfl`)");
    if (o.relaxation > 0.0f) changed.push_back("over-relaxation " + text(o.relaxation) + " in every PBF run (`--relaxation`)");
    if (o.max_dt > 0.0f) changed.push_back("steps of at most " + text(o.max_dt) + " s in every DFSPH and PBF run (`--max-dt`)");
    if (o.pairs_at_start) changed.push_back("every PBF run's projections read the pairs listed at the step's start (`--pairs-at-start`)");
    if (o.iterations > 0) changed.push_back("at most " + text(o.iterations) + " density iterations in every DFSPH and PBF run (`--iterations`)");
    md << "Changed from the library's defaults:";
    for (std::size_t k = 0; k < changed.size(); ++k) md << (k ? "; " : " ") << changed[k];
    md << ".\n\n";
  }

  // Hydrostatic tank, both solvers, both boundary models.
  if (runs_case(o, "tank")) {
    md << "## Hydrostatic tank\n\n| solver | boundary | particles | settled (s) | H (m) | steps | mean dt (ms) | wall (s) | bottom p (Pa) | "
          "rho g H (Pa) | profile RMS | max speed (m/s) | median speed (m/s) | limit | above limit | speed goal met in the last fifth | |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n";
    Plot hydro_plot;
    hydro_plot.x_max = 0.0f;
    // One tank: solver k (DFSPH's density solver ds), boundary bm, run for t_end.
    auto tank_row = [&](SolverKind k, BoundaryModel bm, DensitySolver ds, double t_end) {
      const HydrostaticResult hs = run_hydrostatic(k, 0.001f, o.quick ? 10 : 14, o.quick ? 20 : 28, t_end,
                                                   k == SolverKind::Wcsph ? 2e-4f : -1.0f, o.threads, implicit, bm, ds);
      if (!hs.cost.error.empty()) err << "hydrostatic: " << hs.cost.error << "\n";
      const bool ok = hs.cost.error.empty() && std::abs(hs.bottom_pressure - hs.rho_g_h) <= 0.02f * hs.rho_g_h &&
                      hs.profile_rms < 0.03f && hs.max_speed < hs.speed_limit;
      all_ok = all_ok && ok;
      const bool gs = k == SolverKind::Dfsph && ds == DensitySolver::GaussSeidel;
      const std::string solver = std::string(solver_name(k)) + (gs ? " (gauss_seidel)" : "");
      const std::string name = std::string(solver_name(k)) + (gs ? "_gauss_seidel" : "") + "_" + std::string(boundary_model_name(bm));
      md << "| " << solver << " | " << boundary_model_name(bm) << " | " << hs.cost.particles << " | " << t_end
         << " | " << hs.height
         << " | " << hs.cost.steps << " | " << hs.cost.mean_dt_ms << " | " << hs.cost.wall_s << " | " << hs.bottom_pressure
         << " | " << hs.rho_g_h << " | " << 100 * hs.profile_rms << "% | " << hs.max_speed << " | " << hs.median_speed << " | "
         << hs.speed_limit << " | " << hs.above_limit << " of " << hs.cost.particles << " | " << hs.speed_checks_met
         << " of " << hs.speed_checks << " checks | " << verdict(ok) << " |\n";
      PlotSeries pts;
      pts.markers = true;
      const bool akinci = bm == BoundaryModel::Akinci;
      pts.color = k == SolverKind::Wcsph ? (akinci ? std::array<unsigned char, 3>{150, 200, 150} : std::array<unsigned char, 3>{0, 150, 0})
                  : k == SolverKind::Pbf   ? (akinci ? std::array<unsigned char, 3>{240, 190, 120} : std::array<unsigned char, 3>{230, 130, 0})
                  : gs                     ? std::array<unsigned char, 3>{130, 40, 200}
                                           : (akinci ? std::array<unsigned char, 3>{150, 170, 230} : std::array<unsigned char, 3>{0, 70, 220});
      for (std::size_t i = 0; i < hs.depth.size(); i += 3) pts.points.emplace_back(1e3f * hs.depth[i], hs.pressure[i]);
      pts.label = solver + ", " + std::string(boundary_model_name(bm));
      hydro_plot.series.push_back(pts);
      hydro_plot.x_max = std::max(hydro_plot.x_max, 1e3f * hs.height);
      std::ofstream f(dir / ("hydrostatic_" + name + ".csv"));
      f << "depth,pressure,exact\n";
      for (std::size_t i = 0; i < hs.depth.size(); ++i)
        f << hs.depth[i] << "," << hs.pressure[i] << "," << 1060.0f * 9.81f * hs.depth[i] << "\n";
    };
    for (BoundaryModel bm : {BoundaryModel::Akinci, BoundaryModel::Short})
      for (SolverKind k : {SolverKind::Wcsph, SolverKind::Dfsph}) {
        // WCSPH with the short boundary settles slowly but steadily (full size: v_max 3.0 mm/s at
        // 2.5 s, 0.84 at 8 s, 0.34 at 12 s against a limit of 0.69), so at full size it is given
        // the time; the others do not settle at any length tried (README) and keep the short run.
        tank_row(k, bm, DensitySolver::Jacobi, o.quick ? 1.5 : (k == SolverKind::Wcsph && bm == BoundaryModel::Short ? 12.0 : 2.5));
      }
    // DFSPH with the Gauss-Seidel density solver: quiet where Jacobi jitters (full size: median
    // 0.05 mm/s against Jacobi's 1.1). Sampled every 0.5 s from 4.6 s to 11.6 s (driver, 2026-12-24),
    // every particle was below the limit at 10 of 15 instants; at the others bursts of 1-30 particles
    // at 0.7-4 mm/s. 10 s, so that the checks column covers the two seconds after that settling.
    tank_row(SolverKind::Dfsph, BoundaryModel::Short, DensitySolver::GaussSeidel, o.quick ? 1.5 : 10.0);
    // PBF, the real-time solver, at the tanks' default settings (cfl 0.4, steps of at most 2 ms, up
    // to 100 projections per step).
    tank_row(SolverKind::Pbf, BoundaryModel::Short, DensitySolver::Jacobi, o.quick ? 1.5 : 2.5);
    hydro_plot.y_max = 1.5f * 1060.0f * 9.81f * 1e-3f * hydro_plot.x_max;
    PlotSeries exact;
    exact.points = {{0.0f, 0.0f}, {hydro_plot.x_max, 1060.0f * 9.81f * 1e-3f * hydro_plot.x_max}};
    exact.label = "rho g depth";
    hydro_plot.series.push_back(exact);
    hydro_plot.title = "Hydrostatic tank: pressure against depth (every third particle)";
    hydro_plot.x_label = "depth (mm)";
    hydro_plot.y_label = "pressure (Pa)";
    if (Status st = write_plot_png(hydro_plot, dir / "hydrostatic.png"); !st) err << st.message() << "\n";
    md << "\nGoals: bottom pressure within 2% of rho g H, layer-mean profile RMS below 3% of rho g H, speeds below "
          "1e-3 sqrt(g H) at the end (every particle; the checks column: at how many instants 0.1 s apart in the "
          "last fifth of the run every particle was, a tank at rest having bursts of a few particles). Boundary models (FluidSettings::boundary_model): akinci, one layer of samples with the fluid's "
          "kernel; short, samples 0.4 spacings apart with half the kernel support, calibrated to the fluid a wall "
          "replaces.\n\n![pressure against depth](hydrostatic.png)\n\n*Pressure (Pa) against depth (mm): every "
          "third particle, WCSPH green, DFSPH blue (its Gauss-Seidel density solver violet), PBF orange (pale: akinci, dark: short); black line rho g depth.*\n\n";
  }

  // Dam break: the implicit solvers at each resolution, WCSPH at the first beside them for the wall time.
  if (runs_case(o, "dam_break")) {
    md << "## Dam break (Martin & Moyce 1952, square column, a = 5 cm, 6 particles deep between side walls)\n\n"
          "The column is settled behind a gate first (30 PBF steps of 2 ms with the velocities set to zero after each, "
          "the same start for every solver), then released at T = 0.\n\n"
          "| solver | boundary | particles per a | particles | steps | mean dt (ms) | wall (s) | shift | max rel. error (T <= 3) | mean | |\n"
          "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n";
    {
      std::ofstream f(dir / "martin_moyce.csv");
      f << "T,Z\n";
      for (const auto& [T, Z] : martin_moyce_square()) f << T << "," << Z << "\n";
    }
    Plot dam_plot{.width = 720, .height = 480, .x_min = 0.0f, .x_max = 3.2f, .y_min = 1.0f, .y_max = 5.0f,
                  .title = "Dam break: surge front against Martin & Moyce 1952",
                  .x_label = "T = t sqrt(g / a), each run shifted by its best shift", .y_label = "Z = x / a", .series = {}};
    PlotSeries experiment;
    experiment.markers = true;
    experiment.label = "Martin & Moyce 1952";
    // Each run's error against the experiment, point by point: how close, at a glance (its range
    // is set from the errors below).
    Plot error_plot{.width = 720, .height = 480, .x_min = 0.0f, .x_max = 3.2f, .y_min = -20.0f, .y_max = 30.0f,
                    .title = "Dam break: error of the surge front against Martin & Moyce 1952",
                    .x_label = "T = t sqrt(g / a) of the experiment's points",
                    .y_label = "(Z - Z_experiment) / Z_experiment (%)", .series = {}};
    for (const auto& [T, Z] : martin_moyce_square()) experiment.points.emplace_back(T, Z);
    struct DamRun {
      SolverKind solver;
      int per_a;
      std::size_t q;  // index among the resolutions
    };
    std::vector<DamRun> runs;
    const std::size_t nres = o.dam_resolutions.size();
    for (std::size_t q = 0; q < nres; ++q) runs.push_back({SolverKind::Dfsph, o.dam_resolutions[q], q});
    runs.push_back({SolverKind::Wcsph, o.dam_resolutions[0], 0});
    for (std::size_t q = 0; q < nres; ++q) runs.push_back({SolverKind::Pbf, o.dam_resolutions[q], q});
    for (BoundaryModel bm : {BoundaryModel::Akinci, BoundaryModel::Short}) {
      float previous_error = 1e30f, previous_pbf_error = 1e30f;
      for (const auto& [k, per_a, q] : runs) {
        const DamBreakResult db = run_dam_break(k, 0.05f, per_a, 6, 3.1, o.threads, implicit, bm);
        if (!db.cost.error.empty()) err << "dam break: " << db.cost.error << "\n";
        const bool within = db.cost.error.empty() && db.max_rel_error < 0.10f && std::abs(db.shift) <= 0.2f + 1e-6f;
        bool closer = true;
        if (k != SolverKind::Wcsph) {  // the implicit solvers run at every resolution: each finer one closer
          float& previous = k == SolverKind::Dfsph ? previous_error : previous_pbf_error;
          closer = db.max_rel_error < previous;
          previous = db.max_rel_error;
        }
        const bool ok = within && closer;
        all_ok = all_ok && ok;
        md << "| " << solver_name(k) << " | " << boundary_model_name(bm) << " | " << per_a << " | " << db.cost.particles << " | " << db.cost.steps << " | "
           << db.cost.mean_dt_ms << " | " << db.cost.wall_s << " | " << db.shift << " | " << 100 * db.max_rel_error
           << "% | " << 100 * db.mean_rel_error << "% | " << verdict(ok) << (within && !closer ? " (finer not closer)" : "") << " |\n";
        std::ofstream f(dir / ("dam_break_" + std::string(solver_name(k)) + "_" + std::string(boundary_model_name(bm)) + "_" +
                               std::to_string(per_a) + ".csv"));
        f << "T,Z\n";
        for (std::size_t i = 0; i < db.T.size(); ++i) f << db.T[i] << "," << db.Z[i] << "\n";
        PlotSeries curve;
        curve.color = dam_color(k, q, k == SolverKind::Wcsph ? 1 : nres, bm == BoundaryModel::Akinci);
        curve.label = std::string(solver_name(k)) + ", " + std::string(boundary_model_name(bm)) + ", " +
                      std::to_string(per_a) + " per a";
        for (std::size_t i = 0; i < db.T.size(); ++i)
          if (db.T[i] + db.shift <= dam_plot.x_max) curve.points.emplace_back(db.T[i] + db.shift, std::min(db.Z[i], dam_plot.y_max));
        dam_plot.series.push_back(curve);
        PlotSeries off = curve;  // its error at the experiment's points, in percent
        off.points.clear();
        for (const auto& [T, e] : db.errors) off.points.emplace_back(T, 100.0f * e);
        error_plot.series.push_back(off);
      }
    }
    dam_plot.series.push_back(experiment);
    if (Status st = write_plot_png(dam_plot, dir / "dam_break.png"); !st) err << st.message() << "\n";
    // The narrowest of three ranges (ticks every 10, 20, 50%) that holds every run's errors; a
    // run off even the widest is drawn along its edge.
    float lo = 0.0f, hi = 0.0f;
    for (const PlotSeries& e : error_plot.series)
      for (const auto& pt : e.points) lo = std::min(lo, pt.second), hi = std::max(hi, pt.second);
    for (const auto& [a, b] : {std::pair{-20.0f, 30.0f}, std::pair{-40.0f, 60.0f}, std::pair{-100.0f, 150.0f}}) {
      error_plot.y_min = a, error_plot.y_max = b;
      if (lo >= a && hi <= b) break;
    }
    for (PlotSeries& e : error_plot.series)
      for (auto& pt : e.points) pt.second = std::clamp(pt.second, error_plot.y_min, error_plot.y_max);
    for (float bound : {-10.0f, 10.0f}) {  // the goal's band
      PlotSeries b;
      b.points = {{0.0f, bound}, {error_plot.x_max, bound}};
      b.thickness = 1;
      if (bound > 0.0f) b.label = "goal: within 10%";
      error_plot.series.push_back(b);
    }
    if (Status st = write_plot_png(error_plot, dir / "dam_break_error.png"); !st) err << st.message() << "\n";
    md << "\nGoal: within 10% of the experiment for T <= 3 after a time shift of at most 0.2, each finer run closer "
          "than the one before it (`--dam-resolutions` sets the resolutions). "
          "Surge fronts: `dam_break_*.csv` (T, Z); experiment: `martin_moyce.csv`.\n\n![surge front](dam_break.png)\n\n"
          "![error of the surge front](dam_break_error.png)\n\n"
          "*Surge front Z = x / a against T = t sqrt(g / a), each run shifted by its best shift: DFSPH blue, WCSPH "
          "green, PBF orange, darker at each finer resolution (pale: akinci boundary, strong: short); dots: Martin "
          "& Moyce 1952. Second plot: each run's relative error at the experiment's points (the error the "
          "table's columns summarise), the goal's band at +-10%.*\n\n";
  }

  // Drop on a tilted plate, films on the underside, shear-thinning blood.
  if (runs_case(o, "plate")) {
    md << "## Drop on a plate tilted by 30 degrees, 0.5 s (DFSPH, surface tension 0.2, akinci boundary)\n\n"
          "| adhesion | attached | downhill travel (mm) |\n|---|---:|---:|\n";
    // Runs a plate case on the command's threads; a run that stopped early is reported.
    auto plate = [&](TiltedPlateCase c, const char* what) {
      c.threads = o.threads;
      c.implicit = implicit;
      const TiltedPlateResult tp = run_tilted_plate(c);
      if (!tp.cost.error.empty()) err << what << ": " << tp.cost.error << "\n";
      return tp;
    };
    float travel[2] = {0, 0}, attached[2] = {0, 0};
    for (int k = 0; k < 2; ++k) {
      TiltedPlateCase c;
      c.adhesion = k == 0 ? 0.0f : 5.0f;
      c.surface_tension = 0.2f;
      const TiltedPlateResult tp = plate(c, "tilted plate");
      travel[k] = tp.travelled;
      attached[k] = tp.attached;
      md << "| " << (k == 0 ? "off" : "5") << " | " << 100 * tp.attached << "% | " << 1e3 * tp.travelled << " |\n";
    }
    const bool plate_ok = attached[1] >= 0.9f && travel[1] > 0.004f && travel[0] > 2.0f * travel[1];
    all_ok = all_ok && plate_ok;
    md << "\nGoal: with adhesion the drop stays on (>= 90% attached) and runs down; without it, it slides faster: "
       << verdict(plate_ok) << ".\n";

    // A film on the underside: under an overhang (135 degrees) it should run along it, under a
    // horizontal plate (180) hang, with adhesion; without adhesion fall.
    md << "\n## Film (one particle thick) on the underside of a plate, 0.5 s (DFSPH, surface tension 0.2, akinci boundary)\n\n"
          "| plate | adhesion | attached | travel along the plate (mm) |\n|---|---|---:|---:|\n";
    bool underside_ok = true;
    for (float angle : {135.0f, 180.0f}) {
      float hanging[2] = {0, 0}, along = 0;
      for (int k = 0; k < 2; ++k) {
        TiltedPlateCase c;
        c.angle_deg = angle;
        c.film_layers = 1;
        c.adhesion = k == 0 ? 0.0f : 5.0f;
        c.surface_tension = 0.2f;
        const TiltedPlateResult tp = plate(c, "underside film");
        hanging[k] = tp.attached;
        if (k == 1) along = tp.travelled;
        md << "| " << angle << " deg | " << (k == 0 ? "off" : "5") << " | " << 100 * tp.attached << "% | "
           << (k == 0 ? std::string("(fell)") : std::to_string(1e3 * tp.travelled)) << " |\n";
      }
      underside_ok = underside_ok && hanging[1] >= 0.9f && hanging[0] < 0.1f && (angle > 170.0f || along > 0.004f);
    }
    all_ok = all_ok && underside_ok;
    md << "\nGoal: with adhesion the film clings (>= 90% attached) and runs along the overhang; without it, it "
          "falls: "
       << verdict(underside_ok)
       << ". (A film two particles thick keeps only its first layer: 40% attached under the horizontal plate.)\n";

    // Shear-thinning blood on the same plate.
    md << "\n## Shear-thinning blood: Carreau (Cho & Kensey 1991) against 3.5 mPa s, same plate, 0.25 s, "
          "no adhesion, no numerical viscosity\n\n| viscosity | downhill travel (mm) |\n|---|---:|\n";
    float slide[2] = {0, 0};
    for (int k = 0; k < 2; ++k) {
      TiltedPlateCase c;
      c.surface_tension = 0.2f;
      c.t_end = 0.25;
      c.numerical_viscosity = 0.0f;
      c.viscosity = k == 0 ? ViscosityModel::Newtonian : ViscosityModel::Carreau;
      const TiltedPlateResult tp = plate(c, "carreau plate");
      slide[k] = tp.travelled;
      md << "| " << (k == 0 ? "Newtonian 3.5 mPa s" : "Carreau") << " | " << 1e3 * tp.travelled << " |\n";
    }
    const bool carreau_ok = slide[0] > 0.01f && slide[1] > 0.0f && slide[1] < 0.8f * slide[0];
    all_ok = all_ok && carreau_ok;
    md << "\nGoal: slow blood is thicker (56 mPa s at rest), so the Carreau drop travels less than 0.8x as far: "
       << verdict(carreau_ok) << ".\n";
  }

  std::ofstream(dir / "report.md") << md.str();
  out << md.str();
  return all_ok ? 0 : 1;
}

}  // namespace hemo::apps
