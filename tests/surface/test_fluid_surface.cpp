#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <vector>

#include "hemo/fluid_surface.hpp"
#include "../meshes.hpp"

using namespace hemo;

namespace {

struct Points {
  std::vector<float> x, y, z;
  void add(const Vec3f& p) { x.push_back(p.x()), y.push_back(p.y()), z.push_back(p.z()); }
  std::size_t size() const { return x.size(); }
};

SurfaceMesh reconstruct(const Points& p, const FluidSurfaceSettings& s) {
  SurfaceMesh m;
  const Status st = reconstruct_fluid_surface(p.x.data(), p.y.data(), p.z.data(), p.size(), s, m);
  EXPECT_TRUE(st.ok()) << st.message();
  return m;
}

/// Every edge used by an even number of triangles, in opposite directions as often as not: a
/// closed, consistently oriented surface (surface nets may join two sheets at a saddle edge).
bool closed_and_oriented(const SurfaceMesh& m) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (const Triangle& t : m.triangles)
    for (int e = 0; e < 3; ++e) ++directed[{t[e], t[(e + 1) % 3]}];
  for (const auto& [edge, count] : directed) {
    const auto it = directed.find({edge.second, edge.first});
    if (it == directed.end() || it->second != count) return false;
  }
  return !m.triangles.empty();
}

std::size_t components(const SurfaceMesh& m) {
  std::vector<std::uint32_t> parent(m.vertices.size());
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](std::uint32_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  for (const Triangle& t : m.triangles) {
    parent[find(t[1])] = find(t[0]);
    parent[find(t[2])] = find(t[0]);
  }
  std::size_t n = 0;
  for (std::uint32_t v = 0; v < parent.size(); ++v) n += find(v) == v;
  return n;
}

/// Lattice points of spacing d within radius rb of c.
void add_ball(Points& p, const Vec3f& c, float rb, float d) {
  const int k = static_cast<int>(std::ceil(rb / d));
  for (int i = -k; i <= k; ++i)
    for (int j = -k; j <= k; ++j)
      for (int l = -k; l <= k; ++l) {
        const Vec3f q = d * Vec3f(i, j, l);
        if (q.norm() <= rb) p.add(c + q);
      }
}

}  // namespace

TEST(FluidSurface, AnIsolatedParticleIsASphereOfItsRadius) {
  const float r = 0.001f;
  Points p;
  p.add(Vec3f(0.0123f, -0.02f, 0.3f));
  FluidSurfaceSettings s;
  s.particle_radius = r;
  s.node_spacing = r / 8;
  const SurfaceMesh m = reconstruct(p, s);
  ASSERT_GT(m.triangles.size(), 100u);
  EXPECT_TRUE(closed_and_oriented(m));
  EXPECT_EQ(components(m), 1u);
  for (const Vec3f& v : m.vertices) EXPECT_NEAR((v - Vec3f(0.0123f, -0.02f, 0.3f)).norm(), r, 0.1f * r);
  const double sphere = 4.0 / 3.0 * M_PI * r * r * r;
  EXPECT_NEAR(test::volume(m), sphere, 0.1 * sphere);  // positive: the triangles face outwards
}

TEST(FluidSurface, ABallOfBloodIsOneClosedOutwardSurfaceAboutARadiusOutsideItsParticles) {
  const float r = 0.001f, d = 2 * r, rb = 12 * r;
  const Vec3f c(0.05f, 0.04f, 0.11f);
  Points p;
  add_ball(p, c, rb, d);
  FluidSurfaceSettings s;
  s.particle_radius = r;
  const SurfaceMesh m = reconstruct(p, s);
  EXPECT_TRUE(closed_and_oriented(m));
  EXPECT_EQ(components(m), 1u);
  float lo = std::numeric_limits<float>::max(), hi = 0.0f;
  std::size_t outward = 0;
  for (const Vec3f& v : m.vertices) {
    lo = std::min(lo, (v - c).norm());
    hi = std::max(hi, (v - c).norm());
  }
  for (const Triangle& t : m.triangles) {
    const Vec3f a = m.vertices[t[0]], b = m.vertices[t[1]], e = m.vertices[t[2]];
    outward += (b - a).cross(e - a).dot((a + b + e) / 3.0f - c) > 0.0f;
  }
  // The outer particles lie between rb - d and rb from the centre, the surface near them
  // (measured: 11.3 r to 12.2 r).
  EXPECT_GT(lo, rb - d);
  EXPECT_LT(hi, rb + 2 * r);
  EXPECT_EQ(outward, m.triangles.size());
  // The blood's volume: a spacing cubed per particle.
  const double blood = static_cast<double>(p.size()) * d * d * d;
  EXPECT_NEAR(test::volume(m), blood, 0.15 * blood) << p.size() << " particles";
}

