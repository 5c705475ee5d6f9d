#include <gtest/gtest.h>

#include <limits>
#include <numeric>
#include <random>

#include "hemo/collision.hpp"
#include "hemo/geometry.hpp"
#include "hemo/particles.hpp"
#include "hemo/simulation.hpp"
#include "scene_file.hpp"
#include "workloads.hpp"

using namespace hemo;

namespace {

/// Runs detection (brute, the oracle, unless told) on particles whose Prev fields hold the start;
/// the particles are put in the grid's order first, so the contacts' indices are theirs.
std::vector<Contact> detect(ParticleSet& ps, const TissueSurface& s, float r, DetectorKind detector = DetectorKind::Brute) {
  UniformGrid g;
  EXPECT_TRUE(g.build(ps.data(Field::X), ps.data(Field::Y), ps.data(Field::Z), ps.size(), {4 * r}).ok());
  ps.permute(g.order());
  g.relabel_identity();
  ParticlePaths paths{ps.data(Field::PrevX), ps.data(Field::PrevY), ps.data(Field::PrevZ),
                      ps.data(Field::X),     ps.data(Field::Y),     ps.data(Field::Z), ps.size()};
  std::vector<Contact> contacts;
  DetectStats st;
  DetectSettings ds;
  ds.radius = r;
  EXPECT_TRUE(make_detector(detector)->detect(g, paths, s, ds, contacts, st).ok());
  return contacts;
}

/// detect, then the response.
std::vector<Contact> detect_and_resolve(ParticleSet& ps, TissueSurface& s, float r, float dt, float friction = 0.0f,
                                        bool impulses = false, DetectorKind detector = DetectorKind::Brute) {
  const std::vector<Contact> contacts = detect(ps, s, r, detector);
  ResponseSettings rs;
  rs.radius = r;
  rs.dt = dt;
  rs.friction = friction;
  rs.accumulate_impulses = impulses;
  resolve_contacts(ps, s, contacts, rs);
  return contacts;
}

/// The triangle (0,0,0) (1,0,0) (0,1,0), in the plane z = 0.
SurfaceMesh unit_triangle() {
  SurfaceMesh m;
  m.vertices = {Vec3f(0, 0, 0), Vec3f(1, 0, 0), Vec3f(0, 1, 0)};
  m.triangles = {{0, 1, 2}};
  return m;
}

void add_moving(ParticleSet& ps, const Vec3f& start, const Vec3f& end, float dt) {
  const std::size_t i = ps.add(end, (end - start) / dt, 1e-6f);
  ps.data(Field::PrevX)[i] = start.x();
  ps.data(Field::PrevY)[i] = start.y();
  ps.data(Field::PrevZ)[i] = start.z();
}

// A V-shaped valley (two planes meeting at 90 degrees along the x axis), open upwards, normals
// into the valley, and 200 particles plunging into its crease from above (x drifting by up to
// `drift`), as moving particles of ps.
void plunge_into_a_valley(TissueSurface& s, ParticleSet& ps, unsigned seed, float drift, float dt) {
  SurfaceMesh m;
  m.vertices = {Vec3f(-1, 0, 0), Vec3f(1, 0, 0), Vec3f(1, -1, 1), Vec3f(-1, -1, 1), Vec3f(1, 1, 1), Vec3f(-1, 1, 1)};
  m.triangles = {{0, 1, 2}, {0, 2, 3}, {1, 0, 5}, {1, 5, 4}};
  ASSERT_TRUE(s.set_mesh(m).ok());
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  for (int i = 0; i < 200; ++i) {
    const Vec3f start(u(rng), 0.3f * u(rng), 0.4f + 0.2f * u(rng));
    const Vec3f end(start.x() + drift * u(rng), 0.04f * u(rng), -0.3f + 0.2f * u(rng));
    add_moving(ps, start, end, dt);
  }
}

}  // namespace

TEST(Response, FastParticleEndsOnTheSideItCameFromWithNoApproachingVelocity) {
  TissueSurface s;
  ASSERT_TRUE(s.set_mesh(unit_triangle()).ok());
  ParticleSet ps;
  const float r = 0.01f, dt = 0.01f;
  add_moving(ps, Vec3f(0.2f, 0.2f, 0.5f), Vec3f(0.25f, 0.2f, -0.5f), dt);  // 100 m/s through it
  add_moving(ps, Vec3f(0.3f, 0.3f, -0.5f), Vec3f(0.3f, 0.3f, -0.004f), dt);  // from below, ends within r
  detect_and_resolve(ps, s, r, dt);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Vec3f p = ps.position(i), v = ps.velocity(i);
    const bool from_above = ps.previous_position(i).z() > 0;
    EXPECT_NEAR(p.z(), from_above ? r : -r, 1e-5f) << i;
    EXPECT_GE(from_above ? v.z() : -v.z(), -1e-4f) << "normal velocity towards the surface must be removed";
  }
  EXPECT_NEAR(ps.velocity(0).x(), 5.0f, 1e-3f) << "no friction: the tangential velocity stays";
}

