#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <ego3dpose/pipeline/stage_stats.hpp>

namespace ego3dpose::pipeline {

LatencyWindow::LatencyWindow(size_t capacity) : samples_(capacity), scratch_(capacity) {
  if (capacity == 0) throw std::invalid_argument("LatencyWindow: capacity must be positive");
}

void LatencyWindow::add(int64_t latency_ns) {
  samples_[count_ % samples_.size()] = latency_ns;
  ++count_;
}

double LatencyWindow::percentile_ms(double p) const {
  const size_t n = size();
  if (n == 0) return 0.0;
  std::copy(samples_.begin(), samples_.begin() + static_cast<std::ptrdiff_t>(n), scratch_.begin());
  // Nearest-rank percentile.
  const double rank = std::ceil(std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(n));
  const size_t k = rank < 1.0 ? 0 : static_cast<size_t>(rank) - 1;
  std::nth_element(scratch_.begin(), scratch_.begin() + static_cast<std::ptrdiff_t>(k),
                   scratch_.begin() + static_cast<std::ptrdiff_t>(n));
  return static_cast<double>(scratch_[k]) / 1e6;
}

double RateMeter::rate_per_s(int64_t now_ns) {
  const int64_t elapsed = now_ns - since_ns_;
  const double rate = since_ns_ == 0 || elapsed <= 0
                          ? 0.0
                          : static_cast<double>(count_) * 1e9 / static_cast<double>(elapsed);
  total_ += count_;
  count_ = 0;
  since_ns_ = now_ns;
  return rate;
}

}  // namespace ego3dpose::pipeline
