#include "sculptor/render/camera.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

// Image-plane position of p (x right, y up, in units of tan) seen by camera c.
Eigen::Vector2d project(const Camera& c, const Eigen::Vector3d& p) {
  const Eigen::Vector3d w = (c.eye - c.target).normalized();
  const Eigen::Vector3d r = c.up.cross(w).normalized();
  const Eigen::Vector3d u = w.cross(r);
  const Eigen::Vector3d rel = p - c.eye;
  const double z = -rel.dot(w);
  return {rel.dot(r) / z, rel.dot(u) / z};
}

const Eigen::AlignedBox3d kHeadBox(Eigen::Vector3d(-70, -110, -95), Eigen::Vector3d(70, 110, 95));

TEST(Camera, NamedViewsFollowTheModelFrame) {
  const Camera front = frame_camera(kHeadBox, View::Front, 1.0);
  EXPECT_GT(front.eye.z(), kHeadBox.max().z());  // looking at the face from +Z
  EXPECT_NEAR(front.eye.x(), 0.0, 1e-9);
  // The subject's left (+X) appears on the image's right.
  EXPECT_GT(project(front, {50, 0, 0}).x(), 0.0);
  EXPECT_GT(project(front, {0, 50, 0}).y(), 0.0);

  const Camera side = frame_camera(kHeadBox, View::Side, 1.0);
  EXPECT_LT(side.eye.x(), kHeadBox.min().x());    // the subject's right profile
  EXPECT_GT(project(side, {0, 0, 80}).x(), 0.0);  // the face points to the image's right

  const Camera three = frame_camera(kHeadBox, View::ThreeQuarter, 1.0);
  const Eigen::Vector3d d = (three.eye - three.target).normalized();
  const double azimuth = std::atan2(d.x(), d.z()) * 180.0 / std::numbers::pi;
  EXPECT_GT(azimuth, -46.0);
  EXPECT_LT(azimuth, -34.0);

  const Camera top = frame_camera(kHeadBox, View::Top, 1.0);
  EXPECT_GT(top.eye.y(), kHeadBox.max().y());
  EXPECT_GT(project(top, {0, 0, 80}).y(), 0.0);  // the face points to the image's top
}

TEST(Camera, FramingKeepsEveryCornerInsideWithTheMargin) {
  for (double aspect : {0.5, 1.0, 2.0}) {
    for (View view : {View::Front, View::Side, View::ThreeQuarter, View::Top}) {
      FramingOptions options;
      const Camera c = frame_camera(kHeadBox, view, aspect, options);
      const double ty = std::tan(0.5 * options.fov_y_deg * std::numbers::pi / 180.0);
      double max_x = 0.0, max_y = 0.0;
      for (int k = 0; k < 8; ++k) {
        const Eigen::Vector2d p =
            project(c, kHeadBox.corner(static_cast<Eigen::AlignedBox3d::CornerType>(k)));
        max_x = std::max(max_x, std::abs(p.x()) / (ty * aspect));
        max_y = std::max(max_y, std::abs(p.y()) / ty);
      }
      EXPECT_LE(std::max(max_x, max_y), 1.0 - options.margin + 1e-9) << to_string(view);
      // Tight: the box touches the margin on one axis.
      EXPECT_GT(std::max(max_x, max_y), 1.0 - options.margin - 1e-6) << to_string(view);
    }
  }
}

TEST(Camera, ParseAndValidate) {
  EXPECT_EQ(parse_view("front"), View::Front);
  EXPECT_EQ(parse_view("side"), View::Side);
  EXPECT_EQ(parse_view("three-quarter"), View::ThreeQuarter);
  EXPECT_EQ(parse_view("top"), View::Top);
  for (View v : {View::Front, View::Side, View::ThreeQuarter, View::Top}) {
    EXPECT_EQ(parse_view(to_string(v)), v);
  }
  EXPECT_THROW(parse_view("back"), InvalidArgument);
  Camera c;
  c.target = c.eye;
  EXPECT_THROW(c.validate(), InvalidArgument);
  c = Camera{};
  c.up = Eigen::Vector3d(0, 0, 1);  // parallel to the view axis
  EXPECT_THROW(c.validate(), InvalidArgument);
  c = Camera{};
  c.fov_y_deg = 0.0;
  EXPECT_THROW(c.validate(), InvalidArgument);
  EXPECT_THROW(frame_camera(Eigen::AlignedBox3d(), View::Front, 1.0), InvalidArgument);
  EXPECT_THROW(frame_camera(kHeadBox, View::Front, 0.0), InvalidArgument);
  FramingOptions f;
  f.margin = 0.95;
  EXPECT_THROW(frame_camera(kHeadBox, View::Front, 1.0, f), InvalidArgument);
}

}  // namespace
}  // namespace sculptor
