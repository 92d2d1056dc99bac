#include "sculptor/io/npy.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "npy_test_support.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::io {
namespace {

using test::kNumericDTypes;
using test::reference_array;
using test::TempDir;

static_assert(dtype_of<double>() == DType::Float64);
static_assert(dtype_of<const std::uint16_t>() == DType::UInt16);

// .npy bytes made by hand: `dict` is the header text before padding.
std::string make_npy(std::string_view dict, std::string_view data, int major = 1,
                     std::size_t align = 64) {
  const std::size_t prefix = major == 1 ? 10 : 12;
  std::string header(dict);
  while ((prefix + header.size() + 1) % align != 0) header += ' ';
  header += '\n';
  std::string out = "\x93NUMPY";
  out += static_cast<char>(major);
  out += '\0';
  for (std::size_t i = 0; i < prefix - 8; ++i) {
    out += static_cast<char>((header.size() >> (8 * i)) & 0xff);
  }
  return out + header + std::string(data);
}

template <class T>
std::string raw_bytes(const std::vector<T>& values) {
  return std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
}

template <class T>
std::vector<T> values_of(const NpyArray& a) {
  const T* p = a.as<T>();
  return std::vector<T>(p, p + a.size());
}

std::string reversed_elements(std::string bytes, std::size_t itemsize) {
  for (std::size_t i = 0; i < bytes.size(); i += itemsize) {
    std::reverse(bytes.begin() + static_cast<std::ptrdiff_t>(i),
                 bytes.begin() + static_cast<std::ptrdiff_t>(i + itemsize));
  }
  return bytes;
}

NpyArray random_array(DType dtype, std::vector<std::int64_t> shape, std::mt19937& rng) {
  NpyArray a;
  a.dtype = dtype;
  a.shape = std::move(shape);
  a.data.resize(static_cast<std::size_t>(a.size()) * dtype_size(dtype));
  for (auto& b : a.data) {
    b = static_cast<std::uint8_t>(dtype == DType::Bool ? rng() % 2 : rng() % 256);
  }
  return a;
}

void expect_same(const NpyArray& a, const NpyArray& b) {
  EXPECT_EQ(a.dtype, b.dtype);
  EXPECT_EQ(a.shape, b.shape);
  EXPECT_EQ(a.data, b.data);
}

std::string error_message(auto&& fn) {
  return sculptor::test::error_message<FormatError>(fn);
}

const std::vector<std::vector<std::int64_t>> kShapes = {{}, {0}, {7}, {2, 3, 4}, {1, 0, 5}};

TEST(NpyRoundTrip, EveryDtypeAndShapeSerializeParseBitExact) {
  std::mt19937 rng(7);
  for (const DType dtype : kNumericDTypes) {
    for (const auto& shape : kShapes) {
      const NpyArray a = random_array(dtype, shape, rng);
      const std::string bytes = serialize_npy(a);
      const auto header_len =
          static_cast<std::uint8_t>(bytes[8]) | (static_cast<std::uint8_t>(bytes[9]) << 8);
      EXPECT_EQ((10 + header_len) % 64, 0U) << dtype_name(dtype);
      EXPECT_EQ(bytes[6], 1);  // version 1.0 suffices for any header we write
      EXPECT_EQ(bytes[10 + header_len - 1], '\n');
      expect_same(parse_npy(bytes, "mem"), a);
    }
  }
}

TEST(NpyRoundTrip, EveryDtypeWriteReadFileBitExact) {
  TempDir dir("npy_files");
  std::mt19937 rng(11);
  for (const DType dtype : kNumericDTypes) {
    const NpyArray a = random_array(dtype, {3, 5}, rng);
    const auto path = dir / fmt::format("{}.npy", dtype_name(dtype));
    write_npy(path, a);
    expect_same(read_npy(path), a);
    EXPECT_EQ(read_file_bytes(path), serialize_npy(a));
  }
}

TEST(NpyRoundTrip, ObjectArrayKeepsPickleBytes) {
  NpyArray a;
  a.dtype = DType::Object;
  a.data = {0x80, 0x02, 'N', '.'};
  const NpyArray b = parse_npy(serialize_npy(a), "mem");
  expect_same(b, a);
  EXPECT_NE(serialize_npy(a).find("'descr': '|O'"), std::string::npos);
}

TEST(NpyArrayApi, FromAsAndToVectorAgree) {
  const std::vector<std::int16_t> values = {-3, 0, 7, 300, -32768, 32767};
  const NpyArray a = NpyArray::from(values.data(), {2, 3});
  EXPECT_EQ(a.dtype, DType::Int16);
  EXPECT_EQ(a.size(), 6);
  EXPECT_EQ(values_of<std::int16_t>(a), values);
  EXPECT_EQ(a.to_vector<double>(), (std::vector<double>{-3, 0, 7, 300, -32768, 32767}));
  EXPECT_EQ(a.to_vector<std::int64_t>().back(), 32767);
  const std::vector<bool> flags = a.to_vector<bool>();
  EXPECT_EQ(flags, (std::vector<bool>{true, false, true, true, true, true}));

  const bool bools[] = {true, false, true};
  const NpyArray b = NpyArray::from(bools, {3});
  EXPECT_EQ(b.to_vector<std::uint8_t>(), (std::vector<std::uint8_t>{1, 0, 1}));
  EXPECT_EQ(NpyArray::from<float>(nullptr, {0, 4}).size(), 0);
  EXPECT_THROW(NpyArray::from<float>(nullptr, {2}), InvalidArgument);
  EXPECT_THROW(NpyArray::from(bools, {-1}), InvalidArgument);
}

TEST(NpyArrayApi, AsNamesTheArrayOnDtypeMismatch) {
  const std::vector<float> values = {1, 2};
  const NpyArray a = NpyArray::from(values.data(), {2});
  const std::string message = error_message([&] { a.as<double>("model.npz: key 'x'"); });
  EXPECT_NE(message.find("model.npz: key 'x'"), std::string::npos) << message;
  EXPECT_NE(message.find("float32"), std::string::npos) << message;
  EXPECT_NE(message.find("float64"), std::string::npos) << message;
}

TEST(NpyArrayApi, ToVectorRefusesValuesTheTargetCannotHold) {
  const std::vector<double> nan = {std::nan("")};
  EXPECT_THROW(NpyArray::from(nan.data(), {1}).to_vector<std::int32_t>(), FormatError);
  const std::vector<double> half = {2.5};
  EXPECT_THROW(NpyArray::from(half.data(), {1}).to_vector<std::int64_t>(), FormatError);
  const std::vector<double> huge = {1e300};
  EXPECT_THROW(NpyArray::from(huge.data(), {1}).to_vector<float>(), FormatError);
  EXPECT_THROW(NpyArray::from(huge.data(), {1}).to_vector<std::uint64_t>(), FormatError);
  const std::vector<std::int32_t> big = {300, -1};
  EXPECT_THROW(NpyArray::from(big.data(), {2}).to_vector<std::int8_t>(), FormatError);
  EXPECT_THROW(NpyArray::from(big.data(), {2}).to_vector<std::uint32_t>(), FormatError);
  const std::vector<double> exact = {-4.0, 65535.0};
  EXPECT_EQ(NpyArray::from(exact.data(), {2}).to_vector<std::int32_t>(),
            (std::vector<std::int32_t>{-4, 65535}));
  const std::vector<double> inf = {INFINITY};
  EXPECT_TRUE(std::isinf(NpyArray::from(inf.data(), {1}).to_vector<float>()[0]));

  NpyArray object;
  object.dtype = DType::Object;
  EXPECT_THROW(object.to_vector<double>(), FormatError);
}

TEST(NpyParse, FortranOrderIsConvertedToCOrder) {
  // element (i,j,k) of shape (2,3,4) holds 100i+10j+k; Fortran order stores i fastest.
  std::vector<std::int32_t> fortran, c_order;
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 2; ++i) fortran.push_back(100 * i + 10 * j + k);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 4; ++k) c_order.push_back(100 * i + 10 * j + k);
  const NpyArray a = parse_npy(
      make_npy("{'descr': '<i4', 'fortran_order': True, 'shape': (2, 3, 4), }", raw_bytes(fortran)),
      "mem");
  EXPECT_EQ(a.shape, (std::vector<std::int64_t>{2, 3, 4}));
  EXPECT_EQ(values_of<std::int32_t>(a), c_order);

  const std::vector<double> line = {1, 2, 3};
  const NpyArray b = parse_npy(
      make_npy("{'descr': '<f8', 'fortran_order': True, 'shape': (3,), }", raw_bytes(line)), "mem");
  EXPECT_EQ(values_of<double>(b), line);
}

