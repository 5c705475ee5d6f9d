#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <algorithm>
#include <random>

#include "../meshes.hpp"
#include "plane_cut.hpp"
#include "scene_file.hpp"
#include "workloads.hpp"

using namespace hemo;
using hemo::test::volume;
using Eigen::Vector2d;

namespace {

double cross2(const Vector2d& a, const Vector2d& b, const Vector2d& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}

/// Everything a triangulation of the region bounded by `loops` must be: counterclockwise
/// triangles of positive area that cover the region's area exactly once, every loop edge an edge
/// of exactly one triangle in its direction and every other edge shared by two triangles in
/// opposite directions (so the region's boundary is the loops and nothing else), locally Delaunay,
/// with the added points inside, half a spacing from the boundary and a spacing apart.
void expect_region(const std::vector<std::vector<Vector2d>>& loops, const apps::RegionTriangulation& r, double spacing,
                   const std::string& what) {
  SCOPED_TRACE(what);
  std::vector<Vector2d> p;
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> boundary;
  double region = 0.0, perimeter_edges = 0.0;
  for (const auto& l : loops) {
    const std::uint32_t base = static_cast<std::uint32_t>(p.size());
    for (std::size_t i = 0; i < l.size(); ++i) {
      p.push_back(l[i]);
      boundary[{base + static_cast<std::uint32_t>(i), base + static_cast<std::uint32_t>((i + 1) % l.size())}] = 0;
      region += 0.5 * cross2(Vector2d::Zero(), l[i], l[(i + 1) % l.size()]);
      perimeter_edges += 1;
    }
  }
  const std::size_t loop_points = p.size();
  p.insert(p.end(), r.interior.begin(), r.interior.end());
  EXPECT_EQ(r.forced, 0);
  double area = 0.0;
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> inner;
  for (const auto& t : r.triangles) {
    for (std::uint32_t v : t) ASSERT_LT(v, p.size());
    const double a = 0.5 * cross2(p[t[0]], p[t[1]], p[t[2]]);
    EXPECT_GT(a, 0.0) << "a triangle clockwise or of zero area";
    area += a;
    for (int k = 0; k < 3; ++k) {
      const std::pair<std::uint32_t, std::uint32_t> e{t[k], t[(k + 1) % 3]};
      if (auto it = boundary.find(e); it != boundary.end()) ++it->second;
      else ++inner[e];
    }
  }
  EXPECT_NEAR(area, region, 1e-9 * std::fabs(region));
  for (const auto& [e, n] : boundary) EXPECT_EQ(n, 1) << "loop edge " << e.first << " -> " << e.second;
  for (const auto& [e, n] : inner) {
    EXPECT_EQ(n, 1);
    EXPECT_EQ(inner.count({e.second, e.first}), 1u) << "edge " << e.first << " -> " << e.second << " borders no other triangle";
  }
  // Locally Delaunay: across every inner edge, the far vertex lies outside the circle.
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> far;
  for (const auto& t : r.triangles)
    for (int k = 0; k < 3; ++k) far[{t[k], t[(k + 1) % 3]}] = t[(k + 2) % 3];
  int non_delaunay = 0;
  for (const auto& [e, c] : far) {
    const auto o = far.find({e.second, e.first});
    if (o == far.end()) continue;
    const Vector2d &a = p[e.first], &b = p[e.second], &cc = p[c], &d = p[o->second];
    const Vector2d u = a - d, v = b - d, w = cc - d;
    const double det = u.squaredNorm() * (v.x() * w.y() - w.x() * v.y()) + v.squaredNorm() * (w.x() * u.y() - u.x() * w.y()) +
                       w.squaredNorm() * (u.x() * v.y() - v.x() * u.y());
    const double scale = u.norm() * v.norm() * w.norm() * (u.norm() + v.norm() + w.norm());
    non_delaunay += det > 1e-9 * scale;
  }
  EXPECT_EQ(non_delaunay, 0);
  for (std::size_t i = loop_points; i < p.size(); ++i) {
    for (const auto& [e, n] : boundary) {
      const Vector2d a = p[e.first], b = p[e.second], d = b - a;
      const double t = std::clamp((p[i] - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
      EXPECT_GE((a + t * d - p[i]).norm(), 0.5 * spacing * (1 - 1e-9));
    }
    for (std::size_t j = loop_points; j < i; ++j) EXPECT_GE((p[i] - p[j]).norm(), spacing * (1 - 1e-9));
  }
}

/// A polygon through `corners` with `per_side` points on each side (collinear runs).
std::vector<Vector2d> subdivided(const std::vector<Vector2d>& corners, int per_side) {
  std::vector<Vector2d> out;
  for (std::size_t i = 0; i < corners.size(); ++i)
    for (int k = 0; k < per_side; ++k)
      out.push_back(corners[i] + (corners[(i + 1) % corners.size()] - corners[i]) * (double(k) / per_side));
  return out;
}
std::vector<Vector2d> reversed(std::vector<Vector2d> v) {
  std::reverse(v.begin(), v.end());
  return v;
}

}  // namespace

TEST(RegionTriangulation, ShapesThatRingsAndFansFoldOverAreCoveredOnce) {
  const double s = 1.0;
  // A square with collinear points along its sides.
  const auto square = subdivided({{0, 0}, {10, 0}, {10, 10}, {0, 10}}, 7);
  // A C (its centroid lies outside it: rings scaled towards it folded).
  const auto c_shape = subdivided({{0, 0}, {12, 0}, {12, 3}, {3, 3}, {3, 9}, {12, 9}, {12, 12}, {0, 12}}, 4);
  // A comb of five teeth.
  std::vector<Vector2d> comb{{0, 0}, {21, 0}};
  for (int k = 5; k >= 1; --k) {
    const double x = 4.0 * k;
    comb.insert(comb.end(), {{x + 1, 10}, {x, 10}, {x, 2}, {x - 2, 2}});
  }
  comb.insert(comb.end(), {{1, 10}, {0, 10}});
  // Two squares that touch at a corner (a figure-eight opening split in two).
  const std::vector<std::vector<Vector2d>> touching{subdivided({{0, 0}, {5, 0}, {5, 5}, {0, 5}}, 3),
                                                    subdivided({{5, 5}, {10, 5}, {10, 10}, {5, 10}}, 3)};
  // A frame: a square with a square hole and an island in the hole; and two holes side by side.
  const std::vector<std::vector<Vector2d>> frame{square, reversed(subdivided({{3, 3}, {7, 3}, {7, 7}, {3, 7}}, 4)),
                                                 subdivided({{4.5, 4.5}, {5.5, 4.5}, {5.5, 5.5}, {4.5, 5.5}}, 2)};
  const std::vector<std::vector<Vector2d>> two_holes{
      subdivided({{0, 0}, {16, 0}, {16, 8}, {0, 8}}, 8), reversed(subdivided({{2, 2}, {6, 2}, {6, 6}, {2, 6}}, 3)),
      reversed(subdivided({{10, 2}, {14, 2}, {14, 6}, {10, 6}}, 3))};
  const std::vector<std::pair<std::string, std::vector<std::vector<Vector2d>>>> cases{
      {"square", {square}}, {"C", {c_shape}}, {"comb", {comb}}, {"touching", touching}, {"frame", frame}, {"two holes", two_holes}};
  for (const auto& [name, loops] : cases) {
    const apps::RegionTriangulation r = apps::triangulate_region(loops, s);
    expect_region(loops, r, s, name);
    EXPECT_FALSE(r.interior.empty()) << name;
    // Without points added: the same, with the loops' points only.
    const apps::RegionTriangulation bare = apps::triangulate_region(loops, 0.0);
    EXPECT_TRUE(bare.interior.empty());
    expect_region(loops, bare, s, name + " (no points added)");
  }
}

TEST(RegionTriangulation, RandomLobedRegionsWithHolesAreCoveredOnce) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 60; ++trial) {
    // An outer boundary r(theta) = R (1 + a sin(k theta + phase)) sampled unevenly, and up to two
    // small round holes inside its inner radius.
    const int k = 2 + trial % 5, m = 40 + static_cast<int>(u(rng) * 200);
    const double R = 5.0 + 20.0 * u(rng), a = 0.45 * u(rng), phase = 6.3 * u(rng);
    std::vector<double> th(m);
    for (double& t : th) t = 2 * M_PI * u(rng);
    std::sort(th.begin(), th.end());
    std::vector<std::vector<Vector2d>> loops(1);
    for (double t : th) loops[0].push_back(R * (1 + a * std::sin(k * t + phase)) * Vector2d(std::cos(t), std::sin(t)));
    const int holes = trial % 3;
    for (int h = 0; h < holes; ++h) {
      const double hr = 0.15 * R * (1 - a), cx = (h == 0 ? -0.4 : 0.4) * R * (1 - a);
      std::vector<Vector2d> hole;
      const int hm = 8 + static_cast<int>(u(rng) * 20);
      for (int q = hm - 1; q >= 0; --q) {
        const double t = 2 * M_PI * q / hm;
        hole.push_back(Vector2d(cx, 0) + hr * Vector2d(std::cos(t), std::sin(t)));
      }
      loops.push_back(hole);
    }
    const double spacing = 0.05 * R + u(rng) * 0.2 * R;
    expect_region(loops, apps::triangulate_region(loops, spacing), spacing, "trial " + std::to_string(trial));
    if (HasFailure()) break;
  }
}

