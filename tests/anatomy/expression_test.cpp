// Expression scans: the face moves where the expression says, the bones do not.
#include <gtest/gtest.h>

#include "sculptor/anatomy/expression.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"

namespace sa = sculptor::anatomy;

namespace {
const sa::Subject& neutral() {
  static const sa::Subject s = sa::generate_subject({}, {sa::AnatomyResolution::coarse(), 0, {}});
  return s;
}
Eigen::Vector3d facial(const sa::Subject& s, const std::string& name) {
  for (const auto& l : s.facial)
    if (l.name == name) return sa::landmark_position(s, l);
  ADD_FAILURE() << name;
  return Eigen::Vector3d::Zero();
}
}  // namespace

TEST(Expression, NeutralIsTheIdentityAndBonesNeverMove) {
  const sa::Subject e0 = sa::express_face(neutral(), {});
  EXPECT_EQ((e0.face.V - neutral().face.V).cwiseAbs().maxCoeff(), 0.0);
  const sa::Subject e = sa::express_face(neutral(), {1.0, 1.0, 1.0});
  EXPECT_EQ((e.mandible.V - neutral().mandible.V).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((e.maxilla.V - neutral().maxilla.V).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(e.face.F, neutral().face.F);
  // Bounded: no vertex moves more than 8 mm, and the far forehead/neck stay.
  double most = 0;  // a loop: rowwise().norm() trips GCC 12's AVX-512 -Wuninitialized
  for (Eigen::Index v = 0; v < e.face.V.rows(); ++v)
    most = std::max(most, (e.face.V.row(v) - neutral().face.V.row(v)).norm());
  EXPECT_LT(most, 8.0);
  EXPECT_GT(most, 3.0);
}

TEST(Expression, SmileRaisesTheCornersPuckerPushesTheLipsBrowsGoUp) {
  const sa::Subject& n = neutral();
  const sa::Subject smile = sa::express_face(n, {.smile = 1.0});
  for (const char* c : {"cheilion_left", "cheilion_right"}) {
    const Eigen::Vector3d d = facial(smile, c) - facial(n, c);
    EXPECT_GT(d.y(), 3.0) << c;  // up
    EXPECT_GT(std::abs(d.x()), 1.5) << c;  // out
  }
  EXPECT_GT(facial(smile, "cheilion_left").x() - facial(smile, "cheilion_right").x(),
            facial(n, "cheilion_left").x() - facial(n, "cheilion_right").x() + 3.0);
  const sa::Subject pucker = sa::express_face(n, {.lip_pucker = 1.0});
  EXPECT_GT(facial(pucker, "labrale_superius").z() - facial(n, "labrale_superius").z(), 3.5);
  EXPECT_GT(facial(pucker, "labrale_inferius").z() - facial(n, "labrale_inferius").z(), 3.5);
  EXPECT_LT(facial(pucker, "cheilion_left").x() - facial(pucker, "cheilion_right").x(),
            facial(n, "cheilion_left").x() - facial(n, "cheilion_right").x() - 4.0);
  const sa::Subject brow = sa::express_face(n, {.brow_raise = 1.0});
  // The lids (canthi) stay within 1 mm; the skin 14 mm above them rises > 3 mm.
  for (const char* c : {"exocanthion_left", "endocanthion_right"})
    EXPECT_LT((facial(brow, c) - facial(n, c)).norm(), 1.0) << c;
  double rise = 0;
  const Eigen::Vector3d above = facial(n, "endocanthion_left") + Eigen::Vector3d(4, 14, 0);
  int best = 0;
  for (int v = 0; v < n.face.num_vertices(); ++v)
    if ((Eigen::Vector3d(n.face.V.row(v)) - above).norm() < (Eigen::Vector3d(n.face.V.row(best)) - above).norm()) best = v;
  rise = brow.face.V(best, 1) - n.face.V(best, 1);
  EXPECT_GT(rise, 3.0);
}

TEST(Expression, NoTriangleFlips) {
  const sa::Subject& n = neutral();
  std::vector<sa::FaceExpression> all{{1.0, 0.0, 1.0}, {0.0, 1.0, 1.0}};
  for (std::uint64_t seed = 1; seed <= 4; ++seed) all.push_back(sa::sample_expression(seed));
  for (size_t seed = 0; seed < all.size(); ++seed) {
    const sa::Subject e = sa::express_face(n, all[seed]);
    const Eigen::MatrixX3d N0 = sculptor::per_face_normals(n.face.V, n.face.F);
    const Eigen::MatrixX3d N1 = sculptor::per_face_normals(e.face.V, e.face.F);
    int flips = 0;
    for (Eigen::Index f = 0; f < N0.rows(); ++f) flips += N0.row(f).dot(N1.row(f)) < 0.0;
    EXPECT_EQ(flips, 0) << seed;
  }
}

TEST(Expression, SamplingIsDeterministicWithOneDominantExpression) {
  int with = 0;
  for (std::uint64_t seed = 1; seed <= 400; ++seed) {
    const sa::FaceExpression a = sa::sample_expression(seed), b = sa::sample_expression(seed);
    EXPECT_EQ(a.to_json(), b.to_json());
    const double m = std::max({a.smile, a.lip_pucker, a.brow_raise});
    EXPECT_GE(m, 0.4);
    with += sa::has_expression_scan(seed, 0.15);
  }
  EXPECT_NEAR(with / 400.0, 0.15, 0.05);
}

TEST(Expression, BadValuesAreRefusedByName) {
  EXPECT_THROW(sa::express_face(neutral(), {.smile = 1.5}), sculptor::InvalidArgument);
  try {
    sa::FaceExpression::from_json({{"smile", "wide"}});
    FAIL();
  } catch (const sculptor::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("expression.smile"), std::string::npos);
  }
  EXPECT_THROW(sa::FaceExpression::from_json({{"brow_raise", -0.1}}), sculptor::InvalidArgument);
  EXPECT_EQ(sa::FaceExpression::from_json({{"smile", 0.5}}).smile, 0.5);
}
