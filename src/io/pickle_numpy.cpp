// The globals a pickle may name and what calling them builds: numpy arrays (protocol 2-4
// _reconstruct + BUILD, protocol 5 _frombuffer), dtypes, scalars, and the bytes spellings of
// protocol 2. Nothing is imported or executed; each call is interpreted here.
#include <cstring>
#include <utility>

#include "io/npy_detail.hpp"
#include "io/unpickler.hpp"

namespace sculptor::io::detail {
namespace {

struct AllowedGlobal {
  std::string_view module, name;
  Callable fn;
};
// numpy >= 2 moved numpy.core to numpy._core; protocol 2 spells bytes as codecs.encode(str,
// 'latin1') and empty bytes as bytes().
constexpr AllowedGlobal kAllowedGlobals[] = {
    {"numpy.core.multiarray", "_reconstruct", Callable::Reconstruct},
    {"numpy._core.multiarray", "_reconstruct", Callable::Reconstruct},
    {"numpy", "ndarray", Callable::NdArray},
    {"numpy", "dtype", Callable::DType},
    {"numpy.core.multiarray", "scalar", Callable::Scalar},
    {"numpy._core.multiarray", "scalar", Callable::Scalar},
    {"numpy.core.numeric", "_frombuffer", Callable::FromBuffer},
    {"numpy._core.numeric", "_frombuffer", Callable::FromBuffer},
    {"_codecs", "encode", Callable::Encode},
    {"codecs", "encode", Callable::Encode},
    {"__builtin__", "bytes", Callable::Bytes},
    {"builtins", "bytes", Callable::Bytes},
};

}  // namespace

void Unpickler::load_global(std::string_view module, std::string_view name) {
  for (const auto& g : kAllowedGlobals) {
    if (g.module == module && g.name == name) {
      push_new(make(Kind::Global, GlobalValue{g.fn, fmt::format("{}.{}", module, name)}));
      return;
    }
  }
  throw FormatError(
      fmt::format("{}: refuses to load global '{}.{}' (only numpy arrays, dtypes and plain Python "
                  "containers are allowed)",
                  context_, printable(module), printable(name)));
}

DTypeValue Unpickler::dtype(std::uint32_t id, std::string_view role) const {
  return std::get<DTypeValue>(expect(id, Kind::DTypeObj, role).v);
}

std::vector<std::int64_t> Unpickler::shape(std::uint32_t id) const {
  const auto& dims = tuple(id, "the array shape");
  if (dims.size() > kMaxDims) fail(fmt::format("shape has {} dims", dims.size()));
  std::vector<std::int64_t> shape;
  for (const std::uint32_t dim : dims) {
    shape.push_back(integer(dim, "a shape dim"));
    if (shape.back() < 0) fail(fmt::format("shape has a negative dim {}", shape.back()));
  }
  return shape;
}

// Python 3 str -> bytes as codecs.encode(text, 'latin1') does; numpy also accepts str array
// data this way (pickles from Python 2).
std::string Unpickler::latin1_from_utf8(std::string_view text) const {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size();) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x80) {
      out += static_cast<char>(c);
      ++i;
      continue;
    }
    const auto next = i + 1 < text.size() ? static_cast<unsigned char>(text[i + 1]) : 0;
    if ((c != 0xc2 && c != 0xc3) || (next & 0xc0) != 0x80) {
      fail(fmt::format(
          "str at offset {} is not latin-1 text, expected only characters up to U+00FF", i));
    }
    out += static_cast<char>(((c & 0x03) << 6) | (next & 0x3f));
    i += 2;
  }
  return out;
}

std::string Unpickler::bytes_like(std::uint32_t id, std::string_view role) {
  const Obj& obj = objs_[id];
  if (obj.kind == Kind::Str) {
    charge(std::get<std::string>(obj.v).size());
    return latin1_from_utf8(std::get<std::string>(obj.v));
  }
  const std::string& bytes = std::get<std::string>(expect(id, Kind::Bytes, role).v);
  charge(bytes.size());
  return bytes;
}

