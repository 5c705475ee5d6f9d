#pragma once
/// SPH blood: a weakly compressible solver (WCSPH, Becker & Teschner 2007) and two implicit
/// incompressible ones (DFSPH, Bender & Koschier 2015/2017; Position Based Fluids, Macklin &
/// Mueller 2013), behind one interface.
///
/// One step: NNPS grid over the particles (the particle set is reordered into cell order, so
/// sorted index == particle index for the rest of the step and for the collision detector that
/// reuses the grid), neighbour lists, optional tissue boundary samples found through the same grid
/// (Akinci et al. 2012), density by summation, pressure, non-pressure accelerations (viscosity,
/// boundary friction, surface tension and adhesion after Akinci et al. 2013, gravity), then the
/// time integration and the optional box domain.
/// Results do not depend on the thread count: every sum runs over neighbours in grid order.
#include <cstddef>
#include <array>
#include <memory>
#include <string_view>

#include "hemo/boundary.hpp"
#include "hemo/grid.hpp"
#include "hemo/kernels.hpp"
#include "hemo/neighbors.hpp"
#include "hemo/particles.hpp"
#include "hemo/status.hpp"
#include "hemo/types.hpp"

namespace hemo {

/// Largest extent of BoxDomain::box along an axis (m) that FluidSettings::validate accepts.
inline constexpr float kMaxDomainSize = 1e4f;

/// An axis-aligned container. Particles are kept at least one particle radius inside it. It is a
/// last guard, not an SPH boundary: blood resting on its walls alone is clamped there, and DFSPH
/// at CFL 1-4 blew up on its floor within 0.25 s (a collapsing column; PBF threw particles at
/// 54-153 m/s), where both were stable at CFL 0.4. Where blood lands, put tissue (a tray or the
/// walls as a mesh, tissue_boundary on), as the shipped scenes and the README's example do.
struct BoxDomain {
  bool enabled = false;
  Aabb box;                 ///< inner walls (m), at most kMaxDomainSize along each axis
  float restitution = 0.0f; ///< normal velocity kept after hitting a wall, 0..1
  float friction = 0.0f;    ///< Coulomb coefficient on the tangential velocity, >= 0
};

enum class SolverKind : std::uint8_t {
  Wcsph,  ///< weakly compressible, Tait equation of state; time step limited by the speed of sound
  Dfsph,  ///< divergence-free SPH: implicit density and divergence solvers, CFL time step
  Pbf,    ///< position based fluids: density constraints projected on the positions, CFL time step
};
std::string_view solver_name(SolverKind kind);
/// "wcsph", "dfsph" or "pbf"; false for anything else.
bool parse_solver(std::string_view name, SolverKind& out);

/// How the dynamic viscosity depends on the flow.
enum class ViscosityModel : std::uint8_t {
  Newtonian,  ///< FluidSettings::dynamic_viscosity everywhere
  Carreau,    ///< shear-thinning: mu = mu_inf + (mu0 - mu_inf) (1 + (lambda gamma_dot)^2)^((n - 1) / 2)
};
std::string_view viscosity_model_name(ViscosityModel model);
/// "newtonian" or "carreau"; false for anything else.
bool parse_viscosity_model(std::string_view name, ViscosityModel& out);

/// How tissue boundary samples enter the density and pressure (boundary.hpp).
enum class BoundaryModel : std::uint8_t {
  Akinci,  ///< one layer of samples a spacing apart with the fluid's kernel (Akinci et al. 2012)
  Short,   ///< samples 0.4 spacings apart, kernel of half the support, strength calibrated to the
           ///< fluid a wall replaces: near-hydrostatic pressure at walls, 1.4-2.3x the step's cost
};
std::string_view boundary_model_name(BoundaryModel model);
/// How DFSPH's density solver iterates (FluidSettings::density_solver).
enum class DensitySolver : std::uint8_t {
  Jacobi,       ///< every particle's correction from the same velocities, in parallel (Bender & Koschier)
  GaussSeidel,  ///< projected Gauss-Seidel: particle by particle, each correction applied at once
                ///< to it and its neighbours, the step's pressure kept >= 0; serial. Jacobi runs
                ///< use it too for a step that starts with a particle inside the fluid over
                ///< 20% compressed.
};
std::string_view density_solver_name(DensitySolver solver);
bool parse_density_solver(std::string_view name, DensitySolver& out);
/// "akinci" or "short"; false for anything else.
bool parse_boundary_model(std::string_view name, BoundaryModel& out);

/// Carreau model; the defaults are Cho & Kensey's (1991) fit for human blood.
struct CarreauParameters {
  float mu0 = 0.056f;       ///< Pa s, viscosity at zero shear
  float mu_inf = 0.00345f;  ///< Pa s, viscosity at infinite shear
  float lambda = 3.313f;    ///< s, relaxation time
  float n = 0.3568f;        ///< power index (< 1: shear-thinning)
  /// Viscosity (Pa s) at shear rate gamma_dot (1/s).
  float viscosity(float gamma_dot) const;
};

struct FluidSettings {
  SolverKind solver = SolverKind::Wcsph;
  float particle_radius = 0.001f;     ///< r (m); spacing d = 2r
  float support_factor = 4.0f;        ///< kernel support h = support_factor * r
  float rest_density = 1060.0f;       ///< kg/m^3 (blood)
  float dynamic_viscosity = 3.5e-3f;  ///< Pa s (blood at high shear), Morris et al. 1997 Laplacian
  ViscosityModel viscosity_model = ViscosityModel::Newtonian;
  CarreauParameters carreau;          ///< used by ViscosityModel::Carreau instead of dynamic_viscosity
  float artificial_viscosity = 0.02f; ///< Monaghan alpha, numerical stabiliser of WCSPH
  float xsph = 0.0f;                  ///< XSPH velocity smoothing epsilon, 0..1
  float speed_of_sound = 0.0f;        ///< m/s; 0 = 10 sqrt(2 |g| H), H = domain or fluid height
  float tait_exponent = 7.0f;
  Vec3f gravity{0.0f, 0.0f, -9.81f};  ///< m/s^2
  float cfl = 0.4f;                   ///< WCSPH: dt <= cfl d / (c + v_max), cfl <= 1; DFSPH, PBF: dt <= cfl d / v_max, cfl <= 4
  float max_time_step = 0.002f;       ///< s
  // Implicit solvers (DFSPH, PBF; PBF's iterations project positions, its error is the mean
  // compression after the last projection).
  float density_tolerance = 0.001f;    ///< stop when the mean compression is below this (0.1%)
  float divergence_tolerance = 0.001f; ///< stop when the mean density change per step is below this
  int max_iterations = 100;            ///< cap of each solver
  /// PBF: over-relaxation w of each Jacobi projection (every lambda scaled by w; 1 = plain
  /// Jacobi), 0 < w < 2. Successive over-relaxation as in Macklin et al. 2014 (section 4.2): the
  /// same constraints and stopping test, reached in fewer projections.
  float relaxation = 1.0f;
  /// PBF: a step that ends its max_iterations with the mean compression above 5 tolerances
  /// projects on to 2 tolerances (at most 100 projections in all), so that a cap set for speed
  /// (the real-time setting's 4) does not let a pool build up compression and boil; false keeps
  /// the cap hard. A film never triggers it (see pbf.cpp).
  bool projection_rescue = true;
  /// PBF: the projections read the fluid pairs within h at the predicted positions (Macklin &
  /// Muller 2013), listed on a grid of their own each step; false: the pairs listed at the
  /// step's start, which the forces read too (no second grid: -15% step time in the real-time
  /// pour, `set_realtime_pbf`), but which miss the pairs that come within h during the step
  /// (blood landing on blood: a few particles a step end it 1.2-1.9 rest densities compressed).
  bool pairs_at_prediction = true;
  /// jacobi (parallel) or gauss_seidel (serial; converges on deep columns, where Jacobi's noise
  /// keeps a tank at rest from settling: see the README's tank rows).
  DensitySolver density_solver = DensitySolver::Jacobi;
  /// Kinematic viscosity (m^2/s) added to the physical one in the Laplacian to damp particle
  /// noise; < 0: automatic (0 for WCSPH, which has artificial_viscosity; 0.1 h sqrt(|g| h) for
  /// DFSPH and PBF).
  float numerical_viscosity = -1.0f;
  // Tissue boundary and blood on tissue.
  /// Dynamic viscosity (Pa s) between blood and boundary samples (tissue friction); < 0: the
  /// fluid's own (physical + numerical).
  float boundary_viscosity = -1.0f;
  float surface_tension = 0.0f;  ///< Akinci et al. 2013 gamma (cohesion + curvature), >= 0
  float adhesion = 0.0f;         ///< Akinci et al. 2013 beta (blood-tissue adhesion), >= 0
  BoundaryModel boundary_model = BoundaryModel::Akinci;
  float boundary_spacing = 0.0f; ///< spacing of boundary samples on the tissue (m); 0 = the model's (akinci: the particle spacing; short: 0.4 of it)
  BoxDomain domain;
  /// Particles leaving this box are removed (a sink); empty box = no removal.
  Aabb kill_box;
  int threads = 0;                    ///< OpenMP threads, 0 = default

