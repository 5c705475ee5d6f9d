#pragma once
/// The physical validation cases, defined once: the test suite runs them small, `hemo validate`
/// runs them at two resolutions and writes the report.
#include <string>
#include <utility>
#include <vector>

#include "hemo/simulation.hpp"

namespace hemo::apps {

/// Floor and four walls of the box [lo, hi] (no lid), each face split into quads of at most
/// `tile` (0: one quad per face, 10 triangles). Small tiles let the boundary place samples only
/// on the tiles near the fluid.
SurfaceMesh open_box(const Vec3f& lo, const Vec3f& hi, float tile = 0.0f);
/// How many triangles open_box(lo, hi, tile) makes (as a double: absurd tiles do not overflow).
double open_box_triangles(const Vec3f& lo, const Vec3f& hi, float tile);
/// What `hemo validate --dfsph-cfl / --relaxation / --max-dt / --iterations` change in the
/// implicit solvers' runs (0: the library's default). WCSPH keeps its own time step; the
/// relaxation is PBF's.
struct ImplicitOverrides {
  float cfl = 0.0f;            ///< > 0: FluidSettings::cfl of a DFSPH or PBF run
  float relaxation = 0.0f;     ///< > 0: FluidSettings::relaxation of a PBF run
  float max_time_step = 0.0f;  ///< > 0: FluidSettings::max_time_step of a DFSPH or PBF run
  int max_iterations = 0;      ///< > 0: FluidSettings::max_iterations of a DFSPH or PBF run
  bool projection_rescue = true;  ///< FluidSettings::projection_rescue of a PBF run
  bool pairs_at_prediction = true;  ///< FluidSettings::pairs_at_prediction of a PBF run
  bool any() const {
    return cfl > 0.0f || relaxation > 0.0f || max_time_step > 0.0f || max_iterations > 0 || !pairs_at_prediction;
  }
};
/// The real-time benchmark's PBF settings (set_realtime_pbf) as overrides: cfl 4, steps of at
/// most 1/240 s, at most 4 projections, relaxation 1.2, the pairs listed at the step's start.
ImplicitOverrides realtime_pbf_overrides();

/// Blood (the settings' defaults) of particle radius r in the box [lo, hi] whose walls are tissue
/// (an open_box, as SPH boundary; no friction): the settings of the tank and the dam break.
SimulationSettings tank_settings(SolverKind solver, float r, const Vec3f& lo, const Vec3f& hi, int threads,
                                 ImplicitOverrides implicit = {}, BoundaryModel boundary = BoundaryModel::Akinci);

struct RunCost {
  std::size_t particles = 0;
  int steps = 0;
  double wall_s = 0.0;      ///< wall time of the simulation loop
  double simulated_s = 0.0;
  double mean_dt_ms = 0.0;
  double mean_pressure_iterations = 0.0;  ///< DFSPH density solver, per step
  float max_density_error = 0.0f;         ///< DFSPH: largest mean compression a solve ended with
  float max_speed = 0.0f;                 ///< fastest particle after any step (m/s)
  int pair_relistings = 0;                ///< PBF: StepStats::pair_relistings summed
  std::string error;                      ///< why the run stopped early; empty if it ran to the end
};

/// Hydrostatic tank: a column nx x nx x nz particles at rest in an open box, settled for t_end.
struct HydrostaticResult {
  RunCost cost;
  float height = 0.0f;           ///< fluid height H (m) from the fluid volume
  float rho_g_h = 0.0f;          ///< expected bottom pressure (Pa)
  float bottom_pressure = 0.0f;  ///< least-squares line of p(z) in the probe region, at the floor (Pa)
  float profile_rms = 0.0f;      ///< RMS over layers (one spacing thick) of mean p - rho g (H - z), / rho g H
  float max_speed = 0.0f;        ///< at the end (m/s)
  float median_speed = 0.0f;     ///< at the end (m/s): how quiet the bulk is beside its fastest particle
  float speed_limit = 0.0f;      ///< 1e-3 sqrt(g H)
  std::size_t above_limit = 0;   ///< particles faster than speed_limit at the end
  /// The speed goal checked at instants 0.1 s apart over the last fifth of the run (the pressure
  /// gauge's window), against the end's speed_limit: at how many every particle was slower (a
  /// tank at rest has bursts of a few particles, so one instant is a draw).
  int speed_checks = 0, speed_checks_met = 0;
  float max_density_error = 0.0f;///< largest |rho / rho0 - 1| at the end, below the top layer
  std::vector<float> depth, pressure;  ///< per probed particle (farther than h from the side walls)
};
/// numerical_viscosity (m^2/s) damps the settling. implicit: see ImplicitOverrides (run_dam_break
/// and TiltedPlateCase take it the same way).
HydrostaticResult run_hydrostatic(SolverKind solver, float particle_radius, int nx, int nz, double t_end, float numerical_viscosity,
                                  int threads = 0, ImplicitOverrides implicit = {}, BoundaryModel boundary = BoundaryModel::Akinci,
                                  DensitySolver density_solver = DensitySolver::Jacobi);

/// Dam break of a square column a x a (Martin & Moyce 1952, n^2 = 1) in a tank 6a long, a thin
/// slab of `depth_layers` particles between side walls. Surge front Z = x_front / a against
/// T = t sqrt(g / a).
struct DamBreakResult {
  RunCost cost;
  float a = 0.0f;
  std::vector<float> T, Z;   ///< simulated front, sampled every ~0.02 in T
  float shift = 0.0f;        ///< time shift (in T) applied to the simulation, |shift| <= 0.2
  float max_rel_error = 0.0f;///< over the experiment's points with T <= 3, after the shift
  float mean_rel_error = 0.0f;
  /// (T, (Z_sim - Z) / Z) at each of the experiment's points with T <= 3, after the shift.
  std::vector<std::pair<float, float>> errors;
};
/// The experiment: (T, Z) of Martin & Moyce 1952, square column.
const std::vector<std::pair<float, float>>& martin_moyce_square();
/// How the column starts. Settled: at rest, settled behind a gate (as the experiment's column
/// stood behind its diaphragm), the same positions for every solver. Lattice: on the lattice of
/// spacing d one spacing from the walls, as placed: next to akinci walls its wall layers start
/// 5-16% compressed (a test of how a solver copes with a compressed start).
enum class DamBreakStart { Settled, Lattice };
/// wall_tile > 0: the tank's faces split into quads of at most that size (finer boundary sampling
/// than one quad per face; see open_box).
DamBreakResult run_dam_break(SolverKind solver, float a, int particles_per_a, int depth_layers, double T_end, int threads = 0,
                              ImplicitOverrides implicit = {}, BoundaryModel boundary = BoundaryModel::Akinci, float wall_tile = 0.0f,
                              DensitySolver density_solver = DensitySolver::Jacobi, DamBreakStart start = DamBreakStart::Settled);

/// A drop on a plate tilted by angle_deg: how far it runs down and how much of it stays on.
struct TiltedPlateResult {
  RunCost cost;
  float travelled = 0.0f;       ///< downhill travel of the drop's centroid (m) after t_end
  float attached = 0.0f;        ///< fraction of particles within the support h of the plate
  float mean_speed = 0.0f;      ///< downhill centroid speed over the run (m/s)
};
/// A drop on a plate tilted by angle_deg, released at rest near its upper end.
struct TiltedPlateCase {
  SolverKind solver = SolverKind::Dfsph;
  float adhesion = 0.0f;
  float surface_tension = 0.0f;
  float particle_radius = 0.001f;
  int drop_radius_particles = 4;
  float angle_deg = 30.0f;
  double t_end = 0.5;
  int threads = 0;
  ViscosityModel viscosity = ViscosityModel::Newtonian;
  float numerical_viscosity = -1.0f;  ///< FluidSettings::numerical_viscosity (< 0: automatic)
  /// > 0: instead of a drop, a square film this many particles thick and 2 * drop radius wide.
  int film_layers = 0;
  ImplicitOverrides implicit;  ///< the validate command's CFL number and relaxation
  BoundaryModel boundary = BoundaryModel::Akinci;  ///< the plate's (adhesion is tuned for akinci)
};
TiltedPlateResult run_tilted_plate(const TiltedPlateCase& c);

}  // namespace hemo::apps
