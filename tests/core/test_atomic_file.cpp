#include <filesystem>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <ego3dpose/core/atomic_file.hpp>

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
  for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path()))
    ++files;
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

// A writer killed with SIGKILL at a random moment of a large write (a checkpoint, a dataset
// file): the previous file is intact, and the target is either the old bytes or the complete new
// ones, never a mixture or a truncation. Leftover temporaries do not matter to readers.
TEST(AtomicFile, SigkillMidWriteLeavesTheOldFileOrTheCompleteNewOne) {
  test::TempDir dir;
  const std::string path = dir.file("model.ckpt");
  const std::string old_contents(4 << 20, 'o');
  write_file_atomically(path, old_contents);
  const std::string new_contents(8 << 20, 'n');
  int saw_old = 0, saw_new = 0;
  for (int trial = 0; trial < 16; ++trial) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      // Slow, chunked writes so the kill lands inside the write most of the time.
      write_file_atomically(path, [&](std::ostream& out) {
        for (size_t at = 0; at < new_contents.size(); at += 64 << 10) {
          out.write(new_contents.data() + at, 64 << 10);
          ::usleep(200);
        }
      });
      ::_exit(0);
    }
    ::usleep(static_cast<useconds_t>(2000 + 20000 * trial));  // 2..302 ms: before and after
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    const std::string now = read_file(path);
    if (now == old_contents) {
      ++saw_old;
    } else {
      ASSERT_EQ(now.size(), new_contents.size()) << "a truncated file after SIGKILL";
      ASSERT_TRUE(now == new_contents) << "a mixed file after SIGKILL";
      ++saw_new;
      write_file_atomically(path, old_contents);  // the next trial starts from the old file
    }
  }
  EXPECT_GT(saw_old, 0) << "no kill landed inside a write: the test proved nothing";
  RecordProperty("kills_before_rename", saw_old);
  RecordProperty("kills_after_rename", saw_new);
}

}  // namespace
}  // namespace ego3dpose
