// STL (ascii and binary), hand-written: Debian ships no STL library, the format is a flat list of
// triangles, and we need our own corner merging and size checks anyway.
#include <Eigen/Geometry>
#include <array>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include "io/mesh_checks.hpp"
#include "io/text_scan.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/mesh_io.hpp"

namespace sculptor::io {
namespace fs = std::filesystem;
using detail::quote_token;

namespace {

constexpr std::size_t kHeaderBytes = 80;
constexpr std::size_t kTriangleBytes = 50;  // normal, 3 corners (12 float32), attribute uint16

// Merges corners whose positions are exactly equal (-0 and +0 count as equal).
class CornerMerger {
 public:
  explicit CornerMerger(std::size_t expected_corners) {
    // A closed triangle mesh has about one vertex per 6 corners.
    index_.reserve(expected_corners / 6);
    positions_.reserve(expected_corners / 2);
    corners_.reserve(expected_corners);
  }
  int add(double x, double y, double z) {
    const Key key{std::bit_cast<std::uint64_t>(x + 0.0), std::bit_cast<std::uint64_t>(y + 0.0),
                  std::bit_cast<std::uint64_t>(z + 0.0)};
    const auto [it, inserted] = index_.try_emplace(key, static_cast<int>(positions_.size() / 3));
    if (inserted) {
      positions_.push_back(x);
      positions_.push_back(y);
      positions_.push_back(z);
    }
    corners_.push_back(it->second);
    return it->second;
  }
  TriMesh finish() {
    TriMesh mesh;
    mesh.V = detail::to_rows3(positions_);
    mesh.F = detail::to_faces(corners_);
    return mesh;
  }

