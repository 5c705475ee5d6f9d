#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "hemo/geometry.hpp"

using namespace hemo;

namespace {

/// Brute-force closest distance by dense barycentric sampling (an upper bound close to the truth).
double sampled_distance(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  double best = 1e300;
  const int n = 200;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; i + j <= n; ++j) {
      const double u = double(i) / n, v = double(j) / n;
      best = std::min(best, (p - (a + u * (b - a) + v * (c - a))).norm());
    }
  return best;
}

}  // namespace

TEST(ClosestPoint, MatchesSamplingAndBarycentricsReproduceThePoint) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int t = 0; t < 300; ++t) {
    const Vec3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    const Vec3d p(2 * u(rng), 2 * u(rng), 2 * u(rng));
    const ClosestPoint cp = closest_point_on_triangle(p, a, b, c);
    const double s = sampled_distance(p, a, b, c);
    EXPECT_LE(cp.distance, s + 1e-12);
    EXPECT_GE(cp.distance, s - 0.02);
    EXPECT_NEAR(cp.bary.sum(), 1.0, 1e-12);
    EXPECT_TRUE((cp.bary.array() >= -1e-12).all());
    EXPECT_LT((cp.bary[0] * a + cp.bary[1] * b + cp.bary[2] * c - cp.point).norm(), 1e-12);
  }
}

TEST(ClosestPoint, DegenerateTrianglesGiveFiniteEdgeDistances) {
  const Vec3d a(0, 0, 0), b(1, 0, 0);
  // Collinear, repeated vertex, all three equal.
  const ClosestPoint c1 = closest_point_on_triangle(Vec3d(0.5, 1, 0), a, b, Vec3d(2, 0, 0));
  EXPECT_NEAR(c1.distance, 1.0, 1e-12);
  const ClosestPoint c2 = closest_point_on_triangle(Vec3d(0.5, 0, 2), a, b, b);
  EXPECT_NEAR(c2.distance, 2.0, 1e-12);
  const ClosestPoint c3 = closest_point_on_triangle(Vec3d(0, 3, 4), a, a, a);
  EXPECT_NEAR(c3.distance, 5.0, 1e-12);
  for (const auto& c : {c1, c2, c3}) EXPECT_TRUE(c.point.allFinite() && c.bary.allFinite());
}

TEST(MovingPointTriangle, FastParticleCannotTunnel) {
  const Vec3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  // From 1 m above to 1 m below in one step, radius 1 mm.
  const MovingContact m = moving_point_triangle(Vec3d(0.2, 0.2, 1), Vec3d(0.2, 0.2, -1), a, b, c, a, b, c, 1e-3, 1e-9);
  ASSERT_TRUE(m.hit);
  EXPECT_NEAR(m.time, 0.5 - 0.5e-3, 1e-6);  // first within r at z = r
  EXPECT_NEAR(m.direction.z(), 1.0, 1e-6);
  // Same path beside the triangle: no contact.
  EXPECT_FALSE(moving_point_triangle(Vec3d(1.2, 1.2, 1), Vec3d(1.2, 1.2, -1), a, b, c, a, b, c, 1e-3, 1e-9).hit);
}

TEST(MovingPointTriangle, MovingTriangleSweepsOverAStillPoint) {
  const Vec3d p(0.25, 0.25, 0.0);
  const Vec3d a0(0, 0, -1), b0(1, 0, -1), c0(0, 1, -1), a1(0, 0, 1), b1(1, 0, 1), c1(0, 1, 1);
  const MovingContact m = moving_point_triangle(p, p, a0, b0, c0, a1, b1, c1, 0.0, 1e-9);
  ASSERT_TRUE(m.hit);
  EXPECT_NEAR(m.time, 0.5, 1e-6);
  // Both end states are far, only the continuous test sees it.
  EXPECT_GT(closest_point_on_triangle(p, a1, b1, c1).distance, 0.9);
}

TEST(MovingPointTriangle, ExactlyAtRadiusIsAContact) {
  const Vec3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  const Vec3d p(0.25, 0.25, 0.5);
  EXPECT_TRUE(moving_point_triangle(p, p, a, b, c, a, b, c, 0.5, 0.0).hit);
  EXPECT_FALSE(moving_point_triangle(p, p, a, b, c, a, b, c, 0.4999, 0.0).hit);
}

