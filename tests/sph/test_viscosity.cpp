#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>

#include "hemo/simulation.hpp"
#include "hemo/sph.hpp"
#include "validation.hpp"
#include "workloads.hpp"

using namespace hemo;

TEST(Carreau, ChoAndKenseyBloodViscosityLimitsAndAKnownValue) {
  const CarreauParameters blood;
  EXPECT_FLOAT_EQ(blood.viscosity(0.0f), 0.056f);
  EXPECT_NEAR(blood.viscosity(1e6f), 0.00345f, 1e-5f);
  // By hand: 0.00345 + 0.05255 (1 + 331.3^2)^(-0.3216) = 4.71 mPa s at 100 1/s.
  EXPECT_NEAR(blood.viscosity(100.0f), 4.71e-3f, 0.02e-3f);
  float last = blood.viscosity(0.0f);
  for (float g = 0.01f; g < 1e5f; g *= 3.0f) {
    const float mu = blood.viscosity(g);
    EXPECT_LT(mu, last) << "shear-thinning: viscosity falls as the shear rate " << g << " rises";
    last = mu;
  }
}

TEST(Carreau, ShearRateOfALinearShearFlowGivesTheModelsViscosity) {
  FluidSettings s;
  s.particle_radius = 0.001f;
  s.gravity = Vec3f::Zero();
  s.viscosity_model = ViscosityModel::Carreau;
  ASSERT_TRUE(s.validate().ok());
  const float L = 16 * s.spacing();
  for (float rate : {0.3f, 3.0f, 30.0f, 300.0f}) {
    ParticleSet ps;
    apps::add_fluid_block(ps, s, Vec3f::Zero(), Vec3f::Constant(L));
    for (std::size_t i = 0; i < ps.size(); ++i) ps.set_velocity(i, Vec3f(rate * ps.position(i).z(), 0.0f, 0.0f));
    WcsphSolver solver(s);
    StepStats st;
    ASSERT_TRUE(solver.compute_forces(ps, st).ok());
    std::size_t interior = 0;
    const float expected = s.carreau.viscosity(rate);
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const Vec3f p = ps.position(i);
      if ((p.array() > s.support() + 1e-5f).all() && (p.array() < L - s.support() - 1e-5f).all()) {
        // The shear rate is within ~1% (kernel sums on a lattice); the viscosity is less sensitive.
        EXPECT_NEAR(ps.get(Field::Viscosity, i), expected, 0.01f * expected) << "shear rate " << rate;
        ++interior;
      }
    }
    EXPECT_GT(interior, 500u);
  }
  // Newtonian: the setting everywhere.
  s.viscosity_model = ViscosityModel::Newtonian;
  ParticleSet ps;
  apps::add_fluid_block(ps, s, Vec3f::Zero(), Vec3f::Constant(L));
  WcsphSolver solver(s);
  StepStats st;
  ASSERT_TRUE(solver.compute_forces(ps, st).ok());
  for (std::size_t i = 0; i < ps.size(); ++i) ASSERT_EQ(ps.get(Field::Viscosity, i), s.dynamic_viscosity);
}

TEST(Carreau, SettingsValidationNamesTheParameter) {
  FluidSettings s;
  s.viscosity_model = ViscosityModel::Carreau;
  EXPECT_TRUE(s.validate().ok());
  s.carreau.n = 1.5f;
  EXPECT_NE(s.validate().message().find("carreau.n"), std::string::npos);
  s.carreau = CarreauParameters{};
  s.carreau.mu_inf = 2.0f * s.carreau.mu0;
  EXPECT_NE(s.validate().message().find("carreau.mu_inf"), std::string::npos);
  s.carreau = CarreauParameters{};
  s.carreau.lambda = std::nanf("");
  EXPECT_NE(s.validate().message().find("carreau.lambda"), std::string::npos);
  ViscosityModel m = ViscosityModel::Newtonian;
  EXPECT_TRUE(parse_viscosity_model("carreau", m));
  EXPECT_EQ(m, ViscosityModel::Carreau);
  EXPECT_EQ(viscosity_model_name(m), "carreau");
  EXPECT_FALSE(parse_viscosity_model("honey", m));
}

