#include "validation.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>

#include "workloads.hpp"

namespace hemo::apps {
namespace {

constexpr float kG = 9.81f;
constexpr std::size_t kFrontNeighbours = 4;

void add_quad(SurfaceMesh& m, const Vec3f& a, const Vec3f& b, const Vec3f& c, const Vec3f& d) {
  const auto base = static_cast<std::uint32_t>(m.vertices.size());
  m.vertices.insert(m.vertices.end(), {a, b, c, d});
  m.triangles.push_back({base, base + 1, base + 2});
  m.triangles.push_back({base, base + 2, base + 3});
}

/// Steps sim until time t_end, calling observe(sim) after every step; fills the cost figures.
template <class F>
Status run(Simulation& sim, double t_end, float max_dt, RunCost& cost, F&& observe) {
  cost.particles = sim.particles().size();
  double dt_sum = 0.0, it_sum = 0.0;
  const double t0 = omp_get_wtime();
  float last_dt = max_dt;
  while (true) {
    // Within two steps of the end, the rest in two equal halves: a sliver of a last step asks the
    // implicit solver to undo the residual compression within microseconds (measured: the tank's
    // speeds jumped 5x and its floor reading by 8%). The comparisons allow for rounding: a rest
    // that equals the last step to within it is that step, and the run is over when less than a
    // thousandth of a step is left (exact ones let rounding halve the steps again and again,
    // 1.3 -> 0.66 -> 0.33 -> 0.17 ms, and the tank's floor read 37% high at some end times).
    const double left = t_end - sim.time();
    if (left <= 1e-3 * last_dt) break;
    const float cap = left <= 1.001 * last_dt ? static_cast<float>(left)
                      : left < 2.0 * last_dt  ? static_cast<float>(0.5 * left)
                                              : max_dt;
    SimulationStepStats st;
    if (Status s = sim.step(std::min(max_dt, cap), st); !s) {
      cost.error = s.message();
      return s;
    }
    ++cost.steps;
    last_dt = st.fluid.dt;
    dt_sum += st.fluid.dt;
    it_sum += st.fluid.pressure_iterations;
    cost.max_density_error = std::max(cost.max_density_error, st.fluid.density_error);
    cost.pair_relistings += st.fluid.pair_relistings;
    cost.max_speed = std::max(cost.max_speed, st.fluid.max_speed);
    if (st.fluid.removed_non_finite > 0) {
      cost.error = "a particle's state became non-finite at t = " + std::to_string(sim.time());
      return Status::error(cost.error);
    }
    observe(sim);
  }
  cost.wall_s = omp_get_wtime() - t0;
  cost.simulated_s = sim.time();
  cost.mean_dt_ms = cost.steps ? 1e3 * dt_sum / cost.steps : 0.0;
  cost.mean_pressure_iterations = cost.steps ? it_sum / cost.steps : 0.0;
  return {};
}

/// The validation runs' --dfsph-cfl, --relaxation, --max-dt and --iterations (see ImplicitOverrides).
void apply_overrides(FluidSettings& f, const ImplicitOverrides& o) {
  const bool implicit = f.solver != SolverKind::Wcsph;
  if (implicit && o.cfl > 0.0f) f.cfl = o.cfl;
  if (f.solver == SolverKind::Pbf && o.relaxation > 0.0f) f.relaxation = o.relaxation;
  if (implicit && o.max_time_step > 0.0f) f.max_time_step = o.max_time_step;
  if (implicit && o.max_iterations > 0) f.max_iterations = o.max_iterations;
  f.projection_rescue = o.projection_rescue;
  f.pairs_at_prediction = o.pairs_at_prediction;
}

}  // namespace

ImplicitOverrides realtime_pbf_overrides() {
  FluidSettings f;
  set_realtime_pbf(f);
  ImplicitOverrides o{f.cfl, f.relaxation, f.max_time_step, f.max_iterations};
  o.projection_rescue = f.projection_rescue;
  o.pairs_at_prediction = f.pairs_at_prediction;
  return o;
}

namespace {

/// Quads along a box edge of length e split into tiles of at most `tile` (0: one).
double quads_along(float e, float tile) { return tile > 0.0f ? std::max(1.0f, std::ceil(e / tile)) : 1.0f; }

/// One face of a box: corner o, edge vectors eu and ev (facing eu x ev), split into quads of at
/// most `tile` (0: one quad).
void add_face(SurfaceMesh& m, const Vec3f& o, const Vec3f& eu, const Vec3f& ev, float tile) {
  const int nu = static_cast<int>(quads_along(eu.norm(), tile)), nv = static_cast<int>(quads_along(ev.norm(), tile));
  const Vec3f du = eu / float(nu), dv = ev / float(nv);
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const Vec3f a = o + eu * (float(i) / nu) + ev * (float(j) / nv);
      add_quad(m, a, a + du, a + du + dv, a + dv);
    }
}

}  // namespace