// A contact list that names a particle or triangle that does not exist, or is out of the
// detectors' order, is not resolved at all and is counted: an index past the arrays read and
// wrote out of bounds, and one particle in two groups was moved by two threads at once.
TEST(Response, AContactListWithABadIndexOrOrderIsCountedAndNothingMoves) {
  TissueSurface s;
  ASSERT_TRUE(s.set_mesh(unit_triangle()).ok());
  ParticleSet ps;
  const float r = 0.01f, dt = 0.01f;
  add_moving(ps, Vec3f(0.2f, 0.2f, 0.5f), Vec3f(0.25f, 0.2f, -0.5f), dt);
  add_moving(ps, Vec3f(0.3f, 0.3f, 0.5f), Vec3f(0.3f, 0.3f, -0.5f), dt);
  // The detector's two contacts (one per particle), then lists spoilt from them.
  const std::vector<Contact> found = detect(ps, s, r);
  ASSERT_EQ(found.size(), 2u);
  const Contact a = found[0], b = found[1];
  ResponseSettings rs;
  rs.radius = r;
  rs.dt = dt;
  const ParticleSet before = ps;
  auto with = [](Contact c, std::uint32_t particle, std::uint32_t triangle) {
    c.particle = particle, c.triangle = triangle;
    return c;
  };
  const std::vector<std::vector<Contact>> bad = {
      {a, b, with(b, 2, 0)},             // no particle 2
      {a, with(b, b.particle, 1)},       // no triangle 1
      {b, a},                            // out of order
      {a, with(b, 4000000000u, 0)}};     // far past the end
  for (std::size_t q = 0; q < bad.size(); ++q) {
    const ResponseStats st = resolve_contacts(ps, s, bad[q], rs);
    EXPECT_GE(st.invalid_contacts, 1u) << q;
    EXPECT_EQ(st.particles_moved, 0u) << q;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      EXPECT_EQ(ps.position(i), before.position(i)) << q;
      EXPECT_EQ(ps.velocity(i), before.velocity(i)) << q;
    }
  }
  // The detector's own list is resolved: both end r above the triangle.
  const ResponseStats ok = resolve_contacts(ps, s, found, rs);
  EXPECT_EQ(ok.invalid_contacts, 0u);
  EXPECT_EQ(ok.particles_moved, 2u);
  for (std::size_t i = 0; i < ps.size(); ++i) EXPECT_NEAR(ps.position(i).z(), r, 1e-5f) << i;
}

TEST(Response, CreaseContactsDoNotPushThroughTheOtherTriangle) {
  TissueSurface s;
  ParticleSet ps;
  const float r = 0.02f, dt = 0.01f;
  plunge_into_a_valley(s, ps, 2, 0.0f, dt);
  const auto contacts = detect_and_resolve(ps, s, r, dt);
  std::size_t multi = 0;
  for (std::size_t k = 1; k < contacts.size(); ++k) multi += contacts[k].particle == contacts[k - 1].particle;
  EXPECT_GT(multi, 50u) << "many particles should touch both faces";
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Vec3f p = ps.position(i);
    // Inside the valley, at least r from both planes: z >= |y| + r sqrt(2).
    EXPECT_GE(p.z() - std::abs(p.y()), r * std::sqrt(2.0f) - 1e-4f) << "particle " << i << " at " << p.transpose();
  }
}

