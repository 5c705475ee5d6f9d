#pragma once
/// The uniform grid of the neighbour search (NNPS), built every step and reused by collision
/// detection and surface reconstruction (Shi, Chen & Liao 2020).
///
/// Bounds are the min/max of the particle positions; cell index = floor((x - origin) / cell_size);
/// particles are counting-sorted by cell so each cell's particles are contiguous ("sorted
/// index" s = 0..n-1; order()[s] is the caller's particle index). Sorted copies of the positions
/// are kept so queries read memory in cell order whatever order the caller's particles are in.
///
/// If the dense cell array would exceed `max_dense_cells` (a few particles flying far away), the
/// grid switches to a sparse mode: only occupied cells are stored, found through a hash table.
/// Queries give identical answers in both modes; only speed differs.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "hemo/status.hpp"
#include "hemo/types.hpp"

namespace hemo {

struct GridSettings {
  /// Cell edge length (m). For SPH this is the kernel support h.
  float cell_size = 0.0f;
  /// Largest dense cell array before falling back to the sparse mode. 0 = automatic:
  /// max(2^20, 16 * particle count).
  std::uint64_t max_dense_cells = 0;
  /// OpenMP threads (0 = default). Builds of under ~50k particles run on one thread: measured
  /// faster here, the parallel counting sort does not pay at that size.
  int threads = 0;
  /// Origin on the lattice of cell-size multiples (the largest multiple of
  /// UniformGrid::kFrameSnap cells at or below the particles' minimum) instead of at the minimum
  /// itself, and dims rounded up to multiples of kFrameSnap: builds over a slowly changing fluid
  /// then share their cells exactly (same origin and dims while the fluid stays in the same
  /// blocks of lattice cells), which lets the boundary binning reuse its work. Off: the
  /// grid spans the fluid's min/max (the paper's frame). Ignored for coordinates beyond 2^22
  /// cells from zero, where a float cannot hold the lattice point.
  bool lattice_origin = false;
};

/// A run of particles in sorted order, [begin, end).
struct ParticleRange {
  std::uint32_t begin = 0;
  std::uint32_t end = 0;
  bool empty() const { return begin == end; }
  std::uint32_t size() const { return end - begin; }
};

/// One cell that holds particles.
struct OccupiedCell {
  Vec3i coords;
  ParticleRange particles;
};

/// One byte per block of kCells^3 grid cells: which blocks hold something (the grid's particles;
/// the collision detector's fast particles), and after finish() a summed-volume table of them, so
/// that any() answers for a large box with eight loads (the detector and the boundary binning ask
/// it for every triangle, several times). Cell coordinates must lie in the dims it was reset for.
class CellBlocks {
 public:
  static constexpr int kShift = 1;
  static constexpr int kCells = 1 << kShift;
  static constexpr std::size_t kScanBlocks = 8;  // boxes of at most this many blocks are scanned
  /// All blocks empty, for a grid of cell_dims cells.
  void reset(const Vec3i& cell_dims) {
    dims_ = (cell_dims.array() + (kCells - 1)) / kCells;
    bits_.assign(static_cast<std::size_t>(dims_.x()) * dims_.y() * dims_.z(), 0);
    table_ = false;
  }
  void clear() {
    dims_ = Vec3i::Zero();
    bits_.clear();
    table_ = false;
  }
  /// Marks the block of a cell; threads may mark the same block at once (relaxed stores of 1).
  void mark(const Vec3i& cell) {
    std::atomic_ref<std::uint8_t>(bits_[index(cell.x() >> kShift, cell.y() >> kShift, cell.z() >> kShift)])
        .store(1, std::memory_order_relaxed);
  }
  /// After the last mark: the summed-volume table any() reads.
  void finish();
  /// Whether any block overlapping cells a..b (inside the dims) is marked: a scan of its blocks
  /// when they are few (or before finish()), else eight loads of the table.
  bool any(const Vec3i& a, const Vec3i& b) const {
    const std::size_t i0 = a.x() >> kShift, i1 = (b.x() >> kShift) + 1;
    const std::size_t j0 = a.y() >> kShift, j1 = (b.y() >> kShift) + 1;
    const std::size_t k0 = a.z() >> kShift, k1 = (b.z() >> kShift) + 1;
    // A box of a few blocks reads them (a cache line or two); a larger one the table's corners
    // (eight loads, but scattered over a table four times the blocks' size: slower for small
    // boxes of a large grid).
    if (!table_ || (i1 - i0) * (j1 - j0) * (k1 - k0) <= kScanBlocks) return any_marked(a, b);
    // Inclusion-exclusion over the corners (unsigned: exact modulo 2^32, counts are smaller).
    const std::uint32_t n = sum_at(i1, j1, k1) - sum_at(i0, j1, k1) - sum_at(i1, j0, k1) - sum_at(i1, j1, k0) +
                            sum_at(i0, j0, k1) + sum_at(i0, j1, k0) + sum_at(i1, j0, k0) - sum_at(i0, j0, k0);
    return n != 0;
  }

