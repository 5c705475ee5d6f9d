#include "workloads.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace hemo::apps {

PointCloud jittered_lattice(std::size_t n, float d, float jitter, std::uint32_t seed, bool shuffle) {
  PointCloud c;
  const std::size_t side = static_cast<std::size_t>(std::ceil(std::cbrt(static_cast<double>(n)) - 1e-9));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-jitter * d, jitter * d);
  c.x.reserve(n);
  c.y.reserve(n);
  c.z.reserve(n);
  for (std::size_t k = 0; k < side && c.size() < n; ++k)
    for (std::size_t j = 0; j < side && c.size() < n; ++j)
      for (std::size_t i = 0; i < side && c.size() < n; ++i) {
        c.x.push_back(d * static_cast<float>(i) + u(rng));
        c.y.push_back(d * static_cast<float>(j) + u(rng));
        c.z.push_back(d * static_cast<float>(k) + u(rng));
      }
  if (shuffle) {
    std::vector<std::uint32_t> perm(c.size());
    std::iota(perm.begin(), perm.end(), 0u);
    std::shuffle(perm.begin(), perm.end(), rng);
    PointCloud s;
    s.x.resize(c.size());
    s.y.resize(c.size());
    s.z.resize(c.size());
    for (std::size_t i = 0; i < c.size(); ++i) {
      s.x[i] = c.x[perm[i]];
      s.y[i] = c.y[perm[i]];
      s.z[i] = c.z[perm[i]];
    }
    return s;
  }
  return c;
}

std::size_t add_fluid_block(ParticleSet& ps, const FluidSettings& s, const Vec3f& lo,
                            const Vec3f& hi, const Vec3f& velocity) {
  const float d = s.spacing(), r = s.particle_radius;
  const Vec3f ext = hi - lo;
  Vec3i cnt;
  for (int a = 0; a < 3; ++a) cnt[a] = std::max(0, static_cast<int>(std::floor(ext[a] / d + 1e-4f)));
  const float m = s.particle_mass();
  std::size_t added = 0;
  for (int k = 0; k < cnt.z(); ++k)
    for (int j = 0; j < cnt.y(); ++j)
      for (int i = 0; i < cnt.x(); ++i) {
        ps.add(lo + Vec3f(r + d * i, r + d * j, r + d * k), velocity, m);
        ++added;
      }
  return added;
}

FluidSettings collapsing_column(ParticleSet& ps, float particle_radius, float width, float depth,
                                float height, float box_length) {
  FluidSettings s;
  s.particle_radius = particle_radius;
  s.domain.enabled = true;
  s.domain.box.lo = Vec3f::Zero();
  s.domain.box.hi = Vec3f(box_length, depth, 1.5f * height);
  add_fluid_block(ps, s, Vec3f::Zero(), Vec3f(width, depth, height));
  return s;
}

}  // namespace hemo::apps
