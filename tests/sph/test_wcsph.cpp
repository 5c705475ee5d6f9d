#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <string>

#include "hemo/sph.hpp"
#include "workloads.hpp"

using namespace hemo;

TEST(Wcsph, RestDensityOnTheInteriorOfARegularLattice) {
  FluidSettings s;
  s.particle_radius = 0.001f;
  s.gravity = Vec3f::Zero();
  ParticleSet ps;
  const float L = 20 * s.spacing();
  apps::add_fluid_block(ps, s, Vec3f::Zero(), Vec3f::Constant(L));
  WcsphSolver solver(s);
  StepStats st;
  ASSERT_TRUE(solver.compute_forces(ps, st).ok());
  std::size_t interior = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Vec3f p = ps.position(i);
    if ((p.array() > s.support() + 1e-5f).all() && (p.array() < L - s.support() - 1e-5f).all()) {
      EXPECT_NEAR(ps.get(Field::Density, i), s.rest_density, 0.01f * s.rest_density);
      EXPECT_NEAR(ps.get(Field::Pressure, i), 0.0f, 1e-3f * s.rest_density * solver.speed_of_sound() * solver.speed_of_sound());
      ++interior;
    }
  }
  EXPECT_GT(interior, 3000u);
}

TEST(Wcsph, SettingsValidationNamesTheProblem) {
  FluidSettings s;
  EXPECT_TRUE(s.validate().ok());
  s.particle_radius = std::nanf("");
  Status e = s.validate();
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.message().find("particle_radius"), std::string::npos);
  s = FluidSettings{};
  s.rest_density = -1;
  EXPECT_NE(s.validate().message().find("rest_density"), std::string::npos);
  s = FluidSettings{};
  s.domain.enabled = true;  // empty box
  EXPECT_NE(s.validate().message().find("domain"), std::string::npos);
  // A box of 1e30 m (a unit typo): WCSPH's automatic speed of sound, from a fall from its top,
  // asked for steps of 1e-20 s.
  s.domain.box = {Vec3f(-1e30f, -1e30f, 0.0f), Vec3f(1e30f, 1e30f, 1e30f)};
  EXPECT_NE(s.validate().message().find("box larger than 1e4 m"), std::string::npos) << s.validate().message();
  s.domain.box = {Vec3f::Zero(), Vec3f::Constant(kMaxDomainSize)};
  EXPECT_TRUE(s.validate().ok()) << s.validate().message();
  s = FluidSettings{};
  s.solver = SolverKind::Wcsph;
  s.cfl = 2.0f;  // WCSPH's step is bounded by the speed of sound: at most 1
  EXPECT_NE(s.validate().message().find("cfl"), std::string::npos);
  s.solver = SolverKind::Dfsph;  // DFSPH's by the particles' own motion: up to 4 diameters
  EXPECT_TRUE(s.validate().ok());
  s.cfl = 4.5f;
  EXPECT_NE(s.validate().message().find("cfl"), std::string::npos);
}

namespace {

struct ColumnRun {
  ParticleSet ps;
  std::size_t steps = 0;
  double time = 0;
  float max_speed = 0;
  std::size_t lost = 0;
  /// Largest (kinetic + gravitational energy) / the initial energy over the run, both measured
  /// from the floor (equal masses, so per unit mass).
  double max_energy_ratio = 0;
  float sound_speed = 0;  ///< the solver's speed of sound
};

/// Kinetic plus gravitational energy per unit particle mass, from the plane z = 0.
double mechanical_energy(const ParticleSet& ps, const Vec3f& g) {
  double e = 0.0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Vec3f x(ps.get(Field::X, i), ps.get(Field::Y, i), ps.get(Field::Z, i));
    e += 0.5 * ps.velocity(i).squaredNorm() - g.dot(x);
  }
  return e;
}

