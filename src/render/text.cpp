#include "sculptor/render/text.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "sculptor/core/error.hpp"

// stb_easy_font is header-only in Debian's libstb (not part of -lstb); its functions are
// static, so including it here keeps them private to this file.
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#endif
#include <stb/stb_easy_font.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

namespace sculptor {

namespace {

std::string printable(std::string_view text) {
  std::string out(text);
  for (char& c : out) {
    if (c != '\n' && (c < 32 || c > 126)) c = '?';
  }
  return out;
}

// One quad per stroke: x, y, z as floats and 4 colour bytes per vertex.
struct EasyFontVertex {
  float x, y, z;
  unsigned char color[4];
};

}  // namespace

TextSize text_size(std::string_view text, int scale) {
  SCULPTOR_CHECK(scale >= 1, InvalidArgument, "text_size: scale is {}, expected >= 1", scale);
  if (text.empty()) return {};
  std::string s = printable(text);
  // Lines are 12 units apart; capitals and digits are 7 units tall, descenders reach 9.
  const int lines = 1 + static_cast<int>(std::count(s.begin(), s.end(), '\n'));
  return {stb_easy_font_width(s.data()) * scale, (lines * 12 - 3) * scale};
}

void draw_text(Image& image, int x, int y, std::string_view text, const Eigen::Vector3d& rgb,
               int scale) {
  SCULPTOR_CHECK(scale >= 1, InvalidArgument, "draw_text: scale is {}, expected >= 1", scale);
  if (text.empty()) return;
  std::string s = printable(text);
  // ~270 bytes per character according to the header; twice that to be safe.
  std::vector<EasyFontVertex> quads(4 * (s.size() * 600 / (4 * sizeof(EasyFontVertex)) + 16));
  const int num_quads =
      stb_easy_font_print(0.0f, 0.0f, s.data(), nullptr, quads.data(),
                          static_cast<int>(quads.size() * sizeof(EasyFontVertex)));
  for (int q = 0; q < num_quads; ++q) {
    const EasyFontVertex* v = &quads[std::size_t(q) * 4];
    float x0 = v[0].x, x1 = v[0].x, y0 = v[0].y, y1 = v[0].y;
    for (int k = 1; k < 4; ++k) {
      x0 = std::min(x0, v[k].x), x1 = std::max(x1, v[k].x);
      y0 = std::min(y0, v[k].y), y1 = std::max(y1, v[k].y);
    }
    fill_rect(image, x + static_cast<int>(std::lround(x0 * scale)),
              y + static_cast<int>(std::lround(y0 * scale)),
              x + static_cast<int>(std::lround(x1 * scale)),
              y + static_cast<int>(std::lround(y1 * scale)), rgb);
  }
}

}  // namespace sculptor
