#include <cstdlib>
#include <cstring>
#include <mutex>

#include <malloc.h>

#include <ego3dpose/core/heap.hpp>

namespace ego3dpose {

namespace {

constexpr size_t kMiB = size_t{1} << 20;
// glibc refuses an mmap threshold above HEAP_MAX_SIZE / 2, 32 MiB on 64-bit systems.
constexpr size_t kMmapThreshold = 32 * kMiB;
// Free memory at the heap's top up to this stays mapped, so the heap does not shrink and regrow
// between training steps or forward passes; a process that frees more returns the excess.
constexpr size_t kTrimThreshold = 512 * kMiB;

const char* user_setting() {
  if (const char* h = std::getenv("EGO3DPOSE_HEAP"); h != nullptr && std::strcmp(h, "glibc") == 0) {
    return "EGO3DPOSE_HEAP=glibc";
  }
  if (const char* t = std::getenv("GLIBC_TUNABLES");
      t != nullptr && std::strstr(t, "glibc.malloc.") != nullptr) {
    return "GLIBC_TUNABLES";
  }
  for (const char* name : {"MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"}) {
    if (std::getenv(name) != nullptr) return name;
  }
  return nullptr;
}

std::mutex policy_mutex;
HeapPolicy last_policy{false, 0, 0, "glibc's defaults"};

HeapPolicy decide() {
  HeapPolicy policy;
  if (const char* name = user_setting()) {
    policy.reason = std::string("glibc's malloc settings, left to the environment (") + name + ")";
    return policy;
  }
  // Setting either threshold also turns off glibc's adaptive threshold.
  if (mallopt(M_MMAP_THRESHOLD, static_cast<int>(kMmapThreshold)) == 0 ||
      mallopt(M_TRIM_THRESHOLD, static_cast<int>(kTrimThreshold)) == 0) {
    policy.reason = "mallopt refused the thresholds; glibc's defaults stay";
    return policy;
  }
  policy.applied = true;
  policy.mmap_threshold = kMmapThreshold;
  policy.trim_threshold = kTrimThreshold;
  policy.reason = "blocks under 32 MiB from the heap, up to 512 MiB of free heap kept";
  return policy;
}

}  // namespace

HeapPolicy keep_large_blocks() {
  HeapPolicy policy = decide();
  const std::lock_guard lock(policy_mutex);
  last_policy = policy;
  return policy;
}

HeapPolicy heap_policy() {
  const std::lock_guard lock(policy_mutex);
  return last_policy;
}

}  // namespace ego3dpose
