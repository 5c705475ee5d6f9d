// Blood surface: Zhu & Bridson's (2005) field on lattice blocks in the cells near particles,
// zero set by surface nets (Gibson 1998). See fluid_surface.hpp.
#include "hemo/fluid_surface.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <unordered_map>
#include <vector>

#include "hemo/grid.hpp"
#include "hemo/parallel.hpp"

namespace hemo {
namespace {

int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

/// The lattice blocks: one per grid cell near particles (cells -2..dims+1 of the grid), each
/// holding m^3 nodes, node (c m + l) at origin + (c m + l) dx.
class Blocks {
 public:
  Blocks(const UniformGrid& grid, int m) : grid_(grid), m_(m), m3_(m * m * m), dims_(grid.dims()) {
    // Cells whose nodes can be inside the blood are within one cell of a particle's; a lattice
    // cube or edge the surface crosses starts at most one node below such a node, so one more cell
    // on the low side holds every cube and edge that the extraction visits.
    std::vector<std::int64_t> keys;
    keys.reserve(grid.occupied_cells().size() * 64);
    for (const OccupiedCell& oc : grid.occupied_cells())
      for (int dz = -2; dz <= 1; ++dz)
        for (int dy = -2; dy <= 1; ++dy)
          for (int dx = -2; dx <= 1; ++dx) keys.push_back(key(oc.coords + Vec3i(dx, dy, dz)));
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    cells_.reserve(keys.size());
    index_.reserve(2 * keys.size());
    for (std::size_t b = 0; b < keys.size(); ++b) {
      cells_.push_back(decode(keys[b]));
      index_.emplace(keys[b], static_cast<std::uint32_t>(b));
    }
  }
  std::size_t count() const { return cells_.size(); }
  const Vec3i& cell(std::size_t b) const { return cells_[b]; }
  int m() const { return m_; }
  int m3() const { return m3_; }
  /// Block of a cell, or -1.
  std::int64_t find(const Vec3i& c) const {
    if ((c.array() < -2).any() || (c.array() > dims_.array() + 1).any()) return -1;
    const auto it = index_.find(key(c));
    return it == index_.end() ? -1 : static_cast<std::int64_t>(it->second);
  }
  /// Slot (block * m^3 + local) of global node g, or -1 if no block holds it.
  std::int64_t slot(const Vec3i& g) const {
    const Vec3i c(floor_div(g.x(), m_), floor_div(g.y(), m_), floor_div(g.z(), m_));
    const std::int64_t b = find(c);
    if (b < 0) return -1;
    const Vec3i l = g - c * m_;
    return b * m3_ + local(l);
  }
  int local(const Vec3i& l) const { return l.x() + m_ * (l.y() + m_ * l.z()); }

