#include "narrow_phase.hpp"

#include <omp.h>

#include <algorithm>
#include <limits>

#include "hemo/parallel.hpp"

namespace hemo::detail {

void prepare_call(const ParticlePaths& paths, const Aabb& particle_bounds, const DetectSettings& s,
                  int threads, CallContext& ctx) {
  ctx.radius = s.radius;
  ctx.tolerance = s.tolerance > 0.0 ? s.tolerance : 1e-4 * s.radius;
  float disp = s.max_displacement;
  if (disp < 0.0f) {
    float m = 0.0f;
    bool finite = true;  // std::max passes a NaN over: caught apart
    const std::int64_t n = static_cast<std::int64_t>(paths.count);
#pragma omp parallel for num_threads(threads) reduction(max : m) reduction(&& : finite) if (n > 50000)
    for (std::int64_t i = 0; i < n; ++i) {
      const float d2 = squared_displacement(paths, static_cast<std::size_t>(i));
      m = std::max(m, d2);
      finite = finite && d2 <= std::numeric_limits<float>::max();
    }
    disp = finite ? std::sqrt(m) : std::numeric_limits<float>::infinity();
  }
  ctx.max_disp = disp;
  // Every particle position of the step lies in the grid's bounds grown by the displacement bound.
  ctx.reach_bounds = particle_bounds;
  ctx.reach_bounds.lo -= Vec3f::Constant(disp);
  ctx.reach_bounds.hi += Vec3f::Constant(disp);
  const Aabb& pb = ctx.reach_bounds;
  const float extent = paths.count ? std::max(pb.lo.cwiseAbs().maxCoeff(), pb.hi.cwiseAbs().maxCoeff()) : 1.0f;
  // The reject margin for the largest coordinates of the step (each triangle takes its own,
  // smaller one, and its own decision delta).
  float unused_delta;
  ctx.margins(extent, ctx.margin, unused_delta);
  ctx.skipped_degenerate = 0;
}

void prepare(const TissueSurface& surface, const ParticlePaths& paths, const Aabb& particle_bounds,
             const DetectSettings& s, int threads, CallContext& ctx) {
  prepare_call(paths, particle_bounds, s, threads, ctx);
  const std::int64_t m = static_cast<std::int64_t>(surface.triangle_count());
  ctx.tris.resize(m);
#pragma omp parallel for num_threads(threads) if (m > 4000)
  for (std::int64_t t = 0; t < m; ++t) prepare_triangle(surface, ctx, static_cast<std::uint32_t>(t), ctx.tris[t]);
  ctx.skipped_degenerate = surface.degenerate_count();
}

namespace {
/// Per-edge data of the double-precision branch: vertices, inverse squared edge lengths, and
/// from the edge planes the inverse altitudes (the vertex opposite edge k lies at its altitude).
void set_edge_data(const Vec3f* V, PlaneData& p) {
  for (int k = 0; k < 3; ++k) {
    const Vec3f& a = V[k];
    p.vx[k] = a.x();
    p.vy[k] = a.y();
    p.vz[k] = a.z();
    p.inv_len2[k] = 1.0f / (V[k == 2 ? 0 : k + 1] - a).squaredNorm();
  }
  for (int k = 0; k < 3; ++k) {
    const Vec3f& o = V[(k + 2) % 3];
    p.inv_alt[k] = 1.0f / (p.ex[k] * o.x() + p.ey[k] * o.y() + p.ez[k] * o.z() - p.ed[k]);
  }
}
}  // namespace

// Well-shaped triangles (smallest angle above ~0.6 degrees) in single precision: the plane's
// error is then ~1e-5 of the triangle's size, far inside the reject margin. Thin ones in double:
// a float cross product of nearly parallel edges loses the normal's direction.
bool float_plane_data(const Vec3f* v, PlaneData& p, float& scale) {
  const Vec3f E[3] = {v[1] - v[0], v[2] - v[1], v[0] - v[2]};  // edge k runs from vertex k to k + 1
  const float len2[3] = {E[0].squaredNorm(), E[1].squaredNorm(), E[2].squaredNorm()};
  const Vec3f n = E[0].cross(-E[2]);
  const float nlen2 = n.squaredNorm();
  scale = std::max({len2[0], len2[1], len2[2]});
  if (!(nlen2 > 1e-4f * scale * scale)) return false;
  const float inv_nlen = 1.0f / std::sqrt(nlen2);
  const Vec3f u = n * inv_nlen;
  p.always_test = false;
  p.nx = u.x();
  p.ny = u.y();
  p.nz = u.z();
  p.nd = u.dot(v[0]);
  for (int k = 0; k < 3; ++k) {
    // u is normal to E_k, so |u x E_k| = |E_k|: the inward normal of edge k and, since the
    // opposite vertex lies at the altitude |n| / |E_k| from it, the inverse altitude.
    const float inv_len = 1.0f / std::sqrt(len2[k]);
    const Vec3f in = u.cross(E[k]) * inv_len;  // points into the triangle
    p.ex[k] = in.x();
    p.ey[k] = in.y();
    p.ez[k] = in.z();
    p.ed[k] = in.dot(v[k]);
    p.vx[k] = v[k].x();
    p.vy[k] = v[k].y();
    p.vz[k] = v[k].z();
    p.inv_len2[k] = inv_len * inv_len;
    p.inv_alt[k] = len2[k] * inv_len * inv_nlen;
  }
  return true;
}

void double_plane_data(const Vec3f* V1, PlaneData& p) {
  const Vec3d a = V1[0].cast<double>(), b = V1[1].cast<double>(), c = V1[2].cast<double>();
  Vec3d n = (b - a).cross(c - a);
  const double len = n.norm();
  const double scale = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), (c - b).squaredNorm()});
  p.always_test = !(len * len > 1e-20 * scale * scale);
  if (p.always_test) {
    p.nx = p.ny = p.nz = p.nd = 0.0f;
    for (int k = 0; k < 3; ++k)
      p.ex[k] = p.ey[k] = p.ez[k] = p.ed[k] = p.inv_alt[k] = p.vx[k] = p.vy[k] = p.vz[k] = p.inv_len2[k] = 0.0f;
    return;
  }
  n /= len;
  p.nx = static_cast<float>(n.x());
  p.ny = static_cast<float>(n.y());
  p.nz = static_cast<float>(n.z());
  p.nd = static_cast<float>(n.dot(a));
  const Vec3d v[3] = {a, b, c};
  for (int k = 0; k < 3; ++k) {
    Vec3d in = n.cross(v[(k + 1) % 3] - v[k]);  // points into the triangle
    in.normalize();
    p.ex[k] = static_cast<float>(in.x());
    p.ey[k] = static_cast<float>(in.y());
    p.ez[k] = static_cast<float>(in.z());
    p.ed[k] = static_cast<float>(in.dot(v[k]));
  }
  set_edge_data(V1, p);
}

