// `sculptor pipeline` end to end on a small virtual LUCY with CTs: CT -> segment -> register ->
// learn -> evaluate-model by one command, resumable, a broken case reported without stopping the
// batch; the learned model's held-out skull-fitting error compared with that of the model learned
// from the synthetic meshes directly (a consistency check: the CTs are rendered from the meshes).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/run_sculptor.hpp"
#include "support/test_support.hpp"

namespace sculptor {
namespace {
namespace fs = std::filesystem;

using test::read_json;

TEST(Pipeline, CtsToAModelAndItsReportByOneCommand) {
  const test::TempDir tmp("sculptor_pipeline");
  const fs::path lucy = tmp / "lucy", out = tmp / "out";
  const test::RunResult synth = test::run_sculptor(
      "synth population --quiet --subjects 6 --seed 11 --resolution coarse --jaw-open-fraction 0 "
      "--expression-fraction 0 --nonneutral-fraction 0 --ct --ct-voxel 0.8 -o " + lucy.string());
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  // The CTs only: the pipeline must segment them (the meshes stay as the truth, moved aside).
  for (int s = 0; s < 6; ++s)
    for (const char* st : {"pre", "post"}) {
      const fs::path d = lucy / fmt::format("subject_{:03d}", s) / st;
      for (const char* part : {"mandible", "maxilla", "face"}) fs::remove(d / (std::string(part) + ".ply"));
    }
  // A broken case: a CT that is not a volume.
  fs::create_directories(lucy / "broken" / "pre");
  std::ofstream(lucy / "broken" / "pre" / "ct.nii.gz") << "not a volume";
  // The template: a coarse LUCY subject folder (meshes + landmark_ids.json) of another population.
  const test::RunResult t = test::run_sculptor("synth population --quiet --subjects 1 --seed 900 --resolution coarse "
                                               "--jaw-open-fraction 0 -o " + (tmp / "templ").string());
  ASSERT_EQ(t.exit_code, 0) << t.output;
  const std::string cmd = "pipeline " + lucy.string() + " -o " + out.string() + " --template " +
                          (tmp / "templ" / "subject_000" / "pre").string() + " --stages paper --test 2";
  const test::RunResult r = test::run_sculptor(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json p = read_json(out / "pipeline.json");
  EXPECT_EQ(p["failed_scans"].get<int>(), 1);
  EXPECT_EQ(p["cases"]["broken"]["pre"]["status"], "failed");
  EXPECT_EQ(p["cases"]["broken"]["pre"]["stage"], "segment");
  EXPECT_EQ(p["cases"]["subject_003"]["post"]["source"], "ct");
  ASSERT_TRUE(fs::exists(out / "model.npz"));
  ASSERT_TRUE(fs::exists(out / "report" / "report.json"));
  const double via_ct = read_json(out / "report" / "report.json")["skull_fitting"]["post"]["sculptor_mean_mm"]["mean"];
  // The same evaluation of a model learned from the synthetic meshes themselves.
  ASSERT_EQ(test::run_sculptor("synth population --quiet --subjects 6 --seed 11 --resolution coarse --jaw-open-fraction 0 "
                               "--expression-fraction 0 --nonneutral-fraction 0 -o " + (tmp / "meshes").string()).exit_code, 0);
  ASSERT_EQ(test::run_sculptor("learn " + (tmp / "meshes").string() + " -o " + (tmp / "direct.npz").string()).exit_code, 0);
  ASSERT_EQ(test::run_sculptor("evaluate-model " + (tmp / "direct.npz").string() + " --data " + (tmp / "meshes").string() +
                               " --test 2 -o " + (tmp / "direct_report").string()).exit_code, 0);
  const double direct = read_json(tmp / "direct_report" / "report.json")["skull_fitting"]["post"]["sculptor_mean_mm"]["mean"];
  std::printf("held-out skull fitting (post, SCULPTOR): via CT -> segment -> register %.3f mm, from the meshes %.3f mm (x%.2f)\n",
              via_ct, direct, via_ct / direct);
  // Measured 0.854 vs 1.026 mm (x0.83; 6 subjects at 0.8 mm voxels, 2 held out). Bound: x1.25
  // (the margin covers the noise of two held-out subjects).
  EXPECT_LE(via_ct, 1.25 * direct);
  // Resumable: a rerun redoes nothing and finishes.
  const test::RunResult again = test::run_sculptor(cmd);
  ASSERT_EQ(again.exit_code, 0) << again.output;
  EXPECT_EQ(read_json(out / "pipeline.json")["cases"]["subject_000"]["pre"]["status"], "done before");
}

}  // namespace
}  // namespace sculptor