TEST(Carreau, SlowBloodIsThickerADropRunsDownATiltedPlateSlowerThanWithTheHighShearViscosity) {
  // A drop sliding down a plate shears at tens of 1/s near it: Carreau blood is several times
  // more viscous there than the high-shear 3.5 mPa s, so it travels less far in the same time.
  apps::TiltedPlateCase c;
  c.surface_tension = 0.2f;
  c.t_end = 0.25;
  // No numerical viscosity: DFSPH's automatic one (0.1 h sqrt(g h), 84 mPa s here) would hide
  // blood's own, in the bulk and in the friction with the plate.
  c.numerical_viscosity = 0.0f;
  const apps::TiltedPlateResult newtonian = apps::run_tilted_plate(c);
  c.viscosity = ViscosityModel::Carreau;
  const apps::TiltedPlateResult carreau = apps::run_tilted_plate(c);
  ASSERT_TRUE(newtonian.cost.error.empty()) << newtonian.cost.error;
  ASSERT_TRUE(carreau.cost.error.empty()) << carreau.cost.error;
  std::cout << "[ carreau ] travelled " << 1e3f * carreau.travelled << " mm vs Newtonian " << 1e3f * newtonian.travelled << " mm\n";
  EXPECT_GT(newtonian.travelled, 0.01f);
  EXPECT_GT(carreau.travelled, 0.0f);
  EXPECT_LT(carreau.travelled, 0.8f * newtonian.travelled);
}

TEST(ViscousStepBound, CoversTheFrictionOfAFinelySampledWall) {
  // A column at rest in a box of short-model boundary samples (half the support, 0.4 spacings
  // apart) with a sticky wall friction of 1 Pa s. The friction is explicit: its update is stable
  // only while dt times the largest diagonal of the viscous terms stays below ~1, and along such
  // walls that diagonal is several times a bulk particle's, which the bound on h^2 / nu cannot
  // see. Measured over the last 0.1 s of 0.3: without the bound on the diagonal the friction
  // flips the wall layers' velocities with a growing amplitude, fastest 1.07 m/s at 2 ms steps;
  // with it 0.074 m/s (what is left of the column's start from its lattice) at 0.6 ms steps.
  SimulationSettings s;
  s.fluid.solver = SolverKind::Dfsph;
  s.fluid.boundary_model = BoundaryModel::Short;
  s.fluid.boundary_viscosity = 1.0f;
  s.tissue_boundary = true;
  s.friction = 0.0f;
  const float d = s.fluid.spacing(), r = s.fluid.particle_radius;
  const Vec3f lo = Vec3f::Zero(), hi(8 * d, 8 * d, 16 * d);
  s.fluid.domain.enabled = true;
  s.fluid.domain.box = {lo - Vec3f::Constant(d), hi + Vec3f::Constant(d)};
  Simulation sim(s);
  ASSERT_TRUE(sim.tissue().set_mesh(apps::open_box(lo, hi)).ok());
  ASSERT_GT(apps::add_fluid_block(sim.particles(), s.fluid, Vec3f::Constant(r), Vec3f(8 * d - r, 8 * d - r, 12 * d + r)), 0u);
  float fastest = 0.0f, largest_dt = 0.0f;
  while (sim.time() < 0.3) {
    SimulationStepStats st;
    ASSERT_TRUE(sim.step(s.fluid.max_time_step, st).ok());
    ASSERT_EQ(st.fluid.removed_non_finite, 0u) << "at t = " << sim.time();
    if (sim.time() < 0.2) continue;  // the column settles onto the floor first
    fastest = std::max(fastest, st.fluid.max_speed);
    largest_dt = std::max(largest_dt, st.fluid.dt);
  }
  std::cout << "[ viscous bound ] over the last 0.1 s: fastest " << 1e3f * fastest << " mm/s, largest dt "
            << 1e3f * largest_dt << " ms\n";
  EXPECT_LT(fastest, 0.2f);
  EXPECT_LT(largest_dt, 0.5f * s.fluid.max_time_step) << "the friction bounds the step";
}

