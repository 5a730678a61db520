// `ego3dpose probe`: lists the V4L2 cameras with their capabilities and formats, and the Linux
// IIO IMUs, through the same capture code (and system-call boundaries) the daemon uses.
#include <iostream>

#include <CLI/CLI.hpp>

#include <ego3dpose/capture/iio.hpp>
#include <ego3dpose/capture/iio_syscalls.hpp>
#include <ego3dpose/capture/probe.hpp>
#include <ego3dpose/capture/syscalls.hpp>

#include "commands.hpp"

namespace ego3dpose::app {

void add_probe_command(CLI::App& app) {
  auto* probe = app.add_subcommand(
      "probe", "List V4L2 cameras, their capabilities and formats, and IIO IMUs");
  probe->callback([] {
    const capture::ProbeReport report = capture::probe_devices(capture::real_syscalls());
    std::cout << capture::format_probe_report(report);
    std::cout << capture::format_iio_imus(capture::find_iio_imus(capture::real_iio_syscalls()));
    // No camera is an answer, not a failure: exit 0.
  });
}

}  // namespace ego3dpose::app
