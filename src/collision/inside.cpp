// Inside test for closed surfaces by ray parity, independent of the collision detectors.
// Three axis-aligned rays (+x, +y, +z) per point, each counting a ray through an edge or vertex
// exactly once where the surface crosses it (a tie rule, below); the majority vote of the three
// is kept against what the rule cannot settle (a point on the surface itself).
#include <algorithm>
#include <cmath>

#include "hemo/collision.hpp"
#include "hemo/parallel.hpp"

namespace hemo {
namespace {

struct Grid2D {
  int u, v;          // the two axes of the plane the ray crosses
  double lo_u, lo_v, cell;
  int nu, nv;
  std::vector<std::uint32_t> start, items;
};

Grid2D build(const TissueSurface& s, int axis) {
  Grid2D g;
  g.u = (axis + 1) % 3;
  g.v = (axis + 2) % 3;
  const auto V = s.vertices();
  const auto F = s.triangles();
  double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
  for (const Vec3f& p : V) {
    lo[0] = std::min(lo[0], double(p[g.u])); hi[0] = std::max(hi[0], double(p[g.u]));
    lo[1] = std::min(lo[1], double(p[g.v])); hi[1] = std::max(hi[1], double(p[g.v]));
  }
  const int side = std::max(1, static_cast<int>(std::sqrt(static_cast<double>(F.size()))));
  g.cell = std::max((hi[0] - lo[0]), (hi[1] - lo[1])) / side + 1e-12;
  g.lo_u = lo[0];
  g.lo_v = lo[1];
  g.nu = static_cast<int>((hi[0] - lo[0]) / g.cell) + 1;
  g.nv = static_cast<int>((hi[1] - lo[1]) / g.cell) + 1;
  // Two-pass counting sort of (cell, triangle) entries: no per-cell allocations.
  auto cell_range = [&](std::uint32_t t, int& i0, int& i1, int& j0, int& j1) {
    double a0 = 1e300, a1 = -1e300, b0 = 1e300, b1 = -1e300;
    for (int k = 0; k < 3; ++k) {
      const Vec3f& p = V[F[t][k]];
      a0 = std::min(a0, double(p[g.u])); a1 = std::max(a1, double(p[g.u]));
      b0 = std::min(b0, double(p[g.v])); b1 = std::max(b1, double(p[g.v]));
    }
    i0 = static_cast<int>((a0 - g.lo_u) / g.cell); i1 = static_cast<int>((a1 - g.lo_u) / g.cell);
    j0 = static_cast<int>((b0 - g.lo_v) / g.cell); j1 = static_cast<int>((b1 - g.lo_v) / g.cell);
  };
  g.start.assign(static_cast<std::size_t>(g.nu) * g.nv + 1, 0);
  for (std::uint32_t t = 0; t < F.size(); ++t) {
    int i0, i1, j0, j1;
    cell_range(t, i0, i1, j0, j1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) ++g.start[static_cast<std::size_t>(j) * g.nu + i + 1];
  }
  for (std::size_t c = 1; c < g.start.size(); ++c) g.start[c] += g.start[c - 1];
  g.items.resize(g.start.back());
  std::vector<std::uint32_t> cursor(g.start.begin(), g.start.end() - 1);
  for (std::uint32_t t = 0; t < F.size(); ++t) {
    int i0, i1, j0, j1;
    cell_range(t, i0, i1, j0, j1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) g.items[cursor[static_cast<std::size_t>(j) * g.nu + i]++] = t;
  }
  return g;
}

/// Parity of the crossings of the ray from p along +axis.
bool odd_crossings(const TissueSurface& s, const Grid2D& g, int axis, const Vec3d& p) {
  // Cells as doubles first: a point far from the surface (a host may ask about any point) has a
  // cell number beyond an int.
  const double ci = std::floor((p[g.u] - g.lo_u) / g.cell), cj = std::floor((p[g.v] - g.lo_v) / g.cell);
  if (!(ci >= 0.0 && cj >= 0.0 && ci < g.nu && cj < g.nv)) return false;  // also NaN
  const int i = static_cast<int>(ci), j = static_cast<int>(cj);
  const auto V = s.vertices();
  const auto F = s.triangles();
  const std::size_t b = static_cast<std::size_t>(j) * g.nu + i;
  int count = 0;
  for (std::uint32_t k = g.start[b]; k < g.start[b + 1]; ++k) {
    const Triangle& f = F[g.items[k]];
    const Vec3d A = V[f[0]].cast<double>(), B = V[f[1]].cast<double>(), C = V[f[2]].cast<double>();
    // 2D barycentric coordinates of (p_u, p_v) in the projected triangle.
    const double ax = A[g.u] - p[g.u], ay = A[g.v] - p[g.v];
    const double bx = B[g.u] - p[g.u], by = B[g.v] - p[g.v];
    const double cx = C[g.u] - p[g.u], cy = C[g.v] - p[g.v];
    const double w0 = bx * cy - by * cx, w1 = cx * ay - cy * ax, w2 = ax * by - ay * bx;
    const double sum = w0 + w1 + w2;
    if (sum == 0.0) continue;  // parallel to the ray
    // Inside the triangle made counterclockwise (o = -1 reverses it), a point on an edge or
    // vertex counted as the point moved by (e, e^2) for an infinitesimal e would be: on edge
    // d = Q - P when d_v < 0, or d_v = 0 and d_u > 0. So a ray through an edge or vertex that two
    // triangles share is counted once where the surface crosses it and twice or not at all where
    // it folds back (a silhouette). The signs are those of exact arithmetic: the coordinates are
    // floats, their differences exact in double where they are of like size (always, near a
    // surface a ray can meet), the products of two such exact too, and the rounded difference of
    // two products keeps its sign and its zero.
    const double o = sum > 0.0 ? 1.0 : -1.0;
    auto claims = [o](double w, double du, double dv) {
      w *= o, du *= o, dv *= o;
      return w > 0.0 || (w == 0.0 && (dv < 0.0 || (dv == 0.0 && du > 0.0)));
    };
    if (!(claims(w0, cx - bx, cy - by) && claims(w1, ax - cx, ay - cy) && claims(w2, bx - ax, by - ay))) continue;
    const double h = (w0 * A[axis] + w1 * B[axis] + w2 * C[axis]) / sum;  // crossing coordinate
    count += h > p[axis];
  }
  return count & 1;
}

}  // namespace

std::size_t count_inside(const TissueSurface& surface, const float* x, const float* y, const float* z,
                         std::size_t n, std::vector<std::uint8_t>* inside) {
  if (inside) inside->assign(n, 0);
  if (surface.triangle_count() == 0 || n == 0) return 0;
  const Grid2D g[3] = {build(surface, 0), build(surface, 1), build(surface, 2)};
  std::size_t total = 0;
#pragma omp parallel for num_threads(threads_for(0, n)) reduction(+ : total) schedule(static)
  for (std::int64_t i = 0; i < static_cast<std::int64_t>(n); ++i) {
    const Vec3d p(x[i], y[i], z[i]);
    const int votes = odd_crossings(surface, g[0], 0, p) + odd_crossings(surface, g[1], 1, p) +
                      odd_crossings(surface, g[2], 2, p);
    const bool in = votes >= 2;
    if (inside) (*inside)[i] = in;
    total += in;
  }
  return total;
}

}  // namespace hemo