// The bottom of a conical pit of 48 faces (a vertex of high valence in a fine mesh, or what a
// fast organ sweeps over): a particle plunging past its apex touches every face, and the fluid's
// side is the region above all of their planes. Until 2026-12-25 a particle's solve held 32
// contacts and left the rest unsolved: this particle then ended behind the 16 faces it ignored.
TEST(Response, AParticleTouchingDozensOfFacesIsKeptOnTheFluidSideOfEveryOne) {
  const int faces = 48;
  const float r = 0.01f, dt = 0.01f, rim = 4 * r, depth = 8 * r;  // steep sides
  SurfaceMesh m;
  m.vertices.push_back(Vec3f::Zero());  // the apex, at the bottom
  for (int k = 0; k < faces; ++k) {
    const float a = 2.0f * 3.14159265f * k / faces;
    m.vertices.push_back(Vec3f(rim * std::cos(a), rim * std::sin(a), depth));
  }
  for (int k = 0; k < faces; ++k)  // normals up and in: towards the pit's inside, the fluid
    m.triangles.push_back({0u, static_cast<std::uint32_t>(1 + k), static_cast<std::uint32_t>(1 + (k + 1) % faces)});
  TissueSurface s;
  ASSERT_TRUE(s.set_mesh(m).ok());
  ParticleSet ps;
  // Through the apex, drifting towards the faces listed last (the sector from 240 to 360 degrees).
  const Vec3f drift(std::cos(5.236f), std::sin(5.236f), 0.0f);
  add_moving(ps, 0.5f * r * drift + Vec3f(0, 0, 3 * r), 0.9f * r * drift - Vec3f(0, 0, 3 * r), dt);
  const std::vector<Contact> contacts = detect_and_resolve(ps, s, r, dt);
  ASSERT_EQ(contacts.size(), static_cast<std::size_t>(faces)) << "the path passes within r of the apex, so of every face";
  const Vec3f p = ps.position(0);
  for (int k = 0; k < faces; ++k) {
    const Triangle& t = m.triangles[k];
    const Vec3f a = m.vertices[t[0]], n = (m.vertices[t[1]] - a).cross(m.vertices[t[2]] - a).normalized();
    EXPECT_GE((p - a).dot(n), r * (1.0f - 1e-3f)) << "face " << k << ": the particle at " << p.transpose() << " is behind its plane";
  }
}

// Two surfaces closing to less than a particle's diameter with blood between (an instrument's jaws
// or two organs closing on it): no place lies r from both. The particle used to be left where its
// last projection put it, behind one of the two planes (r above the lower one, inside the upper
// tissue, or r below the upper one, inside the lower); it keeps the largest clearance the planes
// leave now (r / 4 in a gap of r / 2), outside both.
TEST(Response, AParticleInAGapNarrowerThanItsDiameterStaysBetweenTheSurfaces) {
  const float r = 0.01f, dt = 0.01f, gap = 0.5f * r;
  SurfaceMesh m;
  m.vertices = {Vec3f(-1, -1, 0), Vec3f(1, -1, 0), Vec3f(0, 1, 0), Vec3f(-1, -1, gap), Vec3f(0, 1, gap), Vec3f(1, -1, gap)};
  m.triangles = {{0, 1, 2}, {3, 4, 5}};  // normals into the gap: +z below, -z above
  std::vector<Vec3f> before = m.vertices;  // the upper surface comes down from 0.6 r
  for (int v = 3; v < 6; ++v) before[v].z() = 0.6f * r;
  TissueSurface s;
  ASSERT_TRUE(s.set_mesh(m, before).ok());
  ParticleSet ps;
  for (float z : {0.2f * gap, 0.5f * gap, 0.8f * gap}) add_moving(ps, Vec3f(0, 0, z), Vec3f(0, 0, z), dt);
  add_moving(ps, Vec3f(0.1f * r, 0, 3 * r), Vec3f(0.1f * r, 0, 0.3f * gap), dt);  // arriving from above
  const std::vector<Contact> contacts = detect(ps, s, r);
  ASSERT_EQ(contacts.size(), 8u) << "every particle touches both surfaces";
  ResponseSettings rs;
  rs.radius = r;
  rs.dt = dt;
  const ResponseStats st = resolve_contacts(ps, s, contacts, rs);
  EXPECT_EQ(st.unresolved, 0u);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const float z = ps.position(i).z();
    if (ps.previous_position(i).z() > gap) {
      EXPECT_GE(z, gap + r * (1.0f - 1e-4f)) << "the arriving particle goes back above the upper surface";
      continue;
    }
    EXPECT_GE(z, 0.25f * r * (1.0f - 1e-3f)) << "particle " << i << " at z = " << z;
    EXPECT_LE(z, gap - 0.25f * r * (1.0f - 1e-3f)) << "particle " << i << " at z = " << z;
  }
}

TEST(Response, ParticlesInACreaseKeepNoVelocityTowardsAnyFaceTheyTouch) {
  // The valley: a particle touching both faces must not keep a velocity into either (it would
  // be projected back every step and report a speed it never moves with).
  TissueSurface s;
  ParticleSet ps;
  const float r = 0.02f, dt = 0.01f;
  plunge_into_a_valley(s, ps, 5, 0.1f, dt);
  detect_and_resolve(ps, s, r, dt);
  const Vec3f n_a = Vec3f(0, 1, 1).normalized(), n_b = Vec3f(0, -1, 1).normalized();  // into the valley
  std::size_t both = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Vec3f p = ps.position(i), v = ps.velocity(i);
    bool touching_both = true;
    for (const Vec3f& n : {n_a, n_b}) {
      if (p.dot(n) > 1.001f * r) {
        touching_both = false;
        continue;
      }
      EXPECT_GE(v.dot(n), -1e-4f * v.norm()) << "particle " << i << " at " << p.transpose() << " moves into a face it touches";
    }
    both += touching_both;
  }
  EXPECT_GT(both, 10u) << "the case must put particles in the crease, touching both faces (21 of 200)";
}

