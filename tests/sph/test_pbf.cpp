// Position Based Fluids (PbfSolver): naming and settings, the projection on a lattice, a tank at
// rest, adhesion on a tilted plate, the pour onto the real liver at CFL 4, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "hemo/boundary.hpp"
#include "hemo/collision.hpp"
#include "hemo/kernels.hpp"
#include "hemo/simulation.hpp"
#include "hemo/sph.hpp"
#include "validation.hpp"
#include "workloads.hpp"

using namespace hemo;
using namespace hemo::apps;

namespace {

/// PBF blood of 1 mm radius without gravity.
FluidSettings weightless_pbf() {
  FluidSettings s;
  s.solver = SolverKind::Pbf;
  s.particle_radius = 0.001f;
  s.gravity = Vec3f::Zero();
  return s;
}

/// A lattice block of side L a quarter spacing above the floor of an open box (a spacing d wider
/// on every side, tiled by 2 d) that slides along x and sinks a little over a step of dt.
void block_in_sliding_box(const FluidSettings& s, float L, float dt, TissueSurface& box, ParticleSet& ps) {
  const float d = s.spacing();
  ASSERT_TRUE(box.set_mesh(apps::open_box(Vec3f(-d, -d, 0.0f), Vec3f(L + d, L + d, L), 2 * d)).ok());
  std::vector<Vec3f> moved(box.vertices().begin(), box.vertices().end());
  for (Vec3f& v : moved) v += dt * Vec3f(0.05f, 0.0f, -0.01f);
  ASSERT_TRUE(box.set_positions(moved).ok());
  add_fluid_block(ps, s, Vec3f(0, 0, 0.25f * d), Vec3f(L, L, 0.25f * d + L));
}

/// The block of block_in_sliding_box (side 6 spacings) squeezed to `squeeze` of its size towards
/// the floor's centre (0.93: ~20% compressed), with the box's boundary samples placed; jitter:
/// positions moved by up to 0.05 d and small random velocities (fixed seed).
void squeezed_block(const FluidSettings& s, float dt, bool jitter, TissueSurface& box, ParticleSet& ps,
                    BoundarySamples& bd, float squeeze = 0.93f) {
  const float d = s.spacing(), L = 6 * d;
  block_in_sliding_box(s, L, dt, box, ps);
  if (::testing::Test::HasFatalFailure()) return;
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const Vec3f centre(0.5f * L, 0.5f * L, 0.25f * d);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    Vec3f p = centre + squeeze * (ps.position(i) - centre);
    if (jitter) {
      p += 0.05f * d * Vec3f(u(rng), u(rng), u(rng));
      ps.set_velocity(i, 0.02f * Vec3f(u(rng), u(rng), u(rng)));
    }
    ps.set_position(i, p);
  }
  bd.place(box, s.effective_boundary_spacing(), dt);
}

}  // namespace

TEST(Pbf, IsNamedCreatedAndTakesTheImplicitSolversCflRange) {
  SolverKind k = SolverKind::Wcsph;
  ASSERT_TRUE(parse_solver("pbf", k));
  EXPECT_EQ(k, SolverKind::Pbf);
  EXPECT_EQ(solver_name(SolverKind::Pbf), "pbf");
  EXPECT_FALSE(parse_solver("PBF", k));
  FluidSettings s;
  s.solver = SolverKind::Pbf;
  s.cfl = 4.0f;
  EXPECT_TRUE(s.validate().ok());
  s.cfl = 4.5f;
  const Status bad = s.validate();
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("cfl"), std::string::npos) << bad.message();
  s.cfl = 2.0f;
  EXPECT_NE(dynamic_cast<PbfSolver*>(FluidSolver::create(s).get()), nullptr);
}

