#include "hemo/boundary.hpp"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <numbers>

#include "../collision/simd.hpp"
#include "hemo/parallel.hpp"

namespace hemo {
namespace {

constexpr int kMaxSamplesPerEdge = 256;
constexpr std::uint64_t kNoKey = ~std::uint64_t{0};
// The binned position arrays end in this many samples far from everything, so that the
// neighbour scan reads whole blocks of eight.
constexpr std::size_t kScanPad = 8;

}  // namespace

float boundary_strength(const CubicSplineKernel& fluid, const CubicSplineKernel& sheet, float distance) {
  // Simpson's rule on [a, b] of f.
  auto integrate = [](double a, double b, auto&& f) {
    constexpr int kIntervals = 2000;  // even
    if (b <= a) return 0.0;
    const double step = (b - a) / kIntervals;
    double sum = f(a) + f(b);
    for (int k = 1; k < kIntervals; ++k) sum += (k % 2 ? 4.0 : 2.0) * f(a + k * step);
    return sum * step / 3.0;
  };
  const double z = distance, h = fluid.support(), hb = sheet.support();
  // Half-space beyond the plane: shells of radius u > z cut by it, cap area 2 pi u (u - z).
  const double missing = integrate(z, h, [&](double u) { return fluid.value(float(u)) * 2.0 * std::numbers::pi * u * (u - z); });
  // Sheet with areal sample density n: density n int W_b dA at height z, volume 1 / (n int W_b dA)
  // (the samples' volumes are summed with their own kernel); the plane integrals in polar form,
  // u^2 = rho^2 + z^2 (the 2 pi cancels).
  const double sheet_density = integrate(z, hb, [&](double u) { return sheet.value(float(u)) * u; }) /
                               integrate(0.0, hb, [&](double u) { return sheet.value(float(u)) * u; });
  return sheet_density > 0.0 ? static_cast<float>(missing / sheet_density) : 0.0f;
}

void BoundarySamples::resample(const TissueSurface& surface, float spacing) {
  tri_.clear();
  bary_.clear();
  first_.assign(surface.triangle_count() + 1, 0);
  const auto verts = surface.vertices();
  const auto tris = surface.triangles();
  for (std::size_t t = 0; t < tris.size(); ++t) {
    first_[t] = static_cast<std::uint32_t>(tri_.size());
    if (surface.degenerate(t)) continue;
    const Vec3f a = verts[tris[t][0]], b = verts[tris[t][1]], c = verts[tris[t][2]];
    const float area = 0.5f * (b - a).cross(c - a).norm();
    const float longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    // n^2 samples, one per sub-triangle of an n-fold subdivision: about one sample per spacing^2
    // of area, and at most 2 spacings apart along the longest edge (slivers).
    const float want = std::max(std::sqrt(area) / spacing, 0.5f * longest / spacing);
    const int n = std::clamp(static_cast<int>(std::ceil(want)), 1, kMaxSamplesPerEdge);
    const float inv = 1.0f / (3.0f * n);
    for (int j = 0; j < n; ++j)
      for (int i = 0; i + j < n; ++i) {
        // Centroids of the upward and downward sub-triangles of lattice cell (i, j).
        const float u = (3 * i + 1) * inv, v = (3 * j + 1) * inv;
        tri_.push_back(static_cast<std::uint32_t>(t));
        bary_.emplace_back(1.0f - u - v, u, v);
        if (i + j + 1 < n) {
          const float u2 = (3 * i + 2) * inv, v2 = (3 * j + 2) * inv;
          tri_.push_back(static_cast<std::uint32_t>(t));
          bary_.emplace_back(1.0f - u2 - v2, u2, v2);
        }
      }
  }
  first_[tris.size()] = static_cast<std::uint32_t>(tri_.size());
  pos_.assign(tri_.size(), Vec3f::Zero());
  binned_reusable_ = false;
  cached_volume_.assign(tri_.size(), 0.0f);
  volume_stamp_.assign(tri_.size(), kNoKey);
  volume_shape_.assign(tri_.size(), kNoKey);
  volume_edges_.assign(tri_.size(), Vec3f::Zero());
  volume_normal_.assign(tri_.size(), Vec3f::Zero());
  topology_ = surface.topology_version();
  spacing_ = spacing;
}

void BoundarySamples::place(const TissueSurface& surface, float spacing, float dt, bool at_previous) {
  if (surface.topology_version() != topology_ || spacing != spacing_) resample(surface, spacing);
  // Volumes are cached per shape. The previous shape has no version of its own: unless it equals
  // the current one (a still tissue), it gets a key that never repeats, so nothing is reused.
  const bool still = surface.still();
  geometry_ = (!at_previous || still) ? surface.geometry_version() : fresh_key_--;
  if (geometry_ != last_geometry_) {
    ++shape_serial_;
    last_geometry_ = geometry_;
  }
  // Positions are computed in bind, only for triangles near the fluid.
  surface_ = &surface;
  at_previous_ = at_previous;
  dt_ = dt;
}

void BoundarySamples::set_velocities(const TissueSurface& surface, float dt) {
  const auto cur = surface.vertices();
  const auto prev = surface.previous_vertices();
  const auto tris = surface.triangles();
  const float inv_dt = dt > 0.0f ? 1.0f / dt : 0.0f;
  const std::int64_t nb = static_cast<std::int64_t>(bsrc_.size());
  still_ = surface.still();
  if (still_) {  // a still surface: one pass over its vertices
    std::fill(bvx_.begin(), bvx_.begin() + nb, 0.0f);
    std::fill(bvy_.begin(), bvy_.begin() + nb, 0.0f);
    std::fill(bvz_.begin(), bvz_.begin() + nb, 0.0f);
    return;
  }
#pragma omp parallel for num_threads(threads_for(threads_, static_cast<std::size_t>(nb) / 8)) schedule(static)
  for (std::int64_t b = 0; b < nb; ++b) {
    if (!used_[b]) continue;  // no fluid particle reads it
    const std::uint32_t k = bsrc_[b];
    const Triangle& f = tris[tri_[k]];
    const Vec3f& w = bary_[k];
    const Vec3f v = inv_dt * (w[0] * (cur[f[0]] - prev[f[0]]) + w[1] * (cur[f[1]] - prev[f[1]]) +
                              w[2] * (cur[f[2]] - prev[f[2]]));
    bvx_[b] = v.x();
    bvy_[b] = v.y();
    bvz_[b] = v.z();
  }
}

Status BoundarySamples::bind(const UniformGrid& grid, const CubicSplineKernel& kernel, int threads_req,
                             BoundaryStats& stats) {
  const double t0 = omp_get_wtime();
  const std::size_t nf = grid.particle_count();
  offsets_.assign(nf + 1, 0);
  indices_.clear();
  stats.samples = tri_.size();
  if (nf == 0 || tri_.empty()) {
    bsrc_.clear();
    binned_reusable_ = false;
    stats.ms += 1e3 * (omp_get_wtime() - t0);
    return {};
  }
  threads_ = threads_req;
  const int threads = threads_for(threads_req, nf);
  const float h = kernel.support(), h2 = h * h;
  const int reach = std::max(1, static_cast<int>(std::ceil(h / grid.cell_size() - 1e-4f)));
  pad_ = 2 * reach;
  const Vec3i dims = grid.dims();
  pad_dims_ = dims + Vec3i::Constant(2 * pad_);
  const Vec3f origin = grid.origin();
  const float inv = grid.inverse_cell_size();
  const std::uint64_t ex = pad_dims_.x(), ey = pad_dims_.y();
  const std::uint64_t cells = ex * ey * static_cast<std::uint64_t>(pad_dims_.z());

  if (!surface_) return Status::error("boundary samples: bind before place");
  const auto verts = at_previous_ ? surface_->previous_vertices() : surface_->vertices();
  const auto tris = surface_->triangles();
  const std::int64_t ns = static_cast<std::int64_t>(tri_.size());
  // The binning below depends only on the placed shape and the grid's frame. On a still surface
  // and a lattice-aligned grid (GridSettings::lattice_origin) the frame stays the same while the
  // fluid stays within the same cells, so the last binning is reused as it is; it then keeps
  // every sample of the padded frame (not only those near the fluid's blocks, which move).
  const BinFrame frame{origin, dims, grid.cell_size(), pad_, geometry_, at_previous_};
  const bool reuse = binned_reusable_ && frame == binned_frame_;
  stats.binnings_reused += reuse;
  if (!reuse) {
    const bool keep_all = surface_->still();
    // Key of every sample in the padded frame, or kNoKey when it is too far from the fluid.
    // Triangles whose box misses the padded grid are skipped whole (their samples not even placed).
    scratch_keys_.assign(ns, kNoKey);
    bsrc_.clear();
    const Vec3f box_lo = origin - Vec3f::Constant(pad_ * grid.cell_size());
    const Vec3f box_hi = origin + (dims + Vec3i::Constant(pad_)).cast<float>() * grid.cell_size();
    // Coarse occupancy: blocks of kBlock^3 padded cells holding fluid, dilated by one block, so a
    // triangle that touches no marked block has no sample within 2h of any particle (a sample's
    // volume needs its own neighbours within h). A block is as long as the padding (2 reach cells):
    // a sample within 2h of a particle lies in the particle's block or the next one. (Blocks of 4
    // cells binned 79k samples in the realtime bench, blocks of 2 binned 56k: same lists.)
    const int kBlock = pad_;
    const Vec3i bdims = (pad_dims_ + Vec3i::Constant(kBlock - 1)) / kBlock;
    const std::size_t nblocks = static_cast<std::size_t>(bdims.x()) * bdims.y() * bdims.z();
    auto block_index = [&](int i, int j, int k) {
      return static_cast<std::size_t>(i) + bdims.x() * (static_cast<std::size_t>(j) + static_cast<std::size_t>(bdims.y()) * k);
    };
    if (!keep_all) {  // keep_all bins every sample of the frame: no blocks needed
      block_seed_.assign(nblocks, 0);
      for (const OccupiedCell& cell : grid.occupied_cells()) {
        const Vec3i c = (cell.coords + Vec3i::Constant(pad_)) / kBlock;
        block_seed_[block_index(c.x(), c.y(), c.z())] = 1;
      }
      block_near_.assign(nblocks, 0);
      for (int k = 0; k < bdims.z(); ++k)
        for (int j = 0; j < bdims.y(); ++j)
          for (int i = 0; i < bdims.x(); ++i) {
            if (!block_seed_[block_index(i, j, k)]) continue;
            for (int dk = std::max(k - 1, 0); dk <= std::min(k + 1, bdims.z() - 1); ++dk)
              for (int dj = std::max(j - 1, 0); dj <= std::min(j + 1, bdims.y() - 1); ++dj)
                for (int di = std::max(i - 1, 0); di <= std::min(i + 1, bdims.x() - 1); ++di)
                  block_near_[block_index(di, dj, dk)] = 1;
          }
    }
    const float block_len = kBlock * grid.cell_size();
    const std::int64_t nt = static_cast<std::int64_t>(tris.size());
#pragma omp parallel for num_threads(threads) schedule(dynamic, 256) if (ns > 20000)
    for (std::int64_t t = 0; t < nt; ++t) {
      if (first_[t] == first_[t + 1]) continue;
      const Vec3f& a = verts[tris[t][0]];
      const Vec3f& b = verts[tris[t][1]];
      const Vec3f& c = verts[tris[t][2]];
      const Vec3f lo = a.cwiseMin(b).cwiseMin(c), hi = a.cwiseMax(b).cwiseMax(c);
      if ((hi.array() < box_lo.array()).any() || (lo.array() > box_hi.array()).any()) continue;
      if (!keep_all) {
        Vec3i b0, b1;
        for (int ax = 0; ax < 3; ++ax) {
          b0[ax] = std::clamp(static_cast<int>(std::floor((lo[ax] - box_lo[ax]) / block_len)), 0, bdims[ax] - 1);
          b1[ax] = std::clamp(static_cast<int>(std::floor((hi[ax] - box_lo[ax]) / block_len)), 0, bdims[ax] - 1);
        }
        bool near = false;
        for (int k = b0.z(); k <= b1.z() && !near; ++k)
          for (int j = b0.y(); j <= b1.y() && !near; ++j)
            for (int i = b0.x(); i <= b1.x() && !near; ++i) near = block_near_[block_index(i, j, k)] != 0;
        if (!near) continue;
      }
      for (std::uint32_t k = first_[t]; k < first_[t + 1]; ++k) {
        const Vec3f& w = bary_[k];
        const Vec3f p = w[0] * a + w[1] * b + w[2] * c;
        pos_[k] = p;
        std::uint64_t key = 0, stride = 1;
        for (int ax = 0; ax < 3; ++ax) {
          // Same arithmetic as UniformGrid::cell_of, shifted by the padding.
          const float q = std::floor((p[ax] - origin[ax]) * inv) + static_cast<float>(pad_);
          if (!(q >= 0.0f && q < static_cast<float>(pad_dims_[ax]))) {
            key = kNoKey;
            break;
          }
          key += stride * static_cast<std::uint64_t>(q);
          stride *= static_cast<std::uint64_t>(pad_dims_[ax]);
        }
        scratch_keys_[k] = key;
      }
    }

    // Sort the kept samples by cell (stable: sampling order within a cell).
    dense_ = cells <= std::max<std::uint64_t>(std::uint64_t{1} << 22, 8 * (tri_.size() + nf));
    keys_.clear();
    if (dense_) {
      // Counting sort without a cursor copy of the (large, mostly empty) cell array: counts at
      // [c + 1], inclusive prefix sums (the end of cell c), then a backward scatter that leaves
      // the start of cell c at [c + 1] and keeps the sampling order within a cell.
      // Each thread owns a contiguous range of cells (its part of the array: no sharing); every
      // thread reads all keys, but counts, sums and scatters only its own.
      start_.resize(cells + 2);
      const int NT = ns > 20000 ? threads : 1;
      part_end_.assign(NT + 1, 0);
#pragma omp parallel num_threads(NT)
      {
        const int t = omp_get_thread_num();
        const std::uint64_t c0 = cells * t / NT, c1 = cells * (t + 1) / NT;  // cells [c0, c1)
        std::fill(start_.begin() + c0 + 1, start_.begin() + c1 + 1, 0u);
        for (std::int64_t k = 0; k < ns; ++k) {
          const std::uint64_t key = scratch_keys_[k];
          if (key >= c0 && key < c1) ++start_[key + 1];  // kNoKey is never below c1
        }
        for (std::uint64_t c = c0 + 1; c < c1; ++c) start_[c + 1] += start_[c];
        part_end_[t + 1] = c1 > c0 ? start_[c1] : 0;  // this part's count
#pragma omp barrier
#pragma omp single
        {
          for (int u = 0; u < NT; ++u) part_end_[u + 1] += part_end_[u];
          start_[0] = 0;
          start_[cells + 1] = part_end_[NT];
          bsrc_.resize(part_end_[NT]);
        }
        const std::uint32_t offset = part_end_[t];
        if (offset != 0)
          for (std::uint64_t c = c0; c < c1; ++c) start_[c + 1] += offset;
        for (std::int64_t k = ns - 1; k >= 0; --k) {
          const std::uint64_t key = scratch_keys_[k];
          if (key >= c0 && key < c1) bsrc_[--start_[key + 1]] = static_cast<std::uint32_t>(k);
        }
      }
    } else {
      for (std::int64_t k = 0; k < ns; ++k)
        if (scratch_keys_[k] != kNoKey) bsrc_.push_back(static_cast<std::uint32_t>(k));
      std::stable_sort(bsrc_.begin(), bsrc_.end(),
                       [&](std::uint32_t a, std::uint32_t b) { return scratch_keys_[a] < scratch_keys_[b]; });
      keys_.resize(bsrc_.size());
      for (std::size_t b = 0; b < bsrc_.size(); ++b) keys_[b] = scratch_keys_[bsrc_[b]];
    }
    const std::size_t nb = bsrc_.size();
    bx_.resize(nb + kScanPad), by_.resize(nb + kScanPad), bz_.resize(nb + kScanPad);
    std::fill(bx_.begin() + nb, bx_.end(), 1e30f);  // squared distances overflow to inf: never near
    std::fill(by_.begin() + nb, by_.end(), 1e30f);
    std::fill(bz_.begin() + nb, bz_.end(), 1e30f);
    bvx_.resize(nb), bvy_.resize(nb), bvz_.resize(nb);
    const std::int64_t nbi = static_cast<std::int64_t>(nb);
#pragma omp parallel for num_threads(threads) schedule(static) if (nb > 20000)
    for (std::int64_t b = 0; b < nbi; ++b) {
      const Vec3f& p = pos_[bsrc_[b]];
      bx_[b] = p.x(), by_[b] = p.y(), bz_[b] = p.z();
    }
    binned_frame_ = frame;
    binned_reusable_ = keep_all;
  }
  const std::size_t nb = bsrc_.size();
  bvol_.assign(nb, 0.0f);
  stats.binned = nb;
  // Samples of padded cells (i0..i1, j, k), as a range of binned indices.
  auto row = [&](int i0, int i1, int j, int k, std::uint32_t& s, std::uint32_t& e) {
    i0 = std::max(i0, 0);
    i1 = std::min(i1, pad_dims_.x() - 1);
    if (i0 > i1 || j < 0 || k < 0 || j >= pad_dims_.y() || k >= pad_dims_.z()) {
      s = e = 0;
      return;
    }
    const std::uint64_t base = ex * (static_cast<std::uint64_t>(j) + ey * static_cast<std::uint64_t>(k));
    if (dense_) {
      s = start_[base + i0 + 1];  // the start of cell c is at [c + 1]
      e = start_[base + i1 + 2];
    } else {
      s = static_cast<std::uint32_t>(std::lower_bound(keys_.begin(), keys_.end(), base + i0) - keys_.begin());
      e = static_cast<std::uint32_t>(std::lower_bound(keys_.begin() + s, keys_.end(), base + i1 + 1) - keys_.begin());
    }
  };
  if (nb == 0) {
    stats.ms += 1e3 * (omp_get_wtime() - t0);
    return {};
  }

  // Fluid -> boundary lists in one pass over the occupied fluid cells: every thread appends the
  // lists of its particles to its own buffer (a particle's list: rows of cells in order, samples
  // in binned order, so the result does not depend on the thread count), then they are gathered
  // in particle order.
  const float *fx = grid.sorted_x(), *fy = grid.sorted_y(), *fz = grid.sorted_z();
  const auto occupied = grid.occupied_cells();
  const std::int64_t nc = static_cast<std::int64_t>(occupied.size());
  used_.assign(nb, 0);
  local_lists_.resize(threads);
  list_owner_.resize(nf);
  list_start_.resize(nf);
#pragma omp parallel num_threads(threads)
  {
    const int tid = omp_get_thread_num();
    std::vector<std::uint32_t>& out = local_lists_[tid];
    out.clear();
    std::vector<std::pair<std::uint32_t, std::uint32_t>> ranges;
#pragma omp for schedule(dynamic, 64)
    for (std::int64_t ci = 0; ci < nc; ++ci) {
      const OccupiedCell& cell = occupied[ci];
      const Vec3i c = cell.coords + Vec3i::Constant(pad_);
      ranges.clear();
      for (int k = c.z() - reach; k <= c.z() + reach; ++k)
        for (int j = c.y() - reach; j <= c.y() + reach; ++j) {
          std::uint32_t rs = 0, re = 0;
          row(c.x() - reach, c.x() + reach, j, k, rs, re);
          if (rs < re) ranges.emplace_back(rs, re);
        }
      for (std::uint32_t p = cell.particles.begin; p < cell.particles.end; ++p) {
        const std::size_t start = out.size();
        using namespace detail::simd;
        const f8 px = splat(fx[p]), py = splat(fy[p]), pz = splat(fz[p]), hh = splat(h2);
        for (const auto& [rs, re] : ranges)
          for (std::uint32_t b = rs; b < re; b += 8) {  // eight samples at a time, in binned order
            const f8 dx = px - load(bx_.data() + b), dy = py - load(by_.data() + b), dz = pz - load(bz_.data() + b);
            unsigned near = mask(dx * dx + dy * dy + dz * dz < hh);
            if (re - b < 8) near &= (1u << (re - b)) - 1u;  // lanes past the range belong to other cells
            for (; near != 0; near &= near - 1) {
              const std::uint32_t q = b + static_cast<std::uint32_t>(__builtin_ctz(near));
              out.push_back(q);
              std::atomic_ref<std::uint8_t>(used_[q]).store(1, std::memory_order_relaxed);
            }
          }
        list_owner_[p] = static_cast<std::uint16_t>(tid);
        list_start_[p] = static_cast<std::uint32_t>(start);
        offsets_[p + 1] = static_cast<std::uint32_t>(out.size() - start);
      }
    }
  }
  for (std::size_t p = 0; p < nf; ++p) offsets_[p + 1] += offsets_[p];
  indices_.resize(offsets_[nf]);
  const std::int64_t nfi = static_cast<std::int64_t>(nf);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t p = 0; p < nfi; ++p) {
    const std::uint32_t* src = local_lists_[list_owner_[p]].data() + list_start_[p];
    std::copy(src, src + (offsets_[p + 1] - offsets_[p]), indices_.data() + offsets_[p]);
  }