 private:
  std::size_t index(int i, int j, int k) const {
    return static_cast<std::size_t>(i) +
           static_cast<std::size_t>(dims_.x()) * (static_cast<std::size_t>(j) + static_cast<std::size_t>(dims_.y()) * k);
  }
  bool any_marked(const Vec3i& a, const Vec3i& b) const {
    if (bits_.empty()) return false;
    for (int k = a.z() >> kShift; k <= b.z() >> kShift; ++k)
      for (int j = a.y() >> kShift; j <= b.y() >> kShift; ++j)
        for (int i = a.x() >> kShift; i <= b.x() >> kShift; ++i)
          if (bits_[index(i, j, k)]) return true;
    return false;
  }
  // Marked blocks with block coordinates below (i, j, k) on every axis.
  std::uint32_t sum_at(std::size_t i, std::size_t j, std::size_t k) const {
    return sums_[i + sx_ * (j + sy_ * k)];
  }
  Vec3i dims_{Vec3i::Zero()};
  std::vector<std::uint8_t> bits_;
  std::vector<std::uint32_t> sums_;  // (dims + 1)^3, zero on the low faces
  std::size_t sx_ = 0, sy_ = 0;
  Vec3i sums_dims_{Vec3i::Zero()};   // the dims sums_ was laid out for (its low faces stay zero)
  bool table_ = false;               // finish() made sums_ for the current marks
};

class UniformGrid {
 public:
  /// Largest number of cells along one axis (2^21): positions spanning more than this many cells
  /// are rejected as out of range instead of overflowing cell keys.
  static constexpr std::int64_t kMaxCellsPerAxis = std::int64_t{1} << 21;
  /// With GridSettings::lattice_origin, the frame's origin and far end lie on multiples of this
  /// many cells, so that a fluid whose extent changes by a cell keeps its frame.
  static constexpr int kFrameSnap = 4;

  /// Builds the grid over n particles given as three coordinate arrays. Fails (and leaves the
  /// grid empty) for a non-positive cell size, non-finite positions or positions spread over more
  /// than kMaxCellsPerAxis cells.
  Status build(const float* x, const float* y, const float* z, std::size_t n,
               const GridSettings& settings);

  bool dense() const { return dense_; }
  std::size_t particle_count() const { return order_.size(); }
  float cell_size() const { return cell_; }
  /// 1 / cell_size() exactly as the build used it (so other point sets can be binned in the same frame).
  float inverse_cell_size() const { return inv_cell_; }
  /// The corner of cell (0, 0, 0): the particles' minimum, or with GridSettings::lattice_origin
  /// the lattice point at or below it.
  Vec3f origin() const { return origin_; }
  /// Cells along each axis.
  Vec3i dims() const { return dims_; }
  /// Bounds of the particles the grid was built on.
  const Aabb& particle_bounds() const { return bounds_; }

  /// Cell coordinates of any point; may lie outside [0, dims). Clamped to a range that cannot
  /// overflow for far-away or infinite points.
  Vec3i cell_of(const Vec3f& p) const {
    Vec3i c;
    for (int a = 0; a < 3; ++a) {
      // Same arithmetic as the build, so a point gets exactly the cell its particle was binned in.
      float t = std::floor((p[a] - origin_[a]) * inv_cell_);
      t = std::clamp(t, -2.0f, static_cast<float>(kMaxCellsPerAxis) + 2.0f);
      c[a] = (t == t) ? static_cast<int>(t) : -2;  // NaN-safe
    }
    return c;
  }
  bool inside(const Vec3i& c) const {
    return c.x() >= 0 && c.y() >= 0 && c.z() >= 0 && c.x() < dims_.x() && c.y() < dims_.y() &&
           c.z() < dims_.z();
  }
  /// Particles of a cell (empty outside the grid).
  ParticleRange particles_of(const Vec3i& c) const;

  /// Cells holding particles, in sorted order (their ranges cover 0..n-1 in sequence).
  std::span<const OccupiedCell> occupied_cells() const { return occupied_; }