Obj Unpickler::scalar(const DTypeValue& d, std::uint32_t data_id) {
  const std::string raw = bytes_like(data_id, "the scalar's data");
  const NpyArray a =
      make_native_array(d.dtype, {}, raw, d.big_endian, false, context_ + ": pickled numpy scalar");
  auto load = [&]<class T>(T) {
    T value;
    std::memcpy(&value, a.data.data(), sizeof(T));
    return value;
  };
  switch (d.dtype) {
    case DType::Bool:
      return make(Kind::Bool, a.data[0] != 0);
    case DType::Int8:
      return make(Kind::Int, std::int64_t{load(std::int8_t{})});
    case DType::Int16:
      return make(Kind::Int, std::int64_t{load(std::int16_t{})});
    case DType::Int32:
      return make(Kind::Int, std::int64_t{load(std::int32_t{})});
    case DType::Int64:
      return make(Kind::Int, load(std::int64_t{}));
    case DType::UInt8:
      return make(Kind::Int, std::int64_t{load(std::uint8_t{})});
    case DType::UInt16:
      return make(Kind::Int, std::int64_t{load(std::uint16_t{})});
    case DType::UInt32:
      return make(Kind::Int, std::int64_t{load(std::uint32_t{})});
    case DType::UInt64: {
      const std::uint64_t u = load(std::uint64_t{});
      if (!std::in_range<std::int64_t>(u)) fail(fmt::format("uint64 scalar {} exceeds int64", u));
      return make(Kind::Int, static_cast<std::int64_t>(u));
    }
    case DType::Float32:
      return make(Kind::Float, double{load(float{})});
    case DType::Float64:
      return make(Kind::Float, load(double{}));
    case DType::Object:
      break;
  }
  fail("object scalar with raw data");
}

std::uint32_t Unpickler::call(std::uint32_t fn_id, std::uint32_t args_id) {
  const Obj& fn_obj = objs_[fn_id];
  if (fn_obj.kind != Kind::Global) {
    fail(fmt::format("calls a {}, expected one of the allowed numpy globals",
                     kind_name(fn_obj.kind)));
  }
  const GlobalValue fn = std::get<GlobalValue>(fn_obj.v);
  const std::vector<std::uint32_t> args = tuple(args_id, "the call arguments");
  auto arity = [&](std::size_t lo, std::size_t hi) {
    if (args.size() < lo || args.size() > hi) {
      fail(fmt::format("calls {} with {} arguments, expected {} to {}", fn.name, args.size(), lo,
                       hi));
    }
  };
  switch (fn.fn) {
    case Callable::Reconstruct: {
      arity(3, 3);
      const Obj& cls = objs_[args[0]];
      if (cls.kind != Kind::Global || std::get<GlobalValue>(cls.v).fn != Callable::NdArray) {
        fail(fmt::format("calls {} on a {}, expected numpy.ndarray", fn.name, kind_name(cls.kind)));
      }
      return add(make(Kind::PendingArray, std::monostate{}));
    }
    case Callable::NdArray:
      fail("calls numpy.ndarray directly, expected _reconstruct or _frombuffer");
    case Callable::DType: {
      arity(1, 3);
      const std::string& code = str(args[0], "the dtype code");
      std::string_view bare = code;
      const bool big_endian = bare.starts_with('>');
      if (!bare.empty() && std::string_view("<>|=").find(bare[0]) != std::string_view::npos) {
        bare.remove_prefix(1);
      }
      const auto dtype = dtype_from_code(bare);
      if (!dtype) {
        fail(
            fmt::format("numpy dtype '{}' is not supported, expected bool, int8-64, uint8-64, "
                        "float32/64 or object",
                        printable(code)));
      }
      return add(make(Kind::DTypeObj, DTypeValue{*dtype, big_endian && dtype_size(*dtype) > 1}));
    }
    case Callable::Scalar: {
      arity(2, 2);
      const DTypeValue d = dtype(args[0], "the scalar's dtype");
      if (d.dtype == DType::Object) return args[1];  // numpy returns the object itself
      return add(scalar(d, args[1]));
    }
    case Callable::FromBuffer: {
      arity(4, 4);
      const std::string raw = bytes_like(args[0], "the array buffer");
      const DTypeValue d = dtype(args[1], "the array dtype");
      std::vector<std::int64_t> dims = shape(args[2]);
      const std::string& order = str(args[3], "the array order");
      if (order != "C" && order != "F") {
        fail(fmt::format("array order is '{}', expected 'C' or 'F'", printable(order)));
      }
      if (d.dtype == DType::Object) fail("object arrays cannot come from a buffer");
      return add(
          make(Kind::Array, make_native_array(d.dtype, std::move(dims), raw, d.big_endian,
                                              order == "F", context_ + ": pickled ndarray")));
    }
    case Callable::Encode: {
      arity(2, 2);
      const std::string& text = str(args[0], "the text to encode");
      const std::string& encoding = str(args[1], "the encoding");
      if (encoding != "latin1" && encoding != "latin-1") {
        fail(fmt::format("codecs.encode to '{}', expected 'latin1'", printable(encoding)));
      }
      charge(text.size());
      return add(make(Kind::Bytes, latin1_from_utf8(text)));
    }
    case Callable::Bytes:
      arity(0, 0);
      return add(make(Kind::Bytes, std::string()));
  }
  fail("unknown callable");
}

