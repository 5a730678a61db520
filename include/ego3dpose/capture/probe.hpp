#pragma once
// `ego3dpose probe`: the V4L2 devices present, their capabilities and formats.

#include <string>
#include <vector>

#include <ego3dpose/capture/v4l2_device.hpp>

namespace ego3dpose::capture {

class Syscalls;

struct ProbeReport {
  std::vector<DeviceInfo> devices;
  std::vector<std::string> errors;  // nodes that could not be opened or queried
};

// Opens each /dev/video* node the boundary lists and asks what it can do.
ProbeReport probe_devices(Syscalls& sys);
// Human-readable; says plainly when there is no device at all.
std::string format_probe_report(const ProbeReport& report);

}  // namespace ego3dpose::capture