// A block compressed by 3% along every axis (9% in volume) and let go without gravity: the
// projection must bring the mean compression below the tolerance within the iteration cap, report
// those iterations and that error, move particles outwards only (the constraint is one-sided),
// and give the step's velocities as the displacement over dt.
TEST(Pbf, ProjectionRemovesACompressionAndReportsItsIterations) {
  FluidSettings s = weightless_pbf();
  s.max_iterations = 100;
  ParticleSet ps;
  const float L = 12 * s.spacing();
  add_fluid_block(ps, s, Vec3f::Zero(), Vec3f::Constant(L));
  const Vec3f centre = Vec3f::Constant(0.5f * L);
  for (std::size_t i = 0; i < ps.size(); ++i) ps.set_position(i, centre + 0.97f * (ps.position(i) - centre));
  PbfSolver solver(s);
  StepStats st;
  ASSERT_TRUE(solver.compute_forces(ps, st).ok());
  // Mean density of the particles farther than h from the block's faces (the outer ones miss
  // neighbours and read low).
  double rho_before = 0.0;
  std::size_t interior = 0;
  const float h = s.support(), lo = 0.5f * L - 0.97f * (0.5f * L - h), hi = L - lo;
  for (std::size_t i = 0; i < ps.size(); ++i)
    if ((ps.position(i).array() > lo).all() && (ps.position(i).array() < hi).all())
      rho_before += ps.get(Field::Density, i), ++interior;
  ASSERT_GT(interior, 200u);
  rho_before /= static_cast<double>(interior);
  const float dt = 0.002f;
  solver.integrate(ps, dt, st);
  EXPECT_GE(st.pressure_iterations, 1);
  EXPECT_LT(st.pressure_iterations, s.max_iterations);
  EXPECT_LE(st.density_error, s.density_tolerance);
  std::size_t outwards = 0, moved = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Vec3f p0 = ps.previous_position(i), p1 = ps.position(i);
    const Vec3f d = p1 - p0;
    ASSERT_NEAR((ps.velocity(i) - d / dt).norm(), 0.0f, 1e-3f) << "velocity = displacement / dt";
    if (d.norm() < 1e-7f) continue;
    ++moved;
    outwards += d.dot(p0 - centre) > 0.0f;
  }
  EXPECT_GT(moved, ps.size() / 2);
  EXPECT_GE(outwards, moved * 99 / 100) << "a compressed block expands";
  std::cout << "[ pbf block ] mean interior density before " << rho_before / s.rest_density << " rho0, "
            << st.pressure_iterations << " iterations to " << st.density_error << "\n";
  EXPECT_GT(rho_before, 1.05 * s.rest_density) << "the block must start compressed";
}

// compute_forces' viscous accelerations (PBF sums them eight neighbours at a time) against the
// Morris et al. (1997) Laplacian summed directly over every pair within h: a block with a shear
// flow and noise, no gravity.
TEST(Pbf, ViscousAccelerationsEqualTheMorrisLaplacianSummedDirectly) {
  FluidSettings s = weightless_pbf();
  s.dynamic_viscosity = 0.05f;
  ParticleSet ps;
  const float L = 10 * s.spacing();
  add_fluid_block(ps, s, Vec3f::Zero(), Vec3f::Constant(L));
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Vec3f p = ps.position(i) + 0.1f * s.spacing() * Vec3f(u(rng), u(rng), u(rng));
    ps.set_position(i, p);
    ps.set_velocity(i, Vec3f(2.0f * p.z(), 0.0f, 0.0f) + 0.01f * Vec3f(u(rng), u(rng), u(rng)));
  }
  PbfSolver solver(s);
  StepStats st;
  ASSERT_TRUE(solver.compute_forces(ps, st).ok());
  const CubicSplineKernel W(s.support());
  const float h = s.support(), mu = s.dynamic_viscosity + s.rest_density * s.effective_numerical_viscosity();
  double worst = 0.0, scale = 0.0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    Vec3d a = Vec3d::Zero();
    for (std::size_t j = 0; j < ps.size(); ++j) {
      if (j == i) continue;
      const Vec3d xij = (ps.position(i) - ps.position(j)).cast<double>();
      const double r2 = xij.squaredNorm();
      if (r2 >= double(h) * h) continue;
      const double g = W.gradient_factor(static_cast<float>(std::sqrt(r2)));
      const double c = ps.get(Field::Mass, j) * 2.0 * mu / (double(ps.get(Field::Density, i)) * ps.get(Field::Density, j)) *
                       g * r2 / (r2 + 0.01 * double(h) * h);
      a += c * (ps.velocity(i) - ps.velocity(j)).cast<double>();
    }
    const Vec3d got(ps.get(Field::AX, i), ps.get(Field::AY, i), ps.get(Field::AZ, i));
    worst = std::max(worst, (got - a).norm());
    scale = std::max(scale, a.norm());
  }
  ASSERT_GT(scale, 0.01) << "the shear must give viscous accelerations";
  EXPECT_LT(worst, 1e-4 * scale) << "largest difference " << worst << " m/s^2 of " << scale;
}

