#pragma once
// Shared helpers for the io tests of .npy/.npz/pickle: temp folders, the numpy reference
// script, reference arrays and small numpy-made fixtures.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "sculptor/io/npy.hpp"
#include "support/test_support.hpp"

namespace sculptor::io::test {

inline constexpr DType kNumericDTypes[] = {
    DType::Bool,   DType::Int8,   DType::Int16,  DType::Int32,   DType::Int64,   DType::UInt8,
    DType::UInt16, DType::UInt32, DType::UInt64, DType::Float32, DType::Float64,
};

using sculptor::test::TempDir;

inline int run_command(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline bool python_has_numpy() {
  static const bool ok =
      run_command(fmt::format("'{}' -c 'import numpy' >/dev/null 2>&1", SCULPTOR_PYTHON)) == 0;
  return ok;
}

// Runs tests/io/numpy_reference.py: "write" makes numpy files in `dir`, "check" verifies ours.
inline int run_numpy_reference(std::string_view mode, const std::filesystem::path& dir) {
  const auto script = std::filesystem::path(SCULPTOR_SOURCE_DIR) / "tests/io/numpy_reference.py";
  return run_command(
      fmt::format("'{}' '{}' {} '{}'", SCULPTOR_PYTHON, script.string(), mode, dir.string()));
}

#define SCULPTOR_SKIP_WITHOUT_NUMPY()                                                     \
  do {                                                                                    \
    if (!::sculptor::io::test::python_has_numpy()) {                                      \
      GTEST_SKIP() << SCULPTOR_PYTHON                                                     \
                   << " cannot import numpy (install python3-numpy); skipping the numpy " \
                      "reference test";                                                   \
    }                                                                                     \
  } while (0)

// The values numpy_reference.py uses for element i (C order) of every dtype: ints wrap a
// multiplicative hash so every byte varies, floats are exact quarters.
inline NpyArray reference_array(DType dtype, std::vector<std::int64_t> shape = {2, 3, 4}) {
  NpyArray a;
  a.dtype = dtype;
  a.shape = std::move(shape);
  const auto n = static_cast<std::size_t>(a.size());
  a.data.resize(n * dtype_size(dtype));
  auto fill = [&]<class T>(T) {
    for (std::size_t i = 0; i < n; ++i) {
      T v;
      if constexpr (std::is_same_v<T, bool>) {
        v = i % 3 == 0;
      } else if constexpr (std::is_floating_point_v<T>) {
        v = static_cast<T>(static_cast<double>(i) * 0.25 - 3.0);
      } else {
        v = static_cast<T>(static_cast<std::uint64_t>(i) * 2654435761ULL);
      }
      std::memcpy(a.data.data() + i * sizeof(T), &v, sizeof(T));
    }
  };
  switch (dtype) {
    case DType::Bool:
      fill(bool{});
      break;
    case DType::Int8:
      fill(std::int8_t{});
      break;
    case DType::Int16:
      fill(std::int16_t{});
      break;
    case DType::Int32:
      fill(std::int32_t{});
      break;
    case DType::Int64:
      fill(std::int64_t{});
      break;
    case DType::UInt8:
      fill(std::uint8_t{});
      break;
    case DType::UInt16:
      fill(std::uint16_t{});
      break;
    case DType::UInt32:
      fill(std::uint32_t{});
      break;
    case DType::UInt64:
      fill(std::uint64_t{});
      break;
    case DType::Float32:
      fill(float{});
      break;
    case DType::Float64:
      fill(double{});
      break;
    case DType::Object:
      break;
  }
  return a;
}

inline std::string from_hex(std::string_view hex) {
  std::string out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2) {
    out += static_cast<char>(std::stoi(std::string(hex.substr(i, 2)), nullptr, 16));
  }
  return out;
}

// Made once with numpy 1.24 from
//   d = {'v': np.arange(6.).reshape(2,3), 'f': np.asfortranarray(np.arange(6, dtype='<i4')
//        .reshape(2,3)), 'b': np.array([1.5, -2.0, 4.25], dtype='>f4'),
//        'k': np.array([True, False, False, True]), 's': np.float64(2.5), 'n': 3,
//        'name': 'ab', 'l': [1, None, True]}
// so that the unpickler is tested without numpy installed.
// np.save(buf, d, allow_pickle=True): an .npy object array, pickle protocol 3
inline constexpr const char* kDictNpyP3Hex =
    "934e554d5059010076007b276465736372273a20277c4f272c2027666f727472616e5f6f72646572273a2046616c73"
    "652c20"
    "277368617065273a2028292c207d202020202020202020202020202020202020202020202020202020202020202020"
    "202020"
    "2020202020202020202020202020202020202020202020202020200a8003636e756d70792e636f72652e6d756c7469"
    "617272"
    "61790a5f7265636f6e7374727563740a7100636e756d70790a6e6461727261790a71014b0085710243016271038771"
    "045271"
    "05284b0129636e756d70790a64747970650a710658020000004f3871078988877108527109284b0358010000007c71"
    "0a4e4e"
    "4e4affffffff4affffffff4b3f74710b62895d710c7d710d28580100000076710e680068014b0085710f6803877110"
    "527111"
    "284b014b024b0386711268065802000000663871138988877114527115284b0358010000003c71164e4e4e4affffff"
    "ff4aff"
    "ffffff4b00747117628943300000000000000000000000000000f03f00000000000000400000000000000840000000"
    "000000"
    "10400000000000001440711874711962580100000066711a680068014b0085711b680387711c52711d284b014b024b"
    "038671"
    "1e680658020000006934711f8988877120527121284b0368164e4e4e4affffffff4affffffff4b0074712262884318"
    "000000"
    "0003000000010000000400000002000000050000007123747124625801000000627125680068014b00857126680387"
    "712752"
    "7128284b014b03857129680658020000006634712a898887712b52712c284b0358010000003e712d4e4e4e4affffff"
    "ff4aff"
    "ffffff4b0074712e6289430c3fc00000c000000040880000712f7471306258010000006b7131680068014b00857132"
    "680387"
    "7133527134284b014b0485713568065802000000623171368988877137527138284b03680a4e4e4e4affffffff4aff"
    "ffffff"
    "4b007471396289430401000001713a74713b62580100000073713c636e756d70792e636f72652e6d756c7469617272"
    "61790a"
    "7363616c61720a713d681543080000000000000440713e86713f52714058010000006e71414b0358040000006e616d"
    "657142"
    "58020000006162714358010000006c71445d7145284b014e88657561747146622e";

// pickle.dumps(d, protocol=2)
inline constexpr const char* kDictP2Hex =
    "80027d7100285801000000767101636e756d70792e636f72652e6d756c746961727261790a5f7265636f6e73747275"
    "63740a"
    "7102636e756d70790a6e6461727261790a71034b00857104635f636f646563730a656e636f64650a71055801000000"
    "627106"
    "58060000006c6174696e31710786710852710987710a52710b284b014b024b0386710c636e756d70790a6474797065"
    "0a710d"
    "58020000006638710e898887710f527110284b0358010000003c71114e4e4e4affffffff4affffffff4b0074711262"
    "896805"
    "58310000000000000000000000000000000000c3b03f00000000000000400000000000000840000000000000104000"
    "000000"
    "0000144071136807867114527115747116625801000000667117680268034b00857118680987711952711a284b014b"
    "024b03"
    "86711b680d58020000006934711c898887711d52711e284b0368114e4e4e4affffffff4affffffff4b0074711f6288"
    "680558"
    "1800000000000000030000000100000004000000020000000500000071206807867121527122747123625801000000"
    "627124"
    "680268034b008571256809877126527127284b014b03857128680d580200000066347129898887712a52712b284b03"
    "580100"
    "00003e712c4e4e4e4affffffff4affffffff4b0074712d62896805580f0000003fc3800000c38000000040c2880000"
    "712e68"
    "0786712f5271307471316258010000006b7132680268034b008571336809877134527135284b014b04857136680d58"
    "020000"
    "00623171378988877138527139284b0358010000007c713a4e4e4e4affffffff4affffffff4b0074713b6289680558"
    "040000"
    "0001000001713c680786713d52713e74713f625801000000737140636e756d70792e636f72652e6d756c7469617272"
    "61790a"
    "7363616c61720a71416810680558080000000000000000000440714268078671435271448671455271465801000000"
    "6e7147"
    "4b0358040000006e616d65714858020000006162714958010000006c714a5d714b284b014e8865752e";

// pickle.dumps(d, protocol=5)
inline constexpr const char* kDictP5Hex =
    "800595f0010000000000007d94288c0176948c126e756d70792e636f72652e6e756d65726963948c0b5f66726f6d62"
    "756666"
    "6572949394289630000000000000000000000000000000000000000000f03f00000000000000400000000000000840"
    "000000"
    "00000010400000000000001440948c056e756d7079948c0564747970659493948c02663894898887945294284b038c"
    "013c94"
    "4e4e4e4affffffff4affffffff4b007494624b024b0386948c014394749452948c0166946804289618000000000000"
    "000000"
    "000003000000010000000400000002000000050000009468088c02693494898887945294284b03680c4e4e4e4affff"
    "ffff4a"
    "ffffffff4b007494624b024b0386948c014694749452948c016294680428960c000000000000003fc00000c0000000"
    "408800"
    "009468088c02663494898887945294284b038c013e944e4e4e4affffffff4affffffff4b007494624b038594680f74"
    "945294"
    "8c016b94680428960400000000000000010000019468088c02623194898887945294284b038c017c944e4e4e4affff"
    "ffff4a"
    "ffffffff4b007494624b048594680f749452948c0173948c156e756d70792e636f72652e6d756c7469617272617994"
    "8c0673"
    "63616c6172949394680b4308000000000000044094869452948c016e944b038c046e616d65948c026162948c016c94"
    "5d9428"
    "4b014e8865752e";

}  // namespace sculptor::io::test
