#include <gtest/gtest.h>

#include <cmath>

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
