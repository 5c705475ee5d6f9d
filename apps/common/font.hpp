#pragma once
/// A 5 x 7 pixel font of the printable ASCII characters (32..126), for the words in plots (titles,
/// axis names, legends): one cell is 6 x 9 pixels at scale 1 (a column and two rows of spacing).
#include <cstdint>

namespace hemo::apps {

constexpr int kGlyphWidth = 5, kGlyphHeight = 7;
constexpr int kGlyphAdvance = 6, kGlyphLine = 9;

/// The rows of character c, top to bottom, bit 4 the leftmost column; a character outside 32..126
/// gets the glyph of '?'.
const std::uint8_t* glyph5x7(char c);

}  // namespace hemo::apps