TEST(Response, FrictionAndTwoWayImpulsesConserveMomentum) {
  SurfaceMesh m;
  m.vertices = {Vec3f(-1, -1, 0), Vec3f(2, -1, 0), Vec3f(-1, 2, 0)};
  m.triangles = {{0, 1, 2}};
  TissueSurface s;
  ASSERT_TRUE(s.set_mesh(m).ok());
  ParticleSet ps;
  const float r = 0.01f, dt = 0.01f;
  add_moving(ps, Vec3f(0.1f, 0.1f, 0.02f), Vec3f(0.11f, 0.1f, 0.0f), dt);  // v = (1, 0, -2)
  const Vec3f v0 = ps.velocity(0);
  detect_and_resolve(ps, s, r, dt, /*friction=*/0.25f, /*impulses=*/true);
  const Vec3f v1 = ps.velocity(0);
  EXPECT_NEAR(v1.z(), 0.0f, 1e-5f);
  EXPECT_NEAR(v1.x(), 1.0f - 0.25f * 2.0f, 1e-4f);  // Coulomb: |dvt| = mu |dvn|
  Vec3f J = Vec3f::Zero();
  for (const Vec3f& j : s.vertex_impulses()) J += j;
  EXPECT_LT((J + 1e-6f * (v1 - v0)).norm(), 1e-10f) << "tissue impulse must be equal and opposite";
}

namespace {

// Steps of 2-8 mm (the implicit solvers' CFL 4 at ~2 m/s) from just outside surface `from` (the
// tissue's start state; `s` holds it as previous and its end state as current), aimed at it at
// grazing and steep angles, then detection and response. Returns how many end inside the end
// state; `reached` is set if the paths met the surface.
std::size_t long_steps_onto(const SurfaceMesh& from, TissueSurface& s, float dt, std::uint32_t seed, bool& reached) {
  const float r = 0.001f;
  std::mt19937 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, from.triangles.size() - 1);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  // Candidate starts on both sides of random triangles; the outside one is kept (ray parity).
  struct Candidate {
    Vec3f centre, n;
    float lift;
  };
  TissueSurface start_state;
  EXPECT_TRUE(start_state.set_mesh(from).ok());
  std::vector<Candidate> cand;
  std::vector<float> sx, sy, sz;
  while (cand.size() < 20000) {
    const Triangle& f = from.triangles[pick(rng)];
    const Vec3f a = from.vertices[f[0]], b = from.vertices[f[1]], c = from.vertices[f[2]];
    const Vec3f n = (b - a).cross(c - a);
    if (!(n.norm() > 0.0f)) continue;
    const Candidate k{(a + b + c) / 3.0f, n.normalized(), (1.05f + 2.0f * u(rng)) * r};
    for (float side : {1.0f, -1.0f}) {
      const Vec3f p = k.centre + side * k.lift * k.n;
      sx.push_back(p.x()), sy.push_back(p.y()), sz.push_back(p.z());
    }
    cand.push_back(k);
  }
  std::vector<std::uint8_t> inside;
  count_inside(start_state, sx.data(), sy.data(), sz.data(), sx.size(), &inside);
  ParticleSet ps;
  for (std::size_t q = 0; q < cand.size(); ++q) {
    if (inside[2 * q] == inside[2 * q + 1]) continue;  // both sides in or out: a notch, skipped
    const Vec3f n = inside[2 * q] ? Vec3f(-cand[q].n) : cand[q].n;
    const Vec3f start = cand[q].centre + cand[q].lift * n;
    // Into the surface at a random angle: from grazing to head-on.
    Vec3f t = n.cross(Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f));
    if (!(t.norm() > 1e-3f)) continue;
    t.normalize();
    const float steep = u(rng);
    const Vec3f dir = (-steep * n + (1.0f - steep) * t).normalized();
    add_moving(ps, start, start + (0.002f + 0.006f * u(rng)) * dir, dt);
  }
  EXPECT_GT(ps.size(), 15000u);
  EXPECT_EQ(count_inside(start_state, ps.data(Field::PrevX), ps.data(Field::PrevY), ps.data(Field::PrevZ), ps.size()), 0u);
  // Starts that lie within r of some other triangle of a notch are left in: they start in contact.
  // The reused detector (the contact set of brute, tested in test_detectors): brute takes ~50 s here.
  const auto contacts = detect_and_resolve(ps, s, r, dt, 0.0f, false, DetectorKind::Reused);
  reached = contacts.size() > ps.size();
  return count_inside(s, ps.data(Field::X), ps.data(Field::Y), ps.data(Field::Z), ps.size());
}

}  // namespace