// The same with a moving tissue boundary under the block, boundary friction and adhesion (PBF
// sums the boundary pairs eight at a time too): against the Morris Laplacian over every sample
// within the boundary kernel's support and Akinci's adhesion, summed directly in double, for
// both boundary models.
TEST(Pbf, BoundaryFrictionAndAdhesionEqualTheirTermsSummedDirectly) {
  for (BoundaryModel model : {BoundaryModel::Akinci, BoundaryModel::Short}) {
    FluidSettings s = weightless_pbf();
    s.dynamic_viscosity = 0.05f;
    s.adhesion = 5.0f;
    s.boundary_model = model;
    const float d = s.spacing(), L = 16 * d;
    // An open box around it (floor 10 x 10 spacings), sliding along x and sinking a little over
    // the step.
    const float dt = 0.002f;
    TissueSurface floor;
    ParticleSet ps;
    block_in_sliding_box(s, L, dt, floor, ps);
    if (HasFatalFailure()) return;
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const Vec3f p = ps.position(i) + 0.1f * d * Vec3f(u(rng), u(rng), u(rng));
      ps.set_position(i, p);
      ps.set_velocity(i, Vec3f(2.0f * p.z(), 0.0f, 0.0f) + 0.01f * Vec3f(u(rng), u(rng), u(rng)));
    }
    BoundarySamples bd;
    bd.place(floor, s.effective_boundary_spacing(), dt);
    PbfSolver solver(s);
    StepStats st;
    ASSERT_TRUE(solver.compute_forces(ps, st, &bd).ok());
    const CubicSplineKernel W(s.support()), Wb = solver.boundary_kernel();
    const AdhesionKernel A(Wb.support());
    const double h = s.support(), hb = Wb.support(), strength = solver.boundary_strength();
    const double mu = s.dynamic_viscosity + s.rest_density * s.effective_numerical_viscosity();
    const double mu_b = s.effective_boundary_viscosity(s.dynamic_viscosity);
    double worst = 0.0, scale = 0.0, adhesion = 0.0;
    std::size_t near_floor = 0;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const double rho_i = ps.get(Field::Density, i);
      Vec3d a = Vec3d::Zero();
      for (std::size_t j = 0; j < ps.size(); ++j) {
        const Vec3d xij = (ps.position(i) - ps.position(j)).cast<double>();
        const double r2 = xij.squaredNorm();
        if (j == i || r2 >= h * h) continue;
        const double g = W.gradient_factor(static_cast<float>(std::sqrt(r2)));
        a += ps.get(Field::Mass, j) * 2.0 * mu / (rho_i * ps.get(Field::Density, j)) * g * r2 / (r2 + 0.01 * h * h) *
             (ps.velocity(i) - ps.velocity(j)).cast<double>();
      }
      bool near = false;
      for (std::size_t b = 0; b < bd.binned_count(); ++b) {
        const Vec3d xib = ps.position(i).cast<double>() - Vec3d(bd.x()[b], bd.y()[b], bd.z()[b]);
        const double r2 = xib.squaredNorm(), r = std::sqrt(r2);
        if (r2 >= hb * hb || bd.volume()[b] == 0.0f) continue;
        near = true;
        const double V = bd.volume()[b];
        const double g = Wb.gradient_factor(static_cast<float>(r));
        const Vec3d vb(bd.vx()[b], bd.vy()[b], bd.vz()[b]);
        a += strength * V * 2.0 * mu_b / rho_i * g * r2 / (r2 + 0.01 * h * h) * (ps.velocity(i).cast<double>() - vb);
        if (r > 0.0) {
          const Vec3d f = -double(s.adhesion) * s.rest_density * strength * V * A.value(static_cast<float>(r)) / r * xib;
          a += f;
          adhesion = std::max(adhesion, f.norm());
        }
      }
      near_floor += near;
      const Vec3d got(ps.get(Field::AX, i), ps.get(Field::AY, i), ps.get(Field::AZ, i));
      worst = std::max(worst, (got - a).norm());
      scale = std::max(scale, a.norm());
    }
    const char* name = model == BoundaryModel::Akinci ? "akinci" : "short";
    ASSERT_GT(near_floor, 50u) << name << ": the bottom layers must have boundary neighbours";
    ASSERT_GT(adhesion, 0.01 * scale) << name << ": adhesion must matter";
    EXPECT_LT(worst, 1e-4 * scale) << name << ": largest difference " << worst << " m/s^2 of " << scale;
  }
}

