// `sculptor assets` end to end (an offline install, `--model official` after it) and the
// habits: --version, bash completion, --json on stdout, requests refused before writing, the
// progress display.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>

#include "../../cli/progress_bar.hpp"
#include "cli/run_sculptor.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/model/model_io.hpp"
#include "sculptor/model/random_model.hpp"

namespace sculptor {
namespace {
namespace fs = std::filesystem;

// stdout only (logs go to stderr).
std::string run_stdout(const std::string& args, int* exit_code = nullptr, const std::string& env = "") {
  const test::RunResult r = test::run_sculptor(args, env, /*with_stderr=*/false);
  if (exit_code) *exit_code = r.exit_code;
  return r.output;
}

class Habits : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / fmt::format("sculptor_habits_{}", getpid());
    fs::create_directories(dir_);
    RandomModelOptions o;
    o.mandible_rows = 6, o.mandible_cols = 7, o.maxilla_rows = 7, o.maxilla_cols = 8;
    o.face_rows = 8, o.face_cols = 9, o.num_shape = 4, o.num_trait = 2;
    save_model(dir_ / "model.npz", make_random_model(o));
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static std::string path(const std::string& name) { return (dir_ / name).string(); }
  // Runs with the cache in the test's folder, never the user's.
  static std::string env() { return fmt::format("SCULPTOR_CACHE_DIR={} ", path("cache")); }
  static test::RunResult run(const std::string& args) { return test::run_sculptor(args); }
  static fs::path dir_;
};
fs::path Habits::dir_;

test::RunResult run_env(const std::string& env, const std::string& args) { return test::run_sculptor(args, env); }

TEST_F(Habits, VersionNamesTheBuildAndTheLibraries) {
  const test::RunResult r = run("--version");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("sculptor 0."), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("git "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("build"), std::string::npos) << r.output;
  for (const char* lib : {"Eigen", "ITK", "VTK", "CLI11", "fmt", "spdlog", "tinygltf", "libzip",
                          "OpenSSL", "libcurl"})
    EXPECT_NE(r.output.find(lib), std::string::npos) << lib << "\n" << r.output;
}

TEST_F(Habits, BashCompletionCompletesSubcommandsAndOptions) {
  const std::string script = path("completion.bash");
  int rc = -1;
  std::ofstream(script) << run_stdout("completion bash", &rc);
  ASSERT_EQ(rc, 0);
  auto complete = [&](const std::string& words, int cword) {
    const std::string cmd = fmt::format(
        "bash -c 'source {}; COMP_WORDS=({}); COMP_CWORD={}; _sculptor; echo "
        "\"${{COMPREPLY[@]}}\"' 2>&1",
        script, words, cword);
    std::string out;
    FILE* p = popen(cmd.c_str(), "r");
    std::array<char, 4096> buf{};
    std::size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
    pclose(p);
    return out;
  };
  EXPECT_NE(complete("sculptor synth po", 2).find("population"), std::string::npos);
  EXPECT_NE(complete("sculptor ass", 1).find("assets"), std::string::npos);
  const std::string opts = complete("sculptor synth population --sub", 3);
  EXPECT_NE(opts.find("--subjects"), std::string::npos) << opts;
  EXPECT_NE(complete("sculptor assets fetch --fr", 3).find("--from"), std::string::npos);
  EXPECT_EQ(complete("sculptor generate --sub", 2).find("--subjects"),
            std::string::npos);  // not generate's
}

TEST_F(Habits, ModelOfficialBeforeInstallSaysHowToFetchIt) {
  const test::RunResult r = run_env(env(), "info official");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("sculptor assets fetch official"), std::string::npos) << r.output;
}

TEST_F(Habits, OfficialModelInstalledFromAFileIsUsedByModelOfficial) {
  const std::string npy = path("paradict.npy");
  const std::string make =
      fmt::format("{} {}/tests/reference/make_official_model.py {} --size small > /dev/null 2>&1",
                  SCULPTOR_PYTHON, SCULPTOR_SOURCE_DIR, npy);
  if (std::system(make.c_str()) != 0 || !fs::exists(npy))
    GTEST_SKIP() << "no numpy in " << SCULPTOR_PYTHON;
  // The fixture is not the release: its checksum is refused, and accepted when given.
  test::RunResult r = run_env(env(), "assets fetch official --from " + npy);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("SHA-256"), std::string::npos) << r.output;
  const std::string sha = sha256_of_file(npy);
  r = run_env(env(), fmt::format("assets fetch official --from {} --sha256 {}", npy, sha));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const fs::path installed = dir_ / "cache" / "assets" / "official" / "paradict.npy";
  EXPECT_TRUE(fs::is_regular_file(installed));
  // Also through a URL (libcurl's file://): already installed, then --force.
  r = run_env(env(), fmt::format("assets fetch official --url file://{} --sha256 {} --force --json",
                                 npy, sha));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  int rc = -1;
  const std::string out = run_stdout("info official --json", &rc, env());
  ASSERT_EQ(rc, 0) << out;
  const nlohmann::json j = nlohmann::json::parse(out);
  EXPECT_EQ(j["file"].get<std::string>(), installed.string());
  EXPECT_GT(j["n_vertices"].get<int>(), 0) << out;
  r = run_env(env(),
              fmt::format("generate --model official --count 2 -o {}", path("official_heads")));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::is_directory(dir_ / "official_heads" / "head_001"));
  r = run_env(env(), "assets list --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("\"installed\": true"), std::string::npos) << r.output;
}

