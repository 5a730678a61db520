#pragma once
// Rates and latency percentiles over a sliding window, without allocation per sample.
//
// Thread contract: thread-bound (the inference thread records; it also builds the status).

#include <cstddef>
#include <cstdint>
#include <vector>

namespace ego3dpose::pipeline {

class LatencyWindow {
 public:
  explicit LatencyWindow(size_t capacity = 1024);
  void add(int64_t latency_ns);
  // Percentile (0..100) of the samples in the window, in milliseconds; 0 when empty.
  double percentile_ms(double p) const;
  size_t size() const { return count_ < samples_.size() ? count_ : samples_.size(); }
  void clear() { count_ = 0; }

 private:
  std::vector<int64_t> samples_;
  mutable std::vector<int64_t> scratch_;
  size_t count_ = 0;  // samples ever added since clear()
};

// Events per second between two reads.
class RateMeter {
 public:
  void tick(uint64_t n = 1) { count_ += n; }
  // Rate since the previous call (or since the first tick), and restarts the interval.
  double rate_per_s(int64_t now_ns);
  uint64_t total() const { return total_ + count_; }

 private:
  uint64_t count_ = 0;
  uint64_t total_ = 0;
  int64_t since_ns_ = 0;
};

}  // namespace ego3dpose::pipeline
