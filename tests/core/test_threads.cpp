// Thread names and per-thread CPU time: what the pipeline benchmark's threading picture reads.
#include <atomic>
#include <chrono>
#include <ctime>
#include <thread>

#include <gtest/gtest.h>

#include <ego3dpose/core/threads.hpp>

namespace ego3dpose {
namespace {

double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

const NamedCpu* find(const std::vector<NamedCpu>& rows, const std::string& name) {
  for (const auto& r : rows) {
    if (r.name == name) return &r;
  }
  return nullptr;
}

TEST(Threads, CpuTimeIsChargedToTheNamedThreadThatSpentIt) {
  const std::vector<ThreadCpu> before = thread_cpu_times();
  ASSERT_FALSE(before.empty());
  std::atomic<bool> burned{false}, release{false};
  std::thread worker([&] {
    set_thread_name("e3p-test-burner-long-name");  // the kernel keeps 15 characters
    const double start = thread_cpu_seconds();
    volatile double sink = 0.0;
    while (thread_cpu_seconds() - start < 0.3)
      sink = sink + 1.0;  // 300 ms of CPU, not of wall
    burned = true;
    while (!release)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  });
  while (!burned)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const std::vector<NamedCpu> rows = cpu_by_name(before, thread_cpu_times());
  release = true;
  worker.join();

  const NamedCpu* burner = find(rows, "e3p-test-burner");
  ASSERT_NE(burner, nullptr) << "no thread named with the name's first 15 characters";
  EXPECT_EQ(burner->threads, 1);
  // /proc counts in clock ticks (10 ms here): 300 ms of CPU, give or take a few ticks.
  EXPECT_GE(burner->cpu_ns, 250'000'000);
  EXPECT_LT(burner->cpu_ns, 1'000'000'000);
  // Largest first, and the main thread (which slept) far below the burner.
  EXPECT_EQ(rows.front().name, "e3p-test-burner");
  EXPECT_LT(rows.size() > 1 ? rows[1].cpu_ns : 0, burner->cpu_ns / 2);
}

}  // namespace
}  // namespace ego3dpose