// integrate's projection against the same Jacobi iterations summed directly in double: a
// compressed block in an open box that slides and sinks over the step, both boundary models
// (akinci: one kernel for both kinds of pair, so a block of eight lanes may hold fluid and
// boundary pairs; short: a kernel of its own). The fluid pairs are those within the support at
// the predicted positions (FluidSettings::pairs_at_prediction) or at the step's start, the
// boundary pairs the particle's list (its path's samples), evaluated at the moving positions;
// the samples stand at their end-of-step places.
// Plain Jacobi and over-relaxed (every lambda scaled by w).
TEST(Pbf, ProjectionEqualsTheJacobiIterationsSummedDirectly) {
  for (const bool at_prediction : {true, false})
  for (BoundaryModel model : {BoundaryModel::Akinci, BoundaryModel::Short})
  for (const double w : {1.0, 1.3}) {
    FluidSettings s = weightless_pbf();
    s.pairs_at_prediction = at_prediction;
    s.boundary_model = model;
    s.relaxation = static_cast<float>(w);
    s.max_iterations = 2;
    s.density_tolerance = 1e-6f;  // both projections run
    s.projection_rescue = false;  // and no more
    const float dt = 0.002f;
    TissueSurface box;
    ParticleSet ps;
    BoundarySamples bd;
    squeezed_block(s, dt, /*jitter=*/true, box, ps, bd);
    if (HasFatalFailure()) return;
    PbfSolver solver(s);
    StepStats st;
    ASSERT_TRUE(solver.compute_forces(ps, st, &bd).ok());
    // The step's start (in the solver's order, after compute_forces), and its prediction.
    const std::size_t n = ps.size();
    std::vector<Vec3d> x(n), p(n);
    std::vector<double> V(n);
    for (std::size_t i = 0; i < n; ++i) {
      x[i] = ps.position(i).cast<double>();
      const Vec3d a(ps.get(Field::AX, i), ps.get(Field::AY, i), ps.get(Field::AZ, i));
      p[i] = x[i] + dt * (ps.velocity(i).cast<double>() + dt * a);
      V[i] = ps.get(Field::Mass, i) / s.rest_density;
    }
    const CubicSplineKernel W(s.support()), Wb = solver.boundary_kernel();
    const double h = s.support(), strength = solver.boundary_strength();
    std::vector<std::vector<std::size_t>> nbr(n), bnb(n);
    const std::vector<Vec3d>& listed = at_prediction ? p : x;
    std::size_t differ = 0;  // particles whose pairs at the prediction are not those at the start
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = 0; j < n; ++j) {
        if (j != i && (listed[i] - listed[j]).squaredNorm() < h * h) nbr[i].push_back(j);
        differ += j != i && ((p[i] - p[j]).squaredNorm() < h * h) != ((x[i] - x[j]).squaredNorm() < h * h);
      }
      // The boundary pairs are the particle's boundary list: the samples near its path over the
      // step (BoundaryReach; what the lists hold is Boundary.ListsWidened...'s to check), each
      // evaluated at the moving positions (zero beyond the support).
      for (std::uint32_t k = bd.offsets()[i]; k < bd.offsets()[i + 1]; ++k) bnb[i].push_back(bd.indices()[k]);
    }
    auto sample_end = [&](std::size_t b) {
      return Vec3d(bd.x()[b] + dt * bd.vx()[b], bd.y()[b] + dt * bd.vy()[b], bd.z()[b] + dt * bd.vz()[b]);
    };
    std::size_t with_boundary = 0;
    const std::vector<Vec3d> predicted = p;
    for (int it = 0; it < 2; ++it) {
      std::vector<double> lambda(n);
      std::vector<Vec3d> gb(n);
      for (std::size_t i = 0; i < n; ++i) {
        double rho = V[i] * W.value(0.0f), sq = 0.0;
        Vec3d gf = Vec3d::Zero();
        gb[i] = Vec3d::Zero();
        for (std::size_t j : nbr[i]) {
          const Vec3d xij = p[i] - p[j];
          const float r = static_cast<float>(xij.norm());
          rho += V[j] * W.value(r);
          const Vec3d g = V[j] * W.gradient_factor(r) * xij;
          gf += g;
          sq += g.squaredNorm();
        }
        for (std::size_t b : bnb[i]) {
          const Vec3d xib = p[i] - sample_end(b);
          const float r = static_cast<float>(xib.norm());
          const double sV = strength * bd.volume()[b];
          rho += sV * Wb.value(r);
          gb[i] += sV * Wb.gradient_factor(r) * xib;
        }
        const double C = std::max(rho - 1.0, 0.0);
        lambda[i] = -w * C / std::max((gf + gb[i]).squaredNorm() + sq, 1.0 / (h * h));
      }
      std::vector<Vec3d> dp(n, Vec3d::Zero());
      for (std::size_t i = 0; i < n; ++i) {
        for (std::size_t j : nbr[i]) {
          const Vec3d xij = p[i] - p[j];
          dp[i] += (lambda[i] + lambda[j]) * V[j] * W.gradient_factor(static_cast<float>(xij.norm())) * xij;
        }
        dp[i] += lambda[i] * gb[i];
      }
      for (std::size_t i = 0; i < n; ++i) p[i] += dp[i];
    }
    for (std::size_t i = 0; i < n; ++i) with_boundary += !bnb[i].empty() && nbr[i].size() % 8 != 0;
    // The mean compression at the projected positions: the error reported, which the solver's
    // pass after the capped last projection sums without the lambdas.
    double compressed = 0.0, most = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      double rho = V[i] * W.value(0.0f);
      for (std::size_t j : nbr[i]) rho += V[j] * W.value(static_cast<float>((p[i] - p[j]).norm()));
      for (std::size_t b : bnb[i])
        rho += strength * bd.volume()[b] * Wb.value(static_cast<float>((p[i] - sample_end(b)).norm()));
      compressed += std::max(rho - 1.0, 0.0);
      most = std::max(most, rho - 1.0);
    }
    compressed /= static_cast<double>(n);
    solver.integrate(ps, dt, st);
    ASSERT_EQ(st.pressure_iterations, 2);
    ASSERT_GT(compressed, 1e-4) << "still compressed after two projections";
    EXPECT_NEAR(st.density_error, compressed, 1e-6 + 1e-3 * compressed) << "w " << w << ": the mean compression reported";
    ASSERT_GT(most, 2.0 * compressed) << "a particle far over the mean";
    EXPECT_NEAR(st.max_compression, most, 1e-6 + 1e-3 * most) << "w " << w << ": the worst particle's compression reported";
    // The projection's displacements as the scale: the largest, and the error against it.
    double worst = 0.0, scale = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      worst = std::max(worst, (ps.position(i).cast<double>() - p[i]).norm());
      scale = std::max(scale, (p[i] - predicted[i]).norm());
    }
    const char* name = model == BoundaryModel::Akinci ? "akinci" : "short";
    ASSERT_GT(differ, 0u) << "the case must tell the two lists apart";
    ASSERT_GT(with_boundary, 20u) << name << ": particles with boundary pairs beside a partial block of fluid pairs";
    EXPECT_LT(worst, 1e-4 * scale) << name << ", w " << w << ": largest difference " << worst
                                   << " m of a displacement of " << scale;
    std::cout << "[ pbf projection ] " << name << (at_prediction ? ", pairs at the prediction" : ", pairs at the start")
              << ", w " << w << ": largest difference " << worst << " m of "
              << scale << " m, " << with_boundary << " particles with boundary pairs beside a partial fluid block; "
              << "mean compression " << st.density_error << " against " << compressed << "\n";
  }
}

