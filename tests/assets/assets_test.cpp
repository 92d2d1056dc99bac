// Fetching assets from a local HTTP server (cpp-httplib on 127.0.0.1, a free port; no network):
// a checked download, a refused checksum, an interrupted download resumed with a Range request,
// installs from a folder and from a zip, ICT-FaceKit's pack step.
#include "sculptor/assets/assets.hpp"

#include <gtest/gtest.h>
#include <httplib.h>
#include <unistd.h>
#include <zip.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <random>
#include <thread>

#include "../../src/assets/ict_pack.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/npz.hpp"

namespace sculptor::assets {
namespace {
namespace fs = std::filesystem;

std::string random_bytes(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::string s(n, '\0');
  for (char& c : s) c = static_cast<char>(rng() & 0xff);
  return s;
}

std::string sha_of(const std::string& bytes, const fs::path& scratch) {
  write_bytes_atomic(scratch, bytes);
  const std::string h = sha256_of_file(scratch);
  fs::remove(scratch);
  return h;
}

// A server holding files by path; can cut the first response of a file after half its bytes.
class Server {
 public:
  Server() {
    server_.Get(R"(/(.+))", [this](const httplib::Request& req, httplib::Response& res) {
      const std::string path = req.matches[1];
      std::lock_guard<std::mutex> lock(mutex_);
      if (req.has_header("Range")) ranges_.push_back(req.get_header_value("Range"));
      const auto it = files_.find(path);
      if (it == files_.end()) {
        res.status = 404;
        return;
      }
      if (cut_.count(path) && cut_[path]) {
        cut_[path] = false;
        const std::string half = it->second.substr(0, it->second.size() / 2);
        const std::size_t size = it->second.size();
        // Announces the whole length, sends half, then drops the connection.
        res.set_content_provider(size, "application/octet-stream",
                                 [half](std::size_t offset, std::size_t, httplib::DataSink& sink) {
                                   if (offset < half.size())
                                     sink.write(half.data() + offset, half.size() - offset);
                                   return offset < half.size();
                                 });
        return;
      }
      res.set_content(it->second, "application/octet-stream");  // httplib answers Range with 206
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    while (!server_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~Server() {
    server_.stop();
    thread_.join();
  }
  void put(const std::string& path, const std::string& bytes, bool cut_first = false) {
    std::lock_guard<std::mutex> lock(mutex_);
    files_[path] = bytes;
    cut_[path] = cut_first;
  }
  std::string url(const std::string& path = "") const {
    return fmt::format("http://127.0.0.1:{}/{}", port_, path);
  }
  std::vector<std::string> ranges() {
    std::lock_guard<std::mutex> lock(mutex_);
    return ranges_;
  }

 private:
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
  std::mutex mutex_;
  std::map<std::string, std::string> files_;
  std::map<std::string, bool> cut_;
  std::vector<std::string> ranges_;
};

class Assets : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            fmt::format("sculptor_assets_{}_{}", getpid(),
                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }
  FetchOptions options() const {
    FetchOptions o;
    o.root = root_ / "cache";
    o.connect_timeout_s = 5;
    o.stall_timeout_s = 5;
    return o;
  }
  fs::path root_;
};

Asset two_file_asset(const std::string& base, const std::string& sha_a, const std::string& sha_b) {
  Asset a;
  a.name = "fixture";
  a.folder = "nested/fixture";
  a.base_url = base;
  a.files = {{"a.bin", "dir/a.bin", sha_a}, {"sub/b.txt", "*/b.txt", sha_b}};
  return a;
}

TEST_F(Assets, CatalogNamesTheFourAssetsWithSourcesAndKnownHashes) {
  ASSERT_EQ(catalog().size(), 4u);
  for (const char* n : {"official", "ict-facekit", "makehuman", "artisynth"}) {
    const Asset& a = find_asset(n);
    EXPECT_FALSE(a.base_url.empty() && a.archive_url.empty()) << n;
    EXPECT_FALSE(a.licence.empty()) << n;
    int pinned = 0;
    for (const AssetFile& f : a.files) pinned += f.sha256.size() == 64;
    EXPECT_GE(pinned, 1) << n;
  }
  EXPECT_EQ(find_asset("official").files.at(0).sha256,
            "43b0773ef04c20afd12789d68c492115d6ffe11038d600eb9b989a4af4c91f00");
  // 3 + 100 identities + 53 expressions
  EXPECT_EQ(find_asset("ict-facekit").files.size(), 156u);
  EXPECT_THROW(find_asset("flame"), InvalidArgument);
}

TEST_F(Assets, FetchesCheckedFilesIntoTheirFolderWithAManifest) {
  Server server;
  const std::string a = random_bytes(300000, 1), b = "hello\n";
  server.put("dir/a.bin", a);
  server.put("b.txt", b);
  Asset asset = two_file_asset(server.url(), sha_of(a, root_ / "x"), sha_of(b, root_ / "y"));
  asset.files[1].source = "b.txt";
  const InstallReport r = fetch_asset(asset, options());
  EXPECT_FALSE(r.already_installed);
  const fs::path dir = root_ / "cache" / "nested" / "fixture";
  EXPECT_EQ(read_file_bytes(dir / "a.bin"), a);
  EXPECT_EQ(read_file_bytes(dir / "sub" / "b.txt"), b);
  ASSERT_EQ(r.files.size(), 2u);
  EXPECT_TRUE(r.files[0].pinned && r.files[1].pinned);
  EXPECT_TRUE(fs::is_regular_file(dir / "manifest.json"));
  EXPECT_FALSE(fs::exists(root_ / "cache" / ".partial" / "fixture"));  // the staging folder is gone
  // Installed: a second fetch does nothing; --force fetches again.
  EXPECT_TRUE(fetch_asset(asset, options()).already_installed);
  FetchOptions force = options();
  force.force = true;
  EXPECT_FALSE(fetch_asset(asset, force).already_installed);
  EXPECT_EQ(read_file_bytes(dir / "a.bin"), a);
}

TEST_F(Assets, RefusesAFileWhoseChecksumDiffers) {
  Server server;
  server.put("paradict.npy", random_bytes(5000, 2));
  FetchOptions o = options();
  o.url = server.url();
  try {
    fetch_asset(find_asset("official"), o);  // the catalog's hash is the real release's
    FAIL() << "no error";
  } catch (const IoError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("SHA-256"), std::string::npos) << m;
    EXPECT_NE(m.find("43b0773ef04c20afd12789d68c492115d6ffe11038d600eb9b989a4af4c91f00"),
              std::string::npos)
        << m;
    EXPECT_NE(m.find("--sha256"), std::string::npos) << m;
  }
  EXPECT_FALSE(fs::exists(root_ / "cache" / "official"));  // nothing installed
  EXPECT_FALSE(
      fs::exists(root_ / "cache" / ".partial" / "official" / "tree" / "paradict.npy.part"));
}

TEST_F(Assets, OneFileAssetTakesAnotherUrlAndHash) {
  Server server;
  const std::string bytes = random_bytes(4096, 3);
  server.put("mirror/model.npy", bytes);
  FetchOptions o = options();
  o.url = server.url("mirror/model.npy");  // not ending in '/': the file itself
  o.sha256 = sha_of(bytes, root_ / "x");
  fetch_asset(find_asset("official"), o);
  EXPECT_EQ(read_file_bytes(root_ / "cache" / "official" / "paradict.npy"), bytes);
  FetchOptions bad = options();
  bad.sha256 = "abc";
  bad.force = true;
  EXPECT_THROW(fetch_asset(find_asset("official"), bad), InvalidArgument);
  bad.sha256 = std::string(64, 'a');
  EXPECT_THROW(fetch_asset(find_asset("artisynth"), bad), InvalidArgument);  // six files
}

TEST_F(Assets, InterruptedDownloadResumesWithARangeRequest) {
  Server server;
  const std::string bytes = random_bytes(2000000, 4);
  server.put("big.bin", bytes, /*cut_first=*/true);
  const fs::path dest = root_ / "big.bin";
  DownloadOptions d;
  d.sha256 = sha_of(bytes, root_ / "x");
  d.stall_timeout_s = 5;
  try {
    download_file(server.url("big.bin"), dest, d);
    FAIL() << "the first transfer should have been cut";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("resume"), std::string::npos) << e.what();
  }
  const fs::path part = root_ / "big.bin.part";
  ASSERT_TRUE(fs::exists(part));
  const auto kept = fs::file_size(part);
  EXPECT_EQ(kept, bytes.size() / 2);
  EXPECT_FALSE(fs::exists(dest));  // never a half file under the real name
  EXPECT_EQ(download_file(server.url("big.bin"), dest, d), d.sha256);
  EXPECT_EQ(read_file_bytes(dest), bytes);
  EXPECT_FALSE(fs::exists(part));
  const std::vector<std::string> ranges = server.ranges();
  ASSERT_EQ(ranges.size(), 1u);
  EXPECT_EQ(ranges[0], fmt::format("bytes={}-", kept));
}

TEST_F(Assets, AStalePartFileIsStartedOver) {
  Server server;
  const std::string bytes = random_bytes(100000, 5);
  server.put("f.bin", bytes);
  write_bytes_atomic(root_ / "f.bin.part", random_bytes(1000, 6));  // from another version
  DownloadOptions d;
  d.sha256 = sha_of(bytes, root_ / "x");
  download_file(server.url("f.bin"), root_ / "f.bin", d);
  EXPECT_EQ(read_file_bytes(root_ / "f.bin"), bytes);
}

TEST_F(Assets, MissingFileIsAClearError) {
  Server server;
  try {
    download_file(server.url("nothing.bin"), root_ / "nothing.bin");
    FAIL();
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("404"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(root_ / "nothing.bin.part"));
}

TEST_F(Assets, OptionalFilesMissingUpstreamAreSkipped) {
  Server server;
  const std::string a = "A";
  server.put("dir/a.bin", a);
  Asset asset = two_file_asset(server.url(), sha_of(a, root_ / "x"), "");
  asset.files[1].source = "b.txt";
  asset.files[1].optional = true;
  const InstallReport r = fetch_asset(asset, options());
  ASSERT_EQ(r.skipped.size(), 1u);
  EXPECT_EQ(r.skipped[0], "sub/b.txt");
}

TEST_F(Assets, InstallsFromADownloadedFolder) {
  const std::string a = random_bytes(1000, 7), b = "b\n";
  fs::create_directories(root_ / "dl" / "repo-main" / "dir");
  fs::create_directories(root_ / "dl" / "repo-main" / "deep" / "er");
  write_bytes_atomic(root_ / "dl" / "repo-main" / "dir" / "a.bin", a);
  write_bytes_atomic(root_ / "dl" / "repo-main" / "deep" / "er" / "b.txt", b);
  const Asset asset =
      two_file_asset("http://127.0.0.1:1/unused/", sha_of(a, root_ / "x"), sha_of(b, root_ / "y"));
  FetchOptions o = options();
  o.from = root_ / "dl";
  const InstallReport r = fetch_asset(asset, o);
  EXPECT_EQ(read_file_bytes(root_ / "cache" / "nested" / "fixture" / "sub" / "b.txt"), b);
  EXPECT_EQ(r.source, fs::absolute(root_ / "dl").string());
  // A wrong file in the folder is refused and nothing is installed.
  write_bytes_atomic(root_ / "dl" / "repo-main" / "dir" / "a.bin", "changed");
  o.force = true;
  EXPECT_THROW(fetch_asset(asset, o), IoError);
  EXPECT_EQ(read_file_bytes(root_ / "cache" / "nested" / "fixture" / "a.bin"),
            a);  // the old install stays
}

TEST_F(Assets, InstallsFromADownloadedZip) {
  const std::string a = random_bytes(50000, 8), b = "bee\n";
  const fs::path zip = root_ / "repo-HEAD.zip";
  int err = 0;
  zip_t* z = zip_open(zip.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  ASSERT_NE(z, nullptr);
  zip_add_dir(z, "repo-HEAD/");
  zip_file_add(z, "repo-HEAD/dir/a.bin", zip_source_buffer(z, a.data(), a.size(), 0),
               ZIP_FL_OVERWRITE);
  zip_file_add(z, "repo-HEAD/x/y/b.txt", zip_source_buffer(z, b.data(), b.size(), 0),
               ZIP_FL_OVERWRITE);
  ASSERT_EQ(zip_close(z), 0);
  const Asset asset =
      two_file_asset("http://127.0.0.1:1/unused/", sha_of(a, root_ / "x"), sha_of(b, root_ / "y"));
  FetchOptions o = options();
  o.from = zip;
  fetch_asset(asset, o);
  EXPECT_EQ(read_file_bytes(root_ / "cache" / "nested" / "fixture" / "a.bin"), a);
  EXPECT_EQ(read_file_bytes(root_ / "cache" / "nested" / "fixture" / "sub" / "b.txt"), b);
  // The same zip from the server as an archive asset.
  Server server;
  server.put("archive.zip", read_file_bytes(zip));
  Asset archived = asset;
  archived.name = "fixture-archive";
  archived.folder = "archived";
  archived.base_url.clear();
  archived.archive_url = server.url("archive.zip");
  fetch_asset(archived, options());
  EXPECT_EQ(read_file_bytes(root_ / "cache" / "archived" / "sub" / "b.txt"), b);
}

TEST_F(Assets, ListShowsWhatIsInstalled) {
  FetchOptions o = options();
  const std::vector<AssetStatus> before = list_assets(o.root);
  ASSERT_EQ(before.size(), 4u);
  for (const AssetStatus& s : before) EXPECT_FALSE(s.installed);
  const std::string bytes = "npy";
  write_bytes_atomic(root_ / "paradict.npy", bytes);
  o.from = root_ / "paradict.npy";
  o.sha256 = sha256_of_file(o.from);
  fetch_asset(find_asset("official"), o);
  const std::vector<AssetStatus> after = list_assets(o.root);
  EXPECT_TRUE(after[0].installed);
  EXPECT_EQ(after[0].installed_from, fs::absolute(root_ / "paradict.npy").string());
  EXPECT_FALSE(after[1].installed);
}

void write_obj(const fs::path& p, const std::vector<float>& v) {
  std::ofstream out(p);
  out << "# fixture\nmtllib x.mtl\n";
  for (std::size_t i = 0; i < v.size(); i += 3)
    out << "v " << v[i] << " " << v[i + 1] << " " << v[i + 2] << "\n";
  out << "vt 0 0\nf 1/1 2/1 3/1 4/1\n";
}

TEST_F(Assets, PacksIctFaceKitObjFilesIntoTheShapesNpz) {
  const fs::path dir = root_ / "ict";
  fs::create_directories(dir / "FaceXModel");
  const std::vector<float> neutral = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0.5f};
  write_obj(dir / "generic_neutral_mesh.obj", neutral);
  std::ofstream(dir / "vertex_indices.json") << R"({"expressions": ["jawOpen", "eyeBlink_L"]})";
  for (int i = 0; i < 100; ++i) {
    std::vector<float> v = neutral;
    v[0] = static_cast<float>(i);
    write_obj(dir / "FaceXModel" / fmt::format("identity{:03d}.obj", i), v);
  }
  for (const char* e : {"jawOpen", "eyeBlink_L"}) {
    std::vector<float> v = neutral;
    v[11] = e[0] == 'j' ? -2.0f : 3.0f;
    write_obj(dir / "FaceXModel" / (std::string(e) + ".obj"), v);
  }
  pack_ict_facekit_shapes(dir, dir / kIctShapesFile);
  const io::NpzArchive npz = io::read_npz(dir / kIctShapesFile);
  EXPECT_EQ(npz.at("neutral").shape, (std::vector<std::int64_t>{4, 3}));
  EXPECT_EQ(npz.at("identity").shape, (std::vector<std::int64_t>{100, 4, 3}));
  EXPECT_EQ(npz.at("expression").shape, (std::vector<std::int64_t>{2, 4, 3}));
  const std::vector<float> id = npz.at("identity").to_vector<float>("identity");
  EXPECT_EQ(id[57 * 12], 57.0f);
  const std::vector<float> ex = npz.at("expression").to_vector<float>("expression");
  EXPECT_EQ(ex[11], -2.0f);  // jawOpen first, as vertex_indices.json orders them
  EXPECT_EQ(ex[12 + 11], 3.0f);
  // A vertex count that differs, and a Git LFS pointer instead of a mesh, are named.
  write_obj(dir / "FaceXModel" / "identity042.obj", {0, 0, 0});
  try {
    pack_ict_facekit_shapes(dir, dir / "x.npz");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("identity042.obj: 1 vertices, the neutral mesh has 4"),
              std::string::npos)
        << e.what();
  }
  std::ofstream(dir / "FaceXModel" / "identity042.obj")
      << "version https://git-lfs.github.com/spec/v1\noid sha256:00\n";
  try {
    pack_ict_facekit_shapes(dir, dir / "x.npz");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("Git LFS pointer"), std::string::npos) << e.what();
  }
}

TEST_F(Assets, IctFromTheSharedDataFolderNeedsNoObjFiles) {
  const fs::path shared = "../shared/data/ict-facekit";
  if (!fs::is_directory(shared)) GTEST_SKIP() << "../shared/data/ict-facekit is absent";
  FetchOptions o = options();
  o.from = shared;
  const InstallReport r = fetch_asset(find_asset("ict-facekit"), o);
  EXPECT_EQ(r.files.size(),
            4u);  // the neutral mesh, vertex_indices.json, LICENSE (checked) + the npz
  int pinned = 0;
  for (const auto& f : r.files) pinned += f.pinned;
  EXPECT_EQ(pinned, 3);
  EXPECT_TRUE(fs::is_regular_file(root_ / "cache" / "ict-facekit" / kIctShapesFile));
}

}  // namespace
}  // namespace sculptor::assets
