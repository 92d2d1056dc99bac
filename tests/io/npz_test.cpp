#include "sculptor/io/npz.hpp"

#include <gtest/gtest.h>
#include <zip.h>

#include <random>

#include "npy_test_support.hpp"
#include "sculptor/core/file.hpp"

namespace sculptor::io {
namespace {

using test::kNumericDTypes;
using test::reference_array;
using test::TempDir;

NpzArchive reference_archive() {
  NpzArchive archive;
  for (const DType dtype : kNumericDTypes)
    archive[std::string(dtype_name(dtype))] = reference_array(dtype);
  return archive;
}

void expect_same(const NpzArchive& a, const NpzArchive& b) {
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [key, array] : a) {
    ASSERT_TRUE(b.contains(key)) << key;
    EXPECT_EQ(array.dtype, b.at(key).dtype) << key;
    EXPECT_EQ(array.shape, b.at(key).shape) << key;
    EXPECT_EQ(array.data, b.at(key).data) << key;
  }
}

// A zip with arbitrary members made directly with libzip, to test what write_npz never writes.
std::string make_zip(const std::vector<std::pair<std::string, std::string>>& members) {
  zip_error_t error;
  zip_error_init(&error);
  zip_source_t* buffer = zip_source_buffer_create(nullptr, 0, 0, &error);
  zip_t* zip = zip_open_from_source(buffer, ZIP_TRUNCATE, &error);
  zip_source_keep(buffer);
  for (const auto& [name, bytes] : members) {
    zip_source_t* s = zip_source_buffer(zip, bytes.data(), bytes.size(), 0);
    zip_file_add(zip, name.c_str(), s, 0);
  }
  zip_close(zip);
  zip_source_open(buffer);
  zip_source_seek(buffer, 0, SEEK_END);
  std::string out(static_cast<std::size_t>(zip_source_tell(buffer)), '\0');
  zip_source_seek(buffer, 0, SEEK_SET);
  zip_source_read(buffer, out.data(), out.size());
  zip_source_close(buffer);
  zip_source_free(buffer);
  zip_error_fini(&error);
  return out;
}

using sculptor::test::error_message;

TEST(NpzRoundTrip, StoredAndDeflatedBitExact) {
  NpzArchive archive = reference_archive();
  archive["scalar"] = reference_array(DType::Float64, {});
  archive["empty"] = reference_array(DType::Int16, {0, 3});
  archive["nested/name"] = reference_array(DType::UInt8, {2});
  TempDir dir("npz_roundtrip");
  for (const bool compress : {false, true}) {
    const auto path = dir / (compress ? "deflated.npz" : "stored.npz");
    write_npz(path, archive, compress);
    expect_same(read_npz(path), archive);
    // Fixed timestamps make the bytes a function of the arrays alone.
    EXPECT_EQ(read_file_bytes(path), serialize_npz(archive, compress));
  }
  EXPECT_LT(std::filesystem::file_size(dir / "deflated.npz"),
            std::filesystem::file_size(dir / "stored.npz"));
}

TEST(NpzRoundTrip, EmptyArchive) {
  const std::string bytes = serialize_npz({});
  EXPECT_EQ(bytes.size(), 22U);  // just the end-of-central-directory record, as numpy writes
  EXPECT_TRUE(parse_npz(bytes, "empty.npz").empty());
}

TEST(NpzRoundTrip, LargeDeflatedMember) {
  std::vector<double> values(300000);
  std::mt19937 rng(3);
  for (auto& v : values) v = static_cast<double>(rng() % 1000) / 8.0;
  NpzArchive archive;
  archive["big"] = NpyArray::from(values.data(), {100000, 3});
  const NpzArchive back = parse_npz(serialize_npz(archive), "mem");
  EXPECT_EQ(back.at("big").data, archive.at("big").data);
}

TEST(NpzWrite, RejectsBadKeysAndArraysBeforeWriting) {
  NpzArchive archive;
  archive[""] = reference_array(DType::Int8);
  EXPECT_THROW(serialize_npz(archive), InvalidArgument);
  NpzArchive bad;
  bad["x"] = reference_array(DType::Float64);
  bad["x"].data.resize(3);
  const std::string message = error_message([&] { serialize_npz(bad); });
  EXPECT_NE(message.find("key 'x'"), std::string::npos) << message;
}

TEST(NpzWrite, MissingFolderLeavesNoFile) {
  TempDir dir("npz_missing");
  const auto path = dir / "no_such_folder" / "model.npz";
  EXPECT_THROW(write_npz(path, reference_archive()), IoError);
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(path.parent_path()));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(NpzWrite, FailedWriteKeepsTheExistingFileIntact) {
  TempDir dir("npz_atomic");
  const auto path = dir / "model.npz";
  write_npz(path, reference_archive());
  const std::string before = read_file_bytes(path);

  NpzArchive bad = reference_archive();
  bad["broken"] = reference_array(DType::Float32);
  bad["broken"].data.pop_back();
  EXPECT_THROW(write_npz(path, bad), InvalidArgument);
  EXPECT_EQ(read_file_bytes(path), before);

  // Overwriting an existing file with a good archive replaces it whole.
  NpzArchive other;
  other["only"] = reference_array(DType::Int64, {4});
  write_npz(path, other, false);
  expect_same(read_npz(path), other);

  std::size_t files = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    ++files;
  }
  EXPECT_EQ(files, 1U) << "a temporary file was left behind";
}

