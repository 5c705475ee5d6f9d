#pragma once
// Internal: per-triangle data of one detection call and the pair test shared by all detectors.
#include <cmath>
#include <vector>

#include "hemo/collision.hpp"
#include "hemo/geometry.hpp"

namespace hemo::detail {

/// Per-triangle data for one call. The cheap reject is conservative:
///  - static triangle: the particle's path segment cannot come within r of the triangle if both
///    of its ends lie beyond the same one of the five planes bounding the r-neighbourhood of the
///    triangle (its two slab faces, its three edge planes), each pushed out by r;
///  - moving triangle: the end position must lie within r + particle displacement + triangle
///    displacement of the end-state triangle's slab and edge planes.
/// Planes are computed lazily (compute_planes) only for triangles that have particles nearby.
struct PreparedTriangle {
  float nx, ny, nz, nd;              ///< unit normal and offset of the end-state plane
  float ex[3], ey[3], ez[3], ed[3];  ///< inward edge-plane normals and offsets
  float reach;                       ///< moving: r + displacements + margin; static: r + margin
  Vec3f lo, hi;                      ///< swept box grown by r + particle displacement bound + margin
  bool active;                       ///< false: degenerate, or cannot reach any particle this call
  bool moving;                       ///< some vertex moved during the step
  bool planes_ready;
  bool always_test;                  ///< end state (near-)degenerate: no cheap reject
};

struct CallContext {
  double radius, tolerance;
  float max_disp;
  float margin;                ///< float rounding margin of the reject tests (m)
  float float_margin;          ///< single-precision decisions are trusted only this far (m) from r
  std::vector<PreparedTriangle> tris;
  std::size_t skipped_degenerate = 0;
  Aabb reach_bounds;           ///< every particle position of the step lies in here
};

/// The call's scalars (radius, tolerance, displacement bound, margins, reach bounds) without any
/// per-triangle work. particle_bounds: bounds of the positions the grid was built on.
void prepare_call(const ParticlePaths& paths, const Aabb& particle_bounds, const DetectSettings& s,
                  int threads, CallContext& ctx);
/// Box, motion and reach of triangle t for this call; p.active false if it cannot touch any
/// particle position of the step (degenerate, or its grown box misses every position).
inline void prepare_triangle(const TissueSurface& surface, const CallContext& ctx, std::uint32_t t,
                             PreparedTriangle& p);
/// prepare_call + prepare_triangle for every triangle into ctx.tris (parallel over triangles).
void prepare(const TissueSurface& surface, const ParticlePaths& paths, const Aabb& particle_bounds,
             const DetectSettings& s, int threads, CallContext& ctx);
/// Planes of triangle t (idempotent).
void compute_planes(const TissueSurface& surface, const CallContext& ctx, std::uint32_t t, PreparedTriangle& p);
inline void compute_planes(const TissueSurface& surface, CallContext& ctx, std::uint32_t t) {
  compute_planes(surface, ctx, t, ctx.tris[t]);
}

inline void prepare_triangle(const TissueSurface& surface, const CallContext& ctx, std::uint32_t t, PreparedTriangle& p) {
  p.planes_ready = false;
  if (surface.degenerate(t)) {
    p.active = false;
    return;
  }
  const Triangle& f = surface.triangles()[t];
  const Vec3f* V1 = surface.vertices().data();
  const Vec3f* V0 = surface.previous_vertices().data();
  const float r = static_cast<float>(ctx.radius);
  const float grow = r + ctx.max_disp + ctx.margin;
  float tri_disp = 0.0f;
  for (int a = 0; a < 3; ++a) {  // per axis: scalar min/max over the six corners
    const float c0 = V1[f[0]][a], c1 = V1[f[1]][a], c2 = V1[f[2]][a];
    const float q0 = V0[f[0]][a], q1 = V0[f[1]][a], q2 = V0[f[2]][a];
    p.lo[a] = std::min(std::min(std::min(c0, c1), std::min(c2, q0)), std::min(q1, q2)) - grow;
    p.hi[a] = std::max(std::max(std::max(c0, c1), std::max(c2, q0)), std::max(q1, q2)) + grow;
    tri_disp = std::max(tri_disp, std::max(std::max(std::fabs(c0 - q0), std::fabs(c1 - q1)), std::fabs(c2 - q2)));
  }
  p.moving = tri_disp > 0.0f;
  // sqrt(3) * the largest per-axis motion bounds every vertex's displacement.
  p.reach = p.moving ? r + ctx.max_disp + 1.7320509f * tri_disp + ctx.margin : r + ctx.margin;
  const Aabb& pb = ctx.reach_bounds;
  p.active = p.lo.x() <= pb.hi.x() && p.lo.y() <= pb.hi.y() && p.lo.z() <= pb.hi.z() && p.hi.x() >= pb.lo.x() &&
             p.hi.y() >= pb.lo.y() && p.hi.z() >= pb.lo.z();
}

/// Plane coefficients copied out of a PreparedTriangle, so the reject loops keep them in
/// registers (writes to a byte mask may alias any memory, which forbids hoisting loads).
struct Planes {
  float nx, ny, nz, nd, ex0, ey0, ez0, ed0, ex1, ey1, ez1, ed1, ex2, ey2, ez2, ed2, R;
  bool always;
  explicit Planes(const PreparedTriangle& t)
      : nx(t.nx), ny(t.ny), nz(t.nz), nd(t.nd), ex0(t.ex[0]), ey0(t.ey[0]), ez0(t.ez[0]), ed0(t.ed[0]),
        ex1(t.ex[1]), ey1(t.ey[1]), ez1(t.ez[1]), ed1(t.ed[1]), ex2(t.ex[2]), ey2(t.ey[2]), ez2(t.ez[2]),
        ed2(t.ed[2]), R(t.reach), always(t.always_test) {}
};

/// Cheap reject; true = candidate for the exact test.
inline bool may_touch_moving(const Planes& t, float x, float y, float z) {
  const float d = t.nx * x + t.ny * y + t.nz * z - t.nd;
  const bool ok = (std::fabs(d) <= t.R) & ((t.ex0 * x + t.ey0 * y + t.ez0 * z - t.ed0) >= -t.R) &
                  ((t.ex1 * x + t.ey1 * y + t.ez1 * z - t.ed1) >= -t.R) &
                  ((t.ex2 * x + t.ey2 * y + t.ez2 * z - t.ed2) >= -t.R);
  return ok | t.always;
}
inline bool may_touch_static(const Planes& t, float x0, float y0, float z0, float x1, float y1, float z1) {
  // Both ends beyond one of the five planes: the largest of the five "beyond" margins, taken as
  // the smaller over the two ends, must be positive. Written with min/max so it vectorises.
  const float R = t.R;
  const float d0 = t.nx * x0 + t.ny * y0 + t.nz * z0 - t.nd;
  const float d1 = t.nx * x1 + t.ny * y1 + t.nz * z1 - t.nd;
  const float a0 = t.ex0 * x0 + t.ey0 * y0 + t.ez0 * z0 - t.ed0, a1 = t.ex0 * x1 + t.ey0 * y1 + t.ez0 * z1 - t.ed0;
  const float b0 = t.ex1 * x0 + t.ey1 * y0 + t.ez1 * z0 - t.ed1, b1 = t.ex1 * x1 + t.ey1 * y1 + t.ez1 * z1 - t.ed1;
  const float c0 = t.ex2 * x0 + t.ey2 * y0 + t.ez2 * z0 - t.ed2, c1 = t.ex2 * x1 + t.ey2 * y1 + t.ez2 * z1 - t.ed2;
  const float above = std::min(d0, d1) - R;      // > 0: both ends above the slab
  const float below = -std::max(d0, d1) - R;     // > 0: both ends below it
  const float out_a = -std::max(a0, a1) - R;     // > 0: both ends outside edge plane 0
  const float out_b = -std::max(b0, b1) - R;
  const float out_c = -std::max(c0, c1) - R;
  const float beyond = std::max(std::max(above, below), std::max(out_a, std::max(out_b, out_c)));
  return !(beyond > 0.0f) | t.always;
}

/// The exact continuous test for particle s (paths index) and triangle tri. On contact fills c
/// (particle field left for the caller) and returns true.
bool exact_test(const TissueSurface& surface, const ParticlePaths& paths, const CallContext& ctx,
                std::uint32_t s, std::uint32_t tri, const PreparedTriangle& pt, Contact& c, bool& capped);

}  // namespace hemo::detail
