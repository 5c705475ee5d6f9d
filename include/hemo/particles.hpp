#pragma once
/// Structure-of-arrays particle storage.
///
/// Every per-particle quantity is one entry of `Field`; all float fields live in one table, so
/// permuting (the spatial sort), appending (emitters), removing (sinks, particles leaving the
/// domain) and writing (VTK output) touch every field with no per-field code. A particle's index
/// changes when the set is sorted; its `id` does not, so a host can follow one particle.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

#include "hemo/types.hpp"

namespace hemo {

enum class Field : std::uint8_t {
  X, Y, Z,            ///< position (m)
  VX, VY, VZ,         ///< velocity (m/s)
  PrevX, PrevY, PrevZ,///< position at the start of the last step (m), for continuous collision
  AX, AY, AZ,         ///< acceleration of the current step (m/s^2)
  Density,            ///< kg/m^3
  Pressure,           ///< Pa
  Mass,               ///< kg
  Viscosity,          ///< dynamic viscosity (Pa s) of the last force evaluation (Carreau: per particle)
  Count
};
inline constexpr std::size_t kFieldCount = static_cast<std::size_t>(Field::Count);

/// Name of a field as written to output files ("x", "vx", "density", ...).
std::string_view field_name(Field f);

class ParticleSet {
 public:
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }

  float* data(Field f) { return fields_[static_cast<std::size_t>(f)].data(); }
  const float* data(Field f) const { return fields_[static_cast<std::size_t>(f)].data(); }
  std::span<float> span(Field f) { return {data(f), size_}; }
  std::span<const float> span(Field f) const { return {data(f), size_}; }
  const std::uint32_t* ids() const { return ids_.data(); }

  Vec3f position(std::size_t i) const { return {get(Field::X, i), get(Field::Y, i), get(Field::Z, i)}; }
  Vec3f velocity(std::size_t i) const { return {get(Field::VX, i), get(Field::VY, i), get(Field::VZ, i)}; }
  Vec3f previous_position(std::size_t i) const {
    return {get(Field::PrevX, i), get(Field::PrevY, i), get(Field::PrevZ, i)};
  }
  void set_position(std::size_t i, const Vec3f& p) { set3(Field::X, i, p); }
  void set_velocity(std::size_t i, const Vec3f& v) { set3(Field::VX, i, v); }
  float get(Field f, std::size_t i) const { return fields_[static_cast<std::size_t>(f)][i]; }

  /// Appends one particle at rest state (previous position = position, other fields 0).
  /// Returns its index; its stable id is returned by ids()[index].
  std::size_t add(const Vec3f& position, const Vec3f& velocity, float mass);
  void reserve(std::size_t n);
  void clear();

  /// Reorders all fields: new particle k is old particle order[k]. `order` must be a permutation
  /// of 0..size()-1. Uses an internal scratch buffer, so no allocation once warmed up.
  void permute(std::span<const std::uint32_t> order);

  /// Removes every particle whose flag is non-zero, keeping the others in order.
  /// Returns how many were removed.
  std::size_t remove_flagged(std::span<const std::uint8_t> flags);


 private:
  void set3(Field first, std::size_t i, const Vec3f& v) {
    auto k = static_cast<std::size_t>(first);
    fields_[k][i] = v.x();
    fields_[k + 1][i] = v.y();
    fields_[k + 2][i] = v.z();
  }

  std::size_t size_ = 0;
  std::array<std::vector<float>, kFieldCount> fields_;
  std::vector<std::uint32_t> ids_;
  std::uint32_t next_id_ = 0;
  std::array<std::vector<float>, kFieldCount> spare_;  // permute's per-field targets
  std::vector<std::uint32_t> scratch_ids_;
};

}  // namespace hemo
