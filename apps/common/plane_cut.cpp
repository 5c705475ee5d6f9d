#include "plane_cut.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace hemo::apps {
namespace {

using Vec2 = Eigen::Vector2d;

/// Twice the signed area of a, b, c: positive counterclockwise.
double orient(const Vec2& a, const Vec2& b, const Vec2& c) {
  return (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
}
double signed_area(const std::vector<Vec2>& p) {
  double s = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) s += orient(Vec2::Zero(), p[i], p[(i + 1) % p.size()]);
  return 0.5 * s;
}
/// Whether q lies inside or on the counterclockwise triangle a, b, c.
bool in_or_on(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& q) {
  return orient(a, b, q) >= 0.0 && orient(b, c, q) >= 0.0 && orient(c, a, q) >= 0.0;
}
/// Positive when d lies inside the circle through the counterclockwise a, b, c.
double in_circle(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  const Vec2 p = a - d, q = b - d, r = c - d;
  return p.squaredNorm() * (q.x() * r.y() - r.x() * q.y()) + q.squaredNorm() * (r.x() * p.y() - p.x() * r.y()) +
         r.squaredNorm() * (p.x() * q.y() - q.x() * p.y());
}
bool inside_polygon(const Vec2& p, const std::vector<Vec2>& poly) {
  bool in = false;
  for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Vec2 &a = poly[i], &b = poly[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) && p.x() < a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y()))
      in = !in;
  }
  return in;
}
double segment_distance2(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 e = b - a;
  const double l2 = e.squaredNorm();
  const double t = l2 > 0.0 ? std::clamp((p - a).dot(e) / l2, 0.0, 1.0) : 0.0;
  return (a + t * e - p).squaredNorm();
}

/// The triangulation under construction: counterclockwise triangles over `pts`, and for every
/// directed edge the triangle that holds it (an edge without its reverse is the boundary's).
class Triangulation {
 public:
  explicit Triangulation(const std::vector<Vec2>& pts) : p_(pts) {}

  std::vector<std::array<std::uint32_t, 3>> tris;
  int forced = 0;

  /// Ear clipping of one polygon (point ids, counterclockwise, a point may repeat where a bridge
  /// joins a hole): a corner is an ear when it is convex and no other point of the polygon lies
  /// in or on its triangle. Where none is (loops that cross themselves), the most convex corner
  /// is clipped and counted.
  void ear_clip(const std::vector<std::uint32_t>& poly) {
    const int n = static_cast<int>(poly.size());
    if (n < 3) return;
    std::vector<int> prev(n), next(n);
    for (int i = 0; i < n; ++i) prev[i] = (i + n - 1) % n, next[i] = (i + 1) % n;
    auto at = [&](int i) -> const Vec2& { return p_[poly[i]]; };
    auto is_ear = [&](int i) {
      const Vec2 &a = at(prev[i]), &b = at(i), &c = at(next[i]);
      if (!(orient(a, b, c) > 0.0)) return false;
      for (int j = next[next[i]]; j != prev[i]; j = next[j]) {
        const Vec2& q = at(j);
        if (q == a || q == b || q == c) continue;  // the same point: a bridge's two ends, loops that touch
        if (in_or_on(a, b, c, q)) return false;
      }
      return true;
    };
    std::vector<char> ear(n);
    for (int i = 0; i < n; ++i) ear[i] = is_ear(i);
    int i = 0;
    for (int left = n; left > 3; --left) {
      int e = -1;
      for (int k = 0, j = i; k < left; ++k, j = next[j])
        if (ear[j]) {
          e = j;
          break;
        }
      if (e < 0) {  // no ear: the most convex corner
        double best = -std::numeric_limits<double>::infinity();
        for (int k = 0, j = i; k < left; ++k, j = next[j])
          if (const double o = orient(at(prev[j]), at(j), at(next[j])); o > best) best = o, e = j;
        ++forced;
      }
      tris.push_back({poly[prev[e]], poly[e], poly[next[e]]});
      const int a = prev[e], c = next[e];
      next[a] = c;
      prev[c] = a;
      ear[a] = is_ear(a);
      ear[c] = is_ear(c);
      i = c;
    }
    tris.push_back({poly[prev[i]], poly[i], poly[next[i]]});
  }