// Over-relaxation changes how many projections reach the tolerance, not what they reach: the
// squeezed block of the test above (~20% compressed), projected until the mean compression is
// below 1e-5, needs fewer projections at w = 1.2 than plain Jacobi; w = 2 is refused.
TEST(Pbf, OverRelaxationMeetsTheToleranceInFewerProjections) {
  int projections[2] = {0, 0};
  int slot = 0;
  for (const float w : {1.0f, 1.2f}) {
    FluidSettings s = weightless_pbf();
    s.relaxation = w;
    s.max_iterations = 200;
    s.density_tolerance = 1e-5f;
    const float dt = 0.002f;
    TissueSurface box;
    ParticleSet ps;
    BoundarySamples bd;
    squeezed_block(s, dt, /*jitter=*/false, box, ps, bd);
    if (HasFatalFailure()) return;
    PbfSolver solver(s);
    StepStats st;
    ASSERT_TRUE(solver.compute_forces(ps, st, &bd).ok());
    solver.integrate(ps, dt, st);
    EXPECT_LE(st.density_error, s.density_tolerance) << "w " << w << ": the tolerance must be met";
    for (std::size_t i = 0; i < ps.size(); ++i) ASSERT_TRUE(ps.position(i).allFinite()) << "w " << w;
    projections[slot++] = st.pressure_iterations;
  }
  std::cout << "[ pbf relaxation ] projections to 1e-5: w 1 " << projections[0] << ", w 1.2 " << projections[1] << "\n";
  EXPECT_GT(projections[0], 3) << "the squeezed block must take Jacobi several projections";
  EXPECT_LT(projections[1], projections[0]);
  FluidSettings bad = weightless_pbf();
  bad.relaxation = 2.0f;
  const Status v = bad.validate();
  ASSERT_FALSE(v.ok());
  EXPECT_NE(v.message().find("relaxation"), std::string::npos) << v.message();
}

// A block of blood (8 spacings d a side, h = 2 d) whose velocities squeeze it along x by 40%
// over the step: pairs 2 d apart along x at the step's start (not within h) come to 1.2 d.
// Lists made at the start miss them, and the solve meets its tolerance on densities that leave
// them out; listed at the predicted positions (pairs_at_prediction, the default) they are in
// the solve. The compression that every pair within h at the step's end gives, summed here
// directly, tells the two apart (measured: 0% with the prediction's pairs, 3 projections;
// 0.42% with the start's, 4 projections, each solve meeting the 0.1% tolerance on its own).
TEST(Pbf, PairsThatComeWithinTheSupportDuringTheStepAreProjected) {
  double left_over[2] = {0.0, 0.0};
  int projections[2] = {0, 0};
  for (const bool at_prediction : {true, false}) {
    FluidSettings s = weightless_pbf();
    s.pairs_at_prediction = at_prediction;
    const float d = s.spacing(), L = 8 * d, dt = 0.002f, k = 0.4f / dt;
    ParticleSet ps;
    add_fluid_block(ps, s, Vec3f::Zero(), Vec3f(L, L, L));
    float cx = 0.0f;
    for (std::size_t i = 0; i < ps.size(); ++i) cx += ps.position(i).x() / static_cast<float>(ps.size());
    for (std::size_t i = 0; i < ps.size(); ++i) ps.set_velocity(i, Vec3f(-k * (ps.position(i).x() - cx), 0, 0));
    PbfSolver solver(s);
    StepStats st;
    ASSERT_TRUE(solver.compute_forces(ps, st, nullptr).ok());
    solver.integrate(ps, dt, st);
    EXPECT_LE(st.density_error, s.density_tolerance) << "the solve meets its tolerance on its own pairs";
    const CubicSplineKernel W(s.support());
    const double V = s.particle_mass() / s.rest_density;
    double total = 0.0;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      double rho = V * W.value(0.0f);
      for (std::size_t j = 0; j < ps.size(); ++j)
        if (j != i) rho += V * W.value((ps.position(i) - ps.position(j)).norm());
      total += std::max(rho - 1.0, 0.0);
    }
    left_over[!at_prediction] = total / static_cast<double>(ps.size());
    projections[!at_prediction] = st.pressure_iterations;
  }
  std::cout << "[ pbf squeezed block ] mean compression of every pair at the step's end: " << 100 * left_over[0]
            << "% with the pairs at the prediction (" << projections[0] << " projections), " << 100 * left_over[1]
            << "% with the start's (" << projections[1] << ")\n";
  EXPECT_LE(left_over[0], 1e-3) << "the prediction's pairs: within the tolerance";
  EXPECT_GT(left_over[1], 2e-3) << "the start's lists leave the new pairs' compression";
}