TEST(RegionTriangulation, DegenerateInputGivesNoTriangleOrACountedFallback) {
  EXPECT_TRUE(apps::triangulate_region({}, 1.0).triangles.empty());
  EXPECT_TRUE(apps::triangulate_region({{{0, 0}, {1, 0}}}, 1.0).triangles.empty());
  // A loop that crosses itself (a bow tie): closed anyway, with the forced steps counted.
  const std::vector<std::vector<Vector2d>> bow{{{0, 0}, {4, 4}, {4, 0}, {0, 4}}};
  const apps::RegionTriangulation r = apps::triangulate_region(bow, 1.0);
  EXPECT_GT(r.forced, 0);
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> used;
  for (const auto& t : r.triangles)
    for (int k = 0; k < 3; ++k) ++used[{t[k], t[(k + 1) % 3]}];
  for (std::uint32_t i = 0; i < 4; ++i) EXPECT_EQ(used[std::make_pair(i, (i + 1) % 4)], 1) << "loop edge " << i;
}

// Planes through a layer of vertices (floats exactly on them: the plane's equation is met to
// rounding), along a face, and past the mesh: no triangle is split where
// the plane runs through vertices, a face in the plane stays with the piece it bounds, and a plane
// that misses leaves the mesh as it was; every result closed and of the cube's volume.
TEST(PlaneCut, PlanesThroughVerticesAlongFacesOrPastTheMeshCutCleanly) {
  // A closed unit cube, its faces split twice into four (vertices at quarter steps).
  const SurfaceMesh box = apps::subdivide(apps::subdivide(test::closed_box(Vec3f::Zero(), Vec3f::Ones())));
  ASSERT_TRUE(apps::is_closed(box));
  ASSERT_NEAR(volume(box), 1.0, 1e-6);
  struct Case {
    const char* what;
    Vec3f point, normal;
    bool split;  // the cube falls into two pieces
  };
  for (const Case& c : {Case{"through the vertices at x = 0.5", {0.5f, 0.3f, 0.7f}, {1, 0, 0}, true},
                        Case{"through the vertices at z = 0.25, normal down", {0.1f, 0.9f, 0.25f}, {0, 0, -1}, true},
                        Case{"along the face x = 0", {0.0f, 0.5f, 0.5f}, {1, 0, 0}, false},
                        Case{"along the face y = 1", {0.2f, 1.0f, 0.5f}, {0, -1, 0}, false},
                        Case{"past the cube", {3.0f, 0.0f, 0.0f}, {1, 1, 0}, false}}) {
    SCOPED_TRACE(c.what);
    std::vector<float> side;
    std::size_t caps_from = 0;
    const SurfaceMesh cut = apps::cut_mesh(box, c.point, c.normal.normalized(), side, &caps_from);
    ASSERT_EQ(side.size(), cut.vertices.size());
    EXPECT_TRUE(apps::is_closed(cut));
    EXPECT_NEAR(volume(cut), 1.0, 1e-6);
    EXPECT_EQ(caps_from, box.triangles.size()) << "a triangle was split although the plane runs through vertices";
    const std::size_t up = static_cast<std::size_t>(std::count(side.begin(), side.end(), 1.0f));
    if (c.split) {
      EXPECT_GT(cut.triangles.size(), caps_from) << "no cap";
      EXPECT_GT(up, 0u);
      EXPECT_LT(up, side.size());
    } else {
      EXPECT_EQ(cut.triangles.size(), box.triangles.size());
      EXPECT_TRUE(up == 0 || up == side.size()) << "the whole cube on one side";
    }
  }
}
