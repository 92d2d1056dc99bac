// sculptor ct series: the image series in a DICOM folder, and the DICOM facts report.json keeps.
#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "sculptor/volume/read_volume.hpp"

namespace sculptor::cli {

nlohmann::json series_json(const volume::SeriesSummary& s) {
  return {{"uid", s.uid},
          {"number", s.number},
          {"description", s.description},
          {"modality", s.modality},
          {"files", s.files},
          {"rows", s.rows},
          {"cols", s.cols},
          {"orientation", s.orientation},
          {"tilt_deg", s.tilt_deg},
          {"default", s.is_default}};
}

nlohmann::json dicom_input_json(const volume::VolumeInfo& info) {
  if (info.format != "dicom") return nlohmann::json::object();
  nlohmann::json series = nlohmann::json::array();
  for (const volume::SeriesSummary& s : info.series) series.push_back(series_json(s));
  return {{"series_uid", info.series_uid},
          {"series_description", info.series_description},
          {"series", series},
          {"tilt_deg", info.tilt_deg},
          {"resampled", info.resampled},
          {"min_gap_mm", info.min_gap_mm},
          {"max_gap_mm", info.max_gap_mm},
          {"slice_spacing_mm", info.slice_spacing_mm},
          {"large_gap_slices", info.large_gap_slices},
          {"warnings", info.warnings}};
}

Run add_ct_series(CLI::App& ct) {
  auto* cmd = ct.add_subcommand("series", "List the image series in a DICOM folder");
  cmd->footer(
      "DIR: a DICOM folder (searched recursively) or a DICOMDIR file. '*' marks the series\n"
      "read by default (the largest axial CT series); `sculptor ct segment DIR --series N|UID`\n"
      "takes another.\n\n"
      "Example:\n  sculptor ct series ../shared/data/ct/ge-tilt --json");
  auto dir = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  cmd->add_option("dir", *dir, "DICOM folder or DICOMDIR")->required();
  cmd->add_flag("--json", *json, "Print JSON");
  return [dir, json] {
    const std::vector<volume::SeriesSummary> list = volume::list_dicom_series(*dir);
    if (*json) {
      nlohmann::json j = nlohmann::json::array();
      for (std::size_t s = 0; s < list.size(); ++s) {
        j.push_back(series_json(list[s]));
        j.back()["index"] = s;
      }
      fmt::print("{}\n", j.dump(2));
      return 0;
    }
    fmt::print("{:>3}  {:<66} {:>4}  {:<24} {:<4} {:>5} {:>9}  {:<8} {:>6}\n", "#", "series uid",
               "no", "description", "mod", "files", "size", "orient", "tilt");
    for (std::size_t s = 0; s < list.size(); ++s) {
      const volume::SeriesSummary& x = list[s];
      fmt::print("{:>2}{} {:<66} {:>4}  {:<24} {:<4} {:>5} {:>9}  {:<8} {:>5.1f}°\n", s,
                 x.is_default ? '*' : ' ', x.uid, x.number, x.description.substr(0, 24), x.modality,
                 x.files, fmt::format("{}x{}", x.cols, x.rows), x.orientation, x.tilt_deg);
    }
    return 0;
  };
}

}  // namespace sculptor::cli