// A solve past four projections lists its fluid pairs again at the projected positions once some
// particle is h / 10 from where it was listed (pbf.cpp, kRelistFrom), and not before: relisted
// every five projections whatever the motion (the twenty-eighth session), the full PBF tank at
// the defaults, 75 projections a step and under 0.04 h of motion, had its median speed go from
// 0.42 to 2.9 mm/s. A free block of 16 spacings squeezed to `squeeze` of its size springs back in
// its solve: squeezed to 0.85 its edges sit 1.2 d = 0.6 h inside where they were, squeezed to
// 0.995 at most 0.02 h. Both solves run past four projections to a tolerance of 1e-5 and meet it
// (measured: 21 projections, 3 relistings; 18 projections, none).
TEST(Pbf, ALongSolveRelistsItsPairsOnceParticlesMovedFarFromTheirLists) {
  int relistings[2] = {0, 0}, projections[2] = {0, 0}, slot = 0;
  for (const float squeeze : {0.85f, 0.995f}) {
    FluidSettings s = weightless_pbf();
    s.max_iterations = 200;
    s.density_tolerance = 1e-5f;
    const float d = s.spacing(), L = 16 * d;
    ParticleSet ps;
    add_fluid_block(ps, s, Vec3f::Zero(), Vec3f(L, L, L));
    const Vec3f centre(0.5f * L, 0.5f * L, 0.5f * L);
    for (std::size_t i = 0; i < ps.size(); ++i) ps.set_position(i, centre + squeeze * (ps.position(i) - centre));
    PbfSolver solver(s);
    StepStats st;
    ASSERT_TRUE(solver.compute_forces(ps, st, nullptr).ok());
    solver.integrate(ps, 0.002f, st);
    EXPECT_LE(st.density_error, s.density_tolerance) << "squeeze " << squeeze << ": the tolerance must be met";
    for (std::size_t i = 0; i < ps.size(); ++i) ASSERT_TRUE(ps.position(i).allFinite()) << "squeeze " << squeeze;
    relistings[slot] = st.pair_relistings;
    projections[slot++] = st.pressure_iterations;
  }
  std::cout << "[ pbf relisting ] squeeze 0.85: " << projections[0] << " projections, " << relistings[0]
            << " relistings; 0.995: " << projections[1] << " projections, " << relistings[1] << " relistings\n";
  EXPECT_GT(projections[0], 4);
  EXPECT_GT(projections[1], 4) << "the case is a long solve that moves little";
  EXPECT_GE(relistings[0], 1) << "the spring-back moves particles past h / 10";
  EXPECT_EQ(relistings[1], 0) << "nothing moved h / 10: the start's lists hold";
}

// The small tank at rest of the DFSPH tests (8 x 8 x 12 spacings, short boundary, 0.8 s) with
// PBF: the same bars as DFSPH's there (bottom within 5%, layer RMS 4%; the goals' 2% / 3% are for
// `hemo validate`'s size), and no particle pushed out or lost.
TEST(Pbf, TankAtRestReadsTheHydrostaticPressure) {
  const HydrostaticResult t = run_hydrostatic(SolverKind::Pbf, 0.001f, 8, 12, 0.8, -1.0f, 0, {}, BoundaryModel::Short);
  ASSERT_TRUE(t.cost.error.empty()) << t.cost.error;
  const float bottom = t.bottom_pressure / t.rho_g_h - 1.0f;
  std::cout << "[ tank 8 x 8 x 12 pbf short ] bottom " << 100 * bottom << "%, RMS " << 100 * t.profile_rms
            << "%, v_max " << 1e3f * t.max_speed << " mm/s (median " << 1e3f * t.median_speed << "), "
            << t.cost.mean_pressure_iterations << " iterations, dt " << t.cost.mean_dt_ms << " ms\n";
  EXPECT_LT(std::abs(bottom), 0.05f);
  EXPECT_LT(t.profile_rms, 0.04f);
  EXPECT_LT(t.max_speed, 0.05f) << "settled: slower than 5 cm/s";
}

