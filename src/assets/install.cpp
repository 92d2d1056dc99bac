// Installing an asset: gather its files (download, a folder, a zip) into a staging folder,
// check each, run the asset's pack step, write manifest.json, rename the folder into place.
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <zip.h>

#include <chrono>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <system_error>

#include "ict_pack.hpp"
#include "sculptor/assets/assets.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/core/progress.hpp"

namespace sculptor::assets {
namespace fs = std::filesystem;
namespace {

constexpr const char* kManifest = "manifest.json";

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

// Does a path inside a folder or an archive (relative, '/'-separated) name this file? The exact
// source path below any number of leading folders (a clone, a GitHub zip's top folder), a
// "*/tail" pattern, or the installed name.
bool names_file(const std::string& path, const AssetFile& f) {
  const bool any = f.source.rfind("*/", 0) == 0;
  const std::string tail = any ? f.source.substr(2) : f.source;
  if (path == tail || ends_with(path, "/" + tail)) return true;
  const std::string dest_name = fs::path(f.dest).filename().string();
  return path == f.dest || ends_with(path, "/" + f.dest) || path == dest_name ||
         ends_with(path, "/" + dest_name);
}

void move_into_place(const fs::path& part, const fs::path& target) {
  std::error_code ec;
  fs::rename(part, target, ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot rename into place: {}", target.string(), ec.message());
}

fs::path part_of(const fs::path& target) {
  fs::path p = target;
  p += ".part";
  return p;
}

void copy_checked(const fs::path& from, const fs::path& target) {
  std::error_code ec;
  fs::create_directories(target.parent_path(), ec);
  const fs::path part = part_of(target);
  fs::copy_file(from, part, fs::copy_options::overwrite_existing, ec);
  SCULPTOR_CHECK(!ec, IoError, "{} -> {}: cannot copy: {}", from.string(), part.string(),
                 ec.message());
  move_into_place(part, target);
}

// A source of files already on disk: a folder (searched recursively) or a zip.
class Source {
 public:
  virtual ~Source() = default;
  // Writes the file into target; false when the source does not hold it.
  virtual bool get(const AssetFile& f, const fs::path& target) = 0;
  virtual std::string describe() const = 0;
};

class FolderSource : public Source {
 public:
  explicit FolderSource(fs::path root) : root_(std::move(root)) {
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(root_, ec);
         !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
      if (it->is_regular_file(ec))
        files_.push_back(fs::relative(it->path(), root_, ec).generic_string());
    SCULPTOR_CHECK(!ec, IoError, "{}: cannot list: {}", root_.string(), ec.message());
  }
  bool get(const AssetFile& f, const fs::path& target) override {
    // Exact paths first, then the shallowest match.
    std::optional<std::string> best;
    for (const std::string& p : files_)
      if (names_file(p, f) && (!best || p.size() < best->size())) best = p;
    if (!best) return false;
    copy_checked(root_ / *best, target);
    return true;
  }
  std::string describe() const override { return root_.string(); }

 private:
  fs::path root_;
  std::vector<std::string> files_;
};

class ZipSource : public Source {
 public:
  explicit ZipSource(const fs::path& path) : path_(path) {
    int err = 0;
    zip_ = zip_open(path.c_str(), ZIP_RDONLY, &err);
    if (!zip_) {
      zip_error_t e;
      zip_error_init_with_code(&e, err);
      const std::string why = zip_error_strerror(&e);
      zip_error_fini(&e);
      throw IoError(fmt::format("{}: not a readable zip: {}", path.string(), why));
    }
    const zip_int64_t n = zip_get_num_entries(zip_, 0);
    for (zip_int64_t i = 0; i < n; ++i)
      if (const char* name = zip_get_name(zip_, static_cast<zip_uint64_t>(i), 0);
          name && !ends_with(name, "/"))
        entries_.emplace_back(name, i);
  }
  ~ZipSource() override {
    if (zip_) zip_discard(zip_);
  }
  ZipSource(const ZipSource&) = delete;
  ZipSource& operator=(const ZipSource&) = delete;
  bool get(const AssetFile& f, const fs::path& target) override {
    const std::pair<std::string, zip_int64_t>* best = nullptr;
    for (const auto& e : entries_)
      if (names_file(e.first, f) && (!best || e.first.size() < best->first.size())) best = &e;
    if (!best) return false;
    std::error_code ec;
    fs::create_directories(target.parent_path(), ec);
    const fs::path part = part_of(target);
    zip_file_t* zf = zip_fopen_index(zip_, static_cast<zip_uint64_t>(best->second), 0);
    SCULPTOR_CHECK(zf != nullptr, IoError, "{}: cannot open member {}: {}", path_.string(),
                   best->first, zip_strerror(zip_));
    std::ofstream out(part, std::ios::binary | std::ios::trunc);
    std::vector<char> buf(std::size_t{1} << 20);
    zip_int64_t got = 0;
    while ((got = zip_fread(zf, buf.data(), buf.size())) > 0)
      out.write(buf.data(), static_cast<std::streamsize>(got));
    zip_fclose(zf);
    out.close();
    SCULPTOR_CHECK(got == 0, IoError, "{}: member {} is damaged", path_.string(), best->first);
    SCULPTOR_CHECK(out.good(), IoError, "{}: write failed (disk full?)", part.string());
    move_into_place(part, target);
    return true;
  }
  std::string describe() const override { return path_.string(); }

 private:
  fs::path path_;
  zip_t* zip_ = nullptr;
  std::vector<std::pair<std::string, zip_int64_t>> entries_;
};

class FileSource : public Source {
 public:
  explicit FileSource(fs::path path) : path_(std::move(path)) {}
  bool get(const AssetFile&, const fs::path& target) override {
    copy_checked(path_, target);
    return true;
  }
  std::string describe() const override { return path_.string(); }

 private:
  fs::path path_;
};

std::uint64_t size_of(const fs::path& p) {
  std::error_code ec;
  const auto n = fs::file_size(p, ec);
  return ec ? 0 : n;
}

std::uint64_t folder_bytes(const fs::path& dir) {
  std::uint64_t n = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
    if (it->is_regular_file(ec)) n += size_of(it->path());
  return n;
}

std::string utc_now() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

InstallReport read_manifest(const Asset& a, const fs::path& folder) {
  InstallReport r;
  r.name = a.name;
  r.folder = folder;
  r.already_installed = true;
  try {
    const nlohmann::json m = nlohmann::json::parse(read_file_bytes(folder / kManifest));
    r.source = m.at("source").get<std::string>();
    for (const auto& f : m.at("files"))
      r.files.push_back({f.at("path").get<std::string>(), f.at("sha256").get<std::string>(),
                         f.at("bytes").get<std::uint64_t>(), f.at("pinned").get<bool>()});
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(fmt::format("{}: {}", (folder / kManifest).string(), e.what()));
  }
  return r;
}

}  // namespace

InstallReport fetch_asset(const Asset& a, const FetchOptions& o) {
  const fs::path root = o.root.empty() ? assets_dir() : o.root;
  const fs::path final_dir = root / a.folder;
  std::error_code ec;
  if (!o.force && fs::is_regular_file(final_dir / kManifest, ec))
    return read_manifest(a, final_dir);
  const bool single = a.files.size() == 1;
  SCULPTOR_CHECK(
      o.sha256.empty() || single, InvalidArgument,
      "--sha256 applies to an asset of one file; '{}' has {} (their hashes are built in)", a.name,
      a.files.size());
  SCULPTOR_CHECK(
      o.sha256.empty() || (o.sha256.size() == 64 &&
                           o.sha256.find_first_not_of("0123456789abcdef") == std::string::npos),
      InvalidArgument, "--sha256 '{}': expected 64 lower-case hex digits", o.sha256);

  const fs::path work = root / ".partial" / a.name, tree = work / "tree";
  fs::create_directories(tree, ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot create: {}", tree.string(), ec.message());

  InstallReport report;
  report.name = a.name;
  report.folder = final_dir;
  DownloadOptions dl;
  dl.connect_timeout_s = o.connect_timeout_s;
  dl.stall_timeout_s = o.stall_timeout_s;

  // Where the files come from.
  std::unique_ptr<Source> source;
  std::string base_url = a.base_url;
  if (!o.from.empty()) {
    SCULPTOR_CHECK(fs::exists(o.from, ec), IoError, "--from {}: no such file or folder",
                   o.from.string());
    if (fs::is_directory(o.from, ec)) {
      source = std::make_unique<FolderSource>(o.from);
    } else if (lower_extension(o.from) == "zip") {
      source = std::make_unique<ZipSource>(o.from);
    } else {
      SCULPTOR_CHECK(
          single, InvalidArgument,
          "--from {}: '{}' has {} files; give the downloaded folder or .zip instead of one file",
          o.from.string(), a.name, a.files.size());
      source = std::make_unique<FileSource>(o.from);
    }
    report.source = fs::absolute(o.from).string();
  } else if (!a.archive_url.empty()) {
    const std::string url = o.url.empty() ? a.archive_url : o.url;
    const fs::path zip = work / "archive.zip";
    if (!fs::is_regular_file(zip, ec)) {
      spdlog::info("assets: {} <- {}", a.name, url);
      download_file(url, zip, dl);
    }
    source = std::make_unique<ZipSource>(zip);
    report.source = url;
  } else {
    if (!o.url.empty()) base_url = o.url;
    report.source = base_url;
  }
  auto url_of = [&](const AssetFile& f) {
    if (single && !o.url.empty() && !ends_with(o.url, "/")) return o.url;
    return ends_with(base_url, "/") ? base_url + f.source : base_url + "/" + f.source;
  };

  // ICT: a folder or zip that already holds the packed shapes (../shared/data/ict-facekit) needs
  // no OBJs.
  bool pack = a.pack != PackStep::None;
  const AssetFile packed{kIctShapesFile, kIctShapesFile, "", true};
  if (pack && source) {
    const fs::path target = tree / kIctShapesFile;
    if (fs::is_regular_file(target, ec) || source->get(packed, target)) pack = false;
  }

  std::vector<const AssetFile*> wanted;
  for (const AssetFile& f : a.files)
    if (pack || !f.pack_input) wanted.push_back(&f);
  ProgressTask progress(fmt::format("assets {}", a.name), static_cast<std::int64_t>(wanted.size()));
  for (const AssetFile* f : wanted) {
    const fs::path target = tree / f->dest;
    const std::string expected = single && !o.sha256.empty() ? o.sha256 : f->sha256;
    // Kept from an interrupted run: checked again below.
    if (!fs::is_regular_file(target, ec)) {
      bool got = false;
      if (source) {
        got = source->get(*f, target);
      } else {
        const std::string url = url_of(*f);
        spdlog::debug("assets: {} <- {}", f->dest, url);
        try {
          DownloadOptions d = dl;
          d.sha256 = expected;
          download_file(url, target, d);
          got = true;
        } catch (const IoError& e) {
          if (!f->optional) throw;
          spdlog::info("assets: {}: optional {} not fetched ({})", a.name, f->dest, e.what());
        }
      }
      if (!got) {
        SCULPTOR_CHECK(f->optional, IoError, "{}: {} holds no {} (looked for '{}' and '{}')",
                       a.name, source ? source->describe() : report.source, f->dest, f->source,
                       f->dest);
        report.skipped.push_back(f->dest);
        progress.advance();
        continue;
      }
    }
    const std::string sha = sha256_of_file(target);
    if (!expected.empty() && sha != expected) {
      fs::remove(target, ec);
      throw IoError(fmt::format(
          "{}: {} has SHA-256 {}, expected {}: not the file this build knows (removed it "
          "from {}){}",
          a.name, f->dest, sha, expected, tree.string(),
          single ? fmt::format("; if it is a newer release you trust, pass --sha256 {}", sha)
                 : ""));
    }
    if (!f->pack_input) report.files.push_back({f->dest, sha, size_of(target), !expected.empty()});
    progress.advance();
  }

  if (a.pack == PackStep::IctFaceKitShapes) {
    if (pack) {
      spdlog::info("assets: packing {} OBJ files into {}", wanted.size() - 3, kIctShapesFile);
      pack_ict_facekit_shapes(tree, tree / kIctShapesFile);
      fs::remove_all(tree / "FaceXModel", ec);
    }
    const fs::path npz = tree / kIctShapesFile;
    report.files.push_back({kIctShapesFile, sha256_of_file(npz), size_of(npz), false});
  }

  nlohmann::json m = {{"name", a.name},
                      {"title", a.title},
                      {"licence", a.licence},
                      {"homepage", a.homepage},
                      {"source", report.source},
                      {"installed_utc", utc_now()},
                      {"files", nlohmann::json::array()},
                      {"skipped", report.skipped}};
  for (const InstalledFile& f : report.files)
    m["files"].push_back(
        {{"path", f.path}, {"sha256", f.sha256}, {"bytes", f.bytes}, {"pinned", f.pinned}});
  write_bytes_atomic(tree / kManifest, m.dump(2));

  // Into place: the old folder aside, the new one in, the old one removed.
  fs::create_directories(final_dir.parent_path(), ec);
  const fs::path old = work.parent_path() / (a.name + ".old");
  fs::remove_all(old, ec);
  if (fs::exists(final_dir, ec)) {
    fs::rename(final_dir, old, ec);
    SCULPTOR_CHECK(!ec, IoError, "{}: cannot move the old install aside: {}", final_dir.string(),
                   ec.message());
  }
  fs::rename(tree, final_dir, ec);
  SCULPTOR_CHECK(!ec, IoError, "{} -> {}: cannot move into place: {}", tree.string(),
                 final_dir.string(), ec.message());
  fs::remove_all(old, ec);
  fs::remove_all(work, ec);
  return report;
}

std::vector<AssetStatus> list_assets(const fs::path& root_in) {
  const fs::path root = root_in.empty() ? assets_dir() : root_in;
  std::vector<AssetStatus> out;
  for (const Asset& a : catalog()) {
    AssetStatus s;
    s.asset = &a;
    s.folder = root / a.folder;
    std::error_code ec;
    s.installed = fs::is_regular_file(s.folder / kManifest, ec);
    if (s.installed) {
      s.installed_from = read_manifest(a, s.folder).source;
      s.bytes = folder_bytes(s.folder);
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace sculptor::assets
