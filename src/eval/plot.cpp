#include "sculptor/eval/plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "sculptor/core/error.hpp"
#include "sculptor/render/text.hpp"

namespace sculptor::eval {
namespace {

struct Frame {
  double x0, x1, y0, y1;             // data range
  double left, right, top, bottom;   // pixel box of the plot area
  double px(double x) const { return left + (x - x0) / (x1 - x0) * (right - left); }
  double py(double y) const { return bottom - (y - y0) / (y1 - y0) * (bottom - top); }
};

// "Nice" tick step: 1, 2 or 5 times a power of ten, about `count` ticks over the range.
std::vector<double> ticks(double lo, double hi, int count) {
  const double raw = (hi - lo) / std::max(count, 1);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = p;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) {
      step = m * p;
      break;
    }
  std::vector<double> out;
  for (double t = std::ceil(lo / step - 1e-9) * step; t <= hi + 1e-9 * step; t += step)
    out.push_back(std::abs(t) < 1e-12 * step ? 0.0 : t);
  return out;
}

std::string tick_label(double v) {
  std::string s = fmt::format("{:.4g}", v);
  return s;
}

Frame frame_of(const Plot& p) {
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const PlotSeries& s : p.series)
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      const double b = s.band.empty() ? 0.0 : s.band[i];
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i] - b);
      y1 = std::max(y1, s.y[i] + b);
    }
  if (p.y_from_zero) y0 = std::min(y0, 0.0);
  if (x1 - x0 < 1e-12) x1 = x0 + 1;
  if (y1 - y0 < 1e-12) y1 = y0 + 1;
  y1 += 0.05 * (y1 - y0);
  return {x0, x1, y0, y1, 70.0, p.width - 20.0, 40.0, p.height - 50.0};
}

// Baseline y (pixels) of the legend's first entry: top right, or bottom right when a curve
// passes through the top box and not through the bottom one (compactness curves end at 1).
double legend_first_y(const Plot& p, const Frame& f) {
  const double h = 16.0 * static_cast<double>(p.series.size());
  auto crossed = [&](double box_top) {
    for (const PlotSeries& s : p.series)
      for (std::size_t i = 0; i < s.x.size(); ++i) {
        const double x = f.px(s.x[i]), y = f.py(s.y[i]);
        if (x >= f.right - 155 && y >= box_top && y <= box_top + h + 4) return true;
      }
    return false;
  };
  const double top = f.top + 6, bottom = f.bottom - h - 6;
  return (crossed(top) && !crossed(bottom) ? bottom : top) + 8;
}

std::string hex(const Eigen::Vector3d& c) {
  auto u = [](double v) { return static_cast<int>(std::lround(std::clamp(v, 0.0, 1.0) * 255)); };
  return fmt::format("#{:02x}{:02x}{:02x}", u(c.x()), u(c.y()), u(c.z()));
}

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else out += c;
  }
  return out;
}

// Image drawing: alpha-blended pixels, thick lines by stamping discs along the segment.
void blend(Image& im, int x, int y, const Eigen::Vector3d& c, double a) {
  if (x < 0 || y < 0 || x >= im.width || y >= im.height) return;
  std::uint8_t* p = im.pixel(x, y);
  for (int k = 0; k < 3; ++k) p[k] = to_u8((1 - a) * p[k] / 255.0 + a * c(k));
}
void line(Image& im, double xa, double ya, double xb, double yb, const Eigen::Vector3d& c, double w) {
  // Coverage by the distance from each pixel centre to the segment (one pass over its box).
  const double r = 0.5 * w + 1;
  const int x0 = static_cast<int>(std::floor(std::min(xa, xb) - r)), x1 = static_cast<int>(std::ceil(std::max(xa, xb) + r));
  const int y0 = static_cast<int>(std::floor(std::min(ya, yb) - r)), y1 = static_cast<int>(std::ceil(std::max(ya, yb) + r));
  const double dx = xb - xa, dy = yb - ya, len2 = dx * dx + dy * dy;
  for (int y = std::max(y0, 0); y <= std::min(y1, im.height - 1); ++y)
    for (int x = std::max(x0, 0); x <= std::min(x1, im.width - 1); ++x) {
      const double t = len2 > 0 ? std::clamp(((x - xa) * dx + (y - ya) * dy) / len2, 0.0, 1.0) : 0.0;
      const double d = std::hypot(x - (xa + t * dx), y - (ya + t * dy));
      const double a = std::clamp(0.5 * w + 0.5 - d, 0.0, 1.0);
      if (a > 0) blend(im, x, y, c, a);
    }
}

}  // namespace

