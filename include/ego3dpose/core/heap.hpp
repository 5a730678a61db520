#pragma once
// The C heap's policy for large blocks, set once at process start by our executables.
//
// libtorch allocates every activation tensor afresh on each forward (and backward) pass. glibc
// serves a block above its mmap threshold (128 KiB at start, raised adaptively as mapped blocks
// are freed) with a fresh mmap and returns it with munmap, so a pass that allocates a few
// hundred such tensors page-faults all of them in again, every pass: measured on the shipped
// model's forward, 15.3 ms per stereo pair against 7.8 ms with the blocks kept, and stage-1
// training 1.4–1.7× faster (docs/performance.md, "Inference form"). Which blocks stay mapped
// depends on the order of earlier frees, so the cost also differs from one process to the next.
//
// Thread contract: call keep_large_blocks() from main() before other threads start.

#include <cstddef>
#include <string>

namespace ego3dpose {

struct HeapPolicy {
  bool applied = false;       // false: the environment set glibc's malloc tunables itself
  size_t mmap_threshold = 0;  // blocks at or above this are mapped one by one
  size_t trim_threshold = 0;  // free memory at the heap's top kept before returning it
  std::string reason;         // for the log: what was set, or why nothing was
};

// Serves blocks below 32 MiB (glibc's largest threshold) from the heap and keeps up to 512 MiB
// of freed memory at its top. Left alone (glibc's defaults or the user's) when
// EGO3DPOSE_HEAP=glibc (to measure the difference), when GLIBC_TUNABLES names a glibc.malloc
// tunable, or when MALLOC_MMAP_THRESHOLD_ / MALLOC_TRIM_THRESHOLD_ is set.
HeapPolicy keep_large_blocks();

// What the last keep_large_blocks() decided (for benchmark output); "glibc's defaults" before.
HeapPolicy heap_policy();

}  // namespace ego3dpose
