#pragma once
// Internal: per-triangle data of one detection call and the pair test shared by all detectors.
#include <cmath>
#include <limits>
#include <vector>

#include "hemo/collision.hpp"
#include "hemo/geometry.hpp"
#include "simd.hpp"

namespace hemo::detail {

/// The end-state planes and edges of a triangle: what compute_planes derives from its corners at
/// the end of the step alone (so a still surface's can be kept across calls).
struct PlaneData {
  float nx, ny, nz, nd;              ///< unit normal and offset of the end-state plane
  float ex[3], ey[3], ez[3], ed[3];  ///< inward edge-plane normals and offsets
  float inv_alt[3];                  ///< 1 / the distance of the vertex opposite edge k from edge k
  float vx[3], vy[3], vz[3];         ///< end-state vertices (edge k runs from vertex k to k + 1)
  float inv_len2[3];                 ///< 1 / squared length of edge k
  bool always_test;                  ///< end state (near-)degenerate: no cheap reject
};

/// compute_planes' plane data in single precision, if the triangle is well shaped enough
/// (smallest angle above ~0.6 degrees); `scale` = its longest squared edge, for float_planes_ok.
/// False (d untouched) otherwise.
bool float_plane_data(const Vec3f* V1, PlaneData& d, float& scale);
/// Whether float_plane_data's planes (error ~1.2e-5 of the longest edge) lie well inside a
/// triangle's reject margin.
inline bool float_planes_ok(float scale, float margin) { return 4e-10f * scale < 0.0625f * margin * margin; }
/// The same in double precision: any shape (always_test set where the normal is lost).
void double_plane_data(const Vec3f* V1, PlaneData& d);

/// Per-triangle data for one call. The cheap reject is conservative:
///  - static triangle: the particle's path segment cannot come within r of the triangle if both
///    of its ends lie beyond the same one of the five planes bounding the r-neighbourhood of the
///    triangle (its two slab faces, its three edge planes), each pushed out by r;
///  - moving triangle: the end position must lie within r + particle displacement + triangle
///    displacement of the end-state triangle's slab and edge planes.
/// Planes are computed lazily (compute_planes) only for triangles that have particles nearby.
struct PreparedTriangle : PlaneData {
  float dvx[3], dvy[3], dvz[3];      ///< moving: each vertex's displacement over the step
  float reach;                       ///< moving: r + displacements + margin; static: r + margin
  float reach_base;                  ///< moving: r + the largest vertex displacement + margin
  Vec3f lo, hi;                      ///< swept box grown by r + particle displacement bound + margin
  float margin;                      ///< float rounding margin of its reject tests (m)
  float delta;                       ///< its single-precision decisions are trusted this far (m) from r
  bool active;                       ///< false: degenerate, or cannot reach any particle this call
  bool moving;                       ///< some vertex moved during the step
  bool planes_ready;
};

struct CallContext {
  double radius, tolerance;
  float max_disp;              ///< infinite where computed from paths that are not all finite
  float margin;                ///< reject margin (below) for the largest coordinates of the step
  /// Float rounding margin of the reject tests and the distance within which single-precision
  /// decisions are not trusted, for positions of magnitude up to `extent` (m).
  void margins(float extent, float& reject_margin, float& decision_delta) const {
    const float r = static_cast<float>(radius);
    reject_margin = 1e-5f * (extent + r) + 1e-4f * (r + max_disp) + 2.0f * static_cast<float>(tolerance);
    decision_delta = 64.0f * std::numeric_limits<float>::epsilon() * (extent + r + max_disp);
  }
  std::vector<PreparedTriangle> tris;
  std::size_t skipped_degenerate = 0;
  Aabb reach_bounds;           ///< every particle position of the step lies in here
};

/// |end - start|^2 of sorted particle i's path (the displacement bound's term).
inline float squared_displacement(const ParticlePaths& p, std::size_t i) {
  const float dx = p.x1[i] - p.x0[i], dy = p.y1[i] - p.y0[i], dz = p.z1[i] - p.z0[i];
  return dx * dx + dy * dy + dz * dz;
}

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
void compute_planes(const TissueSurface& surface, std::uint32_t t, PreparedTriangle& p);
/// The same from the triangle's corners at the end (c1) and the start (c0) of the step.
void compute_planes(const Vec3f* c1, const Vec3f* c0, PreparedTriangle& p);
inline void compute_planes(const TissueSurface& surface, CallContext& ctx, std::uint32_t t) {
  compute_planes(surface, t, ctx.tris[t]);
}

/// Triangle t's corners at the end (c1) and the start (c0) of the step.
inline void triangle_corners(const TissueSurface& surface, std::uint32_t t, Vec3f (&c1)[3], Vec3f (&c0)[3]) {
  const Triangle& f = surface.triangles()[t];
  const auto V1 = surface.vertices();
  const auto V0 = surface.previous_vertices();
  for (int k = 0; k < 3; ++k) c1[k] = V1[f[k]], c0[k] = V0[f[k]];
}

/// prepare_triangle from the triangle's corners at the end (c1) and start (c0) of the step, as
/// the surface holds them; c0 is read only if the surface moved.
inline void prepare_triangle(const TissueSurface& surface, const CallContext& ctx, std::uint32_t t, const Vec3f* c1,
                             const Vec3f* c0, PreparedTriangle& p) {
  p.planes_ready = false;
  if (surface.degenerate(t)) {
    p.active = false;
    return;
  }
  const float r = static_cast<float>(ctx.radius);
  float tri_disp = 0.0f, extent = 0.0f;
  if (surface.still()) {  // the three corners only; no motion
    for (int a = 0; a < 3; ++a) {
      const float e0 = c1[0][a], e1 = c1[1][a], e2 = c1[2][a];
      p.lo[a] = std::min(std::min(e0, e1), e2);
      p.hi[a] = std::max(std::max(e0, e1), e2);
      extent = std::max(extent, std::max(std::fabs(p.lo[a]), std::fabs(p.hi[a])));
    }
  } else {
    for (int a = 0; a < 3; ++a) {  // per axis: scalar min/max over the six corners
      const float e0 = c1[0][a], e1 = c1[1][a], e2 = c1[2][a];
      const float q0 = c0[0][a], q1 = c0[1][a], q2 = c0[2][a];
      p.lo[a] = std::min(std::min(std::min(e0, e1), std::min(e2, q0)), std::min(q1, q2));
      p.hi[a] = std::max(std::max(std::max(e0, e1), std::max(e2, q0)), std::max(q1, q2));
      extent = std::max(extent, std::max(std::fabs(p.lo[a]), std::fabs(p.hi[a])));
      tri_disp = std::max(tri_disp, std::max(std::max(std::fabs(e0 - q0), std::fabs(e1 - q1)), std::fabs(e2 - q2)));
    }
  }
  // Rounding margins from the size of the coordinates here, not of the whole scene: every
  // position that can touch this triangle lies within r + the displacement bounds of its box.
  ctx.margins(extent + r + ctx.max_disp + 1.7320509f * tri_disp, p.margin, p.delta);
  const float grow = r + ctx.max_disp + p.margin;
  p.lo -= Vec3f::Constant(grow);
  p.hi += Vec3f::Constant(grow);
  p.moving = tri_disp > 0.0f;
  // sqrt(3) * the largest per-axis motion bounds every vertex's displacement.
  p.reach = p.moving ? r + ctx.max_disp + 1.7320509f * tri_disp + p.margin : r + p.margin;
  p.reach_base = r + p.margin;  // compute_planes adds the largest vertex displacement
  const Aabb& pb = ctx.reach_bounds;
  p.active = p.lo.x() <= pb.hi.x() && p.lo.y() <= pb.hi.y() && p.lo.z() <= pb.hi.z() && p.hi.x() >= pb.lo.x() &&
             p.hi.y() >= pb.lo.y() && p.hi.z() >= pb.lo.z();
}

inline void prepare_triangle(const TissueSurface& surface, const CallContext& ctx, std::uint32_t t, PreparedTriangle& p) {
  Vec3f c1[3], c0[3];
  triangle_corners(surface, t, c1, c0);
  prepare_triangle(surface, ctx, t, c1, c0, p);
}

/// Plane coefficients copied out of a PreparedTriangle: the rejects below broadcast them once per
/// triangle and keep them in registers over its particle runs.
struct Planes {
  float nx, ny, nz, nd, ex0, ey0, ez0, ed0, ex1, ey1, ez1, ed1, ex2, ey2, ez2, ed2, R, R0;
  bool always;
  explicit Planes(const PreparedTriangle& t)
      : nx(t.nx), ny(t.ny), nz(t.nz), nd(t.nd), ex0(t.ex[0]), ey0(t.ey[0]), ez0(t.ez[0]), ed0(t.ed[0]),
        ex1(t.ex[1]), ey1(t.ey[1]), ez1(t.ez[1]), ed1(t.ed[1]), ex2(t.ex[2]), ey2(t.ey[2]), ez2(t.ez[2]),
        ed2(t.ed[2]), R(t.reach), R0(t.moving ? t.reach_base : t.reach), always(t.always_test) {}
};

/// Eight particles' start and end positions, one lane each.
struct Lanes {
  simd::f8 x0, y0, z0, x1, y1, z1;
};
/// Signed distances of the lanes' start (0) and end (1) positions from a triangle's plane (sd)
/// and its three inward edge planes (e[k]): computed once by the reject, reused by the closest
/// point of classify_static8.
struct PlaneDistances {
  simd::f8 sd0, sd1, e0[3], e1[3];
};
/// The cheap rejects on eight particles at once: bit k set = lane k is a candidate for the exact
/// test. Static triangle: rejected when both ends lie beyond the same one of the five planes
/// (slab faces, edge planes) pushed out by R, i.e. the largest of the five "beyond" margins, each
/// the smaller over the two ends, is positive. Fills pd (unless the triangle is always tested).
inline unsigned may_touch_static8(const Planes& t, const Lanes& p, PlaneDistances& pd) {
  using namespace simd;
  if (t.always) {
    pd = PlaneDistances{};
    return 0xffu;
  }
  auto plane = [&](float a, float b, float c, float d, const f8& x, const f8& y, const f8& z) {
    return a * x + b * y + c * z - d;
  };
  const f8 d0 = plane(t.nx, t.ny, t.nz, t.nd, p.x0, p.y0, p.z0), d1 = plane(t.nx, t.ny, t.nz, t.nd, p.x1, p.y1, p.z1);
  const f8 a0 = plane(t.ex0, t.ey0, t.ez0, t.ed0, p.x0, p.y0, p.z0), a1 = plane(t.ex0, t.ey0, t.ez0, t.ed0, p.x1, p.y1, p.z1);
  const f8 b0 = plane(t.ex1, t.ey1, t.ez1, t.ed1, p.x0, p.y0, p.z0), b1 = plane(t.ex1, t.ey1, t.ez1, t.ed1, p.x1, p.y1, p.z1);
  const f8 c0 = plane(t.ex2, t.ey2, t.ez2, t.ed2, p.x0, p.y0, p.z0), c1 = plane(t.ex2, t.ey2, t.ez2, t.ed2, p.x1, p.y1, p.z1);
  pd = {d0, d1, {a0, b0, c0}, {a1, b1, c1}};
  const f8 R = splat(t.R);
  const f8 above = vmin(d0, d1) - R, below = -vmax(d0, d1) - R;
  const f8 out_a = -vmax(a0, a1) - R, out_b = -vmax(b0, b1) - R, out_c = -vmax(c0, c1) - R;
  const f8 beyond = vmax(vmax(above, below), vmax(out_a, vmax(out_b, out_c)));
  return ~mask(beyond > 0.0f) & 0xffu;
}
/// Moving triangle: the end position must lie within R of the end-state slab and edge planes,
/// R = r + the particle's own displacement + the largest vertex displacement (+ margin), at most
/// the triangle's reach for the step's displacement bound. (Within r of the triangle at time t,
/// the point is within r + (1 - t) (|p1 - p0| + max_k |v_k1 - v_k0|) of it at the end: every
/// point of the triangle moves by a convex combination of its vertices' displacements.) Fills
/// the end's plane distances pd.sd1, pd.e1 (unless the triangle is always tested).
inline unsigned may_touch_moving8(const Planes& t, const Lanes& p, PlaneDistances& pd) {
  using namespace simd;
  if (t.always) {
    pd = PlaneDistances{};
    return 0xffu;
  }
  const f8 dx = p.x1 - p.x0, dy = p.y1 - p.y0, dz = p.z1 - p.z0;
  const f8 R = vmin(splat(t.R), t.R0 + vsqrt(dx * dx + dy * dy + dz * dz)), mR = -R;
  const f8 d = t.nx * p.x1 + t.ny * p.y1 + t.nz * p.z1 - t.nd;
  const f8 a = t.ex0 * p.x1 + t.ey0 * p.y1 + t.ez0 * p.z1 - t.ed0;
  const f8 b = t.ex1 * p.x1 + t.ey1 * p.y1 + t.ez1 * p.z1 - t.ed1;
  const f8 c = t.ex2 * p.x1 + t.ey2 * p.y1 + t.ez2 * p.z1 - t.ed2;
  pd.sd1 = d, pd.e1[0] = a, pd.e1[1] = b, pd.e1[2] = c;
  return mask((vabs(d) <= R) & (a >= mR) & (b >= mR) & (c >= mR));
}

/// Closest points of eight positions on a static, well-shaped triangle.
struct Closest8 {
  simd::f8 dist;            ///< distance
  simd::f8 gx, gy, gz;      ///< position - closest point
  simd::f8 b0, b1, b2;      ///< barycentric weights of the closest point
};

/// Distance from eight points to a static, well-shaped triangle, from their plane distances sd
/// and edge-plane distances e (as the reject computed them): the plane distance over its
/// interior, else the nearest point of the edges whose planes the point lies outside
/// (closest_by_planes, lane-wise). Only the lanes in `lanes` matter: an edge none of them lies
/// outside is not searched. With kRecord, also the closest points' offsets and weights.
template <bool kRecord>
inline simd::f8 distance8(const PreparedTriangle& pt, const simd::f8& x, const simd::f8& y, const simd::f8& z,
                          const simd::f8& sd, const simd::f8 (&e)[3], unsigned lanes, Closest8* rec = nullptr) {
  using namespace simd;
  f8 d2 = splat(3.0e38f), gx{}, gy{}, gz{}, bu{}, bk{};
  for (int k = 0; k < 3; ++k) {
    const auto outside = e[k] < 0.0f;
    if ((mask(outside) & lanes) == 0) continue;
    const int k1 = k == 2 ? 0 : k + 1;
    const float Ex = pt.vx[k1] - pt.vx[k], Ey = pt.vy[k1] - pt.vy[k], Ez = pt.vz[k1] - pt.vz[k];
    const f8 dx = x - pt.vx[k], dy = y - pt.vy[k], dz = z - pt.vz[k];
    const f8 u = vmin(vmax((dx * Ex + dy * Ey + dz * Ez) * pt.inv_len2[k], splat(0.0f)), splat(1.0f));
    const f8 qx = dx - u * Ex, qy = dy - u * Ey, qz = dz - u * Ez;
    const f8 dk = qx * qx + qy * qy + qz * qz;
    const auto better = outside & (dk < d2);
    d2 = better ? dk : d2;
    if constexpr (kRecord) {
      gx = better ? qx : gx;
      gy = better ? qy : gy;
      gz = better ? qz : gz;
      bu = better ? u : bu;
      bk = better ? splat(static_cast<float>(k)) : bk;
    }
  }
  const auto interior = (e[0] >= 0.0f) & (e[1] >= 0.0f) & (e[2] >= 0.0f);
  const f8 dist = interior ? vabs(sd) : vsqrt(d2);
  if constexpr (kRecord) {
    rec->dist = dist;
    rec->gx = interior ? sd * pt.nx : gx;
    rec->gy = interior ? sd * pt.ny : gy;
    rec->gz = interior ? sd * pt.nz : gz;
    // Edge k runs from vertex k (weight 1 - u) to vertex k + 1 (weight u).
    const f8 one_u = 1.0f - bu, zero{};
    const auto k0 = bk == 0.0f, k1 = bk == 1.0f, k2 = bk == 2.0f;
    rec->b0 = interior ? e[1] * pt.inv_alt[1] : (k0 ? one_u : (k2 ? bu : zero));
    rec->b1 = interior ? e[2] * pt.inv_alt[2] : (k1 ? one_u : (k0 ? bu : zero));
    rec->b2 = interior ? e[0] * pt.inv_alt[0] : (k2 ? one_u : (k1 ? bu : zero));
  }
  return dist;
}

/// For a static, well-shaped triangle: among the candidates `cand`, the lanes whose outcome the
/// single-precision distances at both ends decide, the way exact_test decides them:
/// `hit` = the end lies within r - margin and the path did not cross the plane (a contact; `end`
/// holds its closest point); `clear` = no contact (the end is farther than r + the displacement
/// bound, or both ends are clear and the path is too short to dip within r). The rest need
/// exact_test.
inline void classify_static8(const PreparedTriangle& pt, const CallContext& ctx, const Lanes& p,
                             const PlaneDistances& pd, unsigned cand, unsigned& hit, unsigned& clear, Closest8& end) {
  using namespace simd;
  hit = clear = 0;
  if (pt.moving || pt.always_test || cand == 0) return;
  const float delta = pt.delta, r = static_cast<float>(ctx.radius);
  const float thr = r + delta + static_cast<float>(ctx.tolerance), Lm = ctx.max_disp;
  const f8 dv = splat(delta), mdv = -dv, clr = splat(r + delta), th = splat(thr);
  const f8 &sd0 = pd.sd0, &sd1 = pd.sd1;
  const f8 d1 = distance8<true>(pt, p.x1, p.y1, p.z1, sd1, pd.e1, cand, &end);
  const auto no_cross = ((sd0 > dv) & (sd1 > dv)) | ((sd0 < mdv) & (sd1 < mdv));
  hit = mask((d1 < splat(r - delta)) & no_cross) & cand;
  const auto end_clear = d1 > clr;
  clear = mask(end_clear & (d1 - Lm > th)) & cand;
  // Ends clear by less than the displacement bound. The distance from a point moving along a
  // segment to a fixed triangle (a convex set) is convex in time, so it lies above its tangents
  // at both ends, whose slopes are the offsets' projections on the motion: the lower of the two
  // tangents' upper envelope bounds the whole step from below.
  if (const unsigned open = mask(end_clear) & cand & ~clear; open != 0) {
    Closest8 start;
    const f8 d0 = distance8<true>(pt, p.x0, p.y0, p.z0, sd0, pd.e0, open, &start);
    const f8 dx = p.x1 - p.x0, dy = p.y1 - p.y0, dz = p.z1 - p.z0;
    const auto start_clear = d0 > clr;  // both distances positive in the lanes that matter
    const f8 s0 = (start.gx * dx + start.gy * dy + start.gz * dz) / (start_clear ? d0 : splat(1.0f));
    const f8 s1 = (end.gx * dx + end.gy * dy + end.gz * dz) / (end_clear ? d1 : splat(1.0f));
    const auto crossing = (s0 < 0.0f) & (s1 > 0.0f);
    const f8 t = vmin(vmax((d1 - s1 - d0) / (crossing ? s0 - s1 : splat(-1.0f)), splat(0.0f)), splat(1.0f));
    const f8 low = s0 >= 0.0f ? d0 : (s1 <= 0.0f ? d1 : d0 + s0 * t);
    clear |= mask(start_clear & (low > th)) & open;
  }
}

/// For a moving, well-shaped triangle: among the candidates `cand`, those exact_test's first
/// reject clears, decided the same way in SIMD: the distance between the point and the moving
/// triangle is L-Lipschitz in time, L = max_k |(p1 - p0) - (v_k1 - v_k0)| (every point of the
/// triangle moves by a convex combination of its vertices' displacements), so an end farther
/// than r + L (+ delta, tolerance) was never within r. pd: the end's plane distances.
inline unsigned clear_moving8(const PreparedTriangle& pt, const CallContext& ctx, const Lanes& p,
                              const PlaneDistances& pd, unsigned cand) {
  using namespace simd;
  if (!pt.moving || pt.always_test || cand == 0) return 0;
  const f8 d1 = distance8<false>(pt, p.x1, p.y1, p.z1, pd.sd1, pd.e1, cand);
  const f8 dx = p.x1 - p.x0, dy = p.y1 - p.y0, dz = p.z1 - p.z0;
  f8 L2{};
  for (int k = 0; k < 3; ++k) {
    const f8 ux = dx - pt.dvx[k], uy = dy - pt.dvy[k], uz = dz - pt.dvz[k];
    L2 = vmax(L2, ux * ux + uy * uy + uz * uz);
  }
  const float thr = static_cast<float>(ctx.radius) + pt.delta + static_cast<float>(ctx.tolerance);
  return mask(d1 - vsqrt(L2) > splat(thr)) & cand;
}

/// The exact continuous test for particle s (paths index) and triangle tri. On contact fills c
/// (particle field left for the caller) and returns true.
bool exact_test(const TissueSurface& surface, const ParticlePaths& paths, const CallContext& ctx,
                std::uint32_t s, std::uint32_t tri, const PreparedTriangle& pt, Contact& c, bool& capped);

}  // namespace hemo::detail
