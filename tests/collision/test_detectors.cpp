#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <filesystem>
#include <set>

#include "contact_query.hpp"
#include "hemo/collision.hpp"
#include "hemo/geometry.hpp"
#include "workloads.hpp"

using namespace hemo;
using apps::ContactQuery;
using apps::ParticleArrays;

namespace {

using PairSet = std::set<std::pair<std::uint32_t, std::uint32_t>>;

struct Result {
  PairSet pairs;
  std::vector<Contact> contacts;
  DetectStats stats;
};

Result run(DetectorKind kind, const ParticleArrays& p, const TissueSurface& s, float r, float h) {
  ContactQuery q;
  Result res;
  EXPECT_TRUE(q.build_grid(p, s, h, kind).ok());
  DetectSettings ds;
  ds.radius = r;
  EXPECT_TRUE(q.detect(kind, s, ds, res.contacts, res.stats).ok());
  for (const Contact& c : res.contacts) res.pairs.insert({c.particle, c.triangle});
  EXPECT_EQ(res.pairs.size(), res.contacts.size()) << "duplicate contact records from " << detector_name(kind);
  for (std::size_t k = 1; k < res.contacts.size(); ++k) {
    const Contact& a = res.contacts[k - 1];
    const Contact& b = res.contacts[k];
    EXPECT_TRUE(a.particle < b.particle || (a.particle == b.particle && a.triangle < b.triangle));
  }
  return res;
}

/// reused, standalone and brute must agree exactly; returns the count paper misses.
std::size_t expect_identical(const ParticleArrays& p, const TissueSurface& s, float r, float h,
                             std::size_t min_contacts = 1) {
  const Result brute = run(DetectorKind::Brute, p, s, r, h);
  const Result reused = run(DetectorKind::Reused, p, s, r, h);
  const Result standalone = run(DetectorKind::Standalone, p, s, r, h);
  const Result paper = run(DetectorKind::Paper, p, s, r, h);
  EXPECT_GE(brute.pairs.size(), min_contacts) << "the case should produce contacts";
  EXPECT_EQ(reused.pairs, brute.pairs);
  EXPECT_EQ(standalone.pairs, brute.pairs);
  if (reused.contacts.size() == brute.contacts.size()) {
    for (std::size_t k = 0; k < brute.contacts.size(); ++k) EXPECT_EQ(reused.contacts[k].distance, brute.contacts[k].distance);
  }
  std::size_t missed = 0, extra = 0;
  for (const auto& pr : brute.pairs) missed += !paper.pairs.count(pr);
  for (const auto& pr : paper.pairs) extra += !brute.pairs.count(pr);
  EXPECT_EQ(extra, 0u) << "paper reported a pair the oracle does not have";
  return missed;
}

void add(ParticleArrays& p, const Vec3f& end, const Vec3f& start) {
  p.x.push_back(end.x()); p.y.push_back(end.y()); p.z.push_back(end.z());
  p.px.push_back(start.x()); p.py.push_back(start.y()); p.pz.push_back(start.z());
}

/// Appends triangle (a, b, c) with vertices of its own.
void add_triangle(SurfaceMesh& m, const Vec3f& a, const Vec3f& b, const Vec3f& c) {
  const auto i = static_cast<std::uint32_t>(m.vertices.size());
  m.vertices.insert(m.vertices.end(), {a, b, c});
  m.triangles.push_back({i, i + 1, i + 2});
}

TissueSurface surface_of(const SurfaceMesh& m, const std::vector<Vec3f>* prev = nullptr) {
  TissueSurface s;
  EXPECT_TRUE(s.set_mesh(m, prev ? std::span<const Vec3f>(*prev) : std::span<const Vec3f>()).ok());
  return s;
}

/// One right triangle of unit legs in the z = 0 plane, and one particle resting 0.5 mm above it.
TissueSurface unit_triangle() {
  SurfaceMesh m;
  m.vertices = {Vec3f(0, 0, 0), Vec3f(1, 0, 0), Vec3f(0, 1, 0)};
  m.triangles = {{0, 1, 2}};
  return surface_of(m);
}
ParticleArrays one_particle_above_it() {
  ParticleArrays one;
  add(one, Vec3f(0.2f, 0.2f, 0.0005f), Vec3f(0.2f, 0.2f, 0.0005f));
  return one;
}

}  // namespace

TEST(Detectors, RandomMovingSceneAllConservativeDetectorsAgree) {
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 0.05f), du(-0.002f, 0.002f);
    SurfaceMesh m;
    std::vector<Vec3f> prev;
    for (int t = 0; t < 300; ++t) {
      const Vec3f c(u(rng), u(rng), u(rng));
      for (int k = 0; k < 3; ++k) {
        const Vec3f v = c + Vec3f(du(rng), du(rng), du(rng)) * 3.0f;
        m.vertices.push_back(v);
        prev.push_back(v + Vec3f(du(rng), du(rng), du(rng)));  // tissue moved up to 2 mm
      }
      m.triangles.push_back({3u * t, 3u * t + 1, 3u * t + 2});
    }
    ParticleArrays p;
    for (int i = 0; i < 3000; ++i) {
      const Vec3f e(u(rng), u(rng), u(rng));
      add(p, e, e + Vec3f(du(rng), du(rng), du(rng)));
    }
    const TissueSurface s = surface_of(m, &prev);
    const std::size_t missed = expect_identical(p, s, 0.001f, 0.004f, 50);
    std::cout << "[ paper ] random seed " << seed << ": missed " << missed << " contacts\n";
  }
}

