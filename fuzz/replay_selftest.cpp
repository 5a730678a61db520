// A target with two planted bugs, to check that fuzz/replay_main.cpp reports failures and saves
// the input (CTest fuzz_replay_*; replay build only). Never linked into anything else.
//
// - input "BUG...": reads one byte past the input (ASan: heap-buffer-overflow);
// - input starting with byte 0xff: the same read, reachable from the seed "A" only by mutation.

#include <cstddef>
#include <cstdint>
#include <cstring>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const bool planted =
      (size >= 3 && std::memcmp(data, "BUG", 3) == 0) || (size >= 1 && data[0] == 0xff);
  if (planted) {
    volatile uint8_t past_the_end = data[size];
    (void)past_the_end;
  }
  return 0;
}
