#pragma once
// Helpers shared by the test suites: temporary folders and corrupted variants of a file.
#include <filesystem>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "sculptor/core/error.hpp"

namespace sculptor::test {

// A fresh folder under the system temp directory, removed with everything in it at scope end.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "sculptor_test") {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            (prefix + "_" + std::to_string(rd()) + "_" + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// The message of the ErrorType that fn throws, or "(no exception)" (a different exception
// propagates and fails the test).
template <class ErrorType = Error, class Fn>
std::string error_message(Fn&& fn) {
  try {
    fn();
  } catch (const ErrorType& e) {
    return e.what();
  }
  return "(no exception)";
}

using Edits = std::vector<std::pair<std::string, std::string>>;

// Corrupted variants of a file's bytes: truncations at 90 lengths and by a few bytes, 110
// copies with 1-4 bytes overwritten at seeded random positions, and each edit applied to the
// first and to every occurrence of its target.
inline std::vector<std::string> corrupt_variants(const std::string& base, const Edits& edits,
                                                 std::uint32_t seed) {
  std::vector<std::string> out;
  for (int k = 0; k < 90; ++k) out.push_back(base.substr(0, base.size() * k / 90));
  for (std::size_t cut : {std::size_t{1}, std::size_t{2}, std::size_t{3}, std::size_t{7}}) {
    if (cut < base.size()) out.push_back(base.substr(0, base.size() - cut));
  }
  std::mt19937 rng(seed);
  for (int k = 0; k < 110; ++k) {
    std::string v = base;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips && !v.empty(); ++f) v[rng() % v.size()] = static_cast<char>(rng());
    out.push_back(std::move(v));
  }
  for (const auto& [from, to] : edits) {
    const std::size_t at = base.find(from);
    if (at == std::string::npos) continue;
    std::string first = base;
    out.push_back(first.replace(at, from.size(), to));
    std::string all = base;
    for (std::size_t p = all.find(from); p != std::string::npos;
         p = all.find(from, p + to.size())) {
      all.replace(p, from.size(), to);
    }
    out.push_back(std::move(all));
  }
  return out;
}

}  // namespace sculptor::test