SimulationSettings tank_settings(SolverKind solver, float r, const Vec3f& lo, const Vec3f& hi, int threads,
                                 ImplicitOverrides implicit, BoundaryModel boundary) {
  SimulationSettings s;
  s.fluid.solver = solver;
  s.fluid.boundary_model = boundary;
  apply_overrides(s.fluid, implicit);
  s.fluid.particle_radius = r;
  s.fluid.threads = threads;
  // A last guard; the boundary samples and the collision response hold the fluid. The short
  // model's first layer rests one radius from a wall, where the domain's clamp (r inside it)
  // would fight them (measured: the settled tank's particles kept jittering at mm/s), so its
  // guard lies a spacing outside the walls; akinci's fluid rests farther off.
  const float guard = boundary == BoundaryModel::Short ? 2.0f * r : 0.0f;
  s.fluid.domain.enabled = true;
  s.fluid.domain.box.lo = lo - Vec3f::Constant(guard);
  s.fluid.domain.box.hi = hi + Vec3f::Constant(guard);
  s.friction = 0.0f;
  s.tissue_boundary = true;
  return s;
}

double open_box_triangles(const Vec3f& lo, const Vec3f& hi, float tile) {
  const double nx = quads_along(Vec3f(hi.x() - lo.x(), 0, 0).norm(), tile);
  const double ny = quads_along(Vec3f(0, hi.y() - lo.y(), 0).norm(), tile);
  const double nz = quads_along(Vec3f(0, 0, hi.z() - lo.z()).norm(), tile);
  return 2.0 * (nx * ny + 2.0 * ny * nz + 2.0 * nz * nx);  // the floor and four walls, two triangles a quad
}

SurfaceMesh open_box(const Vec3f& lo, const Vec3f& hi, float tile) {
  SurfaceMesh m;
  auto face = [&](const Vec3f& o, const Vec3f& eu, const Vec3f& ev) { add_face(m, o, eu, ev, tile); };
  const float x0 = lo.x(), y0 = lo.y(), z0 = lo.z();
  const Vec3f ex(hi.x() - x0, 0, 0), ey(0, hi.y() - y0, 0), ez(0, 0, hi.z() - z0);
  face({x0, y0, z0}, ex, ey);               // floor
  face({x0, y0, z0}, ey, ez);               // x = x0
  face({hi.x(), y0, z0}, ez, ey);           // x = x1
  face({x0, y0, z0}, ez, ex);               // y = y0
  face({x0, hi.y(), z0}, ex, ez);           // y = y1
  return m;
}

