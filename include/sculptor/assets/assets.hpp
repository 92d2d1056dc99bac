#pragma once
// Public assets the model and the real templates are made from, fetched from their original
// sources into the cache (docs/assets.md): the official SCULPTOR model (paradict.npy),
// ICT-FaceKit, the MakeHuman skin textures and ArtiSynth's dynjaw skull. The cache folder
// (assets_dir()) is laid out as ../shared/data is (ict-facekit/, skull/artisynth/dynjaw/,
// texture/makehuman/, plus official/), so that it serves as a data root for the real templates.
//
// Every install is checked (SHA-256 of each file where this build knows it), resumable (a
// download continues from its .part file with an HTTP Range request) and atomic (the files are
// gathered in a staging folder that is renamed into place when all are there and checked).
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace sculptor::assets {

struct AssetFile {
  std::string dest;  // path inside the asset's folder
  // Per-file assets: the path appended to Asset::base_url. Archive assets: the member's path
  // inside the archive below its top folder, or "*/tail" for any member ending in "/tail".
  std::string source;
  std::string sha256;       // expected, lower-case hex; empty: not known to this build (recorded)
  bool optional = false;    // missing upstream: skipped with a note
  bool pack_input = false;  // read by the asset's pack step, then removed (ICT's 153 OBJs)
};

enum class PackStep {
  None,
  // ICT-FaceKit: the neutral, 100 identity and 53 expression OBJs -> ict_facekit_shapes.npz
  // (float32 `neutral` [V,3], `identity` [100,V,3], `expression` [53,V,3], expression order of
  // vertex_indices.json "expressions"), what learning::read_ict_facekit reads.
  IctFaceKitShapes,
};

struct Asset {
  std::string name;  // the command's word: official, ict-facekit, makehuman, artisynth
  std::string title, licence, homepage;
  std::filesystem::path folder;  // under assets_dir()
  std::string base_url;          // per-file assets: each file at base_url + source
  std::string archive_url;       // archive assets: one zip holding every file
  std::vector<AssetFile> files;
  PackStep pack = PackStep::None;
  std::string note;  // shown by `sculptor assets list`
};

// The four assets, in the order `sculptor assets list` shows them.
const std::vector<Asset>& catalog();
// Throws InvalidArgument naming the known assets.
const Asset& find_asset(const std::string& name);

// cache_dir() / "assets" (or `root` where a function takes one).
std::filesystem::path assets_dir();
// The official model once fetched: assets_dir() / "official" / "paradict.npy" (may not exist).
std::filesystem::path official_model_path();

struct FetchOptions {
  // Overrides the source: a base URL for per-file assets (a URL not ending in '/' is the file
  // itself when the asset has one file), the archive's URL for archive assets.
  std::string url;
  // Offline install: a file, a folder or a .zip already downloaded (found by source path, by
  // file name or by the installed name).
  std::filesystem::path from;
  // Expected SHA-256 of the asset's single file (a mirror or a newer release); empty: the
  // catalog's.
  std::string sha256;
  std::filesystem::path root;  // empty: assets_dir()
  bool force = false;          // reinstall when already installed
  long connect_timeout_s = 30;
  long stall_timeout_s = 60;  // give up when no byte arrives for this long
};

struct InstalledFile {
  std::string path;  // inside the asset folder
  std::string sha256;
  std::uint64_t bytes = 0;
  bool pinned = false;  // its SHA-256 was checked against a known value
};

struct InstallReport {
  std::string name;
  std::filesystem::path folder;
  std::string source;  // URL or --from path
  std::vector<InstalledFile> files;
  std::vector<std::string> skipped;  // optional files not found upstream
  bool already_installed = false;    // nothing was done
};

// Fetches (or, with options.from, installs) one asset into root/asset.folder. Throws IoError
// (network, disk, checksum: a mismatching file is removed and named with both hashes),
// FormatError (a pack step's input) or InvalidArgument (an option that does not apply).
InstallReport fetch_asset(const Asset& asset, const FetchOptions& options = {});

struct AssetStatus {
  const Asset* asset = nullptr;
  std::filesystem::path folder;
  bool installed = false;      // its manifest.json is there
  std::string installed_from;  // the manifest's source
  std::uint64_t bytes = 0;
};
std::vector<AssetStatus> list_assets(const std::filesystem::path& root = {});

// Downloads `url` to `dest` through dest + ".part": continues a .part left by an interrupted
// run (HTTP Range; restarts when the server ignores it), checks the SHA-256 when `sha256` is not
// empty (a mismatch removes the .part and throws IoError with both hashes), renames into place.
// Returns the file's SHA-256. file:// URLs work as well (libcurl).
struct DownloadOptions {
  std::string sha256;
  long connect_timeout_s = 30;
  long stall_timeout_s = 60;
};
std::string download_file(const std::string& url, const std::filesystem::path& dest,
                          const DownloadOptions& options = {});

// libcurl's version text, for `sculptor --version`.
std::string curl_version_text();

}  // namespace sculptor::assets
