// Position Based Fluids (Macklin & Mueller 2013) in volume-normalised form (V = m / rho0). The
// fluid pairs are the neighbour lists of the step's start, re-evaluated at the moved positions (a
// pair that moves beyond h drops out, one that comes closer from beyond h is missed for this
// step: the CFL bound keeps that to fast impacts). The boundary pairs are each particle's samples
// near its path over the step (build_neighborhoods, BoundaryReach): a sample that the step brought
// within h unlisted was missed by every projection, and at long steps particles running along a
// wall ended at the collision distance and were shot off by the next step's compression (the dam
// break at cfl 2: 23-63% off the experiment; 4-5% with the path's samples).
//
//   C_i = max(rho_i / rho0 - 1, 0),   rho_i / rho0 = sum_j V_j W_ij + sum_b s V_b W_b(p_i - x_b)
//   grad_i C_i = sum_j V_j grad W_ij + sum_b s V_b grad W_b,   grad_j C_i = -V_j grad W_ij
//   lambda_i = -w C_i / (|grad_i C_i|^2 + sum_j |V_j grad W_ij|^2)
//   dp_i = sum_j V_j (lambda_i + lambda_j) grad W_ij + lambda_i sum_b s V_b grad W_b
//
// w is the over-relaxation (FluidSettings::relaxation, 1 = plain Jacobi): successive
// over-relaxation of the Jacobi iterations (Macklin et al. 2014, section 4.2). It scales every
// displacement, not the constraints or the stopping test: the same 0.1% is met in fewer
// projections where Jacobi's steps fall short (a film or pool on tissue: ~3.1 -> ~2.2 per step
// on the real-time pour at w = 1.2).
//
// The denominator is DFSPH's alpha's (dfsph.cpp), with the same floor. The boundary samples stand
// at their end-of-step positions x_b + dt v_b and take the particle's own lambda (Akinci et al.
// 2012, as in DFSPH). The constraint is one-sided: no s_corr, so no attraction at a free surface
// and no denormals from its high power. The pressure written out is the one whose force would
// have made the same displacement: p_i = -rho0 sum_iterations lambda_i / dt^2.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>

#include "pair_lanes.hpp"
#include "hemo/parallel.hpp"
#include "hemo/sph.hpp"

