// The per-frame message limiter: the journal gets one line per interval with a count of the
// messages held back, never one per frame.
#include <string>

#include <gtest/gtest.h>

#include <ego3dpose/core/logging.hpp>

namespace ego3dpose::log {
namespace {

TEST(LogLimiter, AllowsOneMessagePerIntervalAndCountsTheRest) {
  Limiter limiter(1'000);
  uint64_t suppressed = 99;
  EXPECT_TRUE(limiter.allow(0, suppressed));
  EXPECT_EQ(suppressed, 0u);
  EXPECT_FALSE(limiter.allow(10, suppressed));
  EXPECT_FALSE(limiter.allow(999, suppressed));
  EXPECT_TRUE(limiter.allow(1'000, suppressed));
  EXPECT_EQ(suppressed, 2u);
}

TEST(LogLimiter, SuffixNamesHowManyWereSuppressed) {
  Limiter limiter(1'000);
  std::string suffix = "stale";
  EXPECT_TRUE(limiter.allow(5, suffix));
  EXPECT_EQ(suffix, "");
  for (int i = 0; i < 30; ++i)
    EXPECT_FALSE(limiter.allow(6 + i, suffix));
  EXPECT_TRUE(limiter.allow(2'000, suffix));
  EXPECT_EQ(suffix, " (30 similar messages suppressed)");
}

TEST(LogLimiter, ABurstPassesUpToItsSizePerIntervalAndReportsWhatWasHeldBack) {
  Limiter limiter(1'000, 3);
  uint64_t suppressed = 99;
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(limiter.allow(i, suppressed));
    EXPECT_EQ(suppressed, 0u);
  }
  for (int i = 0; i < 5; ++i)
    EXPECT_FALSE(limiter.allow(10 + i, suppressed));
  EXPECT_TRUE(limiter.allow(1'000, suppressed));
  EXPECT_EQ(suppressed, 5u);
  EXPECT_TRUE(limiter.allow(1'001, suppressed));
  EXPECT_EQ(suppressed, 0u);
  EXPECT_EQ(limiter.total_suppressed(), 5u);
}

TEST(LogLimiter, ThirtyFramesASecondForAMinuteGiveAtMostOneLinePerInterval) {
  Limiter limiter;  // the default interval: 5 s
  int lines = 0;
  for (int frame = 0; frame < 30 * 60; ++frame) {
    uint64_t suppressed = 0;
    if (limiter.allow(static_cast<int64_t>(frame) * 33'333'333, suppressed)) ++lines;
  }
  EXPECT_EQ(lines, 12);
}

}  // namespace
}  // namespace ego3dpose::log