void Unpickler::build(std::uint32_t target_id, std::uint32_t state_id) {
  const Kind kind = objs_[target_id].kind;
  if (kind == Kind::DTypeObj) {
    objs_[target_id].v = build_dtype(std::get<DTypeValue>(objs_[target_id].v), state_id);
  } else if (kind == Kind::PendingArray) {
    Obj built = build_array(state_id);
    objs_[target_id] = std::move(built);
  } else {
    fail(fmt::format("BUILD on a {}, expected a numpy array or dtype", kind_name(kind)));
  }
}

// numpy's dtype state: (version, byteorder, subarray, names, fields, elsize, alignment,
// flags[, metadata]).
DTypeValue Unpickler::build_dtype(DTypeValue d, std::uint32_t state_id) const {
  const auto& state = tuple(state_id, "the dtype state");
  if (state.size() != 8 && state.size() != 9) {
    fail(fmt::format("dtype state has {} items, expected 8 or 9", state.size()));
  }
  const std::int64_t version = integer(state[0], "the dtype state version");
  if (version != 3 && version != 4) {
    fail(fmt::format("dtype state version {}, expected 3 or 4", version));
  }
  const std::string& order = str(state[1], "the dtype byte order");
  if (order != "<" && order != ">" && order != "|" && order != "=") {
    fail(fmt::format("dtype byte order '{}', expected '<', '>', '|' or '='", printable(order)));
  }
  for (std::size_t i = 2; i <= 4; ++i) {
    if (objs_[state[i]].kind != Kind::None) {
      fail(
          fmt::format("dtype state item {} (subarray, names or fields) is a {}; structured and "
                      "subarray dtypes are not supported",
                      i, kind_name(objs_[state[i]].kind)));
    }
  }
  d.big_endian = order == ">" && dtype_size(d.dtype) > 1;
  return d;
}

// ndarray state: ([version,] shape, dtype, is_fortran, rawdata).
Obj Unpickler::build_array(std::uint32_t state_id) {
  const std::vector<std::uint32_t> state = tuple(state_id, "the ndarray state");
  if (state.size() != 4 && state.size() != 5) {
    fail(fmt::format("ndarray state has {} items, expected 4 or 5", state.size()));
  }
  const std::size_t at = state.size() - 4;
  if (at == 1 && integer(state[0], "the ndarray state version") != 1) {
    fail("ndarray state version is not 1");
  }
  std::vector<std::int64_t> dims = shape(state[at]);
  const DTypeValue d = dtype(state[at + 1], "the ndarray dtype");
  const bool fortran = integer(state[at + 2], "the ndarray is_fortran flag") != 0;
  const std::uint32_t raw_id = state[at + 3];
  if (d.dtype == DType::Object) {
    const auto count = byte_count(dims, 1);
    const auto& items =
        std::get<std::vector<std::uint32_t>>(expect(raw_id, Kind::List, "object ndarray data").v);
    if (!count || *count != items.size()) {
      fail(
          fmt::format("object ndarray of shape {} has {} items", format_shape(dims), items.size()));
    }
    if (fortran && dims.size() > 1) fail("Fortran-ordered object arrays are not supported");
    return make(Kind::ObjectArray, ObjectArrayValue{std::move(dims), items});
  }
  const std::string raw = bytes_like(raw_id, "the ndarray data");
  return make(Kind::Array, make_native_array(d.dtype, std::move(dims), raw, d.big_endian, fortran,
                                             context_ + ": pickled ndarray"));
}

}  // namespace sculptor::io::detail
