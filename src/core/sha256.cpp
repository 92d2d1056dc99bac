// SHA-256 of a file (OpenSSL's EVP interface), read in 1 MiB pieces so that a large download
// is never held in memory.
#include <openssl/evp.h>

#include <fstream>
#include <memory>
#include <vector>

#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor {

std::string sha256_of_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  SCULPTOR_CHECK(in.good(), IoError, "{}: cannot open for reading (SHA-256)", path.string());
  const std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx(EVP_MD_CTX_new(),
                                                                    &EVP_MD_CTX_free);
  SCULPTOR_CHECK(ctx && EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) == 1, IoError,
                 "{}: SHA-256 failed to start", path.string());
  std::vector<char> buf(std::size_t{1} << 20);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const std::streamsize n = in.gcount();
    if (n > 0)
      SCULPTOR_CHECK(EVP_DigestUpdate(ctx.get(), buf.data(), static_cast<std::size_t>(n)) == 1,
                     IoError, "{}: SHA-256 failed", path.string());
  }
  SCULPTOR_CHECK(in.eof(), IoError, "{}: read error (SHA-256)", path.string());
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  SCULPTOR_CHECK(EVP_DigestFinal_ex(ctx.get(), md, &len) == 1, IoError, "{}: SHA-256 failed",
                 path.string());
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  for (unsigned int i = 0; i < len; ++i) {
    hex += kHex[md[i] >> 4];
    hex += kHex[md[i] & 15];
  }
  return hex;
}

}  // namespace sculptor
