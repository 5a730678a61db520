#include <cerrno>
#include <sstream>

#include <fmt/format.h>
#include <linux/videodev2.h>

#include <ego3dpose/capture/probe.hpp>
#include <ego3dpose/capture/syscalls.hpp>

namespace ego3dpose::capture {

ProbeReport probe_devices(Syscalls& sys) {
  ProbeReport report;
  for (const std::string& path : sys.list_video_devices()) {
    V4l2Device device(sys);
    IoStatus s = device.open(path, /*require_capture=*/false);
    DeviceInfo info;
    if (s.ok()) s = device.query(info);
    if (!s.ok()) {
      report.errors.push_back(s.message +
                              (s.err == EACCES ? " (is the user in group 'video'?)" : ""));
      continue;
    }
    report.devices.push_back(std::move(info));
  }
  return report;
}

std::string format_probe_report(const ProbeReport& report) {
  std::ostringstream out;
  if (report.devices.empty() && report.errors.empty()) {
    out << "No V4L2 video devices found (nothing matches /dev/video*).\n"
           "Plug in a UVC camera, or load the vivid or v4l2loopback kernel module "
           "(see docs/capture.md).\n";
    return out.str();
  }
  for (const DeviceInfo& d : report.devices) {
    out << fmt::format("{}: {} (driver {}, bus {})\n", d.path, d.card, d.driver, d.bus_info);
    if (!d.video_capture) {
      out << fmt::format(
          "  not a video capture node (device_caps 0x{:08x}; a UVC metadata node?)\n",
          d.device_caps);
      continue;
    }
    out << fmt::format("  video capture{}\n",
                       d.streaming ? ", streaming (MMAP)" : ", NO streaming I/O");
    for (const FormatInfo& f : d.formats) {
      out << fmt::format("  {} '{}'{}\n", fourcc_to_string(f.fourcc), f.description,
                         f.compressed ? " (compressed)" : "");
      for (const FrameSizeInfo& s : f.sizes) {
        std::string rates;
        for (double fps : s.fps)
          rates += (rates.empty() ? "" : ", ") + fmt::format("{:g}", fps);
        out << fmt::format("    {}x{}{}\n", s.width, s.height,
                           rates.empty() ? std::string() : " @ " + rates + " fps");
      }
    }
  }
  for (const std::string& e : report.errors)
    out << "error: " << e << "\n";
  return out.str();
}

}  // namespace ego3dpose::capture
