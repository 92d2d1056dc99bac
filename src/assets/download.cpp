// HTTP(S) download with libcurl: resumable through a .part file, checked, renamed into place.
#include <curl/curl.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <memory>
#include <mutex>
#include <system_error>

#include "sculptor/assets/assets.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/core/progress.hpp"

namespace sculptor::assets {
namespace fs = std::filesystem;
namespace {

void global_init() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

struct Transfer {
  std::FILE* file = nullptr;
  fs::path part;
  CURL* curl = nullptr;
  std::uint64_t offset = 0;  // bytes of the .part kept from an earlier run
  bool decided = false;      // the response code was seen
  bool restart = false;      // the server sent the whole file instead of the range
  std::uint64_t written = 0;
  std::unique_ptr<ProgressTask> progress;
  std::int64_t reported = 0;  // bytes told to `progress`
};

std::size_t on_data(char* data, std::size_t size, std::size_t n, void* user) {
  auto* t = static_cast<Transfer*>(user);
  if (!t->decided) {
    long code = 0;
    curl_easy_getinfo(t->curl, CURLINFO_RESPONSE_CODE, &code);
    t->decided = true;
    // 200 to a range request: the server ignored Range; start the .part over.
    if (t->offset > 0 && code == 200) {
      t->restart = true;
      t->file = std::freopen(t->part.c_str(), "wb", t->file);
      if (!t->file) return 0;
      t->offset = 0;
    }
  }
  const std::size_t bytes = size * n;
  if (std::fwrite(data, 1, bytes, t->file) != bytes) return 0;  // disk full: abort the transfer
  t->written += bytes;
  return bytes;
}

int on_progress(void* user, curl_off_t total, curl_off_t now, curl_off_t, curl_off_t) {
  auto* t = static_cast<Transfer*>(user);
  if (!t->progress && total > 0)
    t->progress = std::make_unique<ProgressTask>(
        fmt::format("download {}", t->part.filename().replace_extension("").string()),
        static_cast<std::int64_t>(t->offset) + total);
  if (t->progress) {
    static_assert(sizeof(curl_off_t) == sizeof(std::int64_t));
    const std::int64_t target = static_cast<std::int64_t>(t->offset) + now;
    if (target > t->reported) {
      t->progress->advance(target - t->reported);
      t->reported = target;
    }
  }
  return 0;
}

std::uint64_t size_or_zero(const fs::path& p) {
  std::error_code ec;
  const auto n = fs::file_size(p, ec);
  return ec ? 0 : n;
}

}  // namespace

std::string curl_version_text() {
  return curl_version();
}

std::string download_file(const std::string& url, const fs::path& dest, const DownloadOptions& o) {
  global_init();
  std::error_code ec;
  if (dest.has_parent_path()) fs::create_directories(dest.parent_path(), ec);
  SCULPTOR_CHECK(!ec, IoError, "{}: cannot create the folder: {}", dest.parent_path().string(),
                 ec.message());
  fs::path part = dest;
  part += ".part";
  for (int attempt = 0; attempt < 2; ++attempt) {
    Transfer t;
    t.part = part;
    t.offset = size_or_zero(part);
    t.file = std::fopen(part.c_str(), t.offset > 0 ? "ab" : "wb");
    SCULPTOR_CHECK(t.file != nullptr, IoError, "{}: cannot open for writing", part.string());
    const std::unique_ptr<CURL, decltype(&curl_easy_cleanup)> curl(curl_easy_init(),
                                                                   &curl_easy_cleanup);
    SCULPTOR_CHECK(curl != nullptr, IoError, "{}: libcurl could not start", url);
    t.curl = curl.get();
    char error[CURL_ERROR_SIZE] = {0};
    std::string range;
    curl_easy_setopt(t.curl, CURLOPT_URL, url.c_str());
    curl_easy_setopt(t.curl, CURLOPT_FOLLOWLOCATION, 1L);
    curl_easy_setopt(t.curl, CURLOPT_MAXREDIRS, 10L);
    curl_easy_setopt(t.curl, CURLOPT_FAILONERROR, 1L);
    curl_easy_setopt(t.curl, CURLOPT_ERRORBUFFER, error);
    curl_easy_setopt(t.curl, CURLOPT_USERAGENT,
                     "sculptor (https://github.com/sculptor2022/sculptor assets)");
    curl_easy_setopt(t.curl, CURLOPT_CONNECTTIMEOUT, o.connect_timeout_s);
    curl_easy_setopt(t.curl, CURLOPT_LOW_SPEED_LIMIT, 1L);
    curl_easy_setopt(t.curl, CURLOPT_LOW_SPEED_TIME, o.stall_timeout_s);
    curl_easy_setopt(t.curl, CURLOPT_WRITEFUNCTION, on_data);
    curl_easy_setopt(t.curl, CURLOPT_WRITEDATA, &t);
    curl_easy_setopt(t.curl, CURLOPT_NOPROGRESS, 0L);
    curl_easy_setopt(t.curl, CURLOPT_XFERINFOFUNCTION, on_progress);
    curl_easy_setopt(t.curl, CURLOPT_XFERINFODATA, &t);
    if (t.offset > 0) {
      spdlog::info("download: {} continues at byte {}", url, t.offset);
      // CURLOPT_RANGE rather than RESUME_FROM: a server that answers 200 (the whole file) is then
      // taken as a restart (on_data) instead of an error.
      range = fmt::format("{}-", t.offset);
      curl_easy_setopt(t.curl, CURLOPT_RANGE, range.c_str());
    }
    const CURLcode rc = curl_easy_perform(t.curl);
    long code = 0;
    curl_easy_getinfo(t.curl, CURLINFO_RESPONSE_CODE, &code);
    t.progress.reset();
    const bool closed = t.file != nullptr && std::fclose(t.file) == 0;
    t.file = nullptr;
    // 416: the range starts at or after the end, i.e. the .part may already be whole; the
    // checksum below decides.
    const bool whole_already = rc == CURLE_HTTP_RETURNED_ERROR && code == 416 && t.offset > 0;
    if (rc != CURLE_OK && !whole_already) {
      const std::string why = error[0] ? error : curl_easy_strerror(rc);
      const std::uint64_t kept = size_or_zero(part);
      if (code >= 400 || kept == 0) fs::remove(part, ec);
      throw IoError(fmt::format(
          "download {}: {}{}{}", url, why, code > 0 ? fmt::format(" (HTTP {})", code) : "",
          code < 400 && kept > 0
              ? fmt::format("; {} bytes kept in {}: run the same command again to resume", kept,
                            part.string())
              : ""));
    }
    SCULPTOR_CHECK(closed, IoError, "{}: write failed (disk full?)", part.string());
    const std::string got = sha256_of_file(part);
    if (!o.sha256.empty() && got != o.sha256) {
      fs::remove(part, ec);
      // A stale .part from another version of the file: once more from the start.
      if (t.offset > 0 && attempt == 0) {
        spdlog::warn("download: {}: the continued file has SHA-256 {}, expected {}; starting over",
                     url, got, o.sha256);
        continue;
      }
      throw IoError(
          fmt::format("download {}: SHA-256 {}, expected {} (the file is not the one this build "
                      "knows; removed it). A changed upstream or a mirror: check it and pass "
                      "--sha256 {}",
                      url, got, o.sha256, got));
    }
    fs::rename(part, dest, ec);
    SCULPTOR_CHECK(!ec, IoError, "{}: cannot rename into place: {}", dest.string(), ec.message());
    return got;
  }
  throw IoError(fmt::format("download {}: failed twice", url));
}

}  // namespace sculptor::assets
