#include <map>
#include <numeric>
#include <set>
#include <stdexcept>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <ego3dpose/core/distributed_env.hpp>

namespace ego3dpose {
namespace {

using Variables = std::map<std::string, std::string>;

DistributedEnv parse(const Variables& vars) {
  return DistributedEnv::from([&vars](const char* name) -> std::optional<std::string> {
    const auto it = vars.find(name);
    if (it == vars.end()) return std::nullopt;
    return it->second;
  });
}

std::string error_of(const Variables& vars) {
  try {
    parse(vars);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

TEST(DistributedEnv, NoVariablesIsOneProcess) {
  const DistributedEnv env = parse({});
  EXPECT_FALSE(env.distributed());
  EXPECT_EQ(env.rank, 0);
  EXPECT_EQ(env.world_size, 1);
  EXPECT_TRUE(env.is_rank0());
}

TEST(DistributedEnv, ReadsTorchrunVariablesAndWritesThemBack) {
  const Variables vars{{"RANK", "3"},
                       {"WORLD_SIZE", "8"},
                       {"LOCAL_RANK", "1"},
                       {"LOCAL_WORLD_SIZE", "2"},
                       {"MASTER_ADDR", "node7"},
                       {"MASTER_PORT", "29511"}};
  const DistributedEnv env = parse(vars);
  EXPECT_TRUE(env.distributed());
  EXPECT_EQ(env.rank, 3);
  EXPECT_EQ(env.world_size, 8);
  EXPECT_EQ(env.local_rank, 1);
  EXPECT_EQ(env.local_world_size, 2);
  EXPECT_EQ(env.master_addr, "node7");
  EXPECT_EQ(env.master_port, 29511);
  Variables written;
  for (const auto& [name, value] : env.variables())
    written[name] = value;
  EXPECT_EQ(written, vars);
}

TEST(DistributedEnv, ReadsSlurmVariablesWhenTorchrunsAreAbsent) {
  const DistributedEnv env = parse({{"SLURM_PROCID", "5"},
                                    {"SLURM_NTASKS", "8"},
                                    {"SLURM_LOCALID", "1"},
                                    {"SLURM_NTASKS_PER_NODE", "4"},
                                    {"MASTER_ADDR", "10.0.0.2"},
                                    {"MASTER_PORT", "29500"}});
  EXPECT_EQ(env.rank, 5);
  EXPECT_EQ(env.world_size, 8);
  EXPECT_EQ(env.local_rank, 1);
  EXPECT_EQ(env.local_world_size, 4);
  // torchrun's names win over SLURM's.
  EXPECT_EQ(parse({{"RANK", "1"},
                   {"WORLD_SIZE", "2"},
                   {"SLURM_PROCID", "7"},
                   {"SLURM_NTASKS", "9"},
                   {"MASTER_PORT", "1234"}})
                .rank,
            1);
}

TEST(DistributedEnv, MalformedOrInconsistentVariablesNameTheVariable) {
  EXPECT_THAT(error_of({{"RANK", "x1"}, {"WORLD_SIZE", "2"}, {"MASTER_PORT", "1"}}),
              testing::HasSubstr("RANK='x1' is not an integer"));
  EXPECT_THAT(error_of({{"RANK", "2"}, {"WORLD_SIZE", "2"}, {"MASTER_PORT", "1"}}),
              testing::HasSubstr("RANK=2 is not below WORLD_SIZE=2"));
  EXPECT_THAT(error_of({{"RANK", "0"}}), testing::HasSubstr("WORLD_SIZE"));
  EXPECT_THAT(error_of({{"RANK", "0"}, {"WORLD_SIZE", "2"}}), testing::HasSubstr("MASTER_PORT"));
  EXPECT_THAT(error_of({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_PORT", "70000"}}),
              testing::HasSubstr("MASTER_PORT=70000 is outside"));
  EXPECT_THAT(error_of({{"RANK", "0"}, {"WORLD_SIZE", "0"}}),
              testing::HasSubstr("WORLD_SIZE=0 is outside"));
}

TEST(RankShare, SharesAreDisjointAndTogetherTheGlobalBatchInOrder) {
  std::vector<size_t> batch(12);
  std::iota(batch.begin(), batch.end(), size_t{100});
  for (int world : {1, 2, 3, 4}) {
    std::vector<size_t> joined;
    for (int rank = 0; rank < world; ++rank) {
      const auto share = rank_share(batch, rank, world);
      EXPECT_EQ(share.size(), batch.size() / static_cast<size_t>(world));
      joined.insert(joined.end(), share.begin(), share.end());
    }
    EXPECT_EQ(joined, batch) << "world " << world;
  }
  EXPECT_THROW(rank_share(batch, 0, 5), std::invalid_argument);
  EXPECT_THROW(rank_share(batch, 2, 2), std::invalid_argument);
}

DistributedEnv local_worker(int local_rank, int local_world_size) {
  DistributedEnv env;
  env.world_size = env.local_world_size = local_world_size;
  env.rank = env.local_rank = local_rank;
  return env;
}

std::string device_error(const std::string& requested, const DistributedEnv& env, int gpus) {
  try {
    training_device(requested, env, gpus);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

TEST(TrainingDevice, OneGpuPerLocalWorkerAndClearRefusals) {
  const DistributedEnv single;
  EXPECT_EQ(training_device("cpu", single, 0), "cpu");
  EXPECT_EQ(training_device("cpu", local_worker(1, 2), 4), "cpu");
  EXPECT_EQ(training_device("cuda", single, 1), "cuda:0");
  EXPECT_EQ(training_device("cuda:2", single, 4), "cuda:2");
  // Local ranks take their own GPUs, whatever their global rank.
  for (int local = 0; local < 4; ++local)
    EXPECT_EQ(training_device("cuda", local_worker(local, 4), 4), "cuda:" + std::to_string(local));
  DistributedEnv second_node = local_worker(1, 2);
  second_node.rank = 3;
  second_node.world_size = 4;
  EXPECT_EQ(training_device("cuda", second_node, 2), "cuda:1");
  // One worker per machine may name its GPU.
  DistributedEnv one_per_node;
  one_per_node.rank = 1;
  one_per_node.world_size = 2;
  EXPECT_EQ(training_device("cuda:1", one_per_node, 2), "cuda:1");

  EXPECT_THAT(device_error("cuda", single, 0), testing::HasSubstr("no CUDA device is visible"));
  EXPECT_THAT(device_error("cuda:0", local_worker(0, 2), 0),
              testing::HasSubstr("no CUDA device is visible"));
  EXPECT_THAT(device_error("cuda", local_worker(2, 3), 2),
              testing::HasSubstr("local worker 2 of 3 needs its own GPU and 2 are visible"));
  EXPECT_THAT(device_error("cuda:1", local_worker(0, 2), 2),
              testing::HasSubstr("would put all 2 workers of this machine on one GPU"));
  EXPECT_THAT(device_error("cuda:4", single, 4), testing::HasSubstr("only 4 CUDA devices"));
  for (const char* bad : {"gpu", "cuda:", "cuda:x", "cuda:-1", "CPU"})
    EXPECT_THAT(device_error(bad, single, 2), testing::HasSubstr("is not a device")) << bad;
}

TEST(CollectiveBackend, NcclOnGpusWhenThereElseGloo) {
  EXPECT_EQ(collective_backend("auto", false, false), "gloo");
  EXPECT_EQ(collective_backend("auto", false, true), "gloo");
  EXPECT_EQ(collective_backend("auto", true, false), "gloo");  // Gloo moves CUDA tensors itself
  EXPECT_EQ(collective_backend("auto", true, true), "nccl");
  EXPECT_EQ(collective_backend("gloo", true, true), "gloo");
  EXPECT_EQ(collective_backend("nccl", true, true), "nccl");
  EXPECT_THROW(collective_backend("nccl", true, false), std::invalid_argument);
  EXPECT_THROW(collective_backend("nccl", false, true), std::invalid_argument);
  EXPECT_THROW(collective_backend("mpi", false, false), std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose
