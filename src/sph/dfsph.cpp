// Divergence-free SPH (Bender & Koschier 2015, 2017), written in volume-normalised form:
// densities are ratios rho / rho0 and particles carry volumes V = m / rho0.
//
//   alpha_i = 1 / ( |sum_j V_j grad W_ij + sum_b V_b grad W_ib|^2 + sum_j |V_j grad W_ij|^2 )
//   density solver:    e_i = max(rho_i/rho0 + dt sum V (v_i - v_j) . grad W - 1, 0),
//                      k_i = e_i alpha_i / dt^2,   v_i -= dt sum_j V_j (k_i + k_j) grad W_ij
//                                                          + dt sum_b V_b k_i grad W_ib
//   divergence solver: e_i = max(sum V (v_i - v_j) . grad W, 0) (1/s), k_i = e_i alpha_i / dt,
//                      same velocity update (dt cancels).
// The boundary samples move with the tissue (v_b); a particle's own pressure acts against them.
// Their terms use V_b -> s V_b and W_ib -> W_b(x_i - x_b), the boundary kernel and strength
// (boundary.hpp), in the density, alpha and both solvers alike.
#include <omp.h>

#include <algorithm>
#include <cmath>

#include "hemo/parallel.hpp"
#include "hemo/sph.hpp"