// The 13,070-triangle liver has creases, notches and rims a few millimetres wide: such a path
// touches a dozen triangles at different times. Their planes, each satisfied, had left particles
// behind a touched face or pushed them through one the path never came near (static liver: 19 of
// ~17,000 inside), and a particle ending on the far side of a plane it started behind, coming
// round an edge, had been given the side of the plane it started on, pushed r behind the face
// (moving liver; in PBF's pour at CFL 4: 1 to 11 of 8,100 inside).
TEST(Response, LongStepsOntoTheRealLiverStillOrSquashedNeverEndBehindItsSurface) {
  apps::LiverPour scene;
  ASSERT_TRUE(apps::make_liver_pour("liver_openhelp_13070.stl", 0.001f, 0.008f, 100, scene).ok());
  {
    TissueSurface s;
    ASSERT_TRUE(s.set_mesh(scene.rest).ok());
    bool reached = false;
    EXPECT_EQ(long_steps_onto(scene.rest, s, 0.004f, 7, reached), 0u) << "still liver: particles ended inside";
    EXPECT_TRUE(reached) << "the paths must reach the surface";
  }
  // Squashed: vertices move up to ~0.5 m/s, 1 mm (r) over the step of 2 ms.
  const double t0 = 0.1, dt = 0.002;
  SurfaceMesh a = scene.rest, b = scene.rest;
  scene.deformed(t0, a.vertices);
  scene.deformed(t0 + dt, b.vertices);
  float motion = 0.0f;
  for (std::size_t v = 0; v < a.vertices.size(); ++v) motion = std::max(motion, (b.vertices[v] - a.vertices[v]).norm());
  EXPECT_GT(motion, 0.0005f);
  EXPECT_LE(motion, 0.0011f);
  // Four draws: before the narrow phase ran the continuous search for arrivals over an edge, 19
  // of 20 draws left 1-6 particles inside.
  for (std::uint32_t seed : {11u, 12u, 13u, 14u}) {
    TissueSurface s;
    ASSERT_TRUE(s.set_mesh(a).ok());
    ASSERT_TRUE(s.set_positions(b.vertices).ok());
    bool reached = false;
    EXPECT_EQ(long_steps_onto(a, s, static_cast<float>(dt), seed, reached), 0u)
        << "squashed liver, draw " << seed << ": particles ended inside";
    EXPECT_TRUE(reached);
  }
}

TEST(Response, PouringOntoASquashedLiverForTwoSecondsNeverLeaksLosesOrBreaks) {
  apps::LiverPour scene;
  ASSERT_TRUE(apps::make_liver_pour("liver_openhelp_4410.stl", 0.0025f, 0.01f, 2500, scene).ok());
  // Collision alone keeps the blood out (the SPH boundary would hold it off the surface and hide
  // the contacts this test is about; the boundary case is in tests/sph).
  scene.settings.tissue_boundary = false;
  Simulation sim(scene.settings);
  ASSERT_TRUE(sim.tissue().set_mesh(scene.rest).ok());
  std::vector<Vec3f> pos, last = scene.rest.vertices;
  std::size_t emitted = 0, max_contacts = 0, steps = 0, inside_total = 0;
  float max_speed = 0.0f;
  const float dt = 1e-4f;
  while (sim.time() < 2.0) {
    scene.deformed(sim.time() + dt, pos);
    ASSERT_TRUE(sim.tissue().set_positions(pos).ok());
    SimulationStepStats st;
    ASSERT_TRUE(sim.step(dt, st).ok());
    if (st.fluid.dt < dt) {  // the tissue was set for a full dt: put it where the step ended
      scene.deformed(sim.time(), pos);
      ASSERT_TRUE(sim.tissue().set_positions(pos).ok());
    }
    for (std::size_t v = 0; v < pos.size(); ++v) max_speed = std::max(max_speed, (pos[v] - last[v]).norm() / st.fluid.dt);
    last = pos;
    emitted += st.emitted;
    max_contacts = std::max(max_contacts, st.contacts);
    ASSERT_EQ(st.fluid.removed_non_finite, 0u);
    ASSERT_EQ(st.fluid.removed_out_of_domain, 0u);
    const ParticleSet& ps = sim.particles();
    const std::size_t inside = count_inside(sim.tissue(), ps.data(Field::X), ps.data(Field::Y), ps.data(Field::Z), ps.size());
    inside_total += inside;
    ASSERT_EQ(inside, 0u) << "step " << steps << " t = " << sim.time() << ": blood inside the liver";
    ++steps;
  }
  const ParticleSet& ps = sim.particles();
  EXPECT_EQ(ps.size(), emitted) << "no particle lost";
  EXPECT_GE(emitted, 2000u);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    ASSERT_TRUE(ps.position(i).allFinite() && ps.velocity(i).allFinite());
    ASSERT_TRUE(scene.settings.fluid.domain.box.contains(ps.position(i)));
  }
  EXPECT_GT(max_contacts, 100u) << "blood must actually be lying on the liver";
  EXPECT_GT(max_speed, 0.3f);
  EXPECT_LE(max_speed, 0.5f);
  std::cout << "[ pour ] " << steps << " steps, " << emitted << " particles, max " << max_contacts
            << " contacts per step, tissue vertex speed up to " << max_speed << " m/s\n";
}

