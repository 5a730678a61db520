// Data-parallel training over c10d/Gloo on loopback. Each test starts worker processes of this
// same executable (filtered to the DataParallelWorker tests, which do nothing unless a parent
// set their environment), the way `ego3dpose train --nproc N` starts its workers.
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <ego3dpose/publish/ports.hpp>

#include "data_parallel.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::model {
namespace {

constexpr int64_t kGlobalBatch = 8;
constexpr int kSteps = 3;
constexpr auto kTimeout = std::chrono::milliseconds(3000);

// A small network with several parameter tensors, so the averager has several buckets.
torch::nn::Sequential small_network() {
  torch::manual_seed(17);
  return torch::nn::Sequential(torch::nn::Linear(6, 32), torch::nn::ReLU(),
                               torch::nn::Linear(32, 32), torch::nn::Tanh(),
                               torch::nn::Linear(32, 3));
}

// The global batch of step s, the same in every process.
std::pair<torch::Tensor, torch::Tensor> global_batch(int step) {
  torch::manual_seed(1000 + step);
  return {torch::randn({kGlobalBatch, 6}), torch::randn({kGlobalBatch, 3})};
}

torch::Tensor flat_parameters(torch::nn::Module& module) {
  std::vector<torch::Tensor> flat;
  for (const auto& p : module.parameters())
    flat.push_back(p.detach().reshape({-1}));
  return torch::cat(flat);
}

// Trains kSteps Adam steps on rank's share of each global batch (all of it for one process),
// the share as `micro` micro-batches whose gradients add up.
torch::Tensor train(int rank, int world, DataParallel* group, size_t* overlapped_buckets,
                    int micro = 1) {
  torch::nn::Sequential net = small_network();
  if (group != nullptr) {
    // Replicas start apart on purpose: the broadcast must make them equal.
    torch::NoGradGuard no_grad;
    for (auto& p : net->parameters())
      p.add_(0.1 * rank);
    group->broadcast(*net);
  }
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(1e-2));
  std::unique_ptr<GradientAverager> averager;
  if (group != nullptr) {
    averager = std::make_unique<GradientAverager>(*group, net->parameters(), /*bucket_bytes=*/1024);
  }
  const int64_t share = kGlobalBatch / world;
  for (int s = 0; s < kSteps; ++s) {
    auto [x, y] = global_batch(s);
    x = x.narrow(0, rank * share, share);
    y = y.narrow(0, rank * share, share);
    opt.zero_grad();
    const int64_t part = share / micro;
    for (int m = 0; m < micro; ++m) {
      if (averager) averager->begin_backward(m + 1 == micro);
      const torch::Tensor loss =
          torch::mse_loss(net->forward(x.narrow(0, m * part, part)), y.narrow(0, m * part, part));
      (loss / micro).backward();
    }
    if (averager) averager->finish();
    opt.step();
  }
  if (averager && overlapped_buckets != nullptr)
    *overlapped_buckets = averager->buckets_started_in_backward();
  return flat_parameters(*net);
}

// Starts `world` workers running the DataParallelWorker test `role`; returns their pids.
std::vector<pid_t> start_workers(const std::string& role, int world, const std::string& out_dir) {
  const uint16_t port = publish::free_loopback_port();
  std::vector<pid_t> pids;
  for (int rank = 0; rank < world; ++rank) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      DistributedEnv env;
      env.rank = rank;
      env.world_size = world;
      env.local_rank = rank;
      env.local_world_size = world;
      env.master_port = port;
      for (const auto& [name, value] : env.variables())
        ::setenv(name.c_str(), value.c_str(), 1);
      ::setenv("EGO3DPOSE_TEST_WORKER_ROLE", role.c_str(), 1);
      ::setenv("EGO3DPOSE_TEST_WORKER_OUT", out_dir.c_str(), 1);
      const std::string filter = "--gtest_filter=DataParallelWorker." + role;
      ::execl("/proc/self/exe", "worker", filter.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    pids.push_back(pid);
  }
  return pids;
}

int wait_exit_code(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream contents;
  contents << in.rdbuf();
  return contents.str();
}

// A worker's role, or empty in the test run itself (the worker tests then do nothing).
std::string worker_role() {
  const char* role = std::getenv("EGO3DPOSE_TEST_WORKER_ROLE");
  return role == nullptr ? "" : role;
}

std::string worker_file(const std::string& name) {
  return std::string(std::getenv("EGO3DPOSE_TEST_WORKER_OUT")) + "/" + name;
}

void run_training_worker(int micro) {
  torch::set_num_threads(1);
  const DistributedEnv env = DistributedEnv::from_process_environment();
  DataParallel group(env, kTimeout);
  size_t overlapped = 0;
  const torch::Tensor params = train(env.rank, env.world_size, &group, &overlapped, micro);
  torch::save(params, worker_file("params" + std::to_string(env.rank) + ".pt"));
  std::ofstream(worker_file("overlap" + std::to_string(env.rank))) << overlapped;
}

