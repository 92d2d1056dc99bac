// Stanford PLY (ascii, binary little/big endian), hand-written: Debian ships no PLY library,
// and the format is small enough that owning the parser buys exact control over untrusted
// counts (every declared count is checked against the bytes that follow before allocating).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <type_traits>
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

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

std::optional<PlyType> ply_type(std::string_view name) {
  if (name == "char" || name == "int8") return PlyType::Int8;
  if (name == "uchar" || name == "uint8") return PlyType::UInt8;
  if (name == "short" || name == "int16") return PlyType::Int16;
  if (name == "ushort" || name == "uint16") return PlyType::UInt16;
  if (name == "int" || name == "int32") return PlyType::Int32;
  if (name == "uint" || name == "uint32") return PlyType::UInt32;
  if (name == "float" || name == "float32") return PlyType::Float32;
  if (name == "double" || name == "float64") return PlyType::Float64;
  return std::nullopt;
}

std::size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::Int8:
    case PlyType::UInt8:
      return 1;
    case PlyType::Int16:
    case PlyType::UInt16:
      return 2;
    case PlyType::Int32:
    case PlyType::UInt32:
    case PlyType::Float32:
      return 4;
    case PlyType::Float64:
      return 8;
  }
  return 8;
}

bool is_integer_type(PlyType t) {
  return t != PlyType::Float32 && t != PlyType::Float64;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::Float32;  // the item type for a list
  bool is_list = false;
  PlyType count_type = PlyType::UInt8;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

struct PlyHeader {
  PlyEncoding encoding = PlyEncoding::Ascii;
  std::vector<PlyElement> elements;
  std::size_t data_start = 0;
};

PlyHeader parse_header(std::string_view bytes, const fs::path& path) {
  detail::LineReader lines(bytes);
  std::string_view line;
  const auto fail = [&](const std::string& what) {
    throw FormatError(
        fmt::format("{}: header line {}: {}", path.string(), lines.line_number(), what));
  };
  if (!lines.next(line) || detail::trim(line) != "ply") {
    throw FormatError(fmt::format("{}: first line is {}, expected the PLY magic 'ply'",
                                  path.string(), quote_token(line)));
  }
  PlyHeader header;
  bool have_format = false;
  while (true) {
    if (!lines.next(line)) fail("file ends before 'end_header'");
    std::string_view rest = line;
    const std::string_view key = detail::next_token(rest);
    if (key == "end_header") break;
    if (key.empty() || key == "comment" || key == "obj_info") continue;
    if (key == "format") {
      const std::string_view enc = detail::next_token(rest);
      const std::string_view version = detail::next_token(rest);
      if (enc == "ascii")
        header.encoding = PlyEncoding::Ascii;
      else if (enc == "binary_little_endian")
        header.encoding = PlyEncoding::BinaryLittleEndian;
      else if (enc == "binary_big_endian")
        header.encoding = PlyEncoding::BinaryBigEndian;
      else
        fail(
            fmt::format("format is {}, expected ascii, binary_little_endian or "
                        "binary_big_endian",
                        quote_token(enc)));
      if (version != "1.0")
        fail(fmt::format("format version is {}, expected '1.0'", quote_token(version)));
      have_format = true;
    } else if (key == "element") {
      PlyElement e;
      e.name = std::string(detail::next_token(rest));
      const std::string_view count = detail::next_token(rest);
      std::int64_t n = -1;
      if (e.name.empty() || !detail::parse_int64(count, n) || n < 0) {
        fail(fmt::format("element {} count is {}, expected a non-negative integer",
                         quote_token(e.name), quote_token(count)));
      }
      e.count = static_cast<std::uint64_t>(n);
      header.elements.push_back(std::move(e));
    } else if (key == "property") {
      if (header.elements.empty()) fail("property before any element");
      PlyProperty p;
      std::string_view type = detail::next_token(rest);
      if (type == "list") {
        p.is_list = true;
        const std::string_view count_type = detail::next_token(rest);
        const auto ct = ply_type(count_type);
        if (!ct || !is_integer_type(*ct)) {
          fail(fmt::format("list count type is {}, expected an integer type",
                           quote_token(count_type)));
        }
        p.count_type = *ct;
        type = detail::next_token(rest);
      }
      const auto t = ply_type(type);
      if (!t)
        fail(
            fmt::format("property type is {}, expected char, uchar, short, ushort, int, "
                        "uint, float or double (or the int8..float64 names)",
                        quote_token(type)));
      p.type = *t;
      p.name = std::string(detail::next_token(rest));
      if (p.name.empty()) fail("property has no name");
      auto& props = header.elements.back().properties;
      for (const auto& other : props) {
        if (other.name == p.name)
          fail(fmt::format("property {} appears twice", quote_token(p.name)));
      }
      props.push_back(std::move(p));
    } else {
      fail(fmt::format("keyword is {}, expected format, element, property, comment or end_header",
                       quote_token(key)));
    }
  }
  if (!have_format) fail("header has no 'format' line");
  header.data_start = lines.position();
  return header;
}

// Values of the body in file order, ascii tokens or binary scalars, all returned as double
// (exact for every PLY type up to 32-bit integers and float64).
class ValueSource {
 public:
  virtual ~ValueSource() = default;
  virtual double scalar(PlyType t) = 0;
  virtual std::size_t remaining_bytes() const = 0;
  virtual std::string where() const = 0;
  // Names the value being read, for the messages thrown from scalar().
  void at(const PlyElement& e, std::uint64_t item, const PlyProperty& p) {
    element_ = &e.name;
    item_ = item;
    property_ = &p.name;
  }

 protected:
  std::string context() const {
    return element_ ? fmt::format("{} {} property '{}'", *element_, item_, *property_) : "";
  }

 private:
  const std::string* element_ = nullptr;
  std::uint64_t item_ = 0;
  const std::string* property_ = nullptr;
};

class AsciiSource final : public ValueSource {
 public:
  AsciiSource(std::string_view body, int first_line, const fs::path& path)
      : body_(body), line_(first_line), path_(path) {}
  double scalar(PlyType t) override {
    while (pos_ < body_.size() && (detail::is_blank(body_[pos_]) || body_[pos_] == '\n')) {
      if (body_[pos_] == '\n') ++line_;
      ++pos_;
    }
    std::size_t end = pos_;
    while (end < body_.size() && !detail::is_blank(body_[end]) && body_[end] != '\n') ++end;
    const std::string_view token = body_.substr(pos_, end - pos_);
    pos_ = end;
    double v = 0.0;
    if (token.empty()) {
      throw FormatError(fmt::format("{}: {}: {}: file ends early, expected a number",
                                    path_.string(), where(), context()));
    }
    if (!detail::parse_double(token, v) || (is_integer_type(t) && v != std::floor(v))) {
      throw FormatError(fmt::format("{}: {}: {} is {}, expected {}", path_.string(), where(),
                                    context(), quote_token(token),
                                    is_integer_type(t) ? "an integer" : "a number"));
    }
    return v;
  }
  std::size_t remaining_bytes() const override { return body_.size() - pos_; }
  std::string where() const override { return fmt::format("line {}", line_); }

 private:
  std::string_view body_;
  std::size_t pos_ = 0;
  int line_;
  const fs::path& path_;
};

template <typename T>
T load(const char* p, bool swap) {
  char b[sizeof(T)];
  std::memcpy(b, p, sizeof(T));
  if (swap) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

class BinarySource final : public ValueSource {
 public:
  BinarySource(std::string_view body, std::size_t offset, bool big_endian, const fs::path& path)
      : body_(body),
        offset_(offset),
        swap_(big_endian != (std::endian::native == std::endian::big)),
        path_(path) {}
  double scalar(PlyType t) override {
    const std::size_t n = type_size(t);
    if (body_.size() - pos_ < n) {
      throw FormatError(fmt::format("{}: {}: {}: file ends early, expected {} more bytes",
                                    path_.string(), where(), context(), n));
    }
    const char* p = body_.data() + pos_;
    pos_ += n;
    switch (t) {
      case PlyType::Int8:
        return load<std::int8_t>(p, false);
      case PlyType::UInt8:
        return load<std::uint8_t>(p, false);
      case PlyType::Int16:
        return load<std::int16_t>(p, swap_);
      case PlyType::UInt16:
        return load<std::uint16_t>(p, swap_);
      case PlyType::Int32:
        return load<std::int32_t>(p, swap_);
      case PlyType::UInt32:
        return load<std::uint32_t>(p, swap_);
      case PlyType::Float32:
        return load<float>(p, swap_);
      case PlyType::Float64:
        return load<double>(p, swap_);
    }
    return 0.0;
  }
  std::size_t remaining_bytes() const override { return body_.size() - pos_; }
  std::string where() const override { return fmt::format("byte {}", offset_ + pos_); }

 private:
  std::string_view body_;
  std::size_t offset_;
  std::size_t pos_ = 0;
  bool swap_;
  const fs::path& path_;
};

// Guards allocation: a declared count must fit in the bytes that remain.
void check_count_fits(const PlyElement& e, const ValueSource& src, bool ascii,
                      const fs::path& path) {
  std::uint64_t min_bytes = 0;  // per item: binary sizes, or one char + separator per value
  for (const auto& p : e.properties) {
    min_bytes += ascii ? 2 : type_size(p.is_list ? p.count_type : p.type);
  }
  if (min_bytes == 0) return;
  const std::uint64_t available = src.remaining_bytes() + (ascii ? 1 : 0);
  SCULPTOR_CHECK(e.count <= available / min_bytes, FormatError,
                 "{}: element '{}' declares {} items of at least {} bytes each, but only {} "
                 "bytes follow ({})",
                 path.string(), e.name, e.count, min_bytes, src.remaining_bytes(), src.where());
}

std::uint64_t list_count(ValueSource& src, const PlyProperty& p, const PlyElement& e,
                         std::uint64_t item, const fs::path& path) {
  const double c = src.scalar(p.count_type);
  SCULPTOR_CHECK(c >= 0 && c <= static_cast<double>(src.remaining_bytes()), FormatError,
                 "{}: {}: {} {} list '{}' has count {}, expected 0..{} (the bytes left)",
                 path.string(), src.where(), e.name, item, p.name, c, src.remaining_bytes());
  return static_cast<std::uint64_t>(c);
}

struct VertexRoles {
  int x = -1, y = -1, z = -1, nx = -1, ny = -1, nz = -1, r = -1, g = -1, b = -1, u = -1, v = -1;
};

int find_property(const PlyElement& e, std::string_view name, bool require_uchar = false) {
  for (std::size_t i = 0; i < e.properties.size(); ++i) {
    const auto& p = e.properties[i];
    if (p.name == name && !p.is_list && (!require_uchar || p.type == PlyType::UInt8)) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

// UV property names used by common writers: Blender (s,t), MeshLab (texture_u,texture_v), u,v.
constexpr std::pair<const char*, const char*> kUvNames[] = {
    {"s", "t"}, {"texture_u", "texture_v"}, {"u", "v"}};

VertexRoles vertex_roles(const PlyElement& e) {
  VertexRoles r;
  r.x = find_property(e, "x");
  r.y = find_property(e, "y");
  r.z = find_property(e, "z");
  r.nx = find_property(e, "nx");
  r.ny = find_property(e, "ny");
  r.nz = find_property(e, "nz");
  if (r.nx < 0 || r.ny < 0 || r.nz < 0) r.nx = r.ny = r.nz = -1;
  r.r = find_property(e, "red", true);
  r.g = find_property(e, "green", true);
  r.b = find_property(e, "blue", true);
  if (r.r < 0 || r.g < 0 || r.b < 0) r.r = r.g = r.b = -1;
  for (const auto& [un, vn] : kUvNames) {
    r.u = find_property(e, un);
    r.v = find_property(e, vn);
    if (r.u >= 0 && r.v >= 0) break;
    r.u = r.v = -1;
  }
  return r;
}

TriMesh read_body(const PlyHeader& header, ValueSource& src, bool ascii, const fs::path& path) {
  std::uint64_t num_vertices = 0;
  for (const auto& e : header.elements) {
    if (e.name == "vertex") {
      num_vertices = e.count;
      break;
    }
  }
  SCULPTOR_CHECK(num_vertices <= static_cast<std::uint64_t>(std::numeric_limits<int>::max()),
                 FormatError, "{}: element 'vertex' declares {} items, expected at most {}",
                 path.string(), num_vertices, std::numeric_limits<int>::max());

  TriMesh mesh;
  std::vector<int> triangles, corners;
  bool have_vertices = false;
  for (const auto& e : header.elements) {
    check_count_fits(e, src, ascii, path);
    if (e.name == "vertex" && !have_vertices) {
      have_vertices = true;
      const VertexRoles r = vertex_roles(e);
      SCULPTOR_CHECK(r.x >= 0 && r.y >= 0 && r.z >= 0, FormatError,
                     "{}: element 'vertex' lacks scalar properties x, y, z", path.string());
      const auto n = static_cast<Eigen::Index>(e.count);
      mesh.V.resize(n, 3);
      if (r.nx >= 0) mesh.N.resize(n, 3);
      if (r.r >= 0) mesh.colors.resize(n, 3);
      if (r.u >= 0) mesh.UV.resize(n, 2);
      std::vector<Eigen::VectorXd*> scalar_of(e.properties.size(), nullptr);
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const int ki = static_cast<int>(k);
        const bool known = ki == r.x || ki == r.y || ki == r.z || ki == r.nx || ki == r.ny ||
                           ki == r.nz || ki == r.r || ki == r.g || ki == r.b || ki == r.u ||
                           ki == r.v;
        if (!known && !e.properties[k].is_list) {
          Eigen::VectorXd& values = mesh.vertex_scalars[e.properties[k].name];
          values.resize(n);
          scalar_of[k] = &values;
        }
      }
      for (Eigen::Index i = 0; i < n; ++i) {
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          src.at(e, static_cast<std::uint64_t>(i), p);
          if (p.is_list) {
            const std::uint64_t c = list_count(src, p, e, static_cast<std::uint64_t>(i), path);
            for (std::uint64_t j = 0; j < c; ++j) src.scalar(p.type);
            continue;
          }
          const double v = src.scalar(p.type);
          SCULPTOR_CHECK(std::isfinite(v), FormatError,
                         "{}: {}: vertex {} property '{}' is {}, expected a finite number",
                         path.string(), src.where(), i, p.name, v);
          const int ki = static_cast<int>(k);
          if (ki == r.x)
            mesh.V(i, 0) = v;
          else if (ki == r.y)
            mesh.V(i, 1) = v;
          else if (ki == r.z)
            mesh.V(i, 2) = v;
          else if (ki == r.nx)
            mesh.N(i, 0) = v;
          else if (ki == r.ny)
            mesh.N(i, 1) = v;
          else if (ki == r.nz)
            mesh.N(i, 2) = v;
          else if (ki == r.u)
            mesh.UV(i, 0) = v;
          else if (ki == r.v)
            mesh.UV(i, 1) = v;
          else if (ki == r.r || ki == r.g || ki == r.b) {
            SCULPTOR_CHECK(v >= 0 && v <= 255, FormatError,
                           "{}: {}: vertex {} colour '{}' is {}, expected 0..255", path.string(),
                           src.where(), i, p.name, v);
            mesh.colors(i, ki == r.r ? 0 : ki == r.g ? 1 : 2) = static_cast<std::uint8_t>(v);
          } else {
            (*scalar_of[k])[i] = v;
          }
        }
      }
    } else if (e.name == "face") {
      int list = -1;
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const auto& p = e.properties[k];
        if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index")) {
          list = static_cast<int>(k);
        }
      }
      SCULPTOR_CHECK(list >= 0 || e.count == 0, FormatError,
                     "{}: element 'face' has no list property 'vertex_indices' or "
                     "'vertex_index'",
                     path.string());
      for (std::uint64_t i = 0; i < e.count; ++i) {
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          src.at(e, i, p);
          const std::uint64_t c = p.is_list ? list_count(src, p, e, i, path) : 1;
          if (static_cast<int>(k) != list) {
            for (std::uint64_t j = 0; j < c; ++j) src.scalar(p.type);
            continue;
          }
          SCULPTOR_CHECK(c >= 3, FormatError, "{}: {}: face {} has {} corners, expected at least 3",
                         path.string(), src.where(), i, c);
          corners.clear();
          for (std::uint64_t j = 0; j < c; ++j) {
            const double v = src.scalar(p.type);
            SCULPTOR_CHECK(
                v >= 0 && v < static_cast<double>(num_vertices) && v == std::floor(v), FormatError,
                "{}: {}: face {} corner {} is vertex {}, expected 0..{} (element "
                "'vertex' count)",
                path.string(), src.where(), i, j, v, static_cast<long long>(num_vertices) - 1);
            corners.push_back(static_cast<int>(v));
          }
          SCULPTOR_CHECK(triangles.size() / 3 + c - 2 <=
                             static_cast<std::size_t>(std::numeric_limits<int>::max()),
                         FormatError, "{}: more triangles than an int can count", path.string());
          detail::append_fan(corners, triangles);
        }
      }
    } else if (!e.properties.empty()) {  // an element without properties has no bytes
      for (std::uint64_t i = 0; i < e.count; ++i) {
        for (const PlyProperty& p : e.properties) {
          src.at(e, i, p);
          const std::uint64_t c = p.is_list ? list_count(src, p, e, i, path) : 1;
          for (std::uint64_t j = 0; j < c; ++j) src.scalar(p.type);
        }
      }
    }
  }
  mesh.F = detail::to_faces(triangles);
  return mesh;
}