TEST(NpyParse, BigEndianIsConvertedToNative) {
  const std::vector<double> f8 = {1.5, -2.25, 1e300};
  const NpyArray a = parse_npy(make_npy("{'descr': '>f8', 'fortran_order': False, 'shape': (3,), }",
                                        reversed_elements(raw_bytes(f8), 8)),
                               "mem");
  EXPECT_EQ(values_of<double>(a), f8);

  const std::vector<std::uint16_t> u2 = {1, 0x1234, 0xfffe};
  const NpyArray b = parse_npy(make_npy("{'descr': '>u2', 'fortran_order': False, 'shape': (3,), }",
                                        reversed_elements(raw_bytes(u2), 2)),
                               "mem");
  EXPECT_EQ(values_of<std::uint16_t>(b), u2);

  // Big-endian and Fortran at once: (2,2) [[1,2],[3,4]] stored column by column.
  const std::vector<std::int64_t> fortran = {1, 3, 2, 4};
  const NpyArray c =
      parse_npy(make_npy("{'descr': '>i8', 'fortran_order': True, 'shape': (2, 2), }",
                         reversed_elements(raw_bytes(fortran), 8)),
                "mem");
  EXPECT_EQ(values_of<std::int64_t>(c), (std::vector<std::int64_t>{1, 2, 3, 4}));

  const std::vector<std::int8_t> i1 = {-1, 2};
  EXPECT_EQ(
      values_of<std::int8_t>(parse_npy(
          make_npy("{'descr': '>i1', 'fortran_order': False, 'shape': (2,), }", raw_bytes(i1)),
          "mem")),
      i1);
}