  /// Closes a loop that cannot be part of a region (a clockwise loop in no outer one, a hole no
  /// bridge reaches) on its own: ear-clipped the other way round, its triangles then reversed so
  /// that each loop edge is used in its direction. Counted as forced.
  void close_on_its_own(const std::vector<std::uint32_t>& loop) {
    ++forced;
    const std::size_t before = tris.size();
    ear_clip(std::vector<std::uint32_t>(loop.rbegin(), loop.rend()));
    for (std::size_t t = before; t < tris.size(); ++t) std::swap(tris[t][0], tris[t][1]);
  }

  /// Flips every interior edge that is not locally Delaunay, until none is.
  void make_delaunay() {
    index_edges();
    std::vector<std::pair<std::uint32_t, std::uint32_t>> stack;
    for (const auto& t : tris)
      for (int k = 0; k < 3; ++k)
        if (t[k] < t[(k + 1) % 3]) stack.push_back({t[k], t[(k + 1) % 3]});
    legalize(stack);
  }

  /// Inserts point q (its id) where it lies strictly inside a triangle (else leaves it out and
  /// returns false), and flips its surroundings back to Delaunay.
  bool insert(std::uint32_t q) {
    const Vec2& x = p_[q];
    const std::size_t t = locate(x);
    if (t == kNone) return false;
    const auto [a, b, c] = tris[t];
    // Strictly inside, by a margin that keeps the three new triangles from being slivers.
    const double scale = (p_[b] - p_[a]).squaredNorm() + (p_[c] - p_[b]).squaredNorm() + (p_[a] - p_[c]).squaredNorm();
    const double tol = 1e-6 * scale;
    if (!(orient(p_[a], p_[b], x) > tol && orient(p_[b], p_[c], x) > tol && orient(p_[c], p_[a], x) > tol)) return false;
    unindex(t);
    set(t, {a, b, q});
    tris.push_back({});
    set(tris.size() - 1, {b, c, q});
    tris.push_back({});
    set(tris.size() - 1, {c, a, q});
    last_ = t;
    std::vector<std::pair<std::uint32_t, std::uint32_t>> stack{{a, b}, {b, c}, {c, a}};
    legalize(stack);
    return true;
  }

