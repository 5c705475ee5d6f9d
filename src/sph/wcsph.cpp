// Weakly compressible SPH (Becker & Teschner 2007): Tait equation of state, symplectic Euler.
#include <omp.h>

#include <algorithm>
#include <cmath>

#include "hemo/parallel.hpp"
#include "hemo/sph.hpp"

namespace hemo {

WcsphSolver::WcsphSolver(const FluidSettings& settings) : FluidSolver(settings) {}

void WcsphSolver::initialize(const ParticleSet& particles) {
  if (settings_.speed_of_sound > 0.0f) {
    sound_speed_ = settings_.speed_of_sound;
    return;
  }
  const float g = settings_.gravity.norm();
  const Vec3f down = g > 0 ? Vec3f(settings_.gravity / g) : Vec3f(0, 0, -1);
  float height = 0.0f;
  if (settings_.domain.enabled) {
    height = std::abs((settings_.domain.box.hi - settings_.domain.box.lo).dot(down));
  } else if (!particles.empty()) {
    float lo = 1e30f, hi = -1e30f;
    for (std::size_t i = 0; i < particles.size(); ++i) {
      const float h = particles.position(i).dot(down);
      lo = std::min(lo, h);
      hi = std::max(hi, h);
    }
    height = hi - lo;
  }
  sound_speed_ = std::max(1.0f, 10.0f * std::sqrt(2.0f * g * height));
}

Status WcsphSolver::compute_forces(ParticleSet& ps, StepStats& stats, BoundarySamples* boundary) {
  if (sound_speed_ <= 0.0f) initialize(ps);
  if (Status s = build_neighborhoods(ps, boundary, stats); !s) return s;
  const double t2 = omp_get_wtime();
  compute_density(ps);

  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  const float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  const float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float* m = ps.data(Field::Mass);
  const float* rho = ps.data(Field::Density);
  float* p = ps.data(Field::Pressure);
  const float rho0 = settings_.rest_density;
  const float B = rho0 * sound_speed_ * sound_speed_ / settings_.tait_exponent;
  const float gamma = settings_.tait_exponent;
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    // Tait EOS; negative pressure clamped to 0 (no tensile instability at the free surface).
    const float ratio = rho[i] / rho0;
    const float pr = gamma == 7.0f ? B * (ratio * ratio * ratio * ratio * ratio * ratio * ratio - 1.0f)
                                   : B * (std::pow(ratio, gamma) - 1.0f);
    p[i] = std::max(pr, 0.0f);
  }
  const double t3 = omp_get_wtime();
  compute_non_pressure(ps);

  float* ax = ps.data(Field::AX);
  float* ay = ps.data(Field::AY);
  float* az = ps.data(Field::AZ);
  const std::uint32_t* off = neighbors_.offsets().data();
  const std::uint32_t* nb = neighbors_.indices().data();
  const CubicSplineKernel W = kernel_, Wb = boundary_kernel_;
  const float strength = boundary_strength_;
  const float h = kernel_.support();
  const float eps_h2 = 0.01f * h * h;
  const float alpha_ch = settings_.artificial_viscosity * sound_speed_ * h;
  const BoundarySamples* bd = boundary_;
  float amax = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(max : amax)
  for (std::int64_t i = 0; i < n; ++i) {
    const float pi_rho2 = p[i] / (rho[i] * rho[i]);
    float fx = 0, fy = 0, fz = 0;
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
      const std::uint32_t j = nb[k];
      const float dx = x[i] - x[j], dy = y[i] - y[j], dz = z[i] - z[j];
      const float r2 = dx * dx + dy * dy + dz * dz;
      const float gw = W.gradient_factor(std::sqrt(r2));  // grad W_ij = gw * x_ij
      const float vr = (vx[i] - vx[j]) * dx + (vy[i] - vy[j]) * dy + (vz[i] - vz[j]) * dz;
      const float rho_j = rho[j];
      // Pressure (symmetric form, Becker & Teschner eq. 6).
      float coef = -m[j] * (pi_rho2 + p[j] / (rho_j * rho_j)) * gw;
      // Artificial viscosity (Monaghan 1992) on approaching pairs only.
      if (vr < 0.0f) coef += m[j] * alpha_ch * 2.0f / (rho[i] + rho_j) * vr / (r2 + eps_h2) * gw;
      fx += coef * dx;
      fy += coef * dy;
      fz += coef * dz;
    }
    if (bd) {
      // Boundary pressure: the particle's own against the wall (Akinci et al. 2012), with the
      // boundary kernel and strength of the density (boundary.hpp).
      const std::uint32_t* bo = bd->offsets().data();
      const std::uint32_t* bi = bd->indices().data();
      const float *bx = bd->x(), *by = bd->y(), *bz = bd->z(), *bvol = bd->volume();
      for (std::uint32_t k = bo[i]; k < bo[i + 1]; ++k) {
        const std::uint32_t b = bi[k];
        const float dx = x[i] - bx[b], dy = y[i] - by[b], dz = z[i] - bz[b];
        const float coef = -rho0 * strength * bvol[b] * pi_rho2 * Wb.gradient_factor(std::sqrt(dx * dx + dy * dy + dz * dz));
        fx += coef * dx;
        fy += coef * dy;
        fz += coef * dz;
      }
    }
    ax[i] += fx;
    ay[i] += fy;
    az[i] += fz;
    amax = std::max(amax, ax[i] * ax[i] + ay[i] * ay[i] + az[i] * az[i]);
  }
  max_accel_ = std::sqrt(amax);
  max_speed_ = max_speed(ps);
  const double t4 = omp_get_wtime();
  stats.density_ms += 1e3 * (t3 - t2);
  stats.force_ms += 1e3 * (t4 - t3);
  return {};
}

float WcsphSolver::stable_time_step(const ParticleSet&, StepLimit& limit) const {
  const float d = settings_.spacing(), h = kernel_.support();
  float dt = viscous_time_step_bound(limit);
  if (const float c = settings_.cfl * d / (sound_speed_ + max_speed_); c < dt) dt = c, limit = StepLimit::Speed;
  if (max_accel_ > 0.0f)
    if (const float a = 0.25f * std::sqrt(h / max_accel_); a < dt) dt = a, limit = StepLimit::Force;
  return dt;
}

void WcsphSolver::integrate(ParticleSet& ps, float dt, StepStats& stats) {
  const double t0 = omp_get_wtime();
  apply_accelerations(ps, dt);
  advance_positions(ps, dt, stats);
  stats.integrate_ms += 1e3 * (omp_get_wtime() - t0);
}

}  // namespace hemo
