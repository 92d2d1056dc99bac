// Landmark files: bit-exact round trips, Slicer frames (LPS/RAS, old fcsv codes), CSV quoting,
// the 1-based iBUG .pts convention, and clear errors.
#include "sculptor/io/landmarks_io.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "support/test_support.hpp"

namespace sculptor::io {
namespace {
namespace fs = std::filesystem;

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// Names that a naive writer would break: commas, quotes, spaces, '#', UTF-8, empty.
LandmarkSet make_landmarks() {
  LandmarkSet l;
  l.names = {"nasion", "gonion, left", "say \"cheese\"", " padded ", "#hash", "Ñasion ü", ""};
  l.points.resize(static_cast<Eigen::Index>(l.names.size()), 3);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-120.0, 120.0);
  for (Eigen::Index i = 0; i < l.points.rows(); ++i) {
    for (int k = 0; k < 3; ++k) l.points(i, k) = u(rng);
  }
  l.points(0, 0) = -0.0;
  l.points(1, 1) = 1e-300;
  return l;
}

using sculptor::test::error_message;

TEST(LandmarksIo, EveryFormatRoundTripsBitExact) {
  test::TempDir dir("sculptor_landmarks");
  const LandmarkSet l = make_landmarks();
  for (const char* name : {"a.json", "a.mrk.json", "a.fcsv", "a.csv", "UPPER.CSV"}) {
    write_landmarks(dir / name, l);
    const LandmarkSet back = read_landmarks(dir / name);
    EXPECT_EQ(back.points, l.points) << name;
    EXPECT_TRUE(std::signbit(back.points(0, 0))) << name;
    if (std::string(name).find("fcsv") != std::string::npos) {
      // An empty label falls back to the id column, as Slicer shows it.
      EXPECT_EQ(back.names.back(), "vtkMRMLMarkupsFiducialNode_6");
      EXPECT_EQ(std::vector(back.names.begin(), back.names.end() - 1),
                std::vector(l.names.begin(), l.names.end() - 1));
    } else if (std::string(name).find("mrk") != std::string::npos) {
      EXPECT_EQ(back.names.back(), "7");  // likewise the control point id
    } else {
      EXPECT_EQ(back.names, l.names) << name;
    }
  }
}

TEST(LandmarksIo, SlicerFilesAreWrittenInLps) {
  test::TempDir dir("sculptor_landmarks");
  LandmarkSet l;
  l.names = {"p"};
  l.points.resize(1, 3);
  l.points << 1.0, 2.0, 3.0;  // left, up, out of the face
  write_landmarks(dir / "p.mrk.json", l);
  const auto j = nlohmann::json::parse(read_file_bytes(dir / "p.mrk.json"));
  EXPECT_NE(j["@schema"].get<std::string>().find("markups-schema-v1.0.3"), std::string::npos);
  const auto& m = j["markups"][0];
  EXPECT_EQ(m["type"], "Fiducial");
  EXPECT_EQ(m["coordinateSystem"], "LPS");
  EXPECT_EQ(m["coordinateUnits"], "mm");
  EXPECT_EQ(m["controlPoints"][0]["position"], nlohmann::json({1.0, -3.0, 2.0}));  // L, P, S
  EXPECT_EQ(m["controlPoints"][0]["positionStatus"], "defined");
  write_landmarks(dir / "p.fcsv", l);
  const std::string fcsv = read_file_bytes(dir / "p.fcsv");
  EXPECT_EQ(fcsv.rfind("# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n", 0),
            0u);
  EXPECT_NE(fcsv.find(",1,-3,2,"), std::string::npos) << fcsv;
}

TEST(LandmarksIo, ReadsRasAndOldFcsvCoordinateCodes) {
  test::TempDir dir("sculptor_landmarks");
  const Eigen::RowVector3d expected(1.0, 2.0, 3.0);  // model: R = -x, A = z, S = y
  write_text(dir / "r.mrk.json",
             R"({"@schema": "markups-schema-v1.0.0.json#", "markups": [{"type": "Fiducial",
                 "coordinateSystem": "RAS", "controlPoints": [
                   {"id": "1", "label": "a", "position": [-1.0, 3.0, 2.0]},
                   {"id": "2", "label": "b", "position": [0, 0, 0], "positionStatus": "undefined"}
                 ]}]})");
  LandmarkSet r = read_landmarks(dir / "r.mrk.json");
  ASSERT_EQ(r.points.rows(), 1);  // the undefined point has no position
  EXPECT_EQ(r.points.row(0), expected);
  EXPECT_EQ(r.names[0], "a");

  const std::string columns =
      "# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n";
  const std::string ras_row = "F_1,-1,3,2,0,0,0,1,1,1,0,\"label, quoted\",,\n";
  const std::string lps_row = "F_1,1,-3,2,0,0,0,1,1,1,0,plain,,\n";
  for (const auto& [header, row] : std::vector<std::pair<std::string, std::string>>{
           {"# CoordinateSystem = 0\n", ras_row},
           {"# CoordinateSystem = RAS\n", ras_row},
           {"", ras_row},  // before 4.11 there was no such line, and files were RAS
           {"# CoordinateSystem = 1\n", lps_row},
           {"# CoordinateSystem = LPS\n", lps_row}}) {
    write_text(dir / "f.fcsv", "# Markups fiducial file version = 4.10\n" + header + columns + row);
    const LandmarkSet f = read_landmarks(dir / "f.fcsv");
    ASSERT_EQ(f.points.rows(), 1) << header;
    EXPECT_EQ(f.points.row(0), expected) << header;
  }
  EXPECT_EQ(read_landmarks(dir / "f.fcsv").names[0], "plain");
  write_text(dir / "f.fcsv", "# CoordinateSystem = 0\n" + columns + ras_row);
  EXPECT_EQ(read_landmarks(dir / "f.fcsv").names[0], "label, quoted");
}