  float spacing() const { return 2.0f * particle_radius; }
  float support() const { return support_factor * particle_radius; }
  float particle_mass() const { return rest_density * spacing() * spacing() * spacing(); }
  float effective_numerical_viscosity() const;
  /// boundary_spacing, or if 0 the boundary model's.
  float effective_boundary_spacing() const;
  /// boundary_viscosity, or if < 0 the fluid's own: dynamic_viscosity (Carreau: each particle's)
  /// plus the numerical one.
  float effective_boundary_viscosity(float particle_viscosity) const;
  /// The largest dynamic viscosity the model can give (Pa s): for the time-step bound.
  float max_dynamic_viscosity() const;
  /// Checks ranges and finiteness; the message names the offending setting.
  Status validate() const;
};

/// Which bound set a step's length (StepStats::limited_by): what to change for longer steps.
enum class StepLimit : std::uint8_t {
  MaxTimeStep,  ///< FluidSettings::max_time_step
  Viscous,      ///< the explicit viscosity's stability: 0.125 h^2 / nu, 1 / max_i sum_j c_ij
  Speed,        ///< CFL on the fastest particle: WCSPH cfl d / (c + v_max), DFSPH cfl d / v_max
  Force,        ///< body accelerations a: WCSPH and PBF 0.25 sqrt(h / a), DFSPH 0.1 sqrt(h / a)
  Caller,       ///< the caller's max_dt (the end of a frame, a host's own bound)
  Tissue,       ///< Simulation::advance: tissue vertices move at most max_tissue_motion radii per step
};
inline constexpr int kStepLimits = 6;
/// "max_time_step", "viscous", "speed", "force", "caller", "tissue".
const char* step_limit_name(StepLimit limit);

/// Ok for a step length the solvers can take (positive and finite); else an error naming `who`.
Status check_step_length(const char* who, float max_dt);

/// Timings (ms) and counters of one step; flags instead of silence when something went wrong.
struct StepStats {
  float dt = 0.0f;
  float max_speed = 0.0f;                ///< m/s after the step
  std::size_t removed_out_of_domain = 0; ///< left the kill box
  std::size_t removed_non_finite = 0;    ///< NaN/inf positions or velocities (should be 0)
  // Implicit solver: iterations and the mean error they reached (density: relative compression;
  // divergence: relative density change over the step).
  int pressure_iterations = 0, divergence_iterations = 0;
  float density_error = 0.0f, divergence_error = 0.0f;
  /// The largest compression rho / rho0 - 1 of one particle (its listed fluid and boundary pairs)
  /// that the step's density solve ended with (DFSPH: the predicted one), beside the mean in
  /// density_error, which hides a few particles far over the tolerance.
  float max_compression = 0.0f;
  /// Jacobi steps whose density solve went to the Gauss-Seidel sweeps because some particle
  /// inside the fluid started them compressed by over 20% (see dfsph.cpp).
  int gauss_seidel_rescues = 0;
  /// DFSPH steps whose divergence solve ran away (its mean error over ten times the start's: a
  /// fast squeeze of densely packed particles) and was undone (see dfsph.cpp).
  int divergence_runaways = 0;
  /// PBF steps that went past their projection cap because it left the fluid over five times the
  /// tolerance compressed (FluidSettings::projection_rescue).
  int projection_rescues = 0;
  /// PBF: times a long solve listed its fluid pairs again at the projected positions (pbf.cpp,
  /// kRelistFrom: past four projections, once some particle is h / 10 from where it was listed).
  int pair_relistings = 0;
  /// Steps by the bound that set their length (one entry per step; summed by accumulate).
  std::array<int, kStepLimits> limited_by{};
  BoundaryStats boundary;
  double grid_ms = 0, neighbor_ms = 0, density_ms = 0, force_ms = 0, pressure_ms = 0, integrate_ms = 0;
  double total_ms() const {
    return grid_ms + neighbor_ms + boundary.ms + density_ms + force_ms + pressure_ms + integrate_ms;
  }
};

/// What every solver does; the two solvers differ in how pressure is found.
class FluidSolver {
 public:
  /// settings must have passed validate().
  explicit FluidSolver(const FluidSettings& settings);
  virtual ~FluidSolver() = default;
  /// The solver that settings.solver names.
  static std::unique_ptr<FluidSolver> create(const FluidSettings& settings);