 private:
  static constexpr std::size_t kNone = ~std::size_t{0};
  static std::uint64_t key(std::uint32_t u, std::uint32_t v) { return (std::uint64_t{u} << 32) | v; }
  void index_edges() {
    edge_.clear();
    for (std::size_t t = 0; t < tris.size(); ++t)
      for (int k = 0; k < 3; ++k) edge_[key(tris[t][k], tris[t][(k + 1) % 3])] = t;
  }
  void unindex(std::size_t t) {
    for (int k = 0; k < 3; ++k) edge_.erase(key(tris[t][k], tris[t][(k + 1) % 3]));
  }
  void set(std::size_t t, const std::array<std::uint32_t, 3>& v) {
    tris[t] = v;
    for (int k = 0; k < 3; ++k) edge_[key(v[k], v[(k + 1) % 3])] = t;
  }
  /// The vertex of triangle t opposite its edge u -> v.
  std::uint32_t opposite(std::size_t t, std::uint32_t u) const {
    for (int k = 0; k < 3; ++k)
      if (tris[t][k] == u) return tris[t][(k + 2) % 3];
    return tris[t][0];
  }
  /// Flips the edges on the stack (and those their flips expose) that fail the circle test. A
  /// flip is made only where both new triangles are counterclockwise; the flips are capped so
  /// that rounding on nearly cocircular points cannot cycle.
  void legalize(std::vector<std::pair<std::uint32_t, std::uint32_t>>& stack) {
    std::size_t budget = 64 * tris.size() + 1024;
    while (!stack.empty() && budget-- > 0) {
      const auto [u, v] = stack.back();
      stack.pop_back();
      const auto f = edge_.find(key(u, v)), r = edge_.find(key(v, u));
      if (f == edge_.end() || r == edge_.end()) continue;  // the boundary, or flipped away
      const std::size_t t1 = f->second, t2 = r->second;
      const std::uint32_t c = opposite(t1, u), d = opposite(t2, v);
      if (!(in_circle(p_[u], p_[v], p_[c], p_[d]) > 0.0)) continue;
      if (!(orient(p_[u], p_[d], p_[c]) > 0.0 && orient(p_[d], p_[v], p_[c]) > 0.0)) continue;
      unindex(t1);
      unindex(t2);
      set(t1, {u, d, c});
      set(t2, {d, v, c});
      stack.push_back({u, d});
      stack.push_back({d, v});
      stack.push_back({v, c});
      stack.push_back({c, u});
    }
  }
  /// The triangle that holds x: a walk from the last insertion towards x, across the edge x
  /// lies beyond, and where the walk reaches the boundary (the region is not convex) a search of
  /// every triangle.
  std::size_t locate(const Vec2& x) {
    std::size_t t = last_ < tris.size() ? last_ : 0;
    for (std::size_t steps = 0; steps < tris.size() + 8; ++steps) {
      int beyond = -1;
      for (int k = 0; k < 3; ++k)
        if (orient(p_[tris[t][k]], p_[tris[t][(k + 1) % 3]], x) < 0.0) beyond = k;
      if (beyond < 0) return t;
      const auto r = edge_.find(key(tris[t][(beyond + 1) % 3], tris[t][beyond]));
      if (r == edge_.end()) break;
      t = r->second;
    }
    for (std::size_t s = 0; s < tris.size(); ++s) {
      const auto& v = tris[s];
      if (in_or_on(p_[v[0]], p_[v[1]], p_[v[2]], x)) return s;
    }
    return kNone;
  }

  const std::vector<Vec2>& p_;
  std::unordered_map<std::uint64_t, std::size_t> edge_;
  std::size_t last_ = 0;
};

/// Joins hole `hole` (point ids, clockwise) to the polygon `poly` (counterclockwise) by a bridge
/// from the hole's rightmost point to a point of poly it sees (Eberly, "Triangulation by ear
/// clipping", 2002: along the ray to +x, the nearer end of the edge it meets, or the reflex point
/// inside that triangle closest in angle to the ray). False if the ray meets no edge.
bool bridge_hole(std::vector<std::uint32_t>& poly, const std::vector<std::uint32_t>& hole, const std::vector<Vec2>& p) {
  std::size_t m = 0;
  for (std::size_t i = 1; i < hole.size(); ++i)
    if (p[hole[i]].x() > p[hole[m]].x() || (p[hole[i]].x() == p[hole[m]].x() && p[hole[i]].y() < p[hole[m]].y())) m = i;
  const Vec2 M = p[hole[m]];
  const std::size_t n = poly.size();
  double best = std::numeric_limits<double>::infinity();
  std::size_t vis = n;  // the visible point's place in poly
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2 &a = p[poly[i]], &b = p[poly[(i + 1) % n]];
    // Edges from below to above M's height or back (the polygon's interior is left of them).
    if ((a.y() <= M.y()) == (b.y() <= M.y())) continue;
    const double x = a.x() + (M.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
    if (x < M.x() || x >= best) continue;
    best = x;
    vis = a.x() > b.x() ? i : (i + 1) % n;
    if (x == a.x() && a.y() == M.y()) vis = i;
    if (x == b.x() && b.y() == M.y()) vis = (i + 1) % n;
  }
  if (vis == n) return false;
  // A reflex point of poly inside the triangle (M, ray's hit, vis) would block the bridge: take
  // the one nearest in angle to the ray.
  const Vec2 I(best, M.y()), P = p[poly[vis]];
  const bool ccw = orient(M, I, P) > 0.0;
  double best_tan = std::numeric_limits<double>::infinity(), best_d = best_tan;
  for (std::size_t i = 0; i < n; ++i) {
    if (i == vis) continue;
    const Vec2& r = p[poly[i]];
    if (r == P || !(orient(p[poly[(i + n - 1) % n]], r, p[poly[(i + 1) % n]]) < 0.0)) continue;
    const double o1 = orient(M, I, r), o2 = orient(I, P, r), o3 = orient(P, M, r);
    const bool in = ccw ? (o1 >= 0 && o2 >= 0 && o3 >= 0) : (o1 <= 0 && o2 <= 0 && o3 <= 0);
    if (!in || !(r.x() > M.x())) continue;
    const double tan = std::fabs(r.y() - M.y()) / (r.x() - M.x()), d = (r - M).squaredNorm();
    if (tan < best_tan || (tan == best_tan && d < best_d)) best_tan = tan, best_d = d, vis = i;
  }
  std::vector<std::uint32_t> out;
  out.reserve(n + hole.size() + 2);
  out.insert(out.end(), poly.begin(), poly.begin() + static_cast<std::ptrdiff_t>(vis) + 1);
  for (std::size_t k = 0; k <= hole.size(); ++k) out.push_back(hole[(m + k) % hole.size()]);
  out.insert(out.end(), poly.begin() + static_cast<std::ptrdiff_t>(vis), poly.end());
  poly.swap(out);
  return true;
}

}  // namespace

