#pragma once
// Comparing what two clients received: the pipeline may drop frames under load (newest wins),
// so "every pose" means every client got the same poses over the span they both listened to.

#include <algorithm>
#include <cstdint>
#include <vector>

namespace ego3dpose::test {

struct SharedSpan {
  std::vector<uint64_t> a, b;  // each list's sequence numbers inside the common span
};

inline SharedSpan shared_span(const std::vector<uint64_t>& a, const std::vector<uint64_t>& b) {
  SharedSpan span;
  if (a.empty() || b.empty()) return span;
  const uint64_t from = std::max(a.front(), b.front());
  const uint64_t to = std::min(a.back(), b.back());
  for (uint64_t s : a)
    if (s >= from && s <= to) span.a.push_back(s);
  for (uint64_t s : b)
    if (s >= from && s <= to) span.b.push_back(s);
  return span;
}

}  // namespace ego3dpose::test
