#pragma once
// Builds the frame source a config names, with the rig its images are in.

#include <memory>

#include <ego3dpose/capture/frame_source.hpp>
#include <ego3dpose/capture/syscalls.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/pipeline/gravity_source.hpp>

#include "app_config.hpp"

namespace ego3dpose::app {

struct SourceSetup {
  std::unique_ptr<capture::FrameSource> source;
  // The cameras of the frames the source delivers: the config's rig for cameras and folders;
  // the recording's own for an EuRoC sequence; the input-size rig for the synthetic source.
  StereoRig rig;
  // Where down comes from (an EuRoC recording's IMU; with cameras, a Linux IIO IMU), unless
  // wearer.imu is none; null: none.
  std::unique_ptr<pipeline::GravitySource> gravity;
};

// For camera sources (v4l2_pair, v4l2_sbs): the size of one eye's image that capture.width and
// capture.height give must be the size the rig's cameras were calibrated at, or no frame would
// ever preprocess. Loads the rig and throws ConfigError naming both files, the keys and both
// sizes (`config_file` is only for the message). Other sources bring their own image size.
void check_source_matches_rig(const AppConfig& config, const std::string& config_file);

// Throws ConfigError / std::runtime_error naming the file or device when it cannot be built.
// V4L2 sources make their system calls through `sys` (the kernel's; tests pass an emulation).
// `iio`: the system calls an IIO IMU is read through (null: the kernel's).
SourceSetup make_source(const AppConfig& config, capture::Syscalls& sys,
                        capture::IioSyscalls* iio = nullptr);

}  // namespace ego3dpose::app