TEST(FluidSurface, SeparateDropsStaySeparateAndThreadsDoNotChangeTheMesh) {
  const float r = 0.001f, d = 2 * r;
  Points p;
  add_ball(p, Vec3f(0, 0, 0), 4 * r, d);
  add_ball(p, Vec3f(0.0f, 0.0f, 16 * r), 4 * r, d);  // 8 r apart at the surfaces: more than 2 R
  p.add(Vec3f(0.02f, 0.0f, 0.0f));                    // a lone splash
  FluidSurfaceSettings s;
  s.particle_radius = r;
  s.threads = 1;
  const SurfaceMesh one = reconstruct(p, s);
  s.threads = 2;
  const SurfaceMesh two = reconstruct(p, s);
  EXPECT_EQ(components(one), 3u);
  EXPECT_TRUE(closed_and_oriented(one));
  ASSERT_EQ(one.vertices.size(), two.vertices.size());
  ASSERT_EQ(one.triangles.size(), two.triangles.size());
  for (std::size_t v = 0; v < one.vertices.size(); ++v) EXPECT_EQ(one.vertices[v], two.vertices[v]);
  for (std::size_t t = 0; t < one.triangles.size(); ++t) EXPECT_EQ(one.triangles[t], two.triangles[t]);
  // A particle set's positions give the same surface.
  ParticleSet ps;
  for (std::size_t i = 0; i < p.size(); ++i) ps.add(Vec3f(p.x[i], p.y[i], p.z[i]), Vec3f::Zero(), 1.0f);
  SurfaceMesh from_set;
  ASSERT_TRUE(reconstruct_fluid_surface(ps, s, from_set).ok());
  EXPECT_EQ(from_set.triangles, two.triangles);
}

TEST(FluidSurface, AParticleFlungFarAwayIsItsOwnSphereAndTheRestUnchanged) {
  // Half a kilometre away: the grid goes sparse and the blocks are found by hashing.
  const float r = 0.001f;
  Points p;
  add_ball(p, Vec3f(0, 0, 0), 6 * r, 2 * r);
  FluidSurfaceSettings s;
  s.particle_radius = r;
  s.node_spacing = r / 4;  // fine enough to resolve a lone particle's sphere (at r: ~0.6 r)
  const SurfaceMesh alone = reconstruct(p, s);
  p.add(Vec3f(500.0f, -300.0f, 80.0f));
  const SurfaceMesh with_far = reconstruct(p, s);
  EXPECT_EQ(components(with_far), 2u);
  EXPECT_TRUE(closed_and_oriented(with_far));
  std::size_t near = 0;
  for (const Vec3f& v : with_far.vertices) near += v.norm() < 1.0f;
  EXPECT_EQ(near, alone.vertices.size());
  for (const Vec3f& v : with_far.vertices) {
    if (v.norm() > 1.0f) {
      EXPECT_NEAR((v - Vec3f(500.0f, -300.0f, 80.0f)).norm(), r, 0.15f * r);
    }
  }
}

TEST(FluidSurface, BadInputGivesAMessageAndNoParticlesGiveNoSurface) {
  FluidSurfaceSettings s;
  SurfaceMesh m;
  m.vertices.push_back(Vec3f::Zero());
  EXPECT_TRUE(reconstruct_fluid_surface(nullptr, nullptr, nullptr, 0, s, m).ok());
  EXPECT_TRUE(m.vertices.empty() && m.triangles.empty());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float x[2] = {0.0f, nan}, y[2] = {0.0f, 0.0f}, z[2] = {0.0f, 0.0f};
  Status st = reconstruct_fluid_surface(x, y, z, 2, s, m);
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("fluid surface"), std::string::npos) << st.message();
  s.particle_radius = -1.0f;
  st = reconstruct_fluid_surface(x, y, z, 1, s, m);
  EXPECT_NE(st.message().find("particle_radius"), std::string::npos) << st.message();
  s.particle_radius = 0.001f;
  s.node_spacing = 1e-9f;  // a lattice of billions of nodes
  st = reconstruct_fluid_surface(x, y, z, 1, s, m);
  EXPECT_NE(st.message().find("node_spacing"), std::string::npos) << st.message();
}

// Random clouds of every kind a simulation can hand over: sparse and dense, clustered, particles
// on top of each other, on a line, or exactly on the lattice's nodes and cell faces. Each
// surface is closed and oriented, finite, and encloses a positive volume (1,500 clouds of these
// kinds passed as well).
TEST(FluidSurface, RandomCloudsGiveClosedOrientedFiniteSurfaces) {
  const float r = 0.001f;
  FluidSurfaceSettings s;
  s.particle_radius = r;
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::size_t triangles = 0;
  for (int trial = 0; trial < 60; ++trial) {
    Points p;
    const int kind = trial % 5;
    const int n = 1 + static_cast<int>(400 * u(rng) * u(rng));
    const float extent = r * (1.0f + 40.0f * u(rng));
    for (int k = 0; k < n; ++k) {
      Vec3f q(u(rng), u(rng), u(rng));
      if (kind == 1) q = Vec3f(u(rng), 0.5f, 0.5f);                            // a line
      if (kind == 2) q = (q * 4.0f).array().floor().matrix() / 4.0f;           // on a coarse lattice: repeats
      if (kind == 3) q = Vec3f(std::round(q.x() * 8) / 8, q.y(), std::round(q.z() * 8) / 8);  // on planes
      Vec3f at = extent * q;
      if (kind == 4) at = r * (at / r).array().round().matrix();                // on the nodes (spacing r)
      p.add(at);
    }
    SurfaceMesh m = reconstruct(p, s);
    ASSERT_FALSE(m.triangles.empty()) << "trial " << trial;
    EXPECT_TRUE(closed_and_oriented(m)) << "trial " << trial << " (kind " << kind << ", " << n << " particles)";
    for (const Vec3f& v : m.vertices) ASSERT_TRUE(v.allFinite()) << "trial " << trial;
    EXPECT_GT(test::volume(m), 0.0) << "trial " << trial << ": outward";
    triangles += m.triangles.size();
  }
  std::cout << "[ clouds ] 60 clouds, " << triangles << " triangles\n";
}