// The reused detector walks a box's rows through the grid's row bits, 64 rows of cells to a word
// per z-slice: boxes that start, end or lie inside the second word of a 100-row grid, flat and
// tilted (the x-range narrowed to the slab), against brute force.
TEST(Detectors, BoxesAcrossTheRowBitsWordsAgreeWithBruteForce) {
  const float r = 0.001f, h = 0.004f;
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> ux(0.0f, 0.02f), uy(0.0f, 0.4f);
  ParticleArrays p;
  for (int i = 0; i < 6000; ++i) {
    const Vec3f e(ux(rng), uy(rng), ux(rng));
    add(p, e, e);
  }
  SurfaceMesh m;
  auto tri = [&m](Vec3f a, Vec3f b, Vec3f c) { add_triangle(m, a, b, c); };
  // Rows ~50-88 (both words), ~70-95 (the second only), ~5-60 (the first only).
  tri(Vec3f(0.0f, 0.2f, 0.01f), Vec3f(0.02f, 0.2f, 0.01f), Vec3f(0.01f, 0.35f, 0.01f));
  tri(Vec3f(0.0f, 0.2f, 0.005f), Vec3f(0.02f, 0.21f, 0.015f), Vec3f(0.01f, 0.35f, 0.01f));
  tri(Vec3f(0.0f, 0.28f, 0.004f), Vec3f(0.02f, 0.28f, 0.012f), Vec3f(0.0f, 0.38f, 0.008f));
  tri(Vec3f(0.0f, 0.02f, 0.006f), Vec3f(0.02f, 0.03f, 0.014f), Vec3f(0.005f, 0.24f, 0.01f));
  const TissueSurface s = surface_of(m);
  ContactQuery q;
  ASSERT_TRUE(q.build_grid(p, s, h, DetectorKind::Reused).ok());
  ASSERT_TRUE(q.grid().dense());
  ASSERT_GT(q.grid().dims().y(), 64) << "the case needs two words of row bits per slice";
  (void)expect_identical(p, s, r, h, 200);
}

TEST(Detectors, AdversarialCases) {
  const float r = 0.001f, h = 0.004f;
  SurfaceMesh m;
  auto tri = [&m](Vec3f a, Vec3f b, Vec3f c) { add_triangle(m, a, b, c); };
  // 0: a huge triangle spanning hundreds of cells, with every vertex far outside the fluid.
  tri(Vec3f(-1, -1, 0.01f), Vec3f(2, -1, 0.01f), Vec3f(-1, 2, 0.01f));
  // 1: a sliver 20 cm long and 1 micrometre wide.
  tri(Vec3f(-0.05f, 0.02f, 0.02f), Vec3f(0.15f, 0.02f, 0.02f), Vec3f(0.05f, 0.020001f, 0.02f));
  // 2, 3: degenerate (zero area, repeated vertex): skipped, counted, never NaN.
  tri(Vec3f(0, 0, 0), Vec3f(0.01f, 0, 0), Vec3f(0.02f, 0, 0));
  m.vertices.push_back(Vec3f(0.03f, 0.03f, 0.03f));
  m.triangles.push_back({static_cast<std::uint32_t>(m.vertices.size() - 1), static_cast<std::uint32_t>(m.vertices.size() - 1), 0});
  // 4: a small triangle for the fast particle to cross.
  tri(Vec3f(0.030f, 0.030f, 0.035f), Vec3f(0.034f, 0.030f, 0.035f), Vec3f(0.030f, 0.034f, 0.035f));
  ParticleArrays p;
  // A lattice at cell-face coordinates (multiples of h from the origin particle at 0).
  for (int i = 0; i <= 10; ++i)
    for (int j = 0; j <= 10; ++j)
      for (int k = 0; k <= 10; ++k) {
        const Vec3f e(h * i, h * j, h * k);
        add(p, e, e);
      }
  // Exactly at distance r above the huge triangle (z = 0.01 + r is representable closely; the
  // detectors must agree whatever the rounding).
  for (int i = 0; i < 20; ++i) {
    const Vec3f e(0.0013f * i, 0.021f, 0.01f + r);
    add(p, e, e);
  }
  // Fast particles crossing triangle 4 in one step (3 cm per step).
  for (int i = 0; i < 5; ++i) {
    const Vec3f e(0.0305f + 0.0005f * i, 0.0305f, 0.02f), s(0.0305f + 0.0005f * i, 0.0305f, 0.05f);
    add(p, e, s);
  }
  // Particles crossing the sliver's line.
  for (int i = 0; i < 10; ++i) add(p, Vec3f(0.01f * i, 0.0205f, 0.019f), Vec3f(0.01f * i, 0.0195f, 0.021f));
  const TissueSurface s = surface_of(m);
  EXPECT_EQ(s.degenerate_count(), 2u);
  const std::size_t missed = expect_identical(p, s, r, h, 40);
  const Result brute = run(DetectorKind::Brute, p, s, r, h);
  EXPECT_EQ(brute.stats.skipped_degenerate, 2u);
  std::size_t fast = 0, huge = 0, sliver = 0;
  const std::uint32_t first_fast = 11 * 11 * 11 + 20;
  for (const Contact& c : brute.contacts) {
    EXPECT_TRUE(std::isfinite(c.distance));
    fast += c.triangle == 4 && c.particle >= first_fast && c.particle < first_fast + 5;
    huge += c.triangle == 0;
    sliver += c.triangle == 1;
  }
  EXPECT_EQ(fast, 5u) << "every fast particle must be caught by the continuous test";
  EXPECT_GE(huge, 20u);  // the layer at distance r
  EXPECT_GE(sliver, 10u);
  // The paper's localisation cannot see the huge triangle (no vertex in the fluid's grid).
  EXPECT_GE(missed, huge);
  std::cout << "[ paper ] adversarial: missed " << missed << " of " << brute.contacts.size() << " contacts\n";
}

