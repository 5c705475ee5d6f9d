#pragma once
/// A 5 x 7 pixel font of the printable ASCII characters (32..126), for the words in plots (titles,
/// axis names, legends): one cell is 6 x 9 pixels at scale 1 (a column and two rows of spacing).
#include <array>
#include <cstdint>
#include <string_view>

namespace hemo::apps {

constexpr int kGlyphWidth = 5, kGlyphHeight = 7;
constexpr int kGlyphAdvance = 6, kGlyphLine = 9;

/// The rows of character c, top to bottom, bit 4 the leftmost column; a character outside 32..126
/// gets the glyph of '?'.
const std::uint8_t* glyph5x7(char c);

/// A bitmap font: each glyph `height` rows of `width` bits (the leftmost column the highest bit),
/// cells `advance` pixels apart; `glyph` may return null for a character it lacks (left blank).
struct BitmapFont {
  const std::uint8_t* (*glyph)(char);
  int width, height, advance;
};
inline constexpr BitmapFont kFont5x7{glyph5x7, kGlyphWidth, kGlyphHeight, kGlyphAdvance};

/// Draws s into an RGB image (rows top to bottom, 3 bytes a pixel) from (x, y), the top left of
/// its first cell, each font pixel a square of `scale` pixels; `up`: turned a quarter to the
/// left, reading from bottom to top with (x, y) the bottom left. Pixels off the image are left out.
void draw_text(unsigned char* rgb, int width, int height, int x, int y, std::string_view s,
               const std::array<unsigned char, 3>& color, int scale = 1, bool up = false,
               const BitmapFont& font = kFont5x7);

/// The width in pixels of s drawn at `scale` (its length along the text).
inline int text_width(std::string_view s, int scale = 1, const BitmapFont& font = kFont5x7) {
  return static_cast<int>(s.size()) * font.advance * scale;
}

}  // namespace hemo::apps
