#pragma once
// Private to render/: the title strip and the colour-bar legend around a rendered scene.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "sculptor/render/colormap.hpp"
#include "sculptor/render/image.hpp"

namespace sculptor::detail {

struct LegendSpec {
  Colormap colormap = Colormap::Viridis;
  ScalarRange range;
  std::string caption;  // units label, may be empty
};

// Text scale for a picture: stb_easy_font's ~7 px capitals at 1x are legible up to ~400 px.
int text_scale_for(int width, int height);

// Tick values of a legend (both ends included).
std::vector<double> legend_ticks(const ScalarRange& range);
std::string format_tick(double value);

int title_strip_height(const std::string& title, int scale);
int legend_strip_width(const LegendSpec& spec, int scale);

void draw_title(Image& canvas, const std::string& title, int strip_height,
                const Eigen::Vector3d& rgb, int scale);
// Draws the colour bar, its ticks and caption in the strip that starts at (x, y) and is
// legend_strip_width() wide and `height` tall.
void draw_legend(Image& canvas, const LegendSpec& spec, int x, int y, int height,
                 const Eigen::Vector3d& rgb, int scale);

}  // namespace sculptor::detail
