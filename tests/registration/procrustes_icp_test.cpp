#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>
#include <type_traits>

#include "sculptor/core/error.hpp"
#include "sculptor/core/geometry.hpp"
#include "sculptor/core/primitives.hpp"
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/registration/correspondences.hpp"
#include "sculptor/registration/embedded_deformation.hpp"
#include "sculptor/registration/icp.hpp"
#include "sculptor/registration/landmarks.hpp"
#include "sculptor/registration/laplacian_registration.hpp"
#include "sculptor/registration/procrustes.hpp"

namespace sr = sculptor::registration;
using sculptor::TriMesh;

// Registration's Procrustes names are core's (tested in tests/core/rigid_test.cpp).
static_assert(std::is_same_v<sr::SimilarityTransform, sculptor::SimilarityTransform>);

namespace {

sr::SimilarityTransform known_transform(double scale) {
  sr::SimilarityTransform T;
  T.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  T.t = {12.5, -4.0, 30.0};
  T.s = scale;
  return T;
}

// An ellipsoid-like bumpy closed surface: asymmetric, so ICP has a unique answer.
TriMesh bumpy_sphere() {
  TriMesh m = sculptor::icosphere_mesh(4, 40.0);
  for (int i = 0; i < m.V.rows(); ++i) {
    const Eigen::Vector3d p = m.V.row(i).transpose();
    const double bump = 1.0 + 0.15 * std::sin(p.x() / 7.0) * std::cos(p.y() / 9.0) + 0.1 * p.z() / 40.0;
    m.V.row(i) = (p.cwiseProduct(Eigen::Vector3d(1.0, 0.8, 0.6)) * bump).transpose();
  }
  return m;
}

}  // namespace

TEST(Icp, RecoversSmallRigidMotion) {
  const TriMesh target = bumpy_sphere();
  sr::SimilarityTransform motion;
  motion.R = Eigen::AngleAxisd(0.08, Eigen::Vector3d(0.3, 1, -0.2).normalized()).toRotationMatrix();
  motion.t = {2.0, -1.5, 1.0};
  TriMesh source = target;
  source.V = motion.inverse().apply(target.V);
  const auto r = sr::icp(source, target);
  EXPECT_LE((r.transform.R - motion.R).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LE((r.transform.t - motion.t).norm(), 1e-3);
  EXPECT_LE(r.rms_mm, 1e-3);
  EXPECT_LT(r.iterations, 50);
}

TEST(Icp, PointToPointWithScale) {
  const TriMesh target = bumpy_sphere();
  auto motion = known_transform(1.05);
  motion.R = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()).toRotationMatrix();
  motion.t = {1.0, 0.5, -1.0};
  TriMesh source = target;
  source.V = motion.inverse().apply(target.V);
  const auto r = sr::icp(source, target, {.max_iterations = 100, .with_scale = true, .trim_fraction = 1.0});
  EXPECT_NEAR(r.transform.s, 1.05, 1e-3);
  EXPECT_LE(r.rms_mm, 0.05);
}

TEST(Landmarks, TransferFollowsTheTriangles) {
  const TriMesh m = bumpy_sphere();
  const Eigen::MatrixX3d picks = m.V.topRows(5) * 1.001;  // just off the surface
  const auto T = known_transform(1.2);
  const Eigen::MatrixX3d moved = sr::transfer_landmarks(m, T.apply(m.V), picks);
  const Eigen::MatrixX3d expected = T.apply(Eigen::MatrixX3d(m.V.topRows(5)));
  EXPECT_LE((moved - expected).cwiseAbs().maxCoeff(), 0.1);
  const auto loc = sr::vertex_location(m.F, 7);
  EXPECT_LE((sr::evaluate_locations(m.V, m.F, {loc}).row(0) - m.V.row(7)).norm(), 1e-12);
}

TEST(Geometry, ClosestPointOnTriangle) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  Eigen::Vector3d bary;
  EXPECT_LE((sculptor::closest_point_on_triangle({0.2, 0.2, 3}, a, b, c, bary) - Eigen::Vector3d(0.2, 0.2, 0)).norm(), 1e-15);
  EXPECT_NEAR(bary.sum(), 1.0, 1e-15);
  EXPECT_LE((sculptor::closest_point_on_triangle({2, -1, 0}, a, b, c, bary) - b).norm(), 1e-15);
  EXPECT_LE((sculptor::closest_point_on_triangle({1, 1, 0}, a, b, c, bary) - Eigen::Vector3d(0.5, 0.5, 0)).norm(), 1e-15);
}

TEST(Metrics, SurfaceDistanceOfAnOffsetSphere) {
  const TriMesh s = sculptor::icosphere_mesh(4, 30.0);
  const Eigen::VectorXd d = sculptor::surface_distances(s.V * (32.0 / 30.0), s);
  EXPECT_NEAR(sculptor::distance_stats(d).mean_mm, 2.0, 0.05);
}

TEST(Robustness, NonManifoldAndEmptyTargetsAreRejected) {
  const TriMesh templ = bumpy_sphere();
  TriMesh fin = templ;  // a third triangle on an existing edge
  fin.V.conservativeResize(fin.V.rows() + 1, 3);
  fin.V.row(fin.V.rows() - 1) << 0, 0, 100;
  fin.F.conservativeResize(fin.F.rows() + 1, 3);
  fin.F.row(fin.F.rows() - 1) << fin.F(0, 0), fin.F(0, 1), static_cast<int>(fin.V.rows() - 1);
  const sr::LandmarkPairs none;
  try {
    sr::register_embedded_deformation(templ, fin, none);
    FAIL() << "no exception";
  } catch (const sculptor::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("non-manifold"), std::string::npos) << e.what();
  }
  EXPECT_THROW(sr::register_laplacian(templ, TriMesh{}, none), sculptor::InvalidArgument);
  TriMesh nan_target = templ;
  nan_target.V(3, 1) = std::nan("");
  EXPECT_THROW(sr::register_embedded_deformation(templ, nan_target, none), sculptor::InvalidArgument);
  sr::EmbeddedDeformationOptions bad;
  bad.node_spacing_mm.clear();
  EXPECT_THROW(bad.validate(), sculptor::InvalidArgument);
  sr::LaplacianRegistrationOptions bad_face;
  bad_face.lambda_lap = -1;
  EXPECT_THROW(bad_face.validate(), sculptor::InvalidArgument);
}

TEST(Robustness, FarTargetGivesAClearError) {
  const TriMesh templ = bumpy_sphere();
  TriMesh far = templ;
  far.V.rowwise() += Eigen::RowVector3d(500, 0, 0);
  try {
    sr::register_embedded_deformation(templ, far, {});
    FAIL() << "no exception";
  } catch (const sculptor::NumericalError& e) {
    EXPECT_NE(std::string(e.what()).find("aligned"), std::string::npos) << e.what();
  }
}

TEST(RegionWeights, FactorInsideTheSpheres) {
  Eigen::MatrixX3d V(3, 3);
  V << 0, 0, 0, 10, 0, 0, 30, 0, 0;
  Eigen::MatrixX3d c(1, 3);
  c << 0, 0, 0;
  const Eigen::VectorXd w = sr::region_weights(V, c, 15.0);
  EXPECT_EQ(w(0), 50.0);
  EXPECT_EQ(w(1), 50.0);
  EXPECT_EQ(w(2), 1.0);
  EXPECT_THROW(sr::region_weights(V, c, -1.0), sculptor::InvalidArgument);
}
