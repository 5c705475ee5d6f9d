#pragma once
/// A small line/scatter plotter writing PNG (RGB, zlib), for the validation report: axes with
/// ticks and numeric labels, a title and axis names, and a legend of the labelled series, so that
/// the picture reads on its own.
#include <array>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "hemo/status.hpp"

namespace hemo::apps {

struct PlotSeries {
  std::vector<std::pair<float, float>> points;
  std::array<unsigned char, 3> color{0, 0, 0};
  bool markers = false;  ///< dots instead of a polyline
  std::string label;     ///< its legend entry; empty: not in the legend
  int thickness = 2;     ///< of the polyline, pixels
};

struct Plot {
  int width = 640, height = 420;
  float x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  std::string title, x_label, y_label;  ///< empty: none
  std::vector<PlotSeries> series;
};

/// Writes the plot as a PNG file; fails with a message if the file cannot be written.
Status write_plot_png(const Plot& plot, const std::filesystem::path& path);

/// Writes width x height RGB pixels (rows top to bottom, 3 bytes each) as a PNG file (zlib).
Status write_png(const std::filesystem::path& path, int width, int height, const std::vector<unsigned char>& rgb);

}  // namespace hemo::apps