TEST(DataParallelWorker, Train) {
  if (worker_role() != "Train") GTEST_SKIP() << "run by DataParallel tests as a worker";
  run_training_worker(1);
}

TEST(DataParallelWorker, TrainMicroBatches) {
  if (worker_role() != "TrainMicroBatches") GTEST_SKIP() << "run by DataParallel tests as a worker";
  run_training_worker(2);
}

// Rank 1 exits (or hangs) after the first step; rank 0 records what its next collective did.
void run_failing_worker(bool hang) {
  torch::set_num_threads(1);
  const DistributedEnv env = DistributedEnv::from_process_environment();
  DataParallel group(env, kTimeout);
  torch::Tensor t = torch::ones({4});
  group.average({t});
  if (env.rank == 1) {
    if (hang) std::this_thread::sleep_for(std::chrono::seconds(60));
    ::_exit(3);
  }
  const auto t0 = std::chrono::steady_clock::now();
  std::string outcome = "no error";
  try {
    group.average({t});
  } catch (const std::runtime_error& e) {
    outcome = e.what();
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::ofstream(worker_file("outcome")) << seconds << "\n" << outcome;
}

TEST(DataParallelWorker, PeerExits) {
  if (worker_role() != "PeerExits") GTEST_SKIP() << "run by DataParallel tests as a worker";
  run_failing_worker(false);
}

TEST(DataParallelWorker, PeerHangs) {
  if (worker_role() != "PeerHangs") GTEST_SKIP() << "run by DataParallel tests as a worker";
  run_failing_worker(true);
}

void expect_workers_match_one_process(const std::string& role) {
  test::TempDir dir;
  const auto pids = start_workers(role, 2, dir.path().string());
  for (pid_t pid : pids)
    ASSERT_EQ(wait_exit_code(pid), 0);
  torch::set_num_threads(1);
  const torch::Tensor reference = train(0, 1, nullptr, nullptr);
  // Not trivially equal: training moved the weights well beyond the tolerance.
  EXPECT_GT((reference - flat_parameters(*small_network())).abs().max().item<double>(), 1e-2);
  for (int rank = 0; rank < 2; ++rank) {
    torch::Tensor params;
    torch::load(params, dir.file("params" + std::to_string(rank) + ".pt"));
    const double max_diff = (params - reference).abs().max().item<double>();
    EXPECT_LT(max_diff, 1e-5) << "rank " << rank;
    // With 1 KB buckets some all-reduces started during (the last) backward.
    EXPECT_GT(std::stoi(read_file(dir.file("overlap" + std::to_string(rank)))), 0);
  }
}

TEST(DataParallel, TwoWorkersEndWithTheWeightsOfOneProcessOnTheWholeGlobalBatch) {
  if (!worker_role().empty()) GTEST_SKIP();
  expect_workers_match_one_process("Train");
}

TEST(DataParallel, WorkersAccumulatingMicroBatchesStillMatchOneProcess) {
  if (!worker_role().empty()) GTEST_SKIP();
  expect_workers_match_one_process("TrainMicroBatches");
}

void expect_survivor_fails_within_timeout(const std::string& role) {
  test::TempDir dir;
  const auto pids = start_workers(role, 2, dir.path().string());
  EXPECT_EQ(wait_exit_code(pids[0]), 0);
  ::kill(pids[1], SIGKILL);
  wait_exit_code(pids[1]);
  std::ifstream in(dir.file("outcome"));
  double seconds = 0;
  in >> seconds;
  std::ostringstream rest;
  rest << in.rdbuf();
  const std::string message = rest.str();
  EXPECT_NE(message.find("data-parallel all-reduce on rank 0 of 2 failed"), std::string::npos)
      << message;
  // Within the group's timeout (3 s), with room for a loaded machine.
  EXPECT_LT(seconds, 3.0 + 5.0) << message;
}

TEST(DataParallel, AWorkerThatExitsMakesTheOthersFailWithAClearMessage) {
  if (!worker_role().empty()) GTEST_SKIP();
  expect_survivor_fails_within_timeout("PeerExits");
}

TEST(DataParallel, AWorkerThatHangsMakesTheOthersFailWithinTheTimeout) {
  if (!worker_role().empty()) GTEST_SKIP();
  expect_survivor_fails_within_timeout("PeerHangs");
}

TEST(DataParallel, ARendezvousNobodyServesFailsNamingTheAddress) {
  if (!worker_role().empty()) GTEST_SKIP();
  DistributedEnv env;
  env.rank = 1;
  env.world_size = 2;
  env.master_port = publish::free_loopback_port();
  try {
    DataParallel group(env, std::chrono::milliseconds(500));
    FAIL() << "joined a rendezvous nobody serves";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("127.0.0.1:" + std::to_string(env.master_port)),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace ego3dpose::model