TEST(NpyParse, ReadsFormatVersions1To3) {
  const std::vector<float> values = {1, 2, 3, 4};
  const std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), }";
  for (int major = 1; major <= 3; ++major) {
    const std::string bytes = make_npy(dict, raw_bytes(values), major);
    EXPECT_EQ(bytes[6], major);
    const NpyArray a = parse_npy(bytes, "mem");
    EXPECT_EQ(values_of<float>(a), values) << "version " << major;
    EXPECT_EQ(a.shape, (std::vector<std::int64_t>{2, 2}));
  }
  // Headers padded to 16 bytes, as numpy < 1.14 wrote them.
  EXPECT_EQ(values_of<float>(parse_npy(make_npy(dict, raw_bytes(values), 1, 16), "mem")), values);
}

TEST(NpyParse, AcceptsEveryHeaderSpellingNumpyAccepts) {
  const std::vector<std::uint8_t> data = {1, 2, 3};
  for (const std::string_view dict : {
           "{\"descr\": \"|u1\", \"fortran_order\": False, \"shape\": (3,)}",
           "{'shape': (3,), 'fortran_order': False, 'descr': '|u1'}",
           "{'descr':'|u1','fortran_order':False,'shape':(3L,),}",
           "{ 'descr' : 'u1' ,\n 'fortran_order' : False , 'shape' : ( 3 , ) , }",
           "{'descr': '<u1', 'fortran_order': False, 'shape': (3,), }",
       }) {
    const NpyArray a = parse_npy(make_npy(dict, raw_bytes(data)), "mem");
    EXPECT_EQ(values_of<std::uint8_t>(a), data) << dict;
  }
  const NpyArray scalar =
      parse_npy(make_npy("{'descr': '<f8', 'fortran_order': False, 'shape': (), }",
                         raw_bytes(std::vector{2.5})),
                "mem");
  EXPECT_TRUE(scalar.shape.empty());
  EXPECT_EQ(scalar.as<double>()[0], 2.5);
}

