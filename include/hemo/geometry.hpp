#pragma once
/// Exact geometric primitives of the narrow phase, in double precision.
#include "hemo/types.hpp"

namespace hemo {

/// Closest point on triangle (a, b, c) to p, with its barycentric coordinates (wa, wb, wc).
/// Robust for degenerate triangles (zero area, repeated vertices): then the closest point on
/// the three edges. Ericson, Real-Time Collision Detection (2005), sec. 5.1.5.
template <class S>
struct ClosestPointT {
  Eigen::Matrix<S, 3, 1> point;
  Eigen::Matrix<S, 3, 1> bary;
  S distance;
};
using ClosestPoint = ClosestPointT<double>;
ClosestPointT<double> closest_point_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);
/// Single-precision version, for fast decisions away from the contact threshold.
ClosestPointT<float> closest_point_on_triangle_f(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c);
/// Closest point to p on the segment [a, b] (a itself if a == b).
Vec3d closest_point_on_segment(const Vec3d& p, const Vec3d& a, const Vec3d& b);

/// A point moving linearly from p0 to p1 and a triangle whose vertices move linearly from
/// (a0, b0, c0) to (a1, b1, c1) during t in [0, 1]. Contact when their distance falls to r or
/// below at some t (r = 0: they touch). Conservative: never misses a contact; may report one
/// whose true minimum distance exceeds r by at most `tolerance` (absolute, m).
struct MovingContact {
  bool hit = false;
  double time = 0.0;        ///< earliest t found with distance <= r (+ tolerance)
  Vec3d bary{1, 0, 0};      ///< barycentric coordinates of the triangle point at `time`
  Vec3d direction{0, 0, 0}; ///< unit vector from that triangle point to the particle at `time` (0 if touching)
  int evaluations = 0;      ///< distance evaluations used
  bool capped = false;      ///< the evaluation cap was reached; reported as a contact (a moving
                            ///< triangle only: a still one's convex search decides every case)
};
MovingContact moving_point_triangle(const Vec3d& p0, const Vec3d& p1, const Vec3d& a0,
                                    const Vec3d& b0, const Vec3d& c0, const Vec3d& a1,
                                    const Vec3d& b1, const Vec3d& c1, double r, double tolerance);

}  // namespace hemo
