#include <cstdio>
#include <cstdlib>
#include <stdexcept>

#include <ego3dpose/capture/frame.hpp>
#include <ego3dpose/capture/frame_source.hpp>

namespace ego3dpose::capture {

FrameBuffer::FrameBuffer(int width, int height, int type) : image_(height, width, type) {
  image_.setTo(0);
}

PoolLease::PoolLease(PoolLease&& other) noexcept : pool_(other.pool_), index_(other.index_) {
  other.pool_ = nullptr;
  other.index_ = -1;
}

PoolLease& PoolLease::operator=(PoolLease&& other) noexcept {
  if (this != &other) {
    reset();
    pool_ = other.pool_;
    index_ = other.index_;
    other.pool_ = nullptr;
    other.index_ = -1;
  }
  return *this;
}

FrameBuffer& PoolLease::buffer() const {
  if (!pool_) {
    std::fprintf(stderr, "ego3dpose capture: buffer() of an empty PoolLease\n");
    std::abort();
  }
  return *pool_->buffers_[static_cast<size_t>(index_)];
}

void PoolLease::reset() {
  if (pool_) {
    pool_->give_back(index_);
    pool_ = nullptr;
    index_ = -1;
  }
}

FramePool::FramePool(int count, int width, int height, int type) : width_(width), height_(height) {
  if (count <= 0 || width <= 0 || height <= 0) {
    throw std::invalid_argument("FramePool: count, width and height must be positive");
  }
  buffers_.reserve(static_cast<size_t>(count));
  free_.reserve(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) {
    buffers_.push_back(std::make_unique<FrameBuffer>(width, height, type));
    free_.push_back(count - 1 - i);  // hand out buffer 0 first
  }
}

FramePool::~FramePool() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (free_.size() != buffers_.size()) {
    // A lease outliving its pool would write into freed memory later: a bug, stop here.
    std::fprintf(stderr, "ego3dpose capture: FramePool destroyed with %zu buffers still leased\n",
                 buffers_.size() - free_.size());
    std::abort();
  }
}

PoolLease FramePool::acquire() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (free_.empty()) return {};
  const int index = free_.back();
  free_.pop_back();
  return PoolLease(this, index);
}

int FramePool::available() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(free_.size());
}

void FramePool::give_back(int index) {
  std::lock_guard<std::mutex> lock(mutex_);
  free_.push_back(index);
}

const char* to_string(FrameStatus status) {
  switch (status) {
    case FrameStatus::kOk:
      return "ok";
    case FrameStatus::kTimeout:
      return "timeout";
    case FrameStatus::kNoSignal:
      return "no_signal";
    case FrameStatus::kEndOfStream:
      return "end_of_stream";
    case FrameStatus::kError:
      return "error";
  }
  return "?";
}

}  // namespace ego3dpose::capture