// Blood sliding down a still wall a hair beyond r: the path crosses from beyond an edge onto the
// face while drifting away from it, so its closest approach lies within a few tolerances of
// r + tolerance. The Lipschitz bisection cannot prune near such a minimum and ran to its cap,
// reporting a contact; the still triangle's convex search decides them. Checked against dense
// sampling of the path: a contact has d(time) <= r + tolerance and nothing within r before it;
// no contact means no sample within r.
TEST(MovingPointTriangle, GrazingAStillTriangleIsDecidedWithoutTheCap) {
  // Recorded in the still-liver pour of `bench realtime`: the tray's walls.
  struct Case {
    Vec3d p0, p1, a, b, c;
  };
  std::vector<Case> cases = {
      {{0.0273411032, 0.20541881, 0.176192477}, {0.0273670088, 0.205418319, 0.174688682},
       {0.0101648131, 0.206418723, 0.155845851}, {0.0299757011, 0.206418723, 0.175309956},
       {0.0101648131, 0.206418723, 0.175309956}},
      {{0.0884084031, 0.13975054, 0.0884073526}, {0.0884072781, 0.139763221, 0.085936442},
       {0.0894083753, 0.130232215, 0.0779894292}, {0.0894083753, 0.149278849, 0.0974535346},
       {0.0894083753, 0.149278849, 0.0779894292}},
      {{0.0884083733, 0.166336909, 0.097980924}, {0.08840812, 0.166480407, 0.0967615619},
       {0.0894083753, 0.149278834, 0.0779894292}, {0.0894083753, 0.149278834, 0.0974535346},
       {0.0894083753, 0.168325469, 0.0974535346}}};
  const double r = 0.001, tol = 1e-4 * r;
  // Synthetic ones: a 2 cm triangle in z = 0, the path from 0.6 mm beyond its long edge to 1.5 mm
  // inside, rising by ~1 micrometre; at the crossing its height lies within +-0.6 tol of r + tol.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Vec3d A(0, 0, 0), B(0.02, 0, 0), C(0, 0.02, 0);
  const Vec3d in = Vec3d(-1, -1, 0).normalized(), along = Vec3d(1, -1, 0).normalized();
  for (int k = 0; k < 40; ++k) {
    const Vec3d edge_point = B + (0.2 + 0.6 * u(rng)) * (C - B);
    const double rise = (0.5 + u(rng)) * 1e-6, t_cross = 0.6 / 2.1;
    const double z_cross = r + tol * (1.0 + 0.6 * (2.0 * u(rng) - 1.0));
    const Vec3d slide = (0.3e-3 * (2.0 * u(rng) - 1.0)) * along;
    const Vec3d p0 = edge_point - 0.6e-3 * in + Vec3d(0, 0, z_cross - t_cross * rise);
    const Vec3d p1 = edge_point + 1.5e-3 * in + slide + Vec3d(0, 0, z_cross + (1.0 - t_cross) * rise);
    cases.push_back({p0, p1, A, B, C});
  }
  int hits = 0, clears = 0;
  for (const Case& q : cases) {
    const MovingContact m = moving_point_triangle(q.p0, q.p1, q.a, q.b, q.c, q.a, q.b, q.c, r, tol);
    EXPECT_FALSE(m.capped);
    EXPECT_LT(m.evaluations, 200);
    const int n = 20000;
    double first_within_r = 2.0;
    for (int i = 0; i <= n && first_within_r > 1.0; ++i) {
      const double t = double(i) / n;
      if (closest_point_on_triangle(q.p0 + t * (q.p1 - q.p0), q.a, q.b, q.c).distance <= r) first_within_r = t;
    }
    if (m.hit) {
      ++hits;
      const Vec3d at = q.p0 + m.time * (q.p1 - q.p0);
      EXPECT_LE(closest_point_on_triangle(at, q.a, q.b, q.c).distance, r + tol);
      // No sample within r earlier than the reported time (by more than a sample's spacing).
      if (first_within_r <= 1.0) {
        EXPECT_GE(first_within_r, m.time - 1.0 / n);
      }
    } else {
      ++clears;
      EXPECT_GT(first_within_r, 1.0) << "a sample within r, and no contact reported";
    }
  }
  EXPECT_GT(hits, 5);
  EXPECT_GT(clears, 5);
}

// ---- external ground truth: Wang et al. 2021 CCD benchmark, vertex-face sample queries ----

namespace {

double parse_rational(const std::string& num, const std::string& den) {
  auto parse = [](const std::string& s) {
    __int128 v = 0;
    bool neg = false;
    for (char ch : s) {
      if (ch == '-') neg = true;
      else if (ch >= '0' && ch <= '9') v = v * 10 + (ch - '0');
    }
    return neg ? -v : v;
  };
  const __int128 n = parse(num), d = parse(den);
  // Denominators are powers of two here, so n / d is exact in long double arithmetic.
  int shift = 0;
  __int128 dd = d;
  while (dd > 1 && (dd & 1) == 0) { dd >>= 1; ++shift; }
  if (dd == 1) return static_cast<double>(std::ldexp(static_cast<long double>(n), -shift));
  return static_cast<double>(static_cast<long double>(n) / static_cast<long double>(d));
}

}  // namespace

TEST(MovingPointTriangle, NoFalseNegativeOnTheExternalCcdBenchmark) {
  const std::filesystem::path dir = std::filesystem::path(HEMO_DATA_DIR) / "ccd" / "vertex-face";
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  std::size_t queries = 0, positives = 0, false_negatives = 0, false_positives = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    std::ifstream f(entry.path());
    std::string line;
    std::vector<Vec3d> rows;
    std::vector<int> truth;
    while (std::getline(f, line)) {
      std::stringstream ss(line);
      std::string tok[7];
      for (auto& t : tok) std::getline(ss, t, ',');
      rows.emplace_back(parse_rational(tok[0], tok[1]), parse_rational(tok[2], tok[3]), parse_rational(tok[4], tok[5]));
      truth.push_back(std::stoi(tok[6]));
      if (rows.size() == 8) {
        // v(t0), f0..2(t0), v(t1), f0..2(t1)
        const MovingContact m = moving_point_triangle(rows[0], rows[4], rows[1], rows[2], rows[3], rows[5],
                                                      rows[6], rows[7], 0.0, 1e-12);
        const bool expected = truth[0] == 1;
        ++queries;
        positives += expected;
        false_negatives += expected && !m.hit;
        false_positives += !expected && m.hit;
        if (expected && !m.hit) ADD_FAILURE() << "missed query " << queries << " in " << entry.path().filename();
        rows.clear();
        truth.clear();
      }
    }
  }
  EXPECT_GE(queries, 3000u);
  EXPECT_EQ(false_negatives, 0u);
  std::cout << "[ ccd ] " << queries << " vertex-face queries, " << positives << " positive, "
            << false_negatives << " false negatives, " << false_positives << " false positives\n";
  RecordProperty("ccd_false_positives", static_cast<int>(false_positives));
}
