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

}  // namespace
}  // namespace ego3dpose