  /// Cells are grouped in blocks of kBlockCells^3 for a coarse "is anything here" summary,
  /// filled by the build.
  static constexpr int kBlockCells = CellBlocks::kCells;
  /// Whether any block of cells overlapping cells a..b (already clamped to the grid) holds a
  /// particle: conservative (a block holds more cells than the box may cover), so a query over
  /// empty space reads a few bytes (CellBlocks::any) instead of the cell array. Always true in
  /// sparse mode.
  bool blocks_hold_particles(const Vec3i& a, const Vec3i& b) const { return !dense_ || blocks_.any(a, b); }
  /// The cells a..b of the box [lo, hi] clamped to the grid; false if the box misses the grid
  /// (or the grid is empty).
  bool box_cells(const Vec3f& lo, const Vec3f& hi, Vec3i& a, Vec3i& b) const {
    if (occupied_.empty()) return false;
    a = cell_of(lo).cwiseMax(Vec3i::Zero());
    b = cell_of(hi).cwiseMin(dims_ - Vec3i::Ones());
    return (a.array() <= b.array()).all();
  }
  /// box_cells, and false too if no block overlapping them holds a particle (blocks_hold_particles).
  bool box_may_hold_particles(const Vec3f& lo, const Vec3f& hi, Vec3i& a, Vec3i& b) const {
    return box_cells(lo, hi, a, b) && blocks_hold_particles(a, b);
  }

  /// Calls f(const OccupiedCell&) for every occupied cell overlapped by the box [lo, hi].
  template <class F>
  void for_each_cell_in_box(const Vec3f& lo, const Vec3f& hi, F&& f) const;
  /// The same for the cells a..b (already clamped to the grid). In sparse mode a range of more
  /// cells than are occupied walks the occupied ones instead of looking up every cell.
  template <class F>
  void for_each_cell_in_range(const Vec3i& a, const Vec3i& b, F&& f) const;

  /// Calls f(ParticleRange) for the particles of cells (i0..i1, j, k), clamped to the grid: one
  /// contiguous run in dense mode, one per occupied cell in sparse mode.
  template <class F>
  void for_each_run_in_row(int i0, int i1, int j, int k, F&& f) const;

  /// Dense mode: slice k's row bits, dims().y() / 64 words rounded up: bit j % 64 of word j / 64
  /// is set when row (·, j, k) holds a particle anywhere along x. A small table that stays in
  /// cache: a triangle's box crosses several rows of cells for each one that holds blood, and
  /// the empty ones then cost no load of the cell starts.
  const std::uint64_t* row_bits(int k) const { return row_bits_.data() + static_cast<std::size_t>(k) * row_words_; }

  /// Whether any cell (i0..i1, j, k) holds particles (true in sparse mode: not worth a lookup).
  bool row_has_particles(int i0, int i1, int j, int k) const {
    if (!dense_) return true;
    i0 = std::max(i0, 0);
    i1 = std::min(i1, dims_.x() - 1);
    if (i0 > i1 || j < 0 || k < 0 || j >= dims_.y() || k >= dims_.z() || occupied_.empty() || !row_occupied(j, k))
      return false;
    const std::int64_t row = linear(Vec3i(0, j, k));
    return cell_start_[row + i0] != cell_start_[row + i1 + 1];
  }

  /// Calls f(ParticleRange) for contiguous particle runs covering every cell within `reach`
  /// cells of c (reach 1: the cell and its 26 neighbours). In dense mode one run per row of cells.
  template <class F>
  void for_each_neighbor_run(const Vec3i& c, int reach, F&& f) const;

  /// Sorted particle s is the caller's particle order()[s].
  std::span<const std::uint32_t> order() const { return order_; }
  /// Positions in sorted order (m).
  const float* sorted_x() const { return sx_.data(); }
  const float* sorted_y() const { return sy_.data(); }
  const float* sorted_z() const { return sz_.data(); }
  /// Declares that the caller has reordered its particles into the grid's order (e.g.
  /// ParticleSet::permute(order())), so that sorted index == particle index from now on.
  void relabel_identity();

 private:
  std::int64_t linear(const Vec3i& c) const {
    return c.x() + dims_.x() * (static_cast<std::int64_t>(c.y()) +
                                static_cast<std::int64_t>(dims_.y()) * c.z());
  }
  /// Dense mode, (j, k) inside the grid: whether row (·, j, k) holds particles. Only such rows'
  /// cell starts (and the one after each row's last cell) are written by a build: the others
  /// hold stale values and must not be read.
  bool row_occupied(int j, int k) const {
    return (row_bits_[static_cast<std::size_t>(k) * row_words_ + (static_cast<unsigned>(j) >> 6)] >> (j & 63)) & 1u;
  }
  std::int64_t find_sparse(std::int64_t key) const;  // index into occupied_, or -1
  void build_dense(const float* x, const float* y, const float* z, std::size_t n, int threads);
  void build_sparse(const float* x, const float* y, const float* z, std::size_t n);

  bool dense_ = true;
  float cell_ = 0.0f;
  float inv_cell_ = 0.0f;
  Vec3f origin_{Vec3f::Zero()};
  Vec3i dims_{Vec3i::Zero()};
  Aabb bounds_;
  std::vector<std::uint32_t> cell_start_;  // dense: ncells + 1 prefix sums, valid in occupied rows (row_occupied)
  std::vector<OccupiedCell> occupied_;
  CellBlocks blocks_;                      // dense: the blocks of cells that hold particles
  std::vector<std::uint64_t> row_bits_;    // dense: bit j of slice k's words = row (j, k) occupied
  std::size_t row_words_ = 0;              // dense: 64-bit words per slice (dims.y / 64, rounded up)
  std::vector<std::int64_t> hash_keys_;    // sparse: open addressing, -1 = empty
  std::vector<std::uint32_t> hash_slots_;
  std::vector<std::uint32_t> order_;
  std::vector<float> sx_, sy_, sz_;
  std::vector<std::uint32_t> cell_id_;     // build scratch
  std::vector<std::uint32_t> thread_hist_; // build scratch
  std::vector<std::uint32_t> sort_keys_;   // build scratch (few particles in a large box)
  std::vector<std::pair<std::int64_t, std::uint32_t>> sparse_keys_;  // build scratch
};

// ---- inline templates ----

template <class F>
void UniformGrid::for_each_cell_in_box(const Vec3f& lo, const Vec3f& hi, F&& f) const {
  if (occupied_.empty()) return;
  for_each_cell_in_range(cell_of(lo).cwiseMax(Vec3i::Zero()), cell_of(hi).cwiseMin(dims_ - Vec3i::Ones()), f);
}

template <class F>
void UniformGrid::for_each_cell_in_range(const Vec3i& a, const Vec3i& b, F&& f) const {
  if (occupied_.empty() || (a.array() > b.array()).any()) return;
  const std::int64_t box_cells = std::int64_t{b.x() - a.x() + 1} * (b.y() - a.y() + 1) *
                                 (b.z() - a.z() + 1);
  if (!dense_ && box_cells > static_cast<std::int64_t>(occupied_.size())) {
    for (const OccupiedCell& c : occupied_)
      if ((c.coords.array() >= a.array()).all() && (c.coords.array() <= b.array()).all()) f(c);
    return;
  }
  for (int k = a.z(); k <= b.z(); ++k)
    for (int j = a.y(); j <= b.y(); ++j) {
      if (dense_) {
        if (!row_occupied(j, k)) continue;
        const std::int64_t row = linear(Vec3i(0, j, k));
        for (int i = a.x(); i <= b.x(); ++i) {
          const std::uint32_t s = cell_start_[row + i], e = cell_start_[row + i + 1];
          if (s != e) f(OccupiedCell{Vec3i(i, j, k), ParticleRange{s, e}});
        }
      } else {
        for (int i = a.x(); i <= b.x(); ++i) {
          const std::int64_t slot = find_sparse(linear(Vec3i(i, j, k)));
          if (slot >= 0) f(occupied_[slot]);
        }
      }
    }
}

template <class F>
void UniformGrid::for_each_run_in_row(int i0, int i1, int j, int k, F&& f) const {
  i0 = std::max(i0, 0);
  i1 = std::min(i1, dims_.x() - 1);
  if (i0 > i1 || j < 0 || k < 0 || j >= dims_.y() || k >= dims_.z() || occupied_.empty()) return;
  if (dense_) {
    if (!row_occupied(j, k)) return;
    const std::int64_t row = linear(Vec3i(0, j, k));
    const std::uint32_t s = cell_start_[row + i0], e = cell_start_[row + i1 + 1];
    if (s != e) f(ParticleRange{s, e});
    return;
  }
  for (int i = i0; i <= i1; ++i) {
    const std::int64_t slot = find_sparse(linear(Vec3i(i, j, k)));
    if (slot >= 0) f(occupied_[slot].particles);
  }
}

template <class F>
void UniformGrid::for_each_neighbor_run(const Vec3i& c, int reach, F&& f) const {
  const int i0 = std::max(c.x() - reach, 0), i1 = std::min(c.x() + reach, dims_.x() - 1);
  const int j0 = std::max(c.y() - reach, 0), j1 = std::min(c.y() + reach, dims_.y() - 1);
  const int k0 = std::max(c.z() - reach, 0), k1 = std::min(c.z() + reach, dims_.z() - 1);
  if (i0 > i1) return;
  for (int k = k0; k <= k1; ++k)
    for (int j = j0; j <= j1; ++j) {
      if (dense_) {
        if (!row_occupied(j, k)) continue;
        const std::int64_t row = linear(Vec3i(0, j, k));
        const std::uint32_t s = cell_start_[row + i0], e = cell_start_[row + i1 + 1];
        if (s != e) f(ParticleRange{s, e});
      } else {
        for (int i = i0; i <= i1; ++i) {
          const std::int64_t slot = find_sparse(linear(Vec3i(i, j, k)));
          if (slot >= 0) f(occupied_[slot].particles);
        }
      }
    }
}

}  // namespace hemo
