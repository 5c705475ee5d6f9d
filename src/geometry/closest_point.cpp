#include <algorithm>
#include <cmath>

#include "hemo/geometry.hpp"

namespace hemo {
namespace {

template <class S>
using V3 = Eigen::Matrix<S, 3, 1>;

/// Closest point on segment [a, b]; t its parameter.
template <class S>
V3<S> closest_on_segment(const V3<S>& p, const V3<S>& a, const V3<S>& b, S& t) {
  const V3<S> ab = b - a;
  const S l2 = ab.squaredNorm();
  t = l2 > S(0) ? std::clamp((p - a).dot(ab) / l2, S(0), S(1)) : S(0);
  return a + t * ab;
}

template <class S>
ClosestPointT<S> closest_on_edges(const V3<S>& p, const V3<S>& a, const V3<S>& b, const V3<S>& c) {
  S t;
  ClosestPointT<S> best;
  V3<S> q = closest_on_segment(p, a, b, t);
  best = {q, V3<S>(1 - t, t, 0), (p - q).norm()};
  q = closest_on_segment(p, b, c, t);
  if (S d = (p - q).norm(); d < best.distance) best = {q, V3<S>(0, 1 - t, t), d};
  q = closest_on_segment(p, c, a, t);
  if (S d = (p - q).norm(); d < best.distance) best = {q, V3<S>(t, 0, 1 - t), d};
  return best;
}

template <class S>
ClosestPointT<S> closest_point_t(const V3<S>& p, const V3<S>& a, const V3<S>& b, const V3<S>& c) {
  using Vec = V3<S>;
  const Vec ab = b - a, ac = c - a, ap = p - a;
  // A (near-)degenerate triangle: Ericson's region tests divide by its area.
  const S area2 = ab.cross(ac).squaredNorm();
  const S scale = std::max({ab.squaredNorm(), ac.squaredNorm(), (c - b).squaredNorm()});
  const S rel = sizeof(S) == 8 ? S(1e-24) : S(1e-10);
  if (!(area2 > rel * scale * scale)) return closest_on_edges(p, a, b, c);

  const S d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {a, Vec(1, 0, 0), ap.norm()};
  const Vec bp = p - b;
  const S d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {b, Vec(0, 1, 0), bp.norm()};
  const S vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const S v = d1 / (d1 - d3);
    const Vec q = a + v * ab;
    return {q, Vec(1 - v, v, 0), (p - q).norm()};
  }
  const Vec cp = p - c;
  const S d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {c, Vec(0, 0, 1), cp.norm()};
  const S vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const S w = d2 / (d2 - d6);
    const Vec q = a + w * ac;
    return {q, Vec(1 - w, 0, w), (p - q).norm()};
  }
  const S va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const S w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    const Vec q = b + w * (c - b);
    return {q, Vec(0, 1 - w, w), (p - q).norm()};
  }
  const S denom = S(1) / (va + vb + vc);
  const S v = vb * denom, w = vc * denom;
  const Vec q = a + ab * v + ac * w;
  return {q, Vec(1 - v - w, v, w), (p - q).norm()};
}

}  // namespace

ClosestPointT<double> closest_point_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  return closest_point_t<double>(p, a, b, c);
}
ClosestPointT<float> closest_point_on_triangle_f(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c) {
  return closest_point_t<float>(p, a, b, c);
}

Vec3d closest_point_on_segment(const Vec3d& p, const Vec3d& a, const Vec3d& b) {
  double t;
  return closest_on_segment(p, a, b, t);
}

}  // namespace hemo
