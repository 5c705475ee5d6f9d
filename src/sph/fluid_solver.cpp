// What both SPH solvers share: settings, neighbourhoods (fluid and boundary), density,
// non-pressure accelerations and the position update with the box domain.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "hemo/parallel.hpp"
#include "pair_lanes.hpp"
#include "hemo/sph.hpp"

namespace hemo {
namespace {

bool finite3(const Vec3f& v) { return v.allFinite(); }

template <class T>
Status bad(const char* name, T value, const char* expected) {
  std::ostringstream s;
  s << "fluid setting '" << name << "' = " << value << " is invalid: expected " << expected;
  return Status::error(s.str());
}

// The names of a two-valued setting: written by name_of, read back by parse_name.
template <class E>
struct Names {
  E a;
  std::string_view a_name;
  E b;
  std::string_view b_name;
  bool known(E v) const { return v == a || v == b; }
  std::string_view name_of(E v) const { return v == b ? b_name : a_name; }
  bool parse(std::string_view name, E& out) const {
    if (name == a_name) out = a;
    else if (name == b_name) out = b;
    else return false;
    return true;
  }
};
constexpr Names<ViscosityModel> kViscosityModels{ViscosityModel::Newtonian, "newtonian", ViscosityModel::Carreau, "carreau"};
constexpr Names<BoundaryModel> kBoundaryModels{BoundaryModel::Akinci, "akinci", BoundaryModel::Short, "short"};
constexpr Names<DensitySolver> kDensitySolvers{DensitySolver::Jacobi, "jacobi", DensitySolver::GaussSeidel, "gauss_seidel"};

}  // namespace

std::string_view solver_name(SolverKind kind) {
  switch (kind) {
    case SolverKind::Wcsph: return "wcsph";
    case SolverKind::Dfsph: return "dfsph";
    case SolverKind::Pbf: return "pbf";
  }
  return "?";
}
bool parse_solver(std::string_view name, SolverKind& out) {
  for (SolverKind k : {SolverKind::Wcsph, SolverKind::Dfsph, SolverKind::Pbf})
    if (name == solver_name(k)) {
      out = k;
      return true;
    }
  return false;
}
std::string_view viscosity_model_name(ViscosityModel model) { return kViscosityModels.name_of(model); }
bool parse_viscosity_model(std::string_view name, ViscosityModel& out) { return kViscosityModels.parse(name, out); }
std::string_view boundary_model_name(BoundaryModel model) { return kBoundaryModels.name_of(model); }
bool parse_boundary_model(std::string_view name, BoundaryModel& out) { return kBoundaryModels.parse(name, out); }
std::string_view density_solver_name(DensitySolver solver) { return kDensitySolvers.name_of(solver); }
bool parse_density_solver(std::string_view name, DensitySolver& out) { return kDensitySolvers.parse(name, out); }

float FluidSettings::effective_numerical_viscosity() const {
  if (numerical_viscosity >= 0.0f) return numerical_viscosity;
  if (solver == SolverKind::Wcsph) return 0.0f;
  const float h = support();
  return 0.1f * h * std::sqrt(gravity.norm() * h);
}

float FluidSettings::effective_boundary_viscosity(float particle_viscosity) const {
  if (boundary_viscosity >= 0.0f) return boundary_viscosity;
  return particle_viscosity + rest_density * effective_numerical_viscosity();
}

float FluidSettings::max_dynamic_viscosity() const {
  if (viscosity_model == ViscosityModel::Carreau) return std::max(carreau.mu0, carreau.mu_inf);
  return dynamic_viscosity;
}

float CarreauParameters::viscosity(float gamma_dot) const {
  const float lg = lambda * gamma_dot;
  return mu_inf + (mu0 - mu_inf) * std::pow(1.0f + lg * lg, 0.5f * (n - 1.0f));
}

float FluidSettings::effective_boundary_spacing() const {
  if (boundary_spacing > 0.0f) return boundary_spacing;
  return boundary_model == BoundaryModel::Short ? 0.4f * spacing() : spacing();
}

Status FluidSettings::validate() const {
  if (solver != SolverKind::Wcsph && solver != SolverKind::Dfsph && solver != SolverKind::Pbf)
    return Status::error("fluid setting 'solver' must be wcsph, dfsph or pbf");
  if (!(particle_radius > 1e-6f && particle_radius < 1.0f))
    return bad("particle_radius", particle_radius, "a radius between 1e-6 and 1 m");
  if (!(support_factor >= 2.0f && support_factor <= 8.0f))
    return bad("support_factor", support_factor, "2..8 (4 is standard)");
  if (!(rest_density > 1.0f && rest_density < 1e5f))
    return bad("rest_density", rest_density, "1..1e5 kg/m^3");
  if (!(dynamic_viscosity >= 0.0f && dynamic_viscosity < 1e3f))
    return bad("dynamic_viscosity", dynamic_viscosity, "0..1e3 Pa s");
  if (!kBoundaryModels.known(boundary_model))
    return Status::error("fluid setting 'boundary_model' must be akinci or short");
  if (!kDensitySolvers.known(density_solver))
    return Status::error("fluid setting 'density_solver' must be jacobi or gauss_seidel");
  if (!kViscosityModels.known(viscosity_model))
    return Status::error("fluid setting 'viscosity_model' must be newtonian or carreau");
  if (viscosity_model == ViscosityModel::Carreau) {
    if (!(carreau.mu0 >= 0.0f && carreau.mu0 < 1e3f)) return bad("carreau.mu0", carreau.mu0, "0..1e3 Pa s");
    if (!(carreau.mu_inf >= 0.0f && carreau.mu_inf <= carreau.mu0))
      return bad("carreau.mu_inf", carreau.mu_inf, "0..carreau.mu0 Pa s");
    if (!(carreau.lambda >= 0.0f && carreau.lambda < 1e4f)) return bad("carreau.lambda", carreau.lambda, "0..1e4 s");
    if (!(carreau.n > 0.0f && carreau.n <= 1.0f)) return bad("carreau.n", carreau.n, "0 < n <= 1 (shear-thinning)");
  }
  if (!(artificial_viscosity >= 0.0f && artificial_viscosity <= 1.0f))
    return bad("artificial_viscosity", artificial_viscosity, "0..1");
  if (!(xsph >= 0.0f && xsph <= 1.0f)) return bad("xsph", xsph, "0..1");
  if (!(speed_of_sound >= 0.0f && speed_of_sound < 1e4f))
    return bad("speed_of_sound", speed_of_sound, "0 (automatic) or a speed below 1e4 m/s");
  if (!(tait_exponent >= 1.0f && tait_exponent <= 7.0f))
    return bad("tait_exponent", tait_exponent, "1..7");
  if (!finite3(gravity) || gravity.norm() > 1e4f)
    return Status::error("fluid setting 'gravity' must be finite and below 1e4 m/s^2");
  // The implicit solvers' neighbourhoods are those of the step's start: beyond 4 particle
  // diameters per step (two supports) they would miss most new neighbours.
  if (solver != SolverKind::Wcsph ? !(cfl > 0.0f && cfl <= 4.0f) : !(cfl > 0.0f && cfl <= 1.0f))
    return bad("cfl", cfl, solver != SolverKind::Wcsph ? "0 < cfl <= 4 for DFSPH and PBF" : "0 < cfl <= 1 for WCSPH");
  if (!(max_time_step > 0.0f && max_time_step <= 1.0f))
    return bad("max_time_step", max_time_step, "0 < dt <= 1 s");
  if (!(density_tolerance >= 1e-6f && density_tolerance <= 0.1f))
    return bad("density_tolerance", density_tolerance, "1e-6..0.1 (0.001 = 0.1%)");
  if (!(divergence_tolerance >= 1e-6f && divergence_tolerance <= 0.1f))
    return bad("divergence_tolerance", divergence_tolerance, "1e-6..0.1");
  if (max_iterations < 2 || max_iterations > 100000) return bad("max_iterations", max_iterations, "2..100000");
  if (!(relaxation > 0.0f && relaxation < 2.0f))
    return bad("relaxation", relaxation, "0 < w < 2 (1 = plain Jacobi)");
  if (!(numerical_viscosity < 10.0f) || std::isnan(numerical_viscosity))
    return bad("numerical_viscosity", numerical_viscosity, "< 0 (automatic) or 0..10 m^2/s");
  if (!(boundary_viscosity < 1e3f) || std::isnan(boundary_viscosity))
    return bad("boundary_viscosity", boundary_viscosity, "< 0 (automatic) or 0..1e3 Pa s");
  if (!(surface_tension >= 0.0f && surface_tension < 1e3f))
    return bad("surface_tension", surface_tension, "0..1e3");
  if (!(adhesion >= 0.0f && adhesion < 1e3f)) return bad("adhesion", adhesion, "0..1e3");
  if (!(boundary_spacing == 0.0f || (boundary_spacing >= 0.1f * spacing() && boundary_spacing <= 10.0f * spacing())))
    return bad("boundary_spacing", boundary_spacing, "0 (the boundary model's) or 0.1..10 particle spacings");
  if (domain.enabled) {
    if (!finite3(domain.box.lo) || !finite3(domain.box.hi) ||
        ((domain.box.hi - domain.box.lo).array() < 2.0f * particle_radius).any())
      return Status::error("fluid setting 'domain': box must be finite and wider than a particle");
    // WCSPH's automatic speed of sound grows with the domain's height (a fall from its top): a
    // box of 1e30 m asked for steps of 1e-20 s.
    if (((domain.box.hi - domain.box.lo).array() > kMaxDomainSize).any())
      return Status::error("fluid setting 'domain': box larger than 1e4 m along an axis (a unit typo?)");
    if (!(domain.restitution >= 0.0f && domain.restitution <= 1.0f))
      return bad("domain.restitution", domain.restitution, "0..1");
    if (!(domain.friction >= 0.0f && domain.friction < 100.0f))
      return bad("domain.friction", domain.friction, "0..100");
  }
  if (!kill_box.empty() && (!finite3(kill_box.lo) || !finite3(kill_box.hi)))
    return Status::error("fluid setting 'kill_box' must be finite");
  if (threads < 0 || threads > 1024) return bad("threads", threads, "0 (default) .. 1024");
  return {};
}

FluidSolver::FluidSolver(const FluidSettings& settings)
    : settings_(settings),
      kernel_(settings.support()),
      boundary_kernel_(settings.boundary_model == BoundaryModel::Short ? boundary_kernel_support(settings.support())
                                                                        : settings.support()),
      boundary_strength_(settings.boundary_model == BoundaryModel::Short
                             ? hemo::boundary_strength(kernel_, boundary_kernel_, settings.particle_radius)
                             : 1.0f),
      grid_cell_(settings.support()) {}

std::unique_ptr<FluidSolver> FluidSolver::create(const FluidSettings& settings) {
  if (settings.solver == SolverKind::Dfsph) return std::make_unique<DfsphSolver>(settings);
  if (settings.solver == SolverKind::Pbf) return std::make_unique<PbfSolver>(settings);
  return std::make_unique<WcsphSolver>(settings);
}

namespace {

/// An error naming the first particle (in the set's order) whose velocity is not finite or whose
/// mass is not a finite positive number; ok if none. The grid's build checks the positions. A
/// NaN velocity left in would reach every particle within a step (through the fastest speed and
/// the time step: one such particle emptied a DFSPH or PBF tank of 729 in one step, reported only
/// as removed_non_finite).
Status check_particle_state(const ParticleSet& ps, int threads) {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float* m = ps.data(Field::Mass);
  std::int64_t first = n;
  // On one thread below 200,000 particles (a few microseconds for the benchmark's 8,100; as a
  // parallel region of its own it made the step's projections ~5% slower, alternating runs).
#pragma omp parallel for num_threads(threads_for(threads, ps.size())) schedule(static) reduction(min : first) if (n > 200000)
  for (std::int64_t i = 0; i < n; ++i)
    if (!(std::isfinite(vx[i] + vy[i] + vz[i]) && m[i] > 0.0f && m[i] < std::numeric_limits<float>::infinity()))
      first = std::min(first, i);
  if (first == n) return {};
  const auto i = static_cast<std::size_t>(first);
  std::ostringstream msg;
  msg << "particle " << i << " has ";
  if (std::isfinite(vx[i] + vy[i] + vz[i]))
    msg << "mass " << m[i] << " (must be finite and > 0)";
  else
    msg << "velocity (" << vx[i] << ", " << vy[i] << ", " << vz[i] << ") m/s (must be finite)";
  return Status::error(msg.str());
}

}  // namespace

Status FluidSolver::build_neighborhoods(ParticleSet& ps, BoundarySamples* boundary, StepStats& stats) {
  if (Status s = check_particle_state(ps, settings_.threads); !s) return s;
  double t0 = omp_get_wtime();
  GridSettings gs;
  gs.cell_size = grid_cell_;
  gs.threads = settings_.threads;
  gs.lattice_origin = grid_cell_ == kernel_.support();  // not the paper's literal grid
  if (Status s = grid_.build(ps.data(Field::X), ps.data(Field::Y), ps.data(Field::Z), ps.size(), gs); !s) return s;
  ps.permute(grid_.order());
  grid_.relabel_identity();
  double t1 = omp_get_wtime();
  neighbors_.build(grid_, kernel_.support(), settings_.threads);
  double t2 = omp_get_wtime();
  stats.grid_ms += 1e3 * (t1 - t0);
  stats.neighbor_ms += 1e3 * (t2 - t1);
  boundary_ = boundary;
  have_pair_gradients_ = false;
  pair_factors_viscous_ = false;
  if (!boundary_) return {};
  if (!boundary_lists_cover_motion_) return boundary_->bind(grid_, boundary_kernel_, settings_.threads, stats.boundary);
  // Where the step may move each particle: to x + dt v + dt^2 a for dt up to the step's bound,
  // the CFL bound cfl d / v_max (and max_time_step), with a the last step's acceleration (this
  // step's is not known yet). Its list is the sphere about the middle of the chord from x to the
  // bound's end, radius h + half the chord + the curve's bulge off it (dt^2 |a| / 4) + h / 64 for
  // a change of the acceleration; the chord at most 15 h / 8 long (the lists reach 3 h at most:
  // at cfl 4 the fastest particle moves 4 d = 2 h a step; with the chord cut at 15 h / 16 until
  // the twenty-seventh session, the dam break at the real-time settings, 40 per a, short model,
  // led the experiment by 54%, 9% with these).
  // A pair that the list misses is missed by every projection of the step: a particle running
  // along a wall at ~d per step met samples its list did not hold, ended at the collision
  // distance, and the next step's compression sent it off at metres per second (the dam break at
  // cfl 2, short model: front 54% ahead of the experiment; 4.5% with these lists).
  // (max_speed_: the step's start's, set by the solver before this call.)
  const float h = kernel_.support(), reach_max = 2.0f * h, chord_max = reach_max * (15.0f / 16.0f), slack = h / 64.0f;
  float dt_bound = settings_.max_time_step;
  if (max_speed_ > 0.0f) dt_bound = std::min(dt_bound, settings_.cfl * settings_.spacing() / max_speed_);
  const float dt2 = dt_bound * dt_bound;
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  boundary_reach_.resize(4 * static_cast<std::size_t>(n));
  const float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float *ax = ps.data(Field::AX), *ay = ps.data(Field::AY), *az = ps.data(Field::AZ);  // the last step's
  float* shift = boundary_reach_.data();
  float* extra = shift + 3 * n;
#pragma omp parallel for num_threads(threads_for(settings_.threads, ps.size())) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    const float a = std::min(std::sqrt(ax[i] * ax[i] + ay[i] * ay[i] + az[i] * az[i]), h / dt2);
    float bulge = std::min(0.25f * dt2 * a, 0.5f * (reach_max - chord_max) - slack);
    float cx = dt_bound * vx[i] + dt2 * ax[i], cy = dt_bound * vy[i] + dt2 * ay[i], cz = dt_bound * vz[i] + dt2 * az[i];
    float chord = std::sqrt(cx * cx + cy * cy + cz * cz);
    if (chord > chord_max) {
      const float k = chord_max / chord;
      cx *= k, cy *= k, cz *= k, chord = chord_max;
    }
    if (!std::isfinite(chord + bulge)) cx = cy = cz = chord = bulge = 0.0f;  // a non-finite last acceleration
    shift[3 * i] = 0.5f * cx, shift[3 * i + 1] = 0.5f * cy, shift[3 * i + 2] = 0.5f * cz;
    extra[i] = 0.5f * chord + bulge + slack;
  }
  return boundary_->bind(grid_, boundary_kernel_, settings_.threads, stats.boundary, {shift, extra, reach_max});
}

