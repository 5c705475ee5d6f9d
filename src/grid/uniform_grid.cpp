#include "hemo/grid.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "../collision/simd.hpp"
#include "../core/radix_sort.hpp"
#include "hemo/parallel.hpp"

namespace hemo {

void CellBlocks::finish() {
  sx_ = static_cast<std::size_t>(dims_.x()) + 1;
  sy_ = static_cast<std::size_t>(dims_.y()) + 1;
  const std::size_t sz = static_cast<std::size_t>(dims_.z()) + 1;
  // Every entry off the low faces is written below and those faces stay zero: the table of the
  // last finish() for the same dims is reused as it is, not zero-filled again.
  if (sums_dims_ != dims_ || sums_.size() != sx_ * sy_ * sz) {
    sums_.assign(sx_ * sy_ * sz, 0);
    sums_dims_ = dims_;
  }
  table_ = true;
  // The marks, then prefix sums along x, y and z in turn.
  for (int k = 0; k < dims_.z(); ++k)
    for (int j = 0; j < dims_.y(); ++j) {
      const std::uint8_t* in = bits_.data() + index(0, j, k);
      std::uint32_t* out = sums_.data() + 1 + sx_ * (j + 1 + sy_ * (k + 1));
      std::uint32_t run = 0;
      for (int i = 0; i < dims_.x(); ++i) out[i] = run += in[i];
    }
  for (std::size_t k = 1; k < sz; ++k)
    for (std::size_t j = 2; j < sy_; ++j) {
      std::uint32_t* row = sums_.data() + sx_ * (j + sy_ * k);
      const std::uint32_t* below = row - sx_;
      for (std::size_t i = 1; i < sx_; ++i) row[i] += below[i];
    }
  for (std::size_t k = 2; k < sz; ++k) {
    std::uint32_t* slab = sums_.data() + sx_ * sy_ * k;
    const std::uint32_t* below = slab - sx_ * sy_;
    for (std::size_t q = 0; q < sx_ * sy_; ++q) slab[q] += below[q];
  }
}

namespace {

constexpr std::size_t kParallelBuildThreshold = 50000;

/// Smallest and largest of v[0, n) (n > 0), and whether every value is finite, eight lanes at a
/// time: the scalar loop with its finiteness test did not vectorise (0.019 ms of the liver pour's
/// 0.1 ms serial build at 8,100 particles). A NaN makes `finite` false (its min / max are then
/// meaningless, and the caller stops there).
void bounds_of(const float* v, std::size_t n, float& lo, float& hi, bool& finite) {
  using namespace detail::simd;
  std::size_t i = 0;
  f8 l = splat(v[0]), h = l, bad{};
  for (; i + 8 <= n; i += 8) {
    const f8 x = load(v + i);
    l = vmin(l, x), h = vmax(h, x);
    bad = (x - x == 0.0f) ? bad : splat(1.0f);  // x - x is NaN for an infinite or NaN x
  }
  float a = l[0], b = h[0];
  bool ok = true;
  for (int k = 0; k < 8; ++k) a = std::min(a, l[k]), b = std::max(b, h[k]), ok = ok && bad[k] == 0.0f;
  for (; i < n; ++i) a = std::min(a, v[i]), b = std::max(b, v[i]), ok = ok && std::isfinite(v[i]);
  lo = a, hi = b, finite = ok;
}

std::uint64_t mix(std::int64_t key) {
  std::uint64_t h = static_cast<std::uint64_t>(key);
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdULL;
  h ^= h >> 33;
  return h;
}

}  // namespace

ParticleRange UniformGrid::particles_of(const Vec3i& c) const {
  if (!inside(c) || occupied_.empty()) return {};
  if (dense_) {
    if (!row_occupied(c.y(), c.z())) return {};
    const std::int64_t l = linear(c);
    return {cell_start_[l], cell_start_[l + 1]};
  }
  const std::int64_t slot = find_sparse(linear(c));
  return slot >= 0 ? occupied_[slot].particles : ParticleRange{};
}

std::int64_t UniformGrid::find_sparse(std::int64_t key) const {
  const std::size_t mask = hash_keys_.size() - 1;
  for (std::size_t h = mix(key) & mask;; h = (h + 1) & mask) {
    if (hash_keys_[h] == key) return hash_slots_[h];
    if (hash_keys_[h] < 0) return -1;
  }
}

void UniformGrid::relabel_identity() {
  for (std::size_t s = 0; s < order_.size(); ++s) order_[s] = static_cast<std::uint32_t>(s);
}

Status UniformGrid::build(const float* x, const float* y, const float* z, std::size_t n,
                          const GridSettings& settings) {
  occupied_.clear();
  blocks_.clear();
  row_bits_.clear();
  row_words_ = 0;
  order_.clear();
  sx_.clear();
  sy_.clear();
  sz_.clear();
  dims_ = Vec3i::Zero();
  bounds_ = Aabb{};
  if (!(settings.cell_size > 0.0f) || !std::isfinite(settings.cell_size))
    return Status::error("grid cell size must be a positive finite length, got " +
                         std::to_string(settings.cell_size));
  if (n >= std::numeric_limits<std::uint32_t>::max())
    return Status::error("too many particles for one grid (" + std::to_string(n) + ")");
  cell_ = settings.cell_size;
  inv_cell_ = 1.0f / cell_;
  if (n == 0) {
    origin_ = Vec3f::Zero();
    return {};
  }
  const int threads = n < kParallelBuildThreshold ? 1 : resolve_threads(settings.threads);

  // Bounds (and a NaN check: a NaN position would make every comparison false), each thread
  // over its share.
  float lo[3] = {x[0], y[0], z[0]}, hi[3] = {x[0], y[0], z[0]};
  bool finite = true;
  const float* c3[3] = {x, y, z};
  for (int a = 0; a < 3; ++a) {
    float l = lo[a], h = hi[a];
    bool ok = true;
#pragma omp parallel num_threads(threads) reduction(min : l) reduction(max : h) reduction(&& : ok)
    {
      const std::size_t t = static_cast<std::size_t>(omp_get_thread_num()), T = static_cast<std::size_t>(omp_get_num_threads());
      const std::size_t b = n * t / T, e = n * (t + 1) / T;
      if (b < e) {
        float tl, th;
        bool tok;
        bounds_of(c3[a] + b, e - b, tl, th, tok);
        l = std::min(l, tl), h = std::max(h, th), ok = ok && tok;
      }
    }
    lo[a] = l;
    hi[a] = h;
    finite = finite && ok;
  }
  if (!finite) return Status::error("grid build: a particle position is NaN or infinite");
  origin_ = Vec3f(lo[0], lo[1], lo[2]);
  bounds_.lo = origin_;
  bounds_.hi = Vec3f(hi[0], hi[1], hi[2]);
  // With a lattice origin, the frame snaps to whole blocks of kFrameSnap cells (origin and far
  // end): it changes only when the fluid crosses into another block, not at every cell.
  const bool snap = settings.lattice_origin;
  if (snap)
    for (int a = 0; a < 3; ++a) {
      const double q = kFrameSnap * std::floor(static_cast<double>(lo[a]) / (kFrameSnap * static_cast<double>(cell_)));
      if (!(std::fabs(q) < 4194304.0)) continue;  // 2^22 cells: a float no longer holds the lattice
      float o = static_cast<float>(q * cell_);
      if (o > lo[a]) o = static_cast<float>((q - kFrameSnap) * cell_);  // rounding: stay at or below
      origin_[a] = o;
    }
  std::uint64_t ncells = 1;
  for (int a = 0; a < 3; ++a) {
    const double span = (static_cast<double>(hi[a]) - origin_[a]) * inv_cell_;
    if (span >= static_cast<double>(kMaxCellsPerAxis)) {
      std::ostringstream msg;
      msg << "grid build: particles spread over " << span << " cells along axis " << "xyz"[a]
          << " (from " << lo[a] << " to " << hi[a] << ", cell " << cell_
          << "); the limit is " << kMaxCellsPerAxis << ": particles far out of range";
      origin_ = Vec3f::Zero();
      return Status::error(msg.str());
    }
    // +1: the cell of the maximum itself. Computed through cell_of's arithmetic.
    dims_[a] = static_cast<int>(std::floor((hi[a] - origin_[a]) * inv_cell_)) + 1;
    if (snap) dims_[a] = (dims_[a] + kFrameSnap - 1) / kFrameSnap * kFrameSnap;
    ncells *= static_cast<std::uint64_t>(dims_[a]);
  }
  const std::uint64_t cap = settings.max_dense_cells
                                ? settings.max_dense_cells
                                : std::max<std::uint64_t>(std::uint64_t{1} << 20, 16 * n);
  dense_ = ncells <= cap && ncells < std::numeric_limits<std::uint32_t>::max();
  order_.resize(n);
  if (dense_) {
    blocks_.reset(dims_);
    row_words_ = (static_cast<std::size_t>(dims_.y()) + 63) / 64;
    row_bits_.assign(row_words_ * dims_.z(), 0);
    build_dense(x, y, z, n, threads);
    blocks_.finish();
    for (const OccupiedCell& c : occupied_)
      row_bits_[c.coords.z() * row_words_ + (c.coords.y() >> 6)] |= std::uint64_t{1} << (c.coords.y() & 63);
  } else {
    build_sparse(x, y, z, n);
  }

  sx_.resize(n);
  sy_.resize(n);
  sz_.resize(n);
  const std::int64_t nn = static_cast<std::int64_t>(n);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (std::int64_t s = 0; s < nn; ++s) {
    const std::uint32_t i = order_[s];
    sx_[s] = x[i];
    sy_[s] = y[i];
    sz_[s] = z[i];
  }
  return {};
}

void UniformGrid::build_dense(const float* x, const float* y, const float* z, std::size_t n,
                              int threads) {
  const std::uint32_t nx = dims_.x(), ny = dims_.y();
  const std::size_t ncells = static_cast<std::size_t>(nx) * ny * dims_.z();
  cell_id_.resize(n);
  const std::int64_t nn = static_cast<std::int64_t>(n);
  const float ox = origin_.x(), oy = origin_.y(), oz = origin_.z(), inv = inv_cell_;
  auto cell_index = [&](std::int64_t i) {
    const auto cx = static_cast<std::uint32_t>(std::floor((x[i] - ox) * inv));
    const auto cy = static_cast<std::uint32_t>(std::floor((y[i] - oy) * inv));
    const auto cz = static_cast<std::uint32_t>(std::floor((z[i] - oz) * inv));
    return cx + nx * (cy + ny * cz);
  };
  if (threads == 1 && ncells > 4 * n) {
    // Few particles in a large box (a stream falling into a pool): a radix sort of the particles'
    // cells instead of a histogram over every cell, and the cell starts filled run by run. Stable
    // like the counting sort below, so the order is the same.
    sort_keys_.resize(n);
    for (std::int64_t i = 0; i < nn; ++i) {
      sort_keys_[i] = cell_index(i);
      order_[i] = static_cast<std::uint32_t>(i);
    }
    detail::radix_sort(sort_keys_, order_, cell_id_, thread_hist_, detail::bits_for(ncells - 1));
    // Only the rows that hold particles get their starts (each row's nx, and the one after its
    // last cell, which a run ending there reads): every reader checks the row bits first. A pour
    // into the liver's tray occupies ~2,200 of 196,608 cells in ~1/4 of the rows; writing every
    // start (0.8 MB) was most of the build.
    cell_start_.resize(ncells + 1);
    occupied_.clear();
    // The row's coordinates are divided out once per row, not per run (four divisions a cell
    // were half of this loop).
    std::size_t next = 0;       // the first cell of the current row whose start is not yet written
    std::size_t row_end = 0;    // one past the current row's last cell (0: no row yet)
    std::uint32_t row_start = 0;
    int j = 0, k = 0;           // the current row's coordinates
    for (std::size_t s = 0; s < n;) {
      const std::uint32_t c = sort_keys_[s];
      std::size_t e = s + 1;
      while (e < n && sort_keys_[e] == c) ++e;
      if (c >= row_end) {  // a new row: the last one's rest and its end, then this one's start
        const auto start = static_cast<std::uint32_t>(s);
        if (row_end > 0) std::fill(cell_start_.begin() + next, cell_start_.begin() + row_end + 1, start);
        const std::uint32_t row = c / nx;
        k = static_cast<int>(row / ny);
        j = static_cast<int>(row - static_cast<std::uint32_t>(k) * ny);
        row_start = row * nx;
        next = row_start;
        row_end = next + nx;
      }
      for (std::size_t q = next; q <= c; ++q) cell_start_[q] = static_cast<std::uint32_t>(s);
      next = c + 1;
      occupied_.push_back({Vec3i(static_cast<int>(c - row_start), j, k),
                           {static_cast<std::uint32_t>(s), static_cast<std::uint32_t>(e)}});
      blocks_.mark(occupied_.back().coords);
      s = e;
    }
    std::fill(cell_start_.begin() + next, cell_start_.begin() + row_end + 1, static_cast<std::uint32_t>(n));
    return;
  }
  // Counting sort, stable: each thread counts a contiguous block of particles in its own
  // histogram, so the scatter order (and thus the result) does not depend on the thread count.
  thread_hist_.assign(ncells * threads, 0);
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num();
    const std::int64_t b = nn * t / threads, e = nn * (t + 1) / threads;
    std::uint32_t* hist = thread_hist_.data() + ncells * t;
    for (std::int64_t i = b; i < e; ++i) {
      const std::uint32_t c = cell_index(i);
      cell_id_[i] = c;
      ++hist[c];
    }
#pragma omp barrier
#pragma omp single
    {
      cell_start_.resize(ncells + 1);
      std::uint32_t sum = 0;
      for (std::size_t c = 0; c < ncells; ++c) {
        cell_start_[c] = sum;
        for (int u = 0; u < threads; ++u) {
          std::uint32_t& h = thread_hist_[ncells * u + c];
          const std::uint32_t cnt = h;
          h = sum;  // becomes this thread's write cursor for cell c
          sum += cnt;
        }
      }
      cell_start_[ncells] = sum;
    }
    for (std::int64_t i = b; i < e; ++i) order_[hist[cell_id_[i]]++] = static_cast<std::uint32_t>(i);
  }
  occupied_.clear();
  for (std::uint32_t k = 0, c = 0; k < static_cast<std::uint32_t>(dims_.z()); ++k)
    for (std::uint32_t j = 0; j < ny; ++j)
      for (std::uint32_t i = 0; i < nx; ++i, ++c)
        if (cell_start_[c] != cell_start_[c + 1]) {
          occupied_.push_back({Vec3i(i, j, k), {cell_start_[c], cell_start_[c + 1]}});
          blocks_.mark(occupied_.back().coords);
        }
}

