// segment_ct on awkward volumes: flipped / prone axes, a crop through the mandible, empty and
// bone-free volumes. A small synthetic CT (1 x 1 x 1.5 mm) keeps this fast.
#include <gtest/gtest.h>

#include "sculptor/anatomy/anatomy.hpp"
#include "sculptor/anatomy/ct_synthesis.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/surface_distance.hpp"
#include "sculptor/volume/segment.hpp"
#include "sculptor/volume/validate.hpp"
#include "support/test_support.hpp"

namespace {

using namespace sculptor;
using sculptor::test::error_message;

const VolumeI16& small_ct() {
  static const VolumeI16 ct = [] {
    anatomy::AnatomyOptions ao;
    ao.resolution = anatomy::AnatomyResolution::coarse();
    const anatomy::Subject s = anatomy::generate_subject(anatomy::sample_params(21), ao);
    anatomy::CtSynthesisOptions o;
    o.spacing_mm = {1.0, 1.0, 1.5};
    o.dims = {190, 190, 0};
    o.samples = 2;
    return anatomy::synthesize_ct(anatomy::subject_ct_structures(s), o).hu;
  }();
  return ct;
}

// Same world geometry, voxels stored in reverse along the given axes.
VolumeI16 reversed(const VolumeI16& v, bool ri, bool rj, bool rk) {
  VolumeI16 r = v;
  const Eigen::Vector3d far = Eigen::Vector3d(ri ? v.dims.x() - 1 : 0, rj ? v.dims.y() - 1 : 0, rk ? v.dims.z() - 1 : 0);
  r.origin_mm = v.world(far.x(), far.y(), far.z());
  if (ri) r.direction.col(0) *= -1;
  if (rj) r.direction.col(1) *= -1;
  if (rk) r.direction.col(2) *= -1;
  for (int k = 0; k < v.dims.z(); ++k)
    for (int j = 0; j < v.dims.y(); ++j)
      for (int i = 0; i < v.dims.x(); ++i)
        r.at(ri ? v.dims.x() - 1 - i : i, rj ? v.dims.y() - 1 - j : j, rk ? v.dims.z() - 1 - k : k) = v.at(i, j, k);
  return r;
}

TEST(SegmentRobustness, ProneAndFlippedAxesGiveTheSameMeshes) {
  const volume::Segmentation a = volume::segment_ct(small_ct());
  ASSERT_GT(a.report.mandible_ml, 20.0);
  // Prone: the scan rotated 180 degrees about the body axis (i and j reversed, a rotation);
  // flipped: one axis reversed (a mirrored direction matrix).
  for (const auto& [ri, rj, rk] : {std::tuple{true, true, false}, std::tuple{false, false, true}}) {
    const volume::Segmentation b = volume::segment_ct(reversed(small_ct(), ri, rj, rk));
    SCOPED_TRACE(testing::Message() << ri << rj << rk);
    EXPECT_NEAR(b.report.mandible_ml, a.report.mandible_ml, 0.02 * a.report.mandible_ml);
    EXPECT_NEAR(b.report.maxilla_ml, a.report.maxilla_ml, 0.02 * a.report.maxilla_ml);
    EXPECT_LT(symmetric_surface_distance(a.mandible, b.mandible).mean_mm, 0.2);
    EXPECT_LT(symmetric_surface_distance(a.face, b.face).mean_mm, 0.2);
    EXPECT_EQ(volume::non_manifold_or_boundary_edges(b.mandible), 0);
  }
}

TEST(SegmentRobustness, CropThroughTheMandibleWarnsOrSplits) {
  const VolumeI16& full = small_ct();
  const volume::Segmentation a = volume::segment_ct(full);
  // Keep the slices above the lower teeth: the chin and the mandibular body are gone.
  VolumeI16 crop = full;
  const int k0 = static_cast<int>(0.3 * full.dims.z());
  crop.dims.z() = full.dims.z() - k0;
  crop.origin_mm = full.world(0, 0, k0);
  crop.voxels.assign(full.voxels.begin() + static_cast<std::ptrdiff_t>(full.index(0, 0, k0)), full.voxels.end());
  const volume::Segmentation b = volume::segment_ct(crop);
  EXPECT_LT(b.report.mandible_ml, a.report.mandible_ml);
  EXPECT_GT(b.face.num_faces(), 0);
  EXPECT_FALSE(b.report.seeds.empty());
}

TEST(SegmentRobustness, EmptyAndBoneFreeVolumesGiveClearErrors) {
  VolumeI16 empty;
  EXPECT_NE(error_message<InvalidArgument>([&] { volume::segment_ct(empty); }).find("empty volume"),
            std::string::npos);
  VolumeI16 air;
  air.dims = {40, 40, 30};
  air.voxels.assign(air.num_voxels(), -1000);
  EXPECT_NE(error_message<NumericalError>([&] { volume::segment_ct(air); }).find("constant"),
            std::string::npos);
  VolumeI16 soft = air;  // a ball of soft tissue, no bone
  for (int k = 0; k < 30; ++k)
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 40; ++i)
        if ((Eigen::Vector3d(i, j, k) - Eigen::Vector3d(20, 20, 15)).norm() < 12) soft.at(i, j, k) = 40;
  EXPECT_NE(error_message<NumericalError>([&] { volume::segment_ct(soft); }).find("no bone"),
            std::string::npos);
}

}  // namespace
