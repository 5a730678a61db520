#pragma once
// Thread names and per-thread CPU time, for the threading picture of a running process
// (`ego3dpose bench pipeline` prints which thread spends how much CPU per pose).
// Linux only: names are the kernel's 15-character comm names, times come from /proc.
//
// Thread contract: set_thread_name names the calling thread; thread_cpu_times() may be called
// from any thread.

#include <cstdint>
#include <string>
#include <vector>

namespace ego3dpose {

// Names the calling thread (truncated to 15 characters). Threads it starts inherit the name
// (libtorch's OpenMP workers started from it, for one), until they name themselves.
void set_thread_name(const std::string& name);

struct ThreadCpu {
  int tid = 0;
  std::string name;
  int64_t cpu_ns = 0;  // user + system time so far
};

// Every thread of this process, in /proc's order. Threads that end while it reads are skipped.
std::vector<ThreadCpu> thread_cpu_times();

// CPU time per thread name between two snapshots (threads of one name summed; a thread that
// is only in `after` counts from zero), largest first.
struct NamedCpu {
  std::string name;
  int threads = 0;
  int64_t cpu_ns = 0;
};
std::vector<NamedCpu> cpu_by_name(const std::vector<ThreadCpu>& before,
                                  const std::vector<ThreadCpu>& after);

}  // namespace ego3dpose
