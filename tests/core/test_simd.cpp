#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "../../src/collision/simd.hpp"

using hemo::detail::simd::append_lanes;
using hemo::detail::simd::compress_store;
using hemo::detail::simd::f8;

// Every 8-bit mask: the set lanes' indices come out in order, left-packed, and the end advances
// by their count; slots past the end may be written, nothing past the eighth.
TEST(Simd, AppendLanesPacksTheSetLanesInOrder) {
  for (unsigned mask = 0; mask < 256; ++mask) {
    std::vector<std::uint32_t> buf(3 + 8 + 3, 0xdeadbeefu);
    std::uint32_t* out = buf.data() + 3;
    std::uint32_t* end = append_lanes(out, 1000u, mask);
    std::vector<std::uint32_t> want;
    for (std::uint32_t k = 0; k < 8; ++k)
      if (mask & (1u << k)) want.push_back(1000u + k);
    ASSERT_EQ(end - out, static_cast<std::ptrdiff_t>(want.size())) << "mask " << mask;
    for (std::size_t k = 0; k < want.size(); ++k) ASSERT_EQ(out[k], want[k]) << "mask " << mask << ", slot " << k;
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(buf[k], 0xdeadbeefu) << "written before the output, mask " << mask;
      ASSERT_EQ(buf[11 + k], 0xdeadbeefu) << "written past eight slots, mask " << mask;
    }
  }
  // Appends chain: consecutive blocks of a run, as the list builders use them.
  std::vector<std::uint32_t> buf(64);
  std::uint32_t* end = buf.data();
  end = append_lanes(end, 0u, 0b10100101u);
  end = append_lanes(end, 8u, 0b00000000u);
  end = append_lanes(end, 16u, 0b11000001u);
  const std::vector<std::uint32_t> got(buf.data(), end);
  EXPECT_EQ(got, (std::vector<std::uint32_t>{0, 2, 5, 7, 16, 22, 23}));
}

// The same for values: every 8-bit mask stores the set lanes' values in order from the output
// on, nothing before it and nothing past its eighth slot.
TEST(Simd, CompressStorePacksTheSetLanesValuesInOrder) {
  const f8 v{10.5f, -1.0f, 3.25f, 7.0f, 0.0f, 1e30f, -2.5f, 42.0f};
  for (unsigned mask = 0; mask < 256; ++mask) {
    std::vector<float> buf(3 + 8 + 3, -777.0f);
    compress_store(buf.data() + 3, v, mask);
    std::size_t n = 0;
    for (int k = 0; k < 8; ++k)
      if (mask & (1u << k)) {
        ASSERT_EQ(buf[3 + n++], v[k]) << "mask " << mask << ", lane " << k;
      }
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(buf[k], -777.0f) << "written before the output, mask " << mask;
      ASSERT_EQ(buf[11 + k], -777.0f) << "written past eight slots, mask " << mask;
    }
  }
}