void FluidSolver::compute_density(ParticleSet& ps, bool store_gradients) {
  using namespace detail::sph_lanes;
  namespace simd = detail::simd;
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  const float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  const float* m = ps.data(Field::Mass);
  float* rho = ps.data(Field::Density);
  const std::uint32_t* off = neighbors_.offsets().data();
  const std::uint32_t* nb = neighbors_.indices().data();
  const SplineLanes W(kernel_), Wb(boundary_kernel_);
  const float w0 = kernel_.value_at_zero();
  const float rho0 = settings_.rest_density, strength = boundary_strength_;
  const BoundarySamples* bd = boundary_;
  if (store_gradients) {
    pair_gradient_.resize(neighbors_.total());
    boundary_pair_gradient_.resize(bd ? bd->indices().size() : 0);
  }
  float* pg = store_gradients ? pair_gradient_.data() : nullptr;
  float* bpg = store_gradients ? boundary_pair_gradient_.data() : nullptr;
  // The viscosity lanes' factors need the same eps as compute_non_pressure's Morris term.
  const bool viscous = store_gradients && viscosity_in_lanes();
  const float eps2 = viscous ? 0.01f * kernel_.support() * kernel_.support() : -1.0f;
  // Position and mass as one record per particle (pair_lanes.hpp: no gathers).
  records_.resize(4 * static_cast<std::size_t>(n));
  float* rec = records_.data();
  const float* brec = bd ? bd->records() : nullptr;
#pragma omp parallel num_threads(threads)
  {
#pragma omp for schedule(static)
    for (std::int64_t i = 0; i < n; ++i)
      rec[4 * i] = x[i], rec[4 * i + 1] = y[i], rec[4 * i + 2] = z[i], rec[4 * i + 3] = m[i];
    // Each thread a contiguous range of particles, whose pairs' factors it stores in order: a
    // list's last block may be stored whole up to the range's last pair (what it writes past the
    // list, the next particles' pairs overwrite).
    const std::int64_t T = omp_get_num_threads(), t = omp_get_thread_num();
    const std::int64_t b = n * t / T, e = n * (t + 1) / T;
    const std::uint32_t* bo = bd ? bd->offsets().data() : nullptr;
    const std::uint32_t* bi = bd ? bd->indices().data() : nullptr;
    const std::uint32_t fluid_limit = off[e], boundary_limit = bd ? bo[e] : 0;
    for (std::int64_t i = b; i < e; ++i) {
      const f8 xi = splat(x[i]), yi = splat(y[i]), zi = splat(z[i]);
      float density = m[i] * w0 + hsum(kernel_sum(rec, nb, off[i], off[i + 1], xi, yi, zi, W, pg, eps2, fluid_limit));
      if (bd)  // the samples' records: position and volume
        density += rho0 * strength *
                   hsum(kernel_sum(brec, bi, bo[i], bo[i + 1], xi, yi, zi, Wb, bpg, eps2, boundary_limit));
      rho[i] = density;
    }
  }
  if (store_gradients) have_pair_gradients_ = true;
  pair_factors_viscous_ = viscous;
}