HydrostaticResult run_hydrostatic(SolverKind solver, float r, int nx, int nz, double t_end, float numerical_viscosity, int threads,
                                  ImplicitOverrides implicit, BoundaryModel boundary, DensitySolver density_solver) {
  HydrostaticResult res;
  const float d = 2.0f * r, w = nx * d, h0 = nz * d;
  const Vec3f lo = Vec3f::Zero(), hi(w, w, 1.6f * h0);
  SimulationSettings s = tank_settings(solver, r, lo, hi, threads, implicit, boundary);
  s.fluid.numerical_viscosity = numerical_viscosity;
  s.fluid.density_solver = density_solver;
  Simulation sim(s);
  if (!sim.tissue().set_mesh(open_box(lo, hi)).ok()) return res;
  // Particle centres one spacing from the walls; the column settles to the boundary model's rest
  // distance (short: r; Akinci's one layer: ~0.8 spacings, which a first layer at d/2 would
  // over-compress).
  add_fluid_block(sim.particles(), s.fluid, Vec3f::Constant(r), Vec3f(w - r, w - r, h0 + r));
  // The pressure a step reports is its impulse over dt, and the density solver's impulse varies
  // from step to step (single end-of-run readings of the floor pressure ranged from +6% to +28% as
  // the step history changed): like a gauge, each particle's pressure is averaged over the last
  // fifth of the run.
  std::vector<double> p_sum(sim.particles().size(), 0.0);
  std::size_t samples = 0;
  const double window_start = 0.8 * t_end;
  std::vector<float> window_speeds;  // the fastest particle at each check of the window
  double next_check = window_start;
  auto gauge = [&](const Simulation& sm) {
    if (sm.time() < window_start) return;
    const ParticleSet& q = sm.particles();
    for (std::size_t i = 0; i < q.size(); ++i) p_sum[q.ids()[i]] += q.get(Field::Pressure, i);
    ++samples;
    if (sm.time() >= next_check - 1e-9) {
      next_check += 0.1;
      float v = 0.0f;
      for (std::size_t i = 0; i < q.size(); ++i) v = std::max(v, q.velocity(i).norm());
      window_speeds.push_back(v);
    }
  };
  if (!run(sim, t_end, s.fluid.max_time_step, res.cost, gauge).ok()) return res;
  const ParticleSet& ps = sim.particles();
  const std::size_t n = ps.size();
  if (ps.size() != p_sum.size()) {
    res.cost.error = "particles were lost from the tank";
    return res;
  }
  auto pressure_of = [&](std::size_t i) { return static_cast<float>(p_sum[ps.ids()[i]] / std::max<std::size_t>(samples, 1)); };
  // Height of the free surface: the top layer's particles (highest 1/nz of them) plus a radius.
  std::vector<float> zs(n);
  for (std::size_t i = 0; i < n; ++i) zs[i] = ps.get(Field::Z, i);
  std::sort(zs.begin(), zs.end());
  const std::size_t layer = std::max<std::size_t>(1, n / static_cast<std::size_t>(nz));
  double top_sum = 0.0;
  for (std::size_t i = n - layer; i < n; ++i) top_sum += zs[i];
  res.height = static_cast<float>(top_sum / layer) + r;
  const float rho0 = s.fluid.rest_density;
  res.rho_g_h = rho0 * kG * res.height;
  // Least-squares line p = c0 + c1 z below the top layer (SPH pressure fades within h of the
  // free surface), evaluated at the floor; the profile: mean pressure of layers one spacing thick.
  double sz = 0, sp = 0, szz = 0, szp = 0, m = 0;
  const float top = res.height - s.fluid.support();
  const int layers = static_cast<int>(std::ceil(res.height / d));
  std::vector<double> layer_p(layers, 0.0), layer_z(layers, 0.0), layer_n(layers, 0.0);
  // Pressure is probed away from the side walls (farther than h), as a pressure gauge in the
  // middle of a tank would: the one-layer boundary over-presses the particles along the walls'
  // edges (visible in the plot of all particles, kept in the CSV).
  const float hh = s.fluid.support();
  for (std::size_t i = 0; i < n; ++i) {
    const float z = ps.get(Field::Z, i), p = pressure_of(i);
    res.max_speed = std::max(res.max_speed, ps.velocity(i).norm());
    const float x = ps.get(Field::X, i), y = ps.get(Field::Y, i);
    if (x < hh || y < hh || x > w - hh || y > w - hh) continue;
    res.depth.push_back(res.height - z);
    res.pressure.push_back(p);
    const int l = std::clamp(static_cast<int>(z / d), 0, layers - 1);
    layer_p[l] += p, layer_z[l] += z, layer_n[l] += 1;
    if (z > top) continue;
    res.max_density_error = std::max(res.max_density_error, std::abs(ps.get(Field::Density, i) / rho0 - 1.0f));
    sz += z, sp += p, szz += z * z, szp += z * p, m += 1;
  }
  const double c1 = (m * szp - sz * sp) / (m * szz - sz * sz);
  const double c0 = (sp - c1 * sz) / m;
  res.bottom_pressure = static_cast<float>(c0);
  double sq = 0.0, count = 0.0;
  for (int l = 0; l < layers; ++l) {
    if (layer_n[l] == 0) continue;
    const double z = layer_z[l] / layer_n[l], p = layer_p[l] / layer_n[l];
    const double e = p - rho0 * kG * (res.height - z);
    sq += e * e, count += 1;
  }
  res.profile_rms = static_cast<float>(std::sqrt(sq / std::max(count, 1.0)) / res.rho_g_h);
  std::vector<float> speeds(n);
  for (std::size_t i = 0; i < n; ++i) speeds[i] = ps.velocity(i).norm();
  std::nth_element(speeds.begin(), speeds.begin() + n / 2, speeds.end());
  res.median_speed = n > 0 ? speeds[n / 2] : 0.0f;
  res.speed_limit = 1e-3f * std::sqrt(kG * res.height);
  for (std::size_t i = 0; i < n; ++i) res.above_limit += ps.velocity(i).norm() > res.speed_limit;
  res.speed_checks = static_cast<int>(window_speeds.size());
  for (float v : window_speeds) res.speed_checks_met += v < res.speed_limit;
  return res;
}

