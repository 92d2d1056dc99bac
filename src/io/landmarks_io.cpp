// Landmark files: dispatch by extension, plain JSON, CSV and iBUG .pts here; the Slicer formats
// in landmarks_slicer.cpp.
#include "sculptor/io/landmarks_io.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <string>
#include <vector>

#include "io/csv_scan.hpp"
#include "io/landmarks_formats.hpp"
#include "io/text_scan.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::io {
namespace fs = std::filesystem;
using detail::quote_token;

namespace detail {

nlohmann::json parse_json(std::string_view bytes, const fs::path& path) {
  try {
    return nlohmann::json::parse(bytes.begin(), bytes.end());
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(fmt::format("{}: not valid JSON: {}", path.string(), e.what()));
  }
}

std::string json_brief(const nlohmann::json& value) {
  if (value.is_structured())
    return fmt::format("a JSON {} of {} items", value.type_name(), value.size());
  std::string s = value.dump();
  if (s.size() > 60) s = s.substr(0, 60) + "...";
  return s;
}

std::string dump_json(const nlohmann::ordered_json& j, const fs::path& path) {
  try {
    return j.dump(2) + "\n";
  } catch (const nlohmann::json::exception& e) {
    throw InvalidArgument(
        fmt::format("{}: cannot write JSON (names must be UTF-8): {}", path.string(), e.what()));
  }
}

void check_landmarks_for_write(const LandmarkSet& landmarks, const fs::path& path) {
  SCULPTOR_CHECK(landmarks.names.size() == static_cast<std::size_t>(landmarks.points.rows()),
                 InvalidArgument, "{}: cannot write {} names for {} points, expected one each",
                 path.string(), landmarks.names.size(), landmarks.points.rows());
  for (Eigen::Index i = 0; i < landmarks.points.rows(); ++i) {
    SCULPTOR_CHECK(landmarks.points.row(i).allFinite(), InvalidArgument,
                   "{}: cannot write landmark {} '{}': its position is not finite", path.string(),
                   i, landmarks.names[static_cast<std::size_t>(i)]);
  }
}

}  // namespace detail

namespace {

enum class LandmarkFormat { PlainJson, SlicerJson, Fcsv, Csv };

LandmarkFormat landmark_format(const fs::path& path) {
  std::string name = path.filename().string();
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  const auto ends_with = [&](std::string_view s) {
    return name.size() >= s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0;
  };
  if (ends_with(".mrk.json")) return LandmarkFormat::SlicerJson;
  if (ends_with(".json")) return LandmarkFormat::PlainJson;
  if (ends_with(".fcsv")) return LandmarkFormat::Fcsv;
  if (ends_with(".csv")) return LandmarkFormat::Csv;
  throw InvalidArgument(fmt::format(
      "{}: extension names no landmark format, expected .json, .mrk.json, .fcsv or .csv",
      path.string()));
}

LandmarkSet from_rows(std::vector<std::string> names, const std::vector<Eigen::Vector3d>& points) {
  LandmarkSet out;
  out.names = std::move(names);
  out.points.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i) {
    out.points.row(static_cast<Eigen::Index>(i)) = points[i];
  }
  return out;
}

LandmarkSet read_plain_json(std::string_view bytes, const fs::path& path) {
  const nlohmann::json root = detail::parse_json(bytes, path);
  SCULPTOR_CHECK(root.is_object(), FormatError, "{}: top level is a JSON {}, expected an object",
                 path.string(), root.type_name());
  double scale = 1.0;
  if (root.contains("units")) {
    const auto& u = root["units"];
    if (u == "mm")
      scale = 1.0;
    else if (u == "cm")
      scale = 10.0;
    else if (u == "m")
      scale = 1000.0;
    else
      throw FormatError(fmt::format("{}: units is {}, expected \"mm\", \"cm\" or \"m\"",
                                    path.string(), detail::json_brief(u)));
  }
  if (root.contains("frame")) {
    SCULPTOR_CHECK(root["frame"] == "model", FormatError,
                   "{}: frame is {}, expected \"model\" (Slicer LPS/RAS files are .mrk.json)",
                   path.string(), detail::json_brief(root["frame"]));
  }
  SCULPTOR_CHECK(root.contains("landmarks") && root["landmarks"].is_array(), FormatError,
                 "{}: no 'landmarks' array, expected {{\"landmarks\": [{{\"name\", \"x\", \"y\", "
                 "\"z\"}}]}}",
                 path.string());
  std::vector<std::string> names;
  std::vector<Eigen::Vector3d> points;
  const auto& items = root["landmarks"];
  for (std::size_t i = 0; i < items.size(); ++i) {
    const auto& item = items[i];
    SCULPTOR_CHECK(item.is_object() && item.contains("name") && item["name"].is_string(),
                   FormatError, "{}: landmarks[{}] is {}, expected an object with a string 'name'",
                   path.string(), i, detail::json_brief(item));
    Eigen::Vector3d p;
    const char* keys[3] = {"x", "y", "z"};
    for (int k = 0; k < 3; ++k) {
      SCULPTOR_CHECK(
          item.contains(keys[k]) && item[keys[k]].is_number() &&
              std::isfinite(item[keys[k]].get<double>()),
          FormatError, "{}: landmarks[{}].{} is {}, expected a finite number", path.string(), i,
          keys[k],
          item.contains(keys[k]) ? detail::json_brief(item[keys[k]]) : std::string("missing"));
      p[k] = item[keys[k]].get<double>() * scale;
    }
    names.push_back(item["name"].get<std::string>());
    points.push_back(p);
  }
  return from_rows(std::move(names), points);
}

