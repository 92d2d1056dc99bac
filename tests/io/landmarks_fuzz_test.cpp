// Corrupted landmark files: for every format, hundreds of truncated, byte-flipped and edited
// variants of a valid file. Each must either throw sculptor::Error or give a valid set (one name
// per point, finite coordinates).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/landmarks_io.hpp"
#include "support/test_support.hpp"

namespace sculptor::io {
namespace {
namespace fs = std::filesystem;

using test::corrupt_variants;
using test::Edits;

// Runs `read_and_check` on every variant written as `name`; returns how many were exercised.
int fuzz(const std::vector<std::string>& variants, const std::string& name,
         const std::function<void(const fs::path&, const std::string&)>& read_and_check) {
  test::TempDir dir("sculptor_landmarks_fuzz");
  int exercised = 0, accepted = 0;
  for (std::size_t i = 0; i < variants.size(); ++i) {
    const fs::path sub = dir.path() / fmt::format("v{}", i);
    fs::create_directory(sub);
    const fs::path path = sub / name;  // the name carries the (compound) extension
    std::ofstream(path, std::ios::binary) << variants[i];
    const std::string what =
        fmt::format("variant {} of {} ({} bytes)", i, name, variants[i].size());
    try {
      read_and_check(path, what);
      ++accepted;
    } catch (const Error&) {
      // A clear rejection is a pass.
    } catch (const std::exception& e) {
      ADD_FAILURE() << what << " threw a non-sculptor exception: " << e.what();
    }
    ++exercised;
    fs::remove_all(sub);
  }
  EXPECT_GT(accepted, 0) << "no variant was accepted; the base file itself may be unreadable";
  std::cout << name << ": " << exercised << " variants, " << accepted << " read as valid, "
            << exercised - accepted << " rejected with sculptor::Error\n";
  return exercised;
}

void check_set(const fs::path& path, const std::string& what) {
  const LandmarkSet l = read_landmarks(path);
  ASSERT_EQ(l.names.size(), static_cast<std::size_t>(l.points.rows())) << what;
  ASSERT_TRUE(l.points.allFinite()) << what;
}

LandmarkSet make_landmarks() {
  LandmarkSet l;
  l.names = {"nasion", "pogonion", "gonion, left", "gonion \"right\"", "menton", "sella"};
  l.points.resize(6, 3);
  l.points << 0.5, 40.25, 95.125, 0.0, -60.5, 90.0, 48.0, -40.0, 10.0, -48.0, -40.0, 10.0, 0.0,
      -70.0, 80.0, 0.0, 20.0, 0.0;
  return l;
}

std::string written(const std::string& name) {
  test::TempDir dir("sculptor_landmarks_fuzz");
  write_landmarks(dir.path() / name, make_landmarks());
  return read_file_bytes(dir.path() / name);
}

const Edits kTextEdits = {{"0", "nan"}, {"0", "inf"},   {"0", "1e999"}, {"0", "-"},
                          {"5", "5e"},  {"\n", "\r\n"}, {"\n", ""},     {"\"", ""},
                          {",", ",,"},  {",", ""},      {"-", "--"},    {".", ".."}};
const Edits kJsonEdits = {{"[", "{"},
                          {"]", ""},
                          {"{", "["},
                          {"\"", "'"},
                          {": ", ": null, \"q\": "},
                          {"0.5", "\"0.5\""},
                          {"0.5", "NaN"},
                          {"0.5", "1e400"},
                          {"0.5", "true"},
                          {"\"name\"", "\"nam\""},
                          {"\"mm\"", "\"km\""},
                          {"\"mm\"", "5"},
                          {"}", "}}"},
                          {",", ""}};

Edits operator+(Edits a, const Edits& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

TEST(LandmarksFuzz, PlainJson) {
  const Edits edits = kTextEdits + kJsonEdits +
                      Edits{{"\"landmarks\"", "\"landmark\""},
                            {"\"model\"", "\"RAS\""},
                            {"\"x\"", "\"X\""},
                            {"\"landmarks\": [", "\"landmarks\": [5, "},
                            {"\"units\": \"mm\"", "\"units\": \"m\""}};
  const auto variants = corrupt_variants(written("a.json"), edits, 11);
  EXPECT_GE(fuzz(variants, "a.json", check_set), 200);
}

TEST(LandmarksFuzz, SlicerMarkupsJson) {
  const Edits edits = kTextEdits + kJsonEdits +
                      Edits{{"\"LPS\"", "\"RAS\""},
                            {"\"LPS\"", "\"XYZ\""},
                            {"\"LPS\"", "7"},
                            {"\"Fiducial\"", "\"Line\""},
                            {"\"position\": [", "\"position\": [1, "},
                            {"\"position\": [", "\"position\": \"x\", \"q\": ["},
                            {"\"defined\"", "\"undefined\""},
                            {"\"defined\"", "\"bogus\""},
                            {"\"mm\"", "\"um\""},
                            {"\"mm\"", "{\"code\": 5}"},
                            {"markups-schema", "other-schema"},
                            {"\"controlPoints\": [", "\"controlPoints\": [5, "},
                            {"\"markups\": [", "\"markups\": [7, "},
                            {"\"label\": ", "\"label\": 5, \"x\": "}};
  const auto variants = corrupt_variants(written("a.mrk.json"), edits, 12);
  EXPECT_GE(fuzz(variants, "a.mrk.json", check_set), 200);
}

TEST(LandmarksFuzz, SlicerFcsv) {
  const Edits edits = kTextEdits + Edits{{"CoordinateSystem = LPS", "CoordinateSystem = 7"},
                                         {"CoordinateSystem = LPS", "CoordinateSystem = 0"},
                                         {"CoordinateSystem = LPS", "CoordinateSystem"},
                                         {"# columns = id,x,y,z", "# columns = id,q,y,z"},
                                         {"# columns = id,x,y,z", "# columns = "},
                                         {"label", "x"},
                                         {"vtkMRML", "#vtk"},
                                         {"vtkMRML", "\"vtk"},
                                         {"# Markups", "Markups"},
                                         {",0,0,0,1,", ","}};
  const auto variants = corrupt_variants(written("a.fcsv"), edits, 13);
  EXPECT_GE(fuzz(variants, "a.fcsv", check_set), 200);
}

TEST(LandmarksFuzz, Csv) {
  const Edits edits =
      kTextEdits + Edits{{"name,x,y,z", "name,x,y"}, {"name,x,y,z", "NAME , X,Y ,z"},
                         {"name,x,y,z\n", ""},       {",", ";"},
                         {"\"gonion", "gonion"},     {"\"\"", "\""},
                         {"nasion,", "\"nasion\" ,"}};
  const auto variants = corrupt_variants(written("a.csv"), edits, 14);
  EXPECT_GE(fuzz(variants, "a.csv", check_set), 200);
}

TEST(LandmarksFuzz, IbugPts) {
  Landmarks2D pts;
  pts.points.resize(7, 2);
  pts.points << 10, 20, 30.5, 40.25, 50, 60, 70, 80, 90, 100, 110, 120, 130, 140;
  test::TempDir dir("sculptor_landmarks_fuzz");
  write_pts(dir.path() / "a.pts", pts);
  const std::string base = read_file_bytes(dir.path() / "a.pts");
  const Edits edits = kTextEdits + Edits{{"n_points: 7", "n_points: 99999999999"},
                                         {"n_points: 7", "n_points: -1"},
                                         {"n_points: 7", "n_points: 8"},
                                         {"n_points: 7", "n_points: 6"},
                                         {"n_points: 7", "n_points: 0"},
                                         {"n_points: 7", "n_points: x"},
                                         {"n_points: 7", "n_points 7"},
                                         {"{", ""},
                                         {"}", ""},
                                         {"version: 1", "version: 2"},
                                         {"version: 1\n", ""},
                                         {" ", "  "},
                                         {" ", " nan "},
                                         {"\n", "\n\n"}};
  const auto variants = corrupt_variants(base, edits, 15);
  EXPECT_GE(fuzz(variants, "a.pts",
                 [](const fs::path& path, const std::string& what) {
                   const Landmarks2D l = read_pts(path);
                   ASSERT_TRUE(l.points.allFinite()) << what;
                 }),
            200);
}

}  // namespace
}  // namespace sculptor::io
