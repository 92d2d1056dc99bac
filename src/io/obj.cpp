// Wavefront OBJ, hand-written rather than tinyobjloader (Debian libtinyobjloader-dev 2.0rc10):
// its number parser is not correctly rounded (62% of shortest round-trip doubles read back
// off by an ulp, even in the double build), it reads "nan" as 0, and an out-of-range face
// index is only a warning; we need bit-exact round trips and errors that name the line.
#include <spdlog/spdlog.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "io/mesh_checks.hpp"
#include "io/text_scan.hpp"
#include "sculptor/core/error.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/mesh_io.hpp"

namespace sculptor::io {
namespace fs = std::filesystem;
using detail::next_token;
using detail::quote_token;

namespace {

struct ObjParser {
  explicit ObjParser(const fs::path& p) : path(p) {}
  const fs::path& path;
  int line = 0;

  std::vector<double> positions, uvs, normals;
  std::vector<int> tri_v, tri_uv, tri_n;
  std::vector<int> corner_v, corner_uv, corner_n;
  long long faces_with_uv = 0, faces_without_uv = 0;
  long long faces_with_n = 0, faces_without_n = 0;

  std::vector<FaceGroup> groups;
  bool group_open = false;
  std::string group_name;
  int group_first = 0;

  [[noreturn]] void fail(const std::string& what) const {
    throw FormatError(fmt::format("{}: line {}: {}", path.string(), line, what));
  }

  int num_triangles() const { return static_cast<int>(tri_v.size() / 3); }

  // Reads `count` numbers (at least `required`, the rest default to 0) into `out`.
  void read_numbers(std::string_view rest, int required, int count, const char* what,
                    std::vector<double>& out) {
    for (int k = 0; k < count; ++k) {
      const std::string_view token = next_token(rest);
      if (token.empty() || token.front() == '#') {
        if (k < required) {
          fail(fmt::format("{} has {} numbers, expected at least {}", what, k, required));
        }
        out.push_back(0.0);
        continue;
      }
      double value = 0.0;
      if (!detail::parse_double(token, value)) {
        fail(fmt::format("{} component {} is {}, expected a number", what, k + 1,
                         quote_token(token)));
      }
      if (!std::isfinite(value)) {
        fail(fmt::format("{} {} component {} is {}, expected a finite number", what,
                         out.size() / static_cast<std::size_t>(count) + 1, k + 1,
                         quote_token(token)));
      }
      out.push_back(value);
    }
  }

  // OBJ indices are 1-based; negative ones count back from the latest element defined.
  int resolve(std::string_view token, std::size_t defined, const char* what) const {
    std::int64_t raw = 0;
    if (!detail::parse_int64(token, raw)) {
      fail(fmt::format("face {} index is {}, expected an integer", what, quote_token(token)));
    }
    const auto n = static_cast<std::int64_t>(defined);
    const std::int64_t idx = raw > 0 ? raw - 1 : n + raw;
    if (raw == 0 || idx < 0 || idx >= n) {
      fail(
          fmt::format("face {} index {} is out of range, expected 1..{} or -1..-{} ({} "
                      "defined so far)",
                      what, raw, n, n, n));
    }
    return static_cast<int>(idx);
  }

