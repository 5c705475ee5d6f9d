#include "narrow_phase.hpp"

#include <omp.h>

#include <algorithm>

#include "hemo/parallel.hpp"

namespace hemo::detail {

void prepare(const TissueSurface& surface, const ParticlePaths& paths, const DetectSettings& s,
             int threads, CallContext& ctx) {
  ctx.radius = s.radius;
  ctx.tolerance = s.tolerance > 0.0 ? s.tolerance : 1e-4 * s.radius;
  float disp = s.max_displacement;
  if (disp < 0.0f) {
    float m = 0.0f;
    const std::int64_t n = static_cast<std::int64_t>(paths.count);
#pragma omp parallel for num_threads(threads) reduction(max : m) if (n > 50000)
    for (std::int64_t i = 0; i < n; ++i) {
      const float dx = paths.x1[i] - paths.x0[i], dy = paths.y1[i] - paths.y0[i], dz = paths.z1[i] - paths.z0[i];
      m = std::max(m, dx * dx + dy * dy + dz * dz);
    }
    disp = std::sqrt(m);
  }
  ctx.max_disp = disp;
  const auto V1 = surface.vertices();
  const auto V0 = surface.previous_vertices();
  const auto F = surface.triangles();
  ctx.tris.resize(F.size());
  // Float rounding margin of the cheap reject and the box tests: relative to coordinate size.
  float extent = 0.0f;
  for (const Vec3f& v : V1) extent = std::max(extent, v.cwiseAbs().maxCoeff());
  const float margin = 1e-5f * (extent + s.radius) + 1e-4f * (s.radius + disp) +
                       2.0f * static_cast<float>(ctx.tolerance);
  const std::int64_t m = static_cast<std::int64_t>(F.size());
  std::size_t skipped = 0;
#pragma omp parallel for num_threads(threads) reduction(+ : skipped) if (m > 4000)
  for (std::int64_t t = 0; t < m; ++t) {
    PreparedTriangle& p = ctx.tris[t];
    if (surface.degenerate(t)) {
      p.active = false;
      ++skipped;
      continue;
    }
    p.active = true;
    const Vec3f& a = V1[F[t][0]];
    const Vec3f& b = V1[F[t][1]];
    const Vec3f& c = V1[F[t][2]];
    const Vec3f& a0 = V0[F[t][0]];
    const Vec3f& b0 = V0[F[t][1]];
    const Vec3f& c0 = V0[F[t][2]];
    const float tri_disp = std::max({(a - a0).norm(), (b - b0).norm(), (c - c0).norm()});
    p.reach = static_cast<float>(s.radius) + disp + tri_disp + margin;
    const float grow = static_cast<float>(s.radius) + disp + margin;
    p.lo = a.cwiseMin(b).cwiseMin(c).cwiseMin(a0).cwiseMin(b0).cwiseMin(c0) - Vec3f::Constant(grow);
    p.hi = a.cwiseMax(b).cwiseMax(c).cwiseMax(a0).cwiseMax(b0).cwiseMax(c0) + Vec3f::Constant(grow);
    Vec3d n = (b - a).cast<double>().cross((c - a).cast<double>());
    const double len = n.norm();
    const double scale = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), (c - b).squaredNorm()});
    p.always_test = !(len * len > 1e-20 * scale * scale);
    if (p.always_test) {
      p.nx = p.ny = p.nz = p.nd = 0.0f;
      for (int k = 0; k < 3; ++k) p.ex[k] = p.ey[k] = p.ez[k] = p.ed[k] = 0.0f;
      continue;
    }
    n /= len;
    p.nx = static_cast<float>(n.x());
    p.ny = static_cast<float>(n.y());
    p.nz = static_cast<float>(n.z());
    p.nd = static_cast<float>(n.dot(a.cast<double>()));
    const Vec3d v[3] = {a.cast<double>(), b.cast<double>(), c.cast<double>()};
    for (int k = 0; k < 3; ++k) {
      const Vec3d& e0 = v[k];
      const Vec3d& e1 = v[(k + 1) % 3];
      Vec3d in = n.cross(e1 - e0);  // points into the triangle for counter-clockwise winding
      in.normalize();
      p.ex[k] = static_cast<float>(in.x());
      p.ey[k] = static_cast<float>(in.y());
      p.ez[k] = static_cast<float>(in.z());
      p.ed[k] = static_cast<float>(in.dot(e0));
    }
  }
  ctx.skipped_degenerate = skipped;
}

bool exact_test(const TissueSurface& surface, const ParticlePaths& paths, const CallContext& ctx,
                std::uint32_t s, std::uint32_t tri, Contact& c, bool& capped) {
  const auto V1 = surface.vertices();
  const auto V0 = surface.previous_vertices();
  const Triangle& f = surface.triangles()[tri];
  const Vec3d p0(paths.x0[s], paths.y0[s], paths.z0[s]);
  const Vec3d p1(paths.x1[s], paths.y1[s], paths.z1[s]);
  const MovingContact mc = moving_point_triangle(
      p0, p1, V0[f[0]].cast<double>(), V0[f[1]].cast<double>(), V0[f[2]].cast<double>(),
      V1[f[0]].cast<double>(), V1[f[1]].cast<double>(), V1[f[2]].cast<double>(), ctx.radius, ctx.tolerance);
  capped = mc.capped;
  if (!mc.hit) return false;
  c.triangle = tri;
  c.distance = static_cast<float>(closest_point_on_triangle(p1, V1[f[0]].cast<double>(), V1[f[1]].cast<double>(),
                                                            V1[f[2]].cast<double>()).distance);
  c.time = static_cast<float>(mc.time);
  c.bary = mc.bary.cast<float>();
  c.direction = mc.direction.cast<float>();
  return true;
}

}  // namespace hemo::detail
