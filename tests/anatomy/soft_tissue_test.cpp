#include "sculptor/anatomy/soft_tissue.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "sculptor/core/error.hpp"
#include "sculptor/core/triangle_bvh.hpp"

namespace sculptor::anatomy {
namespace {

namespace fs = std::filesystem;

fs::path norms_csv() {
  const char* env = std::getenv("SCULPTOR_DATA_DIR");
  const fs::path root = env ? fs::path(env) : fs::path("../shared/data");
  return root / "anatomy" / "soft_tissue_thickness.csv";
}

const Subject& mean_head() {
  static const Subject s = generate_subject(AnatomyParams{});
  return s;
}

TEST(SoftTissueNorms, ReadsTheT23RowsWithTheirShortCodes) {
  const fs::path csv = norms_csv();
  if (!fs::exists(csv)) GTEST_SKIP() << "no " << csv << " (../shared/data absent)";
  const auto rows = read_thickness_norms(csv);
  std::vector<std::string> codes;
  std::map<std::string, ThicknessNorm> t23;
  for (const auto& r : rows)
    if (r.source == "T23") {
      codes.push_back(r.code);
      t23[r.code] = r;
    }
  const std::vector<std::string> expected{"op", "v",  "g",  "n",   "mn",  "rhi", "ss",  "mp", "pr",
                                          "id", "sm", "pg", "gn",  "me",  "mso", "mio", "ac", "go",
                                          "zy", "sC", "iC", "sM2", "iM2", "mr",  "mmb"};
  EXPECT_EQ(codes, expected);
  EXPECT_EQ(t23["pg"].name, "pogonion (pg-pg')");
  EXPECT_DOUBLE_EQ(t23["pg"].mean_mm, 11.0);
  EXPECT_DOUBLE_EQ(t23["pg"].sd_mm, 2.5);
  EXPECT_EQ(t23["pg"].n, 17075);
  EXPECT_EQ(t23["ss"].n, 0);  // no n in the table
  EXPECT_DOUBLE_EQ(t23["sM2"].mean_mm, 26.0);
  EXPECT_EQ(t23["sM2"].sex, "pooled");
  // The female rows take the T23 code of their base name; the frontal eminence has none.
  std::map<std::string, std::string> female;
  for (const auto& r : rows)
    if (r.source != "T23") female[r.name] = r.code;
  EXPECT_EQ(female["labrale superius (prosthion)"], "pr");
  EXPECT_EQ(female["supramentale (B point)"], "sm");
  EXPECT_EQ(female["subnasale"], "ss");
  EXPECT_EQ(female["gonion L"], "go");
  EXPECT_EQ(female["frontal eminence R"], "");
  for (const auto& r : rows)
    if (r.name == "gonion L") {
      EXPECT_EQ(r.side, "left");
    }
  EXPECT_EQ(rows.size(), 25u + 9u + 11u);
}

void expect_format_error(const std::string& text, const std::string& needle) {
  const fs::path p = fs::temp_directory_path() / "sculptor_soft_tissue_bad.csv";
  {
    std::ofstream out(p);
    out << text;
  }
  try {
    read_thickness_norms(p);
    ADD_FAILURE() << "no error for: " << text;
  } catch (const FormatError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(p.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find(needle), std::string::npos) << msg;
  }
  fs::remove(p);
}

TEST(SoftTissueNorms, BadFilesNameTheFileAndLine) {
  const std::string header = "landmark,mean_mm,sd_mm,n,sex,source\n";
  expect_format_error("name,mean\n", "line 1: header");
  expect_format_error(header + "pogonion (pg-pg'),11.0,2.5,17075,pooled,T23\nmenton,7.x,2.5,,F,M22\n",
                      "line 3: field 'mean_mm' is '7.x'");
  expect_format_error(header + "menton,7.0,2.5,F,M22\n", "line 2: 5 fields");
  expect_format_error(header + "menton,7.0,-1,,F,M22\n", "line 2:");
  expect_format_error(header + "menton,7.0,1,1.5,F,M22\n", "line 2: field 'n'");
  expect_format_error("", "empty file");
  EXPECT_THROW(read_thickness_norms("/nonexistent/soft_tissue_thickness.csv"), IoError);
}

TEST(SoftTissueBonePoints, NineteenCodesOnTheBoneWithOutwardDirections) {
  const Subject& s = mean_head();
  const auto points = ttable_bone_points(s);
  std::set<std::string> codes;
  for (const auto& p : points) codes.insert(p.code);
  const std::set<std::string> expected{"n",  "ss", "mp", "pr",  "id",  "sm", "pg",
                                       "gn", "me", "mio", "ac", "go",  "zy", "sC",
                                       "iC", "sM2", "iM2", "mr", "mmb"};
  EXPECT_EQ(codes, expected);
  EXPECT_EQ(points.size(), 9u + 2u * 10u);
  const TriangleBvh mandible(s.mandible.V, s.mandible.F), maxilla(s.maxilla.V, s.maxilla.F);
  for (const auto& p : points) {
    EXPECT_NEAR(p.direction.norm(), 1.0, 1e-9) << p.label();
    if (!p.on_bone) {  // n: the subject's nasion (the cranium is not a mesh)
      EXPECT_EQ(p.code, "n");
      EXPECT_TRUE(p.position.isApprox(s.nasion)) << p.label();
      continue;
    }
    const TriangleBvh& bone = p.part == Part::Maxilla ? maxilla : mandible;
    // On the surface within 0.5 mm (measured <= 1e-14 mm: the points are projections).
    EXPECT_LT(bone.closest_point(p.position).distance, 0.5) << p.label();
    // Outward: 1 mm along the direction is outside the bone (crowns count as bone here).
    EXPECT_FALSE(bone.inside(p.position + 1.0 * p.direction)) << p.label();
    // The left/right sides are on their own side of the midline.
    if (p.side == Side::Left) {
      EXPECT_GT(p.position.x(), 5.0) << p.label();
    }
    if (p.side == Side::Right) {
      EXPECT_LT(p.position.x(), -5.0) << p.label();
    }
    if (p.side == Side::Midline) {
      EXPECT_NEAR(p.direction.x(), 0.0, 1e-12) << p.label();
    }
  }
}

TEST(SoftTissueThickness, PositiveFiniteAndSymmetricOnTheMeanHead) {
  const auto ms = soft_tissue_thickness(mean_head());
  std::map<std::string, double> left, right;
  std::map<std::string, Eigen::Vector3d> left_pos, right_pos;
  for (const auto& m : ms) {
    ASSERT_TRUE(std::isfinite(m.along_normal_mm) && std::isfinite(m.closest_mm)) << m.point.label();
    // Every point of the mean head reaches the skin along its direction except gonion, whose
    // line leaves through the face's open back edge (measured: no crossing, closest 15.0 mm).
    if (m.point.code != "go") {
      EXPECT_TRUE(m.hit) << m.point.label();
    }
    EXPECT_GT(m.along_normal_mm, 0.0) << m.point.label();
    EXPECT_GT(m.closest_mm, 0.0) << m.point.label();
    // The depth along a line is never shorter than the distance to the closest skin point.
    EXPECT_GE(m.along_normal_mm, m.closest_mm - 1e-9) << m.point.label();
    // Measured on the mean head: 6.0 (n) .. 23.0 mm (sM2) along the normal.
    EXPECT_GT(m.along_normal_mm, 4.0) << m.point.label();
    EXPECT_LT(m.along_normal_mm, 30.0) << m.point.label();
    if (m.point.side == Side::Left) {
      left[m.point.code] = m.along_normal_mm;
      left_pos[m.point.code] = m.point.position;
    }
    if (m.point.side == Side::Right) {
      right[m.point.code] = m.along_normal_mm;
      right_pos[m.point.code] = m.point.position;
    }
  }
  ASSERT_EQ(left.size(), 10u);
  for (const auto& [code, l] : left) {
    ASSERT_TRUE(right.count(code)) << code;
    // Positions mirror (measured <= 0.015 mm, sM2; margin to 0.1 mm); the
    // interpolated normals do not (the grids' diagonals are not mirrored): measured |L - R| up
    // to 1.14 mm (sC), margin to 1.5 mm.
    Eigen::Vector3d mirrored = right_pos[code];
    mirrored.x() = -mirrored.x();
    EXPECT_LT((left_pos[code] - mirrored).norm(), 0.1) << code;
    EXPECT_NEAR(l, right[code], 1.5) << code;
  }
}

TEST(SoftTissueBonePoints, MissingLandmarkIsNamed) {
  Subject s = mean_head();
  std::erase_if(s.skeletal, [](const VertexLandmark& l) { return l.name == "gonion_left"; });
  try {
    ttable_bone_points(s);
    ADD_FAILURE() << "no error";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("gonion_left"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace sculptor::anatomy