void UniformGrid::build_sparse(const float* x, const float* y, const float* z, std::size_t n) {
  sparse_keys_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3i c = cell_of(Vec3f(x[i], y[i], z[i]));
    sparse_keys_[i] = {linear(c), static_cast<std::uint32_t>(i)};
  }
  std::sort(sparse_keys_.begin(), sparse_keys_.end());  // by key, then by index: stable
  occupied_.clear();
  std::vector<std::int64_t> keys;
  for (std::size_t s = 0; s < n; ++s) {
    order_[s] = sparse_keys_[s].second;
    if (s == 0 || sparse_keys_[s].first != sparse_keys_[s - 1].first) {
      const std::int64_t key = sparse_keys_[s].first;
      const std::int64_t nx = dims_.x(), nxy = nx * dims_.y();
      const Vec3i c(static_cast<int>(key % nx), static_cast<int>((key / nx) % dims_.y()),
                    static_cast<int>(key / nxy));
      occupied_.push_back({c, {static_cast<std::uint32_t>(s), static_cast<std::uint32_t>(s)}});
      keys.push_back(key);
    }
    occupied_.back().particles.end = static_cast<std::uint32_t>(s + 1);
  }
  std::size_t cap = 16;
  while (cap < 2 * keys.size()) cap *= 2;
  hash_keys_.assign(cap, -1);
  hash_slots_.assign(cap, 0);
  for (std::size_t o = 0; o < keys.size(); ++o) {
    std::size_t h = mix(keys[o]) & (cap - 1);
    while (hash_keys_[h] >= 0) h = (h + 1) & (cap - 1);
    hash_keys_[h] = keys[o];
    hash_slots_[h] = static_cast<std::uint32_t>(o);
  }
}

}  // namespace hemo
