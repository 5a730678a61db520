#include <gtest/gtest.h>

#include <ego3dpose/capture/probe.hpp>
#include <ego3dpose/capture/syscalls.hpp>
#include <ego3dpose/capture/v4l2_emulator.hpp>

using namespace ego3dpose::capture;

TEST(Probe, ListsEachDeviceWithItsFormatsSizesAndRates) {
  V4l2Emulator emu;
  EmulatedCameraSpec spec = EmulatedCameraSpec::uvc({{2560, 960}, {1280, 480}});
  spec.card = "3D USB Camera";
  emu.add_camera("/dev/video0", spec);
  emu.add_camera("/dev/video2", EmulatedCameraSpec::uvc({{640, 480}}));
  const ProbeReport report = probe_devices(emu);
  ASSERT_EQ(report.devices.size(), 2u);
  EXPECT_TRUE(report.errors.empty());
  const DeviceInfo& d = report.devices[0];
  EXPECT_EQ(d.path, "/dev/video0");
  EXPECT_EQ(d.card, "3D USB Camera");
  ASSERT_EQ(d.formats.size(), 2u);
  EXPECT_EQ(fourcc_to_string(d.formats[0].fourcc), "MJPG");
  ASSERT_EQ(d.formats[0].sizes.size(), 2u);
  EXPECT_EQ(d.formats[0].sizes[0].width, 2560);
  EXPECT_EQ(d.formats[0].sizes[0].fps, (std::vector<double>{30, 15}));
  const std::string text = format_probe_report(report);
  EXPECT_NE(text.find("/dev/video0: 3D USB Camera (driver uvcvideo"), std::string::npos) << text;
  EXPECT_NE(text.find("MJPG 'Motion-JPEG' (compressed)"), std::string::npos) << text;
  EXPECT_NE(text.find("2560x960 @ 30, 15 fps"), std::string::npos) << text;
  EXPECT_NE(text.find("YUYV"), std::string::npos) << text;
  EXPECT_EQ(emu.open_files(), 0) << "probe closes what it opened";
}

TEST(Probe, SaysClearlyWhenThereIsNoDevice) {
  V4l2Emulator emu;
  const std::string text = format_probe_report(probe_devices(emu));
  EXPECT_NE(text.find("No V4L2 video devices found"), std::string::npos) << text;
}

TEST(Probe, TheRealSystemAnswersWithoutFailing) {
  // On machines without cameras this is the "none" message; with cameras, their list.
  const ProbeReport report = probe_devices(real_syscalls());
  const std::string text = format_probe_report(report);
  EXPECT_FALSE(text.empty());
  if (report.devices.empty() && report.errors.empty()) {
    EXPECT_NE(text.find("No V4L2 video devices found"), std::string::npos);
  }
}
