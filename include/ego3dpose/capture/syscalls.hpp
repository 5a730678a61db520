#pragma once
// The system-call boundary of V4L2 capture. Production code calls these instead of libc so the
// very same code runs against real devices (RealSyscalls) and against the emulated kernel
// (V4l2Emulator, tests). Each call has libc's contract: -1 (or MAP_FAILED) and errno on failure.
//
// Time is part of the boundary too: the capture code reads CLOCK_MONOTONIC and waits only
// through monotonic_ns() and poll(), so the emulator can run a virtual clock and tests never
// sleep.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <poll.h>
#include <sys/types.h>

namespace ego3dpose::capture {

// Thread contract: an implementation is thread-safe (the real one is libc; the emulator locks).
class Syscalls {
 public:
  virtual ~Syscalls() = default;

  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int munmap(void* addr, size_t length) = 0;
  // poll(nullptr, 0, ms) waits, as in libc.
  virtual int poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) = 0;
  // clock_gettime(CLOCK_MONOTONIC), in ns: the clock V4L2 buffer timestamps use.
  virtual int64_t monotonic_ns() = 0;
  // The V4L2 video nodes present (/dev/video*), sorted by number.
  virtual std::vector<std::string> list_video_devices() = 0;
};

// The process-wide libc implementation.
Syscalls& real_syscalls();

}  // namespace ego3dpose::capture
