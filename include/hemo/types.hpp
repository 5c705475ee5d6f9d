#pragma once
/// Basic value types shared by every Hemo module. Units are SI (m, s, kg) unless a function says
/// otherwise; meshes may come in millimetres and are scaled on load (see MeshLoadOptions).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>

namespace hemo {

using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;
using Vec3i = Eigen::Vector3i;

/// Axis-aligned box [lo, hi] (unit: m).
struct Aabb {
  Vec3f lo{Vec3f::Constant(std::numeric_limits<float>::max())};
  Vec3f hi{Vec3f::Constant(-std::numeric_limits<float>::max())};
  void extend(const Vec3f& p) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  bool empty() const { return (lo.array() > hi.array()).any(); }
  bool contains(const Vec3f& p) const {
    return (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
  }
};

}  // namespace hemo