TEST(Detectors, EmptyInputs) {
  const TissueSurface s = unit_triangle();
  ParticleArrays none;
  for (DetectorKind k : {DetectorKind::Reused, DetectorKind::Paper, DetectorKind::Standalone, DetectorKind::Brute}) {
    EXPECT_TRUE(run(k, none, s, 0.001f, 0.004f).contacts.empty());
    // A reused output vector is emptied too.
    ContactQuery q;
    ASSERT_TRUE(q.build_grid(none, s, 0.004f, k).ok());
    DetectSettings ds;
    ds.radius = 0.001f;
    std::vector<Contact> c(5);
    DetectStats st;
    ASSERT_TRUE(q.detect(k, s, ds, c, st).ok());
    EXPECT_TRUE(c.empty()) << detector_name(k);
  }
  const ParticleArrays one = one_particle_above_it();
  const TissueSurface empty;
  for (DetectorKind k : {DetectorKind::Reused, DetectorKind::Paper, DetectorKind::Standalone, DetectorKind::Brute}) {
    EXPECT_TRUE(run(k, one, empty, 0.001f, 0.004f).contacts.empty());
    // paper: the triangle's vertices all lie outside the one-particle grid, so it is not located.
    EXPECT_EQ(run(k, one, s, 0.001f, 0.004f).contacts.size(), k == DetectorKind::Paper ? 0u : 1u);
  }
}

// Rejected inputs: a message that names the problem, and the output vector left empty (not
// holding the last call's contacts).
TEST(Detectors, RejectedInputsNameTheProblemAndLeaveNoContacts) {
  const TissueSurface s = unit_triangle();
  const ParticleArrays one = one_particle_above_it();
  ParticleArrays two = one;
  add(two, Vec3f(0.3f, 0.2f, 0.0005f), Vec3f(0.3f, 0.2f, 0.0005f));
  for (DetectorKind k : {DetectorKind::Reused, DetectorKind::Paper, DetectorKind::Standalone, DetectorKind::Brute}) {
    SCOPED_TRACE(detector_name(k));
    ContactQuery q;
    ASSERT_TRUE(q.build_grid(two, s, 0.004f, k).ok());
    auto det = make_detector(k);
    const std::vector<float> pos = {0.2f, 0.2f, 0.0005f};
    // One particle's paths against the two-particle grid.
    const ParticlePaths paths{&pos[0], &pos[1], &pos[2], &pos[0], &pos[1], &pos[2], 1};
    std::vector<Contact> c(3);
    DetectStats st;
    DetectSettings ds;
    ds.radius = 0.001f;
    Status e = det->detect(q.grid(), paths, s, ds, c, st);
    EXPECT_FALSE(e.ok());
    EXPECT_NE(e.message().find("particle paths"), std::string::npos) << e.message();
    EXPECT_TRUE(c.empty());
    ds.radius = std::numeric_limits<float>::quiet_NaN();
    c.resize(2);
    ASSERT_TRUE(q.build_grid(one, s, 0.004f, k).ok());
    e = q.detect(k, s, ds, c, st);
    EXPECT_FALSE(e.ok());
    EXPECT_NE(e.message().find("radius"), std::string::npos) << e.message();
    EXPECT_TRUE(c.empty());
    ds.radius = 0.001f;
    ds.max_displacement = std::numeric_limits<float>::infinity();
    c.resize(2);
    e = q.detect(k, s, ds, c, st);
    EXPECT_FALSE(e.ok());
    EXPECT_NE(e.message().find("max_displacement"), std::string::npos) << e.message();
    EXPECT_TRUE(c.empty());
    // The bound left to the detector: a start position that is NaN, infinite, or so far from the
    // end that the distance overflows is named, not passed over (a NaN is lost in a maximum).
    ds.max_displacement = -1.0f;
    for (const float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(), 3e19f}) {
      const std::vector<float> end = {0.2f, 0.2f, 0.0005f}, start = {0.2f, bad, 0.0005f};
      const ParticlePaths far{&start[0], &start[1], &start[2], &end[0], &end[1], &end[2], 1};
      ASSERT_TRUE(q.build_grid(one, s, 0.004f, k).ok());
      c.resize(2);
      e = det->detect(q.grid(), far, s, ds, c, st);
      EXPECT_FALSE(e.ok()) << bad;
      EXPECT_NE(e.message().find("NaN or infinite"), std::string::npos) << e.message();
      EXPECT_TRUE(c.empty());
    }
  }
}

TEST(Detectors, ParseNames) {
  for (DetectorKind k : {DetectorKind::Reused, DetectorKind::Paper, DetectorKind::Standalone, DetectorKind::Brute})
    EXPECT_EQ(parse_detector(detector_name(k)), k);
  EXPECT_FALSE(parse_detector("bvh").has_value());
}