const std::vector<std::pair<float, float>>& martin_moyce_square() {
  static const std::vector<std::pair<float, float>> data{
      {0.43f, 1.11f}, {0.62f, 1.22f}, {0.80f, 1.44f}, {0.97f, 1.67f}, {1.14f, 1.89f}, {1.29f, 2.11f},
      {1.45f, 2.33f}, {1.62f, 2.56f}, {1.76f, 2.78f}, {1.93f, 3.00f}, {2.07f, 3.22f}, {2.24f, 3.44f},
      {2.40f, 3.67f}, {2.54f, 3.89f}, {2.71f, 4.11f}, {2.87f, 4.33f}, {3.04f, 4.56f}, {3.21f, 4.78f}};
  return data;
}

namespace {

/// The dam break's settings for `solver`: the tank's, with water (the experiment's fluid) and
/// walls of water's own viscosity (no extra numerical friction: the experiment's tank was smooth).
SimulationSettings dam_break_settings(SolverKind solver, float r, const Vec3f& lo, const Vec3f& hi, int threads,
                                      ImplicitOverrides implicit, BoundaryModel boundary, DensitySolver density_solver) {
  SimulationSettings s = tank_settings(solver, r, lo, hi, threads, implicit, boundary);
  s.fluid.density_solver = density_solver;
  s.fluid.rest_density = 1000.0f;
  s.fluid.dynamic_viscosity = 1e-3f;
  s.fluid.boundary_viscosity = 1e-3f;
  return s;
}

/// The dam break's column as placed: the lattice of spacing 2 r filling [0, a] x [0, depth] x
/// [0, a] one spacing from the walls.
void add_column(ParticleSet& ps, const FluidSettings& fluid, float a, float r, float depth) {
  add_fluid_block(ps, fluid, Vec3f::Constant(r), Vec3f(a + r, depth - r, a + r));
}

// Steps of the settling behind the gate, 2 ms each: the lattice's compressed wall layers are
// worked off in ~5 (the mean compression then stays at ~0.13%, the cap's 100 projections each).
constexpr int kSettleSteps = 30;

/// The column of the dam break at rest in the tank [0, hi]: add_column's lattice settled behind a
/// gate at x = a + d (the experiment's diaphragm; the lattice's own distance from every wall) by
/// PBF steps after each of which the velocities are set to zero. A lattice next to akinci walls starts with its wall layers 5-6%
/// compressed, its edges 11% and its corners 14-16% (the one layer counts more than the fluid it
/// replaces); released as it is, every solver turns that into a pressure pulse (PBF's and WCSPH's
/// fronts led the experiment by 9-35%). The same start for every solver. Empty if a step fails.
std::vector<Vec3f> settled_column(float a, float d, const Vec3f& hi, float wall_tile, BoundaryModel boundary, int threads,
                                  std::string& error) {
  const float r = 0.5f * d, depth = hi.y();
  SimulationSettings s = dam_break_settings(SolverKind::Pbf, r, Vec3f::Zero(), hi, threads, {}, boundary, DensitySolver::Jacobi);
  Simulation sim(s);
  SurfaceMesh walls = open_box(Vec3f::Zero(), hi, wall_tile);
  add_face(walls, Vec3f(a + d, 0.0f, 0.0f), Vec3f(0.0f, 0.0f, hi.z()), Vec3f(0.0f, depth, 0.0f), wall_tile);  // facing -x
  std::vector<Vec3f> column;
  if (Status st = sim.tissue().set_mesh(walls); !st) {
    error = st.message();
    return column;
  }
  add_column(sim.particles(), s.fluid, a, r, depth);
  ParticleSet& ps = sim.particles();
  for (int k = 0; k < kSettleSteps; ++k) {
    SimulationStepStats st;
    if (Status e = sim.step(s.fluid.max_time_step, st); !e) {
      error = "settling the column: " + e.message();
      return column;
    }
    if (st.fluid.removed_non_finite > 0 || ps.size() != sim.particles().size()) {
      error = "settling the column: a particle was lost";
      return column;
    }
    for (Field f : {Field::VX, Field::VY, Field::VZ}) std::fill_n(ps.data(f), ps.size(), 0.0f);
  }
  for (std::size_t i = 0; i < ps.size(); ++i) column.push_back(ps.position(i));
  return column;
}

}  // namespace

