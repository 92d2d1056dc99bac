#include "sculptor/render/image.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <random>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/render/text.hpp"

namespace sculptor {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const char* name) {
  const fs::path dir =
      fs::temp_directory_path() / fmt::format("sculptor_test_{}_{}", name, getpid());
  fs::create_directories(dir);
  return dir;
}

Image random_image(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  Image im{w, h, std::vector<std::uint8_t>(std::size_t(w) * h * 4)};
  for (auto& b : im.rgba) b = static_cast<std::uint8_t>(rng() & 0xff);
  return im;
}

TEST(Png, WriteReadRoundTripIsExact) {
  const fs::path dir = temp_dir("png_roundtrip");
  for (const auto& [w, h] : {std::pair{1, 1}, std::pair{17, 5}, std::pair{64, 48}}) {
    const Image im = random_image(w, h, static_cast<unsigned>(w * 131 + h));
    write_png(dir / "a.png", im);
    const Image back = read_png(dir / "a.png");
    EXPECT_EQ(back.width, w);
    EXPECT_EQ(back.height, h);
    EXPECT_EQ(back.rgba, im.rgba);
  }
  fs::remove_all(dir);
}

TEST(Png, EncodingIsDeterministic) {
  const Image im = random_image(40, 30, 7);
  EXPECT_EQ(encode_png(im), encode_png(im));
  EXPECT_EQ(decode_png(encode_png(im)).rgba, im.rgba);
}

TEST(Png, MalformedImagesAndFilesAreRejected) {
  Image bad{4, 4, std::vector<std::uint8_t>(10)};
  EXPECT_THROW(encode_png(bad), InvalidArgument);
  EXPECT_THROW(encode_png(Image{}), InvalidArgument);
  EXPECT_THROW(read_png("/nonexistent_sculptor_dir/x.png"), IoError);
  try {
    decode_png("not a png at all", "junk.png");
    FAIL() << "expected FormatError";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("junk.png"), std::string::npos);
  }
  // A truncated PNG keeps its signature but not its data.
  const std::string bytes = encode_png(random_image(32, 32, 3));
  EXPECT_THROW(decode_png(std::string_view(bytes).substr(0, bytes.size() / 2), "cut.png"),
               FormatError);
}

TEST(Image, FilledBlitAndRect) {
  Image im = filled_image(10, 8, {1.0, 0.0, 0.0});
  EXPECT_EQ(im.pixel(9, 7)[0], 255);
  EXPECT_EQ(im.pixel(9, 7)[1], 0);
  EXPECT_EQ(im.pixel(9, 7)[3], 255);
  const Image blue = filled_image(4, 4, {0.0, 0.0, 1.0});
  blit(im, blue, 8, -2);  // partly outside
  EXPECT_EQ(im.pixel(8, 0)[2], 255);
  EXPECT_EQ(im.pixel(9, 1)[2], 255);
  EXPECT_EQ(im.pixel(9, 2)[2], 0);
  EXPECT_EQ(im.pixel(7, 0)[2], 0);
  fill_rect(im, -5, 6, 3, 100, {0.0, 1.0, 0.0});
  EXPECT_EQ(im.pixel(0, 7)[1], 255);
  EXPECT_EQ(im.pixel(2, 6)[1], 255);
  EXPECT_EQ(im.pixel(3, 6)[1], 0);
  EXPECT_THROW(filled_image(0, 3, {0, 0, 0}), InvalidArgument);
}

TEST(Text, DrawsInsideItsMeasuredBox) {
  for (int scale : {1, 2, 3}) {
    Image im = filled_image(200, 60, {1, 1, 1});
    const std::string text = "Range -1.5e-3 mm";
    const TextSize size = text_size(text, scale);
    draw_text(im, 10, 12, text, {0, 0, 0}, scale);
    int dark = 0, x0 = 1000, x1 = -1, y0 = 1000, y1 = -1;
    for (int y = 0; y < im.height; ++y) {
      for (int x = 0; x < im.width; ++x) {
        if (im.pixel(x, y)[0] < 128) {
          ++dark;
          x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
        }
      }
    }
    EXPECT_GT(dark, 20 * scale * scale);
    EXPECT_GE(x0, 10);
    EXPECT_LE(x1, 10 + size.width);
    EXPECT_GE(y0, 12);
    EXPECT_LT(y1, 12 + size.height);
    EXPECT_GT(x1 - x0, size.width / 2);
  }
  Image im = filled_image(8, 8, {1, 1, 1});
  EXPECT_THROW(draw_text(im, 0, 0, "x", {0, 0, 0}, 0), InvalidArgument);
  EXPECT_EQ(text_size("").width, 0);
}

}  // namespace
}  // namespace sculptor