namespace hemo {
namespace {

// Particles with fewer neighbours (fluid + boundary) are left out of the divergence solver:
// at a free surface their divergence is not a compression (Bender & Koschier 2017).
constexpr std::uint32_t kMinDivergenceNeighbors = 20;
// Smallest alpha denominator, in units of 1 / h^2 (a full neighbourhood has about 7).
constexpr float kMinDenominator = 1.0f;
// A step that starts with some particle inside the fluid (at least kMinDivergenceNeighbors
// fluid neighbours) compressed by more than this is solved by the Gauss-Seidel sweeps whatever the
// density solver: the linear prediction of the last step failed there, and Jacobi's corrections,
// which only push, can then run away. Measured: the dam break on walls tiled at one spacing, where
// a bulk particle starts the second step 28-32% compressed and Jacobi flies apart (114 m/s),
// follows the experiment within 7.1% at 32 per a with the rescue at 0.2 (1-2 rescued steps; at
// 0.4 it came too late: 37 m/s); the usual dam break reads 5.0% / 4.4% at 32 / 40 per a (5.4% /
// 4.7% without). Counting every particle, half the liver pour's steps were rescued (pressure
// +0.16-0.35 ms per step), nearly all for lone drops on the tray held at the collision distance;
// inside the fluid 35 of 554 (+0.02-0.03 ms).
constexpr float kGaussSeidelRescue = 0.2f;
// The divergence solver's Jacobi sweeps can run away where particles are packed far above the
// rest density and close in on each other fast (a host's organ swept through resting blood at
// 15 m/s: 45 sweeps took the mean divergence from 0.2 to NaN, and every particle went with it).
// A sweep that leaves the mean error above this many times its start stops the solve, and the
// step keeps the velocities it began with: the density solver, with its Gauss-Seidel rescue for
// such compressions, corrects what they do over the step. Converging solves do not come near it
// (their error falls from the first sweep on).
constexpr float kDivergenceRunaway = 10.0f;
constexpr Field kVelocityFields[3] = {Field::VX, Field::VY, Field::VZ};
// Fraction of the last step's pressure the density solver starts from.
constexpr float kWarmStart = 0.5f;
// Boundary samples take the particle's own k (Akinci et al. 2012), which keeps the pressure
// force the gradient of the density constraint. Measured on a tank at rest, any other factor c
// (mirrored 2 k, 1.3 k, 1.5 k; with volumes scaled to match) left particles jittering at
// mm/s, worse with smaller steps: the wall's pressure is fixed by the boundary model instead.

}  // namespace

DfsphSolver::DfsphSolver(const FluidSettings& settings) : FluidSolver(settings) {}

void DfsphSolver::compute_density_gradients_and_factors(ParticleSet& ps) {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  const float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  const float* m = ps.data(Field::Mass);
  float* rho = ps.data(Field::Density);
  const std::uint32_t* off = neighbors_.offsets().data();
  const std::uint32_t* nb = neighbors_.indices().data();
  const CubicSplineKernel W = kernel_, Wb = boundary_kernel_;
  const float rho0 = settings_.rest_density, inv_rho0 = 1.0f / rho0, strength = boundary_strength_;
  const std::size_t pairs = neighbors_.total();
  gx_.resize(pairs), gy_.resize(pairs), gz_.resize(pairs), pair_gradient_.resize(pairs);
  alpha_.resize(n), volume_.resize(n);
  for (std::int64_t i = 0; i < n; ++i) volume_[i] = m[i] * inv_rho0;
  const BoundarySamples* bd = boundary_;
  const std::size_t bpairs = bd ? bd->indices().size() : 0;
  boundary_pair_gradient_.resize(bpairs);
  boundary_gradient_.assign(bd ? 3 * n : 0, 0.0f);
  const float h = kernel_.support();
  const float* V = volume_.data();
  float rho_max = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(max : rho_max)
  for (std::int64_t i = 0; i < n; ++i) {
    float sx = 0, sy = 0, sz = 0, sq = 0, bsx = 0, bsy = 0, bsz = 0;
    // The density (FluidSolver::compute_density's sums, in the same order) in the same pass.
    float density = m[i] * W.value_at_zero();
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
      const std::uint32_t j = nb[k];
      const float dx = x[i] - x[j], dy = y[i] - y[j], dz = z[i] - z[j];
      float w, gw;
      W.value_and_gradient(std::sqrt(dx * dx + dy * dy + dz * dz), w, gw);
      density += m[j] * w;
      pair_gradient_[k] = gw;
      const float c = V[j] * gw;
      gx_[k] = c * dx, gy_[k] = c * dy, gz_[k] = c * dz;  // V_j grad W_ij: the solvers' weight
      sx += c * dx, sy += c * dy, sz += c * dz;
      sq += c * c * (dx * dx + dy * dy + dz * dz);
    }
    if (bd) {
      const std::uint32_t* bo = bd->offsets().data();
      const std::uint32_t* bi = bd->indices().data();
      const float *bx = bd->x(), *by = bd->y(), *bz = bd->z(), *bv = bd->volume();
      float bsum = 0.0f;
      for (std::uint32_t k = bo[i]; k < bo[i + 1]; ++k) {
        const std::uint32_t b = bi[k];
        const float dx = x[i] - bx[b], dy = y[i] - by[b], dz = z[i] - bz[b];
        float w, gw;
        Wb.value_and_gradient(std::sqrt(dx * dx + dy * dy + dz * dz), w, gw);
        bsum += bv[b] * w;
        boundary_pair_gradient_[k] = gw;
        const float c = strength * bv[b] * gw;  // s V_b grad W_b / (x_i - x_b)
        bsx += c * dx, bsy += c * dy, bsz += c * dz;
      }
      density += rho0 * strength * bsum;
    }
    rho[i] = density;
    // The rescue below looks at particles inside the fluid only: a lone drop on a wall, held at
    // the collision distance r, reads 20-50% over rest from the wall's samples alone and is
    // pushed off it by any solver (most of the liver pour's over-compressed particles).
    if (off[i + 1] - off[i] >= kMinDivergenceNeighbors) rho_max = std::max(rho_max, density);
    if (bd) {
      boundary_gradient_[3 * i] = bsx;
      boundary_gradient_[3 * i + 1] = bsy;
      boundary_gradient_[3 * i + 2] = bsz;
    }
    const float tx = sx + bsx, ty = sy + bsy, tz = sz + bsz;
    const float denom = tx * tx + ty * ty + tz * tz + sq;
    // A particle whose kernel-gradient sums are small (few neighbours, or at the edge of a
    // boundary's support) would get a huge alpha, and a density error would fling it out at many
    // m/s; its stiffness is capped at a fraction of a full neighbourhood's (about 7 / h^2).
    alpha_[i] = 1.0f / std::max(denom, kMinDenominator / (h * h));
  }
  have_pair_gradients_ = true;  // for compute_non_pressure, on these neighbourhoods
  max_compression_ = rho_max * inv_rho0 - 1.0f;
}