TEST(NpyParse, RejectsMalformedHeadersNamingTheField) {
  struct Case {
    std::string dict;
    std::string expected;
  };
  const std::string dims65 = [] {
    std::string s = "(";
    for (int i = 0; i < 65; ++i) s += "1, ";
    return s + ")";
  }();
  const std::vector<Case> cases = {
      {"{'descr': '<c16', 'fortran_order': False, 'shape': (1,), }", "'descr' is '<c16'"},
      {"{'descr': '<f2', 'fortran_order': False, 'shape': (1,), }", "'descr' is '<f2'"},
      {"{'descr': '<U8', 'fortran_order': False, 'shape': (1,), }", "'descr'"},
      {"{'descr': [('x', '<f8')], 'fortran_order': False, 'shape': (1,), }", "structured"},
      {"{'descr': '<f8', 'fortran_order': False, 'shape': (-3,), }", "negative dim -3"},
      {"{'descr': '<f8', 'fortran_order': False, }", "'shape' is missing"},
      {"{'descr': '<f8', 'shape': (1,), }", "'fortran_order' is missing"},
      {"{'fortran_order': False, 'shape': (1,), }", "'descr' is missing"},
      {"{'descr': '<f8', 'fortran_order': False, 'shape': (1,), 'extra': 1}", "key 'extra'"},
      {"{'descr': '<f8', 'descr': '<f8', 'fortran_order': False, 'shape': (1,)}", "twice"},
      {"{'descr': '<f8', 'fortran_order': False, 'shape': (1), }", "1-tuple"},
      {"{'descr': '<f8', 'fortran_order': 1, 'shape': (1,), }", "True or False"},
      {"{'descr': '<f8, 'fortran_order': False, 'shape': (1,), }", "expected"},
      {"{'descr': '<f8', 'fortran_order': False, 'shape': (1,), } junk", "after the dict"},
      {"{'descr': '<f8', 'fortran_order': False, 'shape': " + dims65 + "}", "at most 64"},
      {"{'descr': '<f8', 'fortran_order': False, 'shape': (9223372036854775808,)}", "below 2^63"},
      {"{'descr': '<f\\x38', 'fortran_order': False, 'shape': (1,)}", "without escapes"},
      {"['descr', '<f8']", "'{'"},
      {"", "'{'"},
  };
  for (const auto& c : cases) {
    const std::string message =
        error_message([&] { parse_npy(make_npy(c.dict, std::string(8, '\0')), "file.npy"); });
    EXPECT_NE(message.find(c.expected), std::string::npos) << c.dict << "\n  gave: " << message;
    EXPECT_EQ(message.rfind("file.npy: ", 0), 0U) << message;
  }
}

TEST(NpyParse, RejectsDataSizeNotMatchingTheShape) {
  const std::string dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 2), }";
  EXPECT_NE(error_message([&] {
              parse_npy(make_npy(dict, std::string(31, '\0')), "f");
            }).find("data is 31 bytes, expected 32"),
            std::string::npos);
  EXPECT_THROW(parse_npy(make_npy(dict, std::string(33, '\0')), "f"), FormatError);
  // Huge declared shapes fail on the size check without allocating, overflow included.
  for (const std::string_view shape :
       {"(4611686018427387904,)", "(4294967296, 4294967296)", "(9223372036854775807, 2)",
        "(3037000500, 3037000500, 3037000500)"}) {
    const std::string huge =
        fmt::format("{{'descr': '<f8', 'fortran_order': False, 'shape': {}, }}", shape);
    EXPECT_THROW(parse_npy(make_npy(huge, std::string(8, '\0')), "f"), FormatError) << shape;
  }
  // A zero dim makes the array empty whatever the other dims say.
  const NpyArray empty = parse_npy(
      make_npy("{'descr': '<f8', 'fortran_order': False, 'shape': (9223372036854775807, 0), }", ""),
      "f");
  EXPECT_EQ(empty.size(), 0);
}

TEST(NpyParse, RejectsBadMagicVersionAndHeaderLength) {
  const std::string good = serialize_npy(reference_array(DType::Float32));
  auto with = [&](std::size_t at, char value) {
    std::string s = good;
    s[at] = value;
    return s;
  };
  EXPECT_NE(error_message([&] { parse_npy("PK\x03\x04 not npy", "f"); }).find("magic"),
            std::string::npos);
  EXPECT_NE(error_message([&] { parse_npy(with(6, 4), "f"); }).find("version 4.0"),
            std::string::npos);
  EXPECT_NE(error_message([&] { parse_npy(with(7, 1), "f"); }).find("version 1.1"),
            std::string::npos);
  EXPECT_NE(error_message([&] { parse_npy(with(9, '\x7f'), "f"); }).find("header length"),
            std::string::npos);
  EXPECT_THROW(parse_npy(good.substr(0, 9), "f"), FormatError);
  EXPECT_THROW(parse_npy("", "f"), FormatError);
  // Version 2 with a 4-byte length of 4 GiB.
  std::string v2 = make_npy("{'descr': '<f4', 'fortran_order': False, 'shape': (0,), }", "", 2);
  v2[8] = v2[9] = v2[10] = v2[11] = '\xff';
  EXPECT_THROW(parse_npy(v2, "f"), FormatError);
}