  set_velocities(*surface_, dt_);

  // Akinci volumes of the samples that have fluid neighbours: cached while the shape is unchanged,
  // scaled by the area ratio while the triangle has changed little (see the header), else summed.
  std::size_t active = 0, computed = 0, scaled = 0;
  const std::int64_t nbi = static_cast<std::int64_t>(nb);
  const float inv_h = kernel.inverse_support();
  const detail::simd::f8 h2v = detail::simd::splat(h2);
  const detail::simd::i8 lane_index{0, 1, 2, 3, 4, 5, 6, 7};
#pragma omp parallel for num_threads(threads) schedule(dynamic, 256) reduction(+ : active, computed, scaled)
  for (std::int64_t b = 0; b < nbi; ++b) {
    if (!used_[b]) continue;
    ++active;
    const std::uint32_t src = bsrc_[b];
    if (volume_stamp_[src] == geometry_) {
      bvol_[b] = cached_volume_[src];
      continue;
    }
    const Triangle& f = tris[tri_[src]];
    const Vec3f e0 = verts[f[1]] - verts[f[0]], e1 = verts[f[2]] - verts[f[1]], e2 = verts[f[0]] - verts[f[2]];
    const Vec3f edges(e0.squaredNorm(), e1.squaredNorm(), e2.squaredNorm());
    const Vec3f normal = e0.cross(-e2);  // length: twice the area
    if (carry_volumes_ && volume_shape_[src] != kNoKey && shape_serial_ - volume_shape_[src] < kVolumeRefreshShapes) {
      const Vec3f& edges0 = volume_edges_[src];
      const Vec3f& normal0 = volume_normal_[src];
      const float a = normal.norm(), a0 = normal0.norm();
      // Squared lengths within (1 +- tol)^2 ~ 1 +- 2 tol; the normals' angle within the turn.
      const bool small = ((edges - edges0).cwiseAbs().array() <= 2.0f * kVolumeStrainTolerance * edges0.array()).all() &&
                         normal.dot(normal0) >= kVolumeTurnTolerance * a * a0;
      if (small) {
        ++scaled;
        bvol_[b] = cached_volume_[src] * (a / a0);
        continue;
      }
    }
    ++computed;
    const Vec3f pb(bx_[b], by_[b], bz_[b]);
    Vec3i c;
    for (int a = 0; a < 3; ++a) c[a] = static_cast<int>(std::floor((pb[a] - origin[a]) * inv)) + pad_;
    // Eight neighbours at a time: W(r) lane-wise (CubicSplineKernel's pieces), over lanes within
    // h and inside the row.
    using namespace detail::simd;
    const f8 px = splat(bx_[b]), py = splat(by_[b]), pz = splat(bz_[b]);
    f8 acc{};
    for (int k = c.z() - reach; k <= c.z() + reach; ++k)
      for (int j = c.y() - reach; j <= c.y() + reach; ++j) {
        std::uint32_t s = 0, e = 0;
        row(c.x() - reach, c.x() + reach, j, k, s, e);
        for (std::uint32_t q = s; q < e; q += 8) {
          const f8 dx = px - load(bx_.data() + q), dy = py - load(by_.data() + q), dz = pz - load(bz_.data() + q);
          const f8 r2 = dx * dx + dy * dy + dz * dz;
          const auto in = (r2 < h2v) & (lane_index + static_cast<std::int32_t>(q) < static_cast<std::int32_t>(e));
          const f8 qq = vsqrt(r2) * inv_h;
          const f8 w = qq <= 0.5f ? kernel.inner(qq) : kernel.outer(qq);
          acc += in ? w : f8{};
        }
      }
    float sum = 0.0f;
    for (int k = 0; k < 8; ++k) sum += acc[k];
    bvol_[b] = 1.0f / sum;  // sum >= W(0) > 0: the sample is its own neighbour
    cached_volume_[src] = bvol_[b];
    volume_stamp_[src] = geometry_;
    volume_shape_[src] = shape_serial_;
    volume_edges_[src] = edges;
    volume_normal_[src] = normal;
  }
  stats.active = active;
  stats.volumes_computed = computed;
  stats.volumes_scaled = scaled;
  stats.ms += 1e3 * (omp_get_wtime() - t0);
  return {};
}

}  // namespace hemo