TEST(NpzRead, ErrorsNameTheArchiveAndTheMember) {
  const std::string good = serialize_npy(reference_array(DType::Float32, {2}));
  std::string bad_descr = good;
  bad_descr.replace(bad_descr.find("<f4"), 3, "<c8");
  std::string message = error_message([&] {
    parse_npz(make_zip({{"ok.npy", good}, {"shape.npy", bad_descr}}), "model.npz");
  });
  EXPECT_NE(message.find("model.npz: member 'shape.npy'"), std::string::npos) << message;
  EXPECT_NE(message.find("'<c8'"), std::string::npos) << message;

  message = error_message([&] { parse_npz(make_zip({{"notes.txt", "hi"}}), "model.npz"); });
  EXPECT_NE(message.find("model.npz: member 'notes.txt'"), std::string::npos) << message;

  message = error_message([&] { parse_npz(good, "model.npz"); });
  EXPECT_NE(message.find("model.npz: not a readable zip archive"), std::string::npos) << message;
  EXPECT_THROW(parse_npz("", "model.npz"), FormatError);

  TempDir dir("npz_read");
  EXPECT_THROW(read_npz(dir / "absent.npz"), IoError);
  write_bytes_atomic(dir / "text.npz", "definitely not a zip file");
  message = error_message([&] { read_npz(dir / "text.npz"); });
  EXPECT_NE(message.find((dir / "text.npz").string()), std::string::npos) << message;
}

TEST(NpzRead, CorruptedMemberDataFailsTheCrcCheck) {
  NpzArchive archive;
  archive["a"] = reference_array(DType::Float64, {64});
  std::string bytes = serialize_npz(archive, false);
  // Flip a byte inside the stored array data: sizes stay valid, only the CRC catches it.
  const std::size_t at = bytes.find("\x00\x00\x00\x00\x00\x00\x08\xc0", 0, 8);
  ASSERT_NE(at, std::string::npos);
  bytes[at] ^= 0x55;
  const std::string message = error_message([&] { parse_npz(bytes, "m.npz"); });
  EXPECT_NE(message.find("member 'a.npy'"), std::string::npos) << message;
}

TEST(NpzNumpyInterop, ReadsSavezAndSavezCompressed) {
  SCULPTOR_SKIP_WITHOUT_NUMPY();
  TempDir dir("npz_numpy_write");
  ASSERT_EQ(test::run_numpy_reference("write", dir.path()), 0);
  NpzArchive expected = reference_archive();
  expected["be_f8"] = reference_array(DType::Float64);
  expected["fortran_f8"] = reference_array(DType::Float64);
  // numpy's savez writes zip64 extra fields (force_zip64=True) in both.
  expect_same(read_npz(dir / "np_savez.npz"), expected);
  expect_same(read_npz(dir / "np_savez_compressed.npz"), expected);
}

TEST(NpzNumpyInterop, NumpyReadsArchivesWeWrote) {
  SCULPTOR_SKIP_WITHOUT_NUMPY();
  TempDir dir("npz_numpy_check");
  write_npz(dir / "ours_compressed.npz", reference_archive(), true);
  write_npz(dir / "ours_stored.npz", reference_archive(), false);
  EXPECT_EQ(test::run_numpy_reference("check", dir.path()), 0);
}

}  // namespace
}  // namespace sculptor::io