std::string format_plain_json(const LandmarkSet& landmarks, const fs::path& path) {
  nlohmann::ordered_json items = nlohmann::ordered_json::array();
  for (Eigen::Index i = 0; i < landmarks.points.rows(); ++i) {
    items.push_back({{"name", landmarks.names[static_cast<std::size_t>(i)]},
                     {"x", landmarks.points(i, 0)},
                     {"y", landmarks.points(i, 1)},
                     {"z", landmarks.points(i, 2)}});
  }
  const nlohmann::ordered_json root = {
      {"landmarks", std::move(items)}, {"units", "mm"}, {"frame", "model"}};
  return detail::dump_json(root, path);
}

LandmarkSet read_csv(std::string_view bytes, const fs::path& path) {
  detail::CsvReader csv(bytes, path);
  std::vector<std::string> fields;
  bool have_header = false;
  std::vector<std::string> names;
  std::vector<Eigen::Vector3d> points;
  while (csv.next(fields)) {
    if (detail::is_empty_record(fields)) continue;
    if (!have_header) {
      std::string header;
      for (std::size_t i = 0; i < fields.size(); ++i) {
        std::string f(detail::trim(fields[i]));
        std::transform(f.begin(), f.end(), f.begin(),
                       [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
        header += (i ? "," : "") + f;
      }
      SCULPTOR_CHECK(header == "name,x,y,z", FormatError,
                     "{}: line {}: header is {}, expected 'name,x,y,z'", path.string(), csv.line(),
                     quote_token(header));
      have_header = true;
      continue;
    }
    SCULPTOR_CHECK(fields.size() == 4, FormatError,
                   "{}: line {}: row has {} fields, expected 4 (name,x,y,z)", path.string(),
                   csv.line(), fields.size());
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      double v = 0.0;
      SCULPTOR_CHECK(detail::parse_double(detail::trim(fields[k + 1]), v) && std::isfinite(v),
                     FormatError, "{}: line {}: {} is {}, expected a finite number", path.string(),
                     csv.line(), "xyz"[k], quote_token(fields[k + 1]));
      p[k] = v;
    }
    names.push_back(std::move(fields[0]));
    points.push_back(p);
  }
  SCULPTOR_CHECK(have_header, FormatError, "{}: file is empty, expected a 'name,x,y,z' header",
                 path.string());
  return from_rows(std::move(names), points);
}

std::string format_csv(const LandmarkSet& landmarks) {
  std::string out = "name,x,y,z\n";
  for (Eigen::Index i = 0; i < landmarks.points.rows(); ++i) {
    out += detail::csv_field(landmarks.names[static_cast<std::size_t>(i)]);
    for (int k = 0; k < 3; ++k) {
      out += ',';
      detail::append_double(out, landmarks.points(i, k));
    }
    out += '\n';
  }
  return out;
}

}  // namespace

LandmarkSet read_landmarks(const fs::path& path) {
  const LandmarkFormat format = landmark_format(path);
  // Landmark files are small; the guard keeps a wrong path from loading gigabytes.
  const std::string bytes = read_file_bytes(path, std::uint64_t{256} << 20);
  switch (format) {
    case LandmarkFormat::PlainJson:
      return read_plain_json(bytes, path);
    case LandmarkFormat::SlicerJson:
      return detail::read_mrk_json(bytes, path);
    case LandmarkFormat::Fcsv:
      return detail::read_fcsv(bytes, path);
    case LandmarkFormat::Csv:
      return read_csv(bytes, path);
  }
  return {};
}