  void read_face(std::string_view rest) {
    corner_v.clear();
    corner_uv.clear();
    corner_n.clear();
    int form = -1;  // bit 0: has vt, bit 1: has vn; every corner of a face must agree
    for (std::string_view token = next_token(rest); !token.empty() && token.front() != '#';
         token = next_token(rest)) {
      const std::size_t s1 = token.find('/');
      const std::string_view v = token.substr(0, s1);
      std::string_view vt, vn;
      if (s1 != std::string_view::npos) {
        const std::size_t s2 = token.find('/', s1 + 1);
        vt = token.substr(s1 + 1, s2 == std::string_view::npos ? s2 : s2 - s1 - 1);
        if (s2 != std::string_view::npos) {
          vn = token.substr(s2 + 1);
          if (vn.empty())
            fail(fmt::format("face corner {} has an empty normal index", quote_token(token)));
        }
      }
      const int corner_form = (vt.empty() ? 0 : 1) | (vn.empty() ? 0 : 2);
      if (form >= 0 && corner_form != form) {
        fail(
            fmt::format("face corner {} mixes index forms (v, v/vt, v//vn, v/vt/vn) within "
                        "one face",
                        quote_token(token)));
      }
      form = corner_form;
      corner_v.push_back(resolve(v, positions.size() / 3, "vertex"));
      if (!vt.empty()) corner_uv.push_back(resolve(vt, uvs.size() / 2, "texture"));
      if (!vn.empty()) corner_n.push_back(resolve(vn, normals.size() / 3, "normal"));
    }
    if (corner_v.size() < 3) {
      fail(fmt::format("face has {} corners, expected at least 3", corner_v.size()));
    }
    if (tri_v.size() / 3 + corner_v.size() - 2 >
        static_cast<std::size_t>(std::numeric_limits<int>::max())) {
      fail("more triangles than an int can count");
    }
    detail::append_fan(corner_v, tri_v);
    if (form & 1) {
      detail::append_fan(corner_uv, tri_uv);
      ++faces_with_uv;
    } else {
      ++faces_without_uv;
    }
    if (form & 2) {
      detail::append_fan(corner_n, tri_n);
      ++faces_with_n;
    } else {
      ++faces_without_n;
    }
  }

  // `g`/`o` start a run of faces; a bare `g` ends the run (faces after it are ungrouped).
  void start_group(std::string_view name) {
    if (group_open && num_triangles() > group_first) {
      groups.push_back({group_name, group_first, num_triangles() - group_first});
    }
    group_open = !name.empty();
    group_name = std::string(name);
    group_first = num_triangles();
  }

