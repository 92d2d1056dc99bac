#pragma once
// numpy .npy arrays (format versions 1-3) in memory and on disk.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "sculptor/core/error.hpp"

namespace sculptor::io {

enum class DType : std::uint8_t {
  Bool,
  Int8,
  Int16,
  Int32,
  Int64,
  UInt8,
  UInt16,
  UInt32,
  UInt64,
  Float32,
  Float64,
  Object,  // pickled Python objects ('|O'); NpyArray::data then holds the raw pickle bytes
};

std::size_t dtype_size(DType dtype);       // bytes per element (Object: 0)
std::string_view dtype_name(DType dtype);  // "float32", "int64", ...

// Defined here rather than instantiated in npy.cpp so that it works in constant expressions.
template <class T>
constexpr DType dtype_of() {
  using U = std::remove_cv_t<T>;
  if constexpr (std::is_same_v<U, bool>)
    return DType::Bool;
  else if constexpr (std::is_same_v<U, std::int8_t>)
    return DType::Int8;
  else if constexpr (std::is_same_v<U, std::int16_t>)
    return DType::Int16;
  else if constexpr (std::is_same_v<U, std::int32_t>)
    return DType::Int32;
  else if constexpr (std::is_same_v<U, std::int64_t>)
    return DType::Int64;
  else if constexpr (std::is_same_v<U, std::uint8_t>)
    return DType::UInt8;
  else if constexpr (std::is_same_v<U, std::uint16_t>)
    return DType::UInt16;
  else if constexpr (std::is_same_v<U, std::uint32_t>)
    return DType::UInt32;
  else if constexpr (std::is_same_v<U, std::uint64_t>)
    return DType::UInt64;
  else if constexpr (std::is_same_v<U, float>)
    return DType::Float32;
  else if constexpr (std::is_same_v<U, double>)
    return DType::Float64;
  else
    static_assert(sizeof(U) == 0, "dtype_of: no numpy dtype for this C++ type");
}

// An n-d array as numpy holds it. `data` is always in native little-endian byte order and C
// (row-major) order: readers convert big-endian and Fortran-ordered files on load.
struct NpyArray {
  DType dtype = DType::Float64;
  std::vector<std::int64_t> shape;  // empty = 0-d scalar
  std::vector<std::uint8_t> data;   // size() * dtype_size(dtype) bytes

  std::int64_t size() const;  // product of shape (1 for 0-d)

  // Typed view of the data; throws FormatError naming `what` if dtype differs from T.
  template <class T>
  const T* as(std::string_view what = "array") const;

  // Copy of the values converted to T from any numeric dtype (bool/int/float).
  // Throws FormatError naming `what` for Object arrays.
  template <class T>
  std::vector<T> to_vector(std::string_view what = "array") const;

  template <class T>
  static NpyArray from(const T* values, std::vector<std::int64_t> shape);
};

// Parses the bytes of one .npy file. `context` names the source in error messages
// ("model.npz: key 'shapedirs'"). Throws FormatError on any malformed input.
NpyArray parse_npy(std::string_view bytes, const std::string& context);
// Serialises to .npy bytes (version 1.0, or 2.0 when the header needs it), C order, little endian.
std::string serialize_npy(const NpyArray& array);

NpyArray read_npy(const std::filesystem::path& path);
void write_npy(const std::filesystem::path& path, const NpyArray& array);  // atomic

}  // namespace sculptor::io
