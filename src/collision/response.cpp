#include <omp.h>

#include <algorithm>
#include <cmath>

#include "hemo/collision.hpp"
#include "hemo/geometry.hpp"
#include "hemo/parallel.hpp"
#include "hemo/particles.hpp"

namespace hemo {
namespace {

// The smallest clearance (in radii) a particle squeezed between planes closer than 2r is kept at.
constexpr double kLeastClearance = 1.0 / 64;

struct TriangleState {
  Vec3d a, b, c, n;  // end-state vertices and unit normal
};

/// Whether the segment q0 -> q1 passes through the triangle (its ends on strictly opposite sides of
/// the plane, the crossing point inside or on the border: near-border counts, conservatively).
bool crosses(const Vec3d& q0, const Vec3d& q1, const TriangleState& ts) {
  const double s0 = ts.n.dot(q0 - ts.a), s1 = ts.n.dot(q1 - ts.a);
  if (!((s0 > 0 && s1 < 0) || (s0 < 0 && s1 > 0))) return false;
  const Vec3d x = q0 + (s0 / (s0 - s1)) * (q1 - q0);
  const double eps = -1e-9 * (ts.b - ts.a).squaredNorm();
  return ts.n.dot((ts.b - ts.a).cross(x - ts.a)) >= eps && ts.n.dot((ts.c - ts.b).cross(x - ts.b)) >= eps &&
         ts.n.dot((ts.a - ts.c).cross(x - ts.c)) >= eps;
}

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
  // Group boundaries, in the same pass as the list's check: indices within the particles and
  // the surface, sorted by particle, else nothing is touched (an index past either array read
  // and wrote out of bounds; one particle split over two groups was moved by two threads at once).
  const std::size_t np = ps.size(), nt = surface.triangle_count();
  std::vector<std::size_t> starts;
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    const std::uint32_t p = contacts[k].particle;
    stats.invalid_contacts += p >= np || contacts[k].triangle >= nt || (k > 0 && p < contacts[k - 1].particle);
    if (k == 0 || p != contacts[k - 1].particle) starts.push_back(k);
  }
  if (stats.invalid_contacts > 0) return stats;
  starts.push_back(contacts.size());
  const std::int64_t groups = static_cast<std::int64_t>(starts.size()) - 1;
  const double r = rs.radius;
  const double inv_dt = rs.dt > 0 ? 1.0 / rs.dt : 0.0;
  const auto V0 = surface.previous_vertices();
  const auto V1 = surface.vertices();
  const auto F = surface.triangles();
  std::vector<Vec3f> dv(rs.accumulate_impulses ? groups : 0);
  std::size_t moved = 0, unresolved = 0, returned = 0;