Eigen::Vector3d series_color(int i) {
  static const double c[10][3] = {{0.12, 0.47, 0.71}, {1.00, 0.50, 0.05}, {0.17, 0.63, 0.17},
                                  {0.84, 0.15, 0.16}, {0.58, 0.40, 0.74}, {0.55, 0.34, 0.29},
                                  {0.89, 0.47, 0.76}, {0.50, 0.50, 0.50}, {0.74, 0.74, 0.13},
                                  {0.09, 0.75, 0.81}};
  const auto& r = c[((i % 10) + 10) % 10];
  return {r[0], r[1], r[2]};
}

void Plot::validate() const {
  SCULPTOR_CHECK(width >= 200 && height >= 150, InvalidArgument, "Plot '{}': size {}x{} below 200x150",
                 title, width, height);
  SCULPTOR_CHECK(!series.empty(), InvalidArgument, "Plot '{}': no series", title);
  for (const PlotSeries& s : series) {
    SCULPTOR_CHECK(!s.x.empty() && s.x.size() == s.y.size() && (s.band.empty() || s.band.size() == s.x.size()),
                   InvalidArgument, "Plot '{}': series '{}' has {} x, {} y and {} band values", title,
                   s.name, s.x.size(), s.y.size(), s.band.size());
    for (std::size_t i = 0; i < s.x.size(); ++i)
      SCULPTOR_CHECK(std::isfinite(s.x[i]) && std::isfinite(s.y[i]) &&
                         (s.band.empty() || std::isfinite(s.band[i])),
                     InvalidArgument, "Plot '{}': series '{}' point {} is not finite", title, s.name, i);
  }
}

std::string plot_svg(const Plot& p) {
  p.validate();
  const Frame f = frame_of(p);
  const double legend_y = legend_first_y(p, f);
  std::string svg = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\" "
      "font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
      p.width, p.height, p.width, p.height);
  svg += fmt::format("<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">{}</text>\n",
                     p.width / 2, xml_escape(p.title));
  for (double t : ticks(f.x0, f.x1, 8)) {
    svg += fmt::format("<line x1=\"{0:.1f}\" y1=\"{1:.1f}\" x2=\"{0:.1f}\" y2=\"{2:.1f}\" stroke=\"#ddd\"/>\n",
                       f.px(t), f.top, f.bottom);
    svg += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"middle\">{}</text>\n", f.px(t),
                       f.bottom + 16, tick_label(t));
  }
  for (double t : ticks(f.y0, f.y1, 6)) {
    svg += fmt::format("<line x1=\"{1:.1f}\" y1=\"{0:.1f}\" x2=\"{2:.1f}\" y2=\"{0:.1f}\" stroke=\"#ddd\"/>\n",
                       f.py(t), f.left, f.right);
    svg += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\" text-anchor=\"end\">{}</text>\n", f.left - 6,
                       f.py(t) + 4, tick_label(t));
  }
  svg += fmt::format("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"{:.1f}\" height=\"{:.1f}\" fill=\"none\" stroke=\"black\"/>\n",
                     f.left, f.top, f.right - f.left, f.bottom - f.top);
  svg += fmt::format("<text x=\"{:.1f}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
                     0.5 * (f.left + f.right), p.height - 12, xml_escape(p.x_label));
  svg += fmt::format("<text transform=\"translate(16,{:.1f}) rotate(-90)\" text-anchor=\"middle\">{}</text>\n",
                     0.5 * (f.top + f.bottom), xml_escape(p.y_label));
  for (std::size_t k = 0; k < p.series.size(); ++k) {
    const PlotSeries& s = p.series[k];
    if (!s.band.empty()) {
      std::string pts;
      for (std::size_t i = 0; i < s.x.size(); ++i) pts += fmt::format("{:.1f},{:.1f} ", f.px(s.x[i]), f.py(s.y[i] + s.band[i]));
      for (std::size_t i = s.x.size(); i-- > 0;) pts += fmt::format("{:.1f},{:.1f} ", f.px(s.x[i]), f.py(s.y[i] - s.band[i]));
      svg += fmt::format("<polygon points=\"{}\" fill=\"{}\" fill-opacity=\"0.2\" stroke=\"none\"/>\n", pts, hex(s.color));
    }
    std::string pts;
    for (std::size_t i = 0; i < s.x.size(); ++i) pts += fmt::format("{:.1f},{:.1f} ", f.px(s.x[i]), f.py(s.y[i]));
    svg += fmt::format("<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"2\"/>\n", pts, hex(s.color));
    const double ly = legend_y + 16.0 * static_cast<double>(k);
    svg += fmt::format("<line x1=\"{:.1f}\" y1=\"{:.1f}\" x2=\"{:.1f}\" y2=\"{:.1f}\" stroke=\"{}\" stroke-width=\"2\"/>\n",
                       f.right - 150, ly, f.right - 130, ly, hex(s.color));
    svg += fmt::format("<text x=\"{:.1f}\" y=\"{:.1f}\">{}</text>\n", f.right - 125, ly + 4, xml_escape(s.name));
  }
  svg += "</svg>\n";
  return svg;
}