TEST(Simulation, PaperDetectorRunsOnAGridOfThePapersCellLength) {
  apps::LiverPour scene;
  ASSERT_TRUE(apps::make_liver_pour("liver_openhelp_2052.stl", 0.0025f, 0.008f, 400, scene).ok());
  scene.settings.detector = DetectorKind::Paper;
  Simulation sim(scene.settings);
  ASSERT_TRUE(sim.tissue().set_mesh(scene.rest).ok());
  for (int i = 0; i < 1500; ++i) {
    SimulationStepStats st;
    ASSERT_TRUE(sim.step(1e-4f, st).ok());
  }
  const float expected = paper_cell_size(scene.settings.fluid.support(), sim.tissue());
  EXPECT_NE(expected, scene.settings.fluid.support());
  EXPECT_FLOAT_EQ(sim.solver().grid().cell_size(), expected);
  // Neighbour lists still hold exactly the pairs within h (the search scans enough cells): the
  // grid binned the start positions of the last step, the Prev fields.
  const ParticleSet& ps = sim.particles();
  ASSERT_GT(ps.size(), 100u);
  std::vector<std::vector<std::uint32_t>> brute;
  brute_force_neighbors(ps.data(Field::PrevX), ps.data(Field::PrevY), ps.data(Field::PrevZ), ps.size(),
                        scene.settings.fluid.support(), brute);
  const NeighborList& nl = sim.solver().neighbors();
  ASSERT_EQ(nl.particle_count(), ps.size());
  for (std::uint32_t i = 0; i < ps.size(); ++i) {
    std::vector<std::uint32_t> got(nl.of(i).begin(), nl.of(i).end());
    std::sort(got.begin(), got.end());
    ASSERT_EQ(got, brute[i]) << "particle " << i;
  }
}

