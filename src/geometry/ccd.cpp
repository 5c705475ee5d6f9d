// Point vs moving triangle: earliest time at which their distance reaches r.
//
// d(t) = dist(p(t), T(t)) is Lipschitz in t with constant L = max_i |dp - dv_i| (for fixed
// barycentric coordinates the triangle point moves by sum_i w_i dv_i, and the minimum over
// coordinates of L-Lipschitz functions is L-Lipschitz). On [a, b] with known d(a), d(b) no value
// can be below (d(a) + d(b) - L (b - a)) / 2, which prunes intervals; the remaining ones are
// bisected, left first, down to an interval whose L * width is below the tolerance. This never
// misses a contact (the interval holding it is never pruned), also for the degenerate cases
// (coplanar sliding, edge and vertex touching) that trip root finders of the coplanarity cubic.
// A path that grazes r + tolerance prunes almost nothing, so the search has a cap and then reports
// a contact; for a still triangle the distance is convex in t, and a golden-section search of its
// minimum decides those paths instead (still_triangle_search).
#include <algorithm>
#include <array>
#include <cmath>

#include "hemo/geometry.hpp"

namespace hemo {
namespace {

constexpr int kMaxEvaluations = 2000;
constexpr int kStillEvaluations = 64;
// Golden-section steps of still_triangle_search (each shrinks the bracket by 0.618: 200 reach a
// bracket of 1e-42 of the step, beyond any L / tolerance met).
constexpr int kGoldenSteps = 200;

struct Motion {
  Vec3d p0, dp, a0, da, b0, db, c0, dc;
  double distance(double t, ClosestPoint* out = nullptr) const {
    const ClosestPoint cp = closest_point_on_triangle(p0 + t * dp, a0 + t * da, b0 + t * db, c0 + t * dc);
    if (out) *out = cp;
    return cp.distance;
  }
};

void finish(const Motion& m, MovingContact& c) {
  ClosestPoint cp;
  m.distance(c.time, &cp);
  c.bary = cp.bary;
  const Vec3d diff = (m.p0 + c.time * m.dp) - cp.point;
  const double n = diff.norm();
  c.direction = n > 0 ? Vec3d(diff / n) : Vec3d::Zero();
}

/// A still triangle (da = db = dc = 0, dp != 0, d(0) > thr): the distance from a point on a
/// straight path to a fixed triangle (a convex set) is convex in t, so a golden-section search
/// brackets its minimum; the search stops once L times the bracket is below tolerance / 2, where
/// the smallest value seen, d(m), bounds the minimum from below by d(m) - L * width: above thr it
/// proves every d(t) > r + tolerance / 2. A contact's earliest time is then bisected on [0, m],
/// where d falls (convex, above thr at 0, at most thr at m), to a time with d <= thr. ~25
/// evaluations for a step of a few millimetres, where the Lipschitz search of a path grazing the
/// threshold (blood sliding down a wall, a hair beyond r) ran to its cap.
void still_triangle_search(const Motion& m, double L, double thr, double tolerance, MovingContact& c) {
  constexpr double kInvPhi = 0.6180339887498949;
  double lo = 0.0, hi = 1.0;
  double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
  double f1 = m.distance(x1), f2 = m.distance(x2);
  c.evaluations += 2;
  int iterations = 0;
  while ((hi - lo) * L > 0.5 * tolerance && std::min(f1, f2) > thr && ++iterations <= kGoldenSteps) {
    if (f1 <= f2) {  // a minimizer lies in [lo, x2]
      hi = x2, x2 = x1, f2 = f1;
      x1 = hi - kInvPhi * (hi - lo);
      f1 = m.distance(x1);
    } else {         // ... in [x1, hi]
      lo = x1, x1 = x2, f1 = f2;
      x2 = lo + kInvPhi * (hi - lo);
      f2 = m.distance(x2);
    }
    ++c.evaluations;
  }
  const double best = std::min(f1, f2), at = f1 <= f2 ? x1 : x2;
  c.hit = false;
  c.capped = false;
  if (best > thr) {
    // Decided clear unless the iteration cap came first (L / tolerance beyond ~1e40): then report.
    if (iterations <= kGoldenSteps) return;
    c.capped = true;
    c.hit = true;
    c.time = lo;
    finish(m, c);
    return;
  }
  double a = 0.0, b = at;  // d(a) > thr >= d(b)
  while ((b - a) * L > tolerance && c.evaluations < kMaxEvaluations + kStillEvaluations) {
    const double mid = 0.5 * (a + b);
    (m.distance(mid) <= thr ? b : a) = mid;
    ++c.evaluations;
  }
  c.hit = true;
  c.time = b;
  finish(m, c);
}

}  // namespace

MovingContact moving_point_triangle(const Vec3d& p0, const Vec3d& p1, const Vec3d& a0,
                                    const Vec3d& b0, const Vec3d& c0, const Vec3d& a1,
                                    const Vec3d& b1, const Vec3d& c1, double r, double tolerance) {
  const Motion m{p0, p1 - p0, a0, a1 - a0, b0, b1 - b0, c0, c1 - c0};
  MovingContact c;
  const double thr = r + tolerance, prune = r + 0.5 * tolerance;
  const double d0 = m.distance(0.0);
  c.evaluations = 1;
  if (d0 <= thr) {
    c.hit = true;
    c.time = 0.0;
    finish(m, c);
    return c;
  }
  const double d1 = m.distance(1.0);
  c.evaluations = 2;
  const double L = std::max({(m.dp - m.da).norm(), (m.dp - m.db).norm(), (m.dp - m.dc).norm()});
  if (L == 0.0) return c;  // no relative motion: d is constant, and d(0) > thr
  // A still triangle's bisection that has not decided within kStillEvaluations goes over to the
  // convex search (below), which decides every case; a moving one's runs to the cap.
  const bool still = m.da == Vec3d::Zero() && m.db == Vec3d::Zero() && m.dc == Vec3d::Zero();
  const int cap = still ? kStillEvaluations : kMaxEvaluations;

  struct Interval {
    double a, b, da, db;
  };
  std::array<Interval, 128> stack;
  int top = 0;
  stack[top++] = {0.0, 1.0, d0, d1};
  while (top > 0) {
    const Interval iv = stack[--top];
    // Pruned against r + tolerance / 2: an interval that survives down to L * width <= tolerance
    // then has min(d(a), d(b)) <= r + tolerance / 2 + L * width / 2 <= r + tolerance, so what it
    // reports lies within the promised tolerance (pruning against r + tolerance allowed 1.5x).
    if (0.5 * (iv.da + iv.db - L * (iv.b - iv.a)) > prune) continue;
    if ((iv.b - iv.a) * L <= tolerance || c.evaluations >= cap || top >= 126) {
      // Cannot exclude a contact in this interval: report it (conservative).
      c.capped = c.evaluations >= cap || top >= 126;
      if (!c.hit || iv.a < c.time) c.time = iv.a;
      c.hit = true;
      break;
    }
    const double mid = 0.5 * (iv.a + iv.b);
    const double dm = m.distance(mid);
    ++c.evaluations;
    if (dm <= thr) {
      // A contact at mid; anything still on the stack lies later. Look for an earlier one.
      c.hit = true;
      c.time = mid;
      top = 0;
      stack[top++] = {iv.a, mid, iv.da, dm};
      continue;
    }
    stack[top++] = {mid, iv.b, dm, iv.db};
    stack[top++] = {iv.a, mid, iv.da, dm};
  }
  if (c.capped && still) {
    // A still triangle: its convexity decides what the bisection could not.
    still_triangle_search(m, L, thr, tolerance, c);
    return c;
  }
  if (c.hit) finish(m, c);
  return c;
}

}  // namespace hemo
