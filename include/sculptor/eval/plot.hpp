#pragma once
// Line plots with axes, ticks, labels, a legend and optional +-1 sd bands, as SVG text and as a
// PNG-ready Image. Hand-written (~250 lines) because Debian has no C++ plotting library that
// renders headless to both formats; matplotlib would add Python to a C++ toolkit's CI.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sculptor/render/image.hpp"

namespace sculptor::eval {

struct PlotSeries {
  std::string name;
  std::vector<double> x, y;
  std::vector<double> band;  // optional: half-width of a shaded band around y (same count)
  Eigen::Vector3d color{0.12, 0.47, 0.71};
};

struct Plot {
  std::string title, x_label, y_label;
  std::vector<PlotSeries> series;
  bool y_from_zero = true;
  int width = 640, height = 420;
  void validate() const;  // finite values, matching counts, at least one point
};

std::string plot_svg(const Plot& plot);
Image plot_image(const Plot& plot);

// Palette for series 0, 1, 2, ... (Tableau 10).
Eigen::Vector3d series_color(int index);

}  // namespace sculptor::eval
