#include "sculptor/render/colormap.hpp"

#include <gtest/gtest.h>

#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

TEST(Colormap, EndsAndCentre) {
  EXPECT_TRUE(colormap_color(Colormap::Viridis, 0.0)
                  .isApprox(Eigen::Vector3d(0.267004, 0.004874, 0.329415)));
  EXPECT_TRUE(colormap_color(Colormap::Viridis, 1.0)
                  .isApprox(Eigen::Vector3d(0.993248, 0.906157, 0.143936)));
  EXPECT_TRUE(colormap_color(Colormap::BlueWhiteRed, 0.5).isApprox(Eigen::Vector3d::Ones()));
  const Eigen::Vector3d blue = colormap_color(Colormap::BlueWhiteRed, 0.0);
  const Eigen::Vector3d red = colormap_color(Colormap::BlueWhiteRed, 1.0);
  EXPECT_GT(blue.z(), blue.x());
  EXPECT_GT(red.x(), red.z());
  // Out of range saturates to the ends; NaN is an error.
  EXPECT_EQ(colormap_color(Colormap::Viridis, -3.0), colormap_color(Colormap::Viridis, 0.0));
  EXPECT_EQ(colormap_color(Colormap::Viridis, 7.0), colormap_color(Colormap::Viridis, 1.0));
  EXPECT_THROW(colormap_color(Colormap::Viridis, std::nan("")), InvalidArgument);
}

TEST(Colormap, ViridisGetsBrighterMonotonically) {
  double last = -1.0;
  for (int i = 0; i <= 100; ++i) {
    const Eigen::Vector3d c = colormap_color(Colormap::Viridis, i / 100.0);
    const double luminance = 0.2126 * c.x() + 0.7152 * c.y() + 0.0722 * c.z();
    EXPECT_GT(luminance, last);
    last = luminance;
  }
}

TEST(Colormap, RangesAndNames) {
  Eigen::VectorXd v(4);
  v << -0.5, 2.0, 1.0, 0.0;
  const ScalarRange a = scalar_range_of(v, Colormap::Viridis);
  EXPECT_EQ(a.lo, -0.5);
  EXPECT_EQ(a.hi, 2.0);
  const ScalarRange b = scalar_range_of(v, Colormap::BlueWhiteRed);
  EXPECT_EQ(b.lo, -2.0);
  EXPECT_EQ(b.hi, 2.0);
  EXPECT_DOUBLE_EQ(normalized_scalar(0.0, b), 0.5);
  const ScalarRange c = scalar_range_of(Eigen::VectorXd::Constant(3, 4.0), Colormap::Viridis);
  EXPECT_LT(c.lo, 4.0);
  EXPECT_GT(c.hi, 4.0);
  EXPECT_THROW(scalar_range_of(Eigen::VectorXd(), Colormap::Viridis), InvalidArgument);
  v[1] = std::nan("");
  EXPECT_THROW(scalar_range_of(v, Colormap::Viridis), InvalidArgument);
  EXPECT_EQ(parse_colormap("viridis"), Colormap::Viridis);
  EXPECT_EQ(parse_colormap("bwr"), Colormap::BlueWhiteRed);
  EXPECT_EQ(parse_colormap(to_string(Colormap::BlueWhiteRed)), Colormap::BlueWhiteRed);
  EXPECT_THROW(parse_colormap("jet"), InvalidArgument);
}

}  // namespace
}  // namespace sculptor