TEST(LandmarksIo, PlainJsonUnitsAndFrame) {
  test::TempDir dir("sculptor_landmarks");
  write_text(dir / "cm.json",
             R"({"units": "cm", "landmarks": [{"name": "n", "x": 1, "y": 2.5, "z": -3}]})");
  const LandmarkSet l = read_landmarks(dir / "cm.json");
  EXPECT_EQ(l.points.row(0), Eigen::RowVector3d(10.0, 25.0, -30.0));
  write_text(dir / "f.json", R"({"frame": "LPS", "landmarks": []})");
  EXPECT_NE(error_message([&] { read_landmarks(dir / "f.json"); }).find("expected \"model\""),
            std::string::npos);
  write_text(dir / "n.json", R"({"landmarks": [{"name": "n", "x": 1, "y": "2", "z": 3}]})");
  EXPECT_NE(error_message([&] { read_landmarks(dir / "n.json"); }).find("landmarks[0].y is \"2\""),
            std::string::npos);
}

// Error messages must not recurse into a deeply nested value (a stack overflow, not an error).
TEST(LandmarksIo, DeeplyNestedJsonIsAnErrorNotACrash) {
  test::TempDir dir("sculptor_landmarks");
  const std::string deep = std::string(200000, '[') + std::string(200000, ']');
  write_text(dir / "d.json", "{\"landmarks\": [" + deep + "]}");
  EXPECT_NE(
      error_message([&] { read_landmarks(dir / "d.json"); }).find("landmarks[0] is a JSON array"),
      std::string::npos);
  write_text(dir / "d.mrk.json",
             "{\"markups\": [{\"type\": \"Fiducial\", \"controlPoints\": [{\"position\": " + deep +
                 "}]}]}");
  EXPECT_THROW(read_landmarks(dir / "d.mrk.json"), FormatError);
}