TEST(Detectors, RepeatedCallsOnAMovingSurfaceAgreeWithBruteForce) {
  // One detector object reused over steps while the surface moves (nothing may go stale), on a
  // real organ with a film of blood at rest.
  SurfaceMesh liver;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_2052.stl", liver).ok());
  const ParticleArrays p = apps::blood_on_organ(liver, 3000, 0.002f);
  TissueSurface s;
  ASSERT_TRUE(s.set_mesh(liver).ok());
  auto reused = make_detector(DetectorKind::Reused);
  auto brute = make_detector(DetectorKind::Brute);
  ContactQuery q;
  ASSERT_TRUE(q.build_grid(p, s, 0.008f, DetectorKind::Reused).ok());
  const ParticlePaths& paths = q.paths();
  DetectSettings ds;
  ds.radius = 0.002f;
  std::vector<Vec3f> pos = liver.vertices;
  for (int step = 0; step < 6; ++step) {
    // Alternately rotated about a vertical axis through its first vertex, and at rest.
    const float a = step % 2 ? 0.0f : 0.3f;
    for (std::size_t v = 0; v < pos.size(); ++v) {
      const Vec3f d = liver.vertices[v] - liver.vertices[0];
      pos[v] = liver.vertices[0] + Vec3f(std::cos(a) * d.x() - std::sin(a) * d.y(), std::sin(a) * d.x() + std::cos(a) * d.y(),
                                         d.z() + (step % 2 ? 0.0f : 0.01f));
    }
    // Even steps: the surface moved within the step; odd steps: a new still surface (set_mesh),
    // whose planes differ from those of the previous call.
    if (step % 2)
      ASSERT_TRUE(s.set_mesh(SurfaceMesh{pos, liver.triangles}).ok());
    else
      ASSERT_TRUE(s.set_positions(pos).ok());
    std::vector<Contact> cr, cb;
    DetectStats sr, sb;
    ASSERT_TRUE(reused->detect(q.grid(), paths, s, ds, cr, sr).ok());
    ASSERT_TRUE(brute->detect(q.grid(), paths, s, ds, cb, sb).ok());
    ASSERT_GT(cb.size(), 100u);
    ASSERT_EQ(cr.size(), cb.size()) << "step " << step;
    for (std::size_t k = 0; k < cb.size(); ++k) {
      ASSERT_EQ(cr[k].particle, cb[k].particle);
      ASSERT_EQ(cr[k].triangle, cb[k].triangle);
    }
  }
}

TEST(Detectors, KeptPlanesOfAStillSurfaceFollowTheShapeTheyWereMadeFor) {
  // The reused detector keeps a still surface's planes across calls. Two still surfaces of the
  // same triangle list (one shifted by less than a radius: the same triangles stay near blood),
  // then the first one moved and at rest in its new shape: one detector object sees them in turn
  // and must give brute force's records on each.
  SurfaceMesh liver;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_2052.stl", liver).ok());
  const float r = 0.002f;
  const ParticleArrays p = apps::blood_on_organ(liver, 3000, r);
  SurfaceMesh shifted = liver;
  for (Vec3f& v : shifted.vertices) v += Vec3f(0.0007f, -0.0003f, -0.0004f);
  TissueSurface a = surface_of(liver), b = surface_of(shifted);
  ContactQuery q;
  ASSERT_TRUE(q.build_grid(p, a, 4 * r, DetectorKind::Reused).ok());
  const ParticlePaths& paths = q.paths();
  auto reused = make_detector(DetectorKind::Reused);
  auto brute = make_detector(DetectorKind::Brute);
  DetectSettings ds;
  ds.radius = r;
  auto check = [&](const TissueSurface& s, const char* what) {
    ASSERT_TRUE(s.still()) << what;
    std::vector<Contact> cr, cb;
    DetectStats sr, sb;
    ASSERT_TRUE(reused->detect(q.grid(), paths, s, ds, cr, sr).ok()) << what;
    ASSERT_TRUE(brute->detect(q.grid(), paths, s, ds, cb, sb).ok()) << what;
    ASSERT_GT(cb.size(), 500u) << what;
    ASSERT_EQ(cr.size(), cb.size()) << what;
    for (std::size_t k = 0; k < cb.size(); ++k) {
      ASSERT_EQ(cr[k].particle, cb[k].particle) << what;
      ASSERT_EQ(cr[k].triangle, cb[k].triangle) << what;
      ASSERT_EQ(cr[k].distance, cb[k].distance) << what;
    }
  };
  check(a, "first surface");
  check(b, "second surface, same triangles shifted");
  check(a, "first surface again");
  std::vector<Vec3f> raised = liver.vertices;
  for (Vec3f& v : raised) v.z() += 0.6f * r;
  ASSERT_TRUE(a.set_positions(raised).ok());
  ASSERT_TRUE(a.set_positions(raised).ok());  // at rest in the raised shape
  check(a, "first surface at rest after a move");
}

TEST(Detectors, FarOutlierParticleSparseGridSameContacts) {
  SurfaceMesh liver;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_2052.stl", liver).ok());
  ParticleArrays p = apps::blood_on_organ(liver, 2000, 0.002f);
  add(p, Vec3f(500.0f, -300.0f, 80.0f), Vec3f(500.0f, -300.0f, 80.0f));  // flung half a kilometre away
  const TissueSurface s = surface_of(liver);
  ContactQuery q;
  ASSERT_TRUE(q.build_grid(p, s, 0.008f, DetectorKind::Reused).ok());
  EXPECT_FALSE(q.grid().dense());
  expect_identical(p, s, 0.002f, 0.008f, 100);
}

// Cells far smaller than the triangles (a support given far below the particle radius): the
// grid goes sparse, and each triangle's box holds more cells than there are occupied ones, so the
// detector walks the occupied cells in the box instead of hashing every cell of it (which took
// ~0.4 s per call at 1/10 of the radius and grew with the cube of the ratio).
TEST(Detectors, CellsFarSmallerThanTheTrianglesSparseGridSameContacts) {
  SurfaceMesh liver;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_2052.stl", liver).ok());
  const ParticleArrays p = apps::blood_on_organ(liver, 2000, 0.002f);
  const TissueSurface s = surface_of(liver);
  const float h = 0.00005f;  // 1/40 of the radius
  ContactQuery q;
  ASSERT_TRUE(q.build_grid(p, s, h, DetectorKind::Reused).ok());
  ASSERT_FALSE(q.grid().dense());
  const Result brute = run(DetectorKind::Brute, p, s, 0.002f, h);
  const Result reused = run(DetectorKind::Reused, p, s, 0.002f, h);
  const Result standalone = run(DetectorKind::Standalone, p, s, 0.002f, h);
  EXPECT_GE(brute.pairs.size(), 100u);
  EXPECT_EQ(reused.pairs, brute.pairs);
  EXPECT_EQ(standalone.pairs, brute.pairs);
}

