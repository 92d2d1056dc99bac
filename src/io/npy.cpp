#include "sculptor/io/npy.hpp"

#include <fmt/ranges.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include "io/npy_detail.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::io {
static_assert(std::endian::native == std::endian::little,
              "NpyArray keeps data little-endian; a big-endian host needs byte swaps here");

namespace {

constexpr std::string_view kMagic = "\x93NUMPY";
// numpy >= 1.14 pads the header so that data starts 64-byte aligned (16 before).
constexpr std::size_t kAlign = 64;

struct DTypeInfo {
  DType dtype;
  char kind;
  std::size_t size;
  std::string_view name;
};

constexpr std::array<DTypeInfo, 12> kDTypes = {{
    {DType::Bool, 'b', 1, "bool"},
    {DType::Int8, 'i', 1, "int8"},
    {DType::Int16, 'i', 2, "int16"},
    {DType::Int32, 'i', 4, "int32"},
    {DType::Int64, 'i', 8, "int64"},
    {DType::UInt8, 'u', 1, "uint8"},
    {DType::UInt16, 'u', 2, "uint16"},
    {DType::UInt32, 'u', 4, "uint32"},
    {DType::UInt64, 'u', 8, "uint64"},
    {DType::Float32, 'f', 4, "float32"},
    {DType::Float64, 'f', 8, "float64"},
    {DType::Object, 'O', 0, "object"},
}};

const DTypeInfo& info(DType dtype) {
  for (const auto& d : kDTypes) {
    if (d.dtype == dtype) return d;
  }
  throw InvalidArgument(fmt::format("unknown DType value {}", static_cast<int>(dtype)));
}

std::string quote_excerpt(std::string_view text) {
  return fmt::format("'{}'", detail::printable(text, 24));
}

template <class U>
U load_le(const char* p) {
  U value;
  std::memcpy(&value, p, sizeof(U));
  return value;
}

void byteswap_elements(std::vector<std::uint8_t>& data, std::size_t itemsize) {
  for (std::size_t i = 0; i + itemsize <= data.size(); i += itemsize) {
    std::reverse(data.begin() + static_cast<std::ptrdiff_t>(i),
                 data.begin() + static_cast<std::ptrdiff_t>(i + itemsize));
  }
}

// Reorders Fortran (first index fastest) element bytes into C order (last index fastest).
std::vector<std::uint8_t> fortran_to_c_order(const std::vector<std::uint8_t>& src,
                                             const std::vector<std::int64_t>& shape,
                                             std::size_t itemsize) {
  std::vector<std::uint8_t> out(src.size());
  const std::size_t count = itemsize == 0 ? 0 : src.size() / itemsize;
  if (count == 0) return out;
  const std::size_t nd = shape.size();
  std::vector<std::size_t> f_stride(nd, 1);
  for (std::size_t k = 1; k < nd; ++k) {
    f_stride[k] = f_stride[k - 1] * static_cast<std::size_t>(shape[k - 1]);
  }
  std::vector<std::int64_t> index(nd, 0);
  std::size_t src_element = 0;
  for (std::size_t c = 0; c < count; ++c) {
    std::memcpy(out.data() + c * itemsize, src.data() + src_element * itemsize, itemsize);
    for (std::size_t k = nd; k-- > 0;) {
      if (++index[k] < shape[k]) {
        src_element += f_stride[k];
        break;
      }
      src_element -= f_stride[k] * static_cast<std::size_t>(shape[k] - 1);
      index[k] = 0;
    }
  }
  return out;
}

template <class ErrorType = FormatError>
void check_bool_bytes(const std::vector<std::uint8_t>& data, const std::string& context) {
  for (std::size_t i = 0; i < data.size(); ++i) {
    if (data[i] > 1) {
      throw ErrorType(
          fmt::format("{}: bool element {} is 0x{:02x}, expected 0 or 1", context, i, data[i]));
    }
  }
}

void check_consistent(const NpyArray& array, std::string_view what) {
  const auto bytes = detail::byte_count(array.shape, dtype_size(array.dtype));
  if (!bytes) {
    throw InvalidArgument(fmt::format("{}: shape {} has a negative dim or too many elements", what,
                                      detail::format_shape(array.shape)));
  }
  if (array.dtype != DType::Object && *bytes != array.data.size()) {
    throw InvalidArgument(fmt::format("{}: holds {} data bytes, expected {} for shape {} of {}",
                                      what, array.data.size(), *bytes,
                                      detail::format_shape(array.shape), dtype_name(array.dtype)));
  }
}

// Converts one element, refusing values the target type cannot hold rather than wrapping.
template <class Dst, class Src>
Dst convert_element(Src v, std::size_t index, std::string_view what) {
  if constexpr (std::is_same_v<Dst, bool>) {
    return v != Src{0};
  } else if constexpr (std::is_floating_point_v<Dst>) {
    if constexpr (std::is_floating_point_v<Src> && sizeof(Dst) < sizeof(Src)) {
      if (std::isfinite(v) && std::abs(v) > std::numeric_limits<Dst>::max()) {
        throw FormatError(fmt::format("{}: element {} is {}, outside the range of {}", what, index,
                                      v, dtype_name(dtype_of<Dst>())));
      }
    }
    return static_cast<Dst>(v);
  } else if constexpr (std::is_same_v<Src, bool>) {
    return static_cast<Dst>(v);
  } else if constexpr (std::is_floating_point_v<Src>) {
    const auto d = static_cast<double>(v);
    const double lo = static_cast<double>(std::numeric_limits<Dst>::min());
    const double hi = static_cast<double>(std::numeric_limits<Dst>::max()) + 1.0;
    if (!(d >= lo && d < hi) || d != std::trunc(d)) {
      throw FormatError(fmt::format("{}: element {} is {}, not representable as {}", what, index, d,
                                    dtype_name(dtype_of<Dst>())));
    }
    return static_cast<Dst>(d);
  } else {
    if (!std::in_range<Dst>(v)) {
      throw FormatError(fmt::format("{}: element {} is {}, outside the range of {}", what, index, v,
                                    dtype_name(dtype_of<Dst>())));
    }
    return static_cast<Dst>(v);
  }
}

template <class Dst, class Src>
void convert_all(const std::vector<std::uint8_t>& data, std::vector<Dst>& out,
                 std::string_view what) {
  const std::size_t n = data.size() / sizeof(Src);
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    Src v;
    std::memcpy(&v, data.data() + i * sizeof(Src), sizeof(Src));
    out.push_back(convert_element<Dst>(v, i, what));
  }
}

}  // namespace

