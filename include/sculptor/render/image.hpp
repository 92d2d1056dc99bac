#pragma once
// An 8-bit RGBA picture and its PNG file form (stb_image / stb_image_write from libstb).
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace sculptor {

// Row-major, top row first, 4 bytes per pixel (straight, not premultiplied, alpha).
struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgba{};  // width * height * 4

  std::uint8_t* pixel(int x, int y) { return rgba.data() + (std::size_t(y) * width + x) * 4; }
  const std::uint8_t* pixel(int x, int y) const {
    return rgba.data() + (std::size_t(y) * width + x) * 4;
  }
};

// A width x height image of one colour; rgb and alpha in [0, 1].
Image filled_image(int width, int height, const Eigen::Vector3d& rgb, double alpha = 1.0);

// Copies src into dst with its top-left corner at (x, y), replacing the pixels it covers
// (parts outside dst are dropped).
void blit(Image& dst, const Image& src, int x, int y);

// Fills the rectangle [x0, x1) x [y0, y1) (clipped to the image) with an opaque colour.
void fill_rect(Image& image, int x0, int y0, int x1, int y1, const Eigen::Vector3d& rgb);

// Converts a colour in [0, 1] to 8 bits with rounding (values outside [0, 1] saturate).
std::uint8_t to_u8(double value);

// PNG in memory. encode_png throws InvalidArgument when rgba.size() != width*height*4;
// decode_png throws FormatError naming `name` when the bytes are not a PNG it can read.
// Decoded images always have 4 channels (grey and RGB files get alpha 255).
std::string encode_png(const Image& image);
Image decode_png(std::string_view bytes, const std::string& name = "<memory>");

// write_png writes atomically (a failed write leaves no partial file); read_png throws
// IoError for a missing file and FormatError for one that is not a PNG.
void write_png(const std::filesystem::path& path, const Image& image);
Image read_png(const std::filesystem::path& path);

}  // namespace sculptor