// The same sorted records, field for field, for 1, 2 and 3 threads and every conservative
// detector; `few`: few contacts among many particles (most particles have none: the radix sort,
// two runs merged branch-free, three by a scan), else most particles have one or more (the
// counting sort by particle). The output vector is reused, holding more or fewer stale records
// than the call finds: they are overwritten, not kept.
static void expect_records_independent_of_threads(const ParticleArrays& p, const TissueSurface& s, bool few) {
  for (DetectorKind kind : {DetectorKind::Reused, DetectorKind::Standalone, DetectorKind::Brute}) {
    std::vector<Contact> first;
    std::vector<Contact> c;
    for (int threads : {1, 2, 3}) {
      ContactQuery q;
      ASSERT_TRUE(q.build_grid(p, s, 0.004f, kind, threads).ok());
      DetectSettings ds;
      ds.radius = 0.001f;
      ds.threads = threads;
      Contact stale;
      stale.particle = 7;
      stale.triangle = 5;
      stale.distance = -1.0f;
      c.assign(threads == 2 ? 2 * first.size() + 10 : threads == 3 ? 3 : 0, stale);
      DetectStats st;
      ASSERT_TRUE(q.detect(kind, s, ds, c, st).ok());
      if (few) {
        ASSERT_GT(c.size(), 500u);
        ASSERT_LT(8 * c.size(), p.size()) << "the case must have few contacts among many particles";
      } else {
        ASSERT_GE(2 * c.size(), p.size()) << "the case must have contacts on most particles";
      }
      if (first.empty()) {
        first = c;
        for (std::size_t k = 1; k < c.size(); ++k)
          ASSERT_TRUE(c[k - 1].particle < c[k].particle ||
                      (c[k - 1].particle == c[k].particle && c[k - 1].triangle < c[k].triangle));
        continue;
      }
      ASSERT_EQ(c.size(), first.size()) << detector_name(kind) << ", " << threads << " threads";
      for (std::size_t k = 0; k < c.size(); ++k) {
        ASSERT_EQ(c[k].particle, first[k].particle);
        ASSERT_EQ(c[k].triangle, first[k].triangle);
        ASSERT_EQ(c[k].distance, first[k].distance);
        ASSERT_EQ(c[k].direction, first[k].direction);
      }
    }
  }
}

// Few contacts among many particles.
TEST(Detectors, ContactRecordsDoNotDependOnTheThreadCount) {
  SurfaceMesh m;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_2052.stl", m).ok());
  ParticleArrays p = apps::blood_on_organ(m, 3000, 0.001f);
  // Many particles far above the liver: no contacts, but more than 8 per contact.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 0.05f);
  Aabb box;
  for (const Vec3f& v : m.vertices) box.extend(v);
  for (int k = 0; k < 60000; ++k) {
    const Vec3f q = Vec3f(box.lo.x(), box.lo.y(), box.hi.z() + 0.02f) + Vec3f(u(rng), u(rng), u(rng));
    add(p, q, q - Vec3f(0.0f, 0.0f, 1e-4f));
  }
  expect_records_independent_of_threads(p, surface_of(m), true);
}

// Most particles in contact (the benchmark's 8,100 x 13,070 film: 7,102 contacts): the thread
// buffers hold a particle's contacts in an order that depends on which thread visited which
// triangle.
TEST(Detectors, DenseContactRecordsDoNotDependOnTheThreadCount) {
  SurfaceMesh m;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_13070.stl", m).ok());
  expect_records_independent_of_threads(apps::blood_on_organ(m, 8100, 0.001f), surface_of(m), false);
}

TEST(Detectors, RealOrganMeshesAllConservativeDetectorsAgree) {
  // Every organ mesh of the project, with a moving film of blood on its upper surface.
  for (const char* file : {"liver_openhelp_2052.stl", "liver_openhelp_4410.stl", "liver_openhelp_13070.stl",
                           "liver_openhelp.stl", "kidney_left_openhelp.stl", "gallbladder_lapgym.stl"}) {
    SurfaceMesh m;
    ASSERT_TRUE(apps::load_data_mesh(file, m).ok()) << file;
    const ParticleArrays p = apps::blood_on_organ(m, 3000, 0.001f);
    const TissueSurface s = surface_of(m);
    const std::size_t missed = expect_identical(p, s, 0.001f, 0.004f, 500);
    std::cout << "[ paper ] " << file << ": missed " << missed << " contacts\n";
  }
  // The SOFA liver is in arbitrary units (about 6 wide): scale particles to it.
  SurfaceMesh sofa;
  ASSERT_TRUE(load_mesh(std::filesystem::path(HEMO_DATA_DIR) / "meshes" / "liver_sofa_smooth.obj", sofa).ok());
  const ParticleArrays p = apps::blood_on_organ(sofa, 3000, 0.03f);
  const TissueSurface s = surface_of(sofa);
  expect_identical(p, s, 0.03f, 0.12f, 500);
}