DamBreakResult run_dam_break(SolverKind solver, float a, int per_a, int depth_layers, double T_end, int threads,
                              ImplicitOverrides implicit, BoundaryModel boundary, float wall_tile, DensitySolver density_solver,
                              DamBreakStart start) {
  DamBreakResult res;
  res.a = a;
  const float d = a / per_a, r = 0.5f * d, depth = (depth_layers + 1) * d;
  const Vec3f lo = Vec3f::Zero(), hi(6.0f * a, depth, 2.0f * a);
  const SimulationSettings s = dam_break_settings(solver, r, lo, hi, threads, implicit, boundary, density_solver);
  Simulation sim(s);
  if (Status st = sim.tissue().set_mesh(open_box(lo, hi, wall_tile)); !st) {
    res.cost.error = st.message();
    return res;
  }
  float front0 = a;  // the lattice's foremost particles stand at x = a
  if (start == DamBreakStart::Settled) {
    const std::vector<Vec3f> column = settled_column(a, d, hi, wall_tile, boundary, threads, res.cost.error);
    if (column.empty()) return res;
    front0 = 0.0f;
    for (const Vec3f& p : column) {
      sim.particles().add(p, Vec3f::Zero(), s.fluid.particle_mass());
      front0 = std::max(front0, p.x());
    }
  } else {
    add_column(sim.particles(), s.fluid, a, r, depth);
  }
  const float tscale = std::sqrt(kG / a);
  res.T.push_back(0.0f);
  res.Z.push_back(front0 / a);
  auto front = [&](const Simulation& sm) {
    // The leading edge of the connected fluid: the foremost particle with a few neighbours
    // (a lone droplet thrown ahead is not the surge front the experiment filmed).
    const ParticleSet& ps = sm.particles();
    const NeighborList& nl = sm.solver().neighbors();
    float x = 0.0f;
    for (std::size_t i = 0; i < ps.size() && i < nl.particle_count(); ++i)
      if (nl.of(static_cast<std::uint32_t>(i)).size() >= kFrontNeighbours) x = std::max(x, ps.get(Field::X, i));
    const float T = static_cast<float>(sm.time()) * tscale;
    if (T >= res.T.back() + 0.02f || sm.time() >= T_end / tscale - 1e-9) {
      res.T.push_back(T);
      res.Z.push_back(x / a);
    }
  };
  if (!run(sim, T_end / tscale, s.fluid.max_time_step, res.cost, front).ok()) return res;
  // Best shift in [-0.2, 0.2]: the experiment's gate needs time to open.
  auto z_at = [&](float T) {
    if (T <= res.T.front()) return res.Z.front();
    for (std::size_t k = 1; k < res.T.size(); ++k)
      if (res.T[k] >= T) {
        const float u = (T - res.T[k - 1]) / (res.T[k] - res.T[k - 1]);
        return res.Z[k - 1] + u * (res.Z[k] - res.Z[k - 1]);
      }
    return res.Z.back();
  };
  res.max_rel_error = 1e30f;
  std::vector<std::pair<float, float>> errors;  // (T, signed relative error) at one shift
  for (int k = -20; k <= 20; ++k) {
    const float shift = 0.01f * k;
    errors.clear();
    float worst = 0.0f, sum = 0.0f;
    for (const auto& [T, Z] : martin_moyce_square()) {
      if (T > 3.0f) continue;
      errors.emplace_back(T, (z_at(T - shift) - Z) / Z);
      const float e = std::abs(errors.back().second);
      worst = std::max(worst, e);
      sum += e;
    }
    if (worst < res.max_rel_error) {
      res.max_rel_error = worst;
      res.mean_rel_error = sum / static_cast<float>(errors.size());
      res.shift = shift;
      res.errors = errors;
    }
  }
  return res;
}

