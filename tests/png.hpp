#pragma once
// Reading back the PNGs that the apps write (apps::write_png: RGB, 8 bits, one IDAT, no filters),
// for tests that look at pictures and plots.
#include <gtest/gtest.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace hemo::test {

/// The pixels of a PNG that write_png made (RGB, 8 bits, one IDAT, filter 0 on every row),
/// checking its structure on the way: signature, IHDR's size, chunk lengths that add up to the
/// file, an IEND, and each row's filter byte. Empty where any of that fails (with a gtest failure).
inline std::vector<unsigned char> read_png(const std::filesystem::path& file, std::uint32_t w, std::uint32_t h) {
  std::ifstream in(file, std::ios::binary);
  std::vector<unsigned char> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (b.size() <= 8u + 25u) {
    ADD_FAILURE() << file << ": " << b.size() << " bytes";
    return {};
  }
  const unsigned char sig[8] = {137, 'P', 'N', 'G', 13, 10, 26, 10};
  EXPECT_TRUE(std::equal(sig, sig + 8, b.begin()));
  auto be32 = [&](std::size_t o) { return (std::uint32_t{b[o]} << 24) | (b[o + 1] << 16) | (b[o + 2] << 8) | b[o + 3]; };
  EXPECT_EQ(std::string(b.begin() + 12, b.begin() + 16), "IHDR");
  EXPECT_EQ(be32(16), w);
  EXPECT_EQ(be32(20), h);
  // Walk the chunks: lengths add up to the file; IDAT inflates to every scanline, each with its
  // filter byte.
  std::size_t o = 8;
  bool end = false;
  const std::size_t stride = 3u * w + 1u;
  std::vector<unsigned char> raw(h * stride + 16u);
  uLongf raw_size = 0;
  while (o + 12 <= b.size()) {
    const std::uint32_t len = be32(o);
    const std::string type(b.begin() + o + 4, b.begin() + o + 8);
    if (type == "IDAT") {
      raw_size = raw.size();
      EXPECT_EQ(uncompress(raw.data(), &raw_size, b.data() + o + 8, len), Z_OK);
    }
    if (type == "IEND") end = true;
    o += 12 + len;
  }
  EXPECT_TRUE(end);
  EXPECT_EQ(o, b.size());
  if (raw_size != h * stride) {
    ADD_FAILURE() << file << ": " << raw_size << " bytes of scanlines, not " << h * stride;
    return {};
  }
  std::vector<unsigned char> rgb;
  for (std::size_t row = 0; row < h; ++row) {
    EXPECT_EQ(raw[row * stride], 0u);
    rgb.insert(rgb.end(), raw.begin() + row * stride + 1, raw.begin() + (row + 1) * stride);
  }
  return rgb;
}

/// How many pixels of rectangle [x0, x1) x [y0, y1) of a w-wide image have colour c.
inline std::size_t count_colour(const std::vector<unsigned char>& rgb, std::size_t w, std::size_t x0, std::size_t x1,
                         std::size_t y0, std::size_t y1, std::array<unsigned char, 3> c) {
  std::size_t n = 0;
  for (std::size_t y = y0; y < y1; ++y)
    for (std::size_t x = x0; x < x1; ++x) {
      const unsigned char* p = &rgb[3 * (y * w + x)];
      n += p[0] == c[0] && p[1] == c[1] && p[2] == c[2];
    }
  return n;
}

}  // namespace hemo::test
