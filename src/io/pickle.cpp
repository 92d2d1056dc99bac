#include "sculptor/io/pickle.hpp"

#include <bit>
#include <cstring>

#include "io/npy_detail.hpp"
#include "io/unpickler.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::io {
namespace detail {
namespace {

// Opcode values from CPython's Lib/pickle.py.
// clang-format off
enum Op : std::uint8_t {
  kMark = '(', kStop = '.', kPop = '0', kPopMark = '1', kDup = '2', kBinBytes = 'B',
  kShortBinBytes = 'C', kBinFloat = 'G', kBinInt = 'J', kBinInt1 = 'K', kBinInt2 = 'M',
  kNone = 'N', kReduce = 'R', kBinUnicode = 'X', kEmptyList = ']', kAppend = 'a', kBuild = 'b',
  kGlobal = 'c', kAppends = 'e', kBinGet = 'h', kLongBinGet = 'j', kBinPut = 'q',
  kLongBinPut = 'r', kSetItem = 's', kTuple = 't', kSetItems = 'u', kEmptyDict = '}',
  kEmptyTuple = ')', kProto = 0x80, kNewObj = 0x81, kTuple1 = 0x85, kTuple2 = 0x86,
  kTuple3 = 0x87, kNewTrue = 0x88, kNewFalse = 0x89, kLong1 = 0x8a, kLong4 = 0x8b,
  kShortBinUnicode = 0x8c, kBinUnicode8 = 0x8d, kBinBytes8 = 0x8e, kNewObjEx = 0x92,
  kStackGlobal = 0x93, kMemoize = 0x94, kFrame = 0x95, kByteArray8 = 0x96, kNextBuffer = 0x97,
  kReadOnlyBuffer = 0x98,
};
// clang-format on

constexpr std::uint64_t kBudgetSlack = std::uint64_t{64} << 20;

}  // namespace

std::string_view kind_name(Kind kind) {
  // clang-format off
  constexpr std::string_view kNames[] = {
      "None", "bool", "int", "float", "str", "bytes", "list", "tuple", "dict", "ndarray",
      "ndarray without state", "object ndarray", "numpy dtype", "global"};
  // clang-format on
  return kNames[static_cast<std::size_t>(kind)];
}

// A pickle may make us copy about 4x its size (arrays built from its bytes, then converted);
// more means shared references are being used to multiply memory.
Unpickler::Unpickler(std::string_view in, const std::string& context)
    : in_(in), context_(context), budget_(4 * std::uint64_t{in.size()} + kBudgetSlack) {}

PyValue Unpickler::load() {
  while (true) {
    if (pos_ >= in_.size()) {
      throw FormatError(fmt::format("{}: pickle ends after {} bytes without a STOP opcode",
                                    context_, in_.size()));
    }
    op_pos_ = pos_;
    op_ = static_cast<std::uint8_t>(in_[pos_++]);
    if (op_ != kStop) {
      step();
      continue;
    }
    const std::uint32_t result = pop();
    expanded_.assign(objs_.size(), 0);
    if (expanded_size(result, 0) > kMaxValues) {
      throw FormatError(
          fmt::format("{}: pickle expands to more than {} values (through shared references)",
                      context_, kMaxValues));
    }
    return convert(result, 0);
  }
}

void Unpickler::fail(const std::string& what) const {
  throw FormatError(
      fmt::format("{}: pickle opcode 0x{:02x} at byte {}: {}", context_, op_, op_pos_, what));
}

std::string_view Unpickler::take(std::uint64_t n) {
  if (n > in_.size() - pos_) {
    fail(fmt::format("needs {} bytes, only {} are left", n, in_.size() - pos_));
  }
  const std::string_view s = in_.substr(pos_, n);
  pos_ += n;
  return s;
}

template <class U>
U Unpickler::read_le() {
  U value;
  std::memcpy(&value, take(sizeof(U)).data(), sizeof(U));
  return value;
}

std::string_view Unpickler::read_line() {
  const std::size_t end = in_.find('\n', pos_);
  if (end == std::string_view::npos || end - pos_ > kMaxGlobalName) {
    fail(fmt::format("expects a module or name of at most {} characters ending in a newline",
                     kMaxGlobalName));
  }
  const std::string_view line = in_.substr(pos_, end - pos_);
  pos_ = end + 1;
  return line;
}

void Unpickler::charge(std::uint64_t bytes) {
  if (bytes > budget_) {
    throw FormatError(
        fmt::format("{}: pickle would copy more than {} bytes in all (shared references expanded), "
                    "expected about its own size",
                    context_, 4 * std::uint64_t{in_.size()} + kBudgetSlack));
  }
  budget_ -= bytes;
}

std::uint32_t Unpickler::add(Obj obj) {
  if (objs_.size() >= kMaxObjects) fail(fmt::format("creates more than {} objects", kMaxObjects));
  objs_.push_back(std::move(obj));
  return static_cast<std::uint32_t>(objs_.size() - 1);
}

void Unpickler::push(std::uint32_t id) {
  if (stack_.size() >= kMaxObjects) fail(fmt::format("stack exceeds {} entries", kMaxObjects));
  stack_.push_back(id);
}

// As CPython, nothing below the innermost MARK is reachable until that MARK is popped.
std::uint32_t Unpickler::top() const {
  if (stack_.size() <= floor()) fail("needs a value but the stack is empty (above the MARK)");
  return stack_.back();
}

std::uint32_t Unpickler::pop() {
  const std::uint32_t id = top();
  stack_.pop_back();
  return id;
}

std::vector<std::uint32_t> Unpickler::pop_mark() {
  if (marks_.empty()) fail("needs a MARK but none is set");
  const std::size_t mark = marks_.back();
  marks_.pop_back();
  std::vector<std::uint32_t> items(stack_.begin() + static_cast<std::ptrdiff_t>(mark),
                                   stack_.end());
  stack_.resize(mark);
  return items;
}

void Unpickler::memo_put(std::uint64_t index) {
  if (memo_.size() >= kMaxObjects && !memo_.contains(index)) {
    fail(fmt::format("memo exceeds {} entries", kMaxObjects));
  }
  memo_[index] = top();
}

void Unpickler::memo_get(std::uint64_t index) {
  const auto it = memo_.find(index);
  if (it == memo_.end()) fail(fmt::format("memo index {} was never stored", index));
  push(it->second);
}

const Obj& Unpickler::expect(std::uint32_t id, Kind kind, std::string_view role) const {
  const Obj& obj = objs_[id];
  if (obj.kind != kind) {
    fail(fmt::format("{} is a {}, expected a {}", role, kind_name(obj.kind), kind_name(kind)));
  }
  return obj;
}

std::vector<std::uint32_t>& Unpickler::items_of(std::uint32_t id, Kind kind,
                                                std::string_view role) {
  expect(id, kind, role);
  return std::get<std::vector<std::uint32_t>>(objs_[id].v);
}

const std::string& Unpickler::str(std::uint32_t id, std::string_view role) const {
  return std::get<std::string>(expect(id, Kind::Str, role).v);
}

const std::vector<std::uint32_t>& Unpickler::tuple(std::uint32_t id, std::string_view role) const {
  return std::get<std::vector<std::uint32_t>>(expect(id, Kind::Tuple, role).v);
}

std::int64_t Unpickler::integer(std::uint32_t id, std::string_view role) const {
  const Obj& obj = objs_[id];
  if (obj.kind == Kind::Bool) return std::get<bool>(obj.v) ? 1 : 0;
  return std::get<std::int64_t>(expect(id, Kind::Int, role).v);
}

// LONG1/LONG4 payload: little-endian two's complement of any length.
std::int64_t Unpickler::decode_long(std::string_view b) const {
  if (b.empty()) return 0;
  const bool negative = static_cast<unsigned char>(b.back()) & 0x80;
  for (std::size_t i = 8; i < b.size(); ++i) {
    if (static_cast<unsigned char>(b[i]) != (negative ? 0xff : 0x00)) {
      fail(fmt::format("integer of {} bytes does not fit in 64 bits", b.size()));
    }
  }
  const std::size_t n = std::min<std::size_t>(b.size(), 8);
  std::uint64_t u = 0;
  for (std::size_t i = 0; i < n; ++i) {
    u |= std::uint64_t{static_cast<unsigned char>(b[i])} << (8 * i);
  }
  if (n < 8 && negative) u |= ~std::uint64_t{0} << (8 * n);
  const auto value = static_cast<std::int64_t>(u);
  if ((value < 0) != negative) {
    fail(fmt::format("integer of {} bytes does not fit in 64 bits", b.size()));
  }
  return value;
}

void Unpickler::step() {
  switch (op_) {
    case kProto: {
      const auto protocol = read_le<std::uint8_t>();
      if (protocol < 2 || protocol > 5) {
        fail(fmt::format("protocol {}, expected 2 to 5", protocol));
      }
      return;
    }
    case kFrame: {
      const auto n = read_le<std::uint64_t>();
      if (n > in_.size() - pos_) fail(fmt::format("frame of {} bytes overruns the data", n));
      return;
    }
    case kNone:
      return push_new(make(Kind::None, std::monostate{}));
    case kNewTrue:
      return push_new(make(Kind::Bool, true));
    case kNewFalse:
      return push_new(make(Kind::Bool, false));
    case kBinInt:
      return push_new(make(Kind::Int, std::int64_t{read_le<std::int32_t>()}));
    case kBinInt1:
      return push_new(make(Kind::Int, std::int64_t{read_le<std::uint8_t>()}));
    case kBinInt2:
      return push_new(make(Kind::Int, std::int64_t{read_le<std::uint16_t>()}));
    case kLong1:
      return push_new(make(Kind::Int, decode_long(take(read_le<std::uint8_t>()))));
    case kLong4: {
      const auto n = read_le<std::int32_t>();
      if (n < 0) fail(fmt::format("LONG4 length {} is negative", n));
      return push_new(make(Kind::Int, decode_long(take(static_cast<std::uint64_t>(n)))));
    }
    case kBinFloat: {
      const std::string_view b = take(8);  // stored big-endian
      std::uint64_t bits = 0;
      for (const char c : b) bits = (bits << 8) | static_cast<unsigned char>(c);
      return push_new(make(Kind::Float, std::bit_cast<double>(bits)));
    }
    case kShortBinUnicode:
      return push_new(make(Kind::Str, std::string(take(read_le<std::uint8_t>()))));
    case kBinUnicode:
      return push_new(make(Kind::Str, std::string(take(read_le<std::uint32_t>()))));
    case kBinUnicode8:
      return push_new(make(Kind::Str, std::string(take(read_le<std::uint64_t>()))));
    case kShortBinBytes:
      return push_new(make(Kind::Bytes, std::string(take(read_le<std::uint8_t>()))));
    case kBinBytes:
      return push_new(make(Kind::Bytes, std::string(take(read_le<std::uint32_t>()))));
    case kBinBytes8:
    case kByteArray8:
      return push_new(make(Kind::Bytes, std::string(take(read_le<std::uint64_t>()))));
    case kEmptyList:
      return push_new(make(Kind::List, std::vector<std::uint32_t>{}));
    case kEmptyTuple:
      return push_new(make(Kind::Tuple, std::vector<std::uint32_t>{}));
    case kEmptyDict:
      return push_new(make(Kind::Dict, std::vector<std::uint32_t>{}));
    case kMark:
      marks_.push_back(stack_.size());
      return;
    case kTuple:
      return push_new(make(Kind::Tuple, pop_mark()));
    case kTuple1:
    case kTuple2:
    case kTuple3: {
      std::vector<std::uint32_t> items(op_ - kTuple1 + 1);
      for (std::size_t i = items.size(); i-- > 0;) items[i] = pop();
      return push_new(make(Kind::Tuple, std::move(items)));
    }
    case kAppend: {
      const std::uint32_t value = pop();
      items_of(top(), Kind::List, "APPEND target").push_back(value);
      return;
    }
    case kAppends: {
      const auto values = pop_mark();
      auto& list = items_of(top(), Kind::List, "APPENDS target");
      list.insert(list.end(), values.begin(), values.end());
      return;
    }
    case kSetItem: {
      const std::uint32_t value = pop();
      const std::uint32_t key = pop();
      auto& dict = items_of(top(), Kind::Dict, "SETITEM target");
      dict.push_back(key);
      dict.push_back(value);
      return;
    }
    case kSetItems: {
      const auto pairs = pop_mark();
      if (pairs.size() % 2 != 0) {
        fail(fmt::format("SETITEMS with {} values, expected pairs", pairs.size()));
      }
      auto& dict = items_of(top(), Kind::Dict, "SETITEMS target");
      dict.insert(dict.end(), pairs.begin(), pairs.end());
      return;
    }
    case kPop:
      if (stack_.size() == floor() && !marks_.empty()) {
        marks_.pop_back();  // as CPython: POP right after MARK discards the mark
      } else {
        pop();
      }
      return;
    case kPopMark:
      pop_mark();
      return;
    case kDup:
      return push(top());
    case kBinPut:
      return memo_put(read_le<std::uint8_t>());
    case kLongBinPut:
      return memo_put(read_le<std::uint32_t>());
    case kMemoize:
      return memo_put(memo_.size());
    case kBinGet:
      return memo_get(read_le<std::uint8_t>());
    case kLongBinGet:
      return memo_get(read_le<std::uint32_t>());
    case kGlobal: {
      const std::string_view module = read_line();
      return load_global(module, read_line());
    }
    case kStackGlobal: {
      const std::string name = str(pop(), "the STACK_GLOBAL name");
      return load_global(str(pop(), "the STACK_GLOBAL module"), name);
    }
    case kReduce:
    case kNewObj: {
      const std::uint32_t args = pop();
      const std::uint32_t fn = pop();
      return push(call(fn, args));
    }
    case kNewObjEx: {
      const std::uint32_t kwargs = pop();
      const std::uint32_t args = pop();
      const std::uint32_t cls = pop();
      if (!std::get<std::vector<std::uint32_t>>(expect(kwargs, Kind::Dict, "NEWOBJ_EX keywords").v)
               .empty()) {
        fail("NEWOBJ_EX with keyword arguments");
      }
      return push(call(cls, args));
    }
    case kBuild: {
      const std::uint32_t state = pop();
      return build(top(), state);
    }
    case kNextBuffer:
    case kReadOnlyBuffer:
      fail("out-of-band buffers (protocol 5 buffer_callback) are not supported");
    default:
      fail(
          "opcode is unknown or not allowed (expected the binary opcodes of protocols 2-5 that "
          "numpy arrays and plain containers need)");
  }
}

void Unpickler::fail_depth() const {
  throw FormatError(fmt::format("{}: pickle nests containers more than {} deep, or contains itself",
                                context_, kMaxDepth));
}

// How many values `id` becomes once shared references are copied (capped past the limit),
// so that a small pickle of (t, t) pairs is refused before anything is built.
std::uint64_t Unpickler::expanded_size(std::uint32_t id, int depth) {
  if (depth > kMaxDepth) fail_depth();
  if (expanded_[id] != 0) return expanded_[id];
  const Obj& obj = objs_[id];
  std::uint64_t n = 1;
  auto add = [&](std::uint64_t more) { n = std::min<std::uint64_t>(n + more, kMaxValues + 1); };
  if (obj.kind == Kind::List || obj.kind == Kind::Tuple || obj.kind == Kind::Dict) {
    for (const std::uint32_t child : std::get<std::vector<std::uint32_t>>(obj.v)) {
      add(expanded_size(child, depth + 1));
    }
  } else if (obj.kind == Kind::ObjectArray) {
    const auto& array = std::get<ObjectArrayValue>(obj.v);
    std::uint64_t lists = 1;  // nested lists at each dim
    for (const std::int64_t dim : array.shape) {
      add(lists);
      lists = std::min<std::uint64_t>(lists * static_cast<std::uint64_t>(dim), kMaxValues + 1);
    }
    const int item_depth = depth + static_cast<int>(array.shape.size());
    for (const std::uint32_t item : array.items) add(expanded_size(item, item_depth));
  }
  expanded_[id] = n;
  return n;
}

void Unpickler::visit(int depth) {
  if (depth > kMaxDepth) fail_depth();
  if (++values_ > kMaxValues) {
    throw FormatError(
        fmt::format("{}: pickle expands to more than {} values (through shared references)",
                    context_, kMaxValues));
  }
}

PyValue Unpickler::convert(std::uint32_t id, int depth) {
  visit(depth);
  const Obj& obj = objs_[id];
  PyValue out;
  switch (obj.kind) {
    case Kind::None:
      out.value.emplace<PyNone>();
      break;
    case Kind::Bool:
      out.value.emplace<bool>(std::get<bool>(obj.v));
      break;
    case Kind::Int:
      out.value.emplace<std::int64_t>(std::get<std::int64_t>(obj.v));
      break;
    case Kind::Float:
      out.value.emplace<double>(std::get<double>(obj.v));
      break;
    case Kind::Str:
      charge(std::get<std::string>(obj.v).size());
      out.value.emplace<std::string>(std::get<std::string>(obj.v));
      break;
    case Kind::Bytes:
      charge(std::get<std::string>(obj.v).size());
      out.value.emplace<PyBytes>(PyBytes{std::get<std::string>(obj.v)});
      break;
    case Kind::List:
    case Kind::Tuple: {
      auto& list = out.value.emplace<PyList>();
      for (const std::uint32_t item : std::get<std::vector<std::uint32_t>>(obj.v)) {
        list.push_back(convert(item, depth + 1));
      }
      break;
    }
    case Kind::Dict: {
      auto& dict = out.value.emplace<PyDict>();
      std::unordered_map<std::string, std::size_t> str_keys;  // a repeated key overwrites
      const auto& items = std::get<std::vector<std::uint32_t>>(obj.v);
      for (std::size_t i = 0; i + 1 < items.size(); i += 2) {
        PyValue key = convert(items[i], depth + 1);
        PyValue value = convert(items[i + 1], depth + 1);
        if (const auto* s = std::get_if<std::string>(&key.value)) {
          const auto [it, inserted] = str_keys.emplace(*s, dict.size());
          if (!inserted) {
            dict[it->second].second = std::move(value);
            continue;
          }
        }
        dict.emplace_back(std::move(key), std::move(value));
      }
      break;
    }
    case Kind::Array:
      charge(std::get<NpyArray>(obj.v).data.size());
      out.value.emplace<NpyArray>(std::get<NpyArray>(obj.v));
      break;
    case Kind::ObjectArray: {
      const auto& array = std::get<ObjectArrayValue>(obj.v);
      std::size_t next = 0;
      return nested(array, 0, next, depth);
    }
    case Kind::PendingArray:
      throw FormatError(fmt::format(
          "{}: pickle holds an ndarray whose state was never set (no BUILD)", context_));
    case Kind::DTypeObj:
    case Kind::Global:
      throw FormatError(
          fmt::format("{}: pickle holds a bare {}, expected only arrays, numbers, strings, bytes, "
                      "None and containers",
                      context_, kind_name(obj.kind)));
  }
  return out;
}

// An object ndarray becomes its element (0-d, as np.save of a dict) or nested lists.
PyValue Unpickler::nested(const ObjectArrayValue& array, std::size_t dim, std::size_t& next,
                          int depth) {
  if (dim == array.shape.size()) return convert(array.items[next++], depth);
  visit(depth);
  PyValue out;
  auto& list = out.value.emplace<PyList>();
  for (std::int64_t i = 0; i < array.shape[dim]; ++i) {
    list.push_back(nested(array, dim + 1, next, depth + 1));
  }
  return out;
}

}  // namespace detail

const PyValue* PyValue::find(std::string_view key) const {
  const auto* dict = std::get_if<PyDict>(&value);
  if (dict == nullptr) return nullptr;
  for (const auto& [k, v] : *dict) {
    const auto* s = std::get_if<std::string>(&k.value);
    if (s != nullptr && *s == key) return &v;
  }
  return nullptr;
}

PyValue unpickle(std::string_view bytes, const std::string& context) {
  return detail::Unpickler(bytes, context).load();
}

PyValue read_pickled_npy(const std::filesystem::path& path) {
  const std::string context = path.string();
  const NpyArray array = parse_npy(read_file_bytes(path), context);
  if (array.dtype != DType::Object) {
    throw FormatError(
        fmt::format("{}: holds a {} array of shape {}, expected a pickled object array (np.save of "
                    "a dict with allow_pickle=True)",
                    context, dtype_name(array.dtype), detail::format_shape(array.shape)));
  }
  const std::string_view pickle(reinterpret_cast<const char*>(array.data.data()),
                                array.data.size());
  return unpickle(pickle, context);
}

}  // namespace sculptor::io
