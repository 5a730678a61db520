#pragma once
// Data-parallel training on PyTorch's c10d (internal to src/model: it includes libtorch).
//
// Each worker process holds a whole replica of the network and trains on its share of every
// global batch (rank_share, core/distributed_env.hpp); gradients are averaged over the workers
// before each optimiser step, so every replica takes the same step and the parameters stay
// equal. The group is c10d's Gloo group (CPU tensors, and CUDA ones through host memory; the
// only one Debian's libtorch has) or, in a CUDA build of libtorch, its NCCL group (GPU tensors
// only: the few CPU tensors we reduce, such as loss sums, are staged through the worker's GPU).
// Workers meet through a TCPStore served by rank 0 at MASTER_ADDR:MASTER_PORT.
//
// Failure: every collective is bounded by the group's timeout. A worker that exits closes its
// connections and the others' next collective fails at once ("Connection closed by peer"); one
// that hangs makes theirs fail after the timeout. Either way the survivors throw
// std::runtime_error naming the operation, and `train` exits non-zero; the run resumes from the
// last checkpoint.

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include <ego3dpose/core/distributed_env.hpp>

namespace c10d {
class ProcessGroup;
class Work;
}  // namespace c10d

namespace ego3dpose::model {

// Whether this build has c10d's NCCL group (a CUDA build of libtorch; src/model/CMakeLists.txt).
#ifdef EGO3DPOSE_WITH_NCCL
inline constexpr bool kHaveNcclGroup = true;
#else
inline constexpr bool kHaveNcclGroup = false;
#endif

// Thread contract: thread-bound (the training thread); the gradient hooks of GradientAverager
// run on it too (libtorch runs CPU backward on the calling thread).
class DataParallel {
 public:
  enum class Backend { kGloo, kNccl };

  // Joins the rendezvous (rank 0 serves the store; the others wait up to `timeout` for it) and
  // the group. `device` is where this worker's tensors live (NCCL: its own GPU). Throws
  // std::runtime_error naming the address when it cannot, std::invalid_argument for NCCL
  // without a CUDA device or in a libtorch without NCCL.
  DataParallel(const DistributedEnv& env, std::chrono::milliseconds timeout,
               torch::Device device = torch::kCPU, Backend backend = Backend::kGloo);
  ~DataParallel();
  DataParallel(const DataParallel&) = delete;
  DataParallel& operator=(const DataParallel&) = delete;

  int rank() const { return env_.rank; }
  int world_size() const { return env_.world_size; }
  const DistributedEnv& env() const { return env_; }

  // Rank 0's values written into every rank's tensors (in place, contiguous tensors).
  void broadcast(const std::vector<torch::Tensor>& tensors);
  // Rank 0's parameters and buffers (BatchNorm's running statistics included) in every rank's
  // module: replicas start equal.
  void broadcast(torch::nn::Module& module);
  // In place: each tensor becomes its mean over the ranks.
  void average(const std::vector<torch::Tensor>& tensors);
  // The sum over ranks of one number per rank (for statistics such as a validation's error sum).
  double sum(double value);
  // Returns when every rank has called it (or throws after the timeout).
  void barrier();

  // An all-reduce (sum) of one contiguous tensor, started; wait with wait().
  c10::intrusive_ptr<c10d::Work> start_sum(torch::Tensor& tensor);
  void wait(const c10::intrusive_ptr<c10d::Work>& work, const char* what);

 private:
  // `tensor` as the group can reduce it: itself, or (NCCL, a CPU tensor) a copy on the device.
  torch::Tensor on_group_device(const torch::Tensor& tensor) const;

  DistributedEnv env_;
  std::chrono::milliseconds timeout_;
  torch::Device device_;
  Backend backend_;
  c10::intrusive_ptr<c10d::ProcessGroup> group_;
};

// Averages the gradients of `parameters` over the ranks during backward. The parameters are
// packed into buckets of about `bucket_bytes` (in reverse order, the order backward produces
// their gradients); a gradient is copied into its bucket when autograd computes it, and a bucket
// is all-reduced as soon as all its gradients are in, while backward goes on with the layers
// before it. Buckets start in a fixed order on every rank (a bucket waits for the ones before
// it), since the group matches collectives by order. finish(), after backward(), starts what is
// left (a parameter no loss reached this step counts as a zero gradient), waits, and writes each
// parameter's averaged gradient into its .grad.
//
// A step of several micro-batches (gradient accumulation) calls begin_backward(false) before each
// backward but the last, and begin_backward(true) before the last: the earlier ones only add up
// in the buckets, and buckets start during the last one.
//
// Thread contract: thread-bound, as DataParallel.
class GradientAverager {
 public:
  static constexpr size_t kDefaultBucketBytes = size_t{4} << 20;

  GradientAverager(DataParallel& group, std::vector<torch::Tensor> parameters,
                   size_t bucket_bytes = kDefaultBucketBytes);
  ~GradientAverager();
  GradientAverager(const GradientAverager&) = delete;
  GradientAverager& operator=(const GradientAverager&) = delete;

  // Before a backward of this step: whether it is the step's last (the default, for steps of one
  // backward).
  void begin_backward(bool last);
  void finish();
  size_t bucket_count() const { return buckets_.size(); }
  // How many buckets backward itself started in the last step (the rest finish() started):
  // the share of communication that overlapped the backward pass.
  size_t buckets_started_in_backward() const { return last_started_in_backward_; }
  // Seconds finish() has spent waiting for all-reduces since construction: the communication
  // that did not overlap backward.
  double waited_seconds() const { return waited_seconds_; }

 private:
  struct Bucket {
    torch::Tensor flat;              // the bucket's gradients, concatenated
    std::vector<size_t> parameters;  // indices into parameters_
    size_t ready = 0;                // parameters whose gradient came in the step's last backward
    c10::intrusive_ptr<c10d::Work> work;
  };
  struct Slot {
    size_t bucket = 0;
    int64_t offset = 0;  // elements into the bucket
    bool filled = false;
    unsigned hook = 0;
  };

  void on_gradient(size_t parameter, const torch::Tensor& grad);
  void start_ready_buckets();
  void start(Bucket& bucket);

  DataParallel& group_;
  std::vector<torch::Tensor> parameters_;
  std::vector<Slot> slots_;
  std::vector<Bucket> buckets_;
  size_t next_bucket_ = 0;  // buckets before it are started this step
  bool last_backward_ = true;
  size_t started_in_backward_ = 0;
  size_t last_started_in_backward_ = 0;
  double waited_seconds_ = 0.0;
};

}  // namespace ego3dpose::model