// The same tank at the real-time benchmark's settings (cfl 4, steps of 1/240 s, at most 4
// projections, relaxation 1.2). Twelve layers need ~26 Jacobi projections a step: with the cap
// kept hard the tank boils (measured: worst mean compression 11.7%, v_max 139 mm/s, median 63);
// the rescue projects on where the cap leaves over five tolerances (measured: 0.20%, 6.3 mm/s,
// median 1.4, bottom +0.7%).
TEST(Pbf, ACappedSolveIsCarriedOnWhereItLeavesAPoolCompressed) {
  ImplicitOverrides realtime = realtime_pbf_overrides();
  const HydrostaticResult on = run_hydrostatic(SolverKind::Pbf, 0.001f, 8, 12, 0.8, -1.0f, 0, realtime, BoundaryModel::Short);
  realtime.projection_rescue = false;
  const HydrostaticResult off = run_hydrostatic(SolverKind::Pbf, 0.001f, 8, 12, 0.8, -1.0f, 0, realtime, BoundaryModel::Short);
  ASSERT_TRUE(on.cost.error.empty()) << on.cost.error;
  ASSERT_TRUE(off.cost.error.empty()) << off.cost.error;
  for (const HydrostaticResult* t : {&on, &off})
    std::cout << "[ tank 8 x 8 x 12 pbf real-time settings, rescue " << (t == &on ? "on" : "off") << " ] bottom "
              << 100 * (t->bottom_pressure / t->rho_g_h - 1.0f) << "%, worst mean compression "
              << 100 * t->cost.max_density_error << "%, v_max " << 1e3f * t->max_speed << " mm/s (median "
              << 1e3f * t->median_speed << "), " << t->cost.mean_pressure_iterations << " projections\n";
  EXPECT_GT(on.cost.mean_pressure_iterations, 4.0);
  EXPECT_LE(on.cost.max_density_error, 2.0f * 1e-3f * 1.0001f) << "every step ends within two tolerances";
  EXPECT_LT(std::abs(on.bottom_pressure / on.rho_g_h - 1.0f), 0.05f);
  EXPECT_LT(on.max_speed, 0.05f) << "settled: slower than 5 cm/s";
  EXPECT_LE(off.cost.mean_pressure_iterations, 4.0);
  EXPECT_GT(off.cost.max_density_error, 5.0f * 1e-3f) << "the hard cap lets the compression build up";
  EXPECT_GT(off.median_speed, 10.0f * on.median_speed);
}

// At the real-time setting's cfl 4 the fastest particle moves 4 d = 2 h in a step. Its boundary
// list must hold the samples near the whole path: with the path's chord cut at 15/16 h (until
// the twenty-seventh session) a list missed those near its second half, and the dam break at 40
// per a (short model) led the experiment by 54%. Particles falling at 2 m/s onto a floor, their
// lists against the samples within h of the point three quarters along the path.
TEST(Pbf, AFastParticlesBoundaryListCoversItsPathAtCfl4) {
  FluidSettings s;
  s.solver = SolverKind::Pbf;
  s.particle_radius = 0.001f;
  s.cfl = 4.0f;
  s.max_time_step = 1.0f / 240.0f;
  const float d = s.spacing(), h = s.support(), v = 2.0f;
  TissueSurface floor;
  ASSERT_TRUE(floor.set_mesh(apps::open_box(Vec3f(-20 * d, -20 * d, 0.0f), Vec3f(20 * d, 20 * d, 20 * d), 2 * d)).ok());
  BoundarySamples bd;
  bd.place(floor, s.effective_boundary_spacing(), s.max_time_step);
  ParticleSet ps;
  const Vec3f dir = Vec3f(0.3f, 0.0f, -1.0f).normalized();
  // Three quarters along the path (6 mm: 5.75 mm down), half a support above the floor.
  for (int k = 0; k < 5; ++k) ps.add(Vec3f(-4 * d + 2.5f * d * k, 0.3f * d * k, 0.5f * h + 5.75e-3f), v * dir, s.particle_mass());
  PbfSolver solver(s);
  StepStats st;
  ASSERT_TRUE(solver.compute_forces(ps, st, &bd).ok());
  const float dt = std::min(s.max_time_step, s.cfl * d / v);
  ASSERT_GT(dt * v, 1.9f * h) << "the case is about a path of two supports";
  std::size_t checked = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Vec3f q = ps.position(i) + 0.75f * dt * ps.velocity(i);  // gravity adds 0.1 mm over the step
    std::vector<std::uint32_t> listed(bd.indices().begin() + bd.offsets()[i], bd.indices().begin() + bd.offsets()[i + 1]);
    std::sort(listed.begin(), listed.end());
    for (std::size_t b = 0; b < bd.binned_count(); ++b) {
      if ((Vec3f(bd.x()[b], bd.y()[b], bd.z()[b]) - q).norm() >= h) continue;
      ++checked;
      EXPECT_TRUE(std::binary_search(listed.begin(), listed.end(), static_cast<std::uint32_t>(b)))
          << "particle " << i << " does not list sample " << b;
    }
  }
  EXPECT_GT(checked, 50u) << "the path's end reaches the floor's samples";
}

