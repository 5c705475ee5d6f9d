#include <algorithm>
#include <cmath>

#include "hemo/geometry.hpp"

namespace hemo {
namespace {

/// Closest point on segment [a, b]; t its parameter.
Vec3d closest_on_segment(const Vec3d& p, const Vec3d& a, const Vec3d& b, double& t) {
  const Vec3d ab = b - a;
  const double l2 = ab.squaredNorm();
  t = l2 > 0.0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return a + t * ab;
}

ClosestPoint closest_on_edges(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  double t;
  ClosestPoint best;
  Vec3d q = closest_on_segment(p, a, b, t);
  best = {q, Vec3d(1 - t, t, 0), (p - q).norm()};
  q = closest_on_segment(p, b, c, t);
  if (double d = (p - q).norm(); d < best.distance) best = {q, Vec3d(0, 1 - t, t), d};
  q = closest_on_segment(p, c, a, t);
  if (double d = (p - q).norm(); d < best.distance) best = {q, Vec3d(t, 0, 1 - t), d};
  return best;
}

}  // namespace

ClosestPoint closest_point_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  // A (near-)degenerate triangle: Ericson's region tests divide by its area.
  const double area2 = ab.cross(ac).squaredNorm();
  const double scale = std::max({ab.squaredNorm(), ac.squaredNorm(), (c - b).squaredNorm()});
  if (!(area2 > 1e-24 * scale * scale)) return closest_on_edges(p, a, b, c);

  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {a, Vec3d(1, 0, 0), ap.norm()};
  const Vec3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {b, Vec3d(0, 1, 0), bp.norm()};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    const Vec3d q = a + v * ab;
    return {q, Vec3d(1 - v, v, 0), (p - q).norm()};
  }
  const Vec3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {c, Vec3d(0, 0, 1), cp.norm()};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    const Vec3d q = a + w * ac;
    return {q, Vec3d(1 - w, 0, w), (p - q).norm()};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    const Vec3d q = b + w * (c - b);
    return {q, Vec3d(0, 1 - w, w), (p - q).norm()};
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  const Vec3d q = a + ab * v + ac * w;
  return {q, Vec3d(1 - v - w, v, w), (p - q).norm()};
}

}  // namespace hemo
