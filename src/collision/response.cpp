#include <omp.h>

#include <algorithm>
#include <cmath>

#include "hemo/collision.hpp"
#include "hemo/geometry.hpp"
#include "hemo/particles.hpp"

namespace hemo {
namespace {

struct TriangleState {
  Vec3d a, b, c, n;  // end-state vertices and unit normal
};

TriangleState end_state(const TissueSurface& s, std::uint32_t t) {
  const Triangle& f = s.triangles()[t];
  TriangleState ts{s.vertices()[f[0]].cast<double>(), s.vertices()[f[1]].cast<double>(),
                   s.vertices()[f[2]].cast<double>(), Vec3d::Zero()};
  ts.n = (ts.b - ts.a).cross(ts.c - ts.a);
  const double len = ts.n.norm();
  if (len > 0) ts.n /= len;
  return ts;
}

}  // namespace

ResponseStats resolve_contacts(ParticleSet& ps, TissueSurface& surface,
                               const std::vector<Contact>& contacts, const ResponseSettings& rs) {
  ResponseStats stats;
  if (contacts.empty()) return stats;
  // Group boundaries: contacts are sorted by particle.
  std::vector<std::size_t> starts;
  for (std::size_t k = 0; k < contacts.size(); ++k)
    if (k == 0 || contacts[k].particle != contacts[k - 1].particle) starts.push_back(k);
  starts.push_back(contacts.size());
  const std::int64_t groups = static_cast<std::int64_t>(starts.size()) - 1;
  const double r = rs.radius;
  const double inv_dt = rs.dt > 0 ? 1.0 / rs.dt : 0.0;
  const auto V0 = surface.previous_vertices();
  const auto V1 = surface.vertices();
  const auto F = surface.triangles();
  std::vector<Vec3f> dv(rs.accumulate_impulses ? groups : 0);
  std::size_t moved = 0, unresolved = 0;

#pragma omp parallel for schedule(dynamic, 64) reduction(+ : moved, unresolved)
  for (std::int64_t g = 0; g < groups; ++g) {
    const std::size_t c0 = starts[g], c1 = starts[g + 1];
    const std::uint32_t i = contacts[c0].particle;
    const Vec3d p_start = ps.previous_position(i).cast<double>();
    Vec3d p = ps.position(i).cast<double>();
    const Vec3d p_in = p;
    Vec3d v = ps.velocity(i).cast<double>();
    const Vec3d v_in = v;
    // Side each contact came from: +1 = along the triangle's normal (outside of a closed organ
    // wound counter-clockwise), from the direction at the time of contact.
    constexpr int kMaxLocal = 32;
    double side[kMaxLocal];
    const std::size_t nc = std::min<std::size_t>(c1 - c0, kMaxLocal);
    for (std::size_t k = 0; k < nc; ++k) {
      const Contact& c = contacts[c0 + k];
      const TriangleState ts = end_state(surface, c.triangle);
      double sgn = c.direction.cast<double>().dot(ts.n);
      if (std::abs(sgn) < 1e-6) {
        // Touching with no direction: the side of the start position relative to the start plane.
        const Triangle& f = F[c.triangle];
        const Vec3d a0 = V0[f[0]].cast<double>();
        const Vec3d n0 = (V0[f[1]].cast<double>() - a0).cross(V0[f[2]].cast<double>() - a0);
        sgn = n0.dot(p_start - a0);
      }
      side[k] = sgn < 0 ? -1.0 : 1.0;
    }
    bool any = false;
    for (int it = 0; it < rs.iterations; ++it) {
      bool changed = false;
      for (std::size_t k = 0; k < nc; ++k) {
        const Contact& c = contacts[c0 + k];
        const TriangleState ts = end_state(surface, c.triangle);
        const ClosestPoint cp = closest_point_on_triangle(p, ts.a, ts.b, ts.c);
        const Vec3d front = side[k] * ts.n;
        const Vec3d diff = p - cp.point;
        const bool interior = (cp.bary.array() > 1e-9).all();
        const bool behind = diff.dot(front) < 0.0;
        Vec3d target = p;
        if ((interior && behind) || (cp.distance < r && behind)) {
          target = cp.point + r * front;  // crossed (or was swept over): back to the side it came from
        } else if (cp.distance < r * (1.0 - 1e-9)) {
          target = cp.distance > 1e-12 * r ? Vec3d(cp.point + diff * (r / cp.distance)) : Vec3d(cp.point + r * front);
        } else {
          continue;
        }
        p = target;
        changed = any = true;
      }
      if (!changed) break;
      if (it == rs.iterations - 1) ++unresolved;
    }
    if (!any) continue;
    // Velocity relative to the surface, along the final separation of the closest contact.
    double best = 1e300;
    Vec3d nrm = Vec3d::Zero(), vs = Vec3d::Zero();
    for (std::size_t k = 0; k < nc; ++k) {
      const Contact& c = contacts[c0 + k];
      const TriangleState ts = end_state(surface, c.triangle);
      const ClosestPoint cp = closest_point_on_triangle(p, ts.a, ts.b, ts.c);
      if (cp.distance < best) {
        best = cp.distance;
        const Vec3d diff = p - cp.point;
        nrm = cp.distance > 1e-12 ? Vec3d(diff / cp.distance) : Vec3d(side[k] * ts.n);
        const Triangle& f = F[c.triangle];
        vs = Vec3d::Zero();
        for (int q = 0; q < 3; ++q) vs += cp.bary[q] * ((V1[f[q]] - V0[f[q]]).cast<double>() * inv_dt);
      }
    }
    Vec3d vrel = v - vs;
    const double vn = vrel.dot(nrm);
    if (vn < 0.0) {
      const double dvn = -(1.0 + rs.restitution) * vn;
      vrel += dvn * nrm;
      Vec3d vt = vrel - vrel.dot(nrm) * nrm;
      const double vtn = vt.norm();
      if (vtn > 0.0) vrel -= vt * std::min(1.0, rs.friction * dvn / vtn);
    }
    v = vs + vrel;
    ps.set_position(i, p.cast<float>());
    ps.set_velocity(i, v.cast<float>());
    if (rs.accumulate_impulses) dv[g] = (v - v_in).cast<float>();
    (void)p_in;
    ++moved;
  }
  if (rs.accumulate_impulses) {
    // Serial: several particles push the same vertices. Equal and opposite impulse on the
    // triangle touched first, split by barycentric weights.
    auto imp = surface.vertex_impulses();
    const float* mass = ps.data(Field::Mass);
    for (std::int64_t g = 0; g < groups; ++g) {
      const Contact& c = contacts[starts[g]];
      const Vec3f J = -mass[c.particle] * dv[g];
      for (int q = 0; q < 3; ++q) imp[F[c.triangle][q]] += c.bary[q] * J;
    }
  }
  stats.particles_moved = moved;
  stats.unresolved = unresolved;
  return stats;
}

}  // namespace hemo
