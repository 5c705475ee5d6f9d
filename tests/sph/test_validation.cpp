// Physical validation at test-suite size with the implicit solver (DFSPH) and the tank or plate as
// a tissue boundary. `hemo validate` runs these and the hydrostatic tank, with both solvers.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "validation.hpp"

using namespace hemo;
using namespace hemo::apps;

// The dam break at 32 and 40 particles per a, the column settled behind a gate first: within 5%
// of the experiment to T = 3 after a time shift of at most 0.2 (the bound is 10%), every
// step's solve ending near its 0.1% tolerance. The finer run is not asserted to be closer: from
// the settled start every run from 16 to 40 particles per a reads 3-5.6% with no trend (DFSPH
// akinci 4.1 / 4.5 / 4.0 / 3.3 / 3.9% at 16 / 20 / 24 / 32 / 40; a settling of 20 instead of 30
// steps moves a run's figure by up to 0.5 points), so which of two runs is closer is noise.
// `hemo validate` still reports it per pair.
static void expect_dam_break_follows_the_experiment(SolverKind solver, BoundaryModel boundary, const char* label) {
  for (int per_a : {32, 40}) {
    const DamBreakResult r = run_dam_break(solver, 0.05f, per_a, 6, 3.1, 0, {}, boundary);
    std::cout << "[ dam break " << label << " ] " << per_a << " per a, " << r.cost.particles << " particles, "
              << r.cost.steps << " steps (dt " << r.cost.mean_dt_ms << " ms, " << r.cost.mean_pressure_iterations
              << " iterations), shift " << r.shift << ", max rel error " << r.max_rel_error << ", mean "
              << r.mean_rel_error << ", wall " << r.cost.wall_s << " s\n";
    ASSERT_TRUE(r.cost.error.empty()) << r.cost.error;
    EXPECT_LE(std::abs(r.shift), 0.2f + 1e-6f);
    EXPECT_LT(r.max_rel_error, 0.05f) << per_a << " particles per a";
    EXPECT_LE(r.cost.max_density_error, 0.0015f);
  }
}

TEST(Validation, DfsphDamBreakFollowsMartinAndMoyceAtTwoResolutions) {
  expect_dam_break_follows_the_experiment(SolverKind::Dfsph, BoundaryModel::Akinci, "dfsph");
}

// PBF with both boundary models. With the akinci walls and the column released as placed on its
// lattice (wall layers 5-16% compressed), PBF's front led the experiment by 20-24% early on
// (9.3% / 11.2% after the largest shift); from the settled start it reads 3.3% / 4.1%.
TEST(Validation, PbfDamBreakFollowsMartinAndMoyceAtTwoResolutions) {
  expect_dam_break_follows_the_experiment(SolverKind::Pbf, BoundaryModel::Akinci, "pbf akinci");
  expect_dam_break_follows_the_experiment(SolverKind::Pbf, BoundaryModel::Short, "pbf short");
}

// PBF at long steps (cfl 2: 2 ms, the dam break's longest): each particle's boundary list covers
// the samples near its path over the step (BoundaryReach). With lists of the start positions
// alone, particles running along the floor's edges met samples their lists did not hold, ended at
// the collision distance from both walls and shot along the edges at up to 4.7 m/s: the front
// led the experiment by 54% (short) and 27% (akinci). Measured with the path's lists: 4.1% / 4.0%,
// fastest 1.16 / 1.20 m/s (short: 4.5% before its floor was sampled at its spacing, see below).
TEST(Validation, PbfDamBreakAtLongStepsFollowsTheExperiment) {
  for (BoundaryModel boundary : {BoundaryModel::Short, BoundaryModel::Akinci}) {
    ImplicitOverrides implicit;
    implicit.cfl = 2.0f;
    const DamBreakResult r = run_dam_break(SolverKind::Pbf, 0.05f, 32, 6, 3.1, 0, implicit, boundary);
    ASSERT_TRUE(r.cost.error.empty()) << r.cost.error;
    std::cout << "[ dam break pbf cfl 2, " << boundary_model_name(boundary) << " ] " << r.cost.steps << " steps (dt "
              << r.cost.mean_dt_ms << " ms), shift " << r.shift << ", max rel error " << r.max_rel_error << ", fastest "
              << r.cost.max_speed << " m/s\n";
    EXPECT_GT(r.cost.mean_dt_ms, 1.5) << "the case is about long steps";
    EXPECT_LE(std::abs(r.shift), 0.2f + 1e-6f);
    EXPECT_LT(r.max_rel_error, 0.10f);
    EXPECT_LT(r.cost.max_speed, 1.5f * std::sqrt(2.0f * 9.81f * 0.05f)) << "faster than a fall from the column's top";
  }
}

