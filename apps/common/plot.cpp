#include "plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>

#include <zlib.h>

namespace hemo::apps {
namespace {

// 3x5 digits, '.', '-' (bit 2 = left column), rows top to bottom.
const std::uint8_t* glyph(char c) {
  static const std::uint8_t digits[10][5] = {{7, 5, 5, 5, 7}, {2, 6, 2, 2, 7}, {7, 1, 7, 4, 7}, {7, 1, 7, 1, 7},
                                             {5, 5, 7, 1, 1}, {7, 4, 7, 1, 7}, {7, 4, 7, 5, 7}, {7, 1, 1, 1, 1},
                                             {7, 5, 7, 5, 7}, {7, 5, 7, 1, 7}};
  static const std::uint8_t dot[5] = {0, 0, 0, 0, 2}, minus[5] = {0, 0, 7, 0, 0};
  if (c >= '0' && c <= '9') return digits[c - '0'];
  if (c == '.') return dot;
  if (c == '-') return minus;
  return nullptr;
}

struct Canvas {
  int w, h;
  std::vector<unsigned char> rgb;
  Canvas(int w_, int h_) : w(w_), h(h_), rgb(static_cast<std::size_t>(3) * w_ * h_, 255) {}
  void set(int x, int y, const std::array<unsigned char, 3>& c) {
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    std::copy(c.begin(), c.end(), rgb.begin() + 3 * (static_cast<std::size_t>(y) * w + x));
  }
  void line(float x0, float y0, float x1, float y1, const std::array<unsigned char, 3>& c, int thick = 1) {
    const int n = static_cast<int>(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
    for (int k = 0; k <= n; ++k) {
      const float t = static_cast<float>(k) / n;
      const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0))), y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
      for (int dy = 0; dy < thick; ++dy)
        for (int dx = 0; dx < thick; ++dx) set(x + dx, y + dy, c);
    }
  }
  void text(int x, int y, const std::string& s, int scale = 2) {
    for (char ch : s) {
      if (const std::uint8_t* g = glyph(ch))
        for (int r = 0; r < 5; ++r)
          for (int col = 0; col < 3; ++col)
            if (g[r] & (4 >> col))
              for (int a = 0; a < scale; ++a)
                for (int b = 0; b < scale; ++b) set(x + col * scale + a, y + r * scale + b, {0, 0, 0});
      x += 4 * scale;
    }
  }
};

std::uint32_t crc32(const unsigned char* p, std::size_t n, std::uint32_t c = 0xffffffffu) {
  for (std::size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return c;
}

void put32(std::vector<unsigned char>& v, std::uint32_t x) {
  for (int s = 24; s >= 0; s -= 8) v.push_back(static_cast<unsigned char>(x >> s));
}

void chunk(std::ofstream& f, const char* type, const std::vector<unsigned char>& data) {
  std::vector<unsigned char> buf;
  put32(buf, static_cast<std::uint32_t>(data.size()));
  buf.insert(buf.end(), type, type + 4);
  buf.insert(buf.end(), data.begin(), data.end());
  put32(buf, crc32(buf.data() + 4, buf.size() - 4) ^ 0xffffffffu);
  f.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
}

std::string label(float v) {
  char s[32];
  std::snprintf(s, sizeof s, std::abs(v) >= 100 || v == std::floor(v) ? "%.0f" : "%.1f", v);
  return s;
}

}  // namespace

Status write_plot_png(const Plot& plot, const std::filesystem::path& path) {
  Canvas c(plot.width, plot.height);
  const int left = 70, right = 20, top = 20, bottom = 50;
  const float pw = static_cast<float>(plot.width - left - right), ph = static_cast<float>(plot.height - top - bottom);
  auto X = [&](float x) { return left + (x - plot.x_min) / (plot.x_max - plot.x_min) * pw; };
  auto Y = [&](float y) { return top + ph - (y - plot.y_min) / (plot.y_max - plot.y_min) * ph; };
  const std::array<unsigned char, 3> black{0, 0, 0}, grey{220, 220, 220};
  // Grid, ticks and labels: 5 divisions per axis.
  for (int k = 0; k <= 5; ++k) {
    const float xv = plot.x_min + k * (plot.x_max - plot.x_min) / 5, yv = plot.y_min + k * (plot.y_max - plot.y_min) / 5;
    c.line(X(xv), static_cast<float>(top), X(xv), top + ph, grey);
    c.line(static_cast<float>(left), Y(yv), left + pw, Y(yv), grey);
    c.text(static_cast<int>(X(xv)) - 8, top + static_cast<int>(ph) + 10, label(xv));
    const std::string ly = label(yv);
    c.text(left - 10 - 8 * static_cast<int>(ly.size()), static_cast<int>(Y(yv)) - 5, ly);
  }
  c.line(static_cast<float>(left), top + ph, left + pw, top + ph, black, 2);
  c.line(static_cast<float>(left), static_cast<float>(top), static_cast<float>(left), top + ph, black, 2);
  for (const PlotSeries& s : plot.series) {
    for (std::size_t i = 0; i < s.points.size(); ++i) {
      const auto [x, y] = s.points[i];
      if (s.markers) {
        for (int dy = -3; dy <= 3; ++dy)
          for (int dx = -3; dx <= 3; ++dx)
            if (dx * dx + dy * dy <= 9) c.set(static_cast<int>(X(x)) + dx, static_cast<int>(Y(y)) + dy, s.color);
      } else if (i > 0) {
        const auto [x0, y0] = s.points[i - 1];
        c.line(X(x0), Y(y0), X(x), Y(y), s.color, 2);
      }
    }
  }
  return write_png(path, c.w, c.h, c.rgb);
}

Status write_png(const std::filesystem::path& path, int width, int height, const std::vector<unsigned char>& rgb) {
  if (width <= 0 || height <= 0 || rgb.size() != 3 * static_cast<std::size_t>(width) * height)
    return Status::error("png '" + path.string() + "': the pixels do not match the size");
  // Signature, IHDR, one IDAT (zlib stream of the filtered rows), IEND.
  std::vector<unsigned char> raw;
  raw.reserve(static_cast<std::size_t>(height) * (3 * width + 1));
  for (int y = 0; y < height; ++y) {
    raw.push_back(0);  // filter: none
    raw.insert(raw.end(), rgb.begin() + 3 * static_cast<std::size_t>(y) * width,
               rgb.begin() + 3 * static_cast<std::size_t>(y + 1) * width);
  }
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::vector<unsigned char> z(size);
  if (compress2(z.data(), &size, raw.data(), static_cast<uLong>(raw.size()), 6) != Z_OK)
    return Status::error("png '" + path.string() + "': compression failed");
  z.resize(size);
  std::ofstream f(path, std::ios::binary);
  if (!f) return Status::error("cannot write '" + path.string() + "'");
  const unsigned char sig[8] = {137, 'P', 'N', 'G', 13, 10, 26, 10};
  f.write(reinterpret_cast<const char*>(sig), 8);
  std::vector<unsigned char> ihdr;
  put32(ihdr, static_cast<std::uint32_t>(width));
  put32(ihdr, static_cast<std::uint32_t>(height));
  ihdr.insert(ihdr.end(), {8, 2, 0, 0, 0});  // 8 bit, RGB
  chunk(f, "IHDR", ihdr);
  chunk(f, "IDAT", z);
  chunk(f, "IEND", {});
  if (!f) return Status::error("error while writing '" + path.string() + "'");
  return {};
}

}  // namespace hemo::apps
