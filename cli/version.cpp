// `sculptor --version`: this build and the libraries it was built with.
#include <fmt/format.h>
#include <spdlog/version.h>
#include <zip.h>

#include <CLI/Version.hpp>
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "sculptor/assets/assets.hpp"
#include "sculptor_version.hpp"

namespace sculptor::cli {

std::string version_text() {
  std::string s = fmt::format("sculptor {} (git {}, {} build, {})\n", SCULPTOR_VERSION_TEXT,
                              SCULPTOR_GIT_HASH, SCULPTOR_BUILD_TYPE, SCULPTOR_COMPILER);
  auto line = [&](const char* name, const std::string& v) {
    s += fmt::format("  {:<14} {}\n", name, v);
  };
  line("Eigen",
       fmt::format("{}.{}.{}", EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION));
  line("ITK", SCULPTOR_ITK_VERSION);
  line("VTK", SCULPTOR_VTK_VERSION);
  line("GDCM", SCULPTOR_GDCM_VERSION);
  line("CLI11", CLI11_VERSION);
  line("fmt",
       fmt::format("{}.{}.{}", FMT_VERSION / 10000, FMT_VERSION / 100 % 100, FMT_VERSION % 100));
  line("spdlog", fmt::format("{}.{}.{}", SPDLOG_VER_MAJOR, SPDLOG_VER_MINOR, SPDLOG_VER_PATCH));
  line("nlohmann_json", fmt::format("{}.{}.{}", NLOHMANN_JSON_VERSION_MAJOR,
                                    NLOHMANN_JSON_VERSION_MINOR, NLOHMANN_JSON_VERSION_PATCH));
  line("tinygltf", SCULPTOR_TINYGLTF_VERSION);
  line("libzip", zip_libzip_version());
  line("OpenSSL", SCULPTOR_OPENSSL_VERSION);
  line("libcurl", assets::curl_version_text());
#ifdef _OPENMP
  line("OpenMP", fmt::format("{}", _OPENMP));
#endif
  s.pop_back();
  return s;
}

}  // namespace sculptor::cli
