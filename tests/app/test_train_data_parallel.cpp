// `ego3dpose train --nproc 2`: two worker processes over c10d/Gloo on loopback train both stages
// of a small model (stage 2 with D-Adaptation SGD) and end with the weights one process gets on
// the same global batches split the same way (train.batch_split 2); a worker that fails stops the
// run with a clear message; a run resumes at another world size.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/nn/networks.hpp>

#include "support/temp_dir.hpp"

namespace ego3dpose::app {
namespace {

// Both stages of the lite preset on 64-pixel blobs; stage 2's frozen heatmap networks in train
// mode (batch statistics), so that its inputs do not depend on BatchNorm's running statistics,
// which each worker keeps for its own share (docs/training.md).
const char* kConfig =
    "model: {preset: lite, image_size: 64}\n"
    "train:\n"
    "  batch_size: 4\n"
    "  threads: 1\n"
    "  loader_threads: 0\n"
    "  log_every: 1\n"
    "  seed: 3\n"
    "  stage1: {niter: 1, niter_decay: 0, max_steps: 3, lr: 1.0e-3, auto_restart: false}\n"
    "  stage2: {niter: 1, niter_decay: 0, max_steps: 3, heatmap_bn_train_mode: true}\n"
    "data: {kind: blobs, train: {count: 12}, validation: {count: 4}}\n";

struct Outcome {
  int code = -1;
  std::string output;
};

// The child sees no GPU (CUDA_VISIBLE_DEVICES empty), so every machine runs these tests alike.
Outcome run_cli(const std::vector<std::string>& args, const std::string& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setenv("CUDA_VISIBLE_DEVICES", "", 1);
    std::vector<std::string> owned{EGO3DPOSE_CLI};
    owned.insert(owned.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : owned)
      argv.push_back(a.data());
    argv.push_back(nullptr);
    const std::FILE* out = std::freopen(log.c_str(), "w", stdout);
    (void)out;
    ::dup2(::fileno(stdout), STDERR_FILENO);
    ::execv(EGO3DPOSE_CLI, argv.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  Outcome o;
  o.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  std::ifstream in(log);
  std::ostringstream contents;
  contents << in.rdbuf();
  o.output = contents.str();
  return o;
}

// `train --config DIR/tiny.yaml --out DIR/OUT EXTRA...`, its output in DIR/OUT.log.
Outcome train(const test::TempDir& dir, const std::string& out,
              const std::vector<std::string>& extra) {
  std::vector<std::string> args{"train", "--config", dir.write("tiny.yaml", kConfig), "--out",
                                dir.file(out)};
  args.insert(args.end(), extra.begin(), extra.end());
  return run_cli(args, dir.file(out + ".log"));
}

std::map<std::string, torch::Tensor> parameters_of(const std::string& checkpoint) {
  model::CheckpointFile file = model::read_checkpoint(checkpoint);
  model::Ego3DPoseNet net(file.info.model);
  model::deserialize_module(*net, file.sections.at("model"), checkpoint);
  std::map<std::string, torch::Tensor> params;
  for (const auto& p : net->named_parameters())
    params[p.key()] = p.value().detach().clone();
  return params;
}

// The largest difference between two runs' parameters, and the largest change training made.
std::pair<double, double> compare(const std::string& a, const std::string& b,
                                  const std::string& initial) {
  const auto pa = parameters_of(a), pb = parameters_of(b), p0 = parameters_of(initial);
  double difference = 0.0, moved = 0.0;
  for (const auto& [name, value] : pa) {
    difference = std::max(difference, (value - pb.at(name)).abs().max().item<double>());
    moved = std::max(moved, (value - p0.at(name)).abs().max().item<double>());
  }
  return {difference, moved};
}

TEST(TrainDataParallel, TwoWorkersEndWithTheWeightsOfOneProcessOnTheSameGlobalBatches) {
  test::TempDir dir;
  const Outcome two = train(dir, "two", {"--nproc", "2", "--device", "cpu"});
  ASSERT_EQ(two.code, 0) << two.output;
  const Outcome one = train(dir, "one", {"--set", "train.batch_split=2"});
  ASSERT_EQ(one.code, 0) << one.output;
  // Rank 0 alone wrote the run's files and reported; the other worker said nothing at info.
  EXPECT_NE(two.output.find("data-parallel: rank 0 of 2 joined"), std::string::npos) << two.output;
  EXPECT_NE(two.output.find("(Gloo on cpu"), std::string::npos) << two.output;
  EXPECT_EQ(two.output.find("rank 1 of 2 joined"), std::string::npos) << two.output;
  EXPECT_EQ(two.output.find("config:"), two.output.rfind("config:")) << two.output;

  // The same seed's initial weights (one step at a negligible rate), to show that training
  // moved them far beyond the tolerance.
  const Outcome untrained = train(dir, "zero",
                                  {"--set", "train.stage1.max_steps=1", "--set",
                                   "train.stage1.lr=1e-12", "--set", "train.stages=stage1"});
  ASSERT_EQ(untrained.code, 0) << untrained.output;
  const auto [difference, moved] =
      compare(dir.file("two/model.ckpt"), dir.file("one/model.ckpt"), dir.file("zero/model.ckpt"));
  std::cout << "largest parameter difference between the runs " << difference
            << ", largest change training made " << moved << "\n";
  EXPECT_LT(difference, 1e-4) << "largest parameter change " << moved;
  EXPECT_GT(moved, 1e-3);
}

TEST(TrainDataParallel, AFailingWorkerStopsTheRunNamingIt) {
  test::TempDir dir;
  // A global batch of 3 does not split over two workers: both fail at the first step, and the
  // launcher reports it and how to resume.
  const Outcome o = train(dir, "run", {"--nproc", "2", "--set", "train.batch_size=3"});
  EXPECT_NE(o.code, 0);
  EXPECT_NE(o.output.find("does not split into 2 worker(s)"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("a worker failed"), std::string::npos) << o.output;
}

TEST(TrainDataParallel, DevicesAndGroupsThatCannotBeHadAreRefusedNamingTheKey) {
  test::TempDir dir;
  // No GPU is visible: each worker names train.device and why, and the launcher the failure.
  const Outcome gpu = train(dir, "gpu", {"--nproc", "2", "--device", "cuda"});
  EXPECT_NE(gpu.code, 0);
  EXPECT_NE(gpu.output.find("train.device: cuda: no CUDA device is visible"), std::string::npos)
      << gpu.output;
  EXPECT_NE(gpu.output.find("a worker failed"), std::string::npos) << gpu.output;
  // NCCL on CPU tensors (or in a libtorch without it) is refused before any rendezvous.
  const Outcome nccl =
      train(dir, "nccl", {"--nproc", "2", "--set", "train.distributed_backend=nccl"});
  EXPECT_NE(nccl.code, 0);
  EXPECT_NE(nccl.output.find("train.distributed_backend: nccl"), std::string::npos) << nccl.output;
}

TEST(TrainDataParallel, ARunResumesAtAnotherWorldSize) {
  test::TempDir dir;
  // Stage 1 on two workers, then the same run continued into stage 2 by one process: the
  // checkpoint holds global steps, so the world size may change.
  const Outcome first = train(dir, "run", {"--nproc", "2", "--set", "train.stages=stage1"});
  ASSERT_EQ(first.code, 0) << first.output;
  const Outcome second = train(dir, "run", {"--set", "train.batch_split=2"});
  ASSERT_EQ(second.code, 0) << second.output;
  EXPECT_NE(second.output.find("resuming from"), std::string::npos) << second.output;
  const Outcome reference = train(dir, "ref", {"--nproc", "2"});
  ASSERT_EQ(reference.code, 0) << reference.output;
  const auto [difference, moved] =
      compare(dir.file("run/model.ckpt"), dir.file("ref/model.ckpt"), dir.file("run/stage1.ckpt"));
  EXPECT_LT(difference, 1e-4) << "stage 2 moved the weights by up to " << moved;
}

}  // namespace
}  // namespace ego3dpose::app