// One value in the file's encoding: ascii text (ending the line when `last`) or raw bytes.
template <typename T>
void append_value(std::string& out, PlyEncoding enc, T value, bool last) {
  if (enc == PlyEncoding::Ascii) {
    if constexpr (std::is_floating_point_v<T>) {
      detail::append_double(out, value);
    } else {
      detail::append_int(out, value);
    }
    out += last ? '\n' : ' ';
    return;
  }
  if constexpr (sizeof(T) == 1) {
    out += static_cast<char>(value);
    return;
  }
  char b[sizeof(T)];
  std::memcpy(b, &value, sizeof(T));
  if ((enc == PlyEncoding::BinaryBigEndian) != (std::endian::native == std::endian::big)) {
    std::reverse(b, b + sizeof(T));
  }
  out.append(b, sizeof(T));
}

}  // namespace

TriMesh read_ply(const fs::path& path) {
  const std::string bytes = read_file_bytes(path);
  const PlyHeader header = parse_header(bytes, path);
  const std::string_view body = std::string_view(bytes).substr(header.data_start);
  const bool ascii = header.encoding == PlyEncoding::Ascii;
  if (ascii) {
    const auto header_lines =
        static_cast<int>(std::count(bytes.begin(), bytes.begin() + header.data_start, '\n'));
    AsciiSource src(body, header_lines + 1, path);
    return read_body(header, src, true, path);
  }
  BinarySource src(body, header.data_start, header.encoding == PlyEncoding::BinaryBigEndian, path);
  return read_body(header, src, false, path);
}