bool FluidSolver::viscosity_in_lanes() const {
  return lanes_viscosity_ && settings_.surface_tension == 0.0f && settings_.xsph == 0.0f &&
         settings_.viscosity_model == ViscosityModel::Newtonian;
}

void FluidSolver::compute_non_pressure(ParticleSet& ps) {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  const float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  const float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float* m = ps.data(Field::Mass);
  const float* rho = ps.data(Field::Density);
  float *ax = ps.data(Field::AX), *ay = ps.data(Field::AY), *az = ps.data(Field::AZ);
  const std::uint32_t* off = neighbors_.offsets().data();
  const std::uint32_t* nb = neighbors_.indices().data();
  const CubicSplineKernel W = kernel_;
  const CohesionKernel C(kernel_.support());
  // The boundary's friction and adhesion use its kernel and strength too (akinci: the fluid's
  // kernel and 1; short: the samples are listed within its support only).
  const AdhesionKernel A(boundary_kernel_.support());
  const CubicSplineKernel Wb = boundary_kernel_;
  const float strength = boundary_strength_;
  const float h = kernel_.support();
  const float eps_h2 = 0.01f * h * h;
  const float rho0 = settings_.rest_density;
  // Per-particle dynamic viscosity; pairs take mu_i + mu_j (Morris et al. 1997's 2 mu for equal ones).
  compute_viscosity(ps);
  const float* mu = ps.data(Field::Viscosity);
  const float mu_num = rho0 * settings_.effective_numerical_viscosity();
  const float gamma = settings_.surface_tension, beta = settings_.adhesion;
  const Vec3f g = settings_.gravity;
  const float xsph = settings_.xsph;
  if (xsph > 0.0f) xsph_dv_.assign(3 * n, 0.0f);
  const BoundarySamples* bd = boundary_;

  if (gamma > 0.0f) {
    // Surface normals n_i = h sum_j V_j grad W_ij (Akinci et al. 2013), for the curvature term.
    normals_.assign(3 * n, 0.0f);
#pragma omp parallel for num_threads(threads) schedule(static)
    for (std::int64_t i = 0; i < n; ++i) {
      float sx = 0, sy = 0, sz = 0;
      for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
        const std::uint32_t j = nb[k];
        const float dx = x[i] - x[j], dy = y[i] - y[j], dz = z[i] - z[j];
        const float c = m[j] / rho[j] * W.gradient_factor(std::sqrt(dx * dx + dy * dy + dz * dz));
        sx += c * dx;
        sy += c * dy;
        sz += c * dz;
      }
      normals_[3 * i] = h * sx;
      normals_[3 * i + 1] = h * sy;
      normals_[3 * i + 2] = h * sz;
    }
  }
  const float* nrm = normals_.data();

  // Viscosity alone among the fluid pairs (no surface tension, no XSPH, one viscosity) with
  // compute_density's viscosity factors stored: eight neighbours at a time from the factors and
  // velocity records (velocity, 1 / rho), for the solvers that ask (viscosity_in_lanes).
  const bool lanes = pair_factors_viscous_;  // set with the pair factors, cleared with them
  const float* pair_g = have_pair_gradients_ ? pair_gradient_.data() : nullptr;
  const float* bpair_g = have_pair_gradients_ ? boundary_pair_gradient_.data() : nullptr;
  const std::size_t pair_total = pair_gradient_.size(), bpair_total = boundary_pair_gradient_.size();
  if (lanes) {
    velocity_records_.resize(4 * static_cast<std::size_t>(n));
#pragma omp parallel for num_threads(threads) schedule(static)
    for (std::int64_t i = 0; i < n; ++i) {
      float* v = velocity_records_.data() + 4 * i;
      v[0] = vx[i], v[1] = vy[i], v[2] = vz[i], v[3] = 1.0f / rho[i];
    }
  }
  const float* vrec = velocity_records_.data();
  const float mu_pair = 2.0f * settings_.dynamic_viscosity + 2.0f * mu_num;  // mu_i + mu_j + 2 mu_num
  float amax = 0.0f, bmax = 0.0f, rmax = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(max : amax, bmax, rmax)
  for (std::int64_t i = 0; i < n; ++i) {
    float fx = 0, fy = 0, fz = 0, sx = 0, sy = 0, sz = 0;
    float vfx = 0, vfy = 0, vfz = 0;  // the viscous part (limited by the viscous step bound instead)
    float rate = 0.0f;                // sum of the viscous coefficients (1/s): the term's diagonal
    const float rho_i = rho[i];
    if (lanes) {
      using namespace detail::sph_lanes;
      namespace simd = detail::simd;
      const f8 xi = splat(x[i]), yi = splat(y[i]), zi = splat(z[i]);
      const f8 vxi = splat(vx[i]), vyi = splat(vy[i]), vzi = splat(vz[i]);
      const f8 coef = splat(mu_pair / rho_i);
      f8 ax8{}, ay8{}, az8{}, rate8{};
      for (std::uint32_t k = off[i]; k < off[i + 1]; k += 8) {
        const std::uint32_t len = std::min<std::uint32_t>(8, off[i + 1] - k);
        f8 vxj, vyj, vzj, inv_rho_j;  // inv_rho_j zero beyond len
        load_records(vrec, nb + k, len, kZeroRecord, vxj, vyj, vzj, inv_rho_j);
        // m_j g r^2 / (r^2 + eps) from compute_density (x_ij . grad W = g r^2).
        const f8 visc = coef * inv_rho_j * load_lanes(pair_g + k, len, pair_total - k);
        ax8 += visc * (vxi - vxj), ay8 += visc * (vyi - vyj), az8 += visc * (vzi - vzj);
        rate8 -= visc;
      }
      // The boundary's friction (and adhesion) in the same lanes: V_b g r^2 / (r^2 + eps) from
      // compute_density, the samples' velocities gathered only where the surface moves, their
      // records (position, volume) only for adhesion.
      f8 fx8{}, fy8{}, fz8{};
      if (bd) {
        const std::uint32_t* bo = bd->offsets().data();
        const std::uint32_t* bi = bd->indices().data();
        const float* brec = bd->records();
        const float *bvx = bd->vx(), *bvy = bd->vy(), *bvz = bd->vz();
        const bool moving = !bd->still();
        const f8 coef_b = splat(strength * 2.0f * settings_.effective_boundary_viscosity(mu[i]) / rho_i);
        const f8 adh_k = splat(-beta * rho0 * strength);
        const AdhesionLanes A8(A);
        for (std::uint32_t k = bo[i]; k < bo[i + 1]; k += 8) {
          const std::uint32_t len = std::min<std::uint32_t>(8, bo[i + 1] - k);
          const f8 visc = coef_b * load_lanes(bpair_g + k, len, bpair_total - k);  // zero beyond len
          f8 dvx = vxi, dvy = vyi, dvz = vzi;  // a still surface's velocities are zero
          if (moving)
            for (std::uint32_t l = 0; l < len; ++l) {
              const std::uint32_t b = bi[k + l];
              dvx[l] -= bvx[b], dvy[l] -= bvy[b], dvz[l] -= bvz[b];
            }
          ax8 += visc * dvx, ay8 += visc * dvy, az8 += visc * dvz;
          rate8 -= visc;
          if (beta > 0.0f) {  // adhesion (Akinci et al. 2013), zero outside (h/2, h)
            f8 bxj, byj, bzj, Vb;  // Vb zero beyond len
            load_records(brec, bi + k, len, kZeroRecord, bxj, byj, bzj, Vb);
            const f8 dx = xi - bxj, dy = yi - byj, dz = zi - bzj;
            const f8 r2 = dx * dx + dy * dy + dz * dz;
            const f8 r = simd::vsqrt(r2);
            const f8 adh = adh_k * Vb * A8.value(r, r2) / simd::vmax(r, splat(1e-30f));
            fx8 += adh * dx, fy8 += adh * dy, fz8 += adh * dz;
          }
        }
      }
      const f8 zero{};
      const f8 sums = hsum8({ax8, ay8, az8, rate8, fx8, fy8, fz8, zero});
      vfx = sums[0], vfy = sums[1], vfz = sums[2], rate = sums[3];
      fx = sums[4], fy = sums[5], fz = sums[6];
    }
    for (std::uint32_t k = lanes ? off[i + 1] : off[i]; k < off[i + 1]; ++k) {
      const std::uint32_t j = nb[k];
      const float dx = x[i] - x[j], dy = y[i] - y[j], dz = z[i] - z[j];
      const float r2 = dx * dx + dy * dy + dz * dz;
      const float r = std::sqrt(r2);  // for the kernel when no gradient is stored, surface tension, XSPH
      const float gw = pair_g ? pair_g[k] : W.gradient_factor(r);
      const float dvx = vx[i] - vx[j], dvy = vy[i] - vy[j], dvz = vz[i] - vz[j];
      // Viscosity (Morris et al. 1997): mu Laplacian of v, x_ij . grad W = gw r^2.
      const float visc = m[j] * (mu[i] + mu[j] + 2.0f * mu_num) / (rho_i * rho[j]) * gw * r2 / (r2 + eps_h2);
      vfx += visc * dvx;
      vfy += visc * dvy;
      vfz += visc * dvz;
      rate -= visc;
      if (gamma > 0.0f && r > 0.0f) {
        // Cohesion and curvature (Akinci et al. 2013), symmetrised by K_ij = 2 rho0 / (rho_i + rho_j).
        const float K = 2.0f * rho0 / (rho_i + rho[j]);
        const float coh = -gamma * m[j] * C.value(r) / r;
        fx += K * (coh * dx - gamma * (nrm[3 * i] - nrm[3 * j]));
        fy += K * (coh * dy - gamma * (nrm[3 * i + 1] - nrm[3 * j + 1]));
        fz += K * (coh * dz - gamma * (nrm[3 * i + 2] - nrm[3 * j + 2]));
      }
      if (xsph > 0.0f) {
        const float w = m[j] * 2.0f / (rho_i + rho[j]) * W.value(r);
        sx -= w * dvx;
        sy -= w * dvy;
        sz -= w * dvz;
      }
    }
    if (bd && !lanes) {
      const std::uint32_t* bo = bd->offsets().data();
      const std::uint32_t* bi = bd->indices().data();
      const float *bx = bd->x(), *by = bd->y(), *bz = bd->z(), *bvol = bd->volume();
      const float *bvx = bd->vx(), *bvy = bd->vy(), *bvz = bd->vz();
      const float mu2_b = 2.0f * settings_.effective_boundary_viscosity(mu[i]);
      for (std::uint32_t k = bo[i]; k < bo[i + 1]; ++k) {
        const std::uint32_t b = bi[k];
        const float dx = x[i] - bx[b], dy = y[i] - by[b], dz = z[i] - bz[b];
        const float r2 = dx * dx + dy * dy + dz * dz;
        const float r = std::sqrt(r2);
        // Boundary friction: the same Laplacian against the moving tissue's velocity.
        const float gw = bpair_g ? bpair_g[k] : Wb.gradient_factor(r);
        const float visc = strength * bvol[b] * mu2_b / rho_i * gw * r2 / (r2 + eps_h2);
        vfx += visc * (vx[i] - bvx[b]);
        vfy += visc * (vy[i] - bvy[b]);
        vfz += visc * (vz[i] - bvz[b]);
        rate -= visc;
        if (beta > 0.0f && r > 0.0f) {
          // Adhesion (Akinci et al. 2013): pulls blood towards the tissue within the support.
          const float adh = -beta * rho0 * strength * bvol[b] * A.value(r) / r;
          fx += adh * dx;
          fy += adh * dy;
          fz += adh * dz;
        }
      }
    }
    bmax = std::max(bmax, fx * fx + fy * fy + fz * fz);
    rmax = std::max(rmax, rate);
    fx += vfx, fy += vfy, fz += vfz;
    ax[i] = fx + g.x();
    ay[i] = fy + g.y();
    az[i] = fz + g.z();
    if (xsph > 0.0f) {
      xsph_dv_[3 * i] = xsph * sx;
      xsph_dv_[3 * i + 1] = xsph * sy;
      xsph_dv_[3 * i + 2] = xsph * sz;
    }
    amax = std::max(amax, fx * fx + fy * fy + fz * fz);
  }
  max_accel_ = std::sqrt(amax) + g.norm();
  max_body_accel_ = std::sqrt(bmax) + g.norm();
  max_viscous_rate_ = rmax;
}

