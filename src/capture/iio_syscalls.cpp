#include <algorithm>

#include <dirent.h>
#include <fcntl.h>
#include <unistd.h>

#include <ego3dpose/capture/iio_syscalls.hpp>
#include <ego3dpose/core/clock.hpp>

namespace ego3dpose::capture {
namespace {

class RealIioSyscalls final : public IioSyscalls {
 public:
  int open(const char* path, int flags) override { return ::open(path, flags); }
  int close(int fd) override { return ::close(fd); }
  ssize_t read(int fd, void* buffer, size_t count) override { return ::read(fd, buffer, count); }
  ssize_t write(int fd, const void* buffer, size_t count) override {
    return ::write(fd, buffer, count);
  }
  int poll(struct pollfd* fds, nfds_t nfds, int timeout_ms) override {
    return ::poll(fds, nfds, timeout_ms);
  }
  int64_t monotonic_ns() override { return monotonic_now_ns(); }
  std::vector<std::string> list_directory(const std::string& path) override {
    std::vector<std::string> names;
    if (DIR* dir = ::opendir(path.c_str())) {
      while (const dirent* entry = ::readdir(dir)) {
        const std::string name = entry->d_name;
        if (name != "." && name != "..") names.push_back(name);
      }
      ::closedir(dir);
    }
    std::sort(names.begin(), names.end());
    return names;
  }
};

}  // namespace

IioSyscalls& real_iio_syscalls() {
  static RealIioSyscalls instance;
  return instance;
}

}  // namespace ego3dpose::capture