RegionTriangulation triangulate_region(const std::vector<std::vector<Eigen::Vector2d>>& loops, double spacing) {
  RegionTriangulation out;
  // Coordinates in units of the spacing (or of the region's size), about the region's centre:
  // the predicates compare products of a few such numbers.
  Eigen::AlignedBox2d box;
  std::size_t total = 0;
  for (const auto& l : loops) {
    for (const Vec2& q : l) box.extend(q);
    total += l.size();
  }
  if (total < 3) return out;
  const Vec2 centre = box.center();
  const double unit = spacing > 0.0 ? spacing : std::max(box.sizes().maxCoeff(), 1e-300);
  std::vector<Vec2> pts;
  pts.reserve(total);
  std::vector<std::vector<std::uint32_t>> ids(loops.size());
  std::vector<std::vector<Vec2>> local(loops.size());
  for (std::size_t l = 0; l < loops.size(); ++l)
    for (const Vec2& q : loops[l]) {
      ids[l].push_back(static_cast<std::uint32_t>(pts.size()));
      pts.push_back((q - centre) / unit);
      local[l].push_back(pts.back());
    }
  // Outer loops (counterclockwise) and the holes each holds: a hole goes to the smallest outer
  // loop around one of its points that the outer loop does not share.
  std::vector<double> area(loops.size());
  std::vector<std::size_t> outers;
  for (std::size_t l = 0; l < loops.size(); ++l) {
    area[l] = loops[l].size() >= 3 ? signed_area(local[l]) : 0.0;
    if (area[l] > 0.0) outers.push_back(l);
  }
  std::vector<std::vector<std::size_t>> holes_of(loops.size());
  Triangulation tri(pts);
  for (std::size_t l = 0; l < loops.size(); ++l) {
    if (area[l] > 0.0 || loops[l].size() < 3) continue;
    std::size_t owner = loops.size();
    for (std::size_t o : outers) {
      const auto& ol = local[o];
      const auto probe = std::find_if(local[l].begin(), local[l].end(),
                                      [&](const Vec2& q) { return std::find(ol.begin(), ol.end(), q) == ol.end(); });
      if (probe == local[l].end() || !inside_polygon(*probe, ol)) continue;
      if (owner == loops.size() || area[o] < area[owner]) owner = o;
    }
    if (owner < loops.size()) holes_of[owner].push_back(l);
    else tri.close_on_its_own(ids[l]);
  }
  // Each loop's rightmost x: holes are bridged from the rightmost on.
  std::vector<double> right(loops.size(), -std::numeric_limits<double>::infinity());
  for (std::size_t l = 0; l < loops.size(); ++l)
    for (const Vec2& q : local[l]) right[l] = std::max(right[l], q.x());
  for (std::size_t o : outers) {
    std::vector<std::uint32_t> poly = ids[o];
    auto& hs = holes_of[o];
    std::sort(hs.begin(), hs.end(), [&](std::size_t a, std::size_t b) { return right[a] > right[b]; });
    for (std::size_t h : hs)
      if (!bridge_hole(poly, ids[h], pts)) tri.close_on_its_own(ids[h]);
    tri.ear_clip(poly);
  }
  tri.make_delaunay();
  if (spacing > 0.0) {
    // The lattice over the region's box (unit spacing here), its points half a spacing or more
    // from every loop edge.
    std::vector<std::pair<Vec2, Vec2>> edges;
    for (const auto& l : local)
      for (std::size_t i = 0; i < l.size(); ++i) edges.push_back({l[i], l[(i + 1) % l.size()]});
    const Vec2 lo = (box.min() - centre) / unit, hi = (box.max() - centre) / unit;
    const double dy = std::sqrt(3.0) / 2.0;
    const long rows = static_cast<long>(std::floor((hi.y() - lo.y()) / dy));
    const long cols = static_cast<long>(std::floor(hi.x() - lo.x()));
    for (long j = 1; j <= rows; ++j)
      for (long i = 0; i <= cols; ++i) {
        const Vec2 q(lo.x() + i + ((j & 1) ? 0.5 : 0.0), lo.y() + j * dy);
        bool clear = true;
        for (const auto& [a, b] : edges)
          if (segment_distance2(q, a, b) < 0.25) {
            clear = false;
            break;
          }
        if (!clear) continue;
        pts.push_back(q);  // the triangulation reads pts by reference
        if (tri.insert(static_cast<std::uint32_t>(pts.size() - 1))) {
          out.interior.push_back(centre + unit * q);
        } else {
          pts.pop_back();
        }
      }
  }
  out.triangles = std::move(tri.tris);
  out.forced = tri.forced;
  return out;
}