  const FluidSettings& settings() const { return settings_; }
  const CubicSplineKernel& kernel() const { return kernel_; }
  /// Kernel and strength of the boundary samples' density and pressure terms (boundary.hpp):
  /// Akinci: the fluid's kernel and 1; short: support h / 2 and boundary_strength(kernel, that, r).
  const CubicSplineKernel& boundary_kernel() const { return boundary_kernel_; }
  float boundary_strength() const { return boundary_strength_; }

  /// Grid, neighbours (and boundary neighbours, if a boundary is given: it must have been placed
  /// for this step and stay alive until integrate), density, and the accelerations known before
  /// the time step. Reorders the particle set into grid order. Fails with a message, before
  /// anything is reordered, for a particle with a non-finite velocity or a mass that is not finite
  /// and positive, and if the grid cannot be built (non-finite or far-out-of-range positions).
  virtual Status compute_forces(ParticleSet& particles, StepStats& stats, BoundarySamples* boundary = nullptr) = 0;
  /// Largest stable time step for the state left by compute_forces.
  float stable_time_step(const ParticleSet& particles) const {
    StepLimit limit;
    return stable_time_step(particles, limit);
  }
  /// The same, and which bound gave it.
  virtual float stable_time_step(const ParticleSet& particles, StepLimit& limit) const = 0;
  /// Advances velocities and positions by dt (the implicit solver corrects the density here),
  /// then the box domain and sinks. Stores the start-of-step positions in the Prev fields.
  /// dt must be positive and finite (step() checks it; check_step_length).
  virtual void integrate(ParticleSet& particles, float dt, StepStats& stats) = 0;

