#pragma once
// The trainer's batches: samples gathered into the contiguous buffers of one batch, and a
// prefetcher that gathers the next batches of a fixed sequence on background threads while the
// current step runs. Internal to src/model (the trainer and its tests); torch-free, so the workers
// never touch libtorch's thread pools: the trainer wraps the buffers into tensors on its own
// thread.
//
// src/data's BatchLoader does the same for the CLI's evaluator, but src/model may not use
// src/data (DESIGN.md), and the trainer needs a given order and a failed sample to be an error,
// not a skip.

#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include <ego3dpose/core/sample.hpp>
#include <ego3dpose/model/model_config.hpp>

namespace ego3dpose::model {

// One batch's samples, back to back per field, in the layouts of the trainer's tensors.
struct HostBatch {
  size_t size = 0;                   // samples
  std::vector<float> left, right;    // B × 3 × S × S
  std::vector<float> joint_gt;       // B × [left NH, right NH] × H × W
  std::vector<float> pe_gt;          // B × [left K·L, right K·L] × H × W
  std::vector<float> pixel_lengths;  // B × 2 × L
  std::vector<float> pose;           // B × J × 3, network units (ModelConfig::normalisation)
  std::vector<float> limb_rot;       // B × L × 3
  // B × [left, right kBodyParts] × P × P (ModelConfig::body_part_size), for a variant with
  // body-part segmentation only (targets::body_part_masks of the sample's 2D joints).
  std::vector<float> body_part_masks;
};

// Loads `indices` from `source` in order. Throws what the source throws (naming the file), or
// std::invalid_argument naming the sample and the field whose size does not fit `model`.
HostBatch gather_batch(const SampleSource& source, const std::vector<size_t>& indices,
                       const ModelConfig& model);

// The batches of `batches` (each a list of sample indices), handed out in that order. With
// threads > 0 that many workers build them ahead of the consumer, at most `depth` batches
// beyond the one it takes next (built or being built); with 0 each is built when asked for, on
// the caller's thread. A batch that failed to build rethrows its exception from next(), in its
// turn; the workers then stop claiming new batches. Destruction stops the workers after the
// batches they are building.
//
// Thread contract: thread-bound (one consumer); `build` is called from the workers, several at
// once, and must be safe for that (SampleSource::load is).
class BatchPrefetcher {
 public:
  using Builder = std::function<HostBatch(const std::vector<size_t>&)>;

  BatchPrefetcher(std::vector<std::vector<size_t>> batches, Builder build, int threads,
                  size_t depth);
  ~BatchPrefetcher();
  BatchPrefetcher(const BatchPrefetcher&) = delete;
  BatchPrefetcher& operator=(const BatchPrefetcher&) = delete;

  size_t size() const { return batches_.size(); }
  // The next batch in order; std::logic_error after the last one.
  HostBatch next();

 private:
  struct Built {
    std::optional<HostBatch> batch;
    std::exception_ptr error;
  };
  void work();

  const std::vector<std::vector<size_t>> batches_;
  const Builder build_;
  const size_t depth_;
  size_t next_to_claim_ = 0;   // guarded by mutex_
  size_t next_to_return_ = 0;  // guarded by mutex_
  bool stopping_ = false;      // guarded by mutex_
  std::map<size_t, Built> ready_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::thread> workers_;
};

}  // namespace ego3dpose::model