// The short walls at a finer resolution, 48 particles per a (r = 0.52 mm), PBF at 2 ms steps.
// The tank's floor and long walls are single triangles 30 cm long; until the twenty-eighth session
// the sampler placed at most 256 samples along an edge, 1.17 mm apart along the floor against the
// short kernel's 1.04 mm support here: the fluid sank into the holes, 740 floor particles were
// 10-130% compressed while the mean met the tolerance, and PBF shot them off along the floor at
// up to 39 m/s (30% off the experiment; at 56 per a with the default cfl, 11 m/s). Measured since:
// 3.3%, fastest 1.7 m/s (1.13 m/s since a long solve relists its pairs, pbf.cpp).
// PBF's dam break at 48 particles per a with `implicit` and `boundary`: within 5% of the
// experiment, and no particle faster than twice a fall from the column's top.
static DamBreakResult expect_finer_pbf_dam_break_follows_the_experiment(ImplicitOverrides implicit,
                                                                        BoundaryModel boundary, const char* label) {
  const DamBreakResult r = run_dam_break(SolverKind::Pbf, 0.05f, 48, 6, 3.1, 0, implicit, boundary);
  EXPECT_TRUE(r.cost.error.empty()) << r.cost.error;
  std::cout << "[ dam break pbf " << label << ", 48 per a ] " << r.cost.particles << " particles, " << r.cost.steps
            << " steps (dt " << r.cost.mean_dt_ms << " ms, " << r.cost.mean_pressure_iterations << " projections, "
            << r.cost.pair_relistings << " relistings), shift " << r.shift << ", max rel error " << r.max_rel_error << ", fastest " << r.cost.max_speed << " m/s\n";
  EXPECT_LE(std::abs(r.shift), 0.2f + 1e-6f);
  EXPECT_LT(r.max_rel_error, 0.05f);
  EXPECT_LT(r.cost.max_speed, 2.0f * std::sqrt(2.0f * 9.81f * 0.05f)) << "no particle shot off";
  return r;
}

TEST(Validation, PbfDamBreakWithShortWallsAtAFinerResolutionFollowsTheExperiment) {
  ImplicitOverrides implicit;
  implicit.cfl = 2.0f;
  expect_finer_pbf_dam_break_follows_the_experiment(implicit, BoundaryModel::Short, "cfl 2, short");
}

// The real-time settings on a deeper, finer column: 48 particles per a. Its rescued steps run
// ~90 projections, which move particles by more than the step's start lists hold; listed once
// (until the twenty-eighth session), thousands of particles near the floor started steps 2-5x
// the rest density and the run was 7.6% off with particles at 4.1 m/s (56 per a: 99%, 11 m/s;
// 48 per a short: non-finite). A step past four projections lists its pairs again at the
// projected positions, every five once some particle has moved h / 10 from its lists (pbf.cpp,
// kRelistFrom): measured 3.8%, fastest 1.15 m/s.
TEST(Validation, PbfDamBreakAtTheRealTimeSettingsHoldsAFinerColumn) {
  const DamBreakResult r = expect_finer_pbf_dam_break_follows_the_experiment(
      realtime_pbf_overrides(), BoundaryModel::Akinci, "real-time settings, akinci");
  EXPECT_GT(r.cost.pair_relistings, 0) << "its long solves move particles past h / 10 and relist";
}

// PBF at the real-time benchmark's settings (cfl 4, steps of at most 1/240 s, at most 4
// projections, relaxation 1.2): the 32-layer column needs ~30 Jacobi projections a step, and the
// cap let its compression build up until it blew up (4 km/s; 258% off the experiment). The
// rescue (FluidSettings::projection_rescue) projects a step on where the cap left the fluid over
// five tolerances compressed. Measured: 3.2% after a shift of 0.15, ~63 projections a step (~57
// before a long solve relisted its pairs), the worst step's mean compression 0.45% (a rescue
// that reached its 100 projections; 4.8% capped).
TEST(Validation, PbfDamBreakAtTheRealTimeSettingsFollowsTheExperiment) {
  const ImplicitOverrides implicit = realtime_pbf_overrides();
  const DamBreakResult r = run_dam_break(SolverKind::Pbf, 0.05f, 32, 6, 3.1, 0, implicit, BoundaryModel::Akinci);
  ASSERT_TRUE(r.cost.error.empty()) << r.cost.error;
  std::cout << "[ dam break pbf real-time settings, akinci ] " << r.cost.steps << " steps (dt " << r.cost.mean_dt_ms
            << " ms, " << r.cost.mean_pressure_iterations << " projections), shift " << r.shift << ", max rel error "
            << r.max_rel_error << ", worst mean compression " << r.cost.max_density_error << ", fastest "
            << r.cost.max_speed << " m/s\n";
  EXPECT_GT(r.cost.mean_pressure_iterations, 4.0) << "the column needs more than the cap";
  EXPECT_LE(std::abs(r.shift), 0.2f + 1e-6f);
  EXPECT_LT(r.max_rel_error, 0.10f);
  EXPECT_LT(r.cost.max_density_error, 0.01f) << "no step ends over 1% compressed";
}

