#include "legend.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "sculptor/render/text.hpp"

namespace sculptor::detail {

namespace {

constexpr int kTicks = 5;

int padding(int scale) {
  return 6 * scale;
}
int bar_width(int scale) {
  return 12 * scale;
}
int tick_length(int scale) {
  return 3 * scale;
}
int frame_width(int scale) {
  return std::max(1, scale / 2);
}

}  // namespace

int text_scale_for(int width, int height) {
  return std::max(1, static_cast<int>(std::lround(std::min(width, height) / 400.0)));
}

std::vector<double> legend_ticks(const ScalarRange& range) {
  std::vector<double> ticks(kTicks);
  for (int k = 0; k < kTicks; ++k) {
    ticks[k] = range.lo + (range.hi - range.lo) * double(k) / double(kTicks - 1);
  }
  // A symmetric range has an exact zero in the middle; do not print -1.2e-17.
  const double eps = 1e-12 * std::max(std::abs(range.lo), std::abs(range.hi));
  for (double& t : ticks) {
    if (std::abs(t) <= eps) t = 0.0;
  }
  return ticks;
}

std::string format_tick(double value) {
  return fmt::format("{:.3g}", value);
}

int title_strip_height(const std::string& title, int scale) {
  if (title.empty()) return 0;
  return text_size(title, scale + 1).height + 2 * padding(scale);
}

int legend_strip_width(const LegendSpec& spec, int scale) {
  int label_width = 0;
  for (double t : legend_ticks(spec.range)) {
    label_width = std::max(label_width, text_size(format_tick(t), scale).width);
  }
  const int bar_and_labels =
      bar_width(scale) + frame_width(scale) + tick_length(scale) + 2 * scale + label_width;
  return 2 * padding(scale) + std::max(bar_and_labels, text_size(spec.caption, scale).width);
}

void draw_title(Image& canvas, const std::string& title, int strip_height,
                const Eigen::Vector3d& rgb, int scale) {
  if (title.empty()) return;
  const TextSize size = text_size(title, scale + 1);
  draw_text(canvas, (canvas.width - size.width) / 2, (strip_height - size.height) / 2, title, rgb,
            scale + 1);
}

void draw_legend(Image& canvas, const LegendSpec& spec, int x, int y, int height,
                 const Eigen::Vector3d& rgb, int scale) {
  const int pad = padding(scale);
  const int caption_height = spec.caption.empty() ? 0 : text_size(spec.caption, scale).height;
  const int bar_h = std::max(2, static_cast<int>(std::lround(0.55 * height)));
  const int bar_top = y + (height - bar_h) / 2;
  const int bar_x = x + pad;
  const int bar_w = bar_width(scale);
  if (!spec.caption.empty()) {
    draw_text(canvas, bar_x, bar_top - caption_height - 3 * scale, spec.caption, rgb, scale);
  }
  // Top row is the range's high end.
  for (int row = 0; row < bar_h; ++row) {
    const double t = 1.0 - double(row) / double(bar_h - 1);
    fill_rect(canvas, bar_x, bar_top + row, bar_x + bar_w, bar_top + row + 1,
              colormap_color(spec.colormap, t));
  }
  const int frame = frame_width(scale);
  fill_rect(canvas, bar_x - frame, bar_top - frame, bar_x + bar_w + frame, bar_top, rgb);
  fill_rect(canvas, bar_x - frame, bar_top + bar_h, bar_x + bar_w + frame, bar_top + bar_h + frame,
            rgb);
  fill_rect(canvas, bar_x - frame, bar_top, bar_x, bar_top + bar_h, rgb);
  fill_rect(canvas, bar_x + bar_w, bar_top, bar_x + bar_w + frame, bar_top + bar_h, rgb);
  const std::vector<double> ticks = legend_ticks(spec.range);
  for (std::size_t k = 0; k < ticks.size(); ++k) {
    const double t = double(k) / double(ticks.size() - 1);
    const int row = bar_top + static_cast<int>(std::lround((1.0 - t) * (bar_h - 1)));
    const int tick_x = bar_x + bar_w + frame;
    fill_rect(canvas, tick_x, row - frame / 2, tick_x + tick_length(scale), row - frame / 2 + frame,
              rgb);
    const std::string label = format_tick(ticks[k]);
    // Digits are 7 units tall; centre them on the tick.
    draw_text(canvas, tick_x + tick_length(scale) + 2 * scale, row - (7 * scale) / 2, label, rgb,
              scale);
  }
}

}  // namespace sculptor::detail
