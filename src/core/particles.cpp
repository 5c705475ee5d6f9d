#include "hemo/particles.hpp"
#include "hemo/parallel.hpp"

#include <omp.h>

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
  // Each field gathered into its spare, which becomes the field. Every thread gathers its share
  // of the particles, in every field and the ids, in one parallel region: the same share as the
  // static loops over particles that follow, so each thread's writes land in the cache that reads
  // them next. (Fields shared out among the threads, each thread writing whole fields, left
  // half of each field in the other core's cache.)
  const std::int64_t n = static_cast<std::int64_t>(size_);
  const int nf = static_cast<int>(fields_.size());
  for (int q = 0; q < nf; ++q) spare_[q].resize(size_);
  scratch_ids_.resize(size_);
#pragma omp parallel num_threads(threads_for(0, size_))
  {
    const int t = omp_get_thread_num(), T = omp_get_num_threads();
    // The static schedule's share: contiguous, in thread order.
    const std::int64_t b = n * t / T, e = n * (t + 1) / T;
    for (int q = 0; q < nf; ++q) {
      const float* src = fields_[q].data();
      float* dst = spare_[q].data();
      for (std::int64_t k = b; k < e; ++k) dst[k] = src[order[k]];
    }
    for (std::int64_t k = b; k < e; ++k) scratch_ids_[k] = ids_[order[k]];
  }
  for (int q = 0; q < nf; ++q) fields_[q].swap(spare_[q]);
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

}  // namespace hemo
