#include <chrono>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/capture/replay.hpp>

using namespace ego3dpose::capture;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

// A fresh folder under the system's temporary directory (a test run from the source tree must
// not leave folders there).
fs::path make_folder(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() /
                       ("ego3dpose-replay-test-" + std::to_string(::getpid()) + "-" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void write_image(const fs::path& path, int level, int width = 32, int height = 24) {
  fs::create_directories(path.parent_path());
  cv::Mat image(height, width, CV_8UC3, cv::Scalar::all(level));
  ASSERT_TRUE(cv::imwrite(path.string(), image)) << path;
}

double level(const cv::Mat& m) {
  return cv::mean(m)[0];
}

FolderReplaySource::Options options(const fs::path& dir, double rate_hz, bool loop) {
  FolderReplaySource::Options o;
  o.folder = dir.string();
  o.rate_hz = rate_hz;
  o.loop = loop;
  return o;
}

}  // namespace

TEST(Pacer, FixedRateReleasesFramesOnAGrid) {
  ManualClock clock(1'000'000'000);
  Pacer pacer(clock, {Pacer::Mode::kFixedRate, 10.0, 1.0, 500'000'000});
  const int64_t t0 = pacer.schedule();
  EXPECT_EQ(t0, 1'000'000'000);
  const int64_t t1 = pacer.schedule();
  EXPECT_EQ(t1 - t0, 100'000'000);
  // Not yet due within a 50 ms wait: the clock moves to the deadline only.
  EXPECT_FALSE(pacer.wait(t1, clock.now_ns() + 50'000'000));
  EXPECT_EQ(clock.now_ns(), t0 + 50'000'000);
  EXPECT_TRUE(pacer.wait(t1, clock.now_ns() + 100'000'000));
  EXPECT_EQ(clock.now_ns(), t1);
}

TEST(Pacer, RecordedTimestampsSetTheSpacingAndALoopReanchors) {
  ManualClock clock(0);
  Pacer pacer(clock, {Pacer::Mode::kRecorded, 0.0, 2.0, 500'000'000});
  EXPECT_EQ(pacer.schedule(5'000'000'000), 0);
  EXPECT_EQ(pacer.schedule(5'100'000'000), 50'000'000) << "speed 2: half the recorded gap";
  clock.advance(60'000'000);
  EXPECT_EQ(pacer.schedule(5'000'000'000), 60'000'000) << "the recording restarted";
}

TEST(Pacer, AStalledConsumerReanchorsInsteadOfABurst) {
  ManualClock clock(0);
  Pacer pacer(clock, {Pacer::Mode::kFixedRate, 10.0, 1.0, 500'000'000});
  pacer.schedule();
  clock.advance(2'000'000'000);
  EXPECT_EQ(pacer.schedule(), 2'000'000'000);
  EXPECT_EQ(pacer.schedule(), 2'100'000'000);
}

TEST(StereoPairs, LeftAndRightSubfoldersPairByName) {
  const fs::path dir = make_folder("subfolders");
  for (int i : {2, 10, 1}) {
    write_image(dir / "left" / ("frame" + std::to_string(i) + ".png"), 10);
    write_image(dir / "right" / ("frame" + std::to_string(i) + ".png"), 200);
  }
  write_image(dir / "left" / "frame99.png", 10);  // no partner
  std::vector<std::string> lonely;
  const auto pairs = find_stereo_pairs(dir.string(), &lonely);
  ASSERT_EQ(pairs.size(), 3u);
  EXPECT_EQ(fs::path(pairs[0].left).filename(), "frame1.png");
  EXPECT_EQ(fs::path(pairs[1].left).filename(), "frame2.png");
  EXPECT_EQ(fs::path(pairs[2].right).filename(), "frame10.png") << "numbers sort as numbers";
  ASSERT_EQ(lonely.size(), 1u);
  EXPECT_NE(lonely[0].find("frame99"), std::string::npos);
}

TEST(StereoPairs, SuffixNamesPairByStem) {
  const fs::path dir = make_folder("suffix");
  write_image(dir / "000_left.png", 10);
  write_image(dir / "000_right.png", 200);
  write_image(dir / "001_left.jpg", 10);
  write_image(dir / "001_right.jpg", 200);
  const auto pairs = find_stereo_pairs(dir.string());
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(fs::path(pairs[1].right).filename(), "001_right.jpg");
}

TEST(StereoPairs, AMissingFolderIsNamed) {
  try {
    find_stereo_pairs("/nonexistent/recording");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/recording"), std::string::npos);
  }
}

TEST(FolderReplaySource, ReplaysPacedThenEndsOrLoops) {
  const fs::path dir = make_folder("paced");
  for (int i = 0; i < 3; ++i) {
    write_image(dir / "left" / (std::to_string(i) + ".png"), 10 + i);
    write_image(dir / "right" / (std::to_string(i) + ".png"), 200 + i);
  }
  ManualClock clock(1'000'000'000);
  FolderReplaySource source(options(dir, 20.0, false), clock);
  ASSERT_TRUE(source.start().ok);
  int64_t previous = 0;
  for (int i = 0; i < 3; ++i) {
    NextResult r = source.next(1s);
    ASSERT_EQ(r.status, FrameStatus::kOk) << r.message;
    EXPECT_NEAR(level(r.frame.left), 10 + i, 0.5);
    EXPECT_NEAR(level(r.frame.right), 200 + i, 0.5);
    EXPECT_EQ(r.frame.sequence, static_cast<uint64_t>(i));
    if (i > 0) {
      EXPECT_EQ(r.frame.timestamp_ns - previous, 50'000'000);
    }
    previous = r.frame.timestamp_ns;
  }
  EXPECT_EQ(source.next(1s).status, FrameStatus::kEndOfStream);

  FolderReplaySource looping(options(dir, 0.0, true), clock);
  ASSERT_TRUE(looping.start().ok);
  const int64_t before = clock.now_ns();
  for (int i = 0; i < 7; ++i) {
    NextResult r = looping.next(1s);
    ASSERT_EQ(r.status, FrameStatus::kOk);
    EXPECT_NEAR(level(r.frame.left), 10 + i % 3, 0.5);
  }
  EXPECT_EQ(clock.now_ns(), before) << "as fast as possible never waits";
  EXPECT_EQ(looping.counters().delivered, 7u);
}

TEST(FolderReplaySource, ATimeoutBeforeTheNextFrameIsDue) {
  const fs::path dir = make_folder("timeout");
  for (int i = 0; i < 2; ++i) {
    write_image(dir / (std::to_string(i) + "_left.png"), 10);
    write_image(dir / (std::to_string(i) + "_right.png"), 200);
  }
  ManualClock clock(0);
  FolderReplaySource source(options(dir, 10.0, false), clock);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(source.next(1s).status, FrameStatus::kOk);
  EXPECT_EQ(source.next(30ms).status, FrameStatus::kTimeout);
  EXPECT_EQ(source.next(100ms).status, FrameStatus::kOk);
  EXPECT_EQ(clock.now_ns(), 100'000'000);
}

TEST(FolderReplaySource, UnreadableAndWrongSizeImagesAreSkippedAndCounted) {
  const fs::path dir = make_folder("bad");
  write_image(dir / "left" / "0.png", 10);
  write_image(dir / "right" / "0.png", 200);
  std::ofstream(dir / "left" / "1.png") << "not a png";
  write_image(dir / "right" / "1.png", 200);
  write_image(dir / "left" / "2.png", 10, 64, 48);
  write_image(dir / "right" / "2.png", 200, 64, 48);
  write_image(dir / "left" / "3.png", 13);
  write_image(dir / "right" / "3.png", 203);
  ManualClock clock(0);
  FolderReplaySource source(options(dir, 0.0, false), clock);
  ASSERT_TRUE(source.start().ok);
  ASSERT_EQ(source.next(1s).status, FrameStatus::kOk);
  NextResult r = source.next(1s);
  ASSERT_EQ(r.status, FrameStatus::kOk);
  EXPECT_NEAR(level(r.frame.left), 13, 0.5);
  EXPECT_EQ(source.counters().corrupt, 1u);
  EXPECT_EQ(source.counters().wrong_size, 1u);
  EXPECT_EQ(source.next(1s).status, FrameStatus::kEndOfStream);
}

TEST(FolderReplaySource, AnEmptyFolderFailsToStartWithAClearMessage) {
  const fs::path dir = make_folder("empty");
  ManualClock clock(0);
  FolderReplaySource source(options(dir, 30.0, false), clock);
  const StartResult r = source.start();
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("no stereo image pairs"), std::string::npos) << r.message;
}

TEST(FolderReplaySource, GivenPairsArePacedByTheirRecordedTimestamps) {
  const fs::path dir = make_folder("recorded");
  FolderReplaySource::Options o;
  o.folder = dir.string();
  for (int i = 0; i < 3; ++i) {
    const fs::path l = dir / "cam0" / (std::to_string(i) + ".png");
    const fs::path r = dir / "cam1" / (std::to_string(i) + ".png");
    write_image(l, 20 * i);
    write_image(r, 100 + 20 * i);
    o.pairs.push_back({l.string(), r.string()});
  }
  o.recorded_ns = {1'000'000'000, 1'050'000'000, 1'150'000'000};
  o.speed = 1.0;
  o.kind = "euroc replay";
  ManualClock clock(5'000'000'000);
  FolderReplaySource source(o, clock);
  ASSERT_TRUE(source.start().ok);
  EXPECT_NE(source.describe().find("euroc replay"), std::string::npos) << source.describe();
  std::vector<int64_t> times;
  for (int i = 0; i < 3; ++i) {
    NextResult r = source.next(1s);
    ASSERT_EQ(r.status, FrameStatus::kOk);
    EXPECT_NEAR(level(r.frame.right), 100 + 20 * i, 0.5);
    times.push_back(r.frame.timestamp_ns);
  }
  EXPECT_EQ(times[1] - times[0], 50'000'000);
  EXPECT_EQ(times[2] - times[1], 100'000'000);

  o.recorded_ns.pop_back();
  FolderReplaySource mismatched(o, clock);
  EXPECT_FALSE(mismatched.start().ok);
}