Image plot_image(const Plot& p) {
  p.validate();
  const Frame f = frame_of(p);
  const double legend_y = legend_first_y(p, f);
  Image im = filled_image(p.width, p.height, Eigen::Vector3d::Ones());
  const Eigen::Vector3d black = Eigen::Vector3d::Zero(), grid = Eigen::Vector3d::Constant(0.87);
  const TextSize ts = text_size(p.title, 2);
  draw_text(im, (p.width - ts.width) / 2, 10, p.title, black, 2);
  for (double t : ticks(f.x0, f.x1, 8)) {
    line(im, f.px(t), f.top, f.px(t), f.bottom, grid, 1);
    const std::string l = tick_label(t);
    draw_text(im, static_cast<int>(f.px(t)) - text_size(l).width / 2, static_cast<int>(f.bottom) + 8, l, black);
  }
  for (double t : ticks(f.y0, f.y1, 6)) {
    line(im, f.left, f.py(t), f.right, f.py(t), grid, 1);
    const std::string l = tick_label(t);
    draw_text(im, static_cast<int>(f.left) - 6 - text_size(l).width, static_cast<int>(f.py(t)) - 4, l, black);
  }
  for (const PlotSeries& s : p.series)
    if (!s.band.empty())
      for (int x = static_cast<int>(f.left); x <= static_cast<int>(f.right); ++x) {
        // Linear interpolation of the band at this pixel column.
        for (std::size_t i = 0; i + 1 < s.x.size(); ++i) {
          const double xa = f.px(s.x[i]), xb = f.px(s.x[i + 1]);
          if (x < std::min(xa, xb) || x > std::max(xa, xb) || xa == xb) continue;
          const double t = (x - xa) / (xb - xa);
          const double y = s.y[i] + t * (s.y[i + 1] - s.y[i]), b = s.band[i] + t * (s.band[i + 1] - s.band[i]);
          for (int py = static_cast<int>(f.py(y + b)); py <= static_cast<int>(f.py(y - b)); ++py) blend(im, x, py, s.color, 0.18);
          break;
        }
      }
  line(im, f.left, f.top, f.right, f.top, black, 1);
  line(im, f.left, f.bottom, f.right, f.bottom, black, 1);
  line(im, f.left, f.top, f.left, f.bottom, black, 1);
  line(im, f.right, f.top, f.right, f.bottom, black, 1);
  for (std::size_t k = 0; k < p.series.size(); ++k) {
    const PlotSeries& s = p.series[k];
    for (std::size_t i = 0; i + 1 < s.x.size(); ++i)
      line(im, f.px(s.x[i]), f.py(s.y[i]), f.px(s.x[i + 1]), f.py(s.y[i + 1]), s.color, 2);
    if (s.x.size() == 1) line(im, f.px(s.x[0]) - 2, f.py(s.y[0]), f.px(s.x[0]) + 2, f.py(s.y[0]), s.color, 3);
    const double ly = legend_y + 16.0 * static_cast<double>(k);
    line(im, f.right - 150, ly, f.right - 130, ly, s.color, 2);
    draw_text(im, static_cast<int>(f.right) - 125, static_cast<int>(ly) - 4, s.name, black);
  }
  const TextSize xl = text_size(p.x_label);
  draw_text(im, static_cast<int>(0.5 * (f.left + f.right)) - xl.width / 2, p.height - 20, p.x_label, black);
  // The y label runs horizontally above the axis (the stroke font cannot rotate).
  draw_text(im, 8, static_cast<int>(f.top) - 14, p.y_label, black);
  return im;
}

}  // namespace sculptor::eval
