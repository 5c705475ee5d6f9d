#pragma once
// Internal: per-triangle data of one detection call and the pair test shared by all detectors.
#include <cmath>
#include <vector>

#include "hemo/collision.hpp"
#include "hemo/geometry.hpp"

namespace hemo::detail {

/// Per-triangle data for one call. The cheap reject (slab and three edge planes of the end-state
/// triangle, grown by `reach`) is conservative: a particle whose end position passes none of them
/// is farther than r + its displacement + the triangle's displacement from the end triangle, so
/// it cannot touch the triangle at any time of the step.
struct PreparedTriangle {
  float nx, ny, nz, nd;        ///< unit normal and offset of the end-state plane
  float ex[3], ey[3], ez[3], ed[3];  ///< inward edge-plane normals and offsets
  float reach;                 ///< r + particle displacement bound + triangle displacement + margin
  Vec3f lo, hi;                ///< swept box grown by r + particle displacement bound + margin
  bool active;                 ///< false: degenerate, skipped
  bool always_test;            ///< end state degenerate: no cheap reject, exact test only
};

struct CallContext {
  double radius, tolerance;
  float max_disp;
  std::vector<PreparedTriangle> tris;
  std::size_t skipped_degenerate = 0;
};

/// Fills ctx for this call (parallel over triangles).
void prepare(const TissueSurface& surface, const ParticlePaths& paths, const DetectSettings& s,
             int threads, CallContext& ctx);

/// Cheap reject for end position (x, y, z); true = candidate for the exact test.
inline bool may_touch(const PreparedTriangle& t, float x, float y, float z) {
  const float R = t.reach;
  const float d = t.nx * x + t.ny * y + t.nz * z - t.nd;
  bool ok = std::fabs(d) <= R;
  for (int k = 0; k < 3; ++k) ok &= (t.ex[k] * x + t.ey[k] * y + t.ez[k] * z - t.ed[k]) >= -R;
  return ok | t.always_test;
}

/// The exact continuous test for particle s (paths index) and triangle tri. On contact fills c
/// (particle field left for the caller) and returns true.
bool exact_test(const TissueSurface& surface, const ParticlePaths& paths, const CallContext& ctx,
                std::uint32_t s, std::uint32_t tri, Contact& c, bool& capped);

}  // namespace hemo::detail