void DfsphSolver::boundary_velocity_terms(const ParticleSet& ps) {
  const BoundarySamples* bd = boundary_;
  const std::int64_t n = static_cast<std::int64_t>(boundary_gradient_.size() / 3);
  boundary_velocity_term_.assign(n, 0.0f);
  if (!bd || bd->still()) return;  // all sample velocities zero
  const std::uint32_t* bo = bd->offsets().data();
  const std::uint32_t* bi = bd->indices().data();
  const float *bvx = bd->vx(), *bvy = bd->vy(), *bvz = bd->vz(), *bv = bd->volume();
  const float *bx = bd->x(), *by = bd->y(), *bz = bd->z();
  const float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  const float* g = boundary_pair_gradient_.data();  // grad W_b = g (x_i - x_b): same positions
  const float strength = boundary_strength_;
  float* out = boundary_velocity_term_.data();
#pragma omp parallel for num_threads(threads_for(settings_.threads, static_cast<std::size_t>(n))) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    float s = 0.0f;
    for (std::uint32_t k = bo[i]; k < bo[i + 1]; ++k) {
      const std::uint32_t b = bi[k];
      s += bv[b] * g[k] * (bvx[b] * (x[i] - bx[b]) + bvy[b] * (y[i] - by[b]) + bvz[b] * (z[i] - bz[b]));
    }
    out[i] = strength * s;
  }
}

float DfsphSolver::predict(const ParticleSet& ps, float dt, bool density, std::vector<float>& err, float* worst) const {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  const float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float* rho = ps.data(Field::Density);
  const std::uint32_t* off = neighbors_.offsets().data();
  const std::uint32_t* nb = neighbors_.indices().data();
  const float inv_rho0 = 1.0f / settings_.rest_density;
  const BoundarySamples* bd = boundary_;
  const float *bgrad = boundary_gradient_.data(), *bvel = boundary_velocity_term_.data();
  err.resize(n);
  double total = 0.0;
  float largest = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : total) reduction(max : largest)
  for (std::int64_t i = 0; i < n; ++i) {
    float div = 0.0f;
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
      const std::uint32_t j = nb[k];
      div += (vx[i] - vx[j]) * gx_[k] + (vy[i] - vy[j]) * gy_[k] + (vz[i] - vz[j]) * gz_[k];
    }
    std::uint32_t count = off[i + 1] - off[i];
    if (bd) {
      // sum_b V_b (v_i - v_b) . grad W_ib = v_i . G_b - sum_b V_b v_b . grad W_ib, both sums fixed
      // during a solve (boundary_velocity_terms).
      const float* G = bgrad + 3 * i;
      div += vx[i] * G[0] + vy[i] * G[1] + vz[i] * G[2] - bvel[i];
      count += bd->offsets()[i + 1] - bd->offsets()[i];
    }
    float e;
    if (density) {
      e = std::max(rho[i] * inv_rho0 + dt * div - 1.0f, 0.0f);
    } else {
      e = count >= kMinDivergenceNeighbors ? std::max(div, 0.0f) : 0.0f;
    }
    err[i] = e;
    total += e;
    largest = std::max(largest, e);
  }
  if (worst) *worst = largest;
  return n > 0 ? static_cast<float>(total / n) : 0.0f;
}

void DfsphSolver::correct(ParticleSet& ps, float factor, bool density) {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  kappa_.resize(n);
  for (std::int64_t i = 0; i < n; ++i) kappa_[i] = err_[i] * alpha_[i] * factor;
  apply_kappa(ps, density);
}

void DfsphSolver::apply_kappa(ParticleSet& ps, bool sum) {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const std::uint32_t* off = neighbors_.offsets().data();
  const std::uint32_t* nb = neighbors_.indices().data();
  const BoundarySamples* bd = boundary_;
  const float* bgrad = boundary_gradient_.data();
  if (sum) {
    kappa_sum_.resize(n, 0.0f);
    for (std::int64_t i = 0; i < n; ++i) kappa_sum_[i] += kappa_[i];
  }
  const float* kap = kappa_.data();
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    const float ki = kap[i];
    float sx = 0, sy = 0, sz = 0;
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
      const std::uint32_t j = nb[k];
      const float c = ki + kap[j];
      sx += c * gx_[k], sy += c * gy_[k], sz += c * gz_[k];
    }
    if (bd) {  // sum_b V_b k_i grad W_ib = k_i G_b
      const float* G = bgrad + 3 * i;
      sx += ki * G[0], sy += ki * G[1], sz += ki * G[2];
    }
    vx[i] -= sx;
    vy[i] -= sy;
    vz[i] -= sz;
  }
}

