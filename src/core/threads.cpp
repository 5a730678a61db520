#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <pthread.h>
#include <unistd.h>

#include <ego3dpose/core/threads.hpp>

namespace ego3dpose {

void set_thread_name(const std::string& name) {
  // The kernel keeps 15 characters and the terminator; a longer name is refused, not cut.
  (void)pthread_setname_np(pthread_self(), name.substr(0, 15).c_str());
}

namespace {

// /proc/self/task/TID/stat: "tid (comm) state ..." with utime and stime the 14th and 15th
// fields; comm may hold spaces and parentheses, so the fields are counted after the last ')'.
bool read_stat(const std::filesystem::path& stat, ThreadCpu& out) {
  std::ifstream in(stat);
  std::string line;
  if (!std::getline(in, line)) return false;
  const size_t open = line.find('('), close = line.rfind(')');
  if (open == std::string::npos || close == std::string::npos || close < open) return false;
  out.name = line.substr(open + 1, close - open - 1);
  std::istringstream rest(line.substr(close + 1));
  std::string field;
  int64_t utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {  // fields 3 (state) .. 15 (stime)
    if (i == 14) utime = std::stoll(field);
    if (i == 15) stime = std::stoll(field);
  }
  if (!rest) return false;
  static const int64_t ticks = sysconf(_SC_CLK_TCK);
  out.cpu_ns = (utime + stime) * (1'000'000'000 / ticks);
  return true;
}

}  // namespace

std::vector<ThreadCpu> thread_cpu_times() {
  std::vector<ThreadCpu> threads;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator("/proc/self/task", ec)) {
    ThreadCpu t;
    try {
      t.tid = std::stoi(entry.path().filename().string());
    } catch (const std::exception&) {
      continue;
    }
    if (read_stat(entry.path() / "stat", t)) threads.push_back(std::move(t));
  }
  return threads;
}

std::vector<NamedCpu> cpu_by_name(const std::vector<ThreadCpu>& before,
                                  const std::vector<ThreadCpu>& after) {
  std::map<int, int64_t> start;
  for (const auto& t : before)
    start[t.tid] = t.cpu_ns;
  std::map<std::string, NamedCpu> by_name;
  for (const auto& t : after) {
    NamedCpu& n = by_name[t.name];
    n.name = t.name;
    ++n.threads;
    const auto it = start.find(t.tid);
    n.cpu_ns += t.cpu_ns - (it == start.end() ? 0 : it->second);
  }
  std::vector<NamedCpu> out;
  for (auto& [name, n] : by_name)
    out.push_back(std::move(n));
  std::stable_sort(out.begin(), out.end(),
                   [](const NamedCpu& a, const NamedCpu& b) { return a.cpu_ns > b.cpu_ns; });
  return out;
}

}  // namespace ego3dpose
