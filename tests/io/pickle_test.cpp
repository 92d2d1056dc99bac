#include "sculptor/io/pickle.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <limits>

#include "npy_test_support.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::io {
namespace {

using test::from_hex;
using test::reference_array;
using test::TempDir;
using namespace std::string_literals;

// Pieces of hand-written pickles (opcode bytes from CPython's Lib/pickle.py).
std::string le(std::uint64_t v, int bytes) {
  std::string out;
  for (int i = 0; i < bytes; ++i) out += static_cast<char>((v >> (8 * i)) & 0xff);
  return out;
}
std::string sstr(std::string_view s) {  // SHORT_BINUNICODE
  std::string out = "\x8c";
  out += static_cast<char>(s.size());
  return out.append(s);
}
std::string ustr(std::string_view s) {  // BINUNICODE
  std::string out = "X";
  return out.append(le(s.size(), 4)).append(s);
}
std::string global(std::string_view module, std::string_view name) {
  std::string out = "c";
  return out.append(module).append("\n").append(name).append("\n");
}
const std::string kProto2 = "\x80\x02";

template <class F>
std::string format_error(F&& f) {
  try {
    f();
  } catch (const FormatError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("<other exception> ") + e.what();
  }
  return "<no exception>";
}

const PyValue& at(const PyValue& dict, std::string_view key) {
  const PyValue* v = dict.find(key);
  if (v == nullptr) throw std::runtime_error("missing key " + std::string(key));
  return *v;
}
template <class T>
const T& get(const PyValue& v) {
  return std::get<T>(v.value);
}
void expect_array(const PyValue& v, const NpyArray& expected, std::string_view what) {
  ASSERT_TRUE(v.is_array()) << what;
  const auto& a = get<NpyArray>(v);
  EXPECT_EQ(a.dtype, expected.dtype) << what;
  EXPECT_EQ(a.shape, expected.shape) << what;
  EXPECT_EQ(a.data, expected.data) << what;
}

TEST(Unpickle, PlainPythonValues) {
  const std::string pickle =
      kProto2 + "}(" +                                                //
      sstr("none") + "N" + sstr("t") + "\x88" + sstr("f") + "\x89" +  //
      sstr("i1") + "K\xff" + sstr("i2") + "M\x34\x12" +               //
      sstr("i4") + "J" + le(0xfffffffe, 4) +                          //
      sstr("l0") + std::string("\x8a\x00", 2) + sstr("lneg") + "\x8a\x01\xff" + sstr("lmin") +
      "\x8a\x08" + le(std::uint64_t{1} << 63, 8) +  //
      sstr("lmax") + "\x8a\x09" + le(std::numeric_limits<std::int64_t>::max(), 8) +
      std::string(1, '\0') +                                          //
      sstr("l4") + "\x8b" + le(2, 4) + "\x00\x01"s +                  //
      sstr("float") + "G" + std::string("\x3f\xf8\0\0\0\0\0\0", 8) +  //
      sstr("s") + ustr("h\xc3\xa9llo") + sstr("s8") + "\x8d" + le(1, 8) + "x" + sstr("b") +
      "C\x02" + std::string("\x00\xff", 2) + sstr("B") + "B" + le(3, 4) + "abc" + sstr("B8") +
      "\x8e" + le(1, 8) + "d" + sstr("ba") + "\x96" + le(1, 8) + "e" + sstr("latin1") +
      global("_codecs", "encode") + ustr("\xc3\xbf!") + ustr("latin1") + "\x86R" + sstr("nobytes") +
      global("__builtin__", "bytes") + ")R" +                          //
      sstr("list") + "](K\x01K\x02"s + "eK\x03"s + "a" +               //
      sstr("tuple") + "(K\x01K\x02K\x03K\x04t" + sstr("t0") + ")" +    //
      sstr("t1") + "K\x01\x85" + sstr("t3") + "K\x01K\x02K\x03\x87" +  //
      sstr("nested") + "}" + sstr("k") + "]s" + "u.";
  const PyValue v = unpickle(pickle, "plain.pkl");
  ASSERT_TRUE(v.is_dict());
  EXPECT_TRUE(std::holds_alternative<PyNone>(at(v, "none").value));
  EXPECT_TRUE(get<bool>(at(v, "t")));
  EXPECT_FALSE(get<bool>(at(v, "f")));
  EXPECT_EQ(get<std::int64_t>(at(v, "i1")), 255);
  EXPECT_EQ(get<std::int64_t>(at(v, "i2")), 0x1234);
  EXPECT_EQ(get<std::int64_t>(at(v, "i4")), -2);
  EXPECT_EQ(get<std::int64_t>(at(v, "l0")), 0);
  EXPECT_EQ(get<std::int64_t>(at(v, "lneg")), -1);
  EXPECT_EQ(get<std::int64_t>(at(v, "lmin")), std::numeric_limits<std::int64_t>::min());
  EXPECT_EQ(get<std::int64_t>(at(v, "lmax")), std::numeric_limits<std::int64_t>::max());
  EXPECT_EQ(get<std::int64_t>(at(v, "l4")), 256);
  EXPECT_EQ(get<double>(at(v, "float")), 1.5);
  EXPECT_EQ(get<std::string>(at(v, "s")), "h\xc3\xa9llo");
  EXPECT_EQ(get<std::string>(at(v, "s8")), "x");
  EXPECT_EQ(get<PyBytes>(at(v, "b")).bytes, std::string("\x00\xff", 2));
  EXPECT_EQ(get<PyBytes>(at(v, "B")).bytes, "abc");
  EXPECT_EQ(get<PyBytes>(at(v, "B8")).bytes, "d");
  EXPECT_EQ(get<PyBytes>(at(v, "ba")).bytes, "e");
  EXPECT_EQ(get<PyBytes>(at(v, "latin1")).bytes, "\xff!");
  EXPECT_EQ(get<PyBytes>(at(v, "nobytes")).bytes, "");
  const auto& list = get<PyList>(at(v, "list"));
  ASSERT_EQ(list.size(), 3U);
  EXPECT_EQ(get<std::int64_t>(list[2]), 3);
  EXPECT_EQ(get<PyList>(at(v, "tuple")).size(), 4U);
  EXPECT_TRUE(get<PyList>(at(v, "t0")).empty());
  EXPECT_EQ(get<PyList>(at(v, "t1")).size(), 1U);
  EXPECT_EQ(get<PyList>(at(v, "t3")).size(), 3U);
  EXPECT_TRUE(get<PyList>(at(at(v, "nested"), "k")).empty());
  EXPECT_EQ(v.find("absent"), nullptr);
  EXPECT_EQ(list[0].find("x"), nullptr);
}

TEST(Unpickle, MemoSharesObjectsMutatedAfterStoring) {
  // d = {'a': L, 'b': L} with L filled after both keys refer to it, then POP.
  const std::string pickle = kProto2 + "}q\x00("s + ustr("a") + "]q\x01" + ustr("b") + "h\x01u" +
                             "h\x01(K\x01K\x02"s + "e0.";
  const PyValue v = unpickle(pickle, "memo.pkl");
  EXPECT_EQ(get<PyList>(at(v, "a")).size(), 2U);
  EXPECT_EQ(get<PyList>(at(v, "b")).size(), 2U);
  // MEMOIZE numbers entries in order; DUP pushes the same object.
  const PyValue w = unpickle("\x80\x04]\x94\x32K\x07"s + "a0h\x00."s, "memoize.pkl");
  EXPECT_EQ(get<std::int64_t>(get<PyList>(w).at(0)), 7);
}

TEST(Unpickle, RepeatedDictKeyKeepsTheLastValue) {
  const PyValue v = unpickle(kProto2 + "}" + ustr("a") + "K\x01s" + ustr("a") + "K\x02s.", "f");
  ASSERT_EQ(get<PyDict>(v).size(), 1U);
  EXPECT_EQ(get<std::int64_t>(at(v, "a")), 2);
}

void expect_fixture_dict(const PyValue& d) {
  ASSERT_TRUE(d.is_dict());
  const std::vector<double> v = {0, 1, 2, 3, 4, 5};
  expect_array(at(d, "v"), NpyArray::from(v.data(), {2, 3}), "v");
  const std::vector<std::int32_t> f = {0, 1, 2, 3, 4, 5};
  expect_array(at(d, "f"), NpyArray::from(f.data(), {2, 3}), "f (Fortran order)");
  const std::vector<float> b = {1.5f, -2.0f, 4.25f};
  expect_array(at(d, "b"), NpyArray::from(b.data(), {3}), "b (big-endian)");
  const bool k[] = {true, false, false, true};
  expect_array(at(d, "k"), NpyArray::from(k, {4}), "k");
  EXPECT_EQ(get<double>(at(d, "s")), 2.5);
  EXPECT_EQ(get<std::int64_t>(at(d, "n")), 3);
  EXPECT_EQ(get<std::string>(at(d, "name")), "ab");
  const auto& l = get<PyList>(at(d, "l"));
  ASSERT_EQ(l.size(), 3U);
  EXPECT_EQ(get<std::int64_t>(l[0]), 1);
  EXPECT_TRUE(std::holds_alternative<PyNone>(l[1].value));
  EXPECT_TRUE(get<bool>(l[2]));
}

TEST(Unpickle, NumpyMadeFixturesProtocols2And5) {
  expect_fixture_dict(unpickle(from_hex(test::kDictP2Hex), "p2.pkl"));
  expect_fixture_dict(unpickle(from_hex(test::kDictP5Hex), "p5.pkl"));
}

TEST(ReadPickledNpy, ReadsNpSaveOfADict) {
  TempDir dir("pickled_npy");
  const auto path = dir / "paradict.npy";
  write_bytes_atomic(path, from_hex(test::kDictNpyP3Hex));
  expect_fixture_dict(read_pickled_npy(path));

  write_npy(dir / "numeric.npy", reference_array(DType::Float32));
  const std::string message = format_error([&] { read_pickled_npy(dir / "numeric.npy"); });
  EXPECT_NE(message.find("expected a pickled object array"), std::string::npos) << message;
  EXPECT_THROW(read_pickled_npy(dir / "absent.npy"), IoError);
}

TEST(Unpickle, RefusesEveryGlobalOutsideTheAllowList) {
  struct Case {
    std::string pickle, global;
  };
  const std::vector<Case> cases = {
      {kProto2 + global("os", "system") + ustr("ls") + "\x85R.", "os.system"},
      {kProto2 + global("posix", "system") + ustr("ls") + "\x85R.", "posix.system"},
      {"\x80\x04" + sstr("builtins") + sstr("eval") + "\x93" + sstr("1") + "\x85R.",
       "builtins.eval"},
      {kProto2 + global("__builtin__", "eval") + ".", "__builtin__.eval"},
      {kProto2 + global("numpy", "load") + ".", "numpy.load"},
      {kProto2 + global("numpy.core.multiarray", "_reconstruct_x") + ".",
       "numpy.core.multiarray._reconstruct_x"},
      {kProto2 + global("subprocess", "Popen") + ".", "subprocess.Popen"},
  };
  for (const auto& c : cases) {
    const std::string message = format_error([&] { unpickle(c.pickle, "evil.pkl"); });
    EXPECT_NE(message.find("evil.pkl: refuses to load global '" + c.global + "'"),
              std::string::npos)
        << message;
    EXPECT_NE(message.find("only numpy arrays, dtypes and plain Python containers"),
              std::string::npos);
  }
}

TEST(Unpickle, MaliciousInputGivesFormatErrorNotACrash) {
  std::string dag = "N";  // t = (t, t) sixty times: 2^60 values once expanded
  for (int i = 0; i < 60; ++i) dag += "2\x86";
  const std::string reconstruct = global("numpy.core.multiarray", "_reconstruct");
  const std::string f8 = global("numpy", "dtype") + ustr("f8") + "\x89\x88\x87R";
  struct Case {
    std::string pickle, expected;
  };
  const std::vector<Case> cases = {
      {"", "without a STOP"},
      {kProto2 + "N", "without a STOP"},
      {".", "stack is empty"},
      {"a.", "stack is empty"},
      {"]N(a.", "stack is empty"},
      {"]Ns.", "stack is empty"},
      {"]NNs.", "SETITEM target is a list"},
      {"h\x05.", "memo index 5 was never stored"},
      {"j\xff\xff\xff\xff.", "memo index 4294967295"},
      {"\x8d" + le(std::uint64_t{1} << 60, 8) + "x.", "needs 1152921504606846976 bytes"},
      {"B\xff\xff\xff\xffxyz.", "needs 4294967295 bytes"},
      {"\x96" + le(~std::uint64_t{0}, 8) + ".", "needs 18446744073709551615 bytes"},
      {"\x95" + le(1000, 8) + "N.", "frame of 1000 bytes"},
      {"\x8a\x09" + std::string(8, '\0') + "\x01.", "does not fit in 64 bits"},
      {"\x8a\x08" + le(0x8000000000000000ULL, 8).substr(0, 7) + "\x80", "without a STOP"},
      {"\x8b\xff\xff\xff\xff.", "negative"},
      {"\x80\x06N.", "protocol 6"},
      {"I1\n.", "unknown or not allowed"},
      {"NNt.", "needs a MARK"},
      {"}(Nu.", "SETITEMS with 1 values"},
      {"1.", "needs a MARK"},
      {")" + std::string(100000, '\x85') + ".", "more than 200 deep"},
      {"]q\x00h\x00"s + "a.", "contains itself"},
      {dag + ".", "expands to more than"},
      {"N)R.", "calls a None"},
      {"]}b.", "BUILD on a list"},
      {kProto2 + reconstruct + "NK\x00\x85"s + "C\x01" + "b\x87R.", "expected numpy.ndarray"},
      {kProto2 + global("numpy", "dtype") + ustr("U5") + "\x89\x88\x87R.", "'U5'"},
      {kProto2 + global("numpy", "dtype") + ustr("f8") + "\x89\x88\x87R.", "bare numpy dtype"},
      {kProto2 + reconstruct + global("numpy", "ndarray") + "K\x00\x85"s + "C\x01" + "b\x87R.",
       "never set"},
      {kProto2 + global("numpy.core.numeric", "_frombuffer") + "(C\x07" + std::string(7, '\0') +
           f8 + "K\x01\x85" + ustr("C") + "tR.",
       "data is 7 bytes, expected 8"},
      {kProto2 + global("numpy.core.numeric", "_frombuffer") + "(C\x08" + std::string(8, '\0') +
           f8 + "K\x01\x85" + ustr("K") + "tR.",
       "order is 'K'"},
      {kProto2 + global("numpy", "ndarray") + ")R.", "calls numpy.ndarray directly"},
      {kProto2 + global("_codecs", "encode") + ustr("\xe2\x82\xac") + ustr("latin1") + "\x86R.",
       "not latin-1"},
      {kProto2 + global("_codecs", "encode") + ustr("a") + ustr("rot13") + "\x86R.", "'rot13'"},
      {"\x80\x05\x97.", "out-of-band"},
      {"cnumpy", "ending in a newline"},
      {"\x80\x04" + sstr("numpy") + "K\x01\x93.", "the STACK_GLOBAL name is a int"},
  };
  for (const auto& c : cases) {
    const std::string message = format_error([&] { unpickle(c.pickle, "bad.pkl"); });
    EXPECT_NE(message.find(c.expected), std::string::npos)
        << "expected '" << c.expected << "', got: " << message;
    EXPECT_EQ(message.rfind("bad.pkl: ", 0), 0U) << message;
  }
}

TEST(Unpickle, NumpyScalarsBecomeDoubleOrInt64) {
  const std::string scalar = global("numpy.core.multiarray", "scalar");
  auto dtype = [](std::string_view code, std::string_view order) {
    return global("numpy", "dtype") + ustr(code) + "\x89\x88\x87R(K\x03" + ustr(order) +
           "NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tb"s;
  };
  const PyValue f = unpickle(
      kProto2 + scalar + dtype("f4", "<") + "C\x04" + std::string("\x00\x00\xc0\x3f", 4) + "\x86R.",
      "f");
  EXPECT_EQ(get<double>(f), 1.5);
  const PyValue i = unpickle(
      kProto2 + scalar + dtype("i2", ">") + "C\x02" + std::string("\xff\xfe", 2) + "\x86R.", "f");
  EXPECT_EQ(get<std::int64_t>(i), -2);
  const PyValue b = unpickle(kProto2 + scalar + dtype("b1", "|") + "C\x01\x01\x86R.", "f");
  EXPECT_TRUE(get<bool>(b));
  const std::string big_u8 = scalar + dtype("u8", "<") + "C\x08" + le(~0ULL, 8) + "\x86R.";
  EXPECT_NE(format_error([&] { unpickle(kProto2 + big_u8, "f"); }).find("exceeds int64"),
            std::string::npos);
}

void expect_reference_dict(const PyValue& d, const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_TRUE(d.is_dict());
  expect_array(at(d, "v_template"), reference_array(DType::Float64, {5, 3}), "v_template");
  expect_array(at(d, "faces"), reference_array(DType::UInt32, {4, 3}), "faces");
  expect_array(at(d, "fortran"), reference_array(DType::Float32), "fortran");
  expect_array(at(d, "big_endian"), reference_array(DType::Float64), "big_endian");
  expect_array(at(d, "big_endian_fortran"), reference_array(DType::Int32), "big_endian_fortran");
  expect_array(at(d, "flags"), reference_array(DType::Bool), "flags");
  expect_array(at(d, "empty"), reference_array(DType::Float64, {0, 3}), "empty");
  expect_array(at(d, "shared_a"), reference_array(DType::Float64, {2, 2}), "shared_a");
  expect_array(at(d, "shared_b"), reference_array(DType::Float64, {2, 2}), "shared_b");
  EXPECT_EQ(get<double>(at(d, "scalar_f8")), 3.5);
  EXPECT_EQ(get<std::int64_t>(at(d, "scalar_i4")), -7);
  EXPECT_EQ(get<std::int64_t>(at(d, "n")), 7);
  EXPECT_EQ(get<std::int64_t>(at(d, "big")), std::int64_t{1} << 40);
  EXPECT_EQ(get<std::int64_t>(at(d, "neg")), -3);
  EXPECT_EQ(get<double>(at(d, "ratio")), 0.125);
  EXPECT_EQ(get<std::string>(at(d, "name")), "h\xc3\xa9llo");
  EXPECT_TRUE(get<bool>(at(d, "flag")));
  EXPECT_TRUE(std::holds_alternative<PyNone>(at(d, "nothing").value));
  EXPECT_EQ(get<PyBytes>(at(d, "raw")).bytes, std::string("\x00\x01\xff", 3));
  const auto& list = get<PyList>(at(at(d, "nested"), "list"));
  ASSERT_EQ(list.size(), 3U);
  EXPECT_EQ(get<std::int64_t>(list[0]), 1);
  EXPECT_EQ(get<std::string>(list[1]), "two");
  const auto& tuple = get<PyList>(list[2]);
  ASSERT_EQ(tuple.size(), 2U);
  EXPECT_EQ(get<double>(tuple[0]), 3.0);
  EXPECT_TRUE(std::holds_alternative<PyNone>(tuple[1].value));
  EXPECT_TRUE(get<PyList>(at(at(d, "nested"), "empty")).empty());
}

TEST(UnpickleNumpyInterop, ReadsDictsNumpySavedWithProtocols2To5) {
  SCULPTOR_SKIP_WITHOUT_NUMPY();
  TempDir dir("pickle_numpy");
  ASSERT_EQ(test::run_numpy_reference("write", dir.path()), 0);
  expect_reference_dict(read_pickled_npy(dir / "dict_default.npy"), "np.save default");
  for (int protocol = 2; protocol <= 5; ++protocol) {
    const auto npy = dir / fmt::format("dict_p{}.npy", protocol);
    expect_reference_dict(read_pickled_npy(npy), npy.string());
    const auto pkl = dir / fmt::format("dict_p{}.pkl", protocol);
    expect_reference_dict(unpickle(read_file_bytes(pkl), pkl.string()), pkl.string());
  }
}

}  // namespace
}  // namespace sculptor::io
