#pragma once
// The system-call boundary of the IIO IMU reader (issue 35), as capture/syscalls.hpp is V4L2's:
// sysfs attributes and the buffer's character device are reached only through these calls, so
// the same code runs on a real kernel (real_iio_syscalls) and on the emulated one (IioEmulator,
// tests). Each call has libc's contract: -1 and errno on failure.
//
// Thread contract: an implementation is thread-safe.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <poll.h>
#include <sys/types.h>

namespace ego3dpose::capture {

class IioSyscalls {
 public:
  virtual ~IioSyscalls() = default;

  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual ssize_t read(int fd, void* buffer, size_t count) = 0;
  virtual ssize_t write(int fd, const void* buffer, size_t count) = 0;
  virtual int poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) = 0;
  // clock_gettime(CLOCK_MONOTONIC) in ns: the clock the reader asks the kernel to stamp with.
  virtual int64_t monotonic_ns() = 0;
  // The entries of a directory (no "." or ".."), sorted; empty when it cannot be read.
  virtual std::vector<std::string> list_directory(const std::string& path) = 0;
};

// The process-wide libc implementation.
IioSyscalls& real_iio_syscalls();

}  // namespace ego3dpose::capture
