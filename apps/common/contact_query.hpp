#pragma once
/// Detection for particles held in the caller's own order (the CLI, tests, benchmarks): builds
/// the NNPS grid the way the SPH step does (cell = support h; for `paper`, the paper's cell
/// length), gathers the particle paths into grid order and runs a detector.
#include <vector>

#include "hemo/collision.hpp"

namespace hemo::apps {

struct ParticleArrays {
  std::vector<float> x, y, z;     ///< end of step (m)
  std::vector<float> px, py, pz;  ///< start of step (m)
  std::size_t size() const { return x.size(); }
};

class ContactQuery {
 public:
  /// Builds the grid over the end positions with cell = support (or paper_cell_size).
  Status build_grid(const ParticleArrays& p, const TissueSurface& surface, float support,
                    DetectorKind kind, int threads = 0);
  /// Runs the detector on the grid of the last build_grid.
  Status detect(DetectorKind kind, const TissueSurface& surface, const DetectSettings& s,
                std::vector<Contact>& contacts, DetectStats& stats);
  const UniformGrid& grid() const { return grid_; }
  /// The particle paths of the last build_grid, in the grid's order (what detectors take).
  const ParticlePaths& paths() const { return paths_; }
  double grid_ms() const { return grid_ms_; }

 private:
  UniformGrid grid_;
  std::vector<float> sorted_;
  ParticlePaths paths_;
  std::unique_ptr<CollisionDetector> detectors_[4];
  double grid_ms_ = 0;
};

}  // namespace hemo::apps
