#pragma once
/// Neighbour lists in compressed-row form, built from a UniformGrid.
///
/// Indices are sorted indices of the grid (equal to particle indices once the caller has
/// reordered its particles, see UniformGrid::relabel_identity). Particle s's neighbours are
/// indices[offsets[s] .. offsets[s+1]): every other particle at distance < radius, in the order
/// of the grid (deterministic, independent of the thread count). A particle is not its own
/// neighbour.
#include <cstdint>
#include <span>
#include <vector>

#include "hemo/grid.hpp"

namespace hemo {

class NeighborList {
 public:
  /// radius: search radius (m), usually the kernel support h; may exceed the grid's cell size.
  /// threads: OpenMP threads (0 = default). Reuses its buffers: no allocation once warmed up.
  void build(const UniformGrid& grid, float radius, int threads = 0);

  std::size_t particle_count() const { return offsets_.empty() ? 0 : offsets_.size() - 1; }
  std::span<const std::uint32_t> of(std::uint32_t s) const {
    return {indices_.data() + offsets_[s], indices_.data() + offsets_[s + 1]};
  }
  std::span<const std::uint32_t> offsets() const { return offsets_; }
  std::span<const std::uint32_t> indices() const { return indices_; }
  std::size_t total() const { return indices_.size(); }

 private:
  std::vector<std::uint32_t> offsets_;
  std::vector<std::uint32_t> indices_;
  std::vector<std::vector<std::uint32_t>> block_buffers_;
  std::vector<std::uint32_t> block_first_cell_;
};

/// Neighbours of every particle by testing all pairs, O(n^2); the oracle of the tests.
/// Same criterion (squared distance < radius^2 in float) and same output form.
void brute_force_neighbors(const float* x, const float* y, const float* z, std::size_t n,
                           float radius, std::vector<std::vector<std::uint32_t>>& out);

}  // namespace hemo
