#include "plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>

#include <zlib.h>

#include "font.hpp"

namespace hemo::apps {
namespace {

// The tick labels' font: 3x5 digits, '.', '-' (bit 2 = left column), rows top to bottom.
const std::uint8_t* tick_glyph(char c) {
  static const std::uint8_t digits[10][5] = {{7, 5, 5, 5, 7}, {2, 6, 2, 2, 7}, {7, 1, 7, 4, 7}, {7, 1, 7, 1, 7},
                                             {5, 5, 7, 1, 1}, {7, 4, 7, 1, 7}, {7, 4, 7, 5, 7}, {7, 1, 1, 1, 1},
                                             {7, 5, 7, 5, 7}, {7, 5, 7, 1, 7}};
  static const std::uint8_t dot[5] = {0, 0, 0, 0, 2}, minus[5] = {0, 0, 7, 0, 0};
  if (c >= '0' && c <= '9') return digits[c - '0'];
  if (c == '.') return dot;
  if (c == '-') return minus;
  return nullptr;
}
constexpr BitmapFont kTickFont{tick_glyph, 3, 5, 4};

struct Canvas {
  int w, h;
  std::vector<unsigned char> rgb;
  int clip_x0 = 0, clip_y0 = 0, clip_x1, clip_y1;  // the pixels set() may change, inclusive
  Canvas(int w_, int h_) : w(w_), h(h_), rgb(static_cast<std::size_t>(3) * w_ * h_, 255), clip_x1(w_ - 1), clip_y1(h_ - 1) {}
  void clip(int x0, int y0, int x1, int y1) {
    clip_x0 = std::max(0, x0), clip_y0 = std::max(0, y0), clip_x1 = std::min(w - 1, x1), clip_y1 = std::min(h - 1, y1);
  }
  void set(int x, int y, const std::array<unsigned char, 3>& c) {
    if (x < clip_x0 || y < clip_y0 || x > clip_x1 || y > clip_y1) return;
    std::copy(c.begin(), c.end(), rgb.begin() + 3 * (static_cast<std::size_t>(y) * w + x));
  }
  void line(float x0, float y0, float x1, float y1, const std::array<unsigned char, 3>& c, int thick = 1) {
    // Cut to the clip box (a pixel wider) first: a point far off the axes' range (a run that blew
    // up) made a segment of ~1e30 pixels, whose count overflowed an int; a non-finite end draws
    // nothing.
    if (!std::isfinite(x0) || !std::isfinite(y0) || !std::isfinite(x1) || !std::isfinite(y1)) return;
    float t0 = 0.0f, t1 = 1.0f;
    const float ex = x1 - x0, ey = y1 - y0;
    auto cut = [&](float p, float q) {  // keep the part of the segment where p t <= q
      if (p == 0.0f) return q >= 0.0f;
      const float t = q / p;
      if (p < 0.0f) t0 = std::max(t0, t);
      else t1 = std::min(t1, t);
      return t0 <= t1;
    };
    const float lo_x = static_cast<float>(clip_x0 - 1), hi_x = static_cast<float>(clip_x1 + 1);
    const float lo_y = static_cast<float>(clip_y0 - 1), hi_y = static_cast<float>(clip_y1 + 1);
    // (Only segments far longer than the canvas: the others are sampled as they always were.)
    if (std::max(std::abs(ex), std::abs(ey)) > 4.0f * static_cast<float>(w + h)) {
      if (!cut(-ex, x0 - lo_x) || !cut(ex, hi_x - x0) || !cut(-ey, y0 - lo_y) || !cut(ey, hi_y - y0)) return;
      if (t1 < 1.0f) x1 = x0 + t1 * ex, y1 = y0 + t1 * ey;
      if (t0 > 0.0f) x0 = x0 + t0 * ex, y0 = y0 + t0 * ey;
    }
    const int n = static_cast<int>(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
    for (int k = 0; k <= n; ++k) {
      const float t = static_cast<float>(k) / n;
      const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0))), y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
      for (int dy = 0; dy < thick; ++dy)
        for (int dx = 0; dx < thick; ++dx) set(x + dx, y + dy, c);
    }
  }
  /// Tick labels, in their font at scale 2 (drawn before the series' clip: the whole image).
  void text(int x, int y, const std::string& s) { draw_text(rgb.data(), w, h, x, y, s, {0, 0, 0}, 2, false, kTickFont); }
  /// Words in the 5 x 7 font from (x, y), the top left of the first cell; `up`: turned a quarter
  /// to the left, reading from bottom to top with (x, y) the bottom left.
  void words(int x, int y, const std::string& s, const std::array<unsigned char, 3>& color, bool up = false) {
    draw_text(rgb.data(), w, h, x, y, s, color, 1, up);  // drawn after the series: the whole image
  }
  /// The box [x0, x1] x [y0, y1] filled with `inside`, its edge drawn in `edge`.
  void framed_box(int x0, int y0, int x1, int y1, const std::array<unsigned char, 3>& inside,
                  const std::array<unsigned char, 3>& edge) {
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) set(x, y, x == x0 || x == x1 || y == y0 || y == y1 ? edge : inside);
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

/// Ticks for [lo, hi]: the multiples of a step of 1, 2 or 5 times a power of ten that give about
/// five divisions, and the decimals their labels need.
struct Ticks {
  double step = 1.0;
  int decimals = 0;
};
Ticks ticks_for(float lo, float hi) {
  Ticks t;
  const double raw = (static_cast<double>(hi) - lo) / 5.0;
  if (!(raw > 0.0) || !std::isfinite(raw)) return t;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  t.step = mag * (f <= 1.0 ? 1.0 : f <= 2.0 ? 2.0 : f <= 5.0 ? 5.0 : 10.0);
  t.decimals = std::max(0, static_cast<int>(-std::floor(std::log10(t.step) + 1e-9)));
  return t;
}

std::string label(double v, int decimals) {
  char s[48];
  std::snprintf(s, sizeof s, "%.*f", decimals, std::abs(v) < 1e-12 ? 0.0 : v);
  return s;
}

}  // namespace