namespace hemo {

using detail::simd::f8;
using detail::simd::splat;
using detail::sph_lanes::hsum8;
using detail::sph_lanes::kLanes;
using detail::sph_lanes::kZeroRecord;
using detail::sph_lanes::load_record_lanes;
using detail::sph_lanes::load_records;
using detail::sph_lanes::SplineLanes;

namespace {

// Smallest constraint-gradient denominator, in units of 1 / h^2 (as DFSPH's kMinDenominator).
constexpr float kMinDenominator = 1.0f;

// The rescue of a capped solve (integrate, FluidSettings::projection_rescue): a step that ends
// its cap with the mean compression above kRescueAbove tolerances projects on until it is below
// kRescueTo tolerances, up to kRescueCap projections in all. The real-time setting's cap of 4
// holds a film but not a pool: Jacobi carries a correction about a neighbour per projection, so
// a column of n layers needs ~n projections a step. Capped, the compression it leaves builds up
// (a 20-layer tank at 1/240 s steps: 2% mean, particles at 1.2 m/s, median 90 mm/s) and PBF turns
// it into velocity (v = displacement / dt): the dam break's 32-layer column blew up. Rescued, the
// tank's median is 1 mm/s (57 projections a step) and the dam break follows the experiment
// (docs/MEASUREMENTS.md). The real-time pour never reaches the trigger (worst mean 0.11%).
constexpr float kRescueAbove = 5.0f;
constexpr float kRescueTo = 2.0f;
constexpr int kRescueCap = 100;

// The fluid pairs of a long solve. The projections read the pairs listed when the step began
// its solve (within h, at the predicted positions, or with pairs_at_prediction off at the step's
// start), and a solve of many projections moves particles by more than its lists hold: a
// step that goes on past kRelistFrom projections lists the pairs again at the projected
// positions, and again every kRelistEvery projections. Measured (dam break at the real-time
// settings, driver): at 48 / 56 particles per a the rescued steps (~90 projections) saw at their
// start thousands of particles 2-5x the rest density near the floor that their lists had not
// held, and the runs went 7.6% (4.1 m/s) and 99% (11 m/s) off, 48 per a short non-finite; with
// the pairs relisted every 5 projections 3.9% / 3.9% / 3.9% (1.1-2.0 m/s), every projection
// relisted the same (these with the start's lists). Lists of 1.5 h at the start, or lists at
// the predicted positions alone, did not hold them (docs/MEASUREMENTS.md). A step of at most
// kRelistFrom projections (the real-time pour's: 4 at most, the rescue never triggered) keeps
// the lists it began with.
// The relisting waits until some particle is kRelistMoved h from where its pairs were listed: a
// pair then missed is still 0.8 h apart, where the cubic spline is below 2% of its peak. A deep
// pool at rest moves far less (the full PBF tank at the defaults, 75 projections a step: under
// 0.04 h a step once settled) and keeps its lists: relisted every 5 projections its median
// speed was 2.9 mm/s against 0.37-0.42 (4,157 / 1,051 of 4,732 particles above the limit). The
// dam breaks above read the same with any wait from 0.1 h to 0.5 h.
constexpr int kRelistFrom = 4;
constexpr int kRelistEvery = 5;
constexpr float kRelistMoved = 0.1f;

}  // namespace

PbfSolver::PbfSolver(const FluidSettings& settings) : FluidSolver(settings) {
  lanes_viscosity_ = true;
  boundary_lists_cover_motion_ = true;
}

Status PbfSolver::compute_forces(ParticleSet& ps, StepStats& stats, BoundarySamples* boundary) {
  // Nothing below changes a velocity: the fastest speed is the step's start's, which the
  // boundary's path lists (build_neighborhoods) read too.
  max_speed_ = max_speed(ps);
  if (Status s = build_neighborhoods(ps, boundary, stats); !s) return s;
  const double t0 = omp_get_wtime();
  compute_density(ps, true);  // the gradients are read again by compute_non_pressure
  const double t1 = omp_get_wtime();
  compute_non_pressure(ps);
  stats.density_ms += 1e3 * (t1 - t0);
  stats.force_ms += 1e3 * (omp_get_wtime() - t1);
  return {};
}

float PbfSolver::stable_time_step(const ParticleSet&, StepLimit& limit) const {
  // The explicit non-pressure accelerations (adhesion, cohesion) move a particle by a dt^2 per
  // step: at most h / 16 per step from rest, as WCSPH's bound.
  return implicit_time_step_bound(0.25f, limit);
}

template <bool kLambdas>
float PbfSolver::constraint_pass(const ParticleSet& ps, bool all) {
  using namespace detail::simd;
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  const float* rec = predicted_.data();  // x, y, z, V per particle
  const std::uint32_t* off = pair_offsets();
  const std::uint32_t* nb = pair_indices();
  const std::uint32_t* goff = gradient_offsets_.data();
  const std::uint8_t* moved = moved_.data();
  const SplineLanes W(kernel_), Wb(boundary_kernel_);
  const float w0 = kernel_.value_at_zero();
  const float strength = boundary_strength_;
  const float h = kernel_.support();
  const float relax = settings_.relaxation;
  const BoundarySamples* bd = boundary_;
  const std::uint32_t* bo = bd ? bd->offsets().data() : nullptr;
  const float* brec = boundary_records_.data();
  const f8 s = splat(strength);
  // One kernel for the fluid and the boundary (akinci): a block may hold both kinds of pair.
  const bool shared = bd && boundary_kernel_.support() == kernel_.support();
  const f8 lane{0, 1, 2, 3, 4, 5, 6, 7};
  float* lam = lambda_.data();
  float* compression = compression_.data();
  float* factors = pair_factor_.data();
  double total = 0.0;
  float worst = 0.0f;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : total) reduction(max : worst)
  for (std::int64_t i = 0; i < n; ++i) {
    if (!all) {
      // Neither the particle nor any neighbour moved in the last projection: its density,
      // gradients and lambda are those of the last pass (the one-sided constraint leaves the
      // uncompressed parts of the fluid, a falling stream, its spreading front, where they are).
      bool dirty = moved[i] != 0;
      for (std::uint32_t k = off[i]; k < off[i + 1] && !dirty; ++k) dirty = moved[nb[k]] != 0;
      if (!dirty) {
        total += compression[i];
        worst = std::max(worst, compression[i]);
        continue;
      }
    }
    const float* ri = rec + 4 * i;
    const f8 xi = splat(ri[0]), yi = splat(ri[1]), zi = splat(ri[2]);
    f8 sx{}, sy{}, sz{}, sq{}, dens{};
    f8 gbx{}, gby{}, gbz{};  // the boundary's gradient sum, kept apart for the projection
    // The pairs' gradient factors in blocks of eight from a start at a multiple of eight
    // (gradient_offsets_): whole stores, where a masked store of the last, partial block cost
    // several times more.
    float* ci = factors + goff[i];
    // A block of neighbours with volumes V: its offsets, their squared lengths and the gradient
    // factors V g (stored at ci) of the fluid's kernel; the density's sum.
    f8 dx, dy, dz, r2, c;
    auto block = [&](f8 xj, f8 yj, f8 zj, f8 V) {
      dx = xi - xj, dy = yi - yj, dz = zi - zj;
      r2 = dx * dx + dy * dy + dz * dz;
      f8 w, g;
      W.eval(vsqrt(r2), w, g);
      dens += V * w;
      if constexpr (kLambdas) {
        c = V * g;
        std::memcpy(ci, &c, sizeof c);
      }
    };
    const std::uint32_t fe = off[i + 1];
    std::uint32_t k = off[i];
    for (; k + 8 <= fe; k += 8, ci += 8) {  // whole blocks of fluid neighbours
      f8 xj, yj, zj, Vj;
      load_records(rec, nb + k, 8, kZeroRecord, xj, yj, zj, Vj);
      block(xj, yj, zj, Vj);
      if constexpr (kLambdas) {
        sx += c * dx, sy += c * dy, sz += c * dz;
        sq += c * c * r2;
      }
    }
    std::uint32_t bk = bd ? bo[i] : 0;
    const std::uint32_t be = bd ? bo[i + 1] : 0;
    if (const std::uint32_t rest = fe - k; rest > 0) {
      // The fluid's last, partial block; with one kernel for both (akinci), its free lanes take
      // the particle's first boundary samples (~14% fewer blocks in all). Lanes past both read a
      // zero volume: they add nothing, and store zero gradients (the fluid's lanes' factors are
      // stored; the others land in the padding of the particle's slots).
      const std::uint32_t m = shared ? std::min<std::uint32_t>(8 - rest, be - bk) : 0;
      const float* pj[8];
      for (std::uint32_t l = 0; l < 8; ++l)
        pj[l] = l < rest       ? rec + 4 * static_cast<std::size_t>(nb[k + l])
                : l < rest + m ? brec + 4 * static_cast<std::size_t>(bk + l - rest)
                               : kZeroRecord;
      f8 xj, yj, zj, Vj;
      load_record_lanes(pj, xj, yj, zj, Vj);
      const auto fluid = lane < static_cast<float>(rest);
      block(xj, yj, zj, fluid ? Vj : s * Vj);
      if constexpr (kLambdas) {
        const f8 cf = fluid ? c : f8{}, cb = fluid ? f8{} : c;
        sx += cf * dx, sy += cf * dy, sz += cf * dz;
        sq += cf * cf * r2;
        gbx += cb * dx, gby += cb * dy, gbz += cb * dz;
      }
      bk += m;
    }
    for (; bk < be; bk += 8) {  // the boundary's samples at their end-of-step positions
      const std::uint32_t len = std::min<std::uint32_t>(8, be - bk);
      f8 bxj, byj, bzj, V;  // V zero beyond len
      load_records(brec + 4 * static_cast<std::size_t>(bk), kLanes, len, kZeroRecord, bxj, byj, bzj, V);
      const f8 dx = xi - bxj, dy = yi - byj, dz = zi - bzj;
      f8 w, g;
      Wb.eval(vsqrt(dx * dx + dy * dy + dz * dz), w, g);
      const f8 sV = s * V;
      dens += sV * w;
      if constexpr (kLambdas) {
        const f8 c = sV * g;
        gbx += c * dx, gby += c * dy, gbz += c * dz;
      }
    }
    // All eight sums in one reduction: density, the fluid's gradient sum, its squares, the
    // boundary's gradient sum (without the lambdas, the density's lane sum is the same tree of
    // adds, so a stopping test reads the compressions a full pass would).
    const f8 sums = hsum8({dens, sx, sy, sz, sq, gbx, gby, gbz});
    const float density = ri[3] * w0 + sums[0];
    const float C = std::max(density - 1.0f, 0.0f);
    compression[i] = C;
    total += C;
    worst = std::max(worst, C);
    if constexpr (!kLambdas) continue;
    const float bsx = sums[5], bsy = sums[6], bsz = sums[7];
    if (bd) {
      boundary_gradient_[3 * i] = bsx;
      boundary_gradient_[3 * i + 1] = bsy;
      boundary_gradient_[3 * i + 2] = bsz;
    }
    const float tx = sums[1] + bsx, ty = sums[2] + bsy, tz = sums[3] + bsz;
    const float denom = std::max(tx * tx + ty * ty + tz * tz + sums[4], kMinDenominator / (h * h));
    lam[i] = -relax * C / denom;
  }
  worst_compression_ = worst;
  return n > 0 ? static_cast<float>(total / static_cast<double>(n)) : 0.0f;
}

void PbfSolver::boundary_records(const ParticleSet& ps, float dt) {
  const BoundarySamples* bd = boundary_;
  if (!bd) return;
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const std::uint32_t* bo = bd->offsets().data();
  const std::uint32_t* bi = bd->indices().data();
  const float* src = bd->records();
  const float *bvx = bd->vx(), *bvy = bd->vy(), *bvz = bd->vz();
  const bool moving = !bd->still();  // a still surface's velocities are zero
  boundary_records_.resize(4 * static_cast<std::size_t>(bo[n]));
  float* rec = boundary_records_.data();
  // One flat loop over every listed pair (the lists lie back to back): a loop per particle
  // ended at an unpredictable count each time.
  const std::int64_t pairs = static_cast<std::int64_t>(bo[n]);
  const int threads = threads_for(settings_.threads, ps.size());
  if (moving) {
#pragma omp parallel for num_threads(threads) schedule(static)
    for (std::int64_t k = 0; k < pairs; ++k) {
      const std::uint32_t b = bi[k];
      float* r = rec + 4 * k;
      std::memcpy(r, src + 4 * static_cast<std::size_t>(b), 4 * sizeof(float));
      r[0] += dt * bvx[b], r[1] += dt * bvy[b], r[2] += dt * bvz[b];
    }
  } else {
#pragma omp parallel for num_threads(threads) schedule(static)
    for (std::int64_t k = 0; k < pairs; ++k)
      std::memcpy(rec + 4 * k, src + 4 * static_cast<std::size_t>(bi[k]), 4 * sizeof(float));
  }
}

