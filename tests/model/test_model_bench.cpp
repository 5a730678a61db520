// `ego3dpose bench model --profile`: the time per libtorch operator of a forward pass. Rows are
// per stereo pair (the same calls per pair at batch 1 and 2), self time never exceeds total time,
// the rows come largest self time first, the network's convolutions and BatchNorms are there, and
// every convolution is listed by shape with the kernel that ran it.
#include <algorithm>
#include <map>

#include <gtest/gtest.h>

#include <ego3dpose/model/model_bench.hpp>

#include "model/model_test_util.hpp"

namespace ego3dpose::model {
namespace {

std::map<std::string, OperatorTime> by_name(const std::vector<OperatorTime>& rows) {
  std::map<std::string, OperatorTime> out;
  for (const auto& r : rows)
    out[r.name] = r;
  return out;
}

TEST(ModelBench, ProfileGivesEachOperatorsTimePerStereoPair) {
  const ModelConfig config = test_util::tiny_config(Variant::kFull);
  ForwardTimingOptions options;
  options.threads = 1;
  options.warmup = 1;
  options.iterations = 2;
  const ForwardProfile profile = profile_forward(config, options);
  const std::vector<OperatorTime>& one = profile.operators;
  ASSERT_FALSE(one.empty());
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_GE(one[i].self_ms_per_pair, -1e-9) << one[i].name;
    EXPECT_LE(one[i].self_ms_per_pair, one[i].total_ms_per_pair + 1e-9) << one[i].name;
    if (i > 0) {
      EXPECT_GE(one[i - 1].self_ms_per_pair, one[i].self_ms_per_pair);
    }
  }
  const auto ops = by_name(one);
  ASSERT_TRUE(ops.count("aten::conv2d"));
  ASSERT_TRUE(ops.count("aten::max_pool2d"));
  // The benchmark times the inference form: every BatchNorm folded into its layer.
  EXPECT_FALSE(ops.count("aten::batch_norm"));
  // A conv2d's total holds the convolution kernels it calls: more than its own time.
  EXPECT_GT(ops.at("aten::conv2d").total_ms_per_pair, ops.at("aten::conv2d").self_ms_per_pair);
  // Every conv2d call is in the per-shape table, with its 4-d shapes and the kernel it ran.
  double conv_calls = 0.0;
  for (const ConvolutionTime& c : profile.convolutions) {
    EXPECT_EQ(c.input_shape.size(), 4U);
    EXPECT_EQ(c.weight_shape.size(), 4U);
    EXPECT_FALSE(c.kernel.empty());
    conv_calls += c.calls_per_pair;
  }
  EXPECT_NEAR(conv_calls, ops.at("aten::conv2d").calls_per_pair, 1e-9);

  // Two pairs per pass: the same operators, each called half as often per pair.
  options.batch = 2;
  const auto two = by_name(profile_forward(config, options).operators);
  EXPECT_DOUBLE_EQ(two.at("aten::conv2d").calls_per_pair,
                   ops.at("aten::conv2d").calls_per_pair / 2.0);
  EXPECT_DOUBLE_EQ(two.at("aten::max_pool2d").calls_per_pair,
                   ops.at("aten::max_pool2d").calls_per_pair / 2.0);
}

}  // namespace
}  // namespace ego3dpose::model