void write_landmarks(const fs::path& path, const LandmarkSet& landmarks) {
  const LandmarkFormat format = landmark_format(path);
  detail::check_landmarks_for_write(landmarks, path);
  std::string bytes;
  switch (format) {
    case LandmarkFormat::PlainJson:
      bytes = format_plain_json(landmarks, path);
      break;
    case LandmarkFormat::SlicerJson:
      bytes = detail::format_mrk_json(landmarks, path);
      break;
    case LandmarkFormat::Fcsv:
      bytes = detail::format_fcsv(landmarks);
      break;
    case LandmarkFormat::Csv:
      bytes = format_csv(landmarks);
      break;
  }
  write_bytes_atomic(path, bytes);
}

// iBUG .pts: "version: 1", "n_points: N", "{", N lines "x y", "}". The 300-W annotations are
// 1-based (Matlab); Landmarks2D is 0-based, so we subtract 1 on read and add 1 on write.
Landmarks2D read_pts(const fs::path& path) {
  const std::string bytes = read_file_bytes(path, std::uint64_t{256} << 20);
  detail::LineReader lines(bytes);
  std::string_view line;
  const auto fail = [&](const std::string& what) {
    throw FormatError(fmt::format("{}: line {}: {}", path.string(), lines.line_number(), what));
  };
  const auto next_nonempty = [&](const char* expected) {
    do {
      if (!lines.next(line)) fail(fmt::format("file ends early, expected {}", expected));
    } while (detail::trim(line).empty());
    return detail::trim(line);
  };
  const auto header_value = [&](std::string_view key) {
    const std::string_view t = next_nonempty(key.data());
    const std::size_t colon = t.find(':');
    if (colon == std::string_view::npos || detail::trim(t.substr(0, colon)) != key) {
      fail(fmt::format("line is {}, expected '{}: <number>'", quote_token(t), key));
    }
    return detail::trim(t.substr(colon + 1));
  };
  const std::string_view version = header_value("version");
  if (version != "1") fail(fmt::format("version is {}, expected 1", quote_token(version)));
  std::int64_t n = -1;
  const std::string_view count = header_value("n_points");
  // Every point takes at least 4 bytes ("0 0\n"), which bounds the declared count.
  if (!detail::parse_int64(count, n) || n < 0 || static_cast<std::uint64_t>(n) > bytes.size() / 4) {
    fail(fmt::format("n_points is {}, expected a count of at most {} for a {}-byte file",
                     quote_token(count), bytes.size() / 4, bytes.size()));
  }
  if (next_nonempty("'{'") != "{")
    fail(fmt::format("line is {}, expected '{{'", quote_token(line)));
  Landmarks2D out;
  out.points.resize(n, 2);
  for (std::int64_t i = 0; i < n; ++i) {
    std::string_view rest = next_nonempty("a point 'x y'");
    for (int k = 0; k < 2; ++k) {
      const std::string_view token = detail::next_token(rest);
      double v = 0.0;
      if (!detail::parse_double(token, v) || !std::isfinite(v)) {
        fail(fmt::format("point {} {} is {}, expected a finite number", i, "xy"[k],
                         quote_token(token)));
      }
      out.points(i, k) = v - 1.0;
    }
    if (!detail::next_token(rest).empty()) {
      fail(fmt::format("point {} has more than 2 numbers, expected 'x y' ({} points declared)", i,
                       n));
    }
  }
  const std::string_view close = next_nonempty("'}'");
  if (close != "}")
    fail(fmt::format("line is {}, expected '}}' after {} points", quote_token(close), n));
  return out;
}

void write_pts(const fs::path& path, const Landmarks2D& landmarks) {
  SCULPTOR_CHECK(landmarks.points.allFinite(), InvalidArgument,
                 "{}: cannot write .pts: a point is not finite", path.string());
  std::string out = fmt::format("version: 1\nn_points: {}\n{{\n", landmarks.points.rows());
  for (Eigen::Index i = 0; i < landmarks.points.rows(); ++i) {
    detail::append_double(out, landmarks.points(i, 0) + 1.0);
    out += ' ';
    detail::append_double(out, landmarks.points(i, 1) + 1.0);
    out += '\n';
  }
  out += "}\n";
  write_bytes_atomic(path, out);
}

}  // namespace sculptor::io