Status write_plot_png(const Plot& plot, const std::filesystem::path& path) {
  auto range_ok = [](float lo, float hi) { return std::isfinite(lo) && std::isfinite(hi) && hi > lo; };
  if (!range_ok(plot.x_min, plot.x_max) || !range_ok(plot.y_min, plot.y_max))
    return Status::error("plot '" + path.string() + "': an axis range is empty or not finite");
  // Margins: the tick labels, and a line each for the title and the axes' names.
  const int left = plot.y_label.empty() ? 70 : 84, top = plot.title.empty() ? 20 : 32;
  int right = 20;
  const int bottom = plot.x_label.empty() ? 50 : 62;
  if (plot.width < left + right + 8 || plot.height < top + bottom + 8 || plot.width > 8192 || plot.height > 8192)
    return Status::error("plot '" + path.string() + "': size " + std::to_string(plot.width) + " x " +
                         std::to_string(plot.height) + " leaves no room for the axes inside its margins, or is over 8192");
  Canvas c(plot.width, plot.height);
  float pw = static_cast<float>(plot.width - left - right);
  const float ph = static_cast<float>(plot.height - top - bottom);
  auto X = [&](float x) { return left + (x - plot.x_min) / (plot.x_max - plot.x_min) * pw; };
  auto Y = [&](float y) { return top + ph - (y - plot.y_min) / (plot.y_max - plot.y_min) * ph; };
  // The legend (the labelled series in a framed box, one line each, its swatch a short line or a
  // dot) goes in the corner of the plot area where it hides the fewest of the series' pixels, the
  // top left first; where every corner would hide some (many series, or data in every corner: the
  // validation's error plot at four resolutions), to the right of a narrower plot area instead.
  constexpr int kSwatch = 18;
  int entries = 0, widest = 0;
  for (const PlotSeries& s : plot.series)
    if (!s.label.empty()) ++entries, widest = std::max(widest, text_width(s.label));
  const int legend_w = 6 + kSwatch + 6 + widest + 4, legend_h = 4 + entries * (kGlyphLine + 2) + 2;
  int legend_x = left + 8, legend_y = top + 6;
  if (entries > 0) {
    // The series' pixels (markers: 7 x 7 dots; lines: a sample per pixel of their length) that a
    // box at (bx, by) would cover, in the current layout.
    auto hidden = [&](int bx, int by) {
      std::size_t n = 0;
      const float x0 = static_cast<float>(bx), y0 = static_cast<float>(by);
      const float x1 = x0 + legend_w, y1 = y0 + legend_h;
      auto inside = [&](float x, float y, float grow) {
        return x >= x0 - grow && x <= x1 + grow && y >= y0 - grow && y <= y1 + grow;
      };
      for (const PlotSeries& s : plot.series)
        for (std::size_t i = 0; i < s.points.size(); ++i) {
          const float px = X(s.points[i].first), py = Y(s.points[i].second);
          if (s.markers) {
            n += inside(px, py, 3.0f);
          } else if (i > 0) {
            const float qx = X(s.points[i - 1].first), qy = Y(s.points[i - 1].second);
            const float len = std::max(std::abs(px - qx), std::abs(py - qy));
            if (!std::isfinite(len)) continue;
            const int k = static_cast<int>(std::min(len, 20000.0f)) + 1;
            for (int q = 0; q <= k; ++q) {
              const float t = static_cast<float>(q) / k;
              n += inside(qx + t * (px - qx), qy + t * (py - qy), static_cast<float>(std::max(1, s.thickness)));
            }
          }
        }
      return n;
    };
    std::size_t best = std::numeric_limits<std::size_t>::max();
    const int inner_w = static_cast<int>(pw) - 16, inner_h = static_cast<int>(ph) - 12;
    if (legend_w <= inner_w && legend_h <= inner_h) {
      const int xs[2] = {left + 8, left + static_cast<int>(pw) - 8 - legend_w};
      const int ys[2] = {top + 6, top + static_cast<int>(ph) - 6 - legend_h};
      for (const int by : ys)
        for (const int bx : xs)  // top left, top right, bottom left, bottom right
          if (const std::size_t n = hidden(bx, by); n < best) best = n, legend_x = bx, legend_y = by;
    }
    // Outside, right of the plot area, if that leaves the area at least half its width.
    const int outside_right = legend_w + 16;
    if (best > 0 && legend_h <= static_cast<int>(ph) &&
        plot.width - left - outside_right >= (plot.width - left - right) / 2) {
      right = outside_right;
      pw = static_cast<float>(plot.width - left - right);
      legend_x = plot.width - 8 - legend_w;
      legend_y = top;
    }
  }
  const std::array<unsigned char, 3> black{0, 0, 0}, grey{220, 220, 220};
  // Grid, ticks and labels at round values, about five divisions per axis.
  const Ticks tx = ticks_for(plot.x_min, plot.x_max), ty = ticks_for(plot.y_min, plot.y_max);
  for (double v = std::ceil(plot.x_min / tx.step - 1e-6) * tx.step; v <= plot.x_max + 1e-6 * tx.step; v += tx.step) {
    const float xv = static_cast<float>(v);
    c.line(X(xv), static_cast<float>(top), X(xv), top + ph, grey);
    const std::string lx = label(v, tx.decimals);
    c.text(static_cast<int>(X(xv)) - 4 * static_cast<int>(lx.size()), top + static_cast<int>(ph) + 10, lx);
  }
  for (double v = std::ceil(plot.y_min / ty.step - 1e-6) * ty.step; v <= plot.y_max + 1e-6 * ty.step; v += ty.step) {
    const float yv = static_cast<float>(v);
    c.line(static_cast<float>(left), Y(yv), left + pw, Y(yv), grey);
    const std::string ly = label(v, ty.decimals);
    c.text(left - 10 - 8 * static_cast<int>(ly.size()), static_cast<int>(Y(yv)) - 5, ly);
  }
  c.line(static_cast<float>(left), top + ph, left + pw, top + ph, black, 2);
  c.line(static_cast<float>(left), static_cast<float>(top), static_cast<float>(left), top + ph, black, 2);
  auto dot = [&](int px, int py, const std::array<unsigned char, 3>& color) {
    for (int dy = -3; dy <= 3; ++dy)
      for (int dx = -3; dx <= 3; ++dx)
        if (dx * dx + dy * dy <= 9) c.set(px + dx, py + dy, color);
  };
  // The series inside the axes only (a point off the range is not drawn over the labels).
  c.clip(left, top, left + static_cast<int>(pw), top + static_cast<int>(ph));
  for (const PlotSeries& s : plot.series) {
    for (std::size_t i = 0; i < s.points.size(); ++i) {
      const auto [x, y] = s.points[i];
      if (s.markers) {
        const float px = X(x), py = Y(y);  // (off the canvas, or not finite: nothing to draw)
        if (std::abs(px) < 1e5f && std::abs(py) < 1e5f) dot(static_cast<int>(px), static_cast<int>(py), s.color);
      } else if (i > 0) {
        const auto [x0, y0] = s.points[i - 1];
        c.line(X(x0), Y(y0), X(x), Y(y), s.color, std::max(1, s.thickness));
      }
    }
  }
  c.clip(0, 0, c.w - 1, c.h - 1);
  // Title above the plot, the axes' names beside their ticks.
  if (!plot.title.empty()) c.words(left + (static_cast<int>(pw) - text_width(plot.title)) / 2, 10, plot.title, black);
  if (!plot.x_label.empty())
    c.words(left + (static_cast<int>(pw) - text_width(plot.x_label)) / 2, plot.height - 17, plot.x_label, black);
  if (!plot.y_label.empty())
    c.words(6, top + (static_cast<int>(ph) + text_width(plot.y_label)) / 2, plot.y_label, black, /*up=*/true);
  // The legend where the layout above put it.
  if (entries > 0) {
    const int x0 = legend_x, y0 = legend_y, x1 = x0 + legend_w, y1 = y0 + legend_h;
    c.framed_box(x0, y0, x1, y1, {255, 255, 255}, grey);
    int y = y0 + 5;
    for (const PlotSeries& s : plot.series) {
      if (s.label.empty()) continue;
      const int mid = y + kGlyphHeight / 2;
      if (s.markers) dot(x0 + 6 + kSwatch / 2, mid, s.color);
      else c.line(static_cast<float>(x0 + 6), static_cast<float>(mid), static_cast<float>(x0 + 6 + kSwatch), static_cast<float>(mid), s.color, 2);
      c.words(x0 + 6 + kSwatch + 6, y, s.label, black);
      y += kGlyphLine + 2;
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
