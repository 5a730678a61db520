#include "data_parallel.hpp"

#include <stdexcept>

#include <fmt/format.h>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#ifdef EGO3DPOSE_WITH_NCCL
#include <cstdlib>

#include <c10/cuda/CUDAFunctions.h>
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

#include <ego3dpose/core/logging.hpp>

namespace ego3dpose::model {

namespace {

// c10d reports failures as c10::Error with a long backtrace; the first line is the message.
std::string first_line(const std::exception& e) {
  const std::string what = e.what();
  return what.substr(0, what.find('\n'));
}

}  // namespace

DataParallel::DataParallel(const DistributedEnv& env, std::chrono::milliseconds timeout,
                           torch::Device device, Backend backend)
    : env_(env), timeout_(timeout), device_(device), backend_(backend) {
  if (backend == Backend::kNccl && (!kHaveNcclGroup || !device.is_cuda())) {
    throw std::invalid_argument(fmt::format(
        "data-parallel: the NCCL group needs a CUDA device and a libtorch built with NCCL "
        "(device {}, NCCL {})",
        device.str(), kHaveNcclGroup ? "present" : "absent"));
  }
  const std::string where = fmt::format("{}:{}", env.master_addr, env.master_port);
  try {
    c10d::TCPStoreOptions store_options;
    store_options.port = env.master_port;
    store_options.isServer = env.rank == 0;
    store_options.numWorkers = static_cast<size_t>(env.world_size);
    store_options.waitWorkers = true;
    store_options.timeout = timeout;
    auto store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, store_options);
    if (backend == Backend::kGloo) {
      auto options = c10d::ProcessGroupGloo::Options::create(timeout);
      // Gloo's own connections go to the address this machine reaches the store by: loopback
      // for local workers, the node's address on a cluster.
      options->devices.push_back(env.master_addr == "127.0.0.1" || env.master_addr == "localhost"
                                     ? c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1")
                                     : c10d::ProcessGroupGloo::createDefaultDevice());
      group_ =
          c10::make_intrusive<c10d::ProcessGroupGloo>(store, env.rank, env.world_size, options);
    } else {
#ifdef EGO3DPOSE_WITH_NCCL
      // Without blocking waits an NCCL collective's wait() only orders the streams, and a dead
      // or hung peer would hang this worker: with them, wait() throws after the timeout, as
      // Gloo's does. The variable is read when the group is made; a user's setting wins.
      ::setenv(c10d::NCCL_BLOCKING_WAIT, "1", 0);
      c10::cuda::set_device(device.index());
      auto options = c10d::ProcessGroupNCCL::Options::create();
      options->timeout = timeout;
      group_ =
          c10::make_intrusive<c10d::ProcessGroupNCCL>(store, env.rank, env.world_size, options);
#endif
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format(
        "data-parallel rendezvous at {} (MASTER_ADDR:MASTER_PORT) as rank {} of {} failed: {}",
        where, env.rank, env.world_size, first_line(e)));
  }
  log::get("model")->info("data-parallel: rank {} of {} joined at {} ({} on {}, timeout {} s)",
                          env.rank, env.world_size, where,
                          backend == Backend::kNccl ? "NCCL" : "Gloo", device.str(),
                          std::chrono::duration<double>(timeout).count());
}

torch::Tensor DataParallel::on_group_device(const torch::Tensor& tensor) const {
  if (backend_ == Backend::kNccl && !tensor.is_cuda()) return tensor.to(device_);
  return tensor;
}

DataParallel::~DataParallel() = default;

void DataParallel::wait(const c10::intrusive_ptr<c10d::Work>& work, const char* what) {
  try {
    work->wait(timeout_);
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format(
        "data-parallel {} on rank {} of {} failed (another worker exited or hung for more "
        "than {} s?): {}",
        what, env_.rank, env_.world_size, std::chrono::duration<double>(timeout_).count(),
        first_line(e)));
  }
}

c10::intrusive_ptr<c10d::Work> DataParallel::start_sum(torch::Tensor& tensor) {
  std::vector<torch::Tensor> one{tensor};
  try {
    return group_->allreduce(one);
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("data-parallel all-reduce on rank {} of {} failed: {}",
                                         env_.rank, env_.world_size, first_line(e)));
  }
}

void DataParallel::broadcast(const std::vector<torch::Tensor>& tensors) {
  for (const torch::Tensor& t : tensors) {
    // c10d takes a list of replicas of one tensor, so each goes on its own.
    std::vector<torch::Tensor> one{on_group_device(t)};
    c10::intrusive_ptr<c10d::Work> work;
    try {
      work = group_->broadcast(one);
    } catch (const std::exception& e) {
      throw std::runtime_error(fmt::format("data-parallel broadcast on rank {} of {} failed: {}",
                                           env_.rank, env_.world_size, first_line(e)));
    }
    wait(work, "broadcast");
    if (!one[0].is_same(t)) t.copy_(one[0]);
  }
}

void DataParallel::broadcast(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> tensors;
  for (const auto& p : module.parameters())
    tensors.push_back(p.data());
  for (const auto& b : module.buffers())
    tensors.push_back(b);
  broadcast(tensors);
}