TEST(NpyParse, RejectsBoolBytesOtherThanZeroAndOne) {
  const std::string message = error_message([] {
    parse_npy(make_npy("{'descr': '|b1', 'fortran_order': False, 'shape': (3,), }",
                       std::string("\x01\x00\x02", 3)),
              "f");
  });
  EXPECT_NE(message.find("bool element 2 is 0x02"), std::string::npos) << message;
}

TEST(NpySerialize, RejectsInconsistentArraysAndWritesNothing) {
  NpyArray bad = reference_array(DType::Float64);
  bad.data.pop_back();
  EXPECT_THROW(serialize_npy(bad), InvalidArgument);
  NpyArray negative;
  negative.shape = {-1};
  EXPECT_THROW(serialize_npy(negative), InvalidArgument);
  NpyArray bools = reference_array(DType::Bool, {2});
  bools.data[1] = 5;
  EXPECT_THROW(serialize_npy(bools), InvalidArgument);

  TempDir dir("npy_bad");
  EXPECT_THROW(write_npy(dir / "bad.npy", bad), InvalidArgument);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  EXPECT_THROW(write_npy(dir / "missing" / "a.npy", reference_array(DType::Int8)), IoError);
  EXPECT_THROW(read_npy(dir / "absent.npy"), IoError);
}

TEST(NpyNumpyInterop, ReadsFilesNumpyWrote) {
  SCULPTOR_SKIP_WITHOUT_NUMPY();
  TempDir dir("npy_numpy_write");
  ASSERT_EQ(test::run_numpy_reference("write", dir.path()), 0);
  for (const DType dtype : kNumericDTypes) {
    expect_same(read_npy(dir / fmt::format("np_{}.npy", dtype_name(dtype))),
                reference_array(dtype));
  }
  expect_same(read_npy(dir / "np_be_f8.npy"), reference_array(DType::Float64));
  expect_same(read_npy(dir / "np_be_i4.npy"), reference_array(DType::Int32));
  expect_same(read_npy(dir / "np_be_u2.npy"), reference_array(DType::UInt16));
  expect_same(read_npy(dir / "np_fortran_f8.npy"), reference_array(DType::Float64));
  expect_same(read_npy(dir / "np_fortran_be_i4.npy"), reference_array(DType::Int32));
  for (int major = 1; major <= 3; ++major) {
    const auto path = dir / fmt::format("np_v{}.npy", major);
    EXPECT_EQ(read_file_bytes(path)[6], major);
    expect_same(read_npy(path), reference_array(DType::Float32));
  }
  const NpyArray scalar = read_npy(dir / "np_scalar.npy");
  EXPECT_TRUE(scalar.shape.empty());
  EXPECT_EQ(scalar.as<double>()[0], 2.5);
  const NpyArray empty = read_npy(dir / "np_empty.npy");
  EXPECT_EQ(empty.shape, (std::vector<std::int64_t>{0, 3}));
  EXPECT_EQ(empty.dtype, DType::Int16);
}

TEST(NpyNumpyInterop, NumpyReadsFilesWeWrote) {
  SCULPTOR_SKIP_WITHOUT_NUMPY();
  TempDir dir("npy_numpy_check");
  for (const DType dtype : kNumericDTypes) {
    write_npy(dir / fmt::format("ours_{}.npy", dtype_name(dtype)), reference_array(dtype));
  }
  const double scalar = -3.0;
  write_npy(dir / "ours_scalar.npy", NpyArray::from(&scalar, {}));
  write_npy(dir / "ours_empty.npy", NpyArray::from<std::int16_t>(nullptr, {0, 3}));
  EXPECT_EQ(test::run_numpy_reference("check", dir.path()), 0);
}

}  // namespace
}  // namespace sculptor::io
