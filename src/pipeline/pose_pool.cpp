#include <cstddef>
#include <mutex>
#include <new>
#include <vector>

#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/pipeline/pose_pool.hpp>

namespace ego3dpose::pipeline {

namespace {
// Room for one shared_ptr control block with our deleter and allocator (about 48 bytes with
// libstdc++), with margin.
constexpr size_t kBlockBytes = 128;
}  // namespace

struct PoseFramePool::State {
  std::mutex mutex;
  std::vector<std::unique_ptr<PoseFrame>> frames;
  std::vector<PoseFrame*> free_frames;  // capacity: frames.size(), so returning never allocates
  std::vector<std::unique_ptr<std::max_align_t[]>> blocks;
  std::vector<void*> free_blocks;  // capacity: blocks.size()

  // Both with the mutex held.
  void add_frame() {
    frames.push_back(std::make_unique<PoseFrame>());
    free_frames.reserve(frames.size());
    free_frames.push_back(frames.back().get());
  }
  void add_block() {
    blocks.push_back(std::make_unique<std::max_align_t[]>(kBlockBytes / sizeof(std::max_align_t)));
    free_blocks.reserve(blocks.size());
    free_blocks.push_back(blocks.back().get());
  }

  void* allocate_block(size_t bytes, size_t alignment) {
    if (bytes > kBlockBytes || alignment > alignof(std::max_align_t)) throw std::bad_alloc();
    std::lock_guard<std::mutex> lock(mutex);
    if (free_blocks.empty()) add_block();
    void* block = free_blocks.back();
    free_blocks.pop_back();
    return block;
  }
  void free_block(void* block) {
    std::lock_guard<std::mutex> lock(mutex);
    free_blocks.push_back(block);
  }
  void give_back(PoseFrame* frame) {
    std::lock_guard<std::mutex> lock(mutex);
    free_frames.push_back(frame);
  }
};

namespace {

// The control blocks' allocator. It holds the pool's state, so the state outlives every control
// block, which is released after the deleter has run (and after the pool may be gone).
template <typename T>
struct BlockAllocator {
  using value_type = T;
  explicit BlockAllocator(std::shared_ptr<PoseFramePool::State> s) : state(std::move(s)) {}
  template <typename U>
  BlockAllocator(const BlockAllocator<U>& other) : state(other.state) {}  // NOLINT: rebinding
  T* allocate(size_t n) {
    return static_cast<T*>(state->allocate_block(n * sizeof(T), alignof(T)));
  }
  void deallocate(T* p, size_t) { state->free_block(p); }
  template <typename U>
  bool operator==(const BlockAllocator<U>& other) const {
    return state == other.state;
  }
  template <typename U>
  bool operator!=(const BlockAllocator<U>& other) const {
    return state != other.state;
  }
  std::shared_ptr<PoseFramePool::State> state;
};

// Runs when the last holder drops the frame: it goes back to the pool. (The allocator beside it
// in the control block keeps the state alive.)
struct GiveBack {
  PoseFramePool::State* state;
  void operator()(PoseFrame* frame) const { state->give_back(frame); }
};

}  // namespace

PoseFramePool::PoseFramePool(size_t frames) : state_(std::make_shared<State>()) {
  std::lock_guard<std::mutex> lock(state_->mutex);
  for (size_t i = 0; i < frames; ++i) {
    state_->add_frame();
    state_->add_block();
  }
}

PoseFramePool::~PoseFramePool() = default;

std::shared_ptr<PoseFrame> PoseFramePool::acquire() {
  PoseFrame* frame = nullptr;
  {
    std::lock_guard<std::mutex> lock(state_->mutex);
    if (state_->free_frames.empty()) {
      log::get("pipeline")
          ->warn("all {} pose frames are held by publishers; adding one", state_->frames.size());
      state_->add_frame();
    }
    frame = state_->free_frames.back();
    state_->free_frames.pop_back();
  }
  return std::shared_ptr<PoseFrame>(frame, GiveBack{state_.get()},
                                    BlockAllocator<PoseFrame>(state_));
}

size_t PoseFramePool::size() const {
  std::lock_guard<std::mutex> lock(state_->mutex);
  return state_->frames.size();
}

}  // namespace ego3dpose::pipeline
