// Corruption tests: every truncated, bit-flipped or hand-edited variant of a valid .npy, .npz
// or pickled .npy must either parse into a consistent result or throw sculptor::Error.
#include <gtest/gtest.h>

#include <functional>
#include <random>
#include <typeinfo>

#include "npy_test_support.hpp"
#include "sculptor/core/file.hpp"
#include "sculptor/io/npz.hpp"
#include "sculptor/io/pickle.hpp"

namespace sculptor::io {
namespace {

using test::from_hex;
using test::reference_array;

struct Variant {
  std::string label;
  std::string bytes;
};

struct Outcome {
  int parsed = 0;
  int rejected = 0;
  std::vector<std::string> failures;
  int total() const { return parsed + rejected + static_cast<int>(failures.size()); }
};

void run_variants(const std::vector<Variant>& variants,
                  const std::function<void(const std::string&)>& parse, Outcome& outcome) {
  for (const auto& v : variants) {
    try {
      parse(v.bytes);
      ++outcome.parsed;
    } catch (const Error&) {
      ++outcome.rejected;
    } catch (const std::exception& e) {
      outcome.failures.push_back(v.label + ": " + typeid(e).name() + ": " + e.what());
    } catch (...) {
      outcome.failures.push_back(v.label + ": an exception outside std::exception");
    }
  }
}

void expect_clean(const Outcome& outcome, int minimum, std::string_view format) {
  EXPECT_GE(outcome.total(), minimum) << format;
  EXPECT_TRUE(outcome.failures.empty())
      << format << ": " << outcome.failures.size()
      << " variants threw something other than sculptor::Error, first: "
      << outcome.failures.front();
  std::cout << "[ fuzz     ] " << format << ": " << outcome.total() << " variants, "
            << outcome.parsed << " parsed, " << outcome.rejected << " rejected\n";
}

// Truncations at many lengths, random byte flips and random byte stores, all seeded.
std::vector<Variant> generic_corruptions(const std::string& base, std::uint32_t seed) {
  std::vector<Variant> out;
  const std::size_t step = std::max<std::size_t>(1, base.size() / 400);
  for (std::size_t n = 0; n < base.size(); n += step) {
    out.push_back({fmt::format("truncated to {}", n), base.substr(0, n)});
  }
  for (std::size_t n = base.size() >= 32 ? base.size() - 32 : 0; n < base.size(); ++n) {
    out.push_back({fmt::format("truncated to {}", n), base.substr(0, n)});
  }
  out.push_back({"one byte appended", base + '\0'});
  std::mt19937 rng(seed);
  for (int i = 0; i < 300; ++i) {
    std::string s = base;
    const int flips = 1 + static_cast<int>(rng() % 4);
    std::string label = "flipped";
    for (int f = 0; f < flips; ++f) {
      const std::size_t at = rng() % s.size();
      const auto mask = static_cast<char>(1 + rng() % 255);
      s[at] = static_cast<char>(s[at] ^ mask);
      label += fmt::format(" @{}^{:02x}", at, static_cast<unsigned char>(mask));
    }
    out.push_back({label, s});
  }
  constexpr char kValues[] = {'\x00', '\xff', '\x7f', '\x80'};
  for (int i = 0; i < 100; ++i) {
    std::string s = base;
    const std::size_t at = rng() % s.size();
    s[at] = kValues[rng() % 4];
    out.push_back({fmt::format("byte {} set to {:02x}", at, static_cast<unsigned char>(s[at])), s});
  }
  return out;
}

std::string put_le(std::string s, std::size_t at, std::uint64_t value, int bytes) {
  for (int i = 0; i < bytes && at + static_cast<std::size_t>(i) < s.size(); ++i) {
    s[at + static_cast<std::size_t>(i)] = static_cast<char>((value >> (8 * i)) & 0xff);
  }
  return s;
}

void check_consistent(const NpyArray& a) {
  if (a.dtype == DType::Object) return;
  ASSERT_EQ(static_cast<std::size_t>(a.size()) * dtype_size(a.dtype), a.data.size());
  for (const auto d : a.shape) ASSERT_GE(d, 0);
  if (a.dtype == DType::Bool) {
    for (const auto b : a.data) ASSERT_LE(b, 1);
  }
}

void check_consistent(const PyValue& v) {
  if (const auto* a = std::get_if<NpyArray>(&v.value)) check_consistent(*a);
  if (const auto* l = std::get_if<PyList>(&v.value)) {
    for (const auto& item : *l) check_consistent(item);
  }
  if (const auto* d = std::get_if<PyDict>(&v.value)) {
    for (const auto& [key, value] : *d) {
      check_consistent(key);
      check_consistent(value);
    }
  }
}

// Rebuilds a version 1.0 file around new header text so that the edit itself is what is tested.
std::string with_header(const std::string& npy, std::string_view from, std::string_view to) {
  const std::size_t header_len =
      static_cast<unsigned char>(npy[8]) | (static_cast<unsigned char>(npy[9]) << 8);
  std::string header = npy.substr(10, header_len);
  const std::size_t at = header.find(from);
  if (at == std::string::npos) return npy;
  header.replace(at, from.size(), to);
  return put_le(npy.substr(0, 10), 8, header.size(), 2) + header + npy.substr(10 + header_len);
}

TEST(NpyFuzz, CorruptedNpyFilesNeverCrash) {
  // A big-endian Fortran-order file exercises the conversions on corrupt input too.
  const std::string big_fortran = with_header(
      with_header(serialize_npy(reference_array(DType::Int16, {2, 1, 3})), "<i2", ">i2"), "False",
      "True");
  std::vector<Variant> variants;
  for (const std::string& base : {serialize_npy(reference_array(DType::Float64, {3, 4})),
                                  serialize_npy(reference_array(DType::Bool, {5})), big_fortran}) {
    auto generic = generic_corruptions(base, 1234 + static_cast<std::uint32_t>(variants.size()));
    variants.insert(variants.end(), generic.begin(), generic.end());
  }
  const std::string base = serialize_npy(reference_array(DType::Float64, {3, 4}));
  for (const std::string_view shape :
       {"(99999999999, 99999999999)", "(9223372036854775807,)", "(4611686018427387904, 4)",
        "(3037000500, 3037000500, 3037000500)", "(-1, 4)", "(3, 4, 0)", "(12,)", "(4, 3)",
        "(3, 4, 1, 1, 1)", "(1e3,)", "()", "(3, 4", "((3, 4),)", "(3,, 4)", "(0x10,)"}) {
    variants.push_back({fmt::format("shape {}", shape), with_header(base, "(3, 4)", shape)});
  }
  for (const std::string_view descr : {"<f2", "<c8", "|O", "<i8", ">f8", "|b1", "<U8", "'<f8",
                                       "[('a','<f8')]", "", "<f8 ", "\xc3\xa9", "<u8", ">i2"}) {
    variants.push_back({fmt::format("descr {}", descr), with_header(base, "<f8", descr)});
  }
  variants.push_back({"fortran True", with_header(base, "False", "True")});
  variants.push_back({"fortran missing", with_header(base, "'fortran_order': False, ", "")});
  for (const std::uint64_t len : {0ULL, 1ULL, 9ULL, 117ULL, 119ULL, 0xffffULL}) {
    variants.push_back({fmt::format("header_len {}", len), put_le(base, 8, len, 2)});
  }
  for (const int version : {0, 2, 3, 4, 255}) {
    std::string s = base;
    s[6] = static_cast<char>(version);
    variants.push_back({fmt::format("version {}", version), s});
  }
  std::string v2 = base;
  v2[6] = 2;
  variants.push_back({"v2 header_len 4 GiB", put_le(v2, 8, 0xffffffffULL, 4)});

  Outcome outcome;
  run_variants(
      variants,
      [](const std::string& bytes) {
        const NpyArray a = parse_npy(bytes, "fuzz.npy");
        check_consistent(a);
      },
      outcome);
  expect_clean(outcome, 200, ".npy");
}

TEST(NpyFuzz, CorruptedNpzArchivesNeverCrash) {
  NpzArchive archive;
  archive["a"] = reference_array(DType::Float64, {3, 4});
  archive["b"] = reference_array(DType::Bool, {5});
  archive["c"] = reference_array(DType::Int32, {});
  std::vector<Variant> variants;
  for (const bool compress : {false, true}) {
    const std::string base = serialize_npz(archive, compress);
    auto generic = generic_corruptions(base, compress ? 77 : 78);
    variants.insert(variants.end(), generic.begin(), generic.end());
    // Zip structure fields: sizes, name and extra lengths, offsets and counts set to
    // extremes, in every local header, central directory entry and the end record.
    struct Field {
      std::string_view signature;
      std::vector<std::pair<std::size_t, int>> fields;  // offset, width
    };
    const std::vector<Field> layout = {
        {"PK\x03\x04", {{14, 4}, {18, 4}, {22, 4}, {26, 2}, {28, 2}, {8, 2}}},
        {"PK\x01\x02", {{16, 4}, {20, 4}, {24, 4}, {28, 2}, {30, 2}, {32, 2}, {42, 4}, {10, 2}}},
        {"PK\x05\x06", {{8, 2}, {10, 2}, {12, 4}, {16, 4}, {20, 2}}},
    };
    for (const auto& f : layout) {
      for (std::size_t at = base.find(f.signature); at != std::string::npos;
           at = base.find(f.signature, at + 1)) {
        for (const auto& [offset, width] : f.fields) {
          for (const std::uint64_t value : {0ULL, 1ULL, 0xffffULL, 0xffffffffULL, 0x7fffffffULL}) {
            variants.push_back({fmt::format("{} at {} field +{} = {:#x}",
                                            compress ? "deflated" : "stored", at, offset, value),
                                put_le(base, at + offset, value, width)});
          }
        }
      }
    }
  }
  Outcome outcome;
  run_variants(
      variants,
      [](const std::string& bytes) {
        for (const auto& [key, array] : parse_npz(bytes, "fuzz.npz")) check_consistent(array);
      },
      outcome);
  expect_clean(outcome, 200, ".npz");
}

TEST(NpyFuzz, CorruptedPickledNpyNeverCrash) {
  const std::string npy = from_hex(test::kDictNpyP3Hex);
  std::vector<Variant> variants = generic_corruptions(npy, 99);
  std::mt19937 rng(5);
  // Structure-aware edits inside the pickle: length fields overwritten with huge values, and
  // bytes replaced by opcodes that are valid elsewhere (stack and memo confusion).
  const std::size_t data_start = npy.find('\n') + 1;
  constexpr std::uint8_t kOpcodes[] = {'(',  '.',  '0',  '1',  '2',  'B',  'C',  'G',  'J',  'K',
                                       'M',  'N',  'R',  'X',  ']',  'a',  'b',  'c',  'e',  'h',
                                       'j',  'q',  'r',  's',  't',  'u',  '}',  ')',  0x80, 0x81,
                                       0x85, 0x86, 0x87, 0x88, 0x89, 0x8a, 0x8b, 0x8c, 0x8d, 0x8e,
                                       0x92, 0x93, 0x94, 0x95, 0x96, 0x97};
  for (int i = 0; i < 200; ++i) {
    std::string s = npy;
    const std::size_t at = data_start + rng() % (npy.size() - data_start);
    s[at] = static_cast<char>(kOpcodes[rng() % std::size(kOpcodes)]);
    variants.push_back(
        {fmt::format("opcode {:02x} at {}", static_cast<unsigned char>(s[at]), at), s});
  }
  for (int i = 0; i < 100; ++i) {
    const std::size_t at = data_start + rng() % (npy.size() - data_start);
    const std::uint64_t value = i % 2 ? 0xffffffffULL : 0x7fffffffULL;
    variants.push_back({fmt::format("u32 {:#x} at {}", value, at), put_le(npy, at, value, 4)});
  }
  Outcome outcome;
  run_variants(
      variants,
      [](const std::string& bytes) {
        const NpyArray holder = parse_npy(bytes, "fuzz.npy");
        if (holder.dtype != DType::Object) return;
        const std::string_view pickle(reinterpret_cast<const char*>(holder.data.data()),
                                      holder.data.size());
        check_consistent(unpickle(pickle, "fuzz.npy"));
      },
      outcome);
  expect_clean(outcome, 200, "pickled .npy");

  // The raw protocol 2 and 5 pickles too (protocol 5 has FRAME and BYTEARRAY8).
  Outcome raw;
  for (const char* hex : {test::kDictP2Hex, test::kDictP5Hex}) {
    run_variants(
        generic_corruptions(from_hex(hex), 31),
        [](const std::string& bytes) { check_consistent(unpickle(bytes, "fuzz.pkl")); }, raw);
  }
  expect_clean(raw, 400, "raw pickles");
}

TEST(NpyFuzz, CorruptedNumpyWrittenArchivesNeverCrash) {
  SCULPTOR_SKIP_WITHOUT_NUMPY();
  test::TempDir dir("fuzz_numpy");
  ASSERT_EQ(test::run_numpy_reference("write", dir.path()), 0);
  Outcome outcome;
  for (const char* name : {"np_savez.npz", "np_savez_compressed.npz"}) {
    run_variants(
        generic_corruptions(read_file_bytes(dir / name), 4242),
        [](const std::string& bytes) {
          for (const auto& [key, array] : parse_npz(bytes, "fuzz.npz")) {
            check_consistent(array);
          }
        },
        outcome);
  }
  expect_clean(outcome, 400, "numpy-written zip64 .npz");
}

}  // namespace
}  // namespace sculptor::io
