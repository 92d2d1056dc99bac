// `sculptor assets fetch NAME` and `sculptor assets list` (docs/assets.md).
#include "sculptor/assets/assets.hpp"

#include <fmt/format.h>

#include "commands.hpp"

namespace sculptor::cli {
namespace {

std::string megabytes(std::uint64_t bytes) {
  return fmt::format("{:.1f} MB", static_cast<double>(bytes) / 1e6);
}

}  // namespace

Run add_assets(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "assets", "Fetch the public assets (official model, ICT-FaceKit, MakeHuman, ArtiSynth)");
  cmd->require_subcommand(1);
  cmd->footer(
      "Assets go to the cache ($SCULPTOR_CACHE_DIR, else ~/.cache/sculptor)/assets, laid out as\n"
      "../shared/data: then `--model official` and the real templates (builtin:real) find them.\n"
      "Each file is checked against its SHA-256; an interrupted download resumes; an install is\n"
      "renamed into place only when complete.\n\n"
      "Examples:\n"
      "  sculptor assets list\n"
      "  sculptor assets fetch official\n"
      "  sculptor assets fetch ict-facekit --from ~/Downloads/ICT-FaceKit-master.zip\n"
      "  sculptor assets fetch artisynth --from "
      "~/src/artisynth_models/src/artisynth/models/dynjaw/geometry");
  struct Opts {
    std::string name, url, from, sha256;
    bool force = false, json = false;
  };
  auto o = std::make_shared<Opts>();
  std::vector<std::string> names;
  for (const assets::Asset& a : assets::catalog()) names.push_back(a.name);
  auto* fetch = cmd->add_subcommand(
      "fetch", "Download an asset from its original source (or install a downloaded copy)");
  fetch->add_option("name", o->name, "Asset")->required()->check(CLI::IsMember(names));
  fetch->add_option("--from", o->from, "Offline: an already downloaded file, folder or .zip")
      ->check(CLI::ExistingPath);
  fetch->add_option(
      "--url", o->url,
      "Another source: a base URL (per-file assets), the file's URL, or the archive's");
  fetch->add_option("--sha256", o->sha256,
                    "Expected SHA-256 of a one-file asset (a mirror or newer release)");
  fetch->add_flag("--force", o->force, "Install again when already installed");
  fetch->add_flag("--json", o->json, "Print the installed files as JSON");
  auto* list =
      cmd->add_subcommand("list", "The assets, their sources and whether they are installed");
  list->add_flag("--json", o->json, "Print JSON");
  return [=] {
    if (fetch->parsed()) {
      const assets::Asset& a = assets::find_asset(o->name);
      assets::FetchOptions fo;
      fo.url = o->url;
      fo.from = o->from;
      fo.sha256 = o->sha256;
      fo.force = o->force;
      const assets::InstallReport r = assets::fetch_asset(a, fo);
      std::uint64_t bytes = 0;
      int pinned = 0;
      for (const auto& f : r.files) {
        bytes += f.bytes;
        pinned += f.pinned;
      }
      if (o->json) {
        nlohmann::json j = {{"name", r.name},
                            {"folder", r.folder.string()},
                            {"source", r.source},
                            {"already_installed", r.already_installed},
                            {"bytes", bytes},
                            {"skipped", r.skipped},
                            {"files", nlohmann::json::array()}};
        for (const auto& f : r.files)
          j["files"].push_back(
              {{"path", f.path}, {"sha256", f.sha256}, {"bytes", f.bytes}, {"pinned", f.pinned}});
        fmt::print("{}\n", j.dump(2));
      } else if (r.already_installed) {
        fmt::print("{}: already installed in {} (from {}); --force installs it again\n", r.name,
                   r.folder.string(), r.source);
      } else {
        fmt::print("{}: {} files ({}, {} checked against a known SHA-256) in {}\n", r.name,
                   r.files.size(), megabytes(bytes), pinned, r.folder.string());
        for (const auto& s : r.skipped)
          fmt::print("  skipped (optional, not in the source): {}\n", s);
      }
      return 0;
    }
    const std::vector<assets::AssetStatus> st = assets::list_assets();
    if (o->json) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& s : st)
        j.push_back(
            {{"name", s.asset->name},
             {"title", s.asset->title},
             {"licence", s.asset->licence},
             {"homepage", s.asset->homepage},
             {"source", s.asset->archive_url.empty() ? s.asset->base_url : s.asset->archive_url},
             {"folder", s.folder.string()},
             {"installed", s.installed},
             {"installed_from", s.installed_from},
             {"bytes", s.bytes}});
      fmt::print("{}\n", j.dump(2));
      return 0;
    }
    fmt::print("assets folder: {}\n", assets::assets_dir().string());
    for (const auto& s : st) {
      fmt::print("{:<12} {}\n", s.asset->name, s.asset->title);
      fmt::print("{:<12} licence: {}; {}\n", "", s.asset->licence, s.asset->homepage);
      fmt::print("{:<12} {}\n", "",
                 s.installed
                     ? fmt::format("installed ({}) in {}", megabytes(s.bytes), s.folder.string())
                     : fmt::format("not installed: sculptor assets fetch {}  ({})", s.asset->name,
                                   s.asset->note));
    }
    return 0;
  };
}

}  // namespace sculptor::cli