// The settled start is what makes the akinci runs follow the experiment: released from its
// lattice, the same PBF run's front leads by more than 5% (9.3% at 32 per a).
TEST(Validation, DamBreakFromTheLatticeStartsWithAPressurePulseNextToAkinciWalls) {
  const DamBreakResult lattice = run_dam_break(SolverKind::Pbf, 0.05f, 32, 6, 3.1, 0, {}, BoundaryModel::Akinci, 0.0f,
                                               DensitySolver::Jacobi, DamBreakStart::Lattice);
  ASSERT_TRUE(lattice.cost.error.empty()) << lattice.cost.error;
  std::cout << "[ dam break pbf akinci, lattice start ] max rel error " << lattice.max_rel_error << ", fastest "
            << lattice.cost.max_speed << " m/s\n";
  EXPECT_GT(lattice.max_rel_error, 0.05f);
}

// A dam break whose walls are tiled at one spacing (one Akinci sample per half a spacing
// squared) starts with its wall layers ~6% compressed and its corners 17%; the first step's
// solve moves particles by up to 0.4 spacings, beyond what its linear prediction holds, and one
// bulk particle starts the second step 28-32% compressed. The Jacobi solver alone then flew
// apart (100 m/s within 4 ms; this test was disabled until the eighth session). Now such a step
// goes to the Gauss-Seidel sweeps (StepStats::gauss_seidel_rescues): the run must follow the
// experiment within 10% to T = 3 (measured: 7.1%, one or two rescued steps) and never outrun a
// fall from the column's top.
TEST(Validation, DfsphDamBreakOnFinelySampledWallsCollapsesWithoutBlowingUp) {
  const float a = 0.05f;
  const int per_a = 32;
  const DamBreakResult r = run_dam_break(SolverKind::Dfsph, a, per_a, 6, 3.1, 0, {}, BoundaryModel::Akinci, a / per_a,
                                         DensitySolver::Jacobi, DamBreakStart::Lattice);
  ASSERT_TRUE(r.cost.error.empty()) << r.cost.error;
  std::cout << "[ dam break dfsph, tiled walls ] " << r.cost.steps << " steps, fastest " << r.cost.max_speed
            << " m/s, shift " << r.shift << ", max rel error " << r.max_rel_error << "\n";
  EXPECT_LT(r.cost.max_speed, 1.5f * std::sqrt(2.0f * 9.81f * a)) << "faster than a fall from the column's top";
  EXPECT_LE(std::abs(r.shift), 0.2f + 1e-6f);
  EXPECT_LT(r.max_rel_error, 0.10f);
}

TEST(Validation, GaussSeidelDfsphDamBreakOnFinelySampledWallsFollowsTheExperiment) {
  // The case above with the Gauss-Seidel density solver for every step: each correction
  // is applied at once and an over-pressed particle gives pressure back, so the start's wall
  // compression is worked off without the blow-up.
  const float a = 0.05f;
  const int per_a = 32;
  const DamBreakResult r = run_dam_break(SolverKind::Dfsph, a, per_a, 6, 3.1, 0, {}, BoundaryModel::Akinci, a / per_a,
                                         DensitySolver::GaussSeidel, DamBreakStart::Lattice);
  ASSERT_TRUE(r.cost.error.empty()) << r.cost.error;
  std::cout << "[ dam break dfsph gauss_seidel, tiled walls ] " << r.cost.steps << " steps, fastest " << r.cost.max_speed
            << " m/s, shift " << r.shift << ", max rel error " << r.max_rel_error << ", wall " << r.cost.wall_s << " s\n";
  EXPECT_LT(r.cost.max_speed, 1.5f * std::sqrt(2.0f * 9.81f * a)) << "faster than a fall from the column's top";
  EXPECT_LE(std::abs(r.shift), 0.2f + 1e-6f);
  EXPECT_LT(r.max_rel_error, 0.10f);
}

