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

/// The lattice blocks: one per grid cell near particles (cells -2..dims+1 of the grid), each
/// holding m^3 nodes, node (c m + l) at origin + (c m + l) dx.
class Blocks {
 public:
  Blocks(const UniformGrid& grid, int m) : m_(m), m3_(m * m * m), dims_(grid.dims()) {
    // Cells whose nodes can be inside the blood are within one cell of a particle's; a lattice
    // cube or edge the surface crosses starts at most one node below such a node, so one more cell
    // on the low side holds every cube and edge that the extraction visits.
    const auto occupied = grid.occupied_cells();
    const std::int64_t space = static_cast<std::int64_t>(dims_.x() + 4) * (dims_.y() + 4) * (dims_.z() + 4);
    // A dense table of the key space where it is small (a dense grid's), else a hash table. Either
    // way the blocks are numbered in key order.
    dense_ = space <= std::max<std::int64_t>(std::int64_t{1} << 22, 64 * static_cast<std::int64_t>(occupied.size()));
    if (dense_) {
      table_.assign(static_cast<std::size_t>(space), -1);
      for (const OccupiedCell& oc : occupied)
        for (int dz = -2; dz <= 1; ++dz)
          for (int dy = -2; dy <= 1; ++dy) {
            const std::int64_t k0 = key(oc.coords + Vec3i(-2, dy, dz));
            for (int dx = 0; dx < 4; ++dx) table_[k0 + dx] = 0;
          }
      for (std::int64_t k = 0; k < space; ++k)
        if (table_[k] == 0) {
          table_[k] = static_cast<std::int32_t>(cells_.size());
          cells_.push_back(decode(k));
        }
      return;
    }
    std::vector<std::int64_t> keys;
    keys.reserve(occupied.size() * 64);
    for (const OccupiedCell& oc : occupied)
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
    if (dense_) return table_[key(c)];
    const auto it = index_.find(key(c));
    return it == index_.end() ? -1 : static_cast<std::int64_t>(it->second);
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
  int m_, m3_;
  Vec3i dims_;
  std::vector<Vec3i> cells_;
  bool dense_ = false;
  std::vector<std::int32_t> table_;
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
  const float dx = R / static_cast<float>(m), inv_dx = 1.0f / dx, R2 = R * R, inv_R2 = 1.0f / R2;

  UniformGrid grid;
  GridSettings gs;
  gs.cell_size = R;
  gs.threads = s.threads;
  // The lattice lies on multiples of R in the world, not at the particles' minimum: the surface
  // of blood that stays put does not shift when blood elsewhere moves (no flicker in a film).
  gs.lattice_origin = true;
  if (Status st = grid.build(x, y, z, n, gs); !st) return Status::error("fluid surface: " + st.message());
  const Blocks blocks(grid, m);
  const std::size_t nb = blocks.count();
  const int m3 = blocks.m3();
  const Vec3f o = grid.origin();
  // In double: far from the origin a float product would round the node off the world lattice.
  const double ddx = static_cast<double>(R) / m;
  auto node_position = [&](const Vec3i& g) {
    return Vec3f(static_cast<float>(o.x() + g.x() * ddx), static_cast<float>(o.y() + g.y() * ddx),
                 static_cast<float>(o.z() + g.z() * ddx));
  };

  // The field at every node of every block: a node of cell c has all particles within R in the
  // cells c +- 1.
  std::vector<float> phi(nb * m3);
  const float *sx = grid.sorted_x(), *sy = grid.sorted_y(), *sz = grid.sorted_z();
  const int threads = threads_for(s.threads, nb * 8);
#pragma omp parallel num_threads(threads)
  {
    std::vector<float> px, py, pz, wsum, wx, wy, wz;
#pragma omp for schedule(dynamic, 16)
    for (std::int64_t b = 0; b < static_cast<std::int64_t>(nb); ++b) {
      const Vec3i c = blocks.cell(b);
      px.clear(), py.clear(), pz.clear();
      grid.for_each_neighbor_run(c, 1, [&](ParticleRange run) {
        px.insert(px.end(), sx + run.begin, sx + run.end);
        py.insert(py.end(), sy + run.begin, sy + run.end);
        pz.insert(pz.end(), sz + run.begin, sz + run.end);
      });
      // Each particle adds its weight to the block's nodes within R of it only: the nodes of its
      // box [x - R, x + R] that lie in this block.
      wsum.assign(m3, 0.0f), wx.assign(m3, 0.0f), wy.assign(m3, 0.0f), wz.assign(m3, 0.0f);
      const Vec3f corner = node_position(c * m);
      for (std::size_t j = 0; j < px.size(); ++j) {
        const Vec3f q(px[j], py[j], pz[j]);
        int lo[3], hi[3];
        bool empty = false;
        for (int a = 0; a < 3; ++a) {
          lo[a] = std::max(0, static_cast<int>(std::ceil((q[a] - R - corner[a]) * inv_dx)));
          hi[a] = std::min(m - 1, static_cast<int>(std::floor((q[a] + R - corner[a]) * inv_dx)));
          empty |= lo[a] > hi[a];
        }
        if (empty) continue;
        for (int lz = lo[2]; lz <= hi[2]; ++lz)
          for (int ly = lo[1]; ly <= hi[1]; ++ly) {
            const float ey = corner.y() + ly * dx - q.y(), ez = corner.z() + lz * dx - q.z();
            const float r2yz = ey * ey + ez * ez;
            if (r2yz >= R2) continue;
            int l = blocks.local(Vec3i(lo[0], ly, lz));
            for (int lx = lo[0]; lx <= hi[0]; ++lx, ++l) {
              const float ex = corner.x() + lx * dx - q.x();
              const float d2 = ex * ex + r2yz;
              if (d2 >= R2) continue;
              const float t = 1.0f - d2 * inv_R2, k = t * t * t;
              wsum[l] += k, wx[l] += k * q.x(), wy[l] += k * q.y(), wz[l] += k * q.z();
            }
          }
      }
      float* out_phi = phi.data() + b * m3;
      for (int lz = 0; lz < m; ++lz)
        for (int ly = 0; ly < m; ++ly)
          for (int lx = 0; lx < m; ++lx) {
            const int l = blocks.local(Vec3i(lx, ly, lz));
            float value = R;  // no particle within R: outside
            if (wsum[l] > 0.0f) {
              const Vec3f p = node_position(c * m + Vec3i(lx, ly, lz));
              const float iw = 1.0f / wsum[l];
              value = (p - Vec3f(wx[l] * iw, wy[l] * iw, wz[l] * iw)).norm() - r;
            }
            out_phi[l] = value;
          }
    }
  }
  // Which blocks hold inside (bit 0) and outside (bit 1) nodes: a cube or edge is crossed only
  // where both meet, and most blocks near blood lie wholly outside it (or inside a pool).
  std::vector<std::uint8_t> sign(nb);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t b = 0; b < static_cast<std::int64_t>(nb); ++b) {
    std::uint8_t f = 0;
    for (int l = 0; l < m3; ++l) f |= phi[b * m3 + l] < 0.0f ? 1 : 2;
    sign[b] = f;
  }
  // Blocks where a crossed cube or edge can start: both signs among the block and its upper
  // neighbours (b + {0,1}^3, which its cubes and edges reach; a missing block is outside).
  std::vector<std::uint8_t> crossed(nb);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t b = 0; b < static_cast<std::int64_t>(nb); ++b) {
    std::uint8_t f = sign[b];
    for (int k = 1; k < 8 && f != 3; ++k) {
      const std::int64_t q = blocks.find(blocks.cell(b) + Vec3i(k & 1, (k >> 1) & 1, (k >> 2) & 1));
      f |= q < 0 ? 2 : sign[q];
    }
    crossed[b] = f == 3;
  }
  // The 27 blocks around block b (index (dx+1) + 3 (dy+1) + 9 (dz+1); -1: none).
  auto neighbors = [&](std::size_t b, std::int64_t nbr[27]) {
    for (int k = 0; k < 27; ++k) {
      const Vec3i d(k % 3 - 1, (k / 3) % 3 - 1, k / 9 - 1);
      nbr[k] = d.isZero() ? static_cast<std::int64_t>(b) : blocks.find(blocks.cell(b) + d);
    }
  };
  // Slot of local node l (components -1..m) of the block whose neighbours are nbr; -1: none.
  auto slot_near = [&](const std::int64_t nbr[27], Vec3i l) -> std::int64_t {
    int k = 0, w = 1;
    for (int a = 0; a < 3; ++a, w *= 3) {
      const int d = l[a] < 0 ? -1 : (l[a] >= m ? 1 : 0);
      l[a] -= d * m;
      k += (d + 1) * w;
    }
    return nbr[k] < 0 ? -1 : nbr[k] * m3 + blocks.local(l);
  };

  // One vertex per lattice cube the surface crosses: the mean of its edge crossings.
  std::vector<std::int32_t> cube_vertex(nb * m3, -1);
  static constexpr int kEdges[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                        {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  std::int64_t nbr[27];
  // The block's nodes and its upper neighbours' first layers: (m + 1)^3 values, node l at
  // local(l) with stride m + 1.
  const int m1 = m + 1;
  std::vector<float> cube_phi(static_cast<std::size_t>(m1) * m1 * m1);
  std::vector<std::int32_t> lower_vertex(static_cast<std::size_t>(m1) * m1 * m1);
  auto local1 = [m1](int x, int y, int z) { return x + m1 * (y + m1 * z); };
  // Block b's values into cube_phi; with `vertices`, also its cube vertices and its lower
  // neighbours' last layers into lower_vertex (node l at local1(l + 1)).
  auto gather = [&](std::size_t b, bool vertices) {
    for (int lz = 0; lz <= m; ++lz)
      for (int ly = 0; ly <= m; ++ly)
        for (int lx = 0; lx <= m; ++lx) {
          const std::int64_t q = lx < m && ly < m && lz < m ? static_cast<std::int64_t>(b) * m3 + blocks.local(Vec3i(lx, ly, lz))
                                                             : slot_near(nbr, Vec3i(lx, ly, lz));
          cube_phi[local1(lx, ly, lz)] = q < 0 ? R : phi[q];
          if (!vertices) continue;
          const std::int64_t w = slot_near(nbr, Vec3i(lx - 1, ly - 1, lz - 1));
          lower_vertex[local1(lx, ly, lz)] = w < 0 ? -1 : cube_vertex[w];
        }
  };
  for (std::size_t b = 0; b < nb; ++b) {
    if (!crossed[b]) continue;
    neighbors(b, nbr);
    const Vec3i c = blocks.cell(b);
    gather(b, false);
    for (int lz = 0; lz < m; ++lz)
      for (int ly = 0; ly < m; ++ly)
        for (int lx = 0; lx < m; ++lx) {
          const Vec3i l(lx, ly, lz);
          float v[8];
          int inside = 0;
          for (int k = 0; k < 8; ++k) {
            v[k] = cube_phi[local1(lx + (k & 1), ly + ((k >> 1) & 1), lz + ((k >> 2) & 1))];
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
          cube_vertex[b * m3 + blocks.local(l)] = static_cast<std::int32_t>(out.vertices.size());
          out.vertices.push_back(node_position(c * m + l) + dx * local_pos);
        }
  }

  // One quad per crossed lattice edge, between the four cubes around it, facing the outside.
  std::size_t missing = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    if (!crossed[b]) continue;
    neighbors(b, nbr);
    gather(b, true);
    for (int lz = 0; lz < m; ++lz)
      for (int ly = 0; ly < m; ++ly)
        for (int lx = 0; lx < m; ++lx) {
          const Vec3i l(lx, ly, lz);
          const float v0 = cube_phi[local1(lx, ly, lz)];
          for (int a = 0; a < 3; ++a) {
            const Vec3i ea = Vec3i::Unit(a), eb = Vec3i::Unit((a + 1) % 3), ec = Vec3i::Unit((a + 2) % 3);
            const Vec3i l1 = l + ea;
            const float v1 = cube_phi[local1(l1.x(), l1.y(), l1.z())];
            if ((v0 < 0.0f) == (v1 < 0.0f)) continue;
            std::int32_t q[4];
            const Vec3i around[4] = {l, l - eb, l - eb - ec, l - ec};
            for (int i = 0; i < 4; ++i) q[i] = lower_vertex[local1(around[i].x() + 1, around[i].y() + 1, around[i].z() + 1)];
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

Status reconstruct_fluid_surface(const ParticleSet& ps, const FluidSurfaceSettings& settings, SurfaceMesh& out,
                                 FluidSurfaceStats* stats) {
  return reconstruct_fluid_surface(ps.data(Field::X), ps.data(Field::Y), ps.data(Field::Z), ps.size(), settings, out,
                                   stats);
}

}  // namespace hemo