namespace detail {

std::optional<DType> dtype_from_code(std::string_view code) {
  if (code == "?") return DType::Bool;
  if (code == "O") return DType::Object;
  if (code.size() < 2) return std::nullopt;
  const char kind = code[0];
  const std::string_view digits = code.substr(1);
  if (kind == 'O') {
    if (digits == "4" || digits == "8") return DType::Object;
    return std::nullopt;
  }
  for (const auto& d : kDTypes) {
    if (d.kind == kind && d.dtype != DType::Object && digits == std::to_string(d.size)) {
      return d.dtype;
    }
  }
  return std::nullopt;
}

std::string printable(std::string_view text, std::size_t max_chars) {
  std::string out;
  for (std::size_t i = 0; i < text.size() && i < max_chars; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7f && c != '\\') {
      out += static_cast<char>(c);
    } else {
      out += fmt::format("\\x{:02x}", c);
    }
  }
  if (text.size() > max_chars) out += "...";
  return out;
}

std::string format_shape(const std::vector<std::int64_t>& shape) {
  return fmt::format("[{}]", fmt::join(shape, ","));
}

std::optional<std::uint64_t> byte_count(const std::vector<std::int64_t>& shape,
                                        std::size_t itemsize) {
  if (shape.size() > kMaxDims) return std::nullopt;
  constexpr auto kLimit = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  bool has_zero = false;
  for (const std::int64_t dim : shape) {
    if (dim < 0) return std::nullopt;
    has_zero = has_zero || dim == 0;
  }
  if (has_zero) return 0;
  std::uint64_t count = itemsize;
  for (const std::int64_t dim : shape) {
    const auto d = static_cast<std::uint64_t>(dim);
    if (count != 0 && d > kLimit / count) return std::nullopt;
    count *= d;
  }
  return count;
}

NpyArray make_native_array(DType dtype, std::vector<std::int64_t> shape, std::string_view raw,
                           bool big_endian, bool fortran_order, const std::string& context) {
  const std::size_t itemsize = dtype_size(dtype);
  const auto expected = byte_count(shape, itemsize);
  if (!expected) {
    throw FormatError(fmt::format("{}: shape {} has more elements than can be addressed", context,
                                  format_shape(shape)));
  }
  if (*expected != raw.size()) {
    throw FormatError(fmt::format("{}: data is {} bytes, expected {} for shape {} of {}", context,
                                  raw.size(), *expected, format_shape(shape), dtype_name(dtype)));
  }
  NpyArray array;
  array.dtype = dtype;
  array.shape = std::move(shape);
  array.data.assign(raw.begin(), raw.end());
  if (big_endian && itemsize > 1) byteswap_elements(array.data, itemsize);
  if (fortran_order && array.shape.size() > 1) {
    array.data = fortran_to_c_order(array.data, array.shape, itemsize);
  }
  if (dtype == DType::Bool) check_bool_bytes(array.data, context);
  return array;
}

}  // namespace detail

