#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "../../src/core/radix_sort.hpp"

using hemo::detail::bits_for;
using hemo::detail::radix_sort;

TEST(RadixSort, BitsFor) {
  EXPECT_EQ(bits_for(0), 1u);
  EXPECT_EQ(bits_for(1), 1u);
  EXPECT_EQ(bits_for(2), 2u);
  EXPECT_EQ(bits_for(13069), 14u);
  EXPECT_EQ(bits_for(16384), 15u);
  EXPECT_EQ(bits_for(~std::uint64_t{0}), 64u);
}

// Every key width the callers use (contact keys of 20-40 bits, cell ids of 10-32 bits, full
// 64-bit keys): the same order as a stable comparison sort, payload carried along, duplicates
// kept in input order.
TEST(RadixSort, MatchesAStableSortForEveryKeyWidth) {
  std::mt19937_64 rng(7);
  for (unsigned bits : {1u, 5u, 12u, 13u, 24u, 25u, 35u, 36u, 37u, 48u, 64u}) {
    for (std::size_t n : {1u, 2u, 3u, 100u, 101u, 5000u, 4999u}) {
      SCOPED_TRACE("bits " + std::to_string(bits) + ", n " + std::to_string(n));
      std::vector<std::uint64_t> keys(n);
      const std::uint64_t mask = bits == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1;
      // Few distinct values for some widths, so that equal keys occur and stability matters.
      const std::uint64_t spread = n > 50 && bits > 8 ? mask >> 3 : mask;
      for (auto& k : keys) k = rng() & spread;
      std::vector<std::uint32_t> payload(n);
      std::iota(payload.begin(), payload.end(), 0u);
      std::vector<std::uint32_t> expect = payload;
      std::stable_sort(expect.begin(), expect.end(), [&](std::uint32_t a, std::uint32_t b) { return keys[a] < keys[b]; });
      std::vector<std::uint64_t> sorted = keys, ks;
      std::vector<std::uint32_t> ps;
      radix_sort(sorted, payload, ks, ps, bits);
      ASSERT_EQ(payload, expect);
      for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(sorted[i], keys[expect[i]]);
    }
  }
  // 32-bit keys with the default width.
  std::vector<std::uint32_t> k32(3000), p(3000), ks;
  std::vector<std::uint32_t> ps;
  for (auto& k : k32) k = static_cast<std::uint32_t>(rng());
  std::iota(p.begin(), p.end(), 0u);
  const std::vector<std::uint32_t> orig = k32;
  radix_sort(k32, p, ks, ps);
  EXPECT_TRUE(std::is_sorted(k32.begin(), k32.end()));
  for (std::size_t i = 0; i < p.size(); ++i) ASSERT_EQ(orig[p[i]], k32[i]);
}
