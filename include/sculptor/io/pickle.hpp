#pragma once
// A restricted unpickler for the files numpy writes with np.save(allow_pickle=True), such as
// the official SCULPTOR model `paradict.npy` (a pickled dict of arrays).
// It accepts only dict, list, tuple, str, bytes, int, float, bool, None, numpy arrays and
// numpy dtypes/scalars (protocols 2-5) and refuses every other global with a FormatError.
// It never imports or executes anything.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "sculptor/io/npy.hpp"

namespace sculptor::io {

struct PyValue;
using PyList = std::vector<PyValue>;                      // list or tuple
using PyDict = std::vector<std::pair<PyValue, PyValue>>;  // insertion order kept

struct PyNone {};
struct PyBytes {
  std::string bytes;
};

struct PyValue {
  std::variant<PyNone, bool, std::int64_t, double, std::string, PyBytes, PyList, PyDict, NpyArray>
      value;

  bool is_dict() const { return std::holds_alternative<PyDict>(value); }
  bool is_array() const { return std::holds_alternative<NpyArray>(value); }
  // Looks up a str key in a dict; nullptr if absent or not a dict.
  const PyValue* find(std::string_view key) const;
};

// Unpickles `bytes`; `context` names the source in error messages.
PyValue unpickle(std::string_view bytes, const std::string& context);

// Reads an .npy file holding a 0-d object array (np.save of a dict) and returns the unpickled
// object. Throws FormatError if the file holds a numeric array instead.
PyValue read_pickled_npy(const std::filesystem::path& path);

}  // namespace sculptor::io
