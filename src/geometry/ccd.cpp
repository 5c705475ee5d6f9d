// Point vs moving triangle: earliest time at which their distance reaches r.
//
// d(t) = dist(p(t), T(t)) is Lipschitz in t with constant L = max_i |dp - dv_i| (for fixed
// barycentric coordinates the triangle point moves by sum_i w_i dv_i, and the minimum over
// coordinates of L-Lipschitz functions is L-Lipschitz). On [a, b] with known d(a), d(b) no value
// can be below (d(a) + d(b) - L (b - a)) / 2, which prunes intervals; the remaining ones are
// bisected, left first, down to an interval whose L * width is below the tolerance. This never
// misses a contact (the interval holding it is never pruned), also for the degenerate cases
// (coplanar sliding, edge and vertex touching) that trip root finders of the coplanarity cubic.
#include <algorithm>
#include <array>
#include <cmath>

#include "hemo/geometry.hpp"

namespace hemo {
namespace {

constexpr int kMaxEvaluations = 2000;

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
    if ((iv.b - iv.a) * L <= tolerance || c.evaluations >= kMaxEvaluations || top >= 126) {
      // Cannot exclude a contact in this interval: report it (conservative).
      c.capped = c.evaluations >= kMaxEvaluations || top >= 126;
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
  if (c.hit) finish(m, c);
  return c;
}

}  // namespace hemo
