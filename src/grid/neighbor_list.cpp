#include "hemo/neighbors.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "../collision/simd.hpp"
#include "hemo/parallel.hpp"

#if defined(__AVX2__)
#include <immintrin.h>
#endif

namespace hemo {
namespace {

/// Appends to out every s in [b, e), s != self, with |x_s - p|^2 < r2. Returns the new end.
/// `out` must have room for e - b + 8 entries; n: the particles in sx, sy, sz.
inline std::uint32_t* scan_run(const float* sx, const float* sy, const float* sz, std::uint32_t b,
                               std::uint32_t e, float px, float py, float pz, float r2,
                               std::uint32_t self, std::uint32_t n, std::uint32_t* out) {
  std::uint32_t s = b;
#if defined(__AVX2__)
  const __m256 vx = _mm256_set1_ps(px), vy = _mm256_set1_ps(py), vz = _mm256_set1_ps(pz);
  const __m256 vr2 = _mm256_set1_ps(r2);
  const __m256i vself = _mm256_set1_epi32(static_cast<int>(self));
  const __m256i step = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  auto near_lanes = [&](std::uint32_t s) {
    const __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(sx + s), vx);
    const __m256 dy = _mm256_sub_ps(_mm256_loadu_ps(sy + s), vy);
    const __m256 dz = _mm256_sub_ps(_mm256_loadu_ps(sz + s), vz);
    // Same association as the scalar path and the brute-force oracle: (dx*dx + dy*dy) + dz*dz,
    // without FMA contraction, so all three agree bit for bit.
    const __m256 d2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
                                    _mm256_mul_ps(dz, dz));
    const __m256i idx = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(s)), step);
    const __m256 in = _mm256_cmp_ps(d2, vr2, _CMP_LT_OQ);
    const __m256 notself = _mm256_castsi256_ps(
        _mm256_xor_si256(_mm256_cmpeq_epi32(idx, vself), _mm256_set1_epi32(-1)));
    return static_cast<unsigned>(_mm256_movemask_ps(_mm256_and_ps(in, notself)));
  };
  for (; s + 8 <= e; s += 8) out = detail::simd::append_lanes(out, s, near_lanes(s));
  // The run's last, partial block in the same lanes, those past e masked off (a run of three
  // cells holds ~13 particles: the scalar tail was a third of the tests), where eight particles
  // exist from s on (else the scalar loop below).
  if (s < e && s + 8 <= n) {
    out = detail::simd::append_lanes(out, s, near_lanes(s) & ((1u << (e - s)) - 1u));
    s = e;
  }
#else
  (void)n;  // the scalar loop reads only [b, e)
#endif
  for (; s < e; ++s) {
    const float dx = sx[s] - px, dy = sy[s] - py, dz = sz[s] - pz;
    const float d2 = (dx * dx + dy * dy) + dz * dz;
    *out = s;
    out += (d2 < r2) & (s != self);
  }
  return out;
}

}  // namespace

void NeighborList::build(const UniformGrid& grid, float radius, int threads_requested) {
  const std::size_t n = grid.particle_count();
  offsets_.assign(n + 1, 0);
  if (n == 0) {
    indices_.clear();
    return;
  }
  const int threads = n < 4000 ? 1 : resolve_threads(threads_requested);
  const auto cells = grid.occupied_cells();
  const int reach = std::max(1, static_cast<int>(std::ceil(radius / grid.cell_size())));
  const float r2 = radius * radius;
  const float *sx = grid.sorted_x(), *sy = grid.sorted_y(), *sz = grid.sorted_z();
  const std::uint32_t n32 = static_cast<std::uint32_t>(n);

  // Blocks of consecutive occupied cells with about equal particle counts; each block writes its
  // own buffer, so threads never share a cache line while writing, then blocks are concatenated.
  const std::size_t blocks = threads == 1 ? 1 : static_cast<std::size_t>(threads) * 16;
  block_first_cell_.resize(blocks + 1);
  for (std::size_t b = 0; b <= blocks; ++b) {
    const std::uint32_t target = static_cast<std::uint32_t>(n * b / blocks);
    block_first_cell_[b] = static_cast<std::uint32_t>(
        std::lower_bound(cells.begin(), cells.end(), target,
                         [](const OccupiedCell& c, std::uint32_t t) { return c.particles.begin < t; }) -
        cells.begin());
  }
  block_first_cell_[blocks] = static_cast<std::uint32_t>(cells.size());
  if (block_buffers_.size() < blocks) block_buffers_.resize(blocks);

  std::uint32_t* counts = offsets_.data() + 1;
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (std::int64_t b = 0; b < static_cast<std::int64_t>(blocks); ++b) {
    std::vector<std::uint32_t>& buf = block_buffers_[b];
    std::size_t used = 0;
    ParticleRange runs[64];
    for (std::uint32_t ci = block_first_cell_[b]; ci < block_first_cell_[b + 1]; ++ci) {
      const OccupiedCell& cell = cells[ci];
      int nruns = 0;
      std::uint32_t candidates = 0;
      std::vector<ParticleRange> many;  // only for reach > 1 in sparse mode (rare)
      grid.for_each_neighbor_run(cell.coords, reach, [&](ParticleRange r) {
        if (nruns < 64) runs[nruns++] = r; else many.push_back(r);
        candidates += r.size();
      });
      for (std::uint32_t a = cell.particles.begin; a < cell.particles.end; ++a) {
        if (buf.size() < used + candidates + 8) buf.resize(std::max(2 * buf.size(), used + candidates + 8 + 1024));
        std::uint32_t* out = buf.data() + used;
        std::uint32_t* const start = out;
        const float px = sx[a], py = sy[a], pz = sz[a];
        for (int r = 0; r < nruns; ++r)
          out = scan_run(sx, sy, sz, runs[r].begin, runs[r].end, px, py, pz, r2, a, n32, out);
        for (const ParticleRange& r : many)
          out = scan_run(sx, sy, sz, r.begin, r.end, px, py, pz, r2, a, n32, out);
        counts[a] = static_cast<std::uint32_t>(out - start);
        used += counts[a];
      }
    }
  }
  for (std::size_t s = 0; s < n; ++s) offsets_[s + 1] += offsets_[s];
  // Every entry is written below: a resize that keeps the last build's entries zero-fills only
  // what it adds (after a clear, ~0.7 MB per build of 8,100 particles' lists, on one thread).
  indices_.resize(offsets_[n]);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t b = 0; b < static_cast<std::int64_t>(blocks); ++b) {
    const std::uint32_t c0 = block_first_cell_[b], c1 = block_first_cell_[b + 1];
    if (c0 == c1) continue;
    const std::uint32_t first = cells[c0].particles.begin, last = cells[c1 - 1].particles.end;
    const std::uint32_t len = offsets_[last] - offsets_[first];
    if (len) std::memcpy(indices_.data() + offsets_[first], block_buffers_[b].data(), len * sizeof(std::uint32_t));
  }
}

void brute_force_neighbors(const float* x, const float* y, const float* z, std::size_t n,
                           float radius, std::vector<std::vector<std::uint32_t>>& out) {
  out.assign(n, {});
  const float r2 = radius * radius;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j) continue;
      const float dx = x[j] - x[i], dy = y[j] - y[i], dz = z[j] - z[i];
      if ((dx * dx + dy * dy) + dz * dz < r2) out[i].push_back(static_cast<std::uint32_t>(j));
    }
}

}  // namespace hemo