  // A particle's contacts cost ~100 ns (double precision, the crossing checks): both threads from
  // ~64 particles in contact (bench realtime, still liver, ~300 a step: 0.036 ms against 0.040-0.041
  // on one thread, three alternating runs).
#pragma omp parallel num_threads(threads_for(0, 16 * static_cast<std::size_t>(groups))) reduction(+ : moved, unresolved, returned)
  {
    // Per contact of the particle in hand, kept across particles (a particle swept by a fast
    // organ touches dozens of its triangles: the kidney at 20 mm a step, 38).
    std::vector<Vec3d> anchor, normal, surface_velocity;
    std::vector<TriangleState> tri;
    std::vector<std::size_t> resting;
#pragma omp for schedule(dynamic, 16)
    for (std::int64_t g = 0; g < groups; ++g) {
      const std::size_t c0 = starts[g], c1 = starts[g + 1];
      const std::uint32_t i = contacts[c0].particle;
      const Vec3d p_start = ps.previous_position(i).cast<double>();
      Vec3d p = ps.position(i).cast<double>();
      Vec3d v = ps.velocity(i).cast<double>();
      const Vec3d v_in = v;
      // Each contact is a plane constraint (p - q)·u >= r, anchored at the touched point q of the
      // end-state triangle: u is the triangle's normal turned to the side the particle came from
      // (face contacts), or the direction from the touched edge or vertex (edge contacts). The
      // constraints of one particle are satisfied together by Gauss-Seidel projection, so resolving
      // one cannot push the particle through another (crease, concave fold); a particle that
      // tunnelled through in the step is brought back to the side it came from.
      const std::size_t nc = c1 - c0;
      if (anchor.size() < nc) {
        anchor.resize(nc), normal.resize(nc), surface_velocity.resize(nc);
        tri.resize(nc), resting.resize(nc);
      }
      bool all_static = true;
      for (std::size_t k = 0; k < nc; ++k) {
        const Contact& c = contacts[c0 + k];
        const TriangleState ts = end_state(surface, c.triangle);
        tri[k] = ts;
        const Triangle& tf = F[c.triangle];
        all_static = all_static && V0[tf[0]] == V1[tf[0]] && V0[tf[1]] == V1[tf[1]] && V0[tf[2]] == V1[tf[2]];
        const Vec3d dir = c.direction.cast<double>();
        double side = dir.dot(ts.n);
        if (std::abs(side) < 1e-12) {
          // Touching with no direction: the side of the start position relative to the start plane.
          const Triangle& f = F[c.triangle];
          const Vec3d a0 = V0[f[0]].cast<double>();
          const Vec3d n0 = (V0[f[1]].cast<double>() - a0).cross(V0[f[2]].cast<double>() - a0);
          side = n0.dot(p_start - a0);
        }
        const Vec3d front = (side < 0 ? -1.0 : 1.0) * ts.n;
        const bool face = (c.bary.array() > 1e-4f).all();
        normal[k] = face || dir.squaredNorm() < 0.5 ? front : dir;
        anchor[k] = c.bary.x() * ts.a + c.bary.y() * ts.b + c.bary.z() * ts.c;
      }
      // How far q lies beyond `clear` from contact k's plane (negative: too close).
      auto gap_of = [&](const Vec3d& q, std::size_t k, double clear) { return (q - anchor[k]).dot(normal[k]) - clear; };
      // Whether q is closer than `clear` to some plane (r: the contact distance).
      auto violated = [&](const Vec3d& q, double clear) {
        for (std::size_t k = 0; k < nc; ++k)
          if (gap_of(q, k, clear) < -1e-6 * r) return true;
        return false;
      };
      // Gauss-Seidel over the particle's planes from q, to `clear` from each; `jump`: a particle
      // more than 2r behind a plane on the first pass passed through it and goes back to where it
      // touched.
      auto project = [&](Vec3d& q, bool jump, double clear) {
        bool changed_any = false;
        for (int it = 0; it < rs.iterations; ++it) {
          bool changed = false;
          for (std::size_t k = 0; k < nc; ++k) {
            const double gap = gap_of(q, k, clear);
            if (gap >= -1e-9 * r) continue;
            if (jump && gap < -2.0 * r && it == 0)
              q = anchor[k] + clear * normal[k];
            else
              q -= gap * normal[k];  // resting or shallow: along the constraint normal
            changed = changed_any = true;
          }
          if (!changed) break;
        }
        return changed_any;
      };
      if (!project(p, true, r)) continue;
      // The planes are each contact's own, met at its own time of the path, and they can disagree:
      // a long step through a crevice, or a particle coming edge-on at a rim thinner than 2r, whose
      // two faces' planes (each the side the particle came from) exclude each other. Then, or when
      // a position satisfying them all is not on the side the particle came from, it goes back to
      // its start, which lies on the approach side of every plane (each touch point was met moving
      // towards it), and the projections run again from there without the jump.
      bool bad = violated(p, r);
      const Vec3d p_end = ps.position(i).cast<double>();
      // On still triangles the start is on the right side of every face, and so is p if the segment
      // from the start to p crosses none of the touched faces and p lies within r of the path: then
      // every point of that segment does, and a face it crossed would be within r of the path, i.e.
      // touched.
      auto valid = [&](const Vec3d& q) {
        if ((q - closest_point_on_segment(q, p_start, p_end)).norm() > r * (1.0 + 1e-6)) return false;
        for (std::size_t k = 0; k < nc; ++k)
          if (crosses(p_start, q, tri[k])) return false;
        return true;
      };
      if (!bad && all_static) bad = !valid(p);
      double clear = r;  // the distance the particle keeps from its planes
      if (bad) {
        ++returned;
        p = p_start;
        project(p, false, r);
        if (all_static && !valid(p)) p = p_start;
        if (violated(p, r)) {
          // No place r from every plane: surfaces closer than 2r on both sides of the particle
          // (two organs or an instrument's jaws closing on blood, a fold, a rim thinner than 2r).
          // It keeps the largest clearance the planes leave (halved until they agree; on still
          // triangles also passing the check above), so that it stays outside both, where the
          // blood around it can push it out of the gap.
          bool placed = false;
          for (double c = 0.5 * r; c >= kLeastClearance * r && !placed; c *= 0.5) {
            Vec3d q = p;
            project(q, false, c);
            if (!violated(q, c) && (!all_static || valid(q))) p = q, clear = c, placed = true;
          }
          if (!placed) ++unresolved;
        }
      }
      // Velocity relative to the surface, for every contact the particle now rests on (within a
      // millionth of r of its plane; if none, the most constraining one): its approaching normal
      // part removed (restitution on the first pass), Coulomb friction on the tangential part, by
      // Gauss-Seidel passes like the positions, so that a particle in a crease or a corner keeps
      // no velocity into any face it touches (one normal left it moving into the other, projected
      // back every step: a speed it never moved with).
      std::size_t nr = 0, closest = 0;
      double best = 1e300;
      for (std::size_t k = 0; k < nc; ++k) {
        const double gap = gap_of(p, k, clear);
        if (gap < best) best = gap, closest = k;
        if (gap <= 1e-6 * r) resting[nr++] = k;
      }
      if (nr == 0) resting[nr++] = closest;
      for (std::size_t q = 0; q < nr; ++q) {
        const Contact& c = contacts[c0 + resting[q]];
        const Triangle& f = F[c.triangle];
        Vec3d& vs = surface_velocity[q];
        vs = Vec3d::Zero();
        for (int j = 0; j < 3; ++j) vs += double(c.bary[j]) * ((V1[f[j]] - V0[f[j]]).cast<double>() * inv_dt);
      }
      for (int it = 0; it < rs.iterations; ++it) {
        bool changed = false;
        for (std::size_t q = 0; q < nr; ++q) {
          const Vec3d& nrm = normal[resting[q]];
          Vec3d vrel = v - surface_velocity[q];
          const double vn = vrel.dot(nrm);
          if (vn >= -1e-12) continue;
          const double dvn = -(1.0 + (it == 0 ? rs.restitution : 0.0)) * vn;
          vrel += dvn * nrm;
          const Vec3d vt = vrel - vrel.dot(nrm) * nrm;
          const double vtn = vt.norm();
          if (vtn > 0.0) vrel -= vt * std::min(1.0, rs.friction * dvn / vtn);
          v = surface_velocity[q] + vrel;
          changed = true;
        }
        if (!changed) break;
      }
      ps.set_position(i, p.cast<float>());
      ps.set_velocity(i, v.cast<float>());
      if (rs.accumulate_impulses) dv[g] = (v - v_in).cast<float>();
      ++moved;
    }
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
  stats.returned_to_start = returned;
  return stats;
}

}  // namespace hemo
