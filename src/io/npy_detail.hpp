#pragma once
// Private helpers shared by the .npy reader and the unpickler (both turn numpy's raw element
// bytes into a native NpyArray).
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sculptor/io/npy.hpp"

namespace sculptor::io::detail {

// numpy's own limit is 32 dims (64 since numpy 2).
constexpr std::size_t kMaxDims = 64;

struct NpyHeader {
  DType dtype = DType::Float64;
  bool big_endian = false;
  bool fortran_order = false;
  std::vector<std::int64_t> shape;
};
// Parses the header text of a .npy file (after the length field); throws FormatError naming
// `context` and the field.
NpyHeader parse_npy_header(std::string_view text, const std::string& context);

// numpy type code without byte order: kind letter and item size ("f8", "u1", "b1", "O8").
std::optional<DType> dtype_from_code(std::string_view code);

// Untrusted text made printable for an error message: non-ASCII bytes become \xNN, and text
// longer than max_chars is cut with "...".
std::string printable(std::string_view text, std::size_t max_chars = 64);

std::string format_shape(const std::vector<std::int64_t>& shape);  // "[2,3]"

// Bytes that `shape` of `itemsize`-byte elements takes; nullopt on a negative dim, too many
// dims, or a count that overflows 63 bits.
std::optional<std::uint64_t> byte_count(const std::vector<std::int64_t>& shape,
                                        std::size_t itemsize);

// Builds an array in native little-endian C order from element bytes as stored (big-endian
// and/or Fortran order). Throws FormatError naming `context` if the byte count does not match
// the shape or a bool element is neither 0 nor 1.
NpyArray make_native_array(DType dtype, std::vector<std::int64_t> shape, std::string_view raw,
                           bool big_endian, bool fortran_order, const std::string& context);

}  // namespace sculptor::io::detail