SurfaceMesh cut_mesh(const SurfaceMesh& mesh, const Vec3f& point, const Vec3f& normal, std::vector<float>& side,
                     std::size_t* caps_from) {
  SurfaceMesh out;
  side.clear();
  const std::size_t nv = mesh.vertices.size();
  const Eigen::Vector3d n = normal.cast<double>().normalized(), o = point.cast<double>();
  Eigen::AlignedBox3d box;
  for (const Vec3f& v : mesh.vertices) box.extend(v.cast<double>());
  const double eps = nv > 0 ? 1e-6 * box.diagonal().norm() : 0.0;
  // Each vertex above (+1), below (-1) or on (0) the plane.
  std::vector<double> d(nv);
  std::vector<int> cls(nv);
  for (std::size_t v = 0; v < nv; ++v) {
    d[v] = (mesh.vertices[v].cast<double>() - o).dot(n);
    cls[v] = d[v] > eps ? 1 : (d[v] < -eps ? -1 : 0);
  }
  // Points: the mesh's vertices, then one per edge the plane crosses (both triangles of the edge
  // share it).
  std::vector<Vec3f> pos(mesh.vertices.begin(), mesh.vertices.end());
  std::unordered_map<std::uint64_t, std::uint32_t> crossing;
  auto cross = [&](std::uint32_t a, std::uint32_t b) {
    const std::uint64_t k = (std::uint64_t{std::min(a, b)} << 32) | std::max(a, b);
    auto [it, fresh] = crossing.try_emplace(k, static_cast<std::uint32_t>(pos.size()));
    if (fresh) {
      const std::uint32_t lo = std::min(a, b), hi = std::max(a, b);  // the same arithmetic from either triangle
      const double t = d[lo] / (d[lo] - d[hi]);
      const Eigen::Vector3d A = mesh.vertices[lo].cast<double>(), B = mesh.vertices[hi].cast<double>();
      pos.push_back((A + t * (B - A)).cast<float>());
    }
    return it->second;
  };
  // The pieces' triangles in points' ids, with their side (0: above).
  struct Piece {
    Triangle t;
    int side;
  };
  std::vector<Piece> pieces;
  pieces.reserve(mesh.triangles.size() + mesh.triangles.size() / 8);
  for (const Triangle& t : mesh.triangles) {
    const int c0 = cls[t[0]], c1 = cls[t[1]], c2 = cls[t[2]];
    const bool above = c0 > 0 || c1 > 0 || c2 > 0, below = c0 < 0 || c1 < 0 || c2 < 0;
    if (!(above && below)) {
      int s = above ? 0 : 1;
      if (!above && !below) {  // in the plane: the piece whose outside it faces
        const Vec3f nt = (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
        s = nt.cast<double>().dot(n) > 0.0 ? 1 : 0;
      }
      pieces.push_back({t, s});
      continue;
    }
    // Clipped into the part above and the part below (in the triangle's order; a vertex on the
    // plane goes to both), each a triangle or a quadrilateral.
    std::uint32_t up[4], down[4];
    int nu = 0, nd = 0;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[k], b = t[(k + 1) % 3];
      if (cls[a] >= 0) up[nu++] = a;
      if (cls[a] <= 0) down[nd++] = a;
      if (cls[a] * cls[b] < 0) {
        const std::uint32_t x = cross(a, b);
        up[nu++] = x;
        down[nd++] = x;
      }
    }
    auto emit = [&](const std::uint32_t* q, int m, int s) {
      if (m == 3) {
        pieces.push_back({{q[0], q[1], q[2]}, s});
        return;
      }
      // A quadrilateral: split along its shorter diagonal.
      const bool d02 = (pos[q[2]] - pos[q[0]]).squaredNorm() <= (pos[q[3]] - pos[q[1]]).squaredNorm();
      if (d02) {
        pieces.push_back({{q[0], q[1], q[2]}, s});
        pieces.push_back({{q[0], q[2], q[3]}, s});
      } else {
        pieces.push_back({{q[0], q[1], q[3]}, s});
        pieces.push_back({{q[1], q[2], q[3]}, s});
      }
    };
    emit(up, nu, 0);
    emit(down, nd, 1);
  }
  // Each side's copy of a point, made when the side first uses it.
  std::vector<std::int64_t> index[2] = {std::vector<std::int64_t>(pos.size(), -1),
                                        std::vector<std::int64_t>(pos.size(), -1)};
  auto vertex = [&](std::uint32_t g, int s) {
    std::int64_t& k = index[s][g];
    if (k < 0) {
      k = static_cast<std::int64_t>(out.vertices.size());
      out.vertices.push_back(pos[g]);
      side.push_back(s == 0 ? 1.0f : -1.0f);
    }
    return static_cast<std::uint32_t>(k);
  };
  for (const Piece& p : pieces)
    out.triangles.push_back({vertex(p.t[0], p.side), vertex(p.t[1], p.side), vertex(p.t[2], p.side)});
  if (caps_from) *caps_from = out.triangles.size();
  // The opening: edges a -> b of the upper piece whose reverse the lower piece has (and the upper
  // one does not), walked into loops; a point where loops touch has several outgoing edges, each
  // taken once. (An open mesh's own rim has no reverse at all and stays open.)
  std::vector<std::uint64_t> edges[2];
  for (const Piece& p : pieces)
    for (int k = 0; k < 3; ++k) edges[p.side].push_back((std::uint64_t{p.t[k]} << 32) | p.t[(k + 1) % 3]);
  for (auto& e : edges) std::sort(e.begin(), e.end());
  auto has = [&](int s, std::uint32_t a, std::uint32_t b) {
    return std::binary_search(edges[s].begin(), edges[s].end(), (std::uint64_t{a} << 32) | b);
  };
  std::unordered_map<std::uint32_t, std::vector<std::uint32_t>> outgoing;
  std::vector<std::uint32_t> starts;
  for (const Piece& p : pieces) {
    if (p.side != 0) continue;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = p.t[k], b = p.t[(k + 1) % 3];
      if (!has(0, b, a) && has(1, b, a)) {
        outgoing[a].push_back(b);
        starts.push_back(a);  // in triangle order: deterministic
      }
    }
  }
  std::vector<std::vector<std::uint32_t>> loops;  // points, in the upper piece's edge direction
  for (std::uint32_t start : starts) {
    std::vector<std::uint32_t> loop;
    std::uint32_t v = start;
    bool closed_loop = false;
    while (true) {
      auto it = outgoing.find(v);
      if (it == outgoing.end() || it->second.empty()) break;
      const std::uint32_t w = it->second.back();
      it->second.pop_back();
      loop.push_back(v);
      v = w;
      if (v == start) {
        closed_loop = true;
        break;
      }
    }
    // A chain that does not close (a cut through an open part, from rim to rim) is left open.
    if (loop.empty() || !closed_loop) continue;
    // A loop through a point twice (the pieces touch there) is split into simple loops.
    std::vector<std::uint32_t> stack;
    std::unordered_map<std::uint32_t, std::size_t> at;  // point -> its place on the stack
    for (std::uint32_t a : loop) {
      if (auto it = at.find(a); it != at.end()) {
        loops.emplace_back(stack.begin() + static_cast<std::ptrdiff_t>(it->second), stack.end());
        for (std::size_t q = it->second + 1; q < stack.size(); ++q) at.erase(stack[q]);
        stack.resize(it->second + 1);
        continue;
      }
      at[a] = stack.size();
      stack.push_back(a);
    }
    if (stack.size() >= 3) loops.push_back(std::move(stack));
  }
  if (loops.empty()) return out;
  // One triangulation of the loops in the plane (e1 x e2 = n; the upper piece's loops run
  // counterclockwise around the opening), the lower piece getting its triangles as they are, the
  // upper one reversed (its cap faces down). The lattice is 1.5 of the organ's mean edge apart:
  // on the 13,070-triangle liver's cut in scenes/liver_cut.json, 1,210 cap triangles a side (at
  // one mean edge 2,424, at two the 2,052-triangle liver's cap had a median quality under 0.5);
  // the rim's own edges, split by the plane, are shorter (1.6 against 3.7 mm there).
  const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  std::vector<std::vector<Eigen::Vector2d>> flat(loops.size());
  std::vector<std::uint32_t> flat_ids;  // the triangulation's loop ids -> points
  for (std::size_t l = 0; l < loops.size(); ++l)
    for (std::uint32_t g : loops[l]) {
      const Eigen::Vector3d q = pos[g].cast<double>() - o;
      flat[l].push_back({q.dot(e1), q.dot(e2)});
      flat_ids.push_back(g);
    }
  double organ_edge = 0.0;
  for (const Triangle& t : mesh.triangles) organ_edge += (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cast<double>().norm();
  organ_edge /= static_cast<double>(mesh.triangles.size());
  const RegionTriangulation cap = triangulate_region(flat, 1.5 * organ_edge);
  std::vector<std::uint32_t> inner[2];
  for (int s = 0; s < 2; ++s)
    for (const Eigen::Vector2d& q : cap.interior) {
      inner[s].push_back(static_cast<std::uint32_t>(out.vertices.size()));
      out.vertices.push_back((o + q.x() * e1 + q.y() * e2).cast<float>());
      side.push_back(s == 0 ? 1.0f : -1.0f);
    }
  for (int s = 0; s < 2; ++s)
    for (const auto& t : cap.triangles) {
      Triangle v;
      for (int k = 0; k < 3; ++k)
        v[k] = t[k] < flat_ids.size() ? static_cast<std::uint32_t>(index[s][flat_ids[t[k]]])
                                      : inner[s][t[k] - flat_ids.size()];
      if (s == 0) std::swap(v[1], v[2]);
      out.triangles.push_back(v);
    }
  return out;
}

}  // namespace hemo::apps
