#include <ego3dpose/core/atomic_file.hpp>

#include <filesystem>
#include <stdexcept>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"

namespace ego3dpose {
namespace {

TEST(AtomicFile, WritesAndReplacesWholeFiles) {
  test::TempDir dir;
  const auto path = dir.file("model.bin");
  write_file_atomically(path, "first");
  EXPECT_EQ(read_file(path), "first");
  write_file_atomically(path, std::string(200000, 'x'));
  EXPECT_EQ(read_file(path).size(), 200000u);
}

TEST(AtomicFile, AFailedWriteLeavesThePreviousFileAndNoTemporary) {
  test::TempDir dir;
  const auto path = dir.file("checkpoint.bin");
  write_file_atomically(path, "good");
  EXPECT_THROW(write_file_atomically(path,
                                     [](std::ostream& out) {
                                       out << "half";
                                       throw std::runtime_error("writer died");
                                     }),
               std::runtime_error);
  EXPECT_EQ(read_file(path), "good");
  size_t files = 0;
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1u);
}

TEST(AtomicFile, ErrorsNameThePath) {
  try {
    write_file_atomically("/nonexistent-dir/x.bin", "data");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/"), std::string::npos) << e.what();
  }
  try {
    read_file("/nonexistent-dir/y.yaml");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/y.yaml: cannot open"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace ego3dpose
