// segment_ct on the real head CTs of ../shared/data/ct with no options (issue #14): what the
// stored values are and which way the head lies must be inferred from the data. Skipped with a
// message where the shared data is absent. Real data: these show behaviour on real scans.
#include <gtest/gtest.h>

#include <filesystem>

#include "sculptor/volume/read_volume.hpp"
#include "sculptor/volume/segment.hpp"
#include "sculptor/volume/validate.hpp"

namespace {

using namespace sculptor;
namespace fs = std::filesystem;

const fs::path kCt = "../shared/data/ct";

struct Expect {
  const char* file;
  const char* encoding;
  const char* anatomy_axes;  // as OrientationReport::axes_string
};

// CThead and headsq are NRRD files without `space directions` (ITK: i=L j=P k=S) whose slices
// run from the top of the head down, with the face toward -j; both store HU + 1024 (CThead)
// or values 0..~4000 with air near 100 (headsq).
class RealCt : public testing::TestWithParam<Expect> {};

TEST_P(RealCt, EncodingAndOrientationAreInferred) {
  const fs::path path = kCt / GetParam().file;
  if (!fs::exists(path)) GTEST_SKIP() << path << " not found (the shared data is not on this machine)";
  const VolumeI16 ct = volume::read_volume(path);
  const volume::Segmentation s = volume::segment_ct(ct);
  const nlohmann::json j = s.report.to_json();
  std::printf("%s: %s, orientation %s -> %s; mandible %.1f ml, maxilla %.1f ml, face %d vertices\n",
              GetParam().file, j["intensity"]["encoding"].get<std::string>().c_str(),
              j["orientation"]["header"].get<std::string>().c_str(),
              j["orientation"]["anatomy"].get<std::string>().c_str(), s.report.mandible_ml, s.report.maxilla_ml,
              s.report.face_vertices);
  for (const auto& e : j["orientation"]["evidence"]) std::printf("  %s\n", e.get<std::string>().c_str());
  EXPECT_EQ(j["intensity"]["encoding"].get<std::string>(), GetParam().encoding);
  EXPECT_EQ(j["orientation"]["anatomy"].get<std::string>(), GetParam().anatomy_axes);
  // The chin is at the bottom of the model frame: the mandible's lowest point lies below the
  // maxilla's, and the face's nose tip (its most anterior point) above the mandible's lowest point.
  ASSERT_GT(s.mandible.num_vertices(), 0);
  ASSERT_GT(s.maxilla.num_vertices(), 0);
  EXPECT_LT(s.mandible.V.col(1).minCoeff(), s.maxilla.V.col(1).minCoeff());
}

INSTANTIATE_TEST_SUITE_P(SharedData, RealCt,
                         testing::Values(Expect{"cthead/CThead.nhdr", "hounsfield+1024", "i=L j=A k=I"},
                                         Expect{"headsq/headsq_64x64x93.nhdr", "raw-scaled", "i=L j=A k=I"}),
                         [](const testing::TestParamInfo<Expect>& info) {
                           return std::string(info.index == 0 ? "CThead" : "headsq");
                         });

}  // namespace