void PbfSolver::projection_pass(const ParticleSet& ps) {
  using namespace detail::simd;
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  const std::uint32_t* off = pair_offsets();
  const std::uint32_t* nb = pair_indices();
  const std::uint32_t* goff = gradient_offsets_.data();
  const float* lam = lambda_.data();
  const float* G = boundary_ ? boundary_gradient_.data() : nullptr;
  const float* factors = pair_factor_.data();
  float* rec = predicted_.data();
  float* lsum = lambda_sum_.data();
  std::uint8_t* moved = moved_.data();
  // Jacobi: every displacement from the same lambdas and gradients, then all applied.
  std::vector<float>& d = scratch_;
  d.resize(3 * static_cast<std::size_t>(n));
#pragma omp parallel num_threads(threads)
  {
#pragma omp for schedule(static)
    for (std::int64_t i = 0; i < n; ++i) {
      const float li = lam[i];
      const float xi = rec[4 * i], yi = rec[4 * i + 1], zi = rec[4 * i + 2];
      // The gradient V_j grad W_ij from its factor and the positions (as the constraint pass
      // formed it): the factors are a quarter of the three components' memory traffic.
      const float* ci = factors + goff[i] - off[i];
      float dx = 0, dy = 0, dz = 0;
      for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
        const std::uint32_t j = nb[k];
        const float c = li + lam[j];
        const float* rj = rec + 4 * static_cast<std::size_t>(j);
        const float gx = ci[k] * (xi - rj[0]), gy = ci[k] * (yi - rj[1]), gz = ci[k] * (zi - rj[2]);
        dx += c * gx, dy += c * gy, dz += c * gz;
      }
      if (G) dx += li * G[3 * i], dy += li * G[3 * i + 1], dz += li * G[3 * i + 2];
      d[3 * i] = dx, d[3 * i + 1] = dy, d[3 * i + 2] = dz;
      moved[i] = dx != 0.0f || dy != 0.0f || dz != 0.0f;
      lsum[i] += li;
    }
#pragma omp for schedule(static)
    for (std::int64_t i = 0; i < n; ++i) {
      rec[4 * i] += d[3 * i];
      rec[4 * i + 1] += d[3 * i + 1];
      rec[4 * i + 2] += d[3 * i + 2];
    }
  }
}

