#include <algorithm>
#include <cstdlib>
#include <cstring>

#include <dirent.h>
#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <ego3dpose/capture/syscalls.hpp>
#include <ego3dpose/core/clock.hpp>

namespace ego3dpose::capture {

namespace {

class RealSyscalls final : public Syscalls {
 public:
  int open(const char* path, int flags) override { return ::open(path, flags); }
  int close(int fd) override { return ::close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override { return ::ioctl(fd, request, arg); }
  void* mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) override {
    return ::mmap(addr, length, prot, flags, fd, offset);
  }
  int munmap(void* addr, size_t length) override { return ::munmap(addr, length); }
  int poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) override {
    return ::poll(fds, nfds, timeout_ms);
  }
  int64_t monotonic_ns() override { return monotonic_now_ns(); }
  std::vector<std::string> list_video_devices() override {
    std::vector<std::pair<long, std::string>> found;
    if (DIR* dir = ::opendir("/dev")) {
      while (const dirent* entry = ::readdir(dir)) {
        const char* name = entry->d_name;
        if (std::strncmp(name, "video", 5) != 0 || name[5] == '\0') continue;
        char* end = nullptr;
        const long number = std::strtol(name + 5, &end, 10);
        if (*end != '\0') continue;
        found.emplace_back(number, std::string("/dev/") + name);
      }
      ::closedir(dir);
    }
    std::sort(found.begin(), found.end());
    std::vector<std::string> paths;
    for (auto& [number, path] : found)
      paths.push_back(path);
    return paths;
  }
};

}  // namespace

Syscalls& real_syscalls() {
  static RealSyscalls instance;
  return instance;
}

}  // namespace ego3dpose::capture
