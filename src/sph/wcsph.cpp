#include "hemo/sph.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "hemo/parallel.hpp"

namespace hemo {
namespace {

bool finite3(const Vec3f& v) { return v.allFinite(); }

template <class T>
Status bad(const char* name, T value, const char* expected) {
  std::ostringstream s;
  s << "fluid setting '" << name << "' = " << value << " is invalid: expected " << expected;
  return Status::error(s.str());
}

}  // namespace

Status FluidSettings::validate() const {
  if (!(particle_radius > 1e-6f && particle_radius < 1.0f))
    return bad("particle_radius", particle_radius, "a radius between 1e-6 and 1 m");
  if (!(support_factor >= 2.0f && support_factor <= 8.0f))
    return bad("support_factor", support_factor, "2..8 (4 is standard)");
  if (!(rest_density > 1.0f && rest_density < 1e5f))
    return bad("rest_density", rest_density, "1..1e5 kg/m^3");
  if (!(dynamic_viscosity >= 0.0f && dynamic_viscosity < 1e3f))
    return bad("dynamic_viscosity", dynamic_viscosity, "0..1e3 Pa s");
  if (!(artificial_viscosity >= 0.0f && artificial_viscosity <= 1.0f))
    return bad("artificial_viscosity", artificial_viscosity, "0..1");
  if (!(xsph >= 0.0f && xsph <= 1.0f)) return bad("xsph", xsph, "0..1");
  if (!(speed_of_sound >= 0.0f && speed_of_sound < 1e4f))
    return bad("speed_of_sound", speed_of_sound, "0 (automatic) or a speed below 1e4 m/s");
  if (!(tait_exponent >= 1.0f && tait_exponent <= 7.0f))
    return bad("tait_exponent", tait_exponent, "1..7");
  if (!finite3(gravity) || gravity.norm() > 1e4f)
    return Status::error("fluid setting 'gravity' must be finite and below 1e4 m/s^2");
  if (!(cfl > 0.0f && cfl <= 1.0f)) return bad("cfl", cfl, "0 < cfl <= 1");
  if (!(max_time_step > 0.0f && max_time_step <= 1.0f))
    return bad("max_time_step", max_time_step, "0 < dt <= 1 s");
  if (domain.enabled) {
    if (!finite3(domain.box.lo) || !finite3(domain.box.hi) ||
        ((domain.box.hi - domain.box.lo).array() < 2.0f * particle_radius).any())
      return Status::error("fluid setting 'domain': box must be finite and wider than a particle");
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

WcsphSolver::WcsphSolver(const FluidSettings& settings)
    : settings_(settings), kernel_(settings.support()), grid_cell_(settings.support()) {}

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

Status WcsphSolver::compute_forces(ParticleSet& ps, StepStats& stats) {
  if (sound_speed_ <= 0.0f) initialize(ps);
  const int threads = resolve_threads(settings_.threads);
  double t0 = omp_get_wtime();
  GridSettings gs;
  gs.cell_size = grid_cell_;
  gs.threads = settings_.threads;
  if (Status s = grid_.build(ps.data(Field::X), ps.data(Field::Y), ps.data(Field::Z), ps.size(), gs);
      !s)
    return s;
  ps.permute(grid_.order());
  grid_.relabel_identity();
  double t1 = omp_get_wtime();
  neighbors_.build(grid_, kernel_.support(), settings_.threads);
  double t2 = omp_get_wtime();

  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  const float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float* m = ps.data(Field::Mass);
  float* rho = ps.data(Field::Density);
  float* p = ps.data(Field::Pressure);
  const float rho0 = settings_.rest_density;
  const float B = rho0 * sound_speed_ * sound_speed_ / settings_.tait_exponent;
  const float gamma = settings_.tait_exponent;
  const std::uint32_t* off = neighbors_.offsets().data();
  const std::uint32_t* nb = neighbors_.indices().data();
  const CubicSplineKernel W = kernel_;

#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    float sum = m[i] * W.value_at_zero();
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
      const std::uint32_t j = nb[k];
      const float dx = x[i] - x[j], dy = y[i] - y[j], dz = z[i] - z[j];
      sum += m[j] * W.value(std::sqrt(dx * dx + dy * dy + dz * dz));
    }
    rho[i] = sum;
    // Tait EOS; negative pressure clamped to 0 (no tensile instability at the free surface).
    const float ratio = sum / rho0;
    const float pr = gamma == 7.0f ? B * (ratio * ratio * ratio * ratio * ratio * ratio * ratio - 1.0f)
                                   : B * (std::pow(ratio, gamma) - 1.0f);
    p[i] = std::max(pr, 0.0f);
  }
  double t3 = omp_get_wtime();

  float* ax = ps.data(Field::AX);
  float* ay = ps.data(Field::AY);
  float* az = ps.data(Field::AZ);
  const float h = kernel_.support();
  const float eps_h2 = 0.01f * h * h;
  const float mu2 = 2.0f * settings_.dynamic_viscosity;
  const float alpha_ch = settings_.artificial_viscosity * sound_speed_ * h;
  const Vec3f g = settings_.gravity;
  const float xsph = settings_.xsph;
  if (xsph > 0.0f) xsph_dv_.assign(3 * n, 0.0f);
  float amax = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(max : amax)
  for (std::int64_t i = 0; i < n; ++i) {
    const float pi_rho2 = p[i] / (rho[i] * rho[i]);
    float fx = 0, fy = 0, fz = 0, sx = 0, sy = 0, sz = 0;
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
      const std::uint32_t j = nb[k];
      const float dx = x[i] - x[j], dy = y[i] - y[j], dz = z[i] - z[j];
      const float r2 = dx * dx + dy * dy + dz * dz;
      const float gw = W.gradient_factor(std::sqrt(r2));  // grad W_ij = gw * x_ij
      const float dvx = vx[i] - vx[j], dvy = vy[i] - vy[j], dvz = vz[i] - vz[j];
      const float vr = dvx * dx + dvy * dy + dvz * dz;
      const float rho_j = rho[j];
      // Pressure (symmetric form, Becker & Teschner eq. 6).
      float coef = -m[j] * (pi_rho2 + p[j] / (rho_j * rho_j)) * gw;
      // Artificial viscosity (Monaghan 1992) on approaching pairs only.
      if (vr < 0.0f) coef += m[j] * alpha_ch * 2.0f / (rho[i] + rho_j) * vr / (r2 + eps_h2) * gw;
      fx += coef * dx;
      fy += coef * dy;
      fz += coef * dz;
      // Physical viscosity (Morris et al. 1997): mu Laplacian of v, x_ij . grad W = gw r^2.
      const float visc = m[j] * mu2 / (rho[i] * rho_j) * gw * r2 / (r2 + eps_h2);
      fx += visc * dvx;
      fy += visc * dvy;
      fz += visc * dvz;
      if (xsph > 0.0f) {
        const float w = m[j] * 2.0f / (rho[i] + rho_j) * W.value(std::sqrt(r2));
        sx -= w * dvx;
        sy -= w * dvy;
        sz -= w * dvz;
      }
    }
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
  float vmax = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(max : vmax)
  for (std::int64_t i = 0; i < n; ++i) vmax = std::max(vmax, vx[i] * vx[i] + vy[i] * vy[i] + vz[i] * vz[i]);
  max_speed_ = std::sqrt(vmax);
  double t4 = omp_get_wtime();
  stats.grid_ms += 1e3 * (t1 - t0);
  stats.neighbor_ms += 1e3 * (t2 - t1);
  stats.density_ms += 1e3 * (t3 - t2);
  stats.force_ms += 1e3 * (t4 - t3);
  return {};
}

float WcsphSolver::stable_time_step(const ParticleSet&) const {
  const float d = settings_.spacing(), h = kernel_.support();
  float dt = settings_.max_time_step;
  dt = std::min(dt, settings_.cfl * d / (sound_speed_ + max_speed_));
  if (max_accel_ > 0.0f) dt = std::min(dt, 0.25f * std::sqrt(h / max_accel_));
  const float nu = settings_.dynamic_viscosity / settings_.rest_density;
  if (nu > 0.0f) dt = std::min(dt, 0.125f * h * h / nu);
  return dt;
}

void WcsphSolver::integrate(ParticleSet& ps, float dt, StepStats& stats) {
  const double t0 = omp_get_wtime();
  const int threads = resolve_threads(settings_.threads);
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  ps.store_previous_positions();
  float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float *ax = ps.data(Field::AX), *ay = ps.data(Field::AY), *az = ps.data(Field::AZ);
  const bool xsph = settings_.xsph > 0.0f && xsph_dv_.size() == static_cast<std::size_t>(3 * n);
  const BoxDomain& dom = settings_.domain;
  const Vec3f lo = dom.box.lo + Vec3f::Constant(settings_.particle_radius);
  const Vec3f hi = dom.box.hi - Vec3f::Constant(settings_.particle_radius);
  remove_flags_.assign(n, 0);
  const bool kill = !settings_.kill_box.empty();
  std::size_t non_finite = 0, outside = 0;
  float vmax = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : non_finite, outside) reduction(max : vmax)
  for (std::int64_t i = 0; i < n; ++i) {
    Vec3f v(vx[i] + dt * ax[i], vy[i] + dt * ay[i], vz[i] + dt * az[i]);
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
    if (kill && !settings_.kill_box.contains(pos)) {
      remove_flags_[i] = 1;
      ++outside;
    }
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
  stats.integrate_ms += 1e3 * (omp_get_wtime() - t0);
}

Status WcsphSolver::step(ParticleSet& ps, float max_dt, StepStats& stats) {
  if (Status s = compute_forces(ps, stats); !s) return s;
  integrate(ps, std::min(max_dt, stable_time_step(ps)), stats);
  remove_flagged_particles(ps);
  return {};
}

std::size_t WcsphSolver::remove_flagged_particles(ParticleSet& ps) {
  if (pending_removals_ == 0 || remove_flags_.size() != ps.size()) return 0;
  pending_removals_ = 0;
  return ps.remove_flagged(remove_flags_);
}

}  // namespace hemo
