// train --nproc's launcher: each worker gets its place in the torchrun variables, and one failed
// worker stops the others at once rather than leaving them to time out.
#include <chrono>
#include <csignal>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "support/temp_dir.hpp"
#include "worker_launcher.hpp"

namespace ego3dpose::app {
namespace {

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream contents;
  contents << in.rdbuf();
  return contents.str();
}

TEST(WorkerLauncher, EachWorkerGetsItsPlaceInTheTorchrunVariables) {
  test::TempDir dir;
  const std::string script =
      "echo \"$RANK $WORLD_SIZE $LOCAL_RANK $LOCAL_WORLD_SIZE $MASTER_ADDR $MASTER_PORT\" > " +
      dir.path().string() + "/rank$RANK";
  const LaunchResult result = launch_workers("/bin/sh", {"-c", script}, 3);
  EXPECT_EQ(result.code, 0);
  ASSERT_EQ(result.workers.size(), 3u);
  std::string port;
  for (int rank = 0; rank < 3; ++rank) {
    std::istringstream line(read_file(dir.file("rank" + std::to_string(rank))));
    int r = -1, world = 0, local = -1, local_world = 0;
    std::string addr, p;
    line >> r >> world >> local >> local_world >> addr >> p;
    EXPECT_EQ(r, rank);
    EXPECT_EQ(world, 3);
    EXPECT_EQ(local, rank);
    EXPECT_EQ(local_world, 3);
    EXPECT_EQ(addr, "127.0.0.1");
    EXPECT_GT(std::stoi(p), 0);
    if (rank > 0) {
      EXPECT_EQ(p, port) << "one rendezvous port for all";
    }
    port = p;
  }
}

TEST(WorkerLauncher, AFailedWorkerStopsTheOthersAndGivesItsExitStatus) {
  // Worker 1 fails at once; the others would sleep for a minute.
  const auto t0 = std::chrono::steady_clock::now();
  const LaunchResult result =
      launch_workers("/bin/sh", {"-c", "if [ \"$RANK\" = 1 ]; then exit 3; fi; exec sleep 60"}, 3);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(result.code, 3);
  EXPECT_LT(seconds, 30.0);
  ASSERT_EQ(result.workers.size(), 3u);
  EXPECT_EQ(result.workers.front().rank, 1);  // the first to exit
  for (const WorkerExit& w : result.workers) {
    if (w.rank != 1) {
      EXPECT_EQ(w.code, 128 + SIGTERM) << "worker " << w.rank;
    }
  }
}

TEST(WorkerLauncher, AProgramThatCannotStartFailsEveryWorker) {
  const LaunchResult result = launch_workers("/nonexistent/program", {}, 2);
  EXPECT_EQ(result.code, 127);
}

}  // namespace
}  // namespace ego3dpose::app