int DfsphSolver::gauss_seidel_density(ParticleSet& ps, float dt) {
  // Projected Gauss-Seidel on the step's k (Jacobi's update, one particle at a time): particle
  // i's predicted compression from the velocities as they are now, its k changed by the Jacobi
  // amount, but its total (warm start included, kappa_sum_) kept >= 0 so that an over-pressed
  // particle gives pressure back instead of pulling; the change applied at once to i and its
  // neighbours. Measured on the tanks at rest (README): about a tenth of Jacobi's median speed
  // and a third of its fastest.
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float* rho = ps.data(Field::Density);
  const std::uint32_t* off = neighbors_.offsets().data();
  const std::uint32_t* nb = neighbors_.indices().data();
  const float* G = boundary_ ? boundary_gradient_.data() : nullptr;
  const float* bvel = boundary_velocity_term_.data();
  const float inv_rho0 = 1.0f / settings_.rest_density;
  const float* V = volume_.data();
  int sweeps = 0;
  while (sweeps < settings_.max_iterations) {
    double total = 0.0;
    for (std::int64_t i = 0; i < n; ++i) {
      // Particle i's divergence (predict's sums) and sum_j V_j grad W_ij + G_i (apply_kappa's).
      float div = 0.0f, sx = 0.0f, sy = 0.0f, sz = 0.0f;
      for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
        const std::uint32_t j = nb[k];
        div += (vx[i] - vx[j]) * gx_[k] + (vy[i] - vy[j]) * gy_[k] + (vz[i] - vz[j]) * gz_[k];
        sx += gx_[k], sy += gy_[k], sz += gz_[k];
      }
      if (G) {
        div += vx[i] * G[3 * i] + vy[i] * G[3 * i + 1] + vz[i] * G[3 * i + 2] - bvel[i];
        sx += G[3 * i], sy += G[3 * i + 1], sz += G[3 * i + 2];
      }
      const float e = rho[i] * inv_rho0 + dt * div - 1.0f;
      total += std::max(e, 0.0f);
      const float k_old = kappa_sum_[i];
      const float k_new = std::max(k_old + e * alpha_[i] / dt, 0.0f);
      const float d = k_new - k_old;
      if (d == 0.0f) continue;
      kappa_sum_[i] = k_new;
      // apply_kappa's update for a k of d at particle i alone: i's own terms, and each
      // neighbour's (k_j + k_i) term, V_i grad W_ji = -(V_i / V_j) V_j grad W_ij.
      vx[i] -= d * sx, vy[i] -= d * sy, vz[i] -= d * sz;
      for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
        const std::uint32_t j = nb[k];
        const float c = d * (V[i] / V[j]);
        vx[j] += c * gx_[k], vy[j] += c * gy_[k], vz[j] += c * gz_[k];
      }
    }
    ++sweeps;
    if (sweeps >= 2 && total / static_cast<double>(n) <= settings_.density_tolerance) break;
  }
  return sweeps;
}

Status DfsphSolver::compute_forces(ParticleSet& ps, StepStats& stats, BoundarySamples* boundary) {
  if (Status s = build_neighborhoods(ps, boundary, stats); !s) return s;
  const double t0 = omp_get_wtime();
  compute_density_gradients_and_factors(ps);
  const double t1 = omp_get_wtime();
  // Divergence solver: the velocities the step starts with do not compress the fluid.
  const float dt_ref = last_dt_ > 0.0f ? last_dt_ : settings_.max_time_step;
  boundary_velocity_terms(ps);
  int it = 0;
  float e = predict(ps, 1.0f, false, err_) * dt_ref;
  const float e0 = e;
  if (e > settings_.divergence_tolerance) save_velocities(ps);
  while (e > settings_.divergence_tolerance && it < settings_.max_iterations) {
    correct(ps, 1.0f, false);  // k = e alpha / dt, times dt in the update
    ++it;
    e = predict(ps, 1.0f, false, err_) * dt_ref;
    if (!(e <= kDivergenceRunaway * e0)) {
      // Jacobi running away (see kDivergenceRunaway): the step keeps the velocities it began with.
      restore_velocities(ps);
      ++stats.divergence_runaways;
      e = e0;
      break;
    }
  }
  stats.divergence_iterations += it;
  stats.divergence_error = e;
  const double t2 = omp_get_wtime();
  compute_non_pressure(ps);
  max_speed_ = max_speed(ps);
  const double t3 = omp_get_wtime();
  stats.density_ms += 1e3 * (t1 - t0);
  stats.pressure_ms += 1e3 * (t2 - t1);
  stats.force_ms += 1e3 * (t3 - t2);
  return {};
}