void DataParallel::average(const std::vector<torch::Tensor>& tensors) {
  torch::NoGradGuard no_grad;
  for (torch::Tensor t : tensors) {
    torch::Tensor reduced = on_group_device(t);
    wait(start_sum(reduced), "all-reduce");
    if (!reduced.is_same(t)) t.copy_(reduced);
    t.div_(env_.world_size);
  }
}

double DataParallel::sum(double value) {
  torch::Tensor t = on_group_device(torch::tensor({value}, torch::kDouble));
  wait(start_sum(t), "all-reduce");
  return t.item<double>();
}

void DataParallel::barrier() {
  c10::intrusive_ptr<c10d::Work> work;
  try {
    work = group_->barrier();
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("data-parallel barrier on rank {} of {} failed: {}",
                                         env_.rank, env_.world_size, first_line(e)));
  }
  wait(work, "barrier");
}

GradientAverager::GradientAverager(DataParallel& group, std::vector<torch::Tensor> parameters,
                                   size_t bucket_bytes)
    : group_(group), parameters_(std::move(parameters)), slots_(parameters_.size()) {
  // Reverse order: backward reaches the last layers first, so their bucket fills first.
  Bucket current;
  int64_t elements = 0;
  auto close = [&] {
    if (current.parameters.empty()) return;
    current.flat = torch::zeros({elements}, parameters_[current.parameters.front()].options());
    buckets_.push_back(std::move(current));
    current = Bucket{};
    elements = 0;
  };
  for (size_t i = parameters_.size(); i-- > 0;) {
    const torch::Tensor& p = parameters_[i];
    if (p.scalar_type() != torch::kFloat || !p.is_contiguous()) {
      throw std::invalid_argument(
          fmt::format("GradientAverager: parameter {} is not a contiguous float tensor", i));
    }
    slots_[i].bucket = buckets_.size();
    slots_[i].offset = elements;
    current.parameters.push_back(i);
    elements += p.numel();
    if (static_cast<size_t>(elements) * sizeof(float) >= bucket_bytes) close();
  }
  close();
  for (size_t i = 0; i < parameters_.size(); ++i) {
    slots_[i].hook = parameters_[i].register_hook([this, i](const torch::Tensor& grad) {
      on_gradient(i, grad);
      return grad;
    });
  }
}

GradientAverager::~GradientAverager() {
  for (size_t i = 0; i < parameters_.size(); ++i)
    parameters_[i].remove_hook(slots_[i].hook);
}

void GradientAverager::begin_backward(bool last) {
  last_backward_ = last;
}

void GradientAverager::on_gradient(size_t parameter, const torch::Tensor& grad) {
  Slot& slot = slots_[parameter];
  Bucket& bucket = buckets_[slot.bucket];
  torch::NoGradGuard no_grad;
  // The micro-batches of one step add up (autograd calls the hook once per backward).
  torch::Tensor view = bucket.flat.narrow(0, slot.offset, grad.numel());
  if (slot.filled) {
    view.add_(grad.reshape({-1}));
  } else {
    view.copy_(grad.reshape({-1}));
    slot.filled = true;
  }
  if (last_backward_ && ++bucket.ready == bucket.parameters.size()) start_ready_buckets();
}

void GradientAverager::start_ready_buckets() {
  while (next_bucket_ < buckets_.size() &&
         buckets_[next_bucket_].ready == buckets_[next_bucket_].parameters.size()) {
    start(buckets_[next_bucket_++]);
    ++started_in_backward_;
  }
}

void GradientAverager::start(Bucket& bucket) {
  for (size_t i : bucket.parameters) {
    if (!slots_[i].filled)  // no loss reached it on this rank: a zero gradient
      bucket.flat.narrow(0, slots_[i].offset, parameters_[i].numel()).zero_();
  }
  bucket.work = group_.start_sum(bucket.flat);
}

void GradientAverager::finish() {
  torch::NoGradGuard no_grad;
  const size_t in_backward = started_in_backward_;
  for (; next_bucket_ < buckets_.size(); ++next_bucket_)
    start(buckets_[next_bucket_]);
  const double scale = 1.0 / group_.world_size();
  const auto t0 = std::chrono::steady_clock::now();
  for (Bucket& bucket : buckets_) {
    group_.wait(bucket.work, "gradient all-reduce");
    bucket.work.reset();
    bucket.flat.mul_(scale);
    for (size_t i : bucket.parameters) {
      torch::Tensor& p = parameters_[i];
      torch::Tensor averaged = bucket.flat.narrow(0, slots_[i].offset, p.numel()).view_as(p);
      if (p.grad().defined()) {
        p.mutable_grad().copy_(averaged);
      } else {
        p.mutable_grad() = averaged.clone();
      }
      slots_[i].filled = false;
    }
    bucket.ready = 0;
  }
  waited_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  next_bucket_ = 0;
  started_in_backward_ = 0;
  last_backward_ = true;
  last_started_in_backward_ = in_backward;
}

}  // namespace ego3dpose::model