namespace {
/// The end-state planes of compute_planes: in single precision where its error stays well inside
/// the triangle's reject margin, else in double.
void compute_plane_data(const Vec3f* V1, PreparedTriangle& p) {
  float scale;
  if (float_plane_data(V1, p, scale) && float_planes_ok(scale, p.margin)) return;
  double_plane_data(V1, p);
}
}  // namespace

void compute_planes(const TissueSurface& surface, std::uint32_t t, PreparedTriangle& p) {
  Vec3f c1[3], c0[3];
  triangle_corners(surface, t, c1, c0);
  compute_planes(c1, c0, p);
}

void compute_planes(const Vec3f* c1, const Vec3f* c0, PreparedTriangle& p) {
  if (p.planes_ready) return;
  p.planes_ready = true;
  compute_plane_data(c1, p);
  if (!p.moving) return;
  float vmax = 0.0f;
  for (int k = 0; k < 3; ++k) {
    const Vec3f d = c1[k] - c0[k];
    p.dvx[k] = d.x(), p.dvy[k] = d.y(), p.dvz[k] = d.z();
    vmax = std::max(vmax, d.norm());
  }
  // Rounded up a little: the reject compares float distances against it.
  p.reach_base += vmax * (1.0f + 1e-6f);
}

namespace {

/// Closest point on a well-shaped triangle from its planes (its interior: the projection; else
/// the nearest point on the edges whose planes p lies outside, which for a convex polygon holds
/// the closest point). Cheaper than the general search; accurate to the planes' rounding, far
/// inside the delta that decisions keep from the threshold.
ClosestPointT<float> closest_by_planes(const PreparedTriangle& pt, std::span<const Vec3f> V, const Triangle& f,
                                       const Vec3f& p) {
  const float sd = pt.nx * p.x() + pt.ny * p.y() + pt.nz * p.z() - pt.nd;
  float e[3];
  for (int k = 0; k < 3; ++k) e[k] = pt.ex[k] * p.x() + pt.ey[k] * p.y() + pt.ez[k] * p.z() - pt.ed[k];
  ClosestPointT<float> cp;
  if (e[0] >= 0.0f && e[1] >= 0.0f && e[2] >= 0.0f) {
    cp.point = p - sd * Vec3f(pt.nx, pt.ny, pt.nz);
    cp.distance = std::fabs(sd);
    // Weight of the vertex opposite edge k: its distance from edge k over the altitude.
    float w[3];
    for (int k = 0; k < 3; ++k) w[(k + 2) % 3] = e[k] * pt.inv_alt[k];
    cp.bary = Vec3f(w[0], w[1], w[2]);
    return cp;
  }
  cp.distance = std::numeric_limits<float>::max();
  for (int k = 0; k < 3; ++k) {
    if (e[k] >= 0.0f) continue;
    const Vec3f& a = V[f[k]];
    const Vec3f E = V[f[(k + 1) % 3]] - a;
    const float u = std::clamp((p - a).dot(E) / E.squaredNorm(), 0.0f, 1.0f);
    const Vec3f q = a + u * E;
    const float d = (p - q).norm();
    if (d < cp.distance) {
      cp.distance = d;
      cp.point = q;
      Vec3f b = Vec3f::Zero();
      b[k] = 1.0f - u;
      b[(k + 1) % 3] = u;
      cp.bary = b;
    }
  }
  return cp;
}

/// Direction from the touched point towards p, and the touched point's weights.
void set_direction(const ClosestPointT<float>& cp, const Vec3f& p, Contact& c) {
  c.bary = cp.bary;
  const Vec3f d = p - cp.point;
  const float n = d.norm();
  c.direction = n > 0.0f ? Vec3f(d / n) : Vec3f::Zero();
}

}  // namespace

