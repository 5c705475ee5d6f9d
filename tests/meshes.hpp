#pragma once
// Meshes for the tests: a closed box, and the volume a closed, outward mesh encloses.
#include "hemo/surface.hpp"

namespace hemo::test {

/// The 12 triangles of the closed box [lo, hi], outward.
inline SurfaceMesh closed_box(const Vec3f& lo, const Vec3f& hi) {
  SurfaceMesh m;
  for (int k = 0; k < 8; ++k) m.vertices.push_back(Vec3f(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(), k & 4 ? hi.z() : lo.z()));
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    m.triangles.push_back({std::uint32_t(f[0]), std::uint32_t(f[1]), std::uint32_t(f[2])});
    m.triangles.push_back({std::uint32_t(f[0]), std::uint32_t(f[2]), std::uint32_t(f[3])});
  }
  return m;
}

/// Triangle t's share of the volume its mesh encloses (the signed tetrahedron to the origin).
inline double volume_of(const SurfaceMesh& m, const Triangle& t) {
  return m.vertices[t[0]].cast<double>().dot(m.vertices[t[1]].cast<double>().cross(m.vertices[t[2]].cast<double>())) / 6.0;
}
/// Volume enclosed by a closed, outward mesh.
inline double volume(const SurfaceMesh& m) {
  double v = 0.0;
  for (const Triangle& t : m.triangles) v += volume_of(m, t);
  return v;
}

}  // namespace hemo::test
