#pragma once
// Counts every operator new of the test process while `g_counting` is set, for the tests that
// show a steady state allocates nothing. Replaces the global operator new and delete: include
// it in exactly one file of a test executable.
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>

// The replacement operators below pair malloc with free; GCC cannot see that across inlining.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace ego3dpose::test {
inline std::atomic<bool> g_counting{false};
inline std::atomic<uint64_t> g_allocations{0};
}  // namespace ego3dpose::test

void* operator new(std::size_t size) {
  if (ego3dpose::test::g_counting.load(std::memory_order_relaxed)) {
    ego3dpose::test::g_allocations.fetch_add(1);
  }
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
