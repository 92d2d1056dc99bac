// sculptor pipeline: a folder of cases (CTs or part meshes, pre/post) to a learned model and its
// evaluation report, by the stages a user would run by hand (ct segment, register batch, learn,
// evaluate-model). Each stage runs as a child process of this binary, so that one case that
// fails (or crashes) is reported and the batch goes on; each case's output appears atomically
// (written to a temporary folder, then renamed), and a rerun skips what is done.
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <optional>
#include <tuple>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/core/progress.hpp"

extern char** environ;

namespace sculptor::cli {
namespace {
namespace fs = std::filesystem;

constexpr const char* kParts[] = {"mandible", "maxilla", "face"};
constexpr const char* kStates[] = {"pre", "post", "open"};
constexpr const char* kVolumeNames[] = {"ct.nii.gz", "ct.nii", "ct.nrrd", "ct.nhdr", "ct.mha", "ct.mhd"};
constexpr const char* kDicomFolders[] = {"ct_dicom", "ct", "dicom"};

struct PipelineOptions {
  std::string dir, out, templ = "builtin", stages = "refined", model;
  int test = 2, threads = 0;
  bool force = false, no_model_guide = false;
};

// What one state folder of a case holds: a CT to segment, part meshes to take as they are, or
// nothing usable.
struct ScanInput {
  std::string case_id, state;
  fs::path dir, ct;  // ct empty: meshes
};

fs::path ct_of(const fs::path& state_dir) {
  for (const char* n : kVolumeNames)
    if (fs::is_regular_file(state_dir / n)) return state_dir / n;
  for (const char* n : kDicomFolders)
    if (fs::is_directory(state_dir / n)) return state_dir / n;
  return {};
}

bool has_meshes(const fs::path& d) {
  for (const char* p : kParts)
    for (const char* ext : {".ply", ".obj", ".stl"})
      if (fs::exists(d / (std::string(p) + ext))) return true;
  return false;
}

// Runs this binary with args; its output goes to log, and each line to on_line (progress).
// Returns the exit status (-signal when killed).
int run_self(const std::vector<std::string>& args, const fs::path& log,
             const std::function<void(const std::string&)>& on_line = {}) {
  std::vector<std::string> argv_s{"/proc/self/exe"};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  fs::create_directories(log.parent_path());
  int fd[2];
  SCULPTOR_CHECK(pipe(fd) == 0, IoError, "pipeline: cannot create a pipe ({})", std::strerror(errno));
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addclose(&fa, fd[0]);
  posix_spawn_file_actions_adddup2(&fa, fd[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&fa, fd[1], STDERR_FILENO);
  posix_spawn_file_actions_addclose(&fa, fd[1]);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, "/proc/self/exe", &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  close(fd[1]);
  if (rc != 0) close(fd[0]);
  SCULPTOR_CHECK(rc == 0, IoError, "pipeline: cannot start {} ({})", argv_s[1], std::strerror(rc));
  std::ofstream out(log);
  FILE* in = fdopen(fd[0], "r");
  char* line = nullptr;
  std::size_t cap = 0;
  for (ssize_t n; (n = getline(&line, &cap, in)) > 0;) {
    out.write(line, n);
    out.flush();
    if (on_line) on_line(std::string(line, static_cast<std::size_t>(n) - (line[n - 1] == '\n')));
  }
  std::free(line);
  std::fclose(in);
  int status = 0;
  waitpid(pid, &status, 0);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return WIFSIGNALED(status) ? -WTERMSIG(status) : -1;
}

// The last error line of a child's log, for the summary.
std::string last_error(const fs::path& log) {
  std::ifstream in(log);
  std::string line, err;
  while (std::getline(in, line))
    if (line.find("error") != std::string::npos) err = line;
  return err.empty() ? "see " + log.string() : err;
}

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

int run_pipeline(const PipelineOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path root(o.dir), out(o.out.empty() ? fs::path(o.dir) / "pipeline" : fs::path(o.out));
  SCULPTOR_CHECK(fs::is_directory(root), IoError, "pipeline: {} is not a folder", o.dir);
  fs::create_directories(out);
  const fs::path scans = out / "scans", registered = out / "registered", logs = out / "logs";
  // Cases: DIR/<case>/{pre,post[,open]}/ each with a CT or part meshes.
  std::vector<ScanInput> inputs;
  nlohmann::json summary;
  summary["cases"] = nlohmann::json::object();
  for (const auto& e : fs::directory_iterator(root)) {
    if (!e.is_directory() || (fs::exists(out) && fs::equivalent(e.path(), out))) continue;
    const std::string id = e.path().filename().string();
    for (const char* st : kStates) {
      const fs::path sd = e.path() / st;
      if (!fs::is_directory(sd)) continue;
      const fs::path ct = ct_of(sd);
      if (ct.empty() && !has_meshes(sd)) {
        summary["cases"][id][st] = {{"status", "failed"}, {"reason", fmt::format("{}: no CT (ct.nii.gz, ct.nrrd, ct.mha, ct_dicom/, ...) and no part meshes", sd.string())}};
        continue;
      }
      inputs.push_back({id, st, sd, ct});
    }
  }
  std::sort(inputs.begin(), inputs.end(), [](const ScanInput& a, const ScanInput& b) {
    return std::tie(a.case_id, a.state) < std::tie(b.case_id, b.state);
  });
  SCULPTOR_CHECK(!inputs.empty(), IoError,
                 "pipeline: no case under {} (expected <case>/pre/ and <case>/post/, each with a CT such as "
                 "ct.nii.gz or ct_dicom/, or mandible/maxilla/face meshes)",
                 o.dir);
  spdlog::info("pipeline: {} scans in {} -> {}", inputs.size(), o.dir, out.string());

  ProgressTask stages("pipeline", 4);
  // 1. scans: CTs segmented, meshes copied; plan.json beside each case.
  const auto t1 = std::chrono::steady_clock::now();
  std::optional<ProgressTask> scan_progress(std::in_place, "pipeline: scans", static_cast<std::int64_t>(inputs.size()));
  int seg_done = 0, seg_run = 0;
  double seg_seconds = 0;
  for (std::size_t k = 0; k < inputs.size(); ++k) {
    const ScanInput& in = inputs[k];
    const fs::path dst = scans / in.case_id / in.state;
    nlohmann::json& row = summary["cases"][in.case_id][in.state];
    const fs::path plan = in.dir.parent_path() / "plan.json";
    if (fs::exists(plan) && !fs::exists(scans / in.case_id / "plan.json")) {
      fs::create_directories(scans / in.case_id);
      write_bytes_atomic(scans / in.case_id / "plan.json", read_file_bytes(plan));
    }
    const struct Step {
      std::optional<ProgressTask>& p;
      ~Step() { p->advance(); }
    } step{scan_progress};
    if (fs::is_directory(dst) && !o.force) {
      row = {{"status", "done before"}, {"source", in.ct.empty() ? "meshes" : "ct"}};
      ++seg_done;
      continue;
    }
    const fs::path tmp = scans / in.case_id / ("." + in.state + ".tmp");
    fs::remove_all(tmp);
    fs::create_directories(tmp);
    const auto ts = std::chrono::steady_clock::now();
    if (in.ct.empty()) {
      for (const auto& f : fs::directory_iterator(in.dir))
        if (f.is_regular_file()) fs::copy_file(f.path(), tmp / f.path().filename());
      row = {{"status", "ok"}, {"source", "meshes"}};
    } else {
      const fs::path log = logs / "segment" / (in.case_id + "_" + in.state + ".log");
      std::vector<std::string> args{"ct", "segment", in.ct.string(), "-o", tmp.string()};
      if (o.no_model_guide) args.push_back("--no-model");
      if (!o.model.empty()) args.insert(args.end(), {"--model", o.model});
      const int rc = run_self(args, log);
      const double sec = since(ts);
      seg_seconds += sec;
      ++seg_run;
      if (rc != 0) {
        row = {{"status", "failed"}, {"stage", "segment"}, {"reason", last_error(log)}, {"log", log.string()}};
        fs::remove_all(tmp);
        spdlog::error("pipeline: segment {} {}: {}", in.case_id, in.state, row["reason"].get<std::string>());
        continue;
      }
      row = {{"status", "ok"}, {"source", "ct"}, {"seconds", sec}};
    }
    fs::remove_all(dst);
    fs::rename(tmp, dst);  // the case appears whole or not at all
    const std::size_t left = inputs.size() - k - 1;
    spdlog::info("pipeline: [1/4 scans] [{}/{}] {} {} {}{}", k + 1, inputs.size(), in.case_id, in.state,
                 row["source"].get<std::string>(),
                 seg_run > 0 ? fmt::format(" (about {:.0f} s left)", seg_seconds / seg_run * static_cast<double>(left)) : "");
  }
  summary["stages"]["scans"] = {{"seconds", since(t1)}, {"done_before", seg_done}};
  scan_progress.reset();
  stages.advance();

  // 2. registration (resumable itself: finished scans are skipped).
  const auto t2 = std::chrono::steady_clock::now();
  spdlog::info("pipeline: [2/4 register] {} -> {}", scans.string(), registered.string());
  std::vector<std::string> reg{"register", "batch", scans.string(), "-o", registered.string(), "--template", o.templ,
                               "--stages", o.stages};
  if (o.threads > 0) reg.insert(reg.end(), {"--threads", std::to_string(o.threads)});
  if (o.force) reg.push_back("--force");
  // register batch's own progress lines ([k/N] ... about S s left), passed on.
  const int reg_rc = run_self(reg, logs / "register.log", [](const std::string& l) {
    const auto at = l.find("register batch: [");
    if (at != std::string::npos) spdlog::info("pipeline: [2/4 register] {}", l.substr(at + 16));
  });
  summary["stages"]["register"] = {{"seconds", since(t2)}, {"exit_code", reg_rc}};
  stages.advance();
  if (fs::exists(registered / "summary.json")) {
    const nlohmann::json rs = nlohmann::json::parse(read_file_bytes(registered / "summary.json"));
    for (const auto& r : rs["rows"]) {
      const std::string subject = r["subject"].get<std::string>();
      const auto slash = subject.find('/');
      if (slash == std::string::npos) continue;
      nlohmann::json& row = summary["cases"][subject.substr(0, slash)][subject.substr(slash + 1)];
      if (r["status"] == "failed") {
        row["status"] = "failed";
        row["stage"] = "register";
        row["reason"] = fmt::format("{}: {}", r["part"].get<std::string>(), r.value("error", std::string()));
      } else if (r.contains("report")) {
        row["registration"][r["part"].get<std::string>()] = r["report"]["surface_distance"]["mean_mm"];
      }
    }
  }
  SCULPTOR_CHECK(fs::exists(registered / "summary.json"), Error, "pipeline: the registration wrote nothing (see {})",
                 (logs / "register.log").string());

  // 3. learning, 4. evaluation.
  const auto t3 = std::chrono::steady_clock::now();
  const fs::path model = out / "model.npz";
  int learn_rc = 0;
  if (!fs::exists(model) || o.force) {
    spdlog::info("pipeline: [3/4 learn] -> {}", model.string());
    learn_rc = run_self({"learn", registered.string(), "-o", model.string()}, logs / "learn.log");
  }
  summary["stages"]["learn"] = {{"seconds", since(t3)}, {"exit_code", learn_rc}};
  stages.advance();
  SCULPTOR_CHECK(learn_rc == 0, Error, "pipeline: learn failed: {}", last_error(logs / "learn.log"));
  const auto t4 = std::chrono::steady_clock::now();
  spdlog::info("pipeline: [4/4 evaluate] -> {}", (out / "report").string());
  const int eval_rc = run_self({"evaluate-model", model.string(), "--data", registered.string(), "--test",
                                std::to_string(o.test), "-o", (out / "report").string()},
                               logs / "evaluate.log");
  summary["stages"]["evaluate"] = {{"seconds", since(t4)}, {"exit_code", eval_rc}};
  int failed = 0;
  for (const auto& [id, states] : summary["cases"].items())
    for (const auto& [st, row] : states.items()) failed += row.value("status", "") == "failed";
  summary["failed_scans"] = failed;
  summary["seconds"] = since(t0);
  write_bytes_atomic(out / "pipeline.json", summary.dump(2));
  for (const auto& [id, states] : summary["cases"].items())
    for (const auto& [st, row] : states.items())
      if (row.value("status", "") == "failed")
        spdlog::warn("pipeline: {} {} failed ({}): {}", id, st, row.value("stage", "input"), row.value("reason", ""));
  SCULPTOR_CHECK(eval_rc == 0, Error, "pipeline: evaluate-model failed: {}", last_error(logs / "evaluate.log"));
  spdlog::info("pipeline: {} scans, {} failed; model {}, report {}/index.html; {:.0f} s -> {}", inputs.size(), failed,
               model.string(), (out / "report").string(), since(t0), (out / "pipeline.json").string());
  return 0;
}

}  // namespace

Run add_pipeline(CLI::App& app) {
  auto* cmd = app.add_subcommand("pipeline", "From a folder of CTs or meshes to a learned model and its report");
  cmd->footer(
      "DIR holds one folder per case: DIR/<case>/pre/ and DIR/<case>/post/ (and optionally open/,\n"
      "a jaw-open scan), each with a CT (ct.nii.gz, ct.nii, ct.nrrd, ct.mha, or a DICOM folder\n"
      "ct_dicom/ or ct/) or the part meshes (mandible, maxilla, face as .ply/.obj/.stl), and\n"
      "optionally DIR/<case>/plan.json (the surgery plan: without it there is no trait\n"
      "correlation table). Stages, each resumable (a rerun skips what is done; --force redoes):\n"
      "  1. OUT/scans/<case>/<state>/: `ct segment` of each CT (model-guided), or the meshes;\n"
      "  2. OUT/registered/: `register batch` with --template (default the built-in model);\n"
      "  3. OUT/model.npz: `learn`;  4. OUT/report/index.html: `evaluate-model` (--test last cases).\n"
      "A case that fails is listed with its reason in OUT/pipeline.json and the batch goes on;\n"
      "each stage's log is in OUT/logs/. `synth population --ct` writes such a folder.\n\n"
      "Example:\n"
      "  sculptor synth population --subjects 8 --resolution coarse --ct --ct-voxel 0.8 -o lucy\n"
      "  sculptor pipeline lucy -o lucy_pipeline --template lucy/subject_000/pre --test 2");
  auto o = std::make_shared<PipelineOptions>();
  cmd->add_option("dir", o->dir, "Folder of cases")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("-o,--output", o->out, "Output folder (default DIR/pipeline)");
  cmd->add_option("--template", o->templ, "Registration template (as for register batch)");
  cmd->add_option("--stages", o->stages, "refined (default) or paper")->check(CLI::IsMember({"refined", "paper"}));
  cmd->add_option("--model", o->model, "Model guiding the CT segmentation (default the built-in one)");
  cmd->add_flag("--no-model-guide", o->no_model_guide, "Segment the CTs without the model guide");
  cmd->add_option("--test", o->test, "Cases held out for the evaluation (the last ones; >= 2, and >= 4 left to train)")
      ->check(CLI::Range(2, 1000000));
  cmd->add_option("--threads", o->threads, "Threads per stage (0 = all)")->check(CLI::NonNegativeNumber);
  cmd->add_flag("--force", o->force, "Redo every stage");
  return [o] { return run_pipeline(*o); };
}

}  // namespace sculptor::cli
