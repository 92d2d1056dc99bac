#pragma once
// Labels on pictures: stb_easy_font's ASCII stroke font, drawn as filled pixel blocks.
#include <Eigen/Core>
#include <string_view>

#include "sculptor/render/image.hpp"

namespace sculptor {

struct TextSize {
  int width = 0;
  int height = 0;
};

// Size in pixels of `text` drawn at an integer `scale` (1 = the font's native ~7 px capitals).
// Newlines start a new line; characters outside printable ASCII are drawn as '?'.
TextSize text_size(std::string_view text, int scale = 1);

// Draws `text` with its top-left corner at (x, y); pixels outside the image are dropped.
// Throws InvalidArgument for scale < 1.
void draw_text(Image& image, int x, int y, std::string_view text, const Eigen::Vector3d& rgb,
               int scale = 1);

}  // namespace sculptor