void DfsphSolver::save_velocities(const ParticleSet& ps) {
  const std::size_t n = ps.size();
  saved_velocities_.resize(3 * n);
  for (int c = 0; c < 3; ++c) std::copy_n(ps.data(kVelocityFields[c]), n, saved_velocities_.data() + c * n);
}

void DfsphSolver::restore_velocities(ParticleSet& ps) const {
  const std::size_t n = ps.size();
  for (int c = 0; c < 3; ++c) std::copy_n(saved_velocities_.data() + c * n, n, ps.data(kVelocityFields[c]));
}

float DfsphSolver::stable_time_step(const ParticleSet&, StepLimit& limit) const {
  // Force limit (body forces: gravity, surface tension, adhesion; viscosity has its own bound),
  // tighter than WCSPH's 0.25: above ~0.1 sqrt(h / a) the first-order density prediction fails
  // for particles close to boundary samples (measured: a tank at rest starts to boil at
  // dt = 3.5 ms with h = 4 mm and settles at 2 ms).
  return implicit_time_step_bound(0.1f, limit);
}

void DfsphSolver::integrate(ParticleSet& ps, float dt, StepStats& stats) {
  const double t0 = omp_get_wtime();
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  apply_accelerations(ps, dt);
  boundary_velocity_terms(ps);  // the sample velocities of this step (set after compute_forces)
  // Density solver: at least two corrections (Bender & Koschier 2017), then until the mean
  // predicted compression is below the tolerance.
  // Warm start (as in Bender & Koschier's implementation): the pressure a deep column needs is
  // rebuilt from zero by no small number of Jacobi sweeps, so start from the last step's.
  kappa_sum_.assign(n, 0.0f);
  {
    const float* p = ps.data(Field::Pressure);
    const float scale = kWarmStart * dt / settings_.rest_density;
    kappa_.resize(n);
    for (std::int64_t i = 0; i < n; ++i) kappa_[i] = scale * p[i];
    apply_kappa(ps, true);
  }
  const bool rescue = settings_.density_solver == DensitySolver::Jacobi && max_compression_ > kGaussSeidelRescue;
  stats.gauss_seidel_rescues += rescue;
  int it = settings_.density_solver == DensitySolver::GaussSeidel || rescue ? gauss_seidel_density(ps, dt) : 0;
  // Jacobi: the solve; after Gauss-Seidel, a polish should its sweeps have ended above the
  // tolerance (their figure is met during a sweep, this one after it).
  float worst = 0.0f;  // the last prediction's largest
  float e = predict(ps, dt, true, err_, &worst);
  while ((e > settings_.density_tolerance || it < 2) && it < settings_.max_iterations) {
    correct(ps, 1.0f / dt, true);  // k = e alpha / dt^2, times dt in the update
    ++it;
    e = predict(ps, dt, true, err_, &worst);
  }
  stats.pressure_iterations += it;
  stats.density_error = e;
  stats.max_compression = worst;
  // Pressure (Pa) that the corrections of this step amount to: an impulse rho0 k per unit mass
  // spread over dt (divergence and density solver together), for output and validation.
  float* p = ps.data(Field::Pressure);
  const float scale = settings_.rest_density / dt;
  for (std::int64_t i = 0; i < n; ++i) p[i] = scale * kappa_sum_[i];
  const double t1 = omp_get_wtime();
  advance_positions(ps, dt, stats);
  last_dt_ = dt;
  stats.pressure_ms += 1e3 * (t1 - t0);
  stats.integrate_ms += 1e3 * (omp_get_wtime() - t1);
}

}  // namespace hemo