TiltedPlateResult run_tilted_plate(const TiltedPlateCase& tc) {
  TiltedPlateResult res;
  const float r = tc.particle_radius, d = 2.0f * r;
  const float th = tc.angle_deg * 3.14159265f / 180.0f;
  // Plate frame: u downhill, w across, n up out of the plate.
  const Vec3f u(std::cos(th), 0.0f, -std::sin(th)), w(0, 1, 0), n(std::sin(th), 0.0f, std::cos(th));
  const float half_l = 50.0f * d, half_w = 25.0f * d;
  SurfaceMesh plate;
  add_quad(plate, -half_l * u - half_w * w, half_l * u - half_w * w, half_l * u + half_w * w, -half_l * u + half_w * w);
  SimulationSettings s;
  s.fluid.solver = tc.solver;
  s.fluid.particle_radius = r;
  s.fluid.threads = tc.threads;
  apply_overrides(s.fluid, tc.implicit);
  s.fluid.surface_tension = tc.surface_tension;
  s.fluid.adhesion = tc.adhesion;
  s.fluid.viscosity_model = tc.viscosity;
  s.fluid.boundary_model = tc.boundary;
  s.fluid.numerical_viscosity = tc.numerical_viscosity;
  s.fluid.kill_box.lo = Vec3f::Constant(-1.0f);
  s.fluid.kill_box.hi = Vec3f::Constant(1.0f);
  s.friction = 0.0f;
  s.tissue_boundary = true;
  Simulation sim(s);
  if (!sim.tissue().set_mesh(plate).ok()) return res;
  // A drop (ball of lattice particles) resting just above the upper end of the plate.
  const float R = tc.drop_radius_particles * d;
  const Vec3f c = (-half_l + R + 4.0f * d) * u + (R + r) * n;
  const int k = tc.drop_radius_particles + 1;
  if (tc.film_layers > 0) {
    // A film lying on the plate: layers parallel to it, the first one a spacing above it.
    for (int i = -k; i <= k; ++i)
      for (int j = -k; j <= k; ++j)
        for (int l = 0; l < tc.film_layers; ++l)
          sim.particles().add(c + i * d * u + j * d * w + (l * d - R + r) * n, Vec3f::Zero(), s.fluid.particle_mass());
  } else {
    for (int i = -k; i <= k; ++i)
      for (int j = -k; j <= k; ++j)
        for (int l = -k; l <= k; ++l) {
          const Vec3f p(i * d, j * d, l * d);
          if (p.norm() <= R) sim.particles().add(c + p, Vec3f::Zero(), s.fluid.particle_mass());
        }
  }
  const std::size_t count = sim.particles().size();
  auto centroid = [](const ParticleSet& ps) {
    Vec3f m = Vec3f::Zero();
    for (std::size_t i = 0; i < ps.size(); ++i) m += ps.position(i);
    return ps.empty() ? m : Vec3f(m / static_cast<float>(ps.size()));
  };
  const Vec3f start = centroid(sim.particles());
  if (!run(sim, tc.t_end, s.fluid.max_time_step, res.cost, [](const Simulation&) {}).ok()) return res;
  const ParticleSet& ps = sim.particles();
  std::size_t on = 0;
  const float h = s.fluid.support();
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Vec3f p = ps.position(i);
    const float dn = p.dot(n), du = p.dot(u), dw = p.dot(w);
    if (dn > -1e-6f && dn < h && std::abs(du) <= half_l && std::abs(dw) <= half_w) ++on;
  }
  res.attached = static_cast<float>(on) / static_cast<float>(count);
  res.travelled = (centroid(ps) - start).dot(u);
  res.mean_speed = res.travelled / static_cast<float>(tc.t_end);
  return res;
}

}  // namespace hemo::apps