// The tank itself fails its goals (see the README); what is tested here is its gauge: a DFSPH
// step's pressure is its impulse over dt, which varies from step to step, so a single end-of-run
// snapshot read anywhere from +6% to +28% at the floor depending on where the run ended, and a
// sliver of a last step (t_end = 0.8015 s here) shook the tank; so did a cascade of halved end
// steps (1.3, 0.66, 0.33, 0.17 ms) that rounding set off when the rest equalled the last step
// (t_end = 0.75 s here: the floor read 37% high, 4 cm/s). The reading, averaged over the run's
// last fifth with the end split into equal steps, must not depend on where the run ends.
TEST(Validation, TankFloorReadingDoesNotDependOnWhereTheRunEnds) {
  const HydrostaticResult a = run_hydrostatic(SolverKind::Dfsph, 0.001f, 8, 12, 0.8, -1.0f);
  ASSERT_TRUE(a.cost.error.empty()) << a.cost.error;
  ASSERT_GT(a.rho_g_h, 0.0f);
  EXPECT_TRUE(std::isfinite(a.bottom_pressure) && a.bottom_pressure > 0.0f);
  // The report's count of particles over the speed limit agrees with its speed figures.
  EXPECT_EQ(a.above_limit > 0, a.max_speed > a.speed_limit);
  EXPECT_LE(a.above_limit, a.cost.particles);
  if (a.median_speed > a.speed_limit) {
    EXPECT_GE(2 * a.above_limit, a.cost.particles);
  } else {
    EXPECT_LE(2 * a.above_limit, a.cost.particles + 1);
  }
  // The window's speed checks: instants 0.1 s apart over the last fifth (0.64 and 0.74 s).
  EXPECT_EQ(a.speed_checks, 2);
  EXPECT_LE(a.speed_checks_met, a.speed_checks);
  // Ended 1.5 ms later the window is nearly the same: within 1% of rho g H. Ended 50 ms earlier
  // it starts 40 ms earlier, while the tank still settles: within 2% (the cascade read +37%).
  for (const auto& [t_end, tol] : {std::pair{0.8015, 0.01f}, std::pair{0.75, 0.02f}}) {
    const HydrostaticResult b = run_hydrostatic(SolverKind::Dfsph, 0.001f, 8, 12, t_end, -1.0f);
    ASSERT_TRUE(b.cost.error.empty()) << b.cost.error;
    std::cout << "[ tank 8 x 8 x 12 dfsph ] floor " << a.bottom_pressure << " / " << b.bottom_pressure
              << " Pa at t = 0.8 / " << t_end << " s, rho g H " << a.rho_g_h << " Pa, layer RMS " << a.profile_rms
              << " / " << b.profile_rms << ", max speed " << a.max_speed << " / " << b.max_speed << " m/s\n";
    EXPECT_LT(std::abs(a.bottom_pressure - b.bottom_pressure), tol * a.rho_g_h) << "t_end " << t_end;
    EXPECT_LT(std::abs(a.profile_rms - b.profile_rms), tol) << "t_end " << t_end;
  }
}

TEST(Validation, ShortBoundaryModelReadsTheTanksHydrostaticPressureWhereAkinciReadsHigh) {
  // The same small tank at rest (8 x 8 x 12 spacings, 0.8 s) with both boundary models: one layer
  // of Akinci samples makes the floor layer carry ~1.5x its pressure (+22% at the floor here);
  // the short model stands for the fluid the walls replace. The goals' 2% / 3% are reached at
  // `hemo validate`'s full size (the walls' share shrinks with the tank); here the short model
  // must be within 5% / 4% and at least three times closer than akinci on both figures.
  const HydrostaticResult a = run_hydrostatic(SolverKind::Dfsph, 0.001f, 8, 12, 0.8, -1.0f, 0, {}, BoundaryModel::Akinci);
  const HydrostaticResult s = run_hydrostatic(SolverKind::Dfsph, 0.001f, 8, 12, 0.8, -1.0f, 0, {}, BoundaryModel::Short);
  ASSERT_TRUE(a.cost.error.empty() && s.cost.error.empty()) << a.cost.error << s.cost.error;
  const float ea = std::abs(a.bottom_pressure / a.rho_g_h - 1.0f), es = std::abs(s.bottom_pressure / s.rho_g_h - 1.0f);
  std::cout << "[ tank ] bottom pressure error akinci " << 100 * ea << "%, short " << 100 * es << "%; profile RMS akinci "
            << 100 * a.profile_rms << "%, short " << 100 * s.profile_rms << "%\n";
  EXPECT_LT(es, 0.05f);
  EXPECT_LT(s.profile_rms, 0.04f);
  EXPECT_LT(3.0f * es, ea);
  EXPECT_LT(3.0f * s.profile_rms, a.profile_rms);
  EXPECT_LE(s.cost.max_density_error, 0.0015f) << "the density solver reaches its tolerance";
}