// Resting blood (moving a fifth of a radius) and fast drops: some fall 6 radii through the liver's
// surface and end deep inside, some leave it and end up to 2.5 radii away, beside the film or in
// empty space. The reused detector grows the boxes of triangles near no fast particle by the
// slow particles' bound only, and must still find every contact of the fast ones.
TEST(Detectors, FastDropsAmongRestingBloodAreFoundWhereverTheyEnd) {
  SurfaceMesh m;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_13070.stl", m).ok());
  const float r = 0.001f, h = 0.004f;
  ParticleArrays p = apps::blood_on_organ(m, 3000, r);
  const std::size_t resting = p.size();
  // Drops falling straight through the surface below points of the mesh's upper half.
  Aabb box;
  for (const Vec3f& v : m.vertices) box.extend(v);
  std::mt19937 rng(3);
  std::size_t drops = 0;
  for (std::size_t v = 0; v < m.vertices.size() && drops < 60; v += 97) {
    const Vec3f& q = m.vertices[v];
    if (q.z() < 0.5f * (box.lo.z() + box.hi.z())) continue;
    const float depth = std::uniform_real_distribution<float>(3.0f * r, 5.5f * r)(rng);
    add(p, q - Vec3f(0, 0, depth), q + Vec3f(0, 0, 6.0f * r - depth));
    ++drops;
  }
  ASSERT_GT(drops, 20u);
  // Drops leaving the surface along its normal: within r of it at the start of the step, between
  // 1.3 and 2 radii farther at its end (just fast: a radius is the slow particles' bound).
  for (std::size_t t = 0; t < m.triangles.size() && drops < 200; t += 61) {
    const Vec3f& a = m.vertices[m.triangles[t][0]];
    const Vec3f& b = m.vertices[m.triangles[t][1]];
    const Vec3f& c = m.vertices[m.triangles[t][2]];
    const Vec3f n = (b - a).cross(c - a).normalized();
    if (n.z() < 0.3f) continue;  // the upper surface, out of the liver
    const Vec3f start = (a + b + c) / 3.0f + 0.5f * r * n;
    add(p, start + std::uniform_real_distribution<float>(1.3f * r, 2.0f * r)(rng) * n, start);
    ++drops;
  }
  const TissueSurface s = surface_of(m);
  expect_identical(p, s, r, h, 500);
  const Result brute = run(DetectorKind::Brute, p, s, r, h);
  std::set<std::uint32_t> fast_found;
  for (const Contact& c : brute.contacts)
    if (c.particle >= resting) fast_found.insert(c.particle);
  EXPECT_EQ(fast_found.size(), drops) << "every drop crosses or leaves the surface in the step";
  // The same blood while the liver rises by 0.8 r and sweeps into the film: a moving triangle
  // near no fast particle has its reject reach cut from the drops' displacement bound (6 r) to
  // the resting blood's (r), and must still find every pair the brute force finds.
  std::vector<Vec3f> below = m.vertices;
  for (Vec3f& v : below) v.z() -= 0.8f * r;
  const TissueSurface rising = surface_of(m, &below);
  expect_identical(p, rising, r, h, 500);
}

// The reused detector copies the particles in reach of a chunk of triangles out of the grid once
// and tests each triangle against the blocks of them near it, unless a chunk holds more than a few
// hundred (then each triangle walks the rows of cells of its own box). A thin film (a handful per
// chunk at its rim, tens inside) and a thick one (12 layers: hundreds per chunk) on the
// 13,070-triangle liver, still and rising into the blood, against brute force.
TEST(Detectors, ChunksWithAFewToHundredsOfParticlesInReachFindTheBruteForcePairs) {
  SurfaceMesh m;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_13070.stl", m).ok());
  const float r = 0.001f, h = 0.004f;
  std::vector<Vec3f> below = m.vertices;
  for (Vec3f& v : below) v.z() -= 0.8f * r;
  for (int layers : {1, 12}) {
    const ParticleArrays p = apps::blood_on_organ(m, 6000, r, layers);
    expect_identical(p, surface_of(m), r, h, 500);
    expect_identical(p, surface_of(m, &below), r, h, 500);
  }
}

// Blood whose speed grows across the liver: a third of the particles moved up to 8 radii in the
// step, the more the farther along x they end, in random directions; the rest just under a radius
// (the slow particles' bound). The reused detector grows each triangle's box by the largest displacement among the particles binned near
// it (a bound per block of cells), so neighbouring blocks have different bounds here, and the
// contact set must still be brute force's, on the still liver and on the liver rising into the film.
TEST(Detectors, BloodFasterAcrossTheLiverFindsTheSamePairsAsBruteForce) {
  SurfaceMesh m;
  ASSERT_TRUE(apps::load_data_mesh("liver_openhelp_13070.stl", m).ok());
  const float r = 0.001f, h = 0.004f;
  const ParticleArrays film = apps::blood_on_organ(m, 4000, r);
  float x0 = film.x[0], x1 = film.x[0];
  for (float x : film.x) x0 = std::min(x0, x), x1 = std::max(x1, x);
  std::mt19937 rng(21);
  std::normal_distribution<float> g(0.0f, 1.0f);
  ParticleArrays p;
  std::size_t moved = 0;
  for (std::size_t i = 0; i < film.size(); ++i) {
    const Vec3f end(film.x[i], film.y[i], film.z[i]);
    const float u = (film.x[i] - x0) / (x1 - x0);
    const float d = i % 3 == 0 ? r * (0.2f + 7.8f * u * u) : 0.95f * r;
    const Vec3f dir = Vec3f(g(rng), g(rng), g(rng)).normalized();
    add(p, end, end - d * dir);
    moved += d > r;
  }
  ASSERT_GT(moved, 500u);
  expect_identical(p, surface_of(m), r, h, 500);
  std::vector<Vec3f> below = m.vertices;
  for (Vec3f& v : below) v.z() -= 0.8f * r;
  expect_identical(p, surface_of(m, &below), r, h, 500);
}

