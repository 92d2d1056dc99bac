// `sculptor register --shape-prior` on a small synthetic case: a coarse model learned from
// generator seeds 1..16 (`learn synthetic:16:coarse:1`) as the template, a coarse subject of
// another seed (100, not in the model) as the scan, in the generator's own topology so that the
// report's per-vertex error is known. The prior must run, write finite output and beat the
// same registration without it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/run_sculptor.hpp"
#include "sculptor/io/mesh_io.hpp"
#include "support/test_support.hpp"

namespace sculptor {
namespace {

namespace fs = std::filesystem;

using test::read_json;

TEST(RegisterShapePrior, SmallModelPriorRunsAndBeatsNoPrior) {
  const test::TempDir tmp("sculptor_reg_prior");
  const fs::path model = tmp / "small.npz", pop = tmp / "scan";
  const test::RunResult learned = test::run_sculptor(
      "learn synthetic:16:coarse:1 --shape 12 --trait 4 --textures none --texture-size 32 --appearance 2 -o " + model.string());
  ASSERT_EQ(learned.exit_code, 0) << learned.output;
  const test::RunResult synth = test::run_sculptor(
      "synth population --quiet --subjects 1 --seed 100 --resolution coarse --jaw-open-fraction 0 -o " +
      pop.string());
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  const fs::path scan = pop / "subject_000" / "pre";
  const std::string common = "register --template " + model.string() + " --target " +
                             (scan / "mandible.ply").string() + " --landmarks-target " +
                             (scan / "landmarks.mrk.json").string() +
                             " --part mandible --stages paper --threads 2";
  const test::RunResult plain =
      test::run_sculptor(common + " -o " + (tmp / "plain.ply").string() + " --report " + (tmp / "plain.json").string());
  ASSERT_EQ(plain.exit_code, 0) << plain.output;
  const test::RunResult prior = test::run_sculptor(common + " --shape-prior -o " + (tmp / "prior.ply").string() +
                                                   " --report " + (tmp / "prior.json").string());
  ASSERT_EQ(prior.exit_code, 0) << prior.output;

  const TriMesh out = io::read_mesh(tmp / "prior.ply");
  EXPECT_TRUE(out.V.allFinite());
  const nlohmann::json a = read_json(tmp / "plain.json"), b = read_json(tmp / "prior.json");
  ASSERT_TRUE(b.contains("shape_prior")) << b.dump();
  EXPECT_EQ(b["shape_prior"]["components"].get<int>(), 16);  // 12 shape + 4 trait columns
  const double err_plain = a["same_topology_vertex_error"]["mean_mm"].get<double>();
  const double err_prior = b["same_topology_vertex_error"]["mean_mm"].get<double>();
  EXPECT_TRUE(std::isfinite(err_prior));
  // Measured 2026-12-14 (coarse, seed 100 pre, --stages paper): vertex error 0.475 mm without
  // the prior, 0.097 mm with it (surface 0.138 / 0.032 mm). Tolerances: the prior at least
  // halves the error and stays under 0.15 mm; its surface under 0.06 mm.
  EXPECT_LT(err_prior, 0.5 * err_plain) << "without prior " << err_plain << " mm, with " << err_prior << " mm";
  EXPECT_LT(err_prior, 0.15);
  EXPECT_LT(b["surface_distance"]["mean_mm"].get<double>(), 0.06);
  EXPECT_EQ(b["flipped_triangles"].get<int>(), 0);
  EXPECT_EQ(b["degenerate_triangles"].get<int>(), 0);
}

}  // namespace
}  // namespace sculptor