  /// Drops the particles that integrate flagged (non-finite, outside the kill box). Indices of
  /// the grid are stale afterwards; call it after anything that reads the grid (collision).
  std::size_t remove_flagged_particles(ParticleSet& particles);
  /// compute_forces + integrate + remove_flagged_particles with dt = min(stable, max_dt); max_dt
  /// must be positive and finite (else an error, nothing changed).
  Status step(ParticleSet& particles, float max_dt, StepStats& stats, BoundarySamples* boundary = nullptr);

  /// The NNPS grid of the last compute_forces (bins the start-of-step positions).
  const UniformGrid& grid() const { return grid_; }
  const NeighborList& neighbors() const { return neighbors_; }
  /// Cell length of the NNPS grid (default: the support h). The neighbour search then scans as
  /// many cells as cover h. Used by the `paper` detector's literal setting, whose grid then spans
  /// the fluid's min/max exactly; the default grid's origin lies on the lattice of h
  /// (GridSettings::lattice_origin), so that consecutive steps share cells.
  void set_grid_cell_size(float cell) { grid_cell_ = cell > 0.0f ? cell : kernel_.support(); }
  float grid_cell_size() const { return grid_cell_; }

 protected:
  /// Grid, reorder, neighbour lists, boundary binding.
  Status build_neighborhoods(ParticleSet& ps, BoundarySamples* boundary, StepStats& stats);
  /// rho_i = sum_j m_j W_ij + sum_b rho0 s V_b W_b(x_i - x_b) (including i itself). With
  /// store_gradients, also a factor per pair for compute_non_pressure: the kernel gradient's, or
  /// where it sums the viscosity in lanes (viscosity_in_lanes), the viscosity's whole pair
  /// factor (pair_gradient_ then holds m_j g r^2 / (r^2 + eps), boundary_pair_gradient_
  /// V_b g r^2 / (r^2 + eps); pair_factors_viscous_).
  void compute_density(ParticleSet& ps, bool store_gradients = false);
  /// Whether compute_non_pressure sums the viscosity eight pairs at a time: a solver that asks
  /// (lanes_viscosity_), one Newtonian viscosity, no surface tension, no XSPH.
  bool viscosity_in_lanes() const;
  /// a = gravity + viscosity (fluid and boundary) + surface tension + adhesion; XSPH offsets.
  void compute_non_pressure(ParticleSet& ps);
  /// x += dt (v + xsph) for the velocities already advanced; box domain, kill box, flags.
  void advance_positions(ParticleSet& ps, float dt, StepStats& stats);
  float max_speed(const ParticleSet& ps) const;
  /// v += dt a (the accelerations compute_forces left in the A fields).
  void apply_accelerations(ParticleSet& ps, float dt) const;
  /// Field::Viscosity of every particle: dynamic_viscosity, or Carreau's at its shear rate.
  void compute_viscosity(ParticleSet& ps) const;
  /// min(max_time_step, 0.125 h^2 / nu) with nu the physical plus numerical kinematic viscosity,
  /// and 1 / max_i D_i with D_i the diagonal of the last non-pressure pass's viscous terms (fluid
  /// and boundary friction): the explicit update's stability limit.
  float viscous_time_step_bound(StepLimit& limit) const;
  /// The implicit solvers' bound: viscous_time_step_bound, CFL on the particle size
  /// (dt <= cfl d / v_max) and the body-force bound force_factor sqrt(h / a).
  float implicit_time_step_bound(float force_factor, StepLimit& limit) const;

