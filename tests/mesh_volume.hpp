#pragma once
// The volume a closed, outward mesh encloses, for the tests that cut, load or build meshes.
#include "hemo/surface.hpp"

namespace hemo::test {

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
