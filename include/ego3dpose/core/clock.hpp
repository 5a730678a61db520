#pragma once
// The one clock of the project: CLOCK_MONOTONIC in nanoseconds, the clock of V4L2 buffer
// timestamps, so capture, pipeline and publisher times compare directly. (The V4L2 emulation
// and replays may run a virtual clock behind their own interfaces; this is the real one.)
// Thread contract: thread-safe.

#include <cstdint>

namespace ego3dpose {

int64_t monotonic_now_ns();

}  // namespace ego3dpose
