#include <gtest/gtest.h>

#include "hemo/particles.hpp"

using namespace hemo;

namespace {
ParticleSet make(std::size_t n) {
  ParticleSet ps;
  for (std::size_t i = 0; i < n; ++i) {
    const float f = static_cast<float>(i);
    ps.add(Vec3f(f, 2 * f, 3 * f), Vec3f(-f, -2 * f, -3 * f), 1.0f + f);
    // Give every field a distinct value so a field that is not moved shows up.
    for (std::size_t k = 0; k < kFieldCount; ++k) ps.data(static_cast<Field>(k))[i] = 100.0f * k + f;
  }
  return ps;
}
}  // namespace

TEST(Particles, AddSetsPositionVelocityMassAndStableIds) {
  ParticleSet ps;
  ps.add(Vec3f(1, 2, 3), Vec3f(4, 5, 6), 0.5f);
  ps.add(Vec3f(7, 8, 9), Vec3f::Zero(), 0.25f);
  ASSERT_EQ(ps.size(), 2u);
  EXPECT_EQ(ps.position(0), Vec3f(1, 2, 3));
  EXPECT_EQ(ps.previous_position(0), Vec3f(1, 2, 3));
  EXPECT_EQ(ps.velocity(0), Vec3f(4, 5, 6));
  EXPECT_EQ(ps.get(Field::Mass, 1), 0.25f);
  EXPECT_EQ(ps.ids()[0], 0u);
  EXPECT_EQ(ps.ids()[1], 1u);
}

TEST(Particles, PermuteMovesEveryFieldAndId) {
  ParticleSet ps = make(5);
  const std::vector<std::uint32_t> order{3, 0, 4, 1, 2};
  ps.permute(order);
  for (std::size_t k = 0; k < 5; ++k) {
    for (std::size_t f = 0; f < kFieldCount; ++f)
      EXPECT_EQ(ps.get(static_cast<Field>(f), k), 100.0f * f + order[k]) << field_name(static_cast<Field>(f));
    EXPECT_EQ(ps.ids()[k], order[k]);
  }
}

TEST(Particles, RemoveFlaggedKeepsOrderOfTheRest) {
  ParticleSet ps = make(6);
  const std::vector<std::uint8_t> flags{0, 1, 0, 1, 1, 0};
  EXPECT_EQ(ps.remove_flagged(flags), 3u);
  ASSERT_EQ(ps.size(), 3u);
  const std::uint32_t kept[3] = {0, 2, 5};
  for (std::size_t k = 0; k < 3; ++k) {
    for (std::size_t f = 0; f < kFieldCount; ++f)
      EXPECT_EQ(ps.get(static_cast<Field>(f), k), 100.0f * f + kept[k]);
    EXPECT_EQ(ps.ids()[k], kept[k]);
  }
  // New particles get fresh ids, never a removed one's.
  ps.add(Vec3f::Zero(), Vec3f::Zero(), 1.0f);
  EXPECT_EQ(ps.ids()[3], 6u);
}

TEST(Particles, FieldNamesAreUniqueAndNonEmpty) {
  for (std::size_t a = 0; a < kFieldCount; ++a) {
    EXPECT_FALSE(field_name(static_cast<Field>(a)).empty());
    for (std::size_t b = a + 1; b < kFieldCount; ++b)
      EXPECT_NE(field_name(static_cast<Field>(a)), field_name(static_cast<Field>(b)));
  }
}
