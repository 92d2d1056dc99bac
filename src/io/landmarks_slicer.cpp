// 3D Slicer markups: .mrk.json (schema v1.0.x) and the older .fcsv. Slicer stores LPS (or RAS in
// older files); we write LPS, as Slicer >= 4.11 does, and convert to the model frame on read.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "io/csv_scan.hpp"
#include "io/landmarks_formats.hpp"
#include "io/text_scan.hpp"
#include "sculptor/core/error.hpp"

namespace sculptor::io::detail {
namespace fs = std::filesystem;

namespace {

// The schema id Slicer itself writes (an identifier, not a link that has to resolve).
constexpr const char* kMarkupsSchema =
    "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/"
    "Schema/markups-schema-v1.0.3.json#";

enum class SlicerFrame { Lps, Ras };

Eigen::Vector3d to_model(SlicerFrame frame, const Eigen::Vector3d& p) {
  return frame == SlicerFrame::Lps ? model_from_lps(p) : model_from_ras(p);
}

double units_to_mm(const nlohmann::json& units, const std::string& where, const fs::path& path) {
  // Slicer writes a plain string ("mm") or a UCUM coded entry ({"code": "mm", ...}).
  const nlohmann::json* code = &units;
  if (units.is_object() && units.contains("code")) code = &units["code"];
  SCULPTOR_CHECK(code->is_string(), FormatError,
                 "{}: {}.coordinateUnits is {}, expected a string such as \"mm\"", path.string(),
                 where, json_brief(units));
  const std::string u = code->get<std::string>();
  if (u == "mm") return 1.0;
  if (u == "um") return 0.001;
  if (u == "cm") return 10.0;
  if (u == "m") return 1000.0;
  throw FormatError(fmt::format("{}: {}.coordinateUnits is '{}', expected mm, um, cm or m",
                                path.string(), where, u));
}

}  // namespace

LandmarkSet read_mrk_json(std::string_view bytes, const fs::path& path) {
  const nlohmann::json root = parse_json(bytes, path);
  SCULPTOR_CHECK(root.is_object(), FormatError, "{}: top level is a JSON {}, expected an object",
                 path.string(), root.type_name());
  if (root.contains("@schema")) {
    const auto& s = root["@schema"];
    SCULPTOR_CHECK(
        s.is_string() && s.get<std::string>().find("markups-schema-v1.") != std::string::npos,
        FormatError, "{}: @schema is {}, expected a markups-schema-v1.x.y id", path.string(),
        json_brief(s));
  }
  SCULPTOR_CHECK(root.contains("markups") && root["markups"].is_array(), FormatError,
                 "{}: no 'markups' array, expected a Slicer markups file", path.string());
  LandmarkSet out;
  std::vector<Eigen::Vector3d> points;
  bool found = false;
  const auto& markups = root["markups"];
  for (std::size_t m = 0; m < markups.size(); ++m) {
    const auto& markup = markups[m];
    const std::string where = fmt::format("markups[{}]", m);
    SCULPTOR_CHECK(markup.is_object(), FormatError, "{}: {} is a JSON {}, expected an object",
                   path.string(), where, markup.type_name());
    if (!markup.contains("type") || markup["type"] != "Fiducial") continue;
    found = true;
    SlicerFrame frame = SlicerFrame::Lps;  // Slicer's default when the key is absent
    if (markup.contains("coordinateSystem")) {
      const auto& cs = markup["coordinateSystem"];
      if (cs == "LPS")
        frame = SlicerFrame::Lps;
      else if (cs == "RAS")
        frame = SlicerFrame::Ras;
      else
        throw FormatError(fmt::format("{}: {}.coordinateSystem is {}, expected \"LPS\" or \"RAS\"",
                                      path.string(), where, json_brief(cs)));
    }
    const double scale = markup.contains("coordinateUnits")
                             ? units_to_mm(markup["coordinateUnits"], where, path)
                             : 1.0;
    if (!markup.contains("controlPoints")) continue;
    const auto& cps = markup["controlPoints"];
    SCULPTOR_CHECK(cps.is_array(), FormatError,
                   "{}: {}.controlPoints is a JSON {}, expected an array", path.string(), where,
                   cps.type_name());
    for (std::size_t i = 0; i < cps.size(); ++i) {
      const auto& cp = cps[i];
      const std::string at = fmt::format("{}.controlPoints[{}]", where, i);
      SCULPTOR_CHECK(cp.is_object(), FormatError, "{}: {} is a JSON {}, expected an object",
                     path.string(), at, cp.type_name());
      if (cp.contains("positionStatus")) {
        const auto& st = cp["positionStatus"];
        // An undefined point is a placeholder (e.g. a template not yet placed): it has no position.
        if (st == "undefined") continue;
        SCULPTOR_CHECK(st == "defined" || st == "preview", FormatError,
                       "{}: {}.positionStatus is {}, expected \"defined\", \"preview\" or "
                       "\"undefined\"",
                       path.string(), at, json_brief(st));
      }
      SCULPTOR_CHECK(
          cp.contains("position") && cp["position"].is_array() && cp["position"].size() == 3,
          FormatError, "{}: {}.position is {}, expected an array of 3 numbers", path.string(), at,
          cp.contains("position") ? json_brief(cp["position"]) : "missing");
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) {
        const auto& v = cp["position"][k];
        SCULPTOR_CHECK(v.is_number() && std::isfinite(v.get<double>()), FormatError,
                       "{}: {}.position[{}] is {}, expected a finite number", path.string(), at, k,
                       json_brief(v));
        p[k] = v.get<double>() * scale;
      }
      std::string name;
      for (const char* key : {"label", "id"}) {
        if (cp.contains(key) && cp[key].is_string() && !cp[key].get<std::string>().empty()) {
          name = cp[key].get<std::string>();
          break;
        }
      }
      out.names.push_back(std::move(name));
      points.push_back(to_model(frame, p));
    }
  }
  SCULPTOR_CHECK(found, FormatError, "{}: no markup of type \"Fiducial\", expected at least one",
                 path.string());
  out.points.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i)
    out.points.row(static_cast<Eigen::Index>(i)) = points[i];
  return out;
}