TEST_F(Habits, GenerateRefusesACountTheDiskCannotHold) {
  const test::RunResult r = run(
      fmt::format("generate --model {} --count 100000000 -o {}", path("model.npz"), path("huge")));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("free"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("would fit"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "huge" / "head_000"));  // refused before any head was written
  EXPECT_FALSE(fs::exists(dir_ / "huge" / ".size_probe"));
}

TEST_F(Habits, SynthPopulationRefusesACountTheDiskCannotHold) {
  const test::RunResult r = run(
      fmt::format("synth population --subjects 100000000 --resolution coarse -o {}", path("lucy")));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("synth population: 99999999 more subjects"), std::string::npos)
      << r.output;
  EXPECT_FALSE(fs::exists(dir_ / "lucy" / "subject_001"));
}

TEST_F(Habits, GenerateInChunksGivesTheSameHeadsAsBefore) {
  // 70 heads cross one chunk boundary (64); head 66 must match a run that asks for 67.
  ASSERT_EQ(run(fmt::format("generate --model {} --count 70 --seed 5 -o {} -q", path("model.npz"),
                            path("g70")))
                .exit_code,
            0);
  ASSERT_EQ(run(fmt::format("generate --model {} --count 67 --seed 5 -o {} -q", path("model.npz"),
                            path("g67")))
                .exit_code,
            0);
  EXPECT_EQ(read_file_bytes(dir_ / "g70" / "head_066" / "params.json"),
            read_file_bytes(dir_ / "g67" / "head_066" / "params.json"));
  EXPECT_TRUE(fs::exists(dir_ / "g70" / "head_069" / "face.ply"));
}

TEST_F(Habits, JsonOnStdoutIsParseable) {
  ASSERT_EQ(
      run(fmt::format("generate --model {} --seed 3 -o {} -q", path("model.npz"), path("fitme")))
          .exit_code,
      0);
  int rc = -1;
  const std::string out =
      run_stdout(fmt::format("fit {} --model {} -o {} --json", path("fitme/head_000"),
                             path("model.npz"), path("fit_params.json")),
                 &rc);
  ASSERT_EQ(rc, 0) << out;
  const nlohmann::json j = nlohmann::json::parse(out);
  EXPECT_TRUE(j.contains("params") && j.contains("report")) << out;
  EXPECT_TRUE(j["params"].contains("shape"));
}

TEST_F(Habits, QuietPrintsNothing) {
  const test::RunResult r = run(
      fmt::format("generate --model {} --count 3 -o {} --quiet", path("model.npz"), path("quiet")));
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.output, "");
}

std::string drawn(bool tty, const std::function<void(cli::ProgressBar&)>& f) {
  char* buf = nullptr;
  std::size_t size = 0;
  FILE* mem = open_memstream(&buf, &size);
  {
    cli::ProgressBar bar(mem, tty, std::chrono::milliseconds(0));
    f(bar);
  }
  std::fclose(mem);
  std::string s(buf, size);
  std::free(buf);
  return s;
}

TEST(ProgressBar, DrawsABarOnATerminalAndLinesOtherwise) {
  auto work = [](cli::ProgressBar& bar) {
    bar.begin("generate", 4);
    bar.update(1);
    bar.end();
  };
  const std::string tty = drawn(true, work);
  EXPECT_NE(tty.find("\r\033[Kgenerate ["), std::string::npos) << tty;
  EXPECT_NE(tty.find("1/4  25% ETA"), std::string::npos) << tty;
  EXPECT_NE(tty.find("in "), std::string::npos) << tty;  // the final line says how long it took
  EXPECT_EQ(tty.back(), '\n');
  const std::string lines = drawn(false, work);
  EXPECT_EQ(lines.find('\r'), std::string::npos) << lines;
  EXPECT_EQ(lines.find("\033"), std::string::npos) << lines;
  EXPECT_NE(lines.find("generate: 1/4  25% ETA"), std::string::npos) << lines;
  // Plain lines at most every 10 s: 1000 quick updates give the first line and the last.
  const std::string many = drawn(false, [](cli::ProgressBar& bar) {
    bar.begin("synth population", 1000);
    for (int i = 1; i <= 1000; ++i) bar.update(i);
    bar.end();
  });
  EXPECT_EQ(std::count(many.begin(), many.end(), '\n'), 2) << many;
  // A task shorter than the threshold shows nothing.
  char* buf = nullptr;
  std::size_t size = 0;
  FILE* mem = open_memstream(&buf, &size);
  {
    cli::ProgressBar bar(mem, true);  // 2 s threshold
    bar.begin("quick", 2);
    bar.update(2);
    bar.end();
  }
  std::fclose(mem);
  EXPECT_EQ(size, 0u);
  std::free(buf);
}

TEST(ProgressBar, FormatsDurations) {
  EXPECT_EQ(cli::ProgressBar::format_duration(12.4), "12s");
  EXPECT_EQ(cli::ProgressBar::format_duration(187), "3m07s");
  EXPECT_EQ(cli::ProgressBar::format_duration(3720), "1h02m");
  EXPECT_EQ(cli::ProgressBar::format_duration(-1), "?");
}

}  // namespace
}  // namespace sculptor