void FluidSolver::compute_viscosity(ParticleSet& ps) const {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  float* mu = ps.data(Field::Viscosity);
  if (settings_.viscosity_model != ViscosityModel::Carreau) {
    std::fill(mu, mu + n, settings_.dynamic_viscosity);
    return;
  }
  // Shear rate sqrt(2 D:D) from the SPH velocity gradient L = sum_j V_j (v_j - v_i) grad W_ij^T,
  // D = (L + L^T) / 2.
  const int threads = threads_for(settings_.threads, ps.size());
  const float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  const float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float* m = ps.data(Field::Mass);
  const float* rho = ps.data(Field::Density);
  const std::uint32_t* off = neighbors_.offsets().data();
  const std::uint32_t* nb = neighbors_.indices().data();
  const CubicSplineKernel W = kernel_;
  const CarreauParameters model = settings_.carreau;
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    Eigen::Matrix3f L = Eigen::Matrix3f::Zero();
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
      const std::uint32_t j = nb[k];
      const Eigen::Vector3f xij(x[i] - x[j], y[i] - y[j], z[i] - z[j]);
      const float c = m[j] / rho[j] * W.gradient_factor(xij.norm());
      L.noalias() += (c * Eigen::Vector3f(vx[j] - vx[i], vy[j] - vy[i], vz[j] - vz[i])) * xij.transpose();
    }
    const Eigen::Matrix3f D = 0.5f * (L + L.transpose());
    mu[i] = model.viscosity(std::sqrt(2.0f * D.squaredNorm()));
  }
}

