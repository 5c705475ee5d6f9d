#pragma once
/// Scenes and workloads defined once, used by the CLI, the benchmarks and the tests.
#include <cstdint>
#include <vector>

#include "hemo/particles.hpp"
#include "hemo/sph.hpp"

namespace hemo::apps {

/// n points of a cubic lattice of spacing d filling a box from the origin (side ceil(cbrt n)),
/// each jittered uniformly by +-jitter*d per axis, in random order when shuffle is true.
struct PointCloud {
  std::vector<float> x, y, z;
  std::size_t size() const { return x.size(); }
};
PointCloud jittered_lattice(std::size_t n, float d, float jitter, std::uint32_t seed, bool shuffle);

/// Adds a block of fluid particles on a regular lattice of spacing settings.spacing(), filling
/// [lo, hi] (first particle centre at lo + r), at rest. Returns how many were added.
std::size_t add_fluid_block(ParticleSet& ps, const FluidSettings& settings, const Vec3f& lo,
                            const Vec3f& hi, const Vec3f& velocity = Vec3f::Zero());

/// The collapsing blood column of the first demo: a column of width x depth x height in the
/// corner of a box (m). Returns settings with the box domain enabled; fills ps.
FluidSettings collapsing_column(ParticleSet& ps, float particle_radius, float width, float depth,
                                float height, float box_length);

}  // namespace hemo::apps
