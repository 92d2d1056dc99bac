#pragma once
// Private: per-format landmark readers/writers behind read_landmarks/write_landmarks, and the
// frame conversions of landmarks_io.hpp (model: +X subject's left, +Y up, +Z out of the face).
#include <Eigen/Core>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "sculptor/io/landmarks_io.hpp"

namespace sculptor::io::detail {

// L = x, P = -z, S = y.
inline Eigen::Vector3d lps_from_model(const Eigen::Vector3d& p) {
  return {p.x(), -p.z(), p.y()};
}
inline Eigen::Vector3d model_from_lps(const Eigen::Vector3d& lps) {
  return {lps.x(), lps.z(), -lps.y()};
}
// R = -x, A = z, S = y.
inline Eigen::Vector3d model_from_ras(const Eigen::Vector3d& ras) {
  return {-ras.x(), ras.z(), ras.y()};
}

// Parses JSON, turning nlohmann's errors into FormatError naming the file.
nlohmann::json parse_json(std::string_view bytes, const std::filesystem::path& path);
// A value for an error message: scalars as JSON (cut short), arrays and objects by type and size
// only, since dumping a deeply nested value would recurse once per level.
std::string json_brief(const nlohmann::json& value);
// Serialises JSON; a name that is not UTF-8 becomes InvalidArgument naming the file.
std::string dump_json(const nlohmann::ordered_json& j, const std::filesystem::path& path);

// Throws InvalidArgument when names and points disagree in count or a point is not finite.
void check_landmarks_for_write(const LandmarkSet& landmarks, const std::filesystem::path& path);

LandmarkSet read_mrk_json(std::string_view bytes, const std::filesystem::path& path);
std::string format_mrk_json(const LandmarkSet& landmarks, const std::filesystem::path& path);
LandmarkSet read_fcsv(std::string_view bytes, const std::filesystem::path& path);
std::string format_fcsv(const LandmarkSet& landmarks);

}  // namespace sculptor::io::detail