std::size_t dtype_size(DType dtype) {
  return info(dtype).size;
}
std::string_view dtype_name(DType dtype) {
  return info(dtype).name;
}

std::int64_t NpyArray::size() const {
  std::int64_t n = 1;
  for (const std::int64_t dim : shape) n *= dim;
  return n;
}

template <class T>
const T* NpyArray::as(std::string_view what) const {
  if (dtype != dtype_of<T>()) {
    throw FormatError(fmt::format("{}: has dtype {}, expected {}", what, dtype_name(dtype),
                                  dtype_name(dtype_of<T>())));
  }
  const auto bytes = detail::byte_count(shape, sizeof(T));
  if (!bytes || *bytes != data.size()) {
    throw FormatError(fmt::format("{}: holds {} data bytes, inconsistent with shape {} of {}", what,
                                  data.size(), detail::format_shape(shape), dtype_name(dtype)));
  }
  return reinterpret_cast<const T*>(data.data());
}

template <class T>
std::vector<T> NpyArray::to_vector(std::string_view what) const {
  if (dtype == DType::Object) {
    throw FormatError(
        fmt::format("{}: is an object (pickled) array, expected a numeric one convertible to {}",
                    what, dtype_name(dtype_of<T>())));
  }
  const auto bytes = detail::byte_count(shape, dtype_size(dtype));
  if (!bytes || *bytes != data.size()) {
    throw FormatError(fmt::format("{}: holds {} data bytes, inconsistent with shape {} of {}", what,
                                  data.size(), detail::format_shape(shape), dtype_name(dtype)));
  }
  std::vector<T> out;
  switch (dtype) {
    case DType::Bool:
      convert_all<T, bool>(data, out, what);
      break;
    case DType::Int8:
      convert_all<T, std::int8_t>(data, out, what);
      break;
    case DType::Int16:
      convert_all<T, std::int16_t>(data, out, what);
      break;
    case DType::Int32:
      convert_all<T, std::int32_t>(data, out, what);
      break;
    case DType::Int64:
      convert_all<T, std::int64_t>(data, out, what);
      break;
    case DType::UInt8:
      convert_all<T, std::uint8_t>(data, out, what);
      break;
    case DType::UInt16:
      convert_all<T, std::uint16_t>(data, out, what);
      break;
    case DType::UInt32:
      convert_all<T, std::uint32_t>(data, out, what);
      break;
    case DType::UInt64:
      convert_all<T, std::uint64_t>(data, out, what);
      break;
    case DType::Float32:
      convert_all<T, float>(data, out, what);
      break;
    case DType::Float64:
      convert_all<T, double>(data, out, what);
      break;
    case DType::Object:
      break;
  }
  return out;
}

template <class T>
NpyArray NpyArray::from(const T* values, std::vector<std::int64_t> shape) {
  const auto bytes = detail::byte_count(shape, sizeof(T));
  if (!bytes) {
    throw InvalidArgument(
        fmt::format("NpyArray::from: shape {} has a negative dim or too many elements",
                    detail::format_shape(shape)));
  }
  if (*bytes > 0 && values == nullptr) {
    throw InvalidArgument(
        fmt::format("NpyArray::from: values is null for shape {}", detail::format_shape(shape)));
  }
  NpyArray array;
  array.dtype = dtype_of<T>();
  array.shape = std::move(shape);
  array.data.resize(*bytes);
  if (*bytes > 0) std::memcpy(array.data.data(), values, *bytes);
  return array;
}

#define SCULPTOR_INSTANTIATE_NPY(T)                                       \
  template const T* NpyArray::as<T>(std::string_view) const;              \
  template std::vector<T> NpyArray::to_vector<T>(std::string_view) const; \
  template NpyArray NpyArray::from<T>(const T*, std::vector<std::int64_t>);
SCULPTOR_INSTANTIATE_NPY(bool)
SCULPTOR_INSTANTIATE_NPY(std::int8_t)
SCULPTOR_INSTANTIATE_NPY(std::int16_t)
SCULPTOR_INSTANTIATE_NPY(std::int32_t)
SCULPTOR_INSTANTIATE_NPY(std::int64_t)
SCULPTOR_INSTANTIATE_NPY(std::uint8_t)
SCULPTOR_INSTANTIATE_NPY(std::uint16_t)
SCULPTOR_INSTANTIATE_NPY(std::uint32_t)
SCULPTOR_INSTANTIATE_NPY(std::uint64_t)
SCULPTOR_INSTANTIATE_NPY(float)
SCULPTOR_INSTANTIATE_NPY(double)
#undef SCULPTOR_INSTANTIATE_NPY

