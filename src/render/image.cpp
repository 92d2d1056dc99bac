#include "sculptor/render/image.hpp"

#include <algorithm>
#include <cmath>

// Debian's libstb ships these compiled (README.Debian asks users to link -lstb rather than
// define *_IMPLEMENTATION), so only the declarations are included here.
#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor {

namespace {

void check_image(const Image& image, const char* what) {
  SCULPTOR_CHECK(image.width > 0 && image.height > 0, InvalidArgument,
                 "{}: image is {}x{}, expected a positive width and height", what, image.width,
                 image.height);
  SCULPTOR_CHECK(image.rgba.size() == std::size_t(image.width) * image.height * 4, InvalidArgument,
                 "{}: image {}x{} holds {} bytes, expected {} (RGBA)", what, image.width,
                 image.height, image.rgba.size(), std::size_t(image.width) * image.height * 4);
}

void append_bytes(void* context, void* data, int size) {
  static_cast<std::string*>(context)->append(static_cast<const char*>(data), std::size_t(size));
}

}  // namespace

std::uint8_t to_u8(double value) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(value, 0.0, 1.0) * 255.0));
}

Image filled_image(int width, int height, const Eigen::Vector3d& rgb, double alpha) {
  SCULPTOR_CHECK(width > 0 && height > 0, InvalidArgument,
                 "filled_image: size {}x{}, expected a positive width and height", width, height);
  Image image{width, height, std::vector<std::uint8_t>(std::size_t(width) * height * 4)};
  const std::uint8_t px[4] = {to_u8(rgb.x()), to_u8(rgb.y()), to_u8(rgb.z()), to_u8(alpha)};
  for (std::size_t i = 0; i < image.rgba.size(); i += 4) std::copy(px, px + 4, &image.rgba[i]);
  return image;
}

void blit(Image& dst, const Image& src, int x, int y) {
  const int x0 = std::max(0, x), x1 = std::min(dst.width, x + src.width);
  if (x0 >= x1) return;
  for (int row = std::max(0, y); row < std::min(dst.height, y + src.height); ++row) {
    std::copy_n(src.pixel(x0 - x, row - y), std::size_t(x1 - x0) * 4, dst.pixel(x0, row));
  }
}

void fill_rect(Image& image, int x0, int y0, int x1, int y1, const Eigen::Vector3d& rgb) {
  const std::uint8_t px[4] = {to_u8(rgb.x()), to_u8(rgb.y()), to_u8(rgb.z()), 255};
  for (int y = std::max(0, y0); y < std::min(image.height, y1); ++y) {
    for (int x = std::max(0, x0); x < std::min(image.width, x1); ++x) {
      std::copy(px, px + 4, image.pixel(x, y));
    }
  }
}

std::string encode_png(const Image& image) {
  check_image(image, "encode_png");
  std::string bytes;
  const int ok = stbi_write_png_to_func(append_bytes, &bytes, image.width, image.height, 4,
                                        image.rgba.data(), image.width * 4);
  SCULPTOR_CHECK(ok != 0, Error, "encode_png: stb_image_write failed for a {}x{} image",
                 image.width, image.height);
  return bytes;
}

Image decode_png(std::string_view bytes, const std::string& name) {
  static constexpr std::string_view kSignature("\x89PNG\r\n\x1a\n", 8);
  SCULPTOR_CHECK(bytes.substr(0, 8) == kSignature, FormatError,
                 "{}: {} bytes without the PNG signature, expected a PNG file", name, bytes.size());
  SCULPTOR_CHECK(bytes.size() <= std::size_t(INT32_MAX), FormatError,
                 "{}: {} bytes, larger than a PNG this reader accepts (2 GiB)", name, bytes.size());
  int width = 0, height = 0, channels = 0;
  stbi_uc* data =
      stbi_load_from_memory(reinterpret_cast<const stbi_uc*>(bytes.data()),
                            static_cast<int>(bytes.size()), &width, &height, &channels, 4);
  SCULPTOR_CHECK(data != nullptr, FormatError, "{}: damaged PNG ({})", name,
                 stbi_failure_reason() ? stbi_failure_reason() : "unknown reason");
  Image image{width, height,
              std::vector<std::uint8_t>(data, data + std::size_t(width) * height * 4)};
  stbi_image_free(data);
  return image;
}

void write_png(const std::filesystem::path& path, const Image& image) {
  write_bytes_atomic(path, encode_png(image));
}

Image read_png(const std::filesystem::path& path) {
  return decode_png(read_file_bytes(path, std::uint64_t{1} << 30), path.string());
}

}  // namespace sculptor
