// `hemo validate`: the physical validation cases with their pass/fail figures, as a markdown
// report and CSV series in an output folder.
#include <cmath>
#include <fstream>
#include <ostream>
#include <sstream>

#include "commands.hpp"
#include "hemo/io.hpp"
#include "validation.hpp"

namespace hemo::apps {
namespace {

const char* verdict(bool ok) { return ok ? "pass" : "FAIL"; }

}  // namespace

int validate_command(const ValidateOptions& o, std::ostream& out, std::ostream& err) {
  if (Status s = prepare_output_dir(o.out_dir, o.overwrite); !s) {
    err << "hemo validate: " << s.message() << "\n";
    return 2;
  }
  const std::filesystem::path dir(o.out_dir);
  std::ostringstream md;
  bool all_ok = true;
  md << "# Hemo validation report\n\nSolver: WCSPH (Becker & Teschner 2007); walls are triangle meshes sampled as\n"
        "Akinci et al. (2012) boundary particles, with the collision response as the guarantee.\n\n";

  // Hydrostatic tank.
  const HydrostaticResult hs = run_hydrostatic(0.001f, o.quick ? 10 : 14, o.quick ? 20 : 28, o.quick ? 1.0 : 1.5, 2e-4f, o.threads);
  if (!hs.cost.error.empty()) err << "hydrostatic: " << hs.cost.error << "\n";
  const bool hs_bottom = std::abs(hs.bottom_pressure - hs.rho_g_h) <= 0.02f * hs.rho_g_h;
  const bool hs_rms = hs.profile_rms < 0.03f, hs_speed = hs.max_speed < hs.speed_limit;
  all_ok = all_ok && hs_bottom && hs_rms && hs_speed && hs.cost.error.empty();
  md << "## Hydrostatic tank\n\n" << hs.cost.particles << " particles, H = " << hs.height << " m, " << hs.cost.steps
     << " steps (mean dt " << hs.cost.mean_dt_ms << " ms), " << hs.cost.simulated_s << " s simulated in "
     << hs.cost.wall_s << " s.\n\n| check | goal | measured | |\n|---|---|---|---|\n"
     << "| bottom pressure (Pa) | " << hs.rho_g_h << " +- 2% | " << hs.bottom_pressure << " | " << verdict(hs_bottom) << " |\n"
     << "| pressure profile RMS / rho g H | < 3% | " << 100 * hs.profile_rms << "% | " << verdict(hs_rms) << " |\n"
     << "| max speed (m/s) | < " << hs.speed_limit << " | " << hs.max_speed << " | " << verdict(hs_speed) << " |\n"
     << "| max density error below the top layer | | " << hs.max_density_error << " | |\n\n";
  {
    std::ofstream f(dir / "hydrostatic_profile.csv");
    f << "depth,pressure,exact\n";
    for (std::size_t i = 0; i < hs.depth.size(); ++i)
      f << hs.depth[i] << "," << hs.pressure[i] << "," << 1060.0f * 9.81f * hs.depth[i] << "\n";
  }

  // Dam break at two resolutions.
  md << "## Dam break (Martin & Moyce 1952, square column, a = 5 cm)\n\n"
        "| particles per a | particles | steps | wall (s) | shift | max rel. error (T <= 3) | mean | |\n"
        "|---|---|---|---|---|---|---|---|\n";
  {
    std::ofstream f(dir / "martin_moyce.csv");
    f << "T,Z\n";
    for (const auto& [T, Z] : martin_moyce_square()) f << T << "," << Z << "\n";
  }
  float previous_error = 1e30f;
  for (int per_a : {o.quick ? 12 : 16, o.quick ? 16 : 24}) {
    const DamBreakResult db = run_dam_break(0.05f, per_a, 3, 3.1, o.threads);
    if (!db.cost.error.empty()) err << "dam break: " << db.cost.error << "\n";
    const bool ok = db.cost.error.empty() && db.max_rel_error < 0.10f && std::abs(db.shift) <= 0.2f;
    all_ok = all_ok && ok;
    md << "| " << per_a << " | " << db.cost.particles << " | " << db.cost.steps << " | " << db.cost.wall_s << " | "
       << db.shift << " | " << 100 * db.max_rel_error << "% | " << 100 * db.mean_rel_error << "% | " << verdict(ok) << " |\n";
    std::ofstream f(dir / ("dam_break_" + std::to_string(per_a) + ".csv"));
    f << "T,Z\n";
    for (std::size_t k = 0; k < db.T.size(); ++k) f << db.T[k] << "," << db.Z[k] << "\n";
    if (db.max_rel_error > previous_error) {
      all_ok = false;
      md << "| | | | | | the finer run is not closer | | FAIL |\n";
    }
    previous_error = db.max_rel_error;
  }
  md << "\nSurge fronts per resolution: `dam_break_*.csv` (T, Z), experiment: `martin_moyce.csv`.\n\n";

  // Drop on a tilted plate.
  md << "## Drop on a plate tilted by 30 degrees, 0.5 s\n\n| adhesion | attached | downhill travel (mm) |\n|---|---|---|\n";
  float travel[2] = {0, 0}, attached[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    const TiltedPlateResult tp = run_tilted_plate(k == 0 ? 0.0f : 1.0f, 0.2f, 0.001f, 4, 30.0f, 0.5, o.threads);
    if (!tp.cost.error.empty()) err << "tilted plate: " << tp.cost.error << "\n";
    travel[k] = tp.travelled;
    attached[k] = tp.attached;
    md << "| " << (k == 0 ? "off" : "on") << " | " << 100 * tp.attached << "% | " << 1e3 * tp.travelled << " |\n";
  }
  const bool plate_ok = attached[1] >= 0.9f && travel[1] > 0.0f && travel[0] > travel[1];
  all_ok = all_ok && plate_ok;
  md << "\nGoal: with adhesion the drop stays on (>= 90% attached) and runs down; without it, it slides off faster: "
     << verdict(plate_ok) << ".\n\nPlots (PNG) are not written yet: the CSV series are meant for ParaView or any plotter.\n";

  std::ofstream(dir / "report.md") << md.str();
  out << md.str();
  return all_ok ? 0 : 1;
}

}  // namespace hemo::apps