void PbfSolver::size_pair_slots(std::int64_t n) {
  // Each particle's pair gradients start at a multiple of eight.
  gradient_offsets_.resize(n + 1);
  gradient_offsets_[0] = 0;
  const std::uint32_t* off = pair_offsets();
  for (std::int64_t i = 0; i < n; ++i)
    gradient_offsets_[i + 1] = gradient_offsets_[i] + ((off[i + 1] - off[i] + 7u) & ~7u);
  pair_factor_.resize(gradient_offsets_[n]);
}

void PbfSolver::relist_at_projected_positions(const ParticleSet& ps) {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const float* pred = predicted_.data();
  const int threads = threads_for(settings_.threads, ps.size());
  projected_x_.resize(n), projected_y_.resize(n), projected_z_.resize(n);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t i = 0; i < n; ++i)
    projected_x_[i] = pred[4 * i], projected_y_[i] = pred[4 * i + 1], projected_z_[i] = pred[4 * i + 2];
  GridSettings gs;
  gs.cell_size = kernel_.support();
  gs.threads = settings_.threads;
  // (A build that fails, e.g. positions spread over more cells than the grid takes, keeps the
  // lists the solve had: the step then runs as it would have without the relisting.)
  if (!projected_grid_.build(projected_x_.data(), projected_y_.data(), projected_z_.data(), n, gs).ok()) return;
  projected_slots_.build(projected_grid_, kernel_.support(), settings_.threads);
  // The lists are the grid's sorted slots': slot s is particle order[s], and so are its entries.
  const auto order = projected_grid_.order();
  const std::uint32_t* so = projected_slots_.offsets().data();
  const std::uint32_t* si = projected_slots_.indices().data();
  pair_offsets_.assign(n + 1, 0);
  for (std::int64_t s = 0; s < n; ++s) pair_offsets_[order[s] + 1] = so[s + 1] - so[s];
  for (std::int64_t i = 0; i < n; ++i) pair_offsets_[i + 1] += pair_offsets_[i];
  pair_indices_.resize(pair_offsets_[n]);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t s = 0; s < n; ++s) {
    std::uint32_t* out = pair_indices_.data() + pair_offsets_[order[s]];
    for (std::uint32_t k = so[s]; k < so[s + 1]; ++k) *out++ = order[si[k]];
  }
  relisted_ = true;
  size_pair_slots(n);
}

float PbfSolver::max_listed_displacement(const ParticleSet& ps) const {
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const float* pred = predicted_.data();
  const float* x = relisted_ ? projected_x_.data() : ps.data(Field::X);
  const float* y = relisted_ ? projected_y_.data() : ps.data(Field::Y);
  const float* z = relisted_ ? projected_z_.data() : ps.data(Field::Z);
  float d2 = 0.0f;
#pragma omp parallel for num_threads(threads_for(settings_.threads, ps.size())) schedule(static) reduction(max : d2)
  for (std::int64_t i = 0; i < n; ++i) {
    const float dx = pred[4 * i] - x[i], dy = pred[4 * i + 1] - y[i], dz = pred[4 * i + 2] - z[i];
    d2 = std::max(d2, dx * dx + dy * dy + dz * dz);
  }
  return std::sqrt(d2);
}