  FluidSettings settings_;
  CubicSplineKernel kernel_;
  CubicSplineKernel boundary_kernel_;
  float boundary_strength_ = 1.0f;
  UniformGrid grid_;
  NeighborList neighbors_;
  BoundarySamples* boundary_ = nullptr;  // bound for the current step, or null
  float grid_cell_ = 0.0f;
  float max_accel_ = 0.0f;  // non-pressure (+ pressure for WCSPH) acceleration magnitude
  float max_body_accel_ = 0.0f;  // the same without the viscous terms
  float max_viscous_rate_ = 0.0f;  // largest diagonal of the viscous terms (1/s), see viscous_time_step_bound
  float max_speed_ = 0.0f;
  /// Kernel gradient factors g(r) per fluid pair (fluid kernel) and per boundary pair (boundary
  /// kernel) of the current neighbourhoods, when a solver has computed them (DFSPH, in its factor
  /// pass): the non-pressure pass then reads them instead of evaluating the kernels again.
  /// Cleared by build_neighborhoods.
  std::vector<float> pair_gradient_, boundary_pair_gradient_;
  bool have_pair_gradients_ = false;
  bool pair_factors_viscous_ = false;  // they hold compute_density's viscosity factors instead
  std::vector<float> xsph_dv_;
  std::vector<float> records_;  // compute_density: x, y, z, m per particle
  std::vector<float> velocity_records_;  // compute_non_pressure: vx, vy, vz, 1 / rho per particle
  /// compute_non_pressure sums the fluid pairs' viscosity eight at a time where it can (PBF; the
  /// other solvers keep the scalar sums their validation figures were measured with).
  bool lanes_viscosity_ = false;
  /// The boundary lists cover the step's motion (PBF, which evaluates the boundary pairs at the
  /// predicted positions): build_neighborhoods lists for each particle the samples near its path
  /// over the step (BoundaryReach; boundary_reach_: the shifts, then the extra radii), from
  /// max_speed_, which such a solver sets from the start velocities before the call.
  bool boundary_lists_cover_motion_ = false;
  std::vector<float> boundary_reach_;
  std::vector<float> normals_;  // surface tension: 3 per particle
  std::vector<std::uint8_t> remove_flags_;
  std::size_t pending_removals_ = 0;
};

class WcsphSolver final : public FluidSolver {
 public:
  explicit WcsphSolver(const FluidSettings& settings);
  Status compute_forces(ParticleSet& particles, StepStats& stats, BoundarySamples* boundary = nullptr) override;
  /// CFL, force and viscous limits.
  using FluidSolver::stable_time_step;
  float stable_time_step(const ParticleSet& particles, StepLimit& limit) const override;
  /// Symplectic Euler.
  void integrate(ParticleSet& particles, float dt, StepStats& stats) override;
  float speed_of_sound() const { return sound_speed_; }
  /// Fixes the automatic speed of sound from the fluid's current extent (called by the first step).
  void initialize(const ParticleSet& particles);