TEST(Validation, GaussSeidelDensitySolverSettlesATankWhereJacobiJitters) {
  // The quick tank of `hemo validate` (10 x 10 x 20 spacings, short boundary, DFSPH, 1.5 s) with
  // both density solvers at the default tolerance. Measured (1 and 2 threads alike): Jacobi v_max
  // 11.3 mm/s, median 1.74; Gauss-Seidel 3.8 / 0.24, bottom +1.7%, RMS 1.8%, 25 sweeps a step.
  // Gauss-Seidel must be at least three times quieter at the median and twice at the fastest,
  // meet its tolerance, and read the hydrostatic pressure as well (bottom within 2.5%, RMS 3%).
  const HydrostaticResult j = run_hydrostatic(SolverKind::Dfsph, 0.001f, 10, 20, 1.5, -1.0f, 0, {}, BoundaryModel::Short);
  const HydrostaticResult g = run_hydrostatic(SolverKind::Dfsph, 0.001f, 10, 20, 1.5, -1.0f, 0, {}, BoundaryModel::Short,
                                              DensitySolver::GaussSeidel);
  ASSERT_TRUE(j.cost.error.empty() && g.cost.error.empty()) << j.cost.error << g.cost.error;
  std::cout << "[ tank ] jacobi v_max " << 1e3f * j.max_speed << " mm/s, median " << 1e3f * j.median_speed
            << "; gauss_seidel v_max " << 1e3f * g.max_speed << ", median " << 1e3f * g.median_speed << ", bottom "
            << 100 * (g.bottom_pressure / g.rho_g_h - 1.0f) << "%, RMS " << 100 * g.profile_rms << "%, iterations "
            << g.cost.mean_pressure_iterations << "\n";
  EXPECT_LT(3.0f * g.median_speed, j.median_speed);
  EXPECT_LT(2.0f * g.max_speed, j.max_speed);
  EXPECT_LE(g.cost.max_density_error, 0.001f) << "the Gauss-Seidel sweeps reach the tolerance";
  EXPECT_LT(std::abs(g.bottom_pressure / g.rho_g_h - 1.0f), 0.025f);
  EXPECT_LT(g.profile_rms, 0.03f);
}

TEST(Validation, DropOnATiltedPlateClingsWithAdhesionAndSlidesFasterWithout) {
  TiltedPlateCase c;
  c.surface_tension = 0.2f;
  c.adhesion = 5.0f;
  const TiltedPlateResult on = run_tilted_plate(c);
  c.adhesion = 0.0f;
  const TiltedPlateResult off = run_tilted_plate(c);
  std::cout << "[ tilted plate ] adhesion on: " << 100 * on.attached << "% attached, " << 1e3 * on.travelled
            << " mm downhill; off: " << 100 * off.attached << "% attached, " << 1e3 * off.travelled << " mm\n";
  ASSERT_TRUE(on.cost.error.empty() && off.cost.error.empty()) << on.cost.error << off.cost.error;
  EXPECT_GE(on.attached, 0.9f) << "with adhesion the drop stays on the plate";
  EXPECT_GT(on.travelled, 0.004f) << "and runs down (more than two spacings)";
  EXPECT_GT(off.travelled, 2.0f * on.travelled) << "without adhesion it slides faster";
}

TEST(Validation, FilmClingsToAndRunsAlongAnUndersideWithAdhesionAndFallsWithout) {
  TiltedPlateCase c;
  c.film_layers = 1;
  c.surface_tension = 0.2f;
  for (float angle : {135.0f, 180.0f}) {
    c.angle_deg = angle;
    c.adhesion = 5.0f;
    const TiltedPlateResult on = run_tilted_plate(c);
    c.adhesion = 0.0f;
    const TiltedPlateResult off = run_tilted_plate(c);
    std::cout << "[ underside " << angle << " ] adhesion on: " << 100 * on.attached << "% attached, " << 1e3 * on.travelled
              << " mm along; off: " << 100 * off.attached << "% attached\n";
    ASSERT_TRUE(on.cost.error.empty() && off.cost.error.empty()) << on.cost.error << off.cost.error;
    EXPECT_GE(on.attached, 0.9f) << "with adhesion the film stays on the underside at " << angle << " degrees";
    EXPECT_LT(off.attached, 0.1f) << "without adhesion it falls at " << angle << " degrees";
    if (angle < 170.0f) {
      EXPECT_GT(on.travelled, 0.004f) << "and runs along the overhang (more than two spacings)";
    }
  }
}