NpyArray parse_npy(std::string_view bytes, const std::string& context) {
  if (bytes.size() < kMagic.size() || bytes.substr(0, kMagic.size()) != kMagic) {
    throw FormatError(fmt::format("{}: starts with {}, expected the .npy magic '\\x93NUMPY'",
                                  context, quote_excerpt(bytes.substr(0, kMagic.size()))));
  }
  if (bytes.size() < 8) {
    throw FormatError(fmt::format("{}: .npy file is {} bytes, too short for the version field",
                                  context, bytes.size()));
  }
  const auto major = static_cast<unsigned char>(bytes[6]);
  const auto minor = static_cast<unsigned char>(bytes[7]);
  if (major < 1 || major > 3 || minor != 0) {
    throw FormatError(fmt::format("{}: .npy format version {}.{}, expected 1.0, 2.0 or 3.0",
                                  context, major, minor));
  }
  const std::size_t prefix = major == 1 ? 10 : 12;
  if (bytes.size() < prefix) {
    throw FormatError(fmt::format(
        "{}: .npy file is {} bytes, too short for the header length field of version {}.0", context,
        bytes.size(), major));
  }
  const std::uint64_t header_len = major == 1 ? load_le<std::uint16_t>(bytes.data() + 8)
                                              : load_le<std::uint32_t>(bytes.data() + 8);
  if (header_len > bytes.size() - prefix) {
    throw FormatError(
        fmt::format("{}: .npy header length field is {} bytes, but only {} bytes follow it",
                    context, header_len, bytes.size() - prefix));
  }
  const detail::NpyHeader header =
      detail::parse_npy_header(bytes.substr(prefix, header_len), context);
  const std::string_view raw = bytes.substr(prefix + header_len);
  if (header.dtype == DType::Object) {
    if (!detail::byte_count(header.shape, 1)) {
      throw FormatError(fmt::format("{}: shape {} has more elements than can be addressed", context,
                                    detail::format_shape(header.shape)));
    }
    NpyArray array;
    array.dtype = DType::Object;
    array.shape = header.shape;
    array.data.assign(raw.begin(), raw.end());
    return array;
  }
  return detail::make_native_array(header.dtype, header.shape, raw, header.big_endian,
                                   header.fortran_order, context + ": .npy data");
}

std::string serialize_npy(const NpyArray& array) {
  check_consistent(array, "serialize_npy");
  if (array.dtype == DType::Bool) check_bool_bytes<InvalidArgument>(array.data, "serialize_npy");
  const DTypeInfo& d = info(array.dtype);
  const std::string descr = d.dtype == DType::Object
                                ? "|O"
                                : fmt::format("{}{}{}", d.size == 1 ? '|' : '<', d.kind, d.size);
  std::string shape;
  if (array.shape.size() == 1) {
    shape = fmt::format("({},)", array.shape[0]);
  } else {
    shape = fmt::format("({})", fmt::join(array.shape, ", "));
  }
  std::string header =
      fmt::format("{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}", descr, shape);
  // Spaces and a final newline pad the header so the data is aligned, as numpy writes it.
  std::size_t prefix = 10;
  auto padded = [&] { return (prefix + header.size() + 1 + kAlign - 1) / kAlign * kAlign; };
  if (padded() - prefix > std::numeric_limits<std::uint16_t>::max()) prefix = 12;
  const std::size_t header_len = padded() - prefix;
  header.resize(header_len - 1, ' ');
  header += '\n';

  std::string out;
  out.reserve(prefix + header_len + array.data.size());
  out += kMagic;
  out += static_cast<char>(prefix == 10 ? 1 : 2);
  out += '\0';
  for (std::size_t i = 0; i < prefix - 8; ++i) {
    out += static_cast<char>((header_len >> (8 * i)) & 0xff);
  }
  out += header;
  out.append(reinterpret_cast<const char*>(array.data.data()), array.data.size());
  return out;
}

NpyArray read_npy(const std::filesystem::path& path) {
  return parse_npy(read_file_bytes(path), path.string());
}

void write_npy(const std::filesystem::path& path, const NpyArray& array) {
  write_bytes_atomic(path, serialize_npy(array));
}

}  // namespace sculptor::io
