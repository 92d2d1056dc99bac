#pragma once
// Runs the built `sculptor` binary (SCULPTOR_BIN, a compile definition of test_cli) with
// arguments and returns its exit code and combined stdout + stderr.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

namespace sculptor::test {

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout + stderr
};

// env: "NAME=value " assignments put before the command; with_stderr false: stdout only.
inline RunResult run_sculptor(const std::string& args, const std::string& env = {}, bool with_stderr = true) {
  const std::string cmd = env + std::string(SCULPTOR_BIN) + " " + args + (with_stderr ? " 2>&1" : " 2>/dev/null");
  RunResult r;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buf{};
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// A JSON file a command wrote.
inline nlohmann::json read_json(const std::filesystem::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

}  // namespace sculptor::test
