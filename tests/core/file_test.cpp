#include "sculptor/core/file.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "sculptor/core/error.hpp"

namespace sculptor {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const char* name) {
  const fs::path dir =
      fs::temp_directory_path() / fmt::format("sculptor_test_{}_{}", name, getpid());
  fs::create_directories(dir);
  return dir;
}

TEST(AtomicWrite, WritesAndReadsBack) {
  const fs::path dir = temp_dir("atomic");
  write_bytes_atomic(dir / "a.bin", std::string("hello\0world", 11));
  EXPECT_EQ(read_file_bytes(dir / "a.bin"), std::string("hello\0world", 11));
  fs::remove_all(dir);
}

TEST(AtomicWrite, FailedWriteLeavesTheOldFileAndNoTemporary) {
  const fs::path dir = temp_dir("atomic_fail");
  write_bytes_atomic(dir / "a.txt", "old");
  EXPECT_THROW(write_file_atomic(dir / "a.txt",
                                 [](std::ostream& out) {
                                   out << "partial";
                                   throw FormatError("stop");
                                 }),
               FormatError);
  EXPECT_EQ(read_file_bytes(dir / "a.txt"), "old");
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1);
  fs::remove_all(dir);
}

TEST(AtomicWrite, MissingFolderIsAnIoErrorNamingThePath) {
  try {
    write_bytes_atomic("/nonexistent_sculptor_dir/x.bin", "x");
    FAIL() << "expected IoError";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent_sculptor_dir"), std::string::npos);
  }
}

TEST(ReadFile, MissingAndTooLarge) {
  EXPECT_THROW(read_file_bytes("/nonexistent_sculptor_file"), IoError);
  const fs::path dir = temp_dir("read_limit");
  write_bytes_atomic(dir / "b.bin", "0123456789");
  EXPECT_THROW(read_file_bytes(dir / "b.bin", 5), IoError);
  fs::remove_all(dir);
}

TEST(Extension, LowerCaseWithoutDot) {
  EXPECT_EQ(lower_extension("a/B.OBJ"), "obj");
  EXPECT_EQ(lower_extension("noext"), "");
}

}  // namespace
}  // namespace sculptor
