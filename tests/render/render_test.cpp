#include "sculptor/render/render.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>

#include "render/fixtures.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

using test::box;
using test::flat_grid;
using test::icosphere;

RenderItem item_of(TriMesh mesh, const Eigen::Vector3d& color = kDefaultMeshColor,
                   double opacity = 1.0) {
  RenderItem item;
  item.mesh = std::move(mesh);
  item.color = color;
  item.opacity = opacity;
  return item;
}

RenderOptions small_options(int w = 160, int h = 120) {
  RenderOptions o;
  o.width = w;
  o.height = h;
  return o;
}

RenderOptions unlit(RenderOptions o) {
  o.lighting.enabled = false;
  return o;
}

bool is_background(const Image& im, int x, int y, const Eigen::Vector3d& bg = {1, 1, 1}) {
  const std::uint8_t* p = im.pixel(x, y);
  return p[0] == to_u8(bg.x()) && p[1] == to_u8(bg.y()) && p[2] == to_u8(bg.z());
}

int covered_pixels(const Image& im, const Eigen::Vector3d& bg = {1, 1, 1}) {
  int n = 0;
  for (int y = 0; y < im.height; ++y) {
    for (int x = 0; x < im.width; ++x) n += is_background(im, x, y, bg) ? 0 : 1;
  }
  return n;
}

struct PixelBox {
  int x0 = 1 << 30, y0 = 1 << 30, x1 = -1, y1 = -1;
  int width() const { return x1 - x0 + 1; }
  int height() const { return y1 - y0 + 1; }
};

PixelBox covered_box(const Image& im, const Eigen::Vector3d& bg = {1, 1, 1}) {
  PixelBox b;
  for (int y = 0; y < im.height; ++y) {
    for (int x = 0; x < im.width; ++x) {
      if (!is_background(im, x, y, bg)) {
        b.x0 = std::min(b.x0, x), b.x1 = std::max(b.x1, x);
        b.y0 = std::min(b.y0, y), b.y1 = std::max(b.y1, y);
      }
    }
  }
  return b;
}

double luminance(const std::uint8_t* p) {
  return 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
}

void expect_color_near(const std::uint8_t* p, const Eigen::Vector3d& rgb, int tolerance,
                       const std::string& where) {
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(int(p[c]), int(to_u8(rgb[c])), tolerance) << where << " channel " << c;
  }
}

TEST(Render, ImageSizeAndBackgroundWhereNothingIs) {
  RenderOptions o = small_options(170, 90);
  o.background = {0.2, 0.3, 0.4};
  const Image im = render({item_of(icosphere(3, 10.0))}, o);
  EXPECT_EQ(im.width, 170);
  EXPECT_EQ(im.height, 90);
  ASSERT_EQ(im.rgba.size(), 170u * 90 * 4);
  for (const auto& [x, y] : {std::pair{0, 0}, std::pair{169, 0}, std::pair{0, 89},
                             std::pair{169, 89}, std::pair{5, 45}}) {
    EXPECT_TRUE(is_background(im, x, y, o.background)) << x << "," << y;
    EXPECT_EQ(im.pixel(x, y)[3], 255);
  }
  EXPECT_FALSE(is_background(im, 85, 45, o.background));
}

TEST(Render, SphereCoversTheExpectedFractionOfThePicture) {
  const double radius = 10.0, distance = 60.0;
  RenderOptions o = unlit(small_options(200, 200));
  Camera c;
  c.eye = {0, 0, distance};
  c.fov_y_deg = 30.0;
  o.camera = c;
  const Image im = render({item_of(icosphere(4, radius), {1, 0, 0})}, o);
  // A sphere's outline from distance d is a circle of radius tan(asin(R/d)) on the image plane.
  const double t = std::tan(std::asin(radius / distance));
  const double half = std::tan(0.5 * c.fov_y_deg * std::numbers::pi / 180.0);
  const double expected = std::numbers::pi * t * t / (4.0 * half * half);
  const double fraction = double(covered_pixels(im)) / (im.width * im.height);
  EXPECT_NEAR(fraction, expected, 0.1 * expected);
  // Centred.
  const PixelBox b = covered_box(im);
  EXPECT_NEAR(0.5 * (b.x0 + b.x1), 99.5, 1.5);
  EXPECT_NEAR(0.5 * (b.y0 + b.y1), 99.5, 1.5);
}