// One fast particle among resting blood, leaving a small patch (one chunk of triangles) to each
// side: it starts within r of the patch's edge and is binned where it ends, 6.5 r away, so only
// the displacement bound of its own block (at the far end of the chunk's reach) grows the boxes
// enough to find it. A resting particle far off sets the grid's origin, moved millimetre by
// millimetre so that the particle's block lies at every place in the blocks' alignment.
TEST(Detectors, ALoneFastParticleAtTheEdgeOfAChunksReachIsFound) {
  const float r = 0.001f, h = 0.004f, d = 6.0f * r, q = 0.004f;
  SurfaceMesh m;  // 2 x 2 squares of 4 mm in z = 0, eight triangles
  for (int j = 0; j <= 2; ++j)
    for (int i = 0; i <= 2; ++i) m.vertices.push_back(Vec3f(i * q, j * q, 0.0f));
  for (std::uint32_t j = 0; j < 2; ++j)
    for (std::uint32_t i = 0; i < 2; ++i) {
      const std::uint32_t v = 3 * j + i;
      m.triangles.push_back({v, v + 1, v + 4});
      m.triangles.push_back({v, v + 4, v + 3});
    }
  const TissueSurface s = surface_of(m);
  const Vec3f centre(q, q, 0.0f);
  for (int axis = 0; axis < 3; ++axis)
    for (float sign : {1.0f, -1.0f}) {
      Vec3f dir = Vec3f::Zero();
      dir[axis] = sign;
      // The patch's point farthest along dir (its centre for the normal), and beyond it.
      Vec3f edge = centre;
      if (axis < 2) edge[axis] += sign * q;
      const Vec3f start = edge + 0.5f * r * dir, end = start + d * dir;
      for (int shift = 0; shift < 16; ++shift) {
        ParticleArrays p;
        for (int j = 0; j <= 4; ++j)
          for (int i = 0; i <= 4; ++i) {
            const Vec3f at(i * 0.002f, j * 0.002f, 0.6f * r);
            add(p, at, at + Vec3f(0.0f, 0.0f, 0.3f * r));
          }
        const Vec3f far = Vec3f::Constant(-0.04f - 0.001f * static_cast<float>(shift));
        add(p, far, far);
        const std::uint32_t fast = static_cast<std::uint32_t>(p.size());
        add(p, end, start);
        SCOPED_TRACE("axis " + std::to_string(axis) + " sign " + std::to_string(sign) + " shift " +
                     std::to_string(shift));
        expect_identical(p, s, r, h, 25);
        const Result reused = run(DetectorKind::Reused, p, s, r, h);
        bool found = false;
        for (const Contact& c : reused.contacts) found = found || c.particle == fast;
        EXPECT_TRUE(found) << "the fast particle starts within r of the patch";
      }
    }
}

TEST(Detectors, ContactSetMatchesAnIndependentDoublePrecisionOracle) {
  // The detectors share one narrow phase (single-precision rejects and distances, then the
  // double-precision continuous test), so agreeing with each other does not prove it right.
  // Here every pair is also decided directly by the double-precision continuous test, with no
  // reject and no shortcut: a pair whose true closest approach is below r must be reported, and
  // a reported pair must come within r + tolerance. Static and moving triangles, at scales from
  // a tenth of r to ten r, and particles placed near the threshold: at r (1 +- 1e-3), grazing
  // edges and vertices, and crossing planes. The last two scenes lie 23 m from the origin (float
  // spacing there ~2 micrometres), the last with a particle flung 600 m away: rounding margins
  // must follow the coordinates' size where the triangles are.
  const float r = 0.001f, h = 0.004f;
  const double tol = 1e-4 * r;  // DetectSettings' default
  for (std::uint32_t seed = 11; seed <= 18; ++seed) {
    const Vec3f offset = seed >= 17 ? Vec3f(20.0f, -10.0f, 5.0f) : Vec3f::Zero();
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u01(0.0f, 1.0f);
    auto uvec = [&](float a) -> Vec3f { return Vec3f(u01(rng), u01(rng), u01(rng)) * a; };
    SurfaceMesh m;
    std::vector<Vec3f> prev;
    const int tris = 120;
    for (int t = 0; t < tris; ++t) {
      const Vec3f c = offset + uvec(0.03f);
      const float size = r * (0.1f + 10.0f * u01(rng));
      const bool moving = t % 2 == 1;
      for (int k = 0; k < 3; ++k) {
        const Vec3f v = c + (uvec(2.0f) - Vec3f::Ones()) * size;
        m.vertices.push_back(v);
        prev.push_back(moving ? Vec3f(v + (uvec(2.0f) - Vec3f::Ones()) * (0.5f * r)) : v);
      }
      m.triangles.push_back({3u * t, 3u * t + 1, 3u * t + 2});
    }
    ParticleArrays p;
    auto random_dir = [&] {
      Vec3f d;
      do d = uvec(2.0f) - Vec3f::Ones();
      while (d.squaredNorm() < 1e-4f);
      return Vec3f(d.normalized());
    };
    for (int t = 0; t < tris; ++t) {
      const Vec3f a = m.vertices[3 * t], b = m.vertices[3 * t + 1], c = m.vertices[3 * t + 2];
      const Vec3f n = (b - a).cross(c - a).normalized();
      for (int i = 0; i < 12; ++i) {
        // A point of the triangle, its interior, an edge or a vertex.
        float w0 = u01(rng), w1 = u01(rng);
        if (w0 + w1 > 1.0f) w0 = 1.0f - w0, w1 = 1.0f - w1;
        if (i % 4 == 1) w1 = 0.0f;
        if (i % 4 == 2) w0 = 1.0f, w1 = 0.0f;
        const Vec3f q = a + w0 * (b - a) + w1 * (c - a);
        const float d = r * (i % 3 == 0 ? 1.0f + 2e-3f * (u01(rng) - 0.5f) : 0.5f + u01(rng));
        const Vec3f dir = i % 4 == 3 ? random_dir() : Vec3f((u01(rng) < 0.5f ? 1.0f : -1.0f) * n);
        const Vec3f e = q + d * dir;
        // At rest, moving along the surface, or crossing the plane.
        const Vec3f motion = i % 5 == 0 ? Vec3f::Zero() : i % 5 == 4 ? Vec3f(dir * (-2.5f * r)) : Vec3f(random_dir() * (0.3f * r));
        add(p, e, e - motion);
      }
    }
    for (int i = 0; i < 500; ++i) {  // scattered, some far from every triangle
      const Vec3f e = offset + uvec(0.032f);
      add(p, e, e + random_dir() * (0.5f * r * u01(rng)));
    }
    if (seed == 18) add(p, Vec3f(500.0f, 300.0f, -80.0f), Vec3f(500.0f, 300.0f, -80.0f));
    const TissueSurface s = surface_of(m, &prev);
    const Result brute = run(DetectorKind::Brute, p, s, r, h);
    const Result reused = run(DetectorKind::Reused, p, s, r, h);
    EXPECT_EQ(reused.pairs, brute.pairs);
    std::size_t must = 0, missing = 0, beyond = 0;
    for (std::uint32_t i = 0; i < p.size(); ++i)
      for (std::uint32_t t = 0; t < s.triangle_count(); ++t) {
        const auto& f = s.triangles()[t];
        const auto V0 = s.previous_vertices(), V1 = s.vertices();
        auto contact = [&](double radius) {
          return moving_point_triangle(Vec3d(p.px[i], p.py[i], p.pz[i]), Vec3d(p.x[i], p.y[i], p.z[i]),
                                       V0[f[0]].cast<double>(), V0[f[1]].cast<double>(), V0[f[2]].cast<double>(),
                                       V1[f[0]].cast<double>(), V1[f[1]].cast<double>(), V1[f[2]].cast<double>(),
                                       radius, 1e-12)
              .hit;
        };
        const bool reported = reused.pairs.count({i, t}) > 0;
        // The oracle's own tolerance is 1e-12 m: "hit at r - 1e-9" means closer than r.
        if (contact(r - 1e-9)) {
          ++must;
          missing += !reported;
        }
        if (reported && !contact(r + tol + 1e-9)) ++beyond;
      }
    EXPECT_GT(must, 500u) << "the scene should have many contacts";
    EXPECT_EQ(missing, 0u) << "seed " << seed << ": contacts the detectors missed";
    EXPECT_EQ(beyond, 0u) << "seed " << seed << ": reported pairs farther than r + tolerance";
    std::cout << "[ oracle ] seed " << seed << ": " << must << " contacts closer than r, " << reused.pairs.size()
              << " reported\n";
  }
}