TEST(Pbf, DropOnATiltedPlateClingsWithAdhesionAndSlidesFasterWithout) {
  TiltedPlateCase c;
  c.solver = SolverKind::Pbf;
  c.surface_tension = 0.2f;
  c.adhesion = 5.0f;
  const TiltedPlateResult on = run_tilted_plate(c);
  c.adhesion = 0.0f;
  const TiltedPlateResult off = run_tilted_plate(c);
  std::cout << "[ tilted plate pbf ] adhesion on: " << 100 * on.attached << "% attached, " << 1e3 * on.travelled
            << " mm downhill; off: " << 100 * off.attached << "% attached, " << 1e3 * off.travelled << " mm\n";
  ASSERT_TRUE(on.cost.error.empty() && off.cost.error.empty()) << on.cost.error << off.cost.error;
  EXPECT_GE(on.attached, 0.9f) << "with adhesion the drop stays on the plate";
  EXPECT_GT(on.travelled, 0.004f) << "and runs down (more than two spacings)";
  EXPECT_GT(off.travelled, 2.0f * on.travelled) << "without adhesion it slides faster";
}

namespace {

struct PourRun {
  ParticleSet ps;
  std::size_t emitted = 0, max_inside = 0, steps = 0;
  float mean_dt = 0.0f;
};

// Blood poured on the squashed 2,052-triangle liver in its tray with PBF at the real-time
// benchmark's settings (CFL 4, relaxation 1.2), stepped in 60 Hz frames as a host would; the
// liver's inside counted after every frame.
PourRun pour(double seconds, int threads) {
  PourRun out;
  LiverPour scene;
  EXPECT_TRUE(make_liver_pour("liver_openhelp_2052.stl", 0.001f, 0.006f, 2000, scene).ok());
  scene.amplitude = 0.12f;
  SimulationSettings& s = scene.settings;
  set_realtime_pbf(s.fluid);
  s.fluid.threads = threads;
  s.tissue_boundary = true;
  const SurfaceMesh mesh = scene.in_tray();
  TissueSurface liver;
  EXPECT_TRUE(liver.set_mesh(scene.rest).ok());
  Simulation sim(s);
  EXPECT_TRUE(sim.tissue().set_mesh(mesh).ok());
  std::vector<Vec3f> target;
  const double frame = 1.0 / 60.0;
  double dt_sum = 0.0;
  while (sim.time() < seconds - 1e-9) {
    scene.deformed_in_tray(sim.time() + frame, mesh, target);
    SimulationStepStats st;
    EXPECT_TRUE(sim.advance(frame, target, st).ok());
    EXPECT_EQ(st.fluid.removed_non_finite, 0u);
    EXPECT_LE(st.fluid.pressure_iterations, st.steps * s.fluid.max_iterations);
    out.emitted += st.emitted;
    out.steps += static_cast<std::size_t>(st.steps);
    dt_sum += frame;
    std::size_t inside = 0;
    EXPECT_TRUE(scene.count_inside_liver(sim, liver, inside).ok());
    out.max_inside = std::max(out.max_inside, inside);
  }
  out.mean_dt = static_cast<float>(dt_sum / std::max<std::size_t>(1, out.steps));
  out.ps = sim.particles();
  return out;
}

}  // namespace

TEST(Pbf, PourOntoASquashedLiverAtCfl4KeepsEveryParticleOutAndNoneLost) {
  const PourRun r = pour(0.8, 0);
  std::cout << "[ pbf pour ] " << r.ps.size() << " particles, " << r.steps << " steps (mean dt "
            << 1e3f * r.mean_dt << " ms), most inside after a frame " << r.max_inside << "\n";
  EXPECT_EQ(r.ps.size(), r.emitted) << "none lost";
  EXPECT_GE(r.emitted, 1500u);
  EXPECT_EQ(r.max_inside, 0u) << "blood inside the liver";
  EXPECT_GT(r.mean_dt, 0.0025f) << "the implicit solver's long steps (WCSPH needs ~0.1 ms)";
}

TEST(Pbf, SameInputGivesTheSameOutputWhateverTheThreadCount) {
  const PourRun a = pour(0.25, 1), b = pour(0.25, 2);
  ASSERT_EQ(a.steps, b.steps);
  ASSERT_EQ(a.ps.size(), b.ps.size());
  for (std::size_t i = 0; i < a.ps.size(); ++i) {
    ASSERT_EQ(a.ps.ids()[i], b.ps.ids()[i]);
    ASSERT_EQ(a.ps.position(i), b.ps.position(i)) << "thread count changed the result at particle " << i;
  }
}