void FluidSolver::apply_accelerations(ParticleSet& ps, float dt) const {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float *ax = ps.data(Field::AX), *ay = ps.data(Field::AY), *az = ps.data(Field::AZ);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    vx[i] += dt * ax[i];
    vy[i] += dt * ay[i];
    vz[i] += dt * az[i];
  }
}

const char* step_limit_name(StepLimit limit) {
  switch (limit) {
    case StepLimit::MaxTimeStep: return "max_time_step";
    case StepLimit::Viscous: return "viscous";
    case StepLimit::Speed: return "speed";
    case StepLimit::Force: return "force";
    case StepLimit::Caller: return "caller";
    case StepLimit::Tissue: return "tissue";
  }
  return "?";
}

float FluidSolver::viscous_time_step_bound(StepLimit& limit) const {
  const float h = kernel_.support();
  const float nu = settings_.max_dynamic_viscosity() / settings_.rest_density + settings_.effective_numerical_viscosity();
  float dt = settings_.max_time_step;
  limit = StepLimit::MaxTimeStep;
  if (nu > 0.0f && 0.125f * h * h / nu < dt) dt = 0.125f * h * h / nu, limit = StepLimit::Viscous;
  // The explicit viscous update v_i += dt sum_j c_ij (v_j - v_i) is stable while dt times its
  // largest eigenvalue stays below 2, which Gershgorin bounds by twice the largest diagonal
  // D_i = sum_j c_ij. D_i counts the boundary's friction terms too: against a wall of short-model
  // samples (half the support, 0.4 spacings apart) it is ~6x a bulk particle's, which the formula
  // above cannot see (measured: a tank at rest with a numerical viscosity of 2e-4 m^2/s had
  // D = 580/s in its corners and blew up there at dt = 2 ms; its bulk particles' D is ~230/s).
  if (max_viscous_rate_ > 0.0f && 1.0f / max_viscous_rate_ < dt) dt = 1.0f / max_viscous_rate_, limit = StepLimit::Viscous;
  return dt;
}

