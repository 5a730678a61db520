#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/capture/capture_config.hpp>
#include <ego3dpose/capture/frame_source.hpp>
#include <ego3dpose/capture/v4l2_emulator.hpp>
#include <ego3dpose/core/config_reader.hpp>

using namespace ego3dpose;
using namespace ego3dpose::capture;

namespace {
CaptureConfig load(const std::string& yaml) {
  ConfigReader reader = ConfigReader::from_string(yaml, "test.yaml");
  CaptureConfig c;
  c.load(reader);
  return c;
}
std::string error_of(const std::string& yaml) {
  try {
    load(yaml);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(CaptureConfig, DefaultsAreASideBySideMjpegCamera) {
  const CaptureConfig c = load("{}");
  EXPECT_EQ(c.source, SourceKind::kV4l2SideBySide);
  EXPECT_EQ(c.width, 2560);
  EXPECT_EQ(c.height, 960);
  EXPECT_EQ(c.pixel_format, "mjpeg");
  EXPECT_EQ(c.buffer_count, 4);
}

TEST(CaptureConfig, LoadsAPairAndPrintsItBack) {
  const CaptureConfig c = load(
      "source: v4l2_pair\ndevices: [/dev/v4l/by-id/left, /dev/v4l/by-id/right]\n"
      "pixel_format: yuyv\nwidth: 640\nheight: 480\nfps: 60\nbuffer_count: 3\n"
      "replay: {rate: 0, loop: true}\n");
  EXPECT_EQ(c.source, SourceKind::kV4l2Pair);
  EXPECT_EQ(c.devices[1], "/dev/v4l/by-id/right");
  EXPECT_EQ(c.fps, 60);
  const YAML::Node y = c.to_yaml();
  EXPECT_EQ(y["source"].as<std::string>(), "v4l2_pair");
  EXPECT_EQ(y["buffer_count"].as<int>(), 3);
  EXPECT_EQ(y["replay"]["loop"].as<bool>(), true);
  // What it prints loads back to the same config.
  YAML::Emitter out;
  out << y;
  const CaptureConfig again = load(out.c_str());
  EXPECT_EQ(again.devices, c.devices);
  EXPECT_EQ(again.fps, c.fps);
  EXPECT_EQ(again.replay_rate, 0.0);
}

TEST(CaptureConfig, ErrorsNameTheKey) {
  EXPECT_NE(error_of("source: usb").find("source"), std::string::npos);
  EXPECT_NE(error_of("pixel_format: h264").find("pixel_format"), std::string::npos);
  EXPECT_NE(error_of("buffer_count: 1").find("buffer_count"), std::string::npos);
  EXPECT_NE(error_of("source: v4l2_pair\ndevices: [/dev/video0]").find("devices"),
            std::string::npos);
  EXPECT_NE(error_of("width: 641").find("width"), std::string::npos) << "odd SBS width";
  EXPECT_NE(error_of("source: replay_folder").find("replay.path"), std::string::npos);
  EXPECT_NE(error_of("pair_tolerance: 2").find("pair_tolerance"), std::string::npos);
  EXPECT_NE(error_of("source: replay_euroc").find("replay.path"), std::string::npos);
}

TEST(CaptureConfig, MakesTheSourceItNames) {
  V4l2Emulator emu;
  emu.add_camera("/dev/video0", EmulatedCameraSpec::uvc({{2560, 960}}));
  CaptureConfig c;
  auto source = make_frame_source(c, emu);
  EXPECT_NE(source->describe().find("v4l2_sbs /dev/video0 MJPG 2560x960"), std::string::npos)
      << source->describe();
  c.source = SourceKind::kReplayFolder;
  c.replay_path = "/nonexistent";
  auto replay = make_frame_source(c, emu);
  const StartResult r = replay->start();
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("/nonexistent"), std::string::npos);
  c.source = SourceKind::kSynthetic;
  EXPECT_THROW(make_frame_source(c, emu), std::invalid_argument);
}

TEST(CaptureConfig, KnowsTheSourcesOtherModulesBuild) {
  EXPECT_EQ(load("source: synthetic").source, SourceKind::kSynthetic);
  EXPECT_EQ(load("source: replay_euroc\nreplay: {path: seq}").source, SourceKind::kReplayEuroc);
  EXPECT_EQ(load("source: synthetic").to_yaml()["source"].as<std::string>(), "synthetic");
}