TEST(LandmarksIo, CsvErrorsNameTheLine) {
  test::TempDir dir("sculptor_landmarks");
  write_text(dir / "a.csv", "name,x,y,z\nn,1,2,3\nm,1,nan,3\n");
  const std::string msg = error_message([&] { read_landmarks(dir / "a.csv"); });
  EXPECT_NE(msg.find("line 3: y is 'nan'"), std::string::npos) << msg;
  write_text(dir / "b.csv", "label,x,y,z\n");
  EXPECT_NE(error_message([&] { read_landmarks(dir / "b.csv"); }).find("expected 'name,x,y,z'"),
            std::string::npos);
  write_text(dir / "c.csv", "name,x,y,z\r\n\"open,1,2,3\r\n");
  EXPECT_NE(error_message([&] { read_landmarks(dir / "c.csv"); }).find("never closes"),
            std::string::npos);
}

TEST(LandmarksIo, WriteRejectsInconsistentSetsAndUnknownExtensions) {
  test::TempDir dir("sculptor_landmarks");
  LandmarkSet l = make_landmarks();
  l.names.pop_back();
  EXPECT_THROW(write_landmarks(dir / "x.json", l), InvalidArgument);
  l = make_landmarks();
  l.points(2, 1) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(write_landmarks(dir / "x.csv", l), InvalidArgument);
  EXPECT_FALSE(fs::exists(dir / "x.csv"));
  EXPECT_THROW(write_landmarks(dir / "x.txt", make_landmarks()), InvalidArgument);
  EXPECT_THROW(read_landmarks(dir / "missing.json"), IoError);
}

TEST(LandmarksIo, PtsIsOneBasedOnDisk) {
  test::TempDir dir("sculptor_landmarks");
  write_text(dir / "a.pts", "version: 1\nn_points:  3\n{\n1 1\n100.5 20.25\r\n  7 8  \n}\n");
  const Landmarks2D p = read_pts(dir / "a.pts");
  ASSERT_EQ(p.points.rows(), 3);
  EXPECT_EQ(p.points.row(0), Eigen::RowVector2d(0.0, 0.0));
  EXPECT_EQ(p.points.row(1), Eigen::RowVector2d(99.5, 19.25));

  // Pixel coordinates with few fraction bits survive the +-1 exactly; others to an ulp of ~1000.
  Landmarks2D q;
  q.points.resize(68, 2);
  std::mt19937 rng(5);
  for (Eigen::Index i = 0; i < 68; ++i)
    q.points.row(i) << (rng() % 4096) / 8.0, (rng() % 4096) / 4.0;
  write_pts(dir / "q.pts", q);
  EXPECT_EQ(read_pts(dir / "q.pts").points, q.points);
  std::uniform_real_distribution<double> u(0.0, 1000.0);
  for (Eigen::Index i = 0; i < 68; ++i) q.points.row(i) << u(rng), u(rng);
  write_pts(dir / "r.pts", q);
  const Landmarks2D r = read_pts(dir / "r.pts");
  for (Eigen::Index i = 0; i < 68; ++i) {
    EXPECT_NEAR(r.points(i, 0), q.points(i, 0), 1e-12);
    EXPECT_NEAR(r.points(i, 1), q.points(i, 1), 1e-12);
  }
  EXPECT_EQ(read_file_bytes(dir / "r.pts").rfind("version: 1\nn_points: 68\n{\n", 0), 0u);

  write_text(dir / "b.pts", "version: 1\nn_points: 3\n{\n1 1\n2 2\n}\n");
  EXPECT_NE(error_message([&] { read_pts(dir / "b.pts"); }).find("line 6: point 2"),
            std::string::npos);
  write_text(dir / "c.pts", "version: 1\nn_points: 99999999999\n{\n1 1\n}\n");
  EXPECT_NE(error_message([&] { read_pts(dir / "c.pts"); }).find("n_points is '99999999999'"),
            std::string::npos);
}

}  // namespace
}  // namespace sculptor::io