float FluidSolver::implicit_time_step_bound(float force_factor, StepLimit& limit) const {
  const float d = settings_.spacing(), h = kernel_.support();
  float dt = viscous_time_step_bound(limit);
  if (max_speed_ > 0.0f)
    if (const float c = settings_.cfl * d / max_speed_; c < dt) dt = c, limit = StepLimit::Speed;
  if (max_body_accel_ > 0.0f)
    if (const float a = force_factor * std::sqrt(h / max_body_accel_); a < dt) dt = a, limit = StepLimit::Force;
  return dt;
}

float FluidSolver::max_speed(const ParticleSet& ps) const {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  const float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  float vmax = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(max : vmax)
  for (std::int64_t i = 0; i < n; ++i) vmax = std::max(vmax, vx[i] * vx[i] + vy[i] * vy[i] + vz[i] * vz[i]);
  return std::sqrt(vmax);
}

void FluidSolver::advance_positions(ParticleSet& ps, float dt, StepStats& stats) {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  // The start positions and the removal flags are written in the loop, each thread its own share
  // (a serial copy and fill before it left the other thread's share in this thread's cache: its
  // half of the loop took ~2x as long, and this thread waited for it).
  float *px = ps.data(Field::PrevX), *py = ps.data(Field::PrevY), *pz = ps.data(Field::PrevZ);
  float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const bool xsph = settings_.xsph > 0.0f && xsph_dv_.size() == static_cast<std::size_t>(3 * n);
  const BoxDomain& dom = settings_.domain;
  const Vec3f lo = dom.box.lo + Vec3f::Constant(settings_.particle_radius);
  const Vec3f hi = dom.box.hi - Vec3f::Constant(settings_.particle_radius);
  remove_flags_.resize(n);
  const bool kill = !settings_.kill_box.empty();
  std::size_t non_finite = 0, outside = 0;
  float vmax = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : non_finite, outside) reduction(max : vmax)
  for (std::int64_t i = 0; i < n; ++i) {
    px[i] = x[i], py[i] = y[i], pz[i] = z[i];
    Vec3f v(vx[i], vy[i], vz[i]);
    Vec3f dx = v;
    if (xsph) dx += Vec3f(xsph_dv_[3 * i], xsph_dv_[3 * i + 1], xsph_dv_[3 * i + 2]);
    Vec3f pos = Vec3f(x[i], y[i], z[i]) + dt * dx;
    if (dom.enabled) {
      for (int a = 0; a < 3; ++a) {
        if (pos[a] < lo[a] || pos[a] > hi[a]) {
          pos[a] = std::clamp(pos[a], lo[a], hi[a]);
          const float vn = v[a];
          const bool into = (pos[a] == lo[a] && vn < 0) || (pos[a] == hi[a] && vn > 0);
          if (into) {
            // Friction on the two tangential components, bounded so it cannot reverse them.
            const float dvn = (1.0f + dom.restitution) * std::abs(vn);
            v[a] = -dom.restitution * vn;
            const float vt = std::sqrt(std::max(v.squaredNorm() - v[a] * v[a], 0.0f));
            if (vt > 0.0f) {
              const float scale = std::max(0.0f, 1.0f - dom.friction * dvn / vt);
              for (int b = 0; b < 3; ++b)
                if (b != a) v[b] *= scale;
            }
          }
        }
      }
    }
    if (!pos.allFinite() || !v.allFinite()) {
      // Parked at its start position, at rest, until remove_flagged_particles drops it.
      remove_flags_[i] = 1;
      ++non_finite;
      vx[i] = vy[i] = vz[i] = 0.0f;
      continue;
    }
    const bool out = kill && !settings_.kill_box.contains(pos);
    remove_flags_[i] = out;
    outside += out;
    x[i] = pos.x();
    y[i] = pos.y();
    z[i] = pos.z();
    vx[i] = v.x();
    vy[i] = v.y();
    vz[i] = v.z();
    vmax = std::max(vmax, v.squaredNorm());
  }
  pending_removals_ = non_finite + outside;
  stats.removed_non_finite += non_finite;
  stats.removed_out_of_domain += outside;
  stats.max_speed = std::sqrt(vmax);
  stats.dt = dt;
}

Status check_step_length(const char* who, float max_dt) {
  if (max_dt > 0.0f && std::isfinite(max_dt)) return {};
  std::ostringstream msg;
  msg << who << ": max_dt must be positive and finite (got " << max_dt << ")";
  return Status::error(msg.str());
}

Status FluidSolver::step(ParticleSet& ps, float max_dt, StepStats& stats, BoundarySamples* boundary) {
  // (A NaN or zero step made every particle non-finite, and they were all removed; a negative one
  // ran time backwards.)
  if (Status s = check_step_length("step", max_dt); !s) return s;
  if (Status s = compute_forces(ps, stats, boundary); !s) return s;
  StepLimit limit;
  const float stable = stable_time_step(ps, limit);
  if (max_dt < stable) limit = StepLimit::Caller;
  stats.limited_by[static_cast<int>(limit)] += 1;
  integrate(ps, std::min(max_dt, stable), stats);
  remove_flagged_particles(ps);
  return {};
}

std::size_t FluidSolver::remove_flagged_particles(ParticleSet& ps) {
  if (pending_removals_ == 0 || remove_flags_.size() != ps.size()) return 0;
  pending_removals_ = 0;
  return ps.remove_flagged(remove_flags_);
}

}  // namespace hemo