  TriMesh parse(std::string_view text) {
    detail::LineReader lines(text);
    std::string_view l;
    while (lines.next(l)) {
      line = lines.line_number();
      std::string_view rest = l;
      const std::string_view key = next_token(rest);
      if (key.empty() || key.front() == '#') continue;
      if (key == "v") {
        read_numbers(rest, 3, 3, "vertex", positions);
      } else if (key == "vt") {
        read_numbers(rest, 1, 2, "texture coordinate", uvs);
      } else if (key == "vn") {
        read_numbers(rest, 3, 3, "normal", normals);
      } else if (key == "f") {
        read_face(rest);
      } else if (key == "g" || key == "o") {
        start_group(detail::trim(rest));
      }
      // Other statements (mtllib, usemtl, s, l, p, curves) carry nothing a TriMesh holds.
    }
    start_group({});

    TriMesh mesh;
    mesh.V = detail::to_rows3(positions);
    mesh.F = detail::to_faces(tri_v);
    mesh.groups = std::move(groups);
    // Attributes on only some faces cannot be stored per corner; keep geometry, say so.
    if (faces_with_uv > 0 && faces_without_uv == 0) {
      mesh.UV = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>(
          uvs.data(), static_cast<Eigen::Index>(uvs.size() / 2), 2);
      mesh.F_uv = detail::to_faces(tri_uv);
    } else if (faces_with_uv > 0) {
      spdlog::warn("{}: {} faces have texture indices and {} do not; texture coordinates dropped",
                   path.string(), faces_with_uv, faces_without_uv);
    }
    if (faces_with_n > 0 && faces_without_n == 0) {
      mesh.N = detail::to_rows3(normals);
      mesh.F_n = detail::to_faces(tri_n);
    } else if (faces_with_n > 0) {
      spdlog::warn("{}: {} faces have normal indices and {} do not; normals dropped", path.string(),
                   faces_with_n, faces_without_n);
    }
    return mesh;
  }
};

void append_row(std::string& out, const char* key, const double* values, int count) {
  out += key;
  for (int k = 0; k < count; ++k) {
    out += ' ';
    detail::append_double(out, values[k]);
  }
  out += '\n';
}

}  // namespace

TriMesh read_obj(const fs::path& path) {
  const std::string bytes = read_file_bytes(path);
  SCULPTOR_CHECK(bytes.find('\0') == std::string::npos, FormatError,
                 "{}: byte {} is NUL, expected a text OBJ file", path.string(), bytes.find('\0'));
  ObjParser parser(path);
  return parser.parse(bytes);
}

void write_obj(const fs::path& path, const TriMesh& mesh, const std::string& mtllib,
               const std::string& material) {
  detail::check_mesh_for_write(mesh, path);
  for (const std::string* name : {&mtllib, &material}) {
    SCULPTOR_CHECK(name->find_first_of(" \t\r\n") == std::string::npos, InvalidArgument,
                   "{}: cannot write material name {}: OBJ needs a single token", path.string(),
                   quote_token(*name));
  }
  SCULPTOR_CHECK(mtllib.empty() == material.empty(), InvalidArgument,
                 "{}: a material library needs a material name and the reverse (got '{}', '{}')",
                 path.string(), mtllib, material);
  for (const FaceGroup& g : mesh.groups) {
    SCULPTOR_CHECK(!g.name.empty() && g.name.find_first_of("\r\n") == std::string::npos &&
                       detail::trim(g.name) == g.name,
                   InvalidArgument,
                   "{}: cannot write group name {}: OBJ needs a non-empty single-line name "
                   "without surrounding whitespace",
                   path.string(), quote_token(g.name));
  }
  // Per-corner indices when given; otherwise one UV/normal per vertex, indexed like F.
  const bool write_uv = mesh.UV.rows() > 0;
  const bool write_n = mesh.N.rows() > 0;
  const Eigen::MatrixX3i& F_uv = mesh.F_uv.rows() > 0 ? mesh.F_uv : mesh.F;
  const Eigen::MatrixX3i& F_n = mesh.F_n.rows() > 0 ? mesh.F_n : mesh.F;

  std::string out = "# sculptor OBJ\n";
  if (!mtllib.empty()) out += "mtllib " + mtllib + "\n";
  out.reserve(static_cast<std::size_t>(mesh.V.rows() + mesh.UV.rows() + mesh.N.rows()) * 64 +
              static_cast<std::size_t>(mesh.F.rows()) * 48);
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    const double row[3] = {mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2)};
    append_row(out, "v", row, 3);
  }
  for (Eigen::Index i = 0; i < mesh.UV.rows(); ++i) {
    const double row[2] = {mesh.UV(i, 0), mesh.UV(i, 1)};
    append_row(out, "vt", row, 2);
  }
  for (Eigen::Index i = 0; i < mesh.N.rows(); ++i) {
    const double row[3] = {mesh.N(i, 0), mesh.N(i, 1), mesh.N(i, 2)};
    append_row(out, "vn", row, 3);
  }
  if (!material.empty()) out += "usemtl " + material + "\n";
  std::size_t next_group = 0;
  int group_end = -1;  // one past the open group's last face; -1 when none is open
  for (int f = 0; f < mesh.F.rows(); ++f) {
    while (next_group < mesh.groups.size() && mesh.groups[next_group].face_count == 0) {
      ++next_group;
    }
    if (next_group < mesh.groups.size() && mesh.groups[next_group].first_face == f) {
      out += "g " + mesh.groups[next_group].name + "\n";
      group_end = f + mesh.groups[next_group].face_count;
      ++next_group;
    } else if (f == group_end) {
      out += "g\n";
      group_end = -1;
    }
    out += 'f';
    for (int c = 0; c < 3; ++c) {
      out += ' ';
      detail::append_int(out, mesh.F(f, c) + 1);
      if (write_uv || write_n) out += '/';
      if (write_uv) detail::append_int(out, F_uv(f, c) + 1);
      if (write_n) {
        out += '/';
        detail::append_int(out, F_n(f, c) + 1);
      }
    }
    out += '\n';
  }
  write_bytes_atomic(path, out);
}

}  // namespace sculptor::io