 private:
  using Key = std::array<std::uint64_t, 3>;
  struct KeyHash {
    std::size_t operator()(const Key& k) const {
      std::uint64_t h = 0x9e3779b97f4a7c15ULL;
      for (std::uint64_t v : k) h = (h ^ v) * 0x100000001b3ULL ^ (h >> 29);
      return static_cast<std::size_t>(h);
    }
  };
  std::unordered_map<Key, int, KeyHash> index_;
  std::vector<double> positions_;
  std::vector<int> corners_;
};

float load_float_le(const char* p) {
  char b[4];
  std::memcpy(b, p, 4);
  if constexpr (std::endian::native == std::endian::big)
    std::swap(b[0], b[3]), std::swap(b[1], b[2]);
  float v;
  std::memcpy(&v, b, 4);
  return v;
}

std::uint32_t load_u32_le(const char* p) {
  const auto* u = reinterpret_cast<const unsigned char*>(p);
  return std::uint32_t{u[0]} | std::uint32_t{u[1]} << 8 | std::uint32_t{u[2]} << 16 |
         std::uint32_t{u[3]} << 24;
}

TriMesh read_binary(std::string_view bytes, const fs::path& path) {
  const std::uint64_t n = load_u32_le(bytes.data() + kHeaderBytes);
  SCULPTOR_CHECK(n * 3 <= static_cast<std::uint64_t>(std::numeric_limits<int>::max()), FormatError,
                 "{}: binary STL declares {} triangles, expected at most {}", path.string(), n,
                 std::numeric_limits<int>::max() / 3);
  CornerMerger merger(static_cast<std::size_t>(n) * 3);
  for (std::uint64_t t = 0; t < n; ++t) {
    const char* p = bytes.data() + kHeaderBytes + 4 + t * kTriangleBytes + 12;
    for (int c = 0; c < 3; ++c) {
      double xyz[3];
      for (int k = 0; k < 3; ++k) {
        xyz[k] = load_float_le(p + 12 * c + 4 * k);
        SCULPTOR_CHECK(std::isfinite(xyz[k]), FormatError,
                       "{}: triangle {} corner {} coordinate {} is {}, expected a finite number",
                       path.string(), t, c, k, xyz[k]);
      }
      merger.add(xyz[0], xyz[1], xyz[2]);
    }
  }
  return merger.finish();
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) !=
        std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

TriMesh read_ascii(std::string_view text, const fs::path& path) {
  detail::LineReader lines(text);
  std::string_view line;
  const auto fail = [&](const std::string& what) {
    throw FormatError(fmt::format("{}: line {}: {}", path.string(), lines.line_number(), what));
  };
  // A corner line is rarely under 64 bytes; this only sizes the first allocation.
  CornerMerger merger(text.size() / 64);
  std::vector<double> loop;  // corners of the open facet
  enum class State { Outside, InSolid, InFacet, InLoop } state = State::Outside;
  long long facet = 0;
  bool saw_solid = false;
  while (lines.next(line)) {
    std::string_view rest = line;
    const std::string_view key = detail::next_token(rest);
    if (key.empty()) continue;
    if (state == State::Outside) {
      if (!iequals(key, "solid"))
        fail(fmt::format("keyword is {}, expected 'solid'", quote_token(key)));
      state = State::InSolid;
      saw_solid = true;
    } else if (state == State::InSolid) {
      if (iequals(key, "endsolid")) {
        state = State::Outside;
      } else if (iequals(key, "facet")) {
        state = State::InFacet;  // the facet normal is recomputed from the corners, not read
      } else {
        fail(fmt::format("keyword is {}, expected 'facet' or 'endsolid'", quote_token(key)));
      }
    } else if (state == State::InFacet) {
      if (iequals(key, "outer")) {
        state = State::InLoop;
        loop.clear();
      } else if (iequals(key, "endfacet")) {
        state = State::InSolid;
        ++facet;
      } else {
        fail(fmt::format("keyword is {}, expected 'outer loop' or 'endfacet'", quote_token(key)));
      }
    } else {
      if (iequals(key, "vertex")) {
        for (int k = 0; k < 3; ++k) {
          const std::string_view token = detail::next_token(rest);
          double v = 0.0;
          if (!detail::parse_double(token, v) || !std::isfinite(v)) {
            fail(fmt::format("facet {} vertex coordinate {} is {}, expected a finite number", facet,
                             k + 1, quote_token(token)));
          }
          loop.push_back(v);
        }
      } else if (iequals(key, "endloop")) {
        if (loop.size() < 9) {
          fail(fmt::format("facet {} has {} corners, expected at least 3", facet, loop.size() / 3));
        }
        if (loop.size() / 3 - 2 > static_cast<std::size_t>(std::numeric_limits<int>::max() / 3)) {
          fail("more triangles than an int can count");
        }
        // Polygons (rare in STL) are fan-triangulated like every other format.
        for (std::size_t k = 1; k + 1 < loop.size() / 3; ++k) {
          for (const std::size_t c : {std::size_t{0}, k, k + 1}) {
            merger.add(loop[3 * c], loop[3 * c + 1], loop[3 * c + 2]);
          }
        }
        state = State::InFacet;
      } else {
        fail(fmt::format("keyword is {}, expected 'vertex' or 'endloop'", quote_token(key)));
      }
    }
  }
  if (!saw_solid || state != State::Outside) fail("file ends inside a solid, expected 'endsolid'");
  return merger.finish();
}

bool starts_with_solid(std::string_view bytes) {
  std::size_t i = 0;
  while (i < bytes.size() && (detail::is_blank(bytes[i]) || bytes[i] == '\n')) ++i;
  return bytes.size() - i >= 5 && iequals(bytes.substr(i, 5), "solid");
}

}  // namespace

TriMesh read_stl(const fs::path& path) {
  const std::string bytes = read_file_bytes(path);
  // A binary file's size is exactly 84 + 50 n. Its 80-byte header may well start with "solid",
  // so the size decides first; only then does the text keyword.
  if (bytes.size() >= kHeaderBytes + 4) {
    const std::uint64_t n = load_u32_le(bytes.data() + kHeaderBytes);
    if (bytes.size() == kHeaderBytes + 4 + n * kTriangleBytes) return read_binary(bytes, path);
    if (!starts_with_solid(bytes)) {
      throw FormatError(fmt::format(
          "{}: binary STL declares {} triangles, which take {} bytes, but the file has {} bytes",
          path.string(), n, kHeaderBytes + 4 + n * kTriangleBytes, bytes.size()));
    }
  } else if (!starts_with_solid(bytes)) {
    throw FormatError(
        fmt::format("{}: file has {} bytes and does not start with 'solid', expected "
                    "an ascii STL or a binary one of at least 84 bytes",
                    path.string(), bytes.size()));
  }
  SCULPTOR_CHECK(bytes.find('\0') == std::string::npos, FormatError,
                 "{}: starts with 'solid' but byte {} is NUL and its size fits no binary STL, "
                 "expected ascii text",
                 path.string(), bytes.find('\0'));
  return read_ascii(bytes, path);
}

void write_stl(const fs::path& path, const TriMesh& mesh, bool binary) {
  detail::check_mesh_for_write(mesh, path);
  const auto facet_normal = [&](Eigen::Index f) {
    const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0));
    const Eigen::Vector3d n =
        (mesh.V.row(mesh.F(f, 1)).transpose() - a).cross(mesh.V.row(mesh.F(f, 2)).transpose() - a);
    const double len = n.norm();
    return len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
  };
  std::string out;
  if (binary) {
    SCULPTOR_CHECK(mesh.F.rows() <= std::numeric_limits<std::uint32_t>::max(), InvalidArgument,
                   "{}: cannot write {} triangles to binary STL, expected at most 2^32-1",
                   path.string(), mesh.F.rows());
    out.reserve(kHeaderBytes + 4 + static_cast<std::size_t>(mesh.F.rows()) * kTriangleBytes);
    // The header must not start with "solid", or other readers may take the file for text.
    std::string header = "binary STL written by sculptor, millimetres";
    header.resize(kHeaderBytes, ' ');
    out += header;
    const auto put_u32 = [&](std::uint32_t v) {
      for (int k = 0; k < 4; ++k) out += static_cast<char>((v >> (8 * k)) & 0xff);
    };
    const auto put_float = [&](double v) {
      char b[4];
      const auto f = static_cast<float>(v);
      std::memcpy(b, &f, 4);
      if constexpr (std::endian::native == std::endian::big)
        std::swap(b[0], b[3]), std::swap(b[1], b[2]);
      out.append(b, 4);
    };
    put_u32(static_cast<std::uint32_t>(mesh.F.rows()));
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      const Eigen::Vector3d n = facet_normal(f);
      for (int k = 0; k < 3; ++k) put_float(n[k]);
      for (int c = 0; c < 3; ++c) {
        for (int k = 0; k < 3; ++k) put_float(mesh.V(mesh.F(f, c), k));
      }
      out += '\0';
      out += '\0';
    }
  } else {
    out = "solid sculptor\n";
    out.reserve(static_cast<std::size_t>(mesh.F.rows()) * 300);
    const auto put_row = [&](const char* prefix, const double* v) {
      out += prefix;
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        detail::append_double(out, v[k]);
      }
      out += '\n';
    };
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      const Eigen::Vector3d n = facet_normal(f);
      put_row("  facet normal", n.data());
      out += "    outer loop\n";
      for (int c = 0; c < 3; ++c) {
        const double p[3] = {mesh.V(mesh.F(f, c), 0), mesh.V(mesh.F(f, c), 1),
                             mesh.V(mesh.F(f, c), 2)};
        put_row("      vertex", p);
      }
      out += "    endloop\n  endfacet\n";
    }
    out += "endsolid sculptor\n";
  }
  write_bytes_atomic(path, out);
}

}  // namespace sculptor::io