// A host that moves an organ 30 mm in each step (the kidney, through blood held by the domain's
// walls beside it): after the first step the blood it pushed is packed far above the rest density
// and closing in at ~15 m/s. DFSPH's divergence solve then ran away (45 Jacobi sweeps took its
// error from 0.2 to NaN) and every particle was removed as non-finite. A solve that runs away is
// undone now, and counted.
TEST(Simulation, ADivergenceSolveThatRunsAwayIsUndoneAndCounted) {
  SurfaceMesh kidney;
  ASSERT_TRUE(apps::load_data_mesh("kidney_left_openhelp.stl", kidney).ok());
  Vec3f lo = kidney.vertices[0], hi = lo;
  for (const Vec3f& v : kidney.vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  const Vec3f c = 0.5f * (lo + hi), ext = hi - lo;
  const float r = 0.001f, d = 2 * r, step = 0.03f;
  SimulationSettings s;
  s.fluid.particle_radius = r;
  s.fluid.solver = SolverKind::Dfsph;
  s.fluid.domain.enabled = true;
  s.fluid.domain.box = {Vec3f(lo.x() - 0.01f, c.y() - 0.02f, lo.z() - 0.005f),
                        Vec3f(hi.x() + 2 * step + 0.02f, c.y() + 0.02f, hi.z() + 0.02f)};
  ASSERT_TRUE(s.validate().ok());
  Simulation sim(s);
  ASSERT_TRUE(sim.tissue().set_mesh(kidney).ok());
  for (float x = hi.x() + 2 * d; x < hi.x() + 2 * d + 0.03f; x += d)  // a block ahead of the kidney
    for (float y = c.y() - 0.012f; y < c.y() + 0.012f; y += d)
      for (float z = lo.z() + 0.25f * ext.z(); z < lo.z() + 0.75f * ext.z(); z += d)
        sim.particles().add(Vec3f(x, y, z), Vec3f::Zero(), s.fluid.particle_mass());
  const std::size_t n = sim.particles().size();
  std::vector<Vec3f> pose = kidney.vertices;
  SimulationStepStats total;
  for (int k = 0; k < 2; ++k) {
    for (Vec3f& v : pose) v.x() += step;
    ASSERT_TRUE(sim.tissue().set_positions(pose).ok());
    ASSERT_TRUE(sim.step(1.0f / 240, total).ok());
  }
  EXPECT_GE(total.fluid.divergence_runaways, 1) << "the case must make the divergence solve run away";
  EXPECT_EQ(total.fluid.removed_non_finite, 0u);
  ASSERT_EQ(sim.particles().size(), n);
  for (std::size_t i = 0; i < n; ++i) ASSERT_TRUE(sim.particles().velocity(i).allFinite()) << i;
  EXPECT_EQ(count_inside(sim.tissue(), sim.particles().data(Field::X), sim.particles().data(Field::Y),
                         sim.particles().data(Field::Z), n), 0u);
}

// A nozzle wide against its particle spacing (2 m of 20 um particles: 100,000 spacings, where
// i * i + j * j of the disc's lattice overflowed an int): every particle it emits lies within its
// radius, and it stops at its cap.
TEST(Simulation, AWideNozzleOfFineBloodEmitsOnlyInsideItsDisc) {
  SimulationSettings s;
  s.fluid.particle_radius = 1e-5f;
  Emitter e;
  e.center = Vec3f(0, 0, 0);
  e.velocity = Vec3f(0, 0, -1);
  e.radius = 2.0f;
  e.max_particles = 5000;
  s.emitters.push_back(e);
  ASSERT_TRUE(s.validate().ok()) << s.validate().message();
  Simulation sim(s);
  for (int k = 0; k < 100 && sim.particles().size() == 0; ++k) {  // the first disc is due after a spacing of flow
    SimulationStepStats st;
    ASSERT_TRUE(sim.step(1e-5f, st).ok());
  }
  const ParticleSet& ps = sim.particles();
  ASSERT_EQ(ps.size(), 5000u);
  const float* x = ps.data(Field::X);
  const float* y = ps.data(Field::Y);
  float widest = 0.0f;
  for (std::size_t i = 0; i < ps.size(); ++i) widest = std::max(widest, std::hypot(x[i], y[i]));
  EXPECT_LE(widest, e.radius * (1 + 1e-6f));
}

// The inside count that every leak claim rests on (ray parity along the three axes, a majority
// of the three) against an independent oracle: the winding number of the closed surface around
// each point (its triangles' solid angles, Van Oosterom & Strackee 1983, in double precision),
// 1 inside and 0 outside. Points at random in the organ's box; points that share two coordinates
// with a vertex, so that a parity ray runs exactly through that vertex; and points whose x-ray
// runs through one vertex and y-ray through another at the same height, where a majority alone
// is outvoted (a planar cap has rows of such vertices). Each of the five shipped organs (where
// closed) and a cut liver's two capped pieces. A point on the surface itself (within 1e-9 m; the
// winding number's solid angles are then undefined) may be counted either way.
TEST(Inside, RayParityAgreesWithTheWindingNumberAlsoForRaysThroughVertices) {
  auto winding = [](const TissueSurface& s, const Vec3d& p) {
    double sum = 0.0;
    for (const Triangle& f : s.triangles()) {
      const Vec3d a = s.vertices()[f[0]].cast<double>() - p, b = s.vertices()[f[1]].cast<double>() - p,
                  c = s.vertices()[f[2]].cast<double>() - p;
      const double la = a.norm(), lb = b.norm(), lc = c.norm();
      sum += 2.0 * std::atan2(a.dot(b.cross(c)), la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la);
    }
    return sum / (4.0 * 3.14159265358979323846);
  };
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::size_t checked = 0, inside_seen = 0;
  auto check = [&](const TissueSurface& s, const char* what) {
    SCOPED_TRACE(what);
    Aabb box;
    for (const Vec3f& v : s.vertices()) box.extend(v);
    std::vector<float> x, y, z;
    for (int k = 0; k < 400; ++k) {
      const Vec3f q = box.lo + Vec3f(u(rng), u(rng), u(rng)).cwiseProduct(box.hi - box.lo);
      x.push_back(q.x()), y.push_back(q.y()), z.push_back(q.z());
      // The same point moved onto a vertex's line along one axis: that axis' ray meets the vertex.
      const Vec3f& v = s.vertices()[static_cast<std::size_t>(u(rng) * (s.vertices().size() - 1))];
      const int axis = k % 3;
      Vec3f on = v;
      on[axis] = q[axis];
      x.push_back(on.x()), y.push_back(on.y()), z.push_back(on.z());
    }
    // Pairs of vertices at the same height: (v2.x, v1.y, v1.z) sends its x-ray through v1 and its
    // y-ray through v2.
    std::vector<std::uint32_t> by_z(s.vertices().size());
    std::iota(by_z.begin(), by_z.end(), 0u);
    std::sort(by_z.begin(), by_z.end(), [&](std::uint32_t a, std::uint32_t b) { return s.vertices()[a].z() < s.vertices()[b].z(); });
    std::size_t pairs = 0;
    for (std::size_t i = 0; i + 1 < by_z.size() && pairs < 400; ++i) {
      const Vec3f &v1 = s.vertices()[by_z[i]], &v2 = s.vertices()[by_z[i + 1]];
      if (v1.z() != v2.z() || v1.x() == v2.x() || v1.y() == v2.y()) continue;
      x.push_back(v2.x()), y.push_back(v1.y()), z.push_back(v1.z());
      ++pairs;
    }
    auto on_surface = [&](std::size_t i) {
      const Vec3d p(x[i], y[i], z[i]);
      for (const Triangle& f : s.triangles())
        if (closest_point_on_triangle(p, s.vertices()[f[0]].cast<double>(), s.vertices()[f[1]].cast<double>(),
                                      s.vertices()[f[2]].cast<double>()).distance < 1e-9)
          return true;
      return false;
    };
    std::vector<std::uint8_t> in;
    const std::size_t count = count_inside(s, x.data(), y.data(), z.data(), x.size(), &in);
    std::size_t expected = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double w = winding(s, Vec3d(x[i], y[i], z[i]));
      if (std::fabs(w - std::round(w)) > 0.05) continue;  // on the surface, to rounding: either answer
      ASSERT_NEAR(w, w > 0.5 ? 1.0 : 0.0, 0.05) << "a closed, outward surface winds 0 or 1 times";
      if ((in[i] != 0) != (w > 0.5) && on_surface(i)) continue;
      EXPECT_EQ(in[i] != 0, w > 0.5) << "point " << i << " (" << x[i] << ", " << y[i] << ", " << z[i] << "), winding " << w;
      expected += w > 0.5;
      ++checked;
    }
    EXPECT_EQ(count, std::count(in.begin(), in.end(), 1));
    inside_seen += expected;
  };
  for (const char* file : {"liver_openhelp_2052.stl", "liver_openhelp_4410.stl", "liver_openhelp_13070.stl",
                           "kidney_left_openhelp.stl", "gallbladder_lapgym.stl"}) {
    SurfaceMesh mesh;
    ASSERT_TRUE(apps::load_data_mesh(file, mesh).ok()) << file;
    if (!apps::is_closed(mesh)) continue;
    TissueSurface s;
    ASSERT_TRUE(s.set_mesh(mesh).ok());
    check(s, file);
  }
  SurfaceMesh liver;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_2052.stl", liver).ok());
  std::vector<float> side;
  SurfaceMesh cut = apps::cut_mesh(liver, Vec3f(-0.04f, 0.07f, 0.12f), Vec3f(1, 0.3f, 0).normalized(), side);
  for (std::size_t v = 0; v < cut.vertices.size(); ++v) cut.vertices[v] += (0.004f * side[v]) * Vec3f(1, 0.3f, 0).normalized();
  TissueSurface pieces;
  ASSERT_TRUE(pieces.set_mesh(cut).ok());
  check(pieces, "the cut liver's pieces, 8 mm apart");
  // Points far away (a host may ask about any point) or not finite are outside, without a cell
  // number beyond an int.
  const std::vector<float> fx = {1e30f, -1e30f, 0.0f, std::numeric_limits<float>::quiet_NaN()},
                           fy = {0.0f, 3e29f, -1e30f, 0.0f}, fz = {0.0f, 0.0f, 1e30f, 0.0f};
  EXPECT_EQ(count_inside(pieces, fx.data(), fy.data(), fz.data(), fx.size()), 0u);
  std::cout << "[ inside ] " << checked << " points checked against the winding number, " << inside_seen << " inside\n";
  EXPECT_GT(checked, 4000u);
  EXPECT_GT(inside_seen, 500u);
}
