#include "sculptor/render/contact_sheet.hpp"

#include <gtest/gtest.h>

#include "render/fixtures.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

TEST(ContactSheet, GridSizeAndPlacement) {
  std::vector<Image> images = {filled_image(30, 20, {1, 0, 0}), filled_image(30, 20, {0, 1, 0}),
                               filled_image(10, 10, {0, 0, 1})};
  ContactSheetOptions o;
  o.columns = 2;
  o.spacing = 4;
  const Image sheet = contact_sheet(images, o);
  EXPECT_EQ(sheet.width, 2 * (30 + 4) + 4);
  EXPECT_EQ(sheet.height, 2 * (20 + 4) + 4);
  EXPECT_EQ(sheet.pixel(4, 4)[0], 255);             // first cell, red
  EXPECT_EQ(sheet.pixel(4 + 34, 4)[1], 255);        // second cell, green
  EXPECT_EQ(sheet.pixel(4 + 15, 28 + 10)[2], 255);  // third, centred in its cell
  const std::uint8_t* around = sheet.pixel(4, 28);  // white sheet around the small image
  EXPECT_TRUE(around[0] == 255 && around[1] == 255 && around[2] == 255);
  // Automatic columns: ceil(sqrt(3)) = 2 (default spacing 8).
  EXPECT_EQ(contact_sheet(images).width, 2 * (30 + 8) + 8);
}

TEST(ContactSheet, LabelsAddARowOfText) {
  std::vector<Image> images(4, filled_image(100, 80, {0.5, 0.5, 0.5}));
  ContactSheetOptions o;
  o.columns = 4;
  const int plain = contact_sheet(images, o).height;
  o.labels = {"subject 1", "subject 2", "subject 3", "subject 4"};
  o.title = "four subjects";
  const Image sheet = contact_sheet(images, o);
  EXPECT_GT(sheet.height, plain);
  int dark = 0;
  for (std::size_t i = 0; i < sheet.rgba.size(); i += 4) dark += sheet.rgba[i] < 50 ? 1 : 0;
  EXPECT_GT(dark, 100);
  o.labels.pop_back();
  EXPECT_THROW(contact_sheet(images, o), InvalidArgument);
  EXPECT_THROW(contact_sheet({}), InvalidArgument);
  EXPECT_THROW(contact_sheet({Image{3, 3, {}}}), InvalidArgument);
}

TEST(Turntable, FramesAroundTheVerticalAxis) {
  // An elongated box turns: wide at +-90 degrees, narrow at 0 and 180.
  RenderItem bar;
  bar.mesh = test::box({-5, -5, -25}, {5, 5, 25});
  RenderOptions o;
  o.width = 120;
  o.height = 120;
  TurntableOptions t;
  t.frames = 4;
  t.columns = 4;
  t.labels = false;
  ContactSheetOptions defaults;
  const Image sheet = turntable({bar}, o, t);
  EXPECT_EQ(sheet.width, 4 * (120 + defaults.spacing) + defaults.spacing);
  EXPECT_EQ(sheet.height, 120 + 2 * defaults.spacing);
  auto covered_width = [&](int frame) {
    const int x0 = defaults.spacing + frame * (120 + defaults.spacing);
    int lo = 1 << 30, hi = -1;
    for (int x = x0; x < x0 + 120; ++x) {
      const std::uint8_t* p = sheet.pixel(x, defaults.spacing + 60);
      if (p[0] != 255 || p[1] != 255 || p[2] != 255) lo = std::min(lo, x), hi = std::max(hi, x);
    }
    return hi - lo;
  };
  EXPECT_GT(covered_width(1), 2 * covered_width(0));
  EXPECT_GT(covered_width(3), 2 * covered_width(2));
  t.frames = 0;
  EXPECT_THROW(turntable({bar}, o, t), InvalidArgument);
}

}  // namespace
}  // namespace sculptor