ColumnRun run_column(double seconds, int threads) {
  ColumnRun r;
  FluidSettings s = apps::collapsing_column(r.ps, 0.0025f, 0.04f, 0.04f, 0.08f, 0.16f);
  s.threads = threads;
  EXPECT_TRUE(s.validate().ok());
  WcsphSolver solver(s);
  const double e0 = mechanical_energy(r.ps, s.gravity);
  while (r.time < seconds) {
    StepStats st;
    EXPECT_TRUE(solver.step(r.ps, 1.0f, st).ok());
    r.time += st.dt;
    ++r.steps;
    r.max_speed = std::max(r.max_speed, st.max_speed);
    r.max_energy_ratio = std::max(r.max_energy_ratio, mechanical_energy(r.ps, s.gravity) / e0);
    r.sound_speed = solver.speed_of_sound();
    r.lost += st.removed_non_finite + st.removed_out_of_domain;
  }
  return r;
}

}  // namespace

// A particle handed over with a NaN or infinite velocity, or a mass that is not a finite positive
// number, stops every solver's step with a message naming the particle, before anything moves:
// left in, one NaN velocity reached every particle of a DFSPH or PBF block within a step
// (through the fastest speed and the time step) and all 729 were dropped as non-finite.
TEST(Solvers, ANonFiniteVelocityOrABadMassIsRefusedWithTheParticleNamed) {
  const float inf = std::numeric_limits<float>::infinity();
  for (SolverKind k : {SolverKind::Wcsph, SolverKind::Dfsph, SolverKind::Pbf})
    for (int bad = 0; bad < 4; ++bad) {
      FluidSettings s;
      s.solver = k;
      s.particle_radius = 0.001f;
      ParticleSet ps;
      apps::add_fluid_block(ps, s, Vec3f::Zero(), Vec3f::Constant(9 * s.spacing()));
      const std::size_t n = ps.size(), victim = n / 2;
      const char* what = bad < 3 ? "velocity" : "mass";
      if (bad == 0) ps.data(Field::VY)[victim] = std::nanf("");
      if (bad == 1) ps.data(Field::VZ)[victim] = -inf;
      if (bad == 2) ps.data(Field::VX)[victim] = inf, ps.data(Field::VY)[victim] = -inf;
      if (bad == 3) ps.data(Field::Mass)[victim] = 0.0f;
      const ParticleSet before = ps;
      std::unique_ptr<FluidSolver> solver = FluidSolver::create(s);
      StepStats st;
      const Status e = solver->step(ps, s.max_time_step, st);
      ASSERT_FALSE(e.ok()) << solver_name(k) << ", case " << bad;
      EXPECT_NE(e.message().find("particle " + std::to_string(victim)), std::string::npos) << e.message();
      EXPECT_NE(e.message().find(what), std::string::npos) << e.message();
      ASSERT_EQ(ps.size(), n) << "nothing dropped";
      for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(ps.position(i), before.position(i)) << "nothing moved";
    }
}

// The implicit solvers report the worst particle's compression at the end of their density
// solve beside the mean: a free block squeezed to 0.97 of its size (~10% compressed inside, its
// faces under-dense), one step capped at two iterations and then solved to 0.01%. The worst
// particle reads far over the mean, and the longer solve brings it down.
TEST(Solvers, TheWorstParticlesCompressionIsReportedBesideTheMean) {
  for (SolverKind k : {SolverKind::Dfsph, SolverKind::Pbf}) {
    float worst[2] = {0.0f, 0.0f}, mean[2] = {0.0f, 0.0f};
    for (int solve = 0; solve < 2; ++solve) {
      FluidSettings s;
      s.solver = k;
      s.particle_radius = 0.001f;
      s.gravity = Vec3f::Zero();
      s.max_iterations = solve == 0 ? 2 : 200;
      s.density_tolerance = solve == 0 ? 1e-6f : 1e-4f;
      s.projection_rescue = false;
      ParticleSet ps;
      const float L = 12 * s.spacing();
      apps::add_fluid_block(ps, s, Vec3f::Zero(), Vec3f::Constant(L));
      const Vec3f centre = Vec3f::Constant(0.5f * L);
      for (std::size_t i = 0; i < ps.size(); ++i) ps.set_position(i, centre + 0.97f * (ps.position(i) - centre));
      std::unique_ptr<FluidSolver> solver = FluidSolver::create(s);
      StepStats st;
      ASSERT_TRUE(solver->step(ps, 0.002f, st).ok()) << solver_name(k);
      worst[solve] = st.max_compression;
      mean[solve] = st.density_error;
    }
    std::cout << "[ worst particle ] " << solver_name(k) << ": capped at 2, mean " << mean[0] << ", worst " << worst[0]
              << "; solved to 1e-4, mean " << mean[1] << ", worst " << worst[1] << "\n";
    EXPECT_GT(worst[0], 2.0f * mean[0]) << solver_name(k) << ": a particle far over the mean";
    EXPECT_GE(worst[1], mean[1]) << solver_name(k);
    EXPECT_LT(worst[1], 0.5f * worst[0]) << solver_name(k) << ": the longer solve brings the worst down";
  }
}