void PbfSolver::integrate(ParticleSet& ps, float dt, StepStats& stats) {
  const double t0 = omp_get_wtime();
  const std::int64_t n = static_cast<std::int64_t>(ps.size());
  const int threads = threads_for(settings_.threads, ps.size());
  const float *x = ps.data(Field::X), *y = ps.data(Field::Y), *z = ps.data(Field::Z);
  float *vx = ps.data(Field::VX), *vy = ps.data(Field::VY), *vz = ps.data(Field::VZ);
  const float *ax = ps.data(Field::AX), *ay = ps.data(Field::AY), *az = ps.data(Field::AZ);
  const float* m = ps.data(Field::Mass);
  const float inv_rho0 = 1.0f / settings_.rest_density;
  predicted_.resize(4 * n);
  float* pred = predicted_.data();
  // The accelerations' velocity (apply_accelerations' update) and the predicted position, in one
  // pass on every thread (the prediction alone was a serial loop).
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    vx[i] += dt * ax[i];
    vy[i] += dt * ay[i];
    vz[i] += dt * az[i];
    pred[4 * i] = x[i] + dt * vx[i];
    pred[4 * i + 1] = y[i] + dt * vy[i];
    pred[4 * i + 2] = z[i] + dt * vz[i];
    pred[4 * i + 3] = m[i] * inv_rho0;
  }
  relisted_ = false;
  if (settings_.pairs_at_prediction) relist_at_projected_positions(ps);  // sizes the pair slots
  if (!relisted_) size_pair_slots(n);  // (also where that grid could not be built)
  boundary_gradient_.resize(boundary_ ? 3 * n : 0);  // written for every particle by the first constraint pass
  lambda_.resize(n);
  compression_.resize(n);
  moved_.resize(n);
  lambda_sum_.assign(n, 0.0f);
  int it = 0;
  boundary_records(ps, dt);
  const float tol = settings_.density_tolerance;
  int cap = settings_.max_iterations;
  float target = tol;
  float e = constraint_pass<true>(ps, /*all=*/true), e_before = 0.0f;
  while (e > target && it < cap) {
    projection_pass(ps);
    ++it;
    // The pass after the last projection is a stopping test alone: at the cap, and where the
    // last two errors' ratio predicts the target met, it sums the compressions without the
    // lambdas (~40% of a pass). A wrong prediction costs that much again: the full pass follows
    // at the same positions, with the same compressions, so the flow does not depend on it.
    const bool last = it == cap || (e_before > 0.0f && e * (e / e_before) <= target);
    e_before = e;
    if (last) {
      e = constraint_pass<false>(ps, /*all=*/false);
      if (it == cap && settings_.projection_rescue && cap < kRescueCap && e > kRescueAbove * tol) {
        // The rescue: the cap left the fluid over kRescueAbove tolerances compressed.
        ++stats.projection_rescues;
        cap = kRescueCap;
        target = kRescueTo * tol;
      }
      if (e <= target || it == cap) break;
    }
    if (it >= kRelistFrom && (it - kRelistFrom) % kRelistEvery == 0 &&
        max_listed_displacement(ps) > kRelistMoved * kernel_.support()) {
      // A long solve: the pairs that its projections brought within h are listed (see kRelistFrom).
      relist_at_projected_positions(ps);
      ++stats.pair_relistings;
      e = constraint_pass<true>(ps, /*all=*/true);
      e_before = 0.0f;
      continue;
    }
    e = constraint_pass<true>(ps, /*all=*/false);
  }
  stats.pressure_iterations += it;
  stats.density_error = e;
  stats.max_compression = worst_compression_;
  // The velocity that carries the particle to its projected position; advance_positions then
  // moves it there (plus the XSPH offset) and applies the domain and sinks.
  const float inv_dt = 1.0f / dt;
  float* p = ps.data(Field::Pressure);
  const float scale = -settings_.rest_density * inv_dt * inv_dt;
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    vx[i] = (pred[4 * i] - x[i]) * inv_dt;
    vy[i] = (pred[4 * i + 1] - y[i]) * inv_dt;
    vz[i] = (pred[4 * i + 2] - z[i]) * inv_dt;
    p[i] = scale * lambda_sum_[i];
  }
  const double t1 = omp_get_wtime();
  advance_positions(ps, dt, stats);
  stats.pressure_ms += 1e3 * (t1 - t0);
  stats.integrate_ms += 1e3 * (omp_get_wtime() - t1);
}

}  // namespace hemo
