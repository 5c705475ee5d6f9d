#include <gtest/gtest.h>

#include <cmath>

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
  s = FluidSettings{};
  s.cfl = 2.0f;
  EXPECT_NE(s.validate().message().find("cfl"), std::string::npos);
}

namespace {

struct ColumnRun {
  ParticleSet ps;
  std::size_t steps = 0;
  double time = 0;
  float max_speed = 0;
  std::size_t lost = 0;
};

ColumnRun run_column(double seconds, int threads) {
  ColumnRun r;
  FluidSettings s = apps::collapsing_column(r.ps, 0.0025f, 0.04f, 0.04f, 0.08f, 0.16f);
  s.threads = threads;
  EXPECT_TRUE(s.validate().ok());
  WcsphSolver solver(s);
  while (r.time < seconds) {
    StepStats st;
    EXPECT_TRUE(solver.step(r.ps, 1.0f, st).ok());
    r.time += st.dt;
    ++r.steps;
    r.max_speed = std::max(r.max_speed, st.max_speed);
    r.lost += st.removed_non_finite + st.removed_out_of_domain;
  }
  return r;
}

}  // namespace

TEST(Wcsph, CollapsingColumnTwoSecondsStaysFiniteBoundedAndComplete) {
  ColumnRun r = run_column(2.0, 0);
  const std::size_t n0 = 16 * 8 * 8;
  ASSERT_EQ(r.ps.size(), n0);
  EXPECT_EQ(r.lost, 0u);
  // Free fall from the column's top bounds the speed: sqrt(2 g H) = 1.25 m/s; allow splashes.
  EXPECT_LT(r.max_speed, 2.0f * std::sqrt(2.0f * 9.81f * 0.08f));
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