// Every step is attributed to the bound that set its length, and that bound's formula gives the
// step: a block of blood at rest under gravity (DFSPH, h = 4 mm: the force bound
// 0.1 sqrt(h / g) = 2.02 ms lies just above max_time_step's 2 ms), then each bound made the
// smallest in turn.
TEST(StepLimit, EachStepNamesTheBoundThatSetItsLength) {
  auto run = [](auto&& change, float max_dt, StepStats& st) {
    FluidSettings s;
    s.solver = SolverKind::Dfsph;
    s.particle_radius = 0.001f;
    change(s);
    EXPECT_TRUE(s.validate().ok()) << s.validate().message();
    ParticleSet ps;
    apps::add_fluid_block(ps, s, Vec3f::Zero(), Vec3f::Constant(6 * s.spacing()));
    auto solver = FluidSolver::create(s);
    st = StepStats{};
    EXPECT_TRUE(solver->step(ps, max_dt, st).ok());
    int steps = 0;
    for (int n : st.limited_by) steps += n;
    EXPECT_EQ(steps, 1);
  };
  const float h = 0.004f, g = 9.81f;
  StepStats st;
  run([](FluidSettings&) {}, 1.0f, st);
  EXPECT_EQ(st.limited_by[static_cast<int>(StepLimit::MaxTimeStep)], 1);
  EXPECT_FLOAT_EQ(st.dt, 0.002f);
  run([](FluidSettings& s) { s.max_time_step = 0.01f; }, 1.0f, st);
  EXPECT_EQ(st.limited_by[static_cast<int>(StepLimit::Force)], 1);
  EXPECT_NEAR(st.dt, 0.1f * std::sqrt(h / g), 1e-7f);
  run([](FluidSettings& s) { s.dynamic_viscosity = 1.0f; }, 1.0f, st);  // nu ~ 1e-3 m^2/s
  EXPECT_EQ(st.limited_by[static_cast<int>(StepLimit::Viscous)], 1);
  EXPECT_LT(st.dt, 0.125f * h * h / (1.0f / 1060.0f) * 1.0001f);
  run([](FluidSettings&) {}, 0.0005f, st);
  EXPECT_EQ(st.limited_by[static_cast<int>(StepLimit::Caller)], 1);
  EXPECT_FLOAT_EQ(st.dt, 0.0005f);
  // The CFL bound needs a speed: the same block falling at 4 m/s, cfl 1 (d / v = 0.5 ms).
  {
    FluidSettings s;
    s.solver = SolverKind::Dfsph;
    s.particle_radius = 0.001f;
    s.cfl = 1.0f;
    ASSERT_TRUE(s.validate().ok());
    ParticleSet ps;
    apps::add_fluid_block(ps, s, Vec3f::Zero(), Vec3f::Constant(6 * s.spacing()));
    for (std::size_t i = 0; i < ps.size(); ++i) ps.set_velocity(i, Vec3f(0.0f, 0.0f, -4.0f));
    auto solver = FluidSolver::create(s);
    StepStats first;
    ASSERT_TRUE(solver->step(ps, 1.0f, first).ok());  // the solver learns the speed in this step
    st = StepStats{};
    ASSERT_TRUE(solver->step(ps, 1.0f, st).ok());
    EXPECT_EQ(st.limited_by[static_cast<int>(StepLimit::Speed)], 1);
    EXPECT_NEAR(st.dt, s.spacing() / first.max_speed, 0.02f * st.dt);
  }
  EXPECT_STREQ(step_limit_name(StepLimit::MaxTimeStep), "max_time_step");
  EXPECT_STREQ(step_limit_name(StepLimit::Tissue), "tissue");
}

namespace {

/// A block of 6 x 6 x 6 particles at the origin and, as the tissue, one triangle 0.5 m above it
/// (returned).
SurfaceMesh block_under_a_triangle(Simulation& sim, const SimulationSettings& s) {
  apps::add_fluid_block(sim.particles(), s.fluid, Vec3f::Zero(), Vec3f::Constant(6 * s.fluid.spacing()));
  SurfaceMesh tri;
  tri.vertices = {Vec3f(0.5f, 0.5f, 0.5f), Vec3f(0.6f, 0.5f, 0.5f), Vec3f(0.5f, 0.6f, 0.5f)};
  tri.triangles = {{0, 1, 2}};
  EXPECT_TRUE(sim.tissue().set_mesh(tri).ok());
  return tri;
}

}  // namespace

// Simulation::advance: a frame split by the tissue's motion counts its steps as the tissue's; a
// frame shorter than every bound as the caller's.
TEST(StepLimit, AdvanceNamesTheTissueAndTheFrame) {
  SimulationSettings s;
  s.fluid.solver = SolverKind::Dfsph;
  s.fluid.particle_radius = 0.001f;
  ASSERT_TRUE(s.validate().ok());
  Simulation sim(s);
  const SurfaceMesh tri = block_under_a_triangle(sim, s);
  ASSERT_EQ(sim.tissue().triangle_count(), 1u);
  // 5 cm in a 60 Hz frame: 50 radii, at most max_tissue_motion radii per step.
  std::vector<Vec3f> target = tri.vertices;
  for (Vec3f& v : target) v.x() += 0.05f;
  SimulationStepStats st;
  ASSERT_TRUE(sim.advance(1.0 / 60.0, target, st).ok());
  const int pieces = static_cast<int>(std::ceil(50.0f / s.max_tissue_motion - 1e-4f));
  EXPECT_GE(st.steps, pieces);
  EXPECT_LE(st.steps, pieces + 1);  // 0.05 m / 1 mm in floats: 50.000x
  EXPECT_EQ(st.fluid.limited_by[static_cast<int>(StepLimit::Tissue)], st.steps);
  SimulationStepStats st2;
  ASSERT_TRUE(sim.advance(0.0005, {}, st2).ok());
  EXPECT_EQ(st2.steps, 1);
  EXPECT_EQ(st2.fluid.limited_by[static_cast<int>(StepLimit::Caller)], 1);
}