TEST(Render, TheLitSideIsBrighter) {
  // The key light comes from the upper left; with it alone the upper-left half of a sphere is
  // lit and the lower-right half gets only ambient light.
  RenderOptions o = small_options(200, 200);
  o.lighting.headlight = 0.0;
  o.lighting.specular = 0.0;
  const Image im = render({item_of(icosphere(4, 10.0))}, o);
  const PixelBox b = covered_box(im);
  const int cx = (b.x0 + b.x1) / 2, cy = (b.y0 + b.y1) / 2, q = b.width() / 4;
  const double upper_left = luminance(im.pixel(cx - q, cy - q));
  const double lower_right = luminance(im.pixel(cx + q, cy + q));
  EXPECT_GT(upper_left, lower_right + 40.0);
  // With the headlight alone the middle faces the light and the rim is grazing.
  o.lighting.key = 0.0;
  o.lighting.headlight = 0.8;
  const Image head = render({item_of(icosphere(4, 10.0))}, o);
  EXPECT_GT(luminance(head.pixel(cx, cy)), luminance(head.pixel(b.x0 + 3, cy)) + 40.0);
}

TEST(Render, FrontAndSideViewsOfAnElongatedBox) {
  // Long along Z (front to back): narrow seen from the front, wide in profile.
  const TriMesh bar = box({-10, -10, -50}, {10, 10, 50});
  RenderOptions o = small_options(200, 200);
  o.view = View::Front;
  const Image front = render({item_of(bar)}, o);
  o.view = View::Side;
  const Image side = render({item_of(bar)}, o);
  EXPECT_NE(front.rgba, side.rgba);
  const PixelBox f = covered_box(front), s = covered_box(side);
  EXPECT_LT(double(f.width()) / f.height(), 1.3);
  EXPECT_GT(double(s.width()) / s.height(), 3.0);
  // The same camera for both: the profile covers more of the picture.
  RenderOptions shared = small_options(200, 200);
  const Eigen::AlignedBox3d bounds(Eigen::Vector3d(-50, -50, -50), Eigen::Vector3d(50, 50, 50));
  shared.camera = frame_camera(bounds, View::Front, 1.0);
  const int front_pixels = covered_pixels(render({item_of(bar)}, shared));
  shared.camera = frame_camera(bounds, View::Side, 1.0);
  EXPECT_GT(covered_pixels(render({item_of(bar)}, shared)), 3 * front_pixels);
}

TEST(Render, TranslucentOverOpaqueBlendsTheTwoColours) {
  // Unlit, so that pixel colours are exact: an opaque red square behind a half-transparent
  // blue one that is larger.
  TriMesh back = flat_grid(1, 5.0);
  TriMesh front = flat_grid(1, 10.0);
  front.V.col(2).array() += 5.0;
  const RenderOptions o = unlit(small_options(200, 200));
  const Image im = render({item_of(back, {1, 0, 0}), item_of(front, {0, 0, 1}, 0.5)}, o);
  const PixelBox b = covered_box(im);
  const int cx = (b.x0 + b.x1) / 2, cy = (b.y0 + b.y1) / 2;
  expect_color_near(im.pixel(cx, cy), {0.5, 0.0, 0.5}, 1, "over red");
  expect_color_near(im.pixel(b.x0 + 2, cy), {0.5, 0.5, 1.0}, 1, "over white");

  // Lit: a box seen through a translucent sphere has a colour between the two.
  RenderOptions lit = small_options(200, 200);
  const RenderItem cube = item_of(box({-4, -4, -4}, {4, 4, 4}), {0.1, 0.1, 0.9});
  const RenderItem shell = item_of(icosphere(3, 12.0), {0.9, 0.6, 0.4}, 0.4);
  const Image only_cube = render({cube, item_of(icosphere(3, 12.0), {1, 1, 1}, 1e-9)}, lit);
  const Image overlay = render({cube, shell}, lit);
  const std::uint8_t* c0 = only_cube.pixel(100, 100);
  const std::uint8_t* c1 = overlay.pixel(100, 100);
  EXPECT_GT(c1[0], c0[0] + 20);  // the shell adds red
  EXPECT_LT(c1[2], c0[2] - 20);  // and hides some of the blue
  EXPECT_GT(c1[2], c1[1]);       // but the blue box still shows
}