bool exact_test(const TissueSurface& surface, const ParticlePaths& paths, const CallContext& ctx,
                std::uint32_t s, std::uint32_t tri, const PreparedTriangle& pt, Contact& c, bool& capped) {
  const auto V1 = surface.vertices();
  const auto V0 = surface.previous_vertices();
  const Triangle& f = surface.triangles()[tri];
  const Vec3f p0(paths.x0[s], paths.y0[s], paths.z0[s]);
  const Vec3f p1(paths.x1[s], paths.y1[s], paths.z1[s]);
  capped = false;
  c.triangle = tri;
  // Single precision decides whenever it is farther than delta from the threshold
  // (its rounding error is far below that); the double-precision continuous test does the rest.
  const float r = static_cast<float>(ctx.radius), delta = pt.delta;
  // The planes are the end-state triangle's (moving or not): they give the end's closest point.
  auto end = !pt.always_test ? closest_by_planes(pt, V1, f, p1)
                             : closest_point_on_triangle_f(p1, V1[f[0]], V1[f[1]], V1[f[2]]);
  bool end_clear = end.distance > r + delta, end_hit = end.distance < r - delta;
  if (!end_clear && !end_hit && !pt.moving) {
    // The end lies at r to within float rounding, as resting blood does (the response puts it
    // exactly there): decide the end state in double precision, with the continuous test's
    // threshold r + tolerance, instead of running the whole continuous search.
    const ClosestPoint e = closest_point_on_triangle(p1.cast<double>(), V1[f[0]].cast<double>(),
                                                     V1[f[1]].cast<double>(), V1[f[2]].cast<double>());
    end.distance = static_cast<float>(e.distance);
    end.point = e.point.cast<float>();
    end.bary = e.bary.cast<float>();
    if (e.distance <= ctx.radius + ctx.tolerance) end_hit = true;
    else end_clear = true;
  }
  const Vec3f dp = p1 - p0;
  float L = 0.0f;  // Lipschitz constant of the distance in t; needed only when the end is clear
  if (end_clear) {
    // d is L-Lipschitz in t: if the end is farther than r + L, no time of the step was within r.
    L = std::max({(dp - (V1[f[0]] - V0[f[0]])).norm(), (dp - (V1[f[1]] - V0[f[1]])).norm(),
                  (dp - (V1[f[2]] - V0[f[2]])).norm()});
    if (end.distance - L > r + delta + static_cast<float>(ctx.tolerance)) return false;
  }
  if (end_hit && !pt.moving && !pt.always_test) {
    // Static triangle, end within r: a contact. If the path did not cross the triangle's plane,
    // the particle came from the side it ends on, and the end state gives the direction.
    const float sd0 = pt.nx * p0.x() + pt.ny * p0.y() + pt.nz * p0.z() - pt.nd;
    const float sd1 = pt.nx * p1.x() + pt.ny * p1.y() + pt.nz * p1.z() - pt.nd;
    if ((sd0 > delta && sd1 > delta) || (sd0 < -delta && sd1 < -delta)) {
      c.distance = end.distance;
      c.time = p0 == p1 ? 0.0f : 1.0f;
      set_direction(end, p1, c);
      return true;
    }
  }
  if (end_clear || end_hit) {
    const bool still = p0 == p1 && !pt.moving;
    if (still) {  // the distance is the same all through the step
      if (!end_hit) return false;
      c.distance = end.distance;
      c.time = 0.0f;
      set_direction(end, p1, c);
      return true;
    }
    const auto start = closest_point_on_triangle_f(p0, V0[f[0]], V0[f[1]], V0[f[2]]);
    if (start.distance < r - delta) {
      c.distance = end.distance;
      c.time = 0.0f;
      set_direction(start, p0, c);
      return true;
    }
    const Vec3f d = p0 - start.point, e = p1 - end.point;
    const bool interior = (start.bary.array() > 0.0f).all() && (end.bary.array() > 0.0f).all();
    if (end_hit && start.distance > r + delta && interior && d.dot(e) > 0.0f) {
      // Came from outside r and ends inside, over the triangle's face at both ends and on the same
      // side of it: the straight path cannot have passed through the face, and the side it came
      // from is the direction at the start; the exact first-contact time is not needed by the
      // response. Otherwise (a closest point on an edge or a vertex: the particle may start
      // behind the triangle's plane in a notch or come round a rim; or ending on the other side)
      // only the continuous search below tells which side it came from.
      c.distance = end.distance;
      c.time = 1.0f;
      c.bary = end.bary;
      c.direction = d / d.norm();
      return true;
    }
    if (end_clear && start.distance > r + delta) {
      const float prune = r + delta + static_cast<float>(ctx.tolerance);
      if (0.5f * (start.distance + end.distance - L) > prune) return false;
      if (!pt.moving) {
        // Both ends clear, the path may dip within r in between: the Lipschitz search of the
        // double-precision test, in single precision, to prove the common "no contact" cheaply.
        struct Iv {
          float a, b, da, db;
        };
        Iv stack[24];
        int top = 0, evals = 0;
        stack[top++] = {0.0f, 1.0f, start.distance, end.distance};
        bool undecided = false;
        while (top > 0) {
          const Iv iv = stack[--top];
          if (0.5f * (iv.da + iv.db - L * (iv.b - iv.a)) > prune) continue;
          if (++evals > 16 || top >= 22) {
            undecided = true;
            break;
          }
          const float mid = 0.5f * (iv.a + iv.b);
          const Vec3f pm = p0 + mid * dp;
          const auto cm = closest_point_on_triangle_f(pm, V1[f[0]], V1[f[1]], V1[f[2]]);
          if (cm.distance <= r + delta) {
            // A contact (or too close to call): the double-precision search finds its earliest
            // time, which tells the side the particle came from (a fast one may be through by now).
            undecided = true;
            break;
          }
          stack[top++] = {mid, iv.b, cm.distance, iv.db};
          stack[top++] = {iv.a, mid, iv.da, cm.distance};
        }
        if (!undecided) return false;
      }
    }
  }
  if (!pt.moving) {
    // A static triangle: the distance from the straight path to it (a convex set) is convex in
    // time, so it lies above its tangent at the start. Most particles that get here rest at r
    // and leave or slide: touching at the start (the continuous test's answer at t = 0, from the
    // same closest point, one evaluation instead of its two), or clear of r over the whole step
    // by that tangent. The search cannot prove the second for a particle sliding along the face
    // just beyond r + tolerance (its Lipschitz bound prunes nothing): it bisected until its
    // evaluation cap (2,000 closest points) and reported a contact, ~0.7 times a step in the
    // still-liver pour.
    const Vec3d P0 = p0.cast<double>();
    const ClosestPoint s0 =
        closest_point_on_triangle(P0, V1[f[0]].cast<double>(), V1[f[1]].cast<double>(), V1[f[2]].cast<double>());
    const double thr = ctx.radius + ctx.tolerance;
    const Vec3d away = P0 - s0.point;
    if (s0.distance <= thr) {
      c.distance = end.distance;  // a still triangle's end was decided above (clear or hit)
      c.time = 0.0f;
      c.bary = s0.bary.cast<float>();
      const double n = away.norm();
      c.direction = n > 0 ? Vec3f(Vec3d(away / n).cast<float>()) : Vec3f::Zero();
      return true;
    }
    // The tangent's lowest point in the step, d0 + min(0, d'(0)), d'(0) = (p0 - q0) . dp / d0;
    // clear of the threshold by far more than the rounding of these distances.
    const double slope = away.dot((p1 - p0).cast<double>()) / s0.distance;
    if (s0.distance + std::min(0.0, slope) > thr + 1e-12 * (ctx.radius + dp.norm())) return false;
  }
  const MovingContact mc = moving_point_triangle(
      p0.cast<double>(), p1.cast<double>(), V0[f[0]].cast<double>(), V0[f[1]].cast<double>(),
      V0[f[2]].cast<double>(), V1[f[0]].cast<double>(), V1[f[1]].cast<double>(), V1[f[2]].cast<double>(),
      ctx.radius, ctx.tolerance);
  capped = mc.capped;
  if (!mc.hit) return false;
  c.distance = end_clear || end_hit
                   ? end.distance
                   : static_cast<float>(closest_point_on_triangle(p1.cast<double>(), V1[f[0]].cast<double>(),
                                                                  V1[f[1]].cast<double>(), V1[f[2]].cast<double>()).distance);
  c.time = static_cast<float>(mc.time);
  c.bary = mc.bary.cast<float>();
  c.direction = mc.direction.cast<float>();
  return true;
}

}  // namespace hemo::detail
