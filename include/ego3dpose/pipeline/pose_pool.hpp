#pragma once
// The PoseFrames the pipeline fills and publishers hold, reused without allocating.
//
// A frame goes back to the pool when its last shared_ptr is dropped, on whichever thread drops
// it (the inference thread, the server's io thread), through the shared_ptr's deleter, which
// returns it under the pool's mutex; acquire() takes it under the same mutex. So every
// publisher's reads of a frame happen before the pipeline's next write to it (a bare
// `use_count() == 1` check, a relaxed load, orders nothing). The shared_ptr control blocks come
// from a free list of the pool too: in steady state acquire() allocates nothing.
//
// Thread contract: acquire() from one thread (the pipeline's); frames may be dropped from any
// thread, also after the pool itself is destroyed (the pool's state lives until the last one).

#include <cstddef>
#include <memory>

#include <ego3dpose/core/pose_frame.hpp>

namespace ego3dpose::pipeline {

class PoseFramePool {
 public:
  explicit PoseFramePool(size_t frames);
  ~PoseFramePool();
  PoseFramePool(const PoseFramePool&) = delete;
  PoseFramePool& operator=(const PoseFramePool&) = delete;

  // A frame no one holds (its old contents left as they were), or a new one, logged, when
  // publishers hold every frame (a sink that keeps frames too long).
  std::shared_ptr<PoseFrame> acquire();
  // Frames made so far.
  size_t size() const;

  struct State;

 private:
  std::shared_ptr<State> state_;
};

}  // namespace ego3dpose::pipeline
