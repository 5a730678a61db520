#pragma once
// Stable hashes for the generator's deterministic draws (splits, looks, subjects' bodies): the
// same inputs give the same values on every machine and build, so a seed names a dataset.
// Internal to src/sim.

#include <cstdint>
#include <string>

namespace ego3dpose::sim {

// FNV-1a, 64 bits.
inline uint64_t fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}

// Combines two values (boost-style combine, then a murmur3 finaliser round).
inline uint64_t mix(uint64_t a, uint64_t b) {
  uint64_t x = a ^ (b + 0x9E3779B97F4A7C15ULL + (a << 6) + (a >> 2));
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdULL;
  x ^= x >> 33;
  return x;
}

}  // namespace ego3dpose::sim