TEST(Wcsph, CollapsingColumnTwoSecondsStaysFiniteBoundedAndComplete) {
  ColumnRun r = run_column(2.0, 0);
  const std::size_t n0 = 16 * 8 * 8;
  ASSERT_EQ(r.ps.size(), n0);
  EXPECT_EQ(r.lost, 0u);
  // No energy from nowhere: kinetic plus gravitational energy never exceeds the column's
  // initial potential energy (viscosity dissipates, compression stores some); measured 0.999998.
  EXPECT_LT(r.max_energy_ratio, 1.0 + 1e-3);
  // No particle beyond Mach 0.3 of the solver's own speed of sound (10 sqrt(2 g H)), where weak
  // compressibility stops holding. (Free fall from the top gives sqrt(2 g H) = 1.25 m/s; the jet
  // where the surge hits the far wall reaches ~2x that, 2.43 m/s on an x86-64-v3 build and 2.52
  // on x86-64-v2: which particle gets it depends on rounding, so it is no sharper a bound.)
  EXPECT_GT(r.sound_speed, 0.0f);
  EXPECT_LT(r.max_speed, 0.3f * r.sound_speed);
  Aabb box;
  box.lo = Vec3f::Zero();
  box.hi = Vec3f(0.16f, 0.04f, 0.12f);
  double mean_z = 0;
  for (std::size_t i = 0; i < r.ps.size(); ++i) {
    ASSERT_TRUE(r.ps.position(i).allFinite());
    ASSERT_TRUE(r.ps.velocity(i).allFinite());
    ASSERT_TRUE(box.contains(r.ps.position(i)));
    mean_z += r.ps.position(i).z();
  }
  mean_z /= static_cast<double>(r.ps.size());
  // The column has collapsed: its centre of mass fell from 4 cm to well below it.
  EXPECT_LT(mean_z, 0.025);
  // and it has come nearly to rest after 2 s.
  float vmax = 0;
  for (std::size_t i = 0; i < r.ps.size(); ++i) vmax = std::max(vmax, r.ps.velocity(i).norm());
  EXPECT_LT(vmax, 0.5f);
}

TEST(Wcsph, SameInputTwiceGivesTheSameOutputWhateverTheThreadCount) {
  ColumnRun a = run_column(0.15, 1);
  ColumnRun b = run_column(0.15, 1);
  ColumnRun c = run_column(0.15, 2);
  ASSERT_EQ(a.steps, b.steps);
  ASSERT_EQ(a.steps, c.steps);
  for (std::size_t i = 0; i < a.ps.size(); ++i) {
    ASSERT_EQ(a.ps.position(i), b.ps.position(i));
    ASSERT_EQ(a.ps.position(i), c.ps.position(i)) << "thread count changed the result";
    ASSERT_EQ(a.ps.ids()[i], c.ps.ids()[i]);
  }
}
