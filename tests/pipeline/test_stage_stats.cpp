#include <ego3dpose/pipeline/stage_stats.hpp>

#include <gtest/gtest.h>

namespace ego3dpose::pipeline {
namespace {

TEST(LatencyWindow, PercentilesOverTheNewestSamples) {
  LatencyWindow window(100);
  EXPECT_EQ(window.percentile_ms(50), 0.0);
  for (int i = 1; i <= 100; ++i) window.add(i * 1000000LL);  // 1..100 ms
  EXPECT_DOUBLE_EQ(window.percentile_ms(50), 50.0);
  EXPECT_DOUBLE_EQ(window.percentile_ms(99), 99.0);
  EXPECT_DOUBLE_EQ(window.percentile_ms(100), 100.0);
  // The window slides: 100 more samples of 500 ms replace the old ones.
  for (int i = 0; i < 100; ++i) window.add(500000000LL);
  EXPECT_DOUBLE_EQ(window.percentile_ms(1), 500.0);
  EXPECT_EQ(window.size(), 100u);
}

TEST(RateMeter, CountsPerSecondBetweenReads) {
  RateMeter meter;
  EXPECT_EQ(meter.rate_per_s(1'000'000'000), 0.0);  // first read starts the interval
  meter.tick(30);
  EXPECT_DOUBLE_EQ(meter.rate_per_s(2'000'000'000), 30.0);
  meter.tick(15);
  EXPECT_DOUBLE_EQ(meter.rate_per_s(2'500'000'000), 30.0);
  EXPECT_EQ(meter.total(), 45u);
}

}  // namespace
}  // namespace ego3dpose::pipeline