TEST(Render, TranslucentLayersCompositeFrontToBackInAnyItemOrder) {
  TriMesh near_quad = flat_grid(2, 8.0), far_quad = flat_grid(2, 8.0);
  near_quad.V.col(2).array() += 2.0;
  const RenderOptions o = unlit(small_options(120, 120));
  const RenderItem green = item_of(near_quad, {0, 1, 0}, 0.5);
  const RenderItem blue = item_of(far_quad, {0, 0, 1}, 0.5);
  const Image a = render({green, blue}, o);
  const Image b = render({blue, green}, o);
  EXPECT_EQ(a.rgba, b.rgba);
  // 0.5 green + 0.25 blue + 0.25 white background.
  expect_color_near(a.pixel(60, 60), {0.25, 0.75, 0.5}, 1, "two layers");
  // One layer only: the far quad is dropped.
  RenderOptions one = o;
  one.translucent_layers = 1;
  expect_color_near(render({green, blue}, one).pixel(60, 60), {0.5, 1.0, 0.5}, 1, "one layer");
}

TEST(Render, SharedEdgesHaveNoCracksAndNoDoubleBlending) {
  // 2 * 40 * 40 triangles facing the camera: every interior pixel is covered exactly once.
  const TriMesh g = flat_grid(40, 10.0);
  RenderOptions o = unlit(small_options(150, 150));
  o.supersample = 1;
  o.background = {0, 0, 0};
  for (double opacity : {1.0, 0.5}) {
    const Image im = render({item_of(g, {1, 1, 1}, opacity)}, o);
    const PixelBox b = covered_box(im, o.background);
    ASSERT_GT(b.width(), 100);
    const std::uint8_t expected = to_u8(opacity);
    int wrong = 0;
    for (int y = b.y0 + 1; y < b.y1; ++y) {
      for (int x = b.x0 + 1; x < b.x1; ++x) wrong += im.pixel(x, y)[0] != expected ? 1 : 0;
    }
    EXPECT_EQ(wrong, 0) << "opacity " << opacity;
  }
}

TEST(Render, HeatMapExtremesAreTheColourMapEnds) {
  // Scalars = x; a range narrower than the data saturates the outer quarters to the ends.
  const TriMesh g = flat_grid(20, 10.0);
  for (Colormap map : {Colormap::Viridis, Colormap::BlueWhiteRed}) {
    RenderItem item = item_of(g);
    item.scalars = g.V.col(0);
    item.colormap = map;
    item.scalar_range = ScalarRange{-5.0, 5.0};
    item.scalar_label = "x (mm)";
    RenderOptions o = unlit(small_options(300, 200));
    const Image im = render({item}, o);
    const Viewport vp = scene_viewport({item}, o);
    EXPECT_LT(vp.width, 300);  // the legend takes the right strip
    PixelBox b;
    for (int y = 0; y < im.height; ++y) {
      for (int x = 0; x < vp.width; ++x) {
        if (!is_background(im, x, y)) {
          b.x0 = std::min(b.x0, x), b.x1 = std::max(b.x1, x);
          b.y0 = std::min(b.y0, y), b.y1 = std::max(b.y1, y);
        }
      }
    }
    const int cy = (b.y0 + b.y1) / 2;
    expect_color_near(im.pixel(b.x0 + b.width() / 10, cy), colormap_color(map, 0.0), 1,
                      to_string(map) + " low end");
    expect_color_near(im.pixel(b.x1 - b.width() / 10, cy), colormap_color(map, 1.0), 1,
                      to_string(map) + " high end");
    // The legend shows both end colours.
    bool low = false, high = false;
    for (int y = 0; y < im.height; ++y) {
      for (int x = vp.width; x < im.width; ++x) {
        const std::uint8_t* p = im.pixel(x, y);
        auto same = [&](const Eigen::Vector3d& c) {
          return std::abs(p[0] - to_u8(c.x())) <= 2 && std::abs(p[1] - to_u8(c.y())) <= 2 &&
                 std::abs(p[2] - to_u8(c.z())) <= 2;
        };
        low = low || same(colormap_color(map, 0.0));
        high = high || same(colormap_color(map, 1.0));
      }
    }
    EXPECT_TRUE(low && high) << to_string(map);
  }
}

