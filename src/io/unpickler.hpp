#pragma once
// Private: the restricted unpickler behind sculptor/io/pickle.hpp. pickle.cpp runs the opcodes
// and converts the result to PyValue; pickle_numpy.cpp implements the few globals a pickle may
// call (numpy's array, dtype and scalar constructors).
#include <cstdint>
#include <deque>
#include <string>
#include <string_view>
#include <unordered_map>
#include <variant>
#include <vector>

#include "sculptor/io/pickle.hpp"

namespace sculptor::io::detail {

// Limits on what an untrusted pickle may make us build. numpy's own pickles of a dict of
// arrays stay far below them; they stop a few hostile bytes from exhausting memory or stack.
constexpr std::size_t kMaxObjects = std::size_t{1} << 21;
constexpr std::size_t kMaxValues = std::size_t{1} << 22;  // after expanding shared references
constexpr int kMaxDepth = 200;                            // Python's own limit is ~1000 frames
constexpr std::size_t kMaxGlobalName = 256;

enum class Kind : std::uint8_t {
  None,
  Bool,
  Int,
  Float,
  Str,
  Bytes,
  List,
  Tuple,
  Dict,
  Array,
  PendingArray,
  ObjectArray,
  DTypeObj,
  Global
};
std::string_view kind_name(Kind kind);

enum class Callable : std::uint8_t {
  Reconstruct,
  NdArray,
  DType,
  Scalar,
  FromBuffer,
  Encode,
  Bytes
};

struct DTypeValue {
  DType dtype = DType::Float64;
  bool big_endian = false;
};
struct ObjectArrayValue {
  std::vector<std::int64_t> shape;
  std::vector<std::uint32_t> items;
};
struct GlobalValue {
  Callable fn;
  std::string name;
};

// One Python object. Objects live in an arena and refer to each other by index, so that memo
// sharing and in-place mutation (APPEND after MEMOIZE) behave as in Python, and a pickle that
// builds a cycle cannot leak or recurse in a destructor. List, Tuple and Dict hold indices
// (Dict as key, value, key, value...); Str, Bytes hold the bytes; PendingArray is an ndarray
// made by _reconstruct that awaits its BUILD state.
struct Obj {
  Kind kind = Kind::None;
  std::variant<std::monostate, bool, std::int64_t, double, std::string, std::vector<std::uint32_t>,
               NpyArray, DTypeValue, ObjectArrayValue, GlobalValue>
      v;
};

template <class T>
Obj make(Kind kind, T value) {
  Obj obj;
  obj.kind = kind;
  obj.v.emplace<T>(std::move(value));
  return obj;
}

class Unpickler {
 public:
  Unpickler(std::string_view in, const std::string& context);
  PyValue load();

 private:
  // pickle.cpp: input, stack, memo and opcodes.
  [[noreturn]] void fail(const std::string& what) const;
  std::string_view take(std::uint64_t n);
  template <class U>
  U read_le();
  std::string_view read_line();
  void charge(std::uint64_t bytes);
  std::uint32_t add(Obj obj);
  void push(std::uint32_t id);
  void push_new(Obj obj) { push(add(std::move(obj))); }
  std::size_t floor() const { return marks_.empty() ? 0 : marks_.back(); }
  std::uint32_t top() const;
  std::uint32_t pop();
  std::vector<std::uint32_t> pop_mark();
  void memo_put(std::uint64_t index);
  void memo_get(std::uint64_t index);
  const Obj& expect(std::uint32_t id, Kind kind, std::string_view role) const;
  std::vector<std::uint32_t>& items_of(std::uint32_t id, Kind kind, std::string_view role);
  const std::string& str(std::uint32_t id, std::string_view role) const;
  const std::vector<std::uint32_t>& tuple(std::uint32_t id, std::string_view role) const;
  std::int64_t integer(std::uint32_t id, std::string_view role) const;
  std::int64_t decode_long(std::string_view bytes) const;
  void step();

  // pickle_numpy.cpp: the allowed globals, what calling them builds, and BUILD state.
  void load_global(std::string_view module, std::string_view name);
  std::uint32_t call(std::uint32_t fn_id, std::uint32_t args_id);
  void build(std::uint32_t target_id, std::uint32_t state_id);
  DTypeValue build_dtype(DTypeValue dtype, std::uint32_t state_id) const;
  Obj build_array(std::uint32_t state_id);
  Obj scalar(const DTypeValue& dtype, std::uint32_t data_id);
  DTypeValue dtype(std::uint32_t id, std::string_view role) const;
  std::vector<std::int64_t> shape(std::uint32_t id) const;
  std::string latin1_from_utf8(std::string_view text) const;
  std::string bytes_like(std::uint32_t id, std::string_view role);

  // pickle.cpp: conversion of the result.
  [[noreturn]] void fail_depth() const;
  std::uint64_t expanded_size(std::uint32_t id, int depth);
  void visit(int depth);
  PyValue convert(std::uint32_t id, int depth);
  PyValue nested(const ObjectArrayValue& array, std::size_t dim, std::size_t& next, int depth);

  std::string_view in_;
  const std::string& context_;
  std::size_t pos_ = 0;
  std::size_t op_pos_ = 0;
  std::uint8_t op_ = 0;
  std::uint64_t budget_;  // bytes the pickle may still make us copy
  std::size_t values_ = 0;
  std::vector<std::uint64_t> expanded_;  // expanded_size() per object, 0 = not yet known
  std::deque<Obj> objs_;                 // a deque keeps references stable while objects are added
  std::vector<std::uint32_t> stack_;
  std::vector<std::size_t> marks_;
  std::unordered_map<std::uint64_t, std::uint32_t> memo_;
};

}  // namespace sculptor::io::detail