// Simulation::advance refuses a frame it could not finish in any useful time, with a message,
// instead of stepping forever: a target vertex handed over far from where it was (before the
// frame's first step: the tissue and the time stay as they were) or a frame so long that the
// fluid's stable step would need more than kMaxStepsPerFrame steps. A fast but real motion runs.
TEST(StepLimit, AdvanceRefusesAFrameThatWouldNeedMoreStepsThanTheLimit) {
  SimulationSettings s;
  s.fluid.solver = SolverKind::Pbf;
  s.fluid.particle_radius = 0.001f;
  ASSERT_TRUE(s.validate().ok());
  Simulation sim(s);
  const SurfaceMesh tri = block_under_a_triangle(sim, s);
  ASSERT_EQ(sim.tissue().triangle_count(), 1u);
  const std::size_t n = sim.particles().size();
  for (const float far : {1e20f, 1e4f}) {  // 1e4 m: 1e7 radii, a float norm still finite
    std::vector<Vec3f> target = tri.vertices;
    target[2].y() += far;
    SimulationStepStats st;
    const Status r = sim.advance(1.0 / 60.0, target, st);
    ASSERT_FALSE(r.ok()) << far;
    EXPECT_NE(r.message().find("tissue vertex 2 moves"), std::string::npos) << r.message();
    EXPECT_EQ(st.steps, 0);
    EXPECT_EQ(sim.time(), 0.0);
    EXPECT_EQ(sim.tissue().vertices()[2], tri.vertices[2]);
  }
  // A frame of 1e6 s: the fluid's step (at most max_time_step) would need over 1e6 steps.
  SimulationStepStats st;
  const Status r = sim.advance(1e6, {}, st);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("the fluid's stable step"), std::string::npos) << r.message();
  EXPECT_EQ(sim.time(), 0.0);
  // 10 cm in a frame (6 m/s): 100 steps of a radius, and the simulation goes on.
  std::vector<Vec3f> target = tri.vertices;
  for (Vec3f& v : target) v.x() += 0.1f;
  ASSERT_TRUE(sim.advance(1.0 / 60.0, target, st).ok());
  EXPECT_GE(st.steps, 100);
  EXPECT_EQ(sim.particles().size(), n);
}

// A step length that is NaN, zero or negative is refused with a message: before, NaN and (for the
// implicit solvers) zero made every particle non-finite, and all were removed; a negative one ran
// time backwards.
TEST(StepLimit, StepRefusesALengthThatIsNotPositiveAndFinite) {
  for (const SolverKind k : {SolverKind::Wcsph, SolverKind::Dfsph, SolverKind::Pbf}) {
    SimulationSettings s;
    s.fluid.solver = k;
    s.fluid.particle_radius = 0.001f;
    ASSERT_TRUE(s.validate().ok());
    Simulation sim(s);
    apps::add_fluid_block(sim.particles(), s.fluid, Vec3f::Zero(), Vec3f::Constant(6 * s.fluid.spacing()));
    const std::size_t n = sim.particles().size();
    const Vec3f p0 = sim.particles().position(0);
    for (const float bad : {std::numeric_limits<float>::quiet_NaN(), 0.0f, -1.0f, std::numeric_limits<float>::infinity()}) {
      SimulationStepStats st;
      const Status r = sim.step(bad, st);
      ASSERT_FALSE(r.ok()) << solver_name(k) << " " << bad;
      EXPECT_NE(r.message().find("max_dt must be positive and finite"), std::string::npos) << r.message();
      EXPECT_EQ(sim.particles().size(), n);
      EXPECT_EQ(sim.particles().position(0), p0);
      EXPECT_EQ(sim.time(), 0.0);
      auto solver = FluidSolver::create(s.fluid);
      ParticleSet ps = sim.particles();
      StepStats fs;
      EXPECT_FALSE(solver->step(ps, bad, fs).ok()) << solver_name(k) << " " << bad;
      EXPECT_EQ(ps.size(), n);
    }
    SimulationStepStats st;
    EXPECT_TRUE(sim.step(1e30f, st).ok()) << "a huge cap is the stable step";
    EXPECT_GT(sim.time(), 0.0);
    EXPECT_EQ(sim.particles().size(), n);
  }
}