TEST(Render, IsDeterministicAndIndependentOfTheThreadCount) {
  RenderItem skull = item_of(box({-6, -8, -6}, {6, 8, 6}), kBoneColor);
  RenderItem face = item_of(icosphere(3, 12.0), kSkinColor, 0.35);
  face.scalars = face.mesh.V.col(1);
  RenderOptions o = small_options(160, 160);
  o.view = View::ThreeQuarter;
  o.title = "determinism";
  o.threads = 1;
  const Image a = render({skull, face}, o);
  const Image b = render({skull, face}, o);
  o.threads = 3;
  const Image c = render({skull, face}, o);
  EXPECT_EQ(a.rgba, b.rgba);
  EXPECT_EQ(a.rgba, c.rgba);
  EXPECT_EQ(encode_png(a), encode_png(c));
}

TEST(Render, OpenSurfacesAreVisibleFromBehind) {
  RenderOptions o = small_options(100, 100);
  Camera c;
  c.eye = {0, 0, -40};  // behind a grid that faces +Z
  o.camera = c;
  const Image im = render({item_of(flat_grid(4, 10.0))}, o);
  EXPECT_GT(covered_pixels(im), 1000);
}

TEST(Render, BackFacesAreDimmer) {
  RenderOptions o = small_options(100, 100);
  o.lighting.specular = 0.0;
  Camera c;
  c.eye = {0, 0, 40};
  o.camera = c;
  const Image front = render({item_of(flat_grid(4, 10.0))}, o);
  c.eye = {0, 0, -40};
  o.camera = c;
  const Image back = render({item_of(flat_grid(4, 10.0))}, o);
  const double ratio = luminance(back.pixel(50, 50)) / luminance(front.pixel(50, 50));
  EXPECT_NEAR(ratio, o.lighting.back_face_brightness, 0.02);
}

TEST(Render, CreasesKeepABoxFlatShaded) {
  // Seen from the front, the front face of a box is one flat colour when its edges are
  // creases, and a gradient when the normals are smoothed over the corners.
  RenderOptions o = small_options(120, 120);
  o.lighting.specular = 0.0;
  const RenderItem cube = item_of(box({-10, -10, -10}, {10, 10, 10}));
  auto distinct_colours = [&](double crease) {
    o.crease_angle_deg = crease;
    const Image im = render({cube}, o);
    std::set<int> levels;
    for (int y = 40; y < 80; ++y) {
      for (int x = 40; x < 80; ++x) levels.insert(im.pixel(x, y)[0]);
    }
    return levels.size();
  };
  EXPECT_EQ(distinct_colours(60.0), 1u);
  EXPECT_GT(distinct_colours(180.0), 5u);
}

TEST(Render, SupersamplingSmoothsEdges) {
  RenderOptions o = unlit(small_options(100, 100));
  o.background = {0, 0, 0};
  auto grey_levels = [&](int ss) {
    o.supersample = ss;
    const Image im = render({item_of(icosphere(3, 10.0), {1, 1, 1})}, o);
    std::set<int> levels;
    for (std::size_t i = 0; i < im.rgba.size(); i += 4) levels.insert(im.rgba[i]);
    return levels.size();
  };
  EXPECT_EQ(grey_levels(1), 2u);
  EXPECT_GE(grey_levels(3), 8u);
}

TEST(Render, TransparentBackground) {
  RenderOptions o = small_options(80, 80);
  o.transparent_background = true;
  const Image im = render({item_of(icosphere(3, 10.0))}, o);
  EXPECT_EQ(im.pixel(0, 0)[3], 0);
  EXPECT_EQ(im.pixel(40, 40)[3], 255);
}

TEST(Render, ACameraInsideTheSceneIsClippedNotBroken) {
  // Looking around from the middle of a room: the walls fill the picture.
  RenderOptions o = unlit(small_options(64, 64));
  Camera c;
  c.eye = {0, 0, 0};
  c.target = {1, 0.3, 0.2};
  c.fov_y_deg = 100.0;
  o.camera = c;
  const Image im = render({item_of(box({-10, -10, -10}, {10, 10, 10}), {0, 1, 0})}, o);
  EXPECT_EQ(covered_pixels(im), 64 * 64);
}

TEST(Render, BadInputsAreInvalidArguments) {
  const RenderItem sphere = item_of(icosphere(1, 5.0));
  RenderOptions o = small_options();
  o.width = 0;
  EXPECT_THROW(render({sphere}, o), InvalidArgument);
  o = small_options();
  o.supersample = 0;
  EXPECT_THROW(render({sphere}, o), InvalidArgument);
  o = small_options();
  o.background = {1.5, 0, 0};
  EXPECT_THROW(render({sphere}, o), InvalidArgument);
  o = small_options();
  o.lighting.shininess = std::nan("");
  EXPECT_THROW(render({sphere}, o), InvalidArgument);

  RenderItem nan_vertex = sphere;
  nan_vertex.mesh.V(7, 1) = std::nan("");
  nan_vertex.name = "skull";
  try {
    render({nan_vertex}, small_options());
    FAIL() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("'skull'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("vertex 7"), std::string::npos) << e.what();
  }
  for (double opacity : {1.5, 0.0, -0.1}) {
    EXPECT_THROW(render({item_of(sphere.mesh, kDefaultMeshColor, opacity)}, small_options()),
                 InvalidArgument);
  }
  RenderItem bad_face = sphere;
  bad_face.mesh.F(0, 2) = 10000;
  EXPECT_THROW(render({bad_face}, small_options()), InvalidArgument);
  RenderItem bad_scalars = sphere;
  bad_scalars.scalars = Eigen::VectorXd::Zero(3);
  EXPECT_THROW(render({bad_scalars}, small_options()), InvalidArgument);
  bad_scalars.scalars = Eigen::VectorXd::Zero(sphere.mesh.V.rows());
  bad_scalars.scalars[2] = std::nan("");
  EXPECT_THROW(render({bad_scalars}, small_options()), InvalidArgument);
  RenderItem bad_colors = sphere;
  bad_colors.use_vertex_colors = true;
  EXPECT_THROW(render({bad_colors}, small_options()), InvalidArgument);
  EXPECT_THROW(render({}, small_options()), InvalidArgument);
  // A legend does not fit a 20-pixel-wide picture.
  RenderItem heat = sphere;
  heat.scalars = heat.mesh.V.col(0);
  EXPECT_THROW(render({heat}, small_options(20, 100)), InvalidArgument);
}

TEST(Render, VertexColorsAreInterpolated) {
  TriMesh g = flat_grid(1, 10.0);  // vertices: (-,-), (+,-), (-,+), (+,+)
  g.colors.resize(4, 3);
  g.colors << 255, 0, 0, 255, 0, 0, 0, 0, 255, 0, 0, 255;  // red bottom, blue top
  RenderItem item = item_of(g);
  item.use_vertex_colors = true;
  const Image im = render({item}, unlit(small_options(100, 100)));
  const PixelBox b = covered_box(im);
  const std::uint8_t* bottom = im.pixel(50, b.y1 - 1);
  const std::uint8_t* top = im.pixel(50, b.y0 + 1);
  EXPECT_GT(bottom[0], 240);
  EXPECT_GT(top[2], 240);
  const std::uint8_t* mid = im.pixel(50, (b.y0 + b.y1) / 2);
  EXPECT_NEAR(mid[0], 128, 4);
  EXPECT_NEAR(mid[2], 128, 4);
}

TEST(Render, OverlayPreset) {
  const std::vector<RenderItem> items =
      skull_face_overlay(box({-5, -5, -5}, {5, 5, 5}), icosphere(2, 10.0));
  ASSERT_EQ(items.size(), 2u);
  EXPECT_EQ(items[0].opacity, 1.0);
  EXPECT_LT(items[1].opacity, 1.0);
  EXPECT_EQ(items[0].color, kBoneColor);
  EXPECT_EQ(items[1].color, kSkinColor);
}

}  // namespace
}  // namespace sculptor
