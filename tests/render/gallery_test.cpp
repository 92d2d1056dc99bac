// Renders the example pictures of docs/rendering.md and checks what they show: that they read
// back, how much of the picture is drawn (not the white background), how many colours the
// shading gives, and for the heat maps that the colour map's two ends appear. They go to
// $SCULPTOR_RENDER_GALLERY when it is set (to look at them), else to a temporary folder.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>

#include "render/fixtures.hpp"
#include "sculptor/render/contact_sheet.hpp"
#include "sculptor/render/render.hpp"

namespace sculptor {
namespace {

namespace fs = std::filesystem;

fs::path gallery_dir() {
  if (const char* dir = std::getenv("SCULPTOR_RENDER_GALLERY")) {
    fs::create_directories(dir);
    return dir;
  }
  const fs::path dir = fs::temp_directory_path() / fmt::format("sculptor_gallery_{}", getpid());
  fs::create_directories(dir);
  return dir;
}

TriMesh wavy_grid(int n) {
  return test::grid(n, n, 60.0, [](double x, double y) {
    return 8.0 * std::sin(x / 9.0) * std::cos(y / 13.0) + 0.002 * x * x;
  });
}

struct Content {
  double drawn = 0;  // share of pixels that are not the white background
  int colours = 0;   // distinct RGB values
};
Content content(const Image& im) {
  Content c;
  std::set<std::uint32_t> seen;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      const std::uint8_t* p = im.pixel(x, y);
      c.drawn += !(p[0] == 255 && p[1] == 255 && p[2] == 255);
      seen.insert(static_cast<std::uint32_t>(p[0]) << 16 | static_cast<std::uint32_t>(p[1]) << 8 | p[2]);
    }
  c.drawn /= static_cast<double>(im.width) * im.height;
  c.colours = static_cast<int>(seen.size());
  return c;
}
// Whether some pixel is within 40 (per channel) of rgb.
bool has_colour(const Image& im, int r, int g, int b) {
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      const std::uint8_t* p = im.pixel(x, y);
      if (std::abs(p[0] - r) < 40 && std::abs(p[1] - g) < 40 && std::abs(p[2] - b) < 40) return true;
    }
  return false;
}

// Writes and reads back; the picture must be drawn over at least min_drawn of its area with at
// least min_colours colours (a shaded surface has hundreds; a blank or flat one a handful).
// Measured: 39-67 % drawn, 660-68 746 colours; the bounds (10 %, 100) catch an empty, clipped or
// unshaded picture.
void save_and_check(const fs::path& path, const Image& im, double min_drawn = 0.1, int min_colours = 100) {
  write_png(path, im);
  const Image back = read_png(path);
  EXPECT_EQ(back.rgba, im.rgba) << path;
  const Content c = content(im);
  std::printf("%s: %.1f %% drawn, %d colours\n", path.filename().c_str(), 100 * c.drawn, c.colours);
  EXPECT_GE(c.drawn, min_drawn) << path;
  EXPECT_GE(c.colours, min_colours) << path;
}

TEST(Gallery, ExamplePictures) {
  const fs::path dir = gallery_dir();

  // Heat map with legend: distance of an icosphere's vertices from a point on its surface.
  RenderItem heat;
  heat.mesh = test::icosphere(4, 50.0);
  const Eigen::RowVector3d probe(30.0, 30.0, 28.0);
  heat.scalars = (heat.mesh.V.rowwise() - probe).rowwise().norm();
  heat.scalar_label = "distance (mm)";
  RenderOptions o;
  o.view = View::ThreeQuarter;
  o.title = "icosphere heat map";
  const Image heat_im = render({heat}, o);
  save_and_check(dir / "heatmap_viridis.png", heat_im);
  EXPECT_TRUE(has_colour(heat_im, 68, 1, 84));    // viridis' low end (dark purple) ...
  EXPECT_TRUE(has_colour(heat_im, 253, 231, 37));  // ... and its high end (yellow)

  // Signed values on a diverging map.
  RenderItem wave;
  wave.mesh = wavy_grid(120);
  wave.scalars = wave.mesh.V.col(2);
  wave.colormap = Colormap::BlueWhiteRed;
  wave.scalar_label = "height (mm)";
  o.title = "signed heat map";
  const Image wave_im = render({wave}, o);
  save_and_check(dir / "heatmap_diverging.png", wave_im);
  EXPECT_TRUE(has_colour(wave_im, 33, 102, 172));  // RdBu blue ...
  EXPECT_TRUE(has_colour(wave_im, 178, 24, 43));   // ... and red (the legend has both ends)

  // Shaded wavy grid, three-quarter view.
  RenderItem plain;
  plain.mesh = wavy_grid(120);
  o.title.clear();
  save_and_check(dir / "wavy_grid_three_quarter.png", render({plain}, o));

  // Skull-through-face overlay: an opaque box inside a translucent sphere.
  const std::vector<RenderItem> overlay = skull_face_overlay(
      test::box({-25, -35, -20}, {25, 30, 25}), test::icosphere(4, 60.0, {0, 0, 5}));
  o.title = "overlay";
  save_and_check(dir / "overlay_three_quarter.png", render(overlay, o));
  o.view = View::Side;
  o.title.clear();
  save_and_check(dir / "overlay_side.png", render(overlay, o));

  // Turntable of the overlay.
  RenderOptions frame = o;
  frame.width = 300;
  frame.height = 300;
  frame.title = "turntable";
  save_and_check(dir / "overlay_turntable.png", turntable(overlay, frame));

  // Contact sheet of several subjects.
  std::vector<Image> subjects;
  ContactSheetOptions sheet;
  for (int k = 0; k < 4; ++k) {
    RenderItem s;
    s.mesh = test::icosphere(3, 40.0);
    s.mesh.V.col(0) *= 0.8 + 0.1 * k;
    s.mesh.V.col(2) *= 1.2 - 0.1 * k;
    s.color = kSkinColor;
    RenderOptions so;
    so.width = 240;
    so.height = 240;
    so.view = View::ThreeQuarter;
    subjects.push_back(render({s}, so));
    sheet.labels.push_back(fmt::format("subject {}", k + 1));
  }
  sheet.columns = 2;
  sheet.title = "contact sheet";
  save_and_check(dir / "contact_sheet.png", contact_sheet(subjects, sheet));
  std::cout << "gallery: " << dir << "\n";
  if (!std::getenv("SCULPTOR_RENDER_GALLERY")) fs::remove_all(dir);
}

// The snippet at the top of docs/rendering.md.
TEST(Gallery, DocumentationSnippet) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("sculptor_doc_{}", getpid());
  fs::create_directories(dir);
  const TriMesh face_mesh = test::icosphere(3, 60.0);
  const TriMesh skull_mesh = test::box({-30, -40, -30}, {30, 40, 30});
  {
    sculptor::RenderItem face{.mesh = face_mesh, .color = sculptor::kSkinColor, .opacity = 0.35};
    sculptor::RenderItem skull{.mesh = skull_mesh, .color = sculptor::kBoneColor};
    sculptor::write_png(dir / "head.png",
                        sculptor::render({skull, face}, {.view = sculptor::View::ThreeQuarter}));
  }
  EXPECT_EQ(read_png(dir / "head.png").width, 800);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace sculptor
