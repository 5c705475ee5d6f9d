#include "hemo/particles.hpp"
#include "hemo/parallel.hpp"

#include <algorithm>
#include <cassert>

namespace hemo {

std::string_view field_name(Field f) {
  static constexpr std::array<std::string_view, kFieldCount> names = {
      "x", "y", "z", "vx", "vy", "vz", "x_prev", "y_prev", "z_prev",
      "ax", "ay", "az", "density", "pressure", "mass", "viscosity"};
  return names[static_cast<std::size_t>(f)];
}

std::size_t ParticleSet::add(const Vec3f& position, const Vec3f& velocity, float mass) {
  for (auto& f : fields_) f.push_back(0.0f);
  ids_.push_back(next_id_++);
  const std::size_t i = size_++;
  set_position(i, position);
  set3(Field::PrevX, i, position);
  set_velocity(i, velocity);
  fields_[static_cast<std::size_t>(Field::Mass)][i] = mass;
  return i;
}

void ParticleSet::reserve(std::size_t n) {
  for (auto& f : fields_) f.reserve(n);
  ids_.reserve(n);
}

void ParticleSet::clear() {
  for (auto& f : fields_) f.clear();
  ids_.clear();
  size_ = 0;
}

void ParticleSet::permute(std::span<const std::uint32_t> order) {
  assert(order.size() == size_);
  // Each field gathered into its spare, which becomes the field. Many particles: each field by
  // all threads; few: the fields shared out among the threads (every SPH step permutes ~20
  // fields of a few thousand particles: serial, that was ~2% of the step).
  const std::int64_t n = static_cast<std::int64_t>(size_);
  const int nf = static_cast<int>(fields_.size());
  const int threads = resolve_threads(0);
  auto gather = [&](int q, int inner_threads) {
    std::vector<float>& f = fields_[q];
    std::vector<float>& dst = spare_[q];
    dst.resize(size_);
#pragma omp parallel for num_threads(inner_threads) schedule(static) if (inner_threads > 1)
    for (std::int64_t k = 0; k < n; ++k) dst[k] = f[order[k]];
    f.swap(dst);
  };
  if (n > 50000) {
    for (int q = 0; q < nf; ++q) gather(q, threads);
  } else {
#pragma omp parallel for num_threads(threads) schedule(static) if (n > 2000)
    for (int q = 0; q < nf; ++q) gather(q, 1);
  }
  scratch_ids_.resize(size_);
  for (std::size_t k = 0; k < size_; ++k) scratch_ids_[k] = ids_[order[k]];
  ids_.swap(scratch_ids_);
}

std::size_t ParticleSet::remove_flagged(std::span<const std::uint8_t> flags) {
  assert(flags.size() == size_);
  std::size_t w = 0;
  for (std::size_t r = 0; r < size_; ++r) {
    if (flags[r]) continue;
    if (w != r) {
      for (auto& f : fields_) f[w] = f[r];
      ids_[w] = ids_[r];
    }
    ++w;
  }
  const std::size_t removed = size_ - w;
  for (auto& f : fields_) f.resize(w);
  ids_.resize(w);
  size_ = w;
  return removed;
}

void ParticleSet::store_previous_positions() {
  std::copy_n(data(Field::X), size_, data(Field::PrevX));
  std::copy_n(data(Field::Y), size_, data(Field::PrevY));
  std::copy_n(data(Field::Z), size_, data(Field::PrevZ));
}

}  // namespace hemo