 private:
  std::int64_t key(const Vec3i& c) const {
    return (c.x() + 2) + static_cast<std::int64_t>(dims_.x() + 4) *
                             ((c.y() + 2) + static_cast<std::int64_t>(dims_.y() + 4) * (c.z() + 2));
  }
  Vec3i decode(std::int64_t k) const {
    const std::int64_t sx = dims_.x() + 4, sy = dims_.y() + 4;
    return Vec3i(static_cast<int>(k % sx) - 2, static_cast<int>((k / sx) % sy) - 2, static_cast<int>(k / (sx * sy)) - 2);
  }
  const UniformGrid& grid_;
  int m_, m3_;
  Vec3i dims_;
  std::vector<Vec3i> cells_;
  std::unordered_map<std::int64_t, std::uint32_t> index_;
};

}  // namespace

Status FluidSurfaceSettings::validate() const {
  if (!(particle_radius > 1e-7f && particle_radius < 10.0f))
    return Status::error("fluid surface: particle_radius must lie between 1e-7 and 10 m");
  const float R = support > 0.0f ? support : 4.0f * particle_radius;
  if (!(support == 0.0f || (support >= particle_radius && support <= 100.0f * particle_radius)))
    return Status::error("fluid surface: support must be 0 (4 r) or between r and 100 r");
  if (!(node_spacing == 0.0f || (node_spacing >= R / 64.0f && node_spacing <= R)))
    return Status::error("fluid surface: node_spacing must be 0 (r) or between support / 64 and support");
  return {};
}

Status reconstruct_fluid_surface(const float* x, const float* y, const float* z, std::size_t n,
                                 const FluidSurfaceSettings& s, SurfaceMesh& out, FluidSurfaceStats* stats) {
  const double t0 = omp_get_wtime();
  out.vertices.clear();
  out.triangles.clear();
  if (Status st = s.validate(); !st) return st;
  if (stats) *stats = FluidSurfaceStats{};
  if (n == 0) return {};
  const float r = s.particle_radius, R = s.support > 0.0f ? s.support : 4.0f * r;
  const int m = std::clamp(static_cast<int>(std::lround(R / (s.node_spacing > 0.0f ? s.node_spacing : r))), 1, 64);
  const float dx = R / static_cast<float>(m), R2 = R * R, inv_R2 = 1.0f / R2;

  UniformGrid grid;
  GridSettings gs;
  gs.cell_size = R;
  gs.threads = s.threads;
  if (Status st = grid.build(x, y, z, n, gs); !st) return Status::error("fluid surface: " + st.message());
  const Blocks blocks(grid, m);
  const std::size_t nb = blocks.count();
  const int m3 = blocks.m3();
  const Vec3f o = grid.origin();
  auto node_position = [&](const Vec3i& g) {
    return Vec3f(o.x() + static_cast<float>(g.x()) * dx, o.y() + static_cast<float>(g.y()) * dx,
                 o.z() + static_cast<float>(g.z()) * dx);
  };

  // The field at every node of every block: a node of cell c has all particles within R in the
  // cells c +- 1.
  std::vector<float> phi(nb * m3);
  const float *sx = grid.sorted_x(), *sy = grid.sorted_y(), *sz = grid.sorted_z();
  const int threads = threads_for(s.threads, nb * 8);
#pragma omp parallel num_threads(threads)
  {
    std::vector<float> px, py, pz;
#pragma omp for schedule(dynamic, 16)
    for (std::int64_t b = 0; b < static_cast<std::int64_t>(nb); ++b) {
      const Vec3i c = blocks.cell(b);
      px.clear(), py.clear(), pz.clear();
      grid.for_each_neighbor_run(c, 1, [&](ParticleRange run) {
        px.insert(px.end(), sx + run.begin, sx + run.end);
        py.insert(py.end(), sy + run.begin, sy + run.end);
        pz.insert(pz.end(), sz + run.begin, sz + run.end);
      });
      float* out_phi = phi.data() + b * m3;
      for (int lz = 0; lz < m; ++lz)
        for (int ly = 0; ly < m; ++ly)
          for (int lx = 0; lx < m; ++lx) {
            const Vec3f p = node_position(c * m + Vec3i(lx, ly, lz));
            float w = 0.0f, ax = 0.0f, ay = 0.0f, az = 0.0f;
            for (std::size_t j = 0; j < px.size(); ++j) {
              const float ex = px[j] - p.x(), ey = py[j] - p.y(), ez = pz[j] - p.z();
              const float d2 = ex * ex + ey * ey + ez * ez;
              if (d2 >= R2) continue;
              const float q = 1.0f - d2 * inv_R2, k = q * q * q;
              w += k, ax += k * px[j], ay += k * py[j], az += k * pz[j];
            }
            float value = R;  // no particle within R: outside
            if (w > 0.0f) {
              const float iw = 1.0f / w;
              value = (p - Vec3f(ax * iw, ay * iw, az * iw)).norm() - r;
            }
            out_phi[blocks.local(Vec3i(lx, ly, lz))] = value;
          }
    }
  }
  auto value_at = [&](const Vec3i& g) {
    const std::int64_t k = blocks.slot(g);
    return k < 0 ? R : phi[k];
  };

  // One vertex per lattice cube the surface crosses: the mean of its edge crossings.
  std::vector<std::int32_t> cube_vertex(nb * m3, -1);
  static constexpr int kEdges[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                        {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (std::size_t b = 0; b < nb; ++b) {
    const Vec3i c = blocks.cell(b);
    for (int lz = 0; lz < m; ++lz)
      for (int ly = 0; ly < m; ++ly)
        for (int lx = 0; lx < m; ++lx) {
          const Vec3i g = c * m + Vec3i(lx, ly, lz);
          float v[8];
          const bool interior = lx < m - 1 && ly < m - 1 && lz < m - 1;
          int inside = 0;
          for (int k = 0; k < 8; ++k) {
            const Vec3i d(k & 1, (k >> 1) & 1, (k >> 2) & 1);
            v[k] = interior ? phi[b * m3 + blocks.local(Vec3i(lx, ly, lz) + d)] : value_at(g + d);
            inside += v[k] < 0.0f;
          }
          if (inside == 0 || inside == 8) continue;
          Vec3f sum = Vec3f::Zero();
          int crossings = 0;
          for (const auto& e : kEdges) {
            const float a = v[e[0]], bb = v[e[1]];
            if ((a < 0.0f) == (bb < 0.0f)) continue;
            const float t = a / (a - bb);
            const Vec3f pa(e[0] & 1, (e[0] >> 1) & 1, (e[0] >> 2) & 1), pb(e[1] & 1, (e[1] >> 1) & 1, (e[1] >> 2) & 1);
            sum += pa + t * (pb - pa);
            ++crossings;
          }
          const Vec3f local_pos = sum / static_cast<float>(crossings);
          cube_vertex[b * m3 + blocks.local(Vec3i(lx, ly, lz))] = static_cast<std::int32_t>(out.vertices.size());
          out.vertices.push_back(node_position(g) + dx * local_pos);
        }
  }

  // One quad per crossed lattice edge, between the four cubes around it, facing the outside.
  auto vertex_of = [&](const Vec3i& g) -> std::int32_t {
    const std::int64_t k = blocks.slot(g);
    return k < 0 ? -1 : cube_vertex[k];
  };
  std::size_t missing = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    const Vec3i c = blocks.cell(b);
    for (int lz = 0; lz < m; ++lz)
      for (int ly = 0; ly < m; ++ly)
        for (int lx = 0; lx < m; ++lx) {
          const Vec3i g = c * m + Vec3i(lx, ly, lz);
          const float v0 = phi[b * m3 + blocks.local(Vec3i(lx, ly, lz))];
          for (int a = 0; a < 3; ++a) {
            const Vec3i ea = Vec3i::Unit(a), eb = Vec3i::Unit((a + 1) % 3), ec = Vec3i::Unit((a + 2) % 3);
            const float v1 = value_at(g + ea);
            if ((v0 < 0.0f) == (v1 < 0.0f)) continue;
            std::int32_t q[4] = {vertex_of(g), vertex_of(g - eb), vertex_of(g - eb - ec), vertex_of(g - ec)};
            if (q[0] < 0 || q[1] < 0 || q[2] < 0 || q[3] < 0) {
              ++missing;  // cannot happen for the blocks above; counted, not silently mended
              continue;
            }
            // (q0, q1, q2, q3) faces +a: right for an edge leaving the blood along +a.
            if (!(v0 < 0.0f)) std::swap(q[1], q[3]);
            const auto u = [&](int i) { return static_cast<std::uint32_t>(q[i]); };
            const float d02 = (out.vertices[q[0]] - out.vertices[q[2]]).squaredNorm();
            const float d13 = (out.vertices[q[1]] - out.vertices[q[3]]).squaredNorm();
            if (d02 <= d13) {
              out.triangles.push_back({u(0), u(1), u(2)});
              out.triangles.push_back({u(0), u(2), u(3)});
            } else {
              out.triangles.push_back({u(0), u(1), u(3)});
              out.triangles.push_back({u(1), u(2), u(3)});
            }
          }
        }
  }
  if (missing > 0)
    return Status::error("fluid surface: " + std::to_string(missing) + " crossed lattice edges lack a cube vertex (internal error)");
  if (stats) {
    stats->nodes = nb * m3;
    stats->vertices = out.vertices.size();
    stats->triangles = out.triangles.size();
    stats->ms = 1e3 * (omp_get_wtime() - t0);
  }
  return {};
}

}  // namespace hemo