// Blood sliding along a still face at just beyond r + tolerance never comes closer (the distance
// from a straight path to a triangle is convex in time): no contact, and no search that gives up
// at its evaluation cap (it used to report such pairs as contacts, 2,000 closest points each).
// Sliding within the tolerance: a contact at the start, as the continuous test gives it; coming
// closer during the step: a contact.
TEST(Detectors, SlidingAlongAStillFaceJustBeyondRIsClearWithoutTheSearchCap) {
  const float r = 0.001f, h = 0.004f;
  const double tol = 1e-4 * r;
  SurfaceMesh m;
  m.vertices = {Vec3f(0, 0, 0), Vec3f(0.03f, 0, 0), Vec3f(0, 0.03f, 0.006f)};  // tilted
  m.triangles = {{0, 1, 2}};
  const TissueSurface s = surface_of(m);
  const Vec3f a = m.vertices[0], b = m.vertices[1], c = m.vertices[2];
  const Vec3f n = (b - a).cross(c - a).normalized(), u = (b - a).normalized(), v = n.cross(u);
  ParticleArrays clear, touching, approaching;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  for (int i = 0; i < 200; ++i) {
    const Vec3f q = a + (0.004f + 0.012f * u01(rng)) * u + (0.004f + 0.008f * u01(rng)) * v;
    const float along = (0.5f + 1.5f * u01(rng)) * r, angle = 6.2831853f * u01(rng);
    const Vec3f slide = along * (std::cos(angle) * u + std::sin(angle) * v);
    const Vec3f start = q + float(r * (1.0 + 3e-4)) * n;  // beyond r + tolerance
    add(clear, start + slide + float(1e-4 * r * u01(rng)) * n, start);  // sliding, drifting away
    const Vec3f in_tol = q + float(r * (1.0 + 0.3e-4)) * n;
    add(touching, in_tol + slide + 0.5f * r * n, in_tol);  // leaving from within the tolerance
    const Vec3f high = q + 1.6f * r * n;
    add(approaching, high + slide - 1.2f * r * n, high);  // down to 0.4 r
  }
  const Result rc = run(DetectorKind::Reused, clear, s, r, h);
  EXPECT_TRUE(rc.contacts.empty());
  EXPECT_EQ(rc.stats.capped, 0u);
  for (const ParticleArrays* p : {&touching, &approaching}) {
    const Result res = run(DetectorKind::Reused, *p, s, r, h);
    ASSERT_EQ(res.contacts.size(), p->size());
    EXPECT_EQ(res.stats.capped, 0u);
    EXPECT_EQ(run(DetectorKind::Brute, *p, s, r, h).pairs, res.pairs);
    for (const Contact& ct : res.contacts) {
      const std::uint32_t i = ct.particle;
      const MovingContact mc = moving_point_triangle(
          Vec3d(p->px[i], p->py[i], p->pz[i]), Vec3d(p->x[i], p->y[i], p->z[i]), a.cast<double>(), b.cast<double>(),
          c.cast<double>(), a.cast<double>(), b.cast<double>(), c.cast<double>(), r, tol);
      ASSERT_TRUE(mc.hit);
      if (p == &touching) {  // the continuous test's own answer at t = 0
        EXPECT_EQ(mc.time, 0.0);
        EXPECT_EQ(ct.time, 0.0f) << "particle " << i;
        EXPECT_EQ(ct.direction, Vec3f(mc.direction.cast<float>()));
        EXPECT_EQ(ct.bary, Vec3f(mc.bary.cast<float>()));
      }
    }
  }
}