void write_ply(const fs::path& path, const TriMesh& mesh, PlyEncoding encoding) {
  detail::check_mesh_for_write(mesh, path);
  const bool normals = detail::has_per_vertex_normals(mesh);
  const bool uvs = detail::has_per_vertex_uvs(mesh);
  const bool colors = mesh.colors.rows() > 0;
  if (mesh.N.rows() > 0 && !normals) {
    spdlog::warn("{}: normals are per corner; PLY stores one per vertex, so they are not written",
                 path.string());
  }
  if (mesh.UV.rows() > 0 && !uvs) {
    spdlog::warn(
        "{}: texture coordinates are per corner; PLY stores one per vertex, so they "
        "are not written",
        path.string());
  }
  for (const auto& [name, values] : mesh.vertex_scalars) {
    const bool reserved = name == "x" || name == "y" || name == "z" ||
                          (normals && (name == "nx" || name == "ny" || name == "nz")) ||
                          (colors && (name == "red" || name == "green" || name == "blue")) ||
                          (uvs && (name == "s" || name == "t"));
    bool uv_pair = false;  // both halves of a UV pair would read back as UV, not scalars
    for (const auto& [un, vn] : kUvNames) {
      uv_pair |= (name == un && mesh.vertex_scalars.count(vn)) ||
                 (name == vn && mesh.vertex_scalars.count(un));
    }
    SCULPTOR_CHECK(!name.empty() && !reserved && !uv_pair &&
                       name.find_first_of(" \t\r\n") == std::string::npos,
                   InvalidArgument,
                   "{}: cannot write vertex scalar {} as a PLY property: expected a non-empty "
                   "name without whitespace that is not x/y/z, a written attribute, or half of a "
                   "UV pair (s/t, u/v, texture_u/texture_v)",
                   path.string(), quote_token(name));
  }

  std::string out = "ply\nformat ";
  out += encoding == PlyEncoding::Ascii                ? "ascii"
         : encoding == PlyEncoding::BinaryLittleEndian ? "binary_little_endian"
                                                       : "binary_big_endian";
  // Positions (and every real-valued property) are doubles so that a round trip is bit-exact.
  out += " 1.0\ncomment sculptor PLY, doubles for a bit-exact round trip\n";
  out += fmt::format("element vertex {}\n", mesh.V.rows());
  out += "property double x\nproperty double y\nproperty double z\n";
  if (normals) out += "property double nx\nproperty double ny\nproperty double nz\n";
  if (colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (uvs) out += "property double s\nproperty double t\n";
  for (const auto& [name, values] : mesh.vertex_scalars) out += "property double " + name + "\n";
  out += fmt::format("element face {}\nproperty list uchar int vertex_indices\nend_header\n",
                     mesh.F.rows());

  const std::size_t per_vertex = 3 + (normals ? 3 : 0) + (uvs ? 2 : 0) + mesh.vertex_scalars.size();
  out.reserve(out.size() + static_cast<std::size_t>(mesh.V.rows()) * (per_vertex * 24 + 12) +
              static_cast<std::size_t>(mesh.F.rows()) * 36);
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    std::size_t left = per_vertex + (colors ? 3 : 0);
    const auto put = [&](double v) { append_value(out, encoding, v, --left == 0); };
    for (int c = 0; c < 3; ++c) put(mesh.V(i, c));
    if (normals)
      for (int c = 0; c < 3; ++c) put(mesh.N(i, c));
    if (colors)
      for (int c = 0; c < 3; ++c) append_value(out, encoding, mesh.colors(i, c), --left == 0);
    if (uvs)
      for (int c = 0; c < 2; ++c) put(mesh.UV(i, c));
    for (const auto& [name, values] : mesh.vertex_scalars) put(values[i]);
  }
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    append_value(out, encoding, std::uint8_t{3}, false);
    for (int c = 0; c < 3; ++c) append_value(out, encoding, std::int32_t{mesh.F(f, c)}, c == 2);
  }
  write_bytes_atomic(path, out);
}

}  // namespace sculptor::io