 private:
  float sound_speed_ = 0.0f;
};

/// Divergence-free SPH (Bender & Koschier 2017). compute_forces makes the velocity field
/// divergence-free (divergence solver), integrate predicts velocities with the non-pressure
/// accelerations and corrects them until the predicted compression is below the tolerance
/// (density solver), then moves the particles. Kernel gradients are computed once per step and
/// reused by every iteration.
class DfsphSolver final : public FluidSolver {
 public:
  explicit DfsphSolver(const FluidSettings& settings);
  Status compute_forces(ParticleSet& particles, StepStats& stats, BoundarySamples* boundary = nullptr) override;
  /// CFL on the particle size: dt <= cfl d / v_max, and force and viscous limits.
  using FluidSolver::stable_time_step;
  float stable_time_step(const ParticleSet& particles, StepLimit& limit) const override;
  void integrate(ParticleSet& particles, float dt, StepStats& stats) override;

 private:
  /// Densities (as FluidSolver::compute_density), the kernel gradients of every pair and the
  /// solver's factors alpha, in one pass over the neighbours.
  void compute_density_gradients_and_factors(ParticleSet& ps);
  /// Mean (over particles) of the clamped error for the current velocities, per particle in err:
  /// density = true: predicted compression after dt; false: density change rate (1/s). worst
  /// (if given): the largest, from the same pass.
  float predict(const ParticleSet& ps, float dt, bool density, std::vector<float>& err, float* worst = nullptr) const;
  /// v -= sum_j V_j (k_i + k_j) grad W_ij + sum_b s V_b k_i grad W_b with k = err * alpha * factor.
  void correct(ParticleSet& ps, float factor, bool density);
  /// The velocity update for the k already in kappa_ (and adds them to the step's sum).
  void apply_kappa(ParticleSet& ps, bool sum);
  /// DensitySolver::GaussSeidel's sweeps after the warm start, until the mean compression met
  /// during a sweep is below the tolerance (at least two sweeps); returns the sweeps.
  int gauss_seidel_density(ParticleSet& ps, float dt);
  /// The velocities before the divergence solve, for undoing one that runs away.
  void save_velocities(const ParticleSet& ps);
  void restore_velocities(ParticleSet& ps) const;
  std::vector<float> saved_velocities_;
  std::vector<float> gx_, gy_, gz_;     // V_j grad W_ij per fluid pair
  /// Per particle: G_b = sum_b s V_b grad W_b (with the factors) and sum_b s V_b v_b . grad W_b
  /// (boundary_velocity_terms, at the start of each solve: the sample velocities are fixed
  /// during it), so that the solvers' boundary terms cost O(1) per particle per iteration.
  std::vector<float> boundary_gradient_, boundary_velocity_term_;
  void boundary_velocity_terms(const ParticleSet& ps);
  std::vector<float> alpha_, err_, kappa_, volume_;
  std::vector<float> kappa_sum_;  // sum of k over the step's corrections -> pressure rho0 sum / dt
  float max_compression_ = 0.0f;  // largest rho_i / rho0 - 1 at the step's start (factor pass)
  float last_dt_ = 0.0f;
};

/// Position Based Fluids (Macklin & Mueller 2013) on the neighbourhoods of the step's start.
/// compute_forces finds the non-pressure accelerations as the other solvers do; integrate
/// advances the velocities with them, predicts the positions, and projects the density
/// constraints C_i = max(rho_i / rho0 - 1, 0) (tissue boundary samples included, at their end of
/// step positions) by Jacobi iterations until the mean compression is below the tolerance or the
/// iteration cap is reached; the velocity is the projected displacement over dt. The constraint
/// is one-sided (no s_corr term), so nothing pulls particles together at a free surface.
class PbfSolver final : public FluidSolver {
 public:
  explicit PbfSolver(const FluidSettings& settings);
  Status compute_forces(ParticleSet& particles, StepStats& stats, BoundarySamples* boundary = nullptr) override;
  /// CFL on the particle size: dt <= cfl d / v_max, and force and viscous limits.
  using FluidSolver::stable_time_step;
  float stable_time_step(const ParticleSet& particles, StepLimit& limit) const override;
  void integrate(ParticleSet& particles, float dt, StepStats& stats) override;