std::string format_mrk_json(const LandmarkSet& landmarks, const fs::path& path) {
  nlohmann::ordered_json cps = nlohmann::ordered_json::array();
  for (Eigen::Index i = 0; i < landmarks.points.rows(); ++i) {
    const Eigen::Vector3d lps = lps_from_model(landmarks.points.row(i).transpose());
    cps.push_back({{"id", std::to_string(i + 1)},
                   {"label", landmarks.names[static_cast<std::size_t>(i)]},
                   {"position", {lps.x(), lps.y(), lps.z()}},
                   {"positionStatus", "defined"}});
  }
  nlohmann::ordered_json markup = {{"type", "Fiducial"},
                                   {"coordinateSystem", "LPS"},
                                   {"coordinateUnits", "mm"},
                                   {"controlPoints", std::move(cps)}};
  nlohmann::ordered_json root = {{"@schema", kMarkupsSchema},
                                 {"markups", nlohmann::ordered_json::array({std::move(markup)})}};
  return dump_json(root, path);
}

LandmarkSet read_fcsv(std::string_view bytes, const fs::path& path) {
  // Files before Slicer 4.11 have no CoordinateSystem line and are RAS.
  SlicerFrame frame = SlicerFrame::Ras;
  std::vector<std::string> columns = {
      "id", "x",   "y",   "z",    "ow",    "ox",   "oy",
      "oz", "vis", "sel", "lock", "label", "desc", "associatedNodeID"};
  LandmarkSet out;
  std::vector<Eigen::Vector3d> points;
  LineReader lines(bytes);
  std::string_view line;
  std::size_t data_start = 0;
  // Header: leading '#' lines. Data rows are read with the CSV reader (labels may be quoted).
  while (true) {
    const std::size_t at = lines.position();
    if (!lines.next(line)) {
      data_start = bytes.size();
      break;
    }
    const std::string_view t = trim(line);
    if (t.empty()) continue;
    if (t.front() != '#') {
      data_start = at;
      break;
    }
    const std::size_t eq = t.find('=');
    if (eq == std::string_view::npos) continue;
    const std::string_view key = trim(t.substr(1, eq - 1));
    const std::string_view value = trim(t.substr(eq + 1));
    if (key == "CoordinateSystem") {
      // Numeric codes are Slicer's enum: 0 = RAS, 1 = LPS.
      if (value == "LPS" || value == "1")
        frame = SlicerFrame::Lps;
      else if (value == "RAS" || value == "0")
        frame = SlicerFrame::Ras;
      else
        throw FormatError(
            fmt::format("{}: line {}: CoordinateSystem is {}, expected LPS, RAS, "
                        "0 or 1",
                        path.string(), lines.line_number(), quote_token(value)));
    } else if (key == "columns") {
      columns.clear();
      std::string_view rest = value;
      while (!rest.empty()) {
        const std::size_t comma = rest.find(',');
        columns.emplace_back(trim(rest.substr(0, comma)));
        rest = comma == std::string_view::npos ? std::string_view() : rest.substr(comma + 1);
      }
    }
  }
  const auto column = [&](std::string_view name) {
    for (std::size_t i = 0; i < columns.size(); ++i) {
      if (columns[i] == name) return static_cast<int>(i);
    }
    return -1;
  };
  const int cx = column("x"), cy = column("y"), cz = column("z");
  const int clabel = column("label"), cid = column("id");
  SCULPTOR_CHECK(cx >= 0 && cy >= 0 && cz >= 0, FormatError,
                 "{}: '# columns' line lacks x, y or z, expected e.g. id,x,y,z,...,label",
                 path.string());
  const int header_lines = lines.line_number() - 1;

  CsvReader csv(bytes.substr(data_start), path);
  std::vector<std::string> fields;
  while (csv.next(fields)) {
    const int line_no = header_lines + csv.line();
    if (is_empty_record(fields) || (!fields.empty() && !fields[0].empty() && fields[0][0] == '#')) {
      continue;
    }
    // Label and id columns may be cut off by a writer that drops empty trailing fields.
    const int required = std::max({cx, cy, cz}) + 1;
    SCULPTOR_CHECK(static_cast<int>(fields.size()) >= required, FormatError,
                   "{}: line {}: row has {} fields, expected at least {} (columns up to z)",
                   path.string(), line_no, fields.size(), required);
    Eigen::Vector3d p;
    const int cols[3] = {cx, cy, cz};
    for (int k = 0; k < 3; ++k) {
      const std::string& f = fields[static_cast<std::size_t>(cols[k])];
      double v = 0.0;
      SCULPTOR_CHECK(parse_double(trim(f), v) && std::isfinite(v), FormatError,
                     "{}: line {}: column {} is {}, expected a finite number", path.string(),
                     line_no, columns[static_cast<std::size_t>(cols[k])], quote_token(f));
      p[k] = v;
    }
    std::string name;
    if (clabel >= 0 && clabel < static_cast<int>(fields.size()))
      name = fields[static_cast<std::size_t>(clabel)];
    if (name.empty() && cid >= 0 && cid < static_cast<int>(fields.size())) {
      name = fields[static_cast<std::size_t>(cid)];
    }
    out.names.push_back(std::move(name));
    points.push_back(to_model(frame, p));
  }
  out.points.resize(static_cast<Eigen::Index>(points.size()), 3);
  for (std::size_t i = 0; i < points.size(); ++i)
    out.points.row(static_cast<Eigen::Index>(i)) = points[i];
  return out;
}

std::string format_fcsv(const LandmarkSet& landmarks) {
  std::string out =
      "# Markups fiducial file version = 4.11\n"
      "# CoordinateSystem = LPS\n"
      "# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n";
  for (Eigen::Index i = 0; i < landmarks.points.rows(); ++i) {
    const Eigen::Vector3d lps = lps_from_model(landmarks.points.row(i).transpose());
    out += fmt::format("vtkMRMLMarkupsFiducialNode_{}", i);
    for (int k = 0; k < 3; ++k) {
      out += ',';
      append_double(out, lps[k]);
    }
    // ow..oz as Slicer writes them for an unrotated point, then visible, selected, unlocked.
    out += ",0,0,0,1,1,1,0,";
    out += csv_field(landmarks.names[static_cast<std::size_t>(i)]);
    out += ",,\n";
  }
  return out;
}

}  // namespace sculptor::io::detail
