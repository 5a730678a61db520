// The heap policy: a tensor-sized block is served from the heap, not mapped afresh per use.
#include <cstdlib>
#include <cstring>

#include <gtest/gtest.h>
#include <malloc.h>

#include <ego3dpose/core/heap.hpp>

namespace ego3dpose {
namespace {

constexpr size_t kBlock = 4 << 20;  // a batch-16 activation of the lite network is ~3–12 MiB

// How many blocks glibc holds as separate mappings while one block of `bytes` is live.
size_t mapped_blocks_while_holding(size_t bytes) {
  void* volatile block = std::malloc(bytes);
  std::memset(block, 1, bytes);  // touched, so the allocation cannot be elided
  const size_t mapped = mallinfo2().hblks;
  std::free(block);
  return mapped;
}

TEST(Heap, KeepsTensorSizedBlocksOnTheHeap) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "the sanitizer's allocator stands in for glibc's heap";
#endif
  ASSERT_EQ(std::getenv("GLIBC_TUNABLES"), nullptr) << "run without malloc tunables";
  const size_t before = mallinfo2().hblks;
  // glibc's default: a fresh mapping for the block (what cost the forward its page faults).
  EXPECT_EQ(mapped_blocks_while_holding(kBlock), before + 1);

  const HeapPolicy policy = keep_large_blocks();
  ASSERT_TRUE(policy.applied) << policy.reason;
  EXPECT_EQ(policy.mmap_threshold, size_t{32} << 20);
  // Now from the heap: no mapping added while it is live, and none for a second one either.
  EXPECT_EQ(mapped_blocks_while_holding(kBlock), before);
  EXPECT_EQ(mapped_blocks_while_holding(3 * kBlock), before);
  // Blocks past the threshold are still mapped one by one (the paper preset's largest).
  EXPECT_EQ(mapped_blocks_while_holding(size_t{40} << 20), before + 1);
}

TEST(Heap, LeavesTheUsersMallocTunablesAlone) {
  ASSERT_EQ(setenv("MALLOC_MMAP_THRESHOLD_", "65536", 1), 0);
  const HeapPolicy policy = keep_large_blocks();
  unsetenv("MALLOC_MMAP_THRESHOLD_");
  EXPECT_FALSE(policy.applied);
  EXPECT_NE(policy.reason.find("MALLOC_MMAP_THRESHOLD_"), std::string::npos) << policy.reason;
}

}  // namespace
}  // namespace ego3dpose