 private:
  /// One constraint pass at the predicted positions: lambda_ and the pairs' gradient factors; returns
  /// the mean compression. all = false: only the particles that moved in the last projection or
  /// have a neighbour that did (the others' values stand). kLambdas = false: the compressions
  /// alone (the same values and mean, for a stopping test that no projection follows).
  template <bool kLambdas>
  float constraint_pass(const ParticleSet& ps, bool all);
  /// The boundary pairs' samples at their end-of-step positions with their volumes, 4 floats per
  /// pair in list order: the constraint passes read them without gathers.
  void boundary_records(const ParticleSet& ps, float dt);
  /// p_i += sum_j V_j (lambda_i + lambda_j) grad W_ij + lambda_i sum_b s V_b grad W_b.
  void projection_pass(const ParticleSet& ps);
  std::vector<float> predicted_;        // predicted position and volume V = m / rho0, 4 per particle
  std::vector<float> pair_factor_;      // V_j g_ij per fluid pair (V_j grad W_ij = V_j g_ij (x_i - x_j))
  std::vector<std::uint32_t> gradient_offsets_;  // particle i's pairs from pair_factor_[offsets[i]] (multiples of 8)
  std::vector<float> compression_;      // C_i of the last constraint pass
  std::vector<std::uint8_t> moved_;     // moved in the last projection
  std::vector<float> boundary_gradient_;  // s sum_b V_b grad W_b per particle (3 floats)
  std::vector<float> boundary_records_;   // x, y, z at the step's end and V per boundary pair
  std::vector<float> lambda_, lambda_sum_;
  std::vector<float> scratch_;  // the Jacobi displacements, 3 per particle
  /// The fluid pairs at the predicted positions (FluidSettings::pairs_at_prediction) or a long
  /// solve's (pbf.cpp, kRelistFrom): the neighbours within h at the projected positions
  /// (predicted_), in particle order, in pair_offsets_ / pair_indices_ (then read instead of
  /// neighbors_ until the step ends).
  void relist_at_projected_positions(const ParticleSet& ps);
  /// The farthest any particle's projected position is from where its pairs were listed.
  float max_listed_displacement(const ParticleSet& ps) const;
  /// gradient_offsets_ and pair_factor_ for the lists the projections read.
  void size_pair_slots(std::int64_t n);
  const std::uint32_t* pair_offsets() const { return relisted_ ? pair_offsets_.data() : neighbors_.offsets().data(); }
  const std::uint32_t* pair_indices() const { return relisted_ ? pair_indices_.data() : neighbors_.indices().data(); }
  UniformGrid projected_grid_;
  NeighborList projected_slots_;  // in projected_grid_'s sorted order
  std::vector<std::uint32_t> pair_offsets_, pair_indices_;
  std::vector<float> projected_x_, projected_y_, projected_z_;
  bool relisted_ = false;
  /// The largest compression of the last constraint pass, over every particle (a particle that
  /// pass skipped keeps the compression it had, at positions that have not moved since).
  float worst_compression_ = 0.0f;
};

}  // namespace hemo
