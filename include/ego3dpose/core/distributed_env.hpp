#pragma once
// Where one process of a data-parallel run stands: its rank among all workers, the world's size,
// its rank on its own machine, and the rendezvous address. Read from the environment the way
// torchrun and SLURM set it, so the same binary runs under either:
//   torchrun / `ego3dpose train --nproc N`: RANK, WORLD_SIZE, LOCAL_RANK, LOCAL_WORLD_SIZE,
//                                           MASTER_ADDR, MASTER_PORT;
//   srun:                                   SLURM_PROCID, SLURM_NTASKS, SLURM_LOCALID,
//                                           SLURM_NTASKS_PER_NODE (MASTER_ADDR/PORT still
//                                           given by the job script).
// The torchrun names win where both are set. No variable at all: one process (world size 1).
//
// Torch-free, so the launcher and its tests build without libtorch.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace ego3dpose {

struct DistributedEnv {
  int rank = 0;
  int world_size = 1;
  int local_rank = 0;
  int local_world_size = 1;
  std::string master_addr = "127.0.0.1";
  uint16_t master_port = 29500;

  bool distributed() const { return world_size > 1; }
  bool is_rank0() const { return rank == 0; }

  // Lookup returns a variable's value, or nullopt when it is unset. Throws
  // std::invalid_argument naming the variable and its value when one is malformed or the set
  // is inconsistent (a rank outside the world, a world without a rendezvous port...).
  static DistributedEnv from(const std::function<std::optional<std::string>(const char*)>& lookup);
  static DistributedEnv from_process_environment();

  // The variables a launcher sets for this worker (the torchrun names).
  std::vector<std::pair<std::string, std::string>> variables() const;
};

// DistributedSampler semantics for one global batch: the samples of `global_batch` that `rank`
// of `world_size` reads, the rank's contiguous share (global_batch.size() must divide by
// world_size, or std::invalid_argument). The ranks' shares are disjoint and together are the
// global batch, in order, so N processes see exactly the samples one process would, and a run
// resumed at another world size continues the same sequence of global batches.
std::vector<size_t> rank_share(const std::vector<size_t>& global_batch, int rank, int world_size);

// The device a worker trains on, for a requested "cpu", "cuda" or "cuda:N" (train.device,
// `train --device`) when `cuda_devices` GPUs are visible:
// - "cpu" stays "cpu";
// - "cuda" is "cuda:LOCAL_RANK": one GPU per local worker (a single process takes cuda:0);
// - "cuda:N" is that GPU, for a single process or one worker per machine (several local
//   workers on one GPU would share it, so that is refused).
// Throws std::invalid_argument saying why (no GPU visible, fewer GPUs than local workers...).
std::string training_device(const std::string& requested, const DistributedEnv& env,
                            int cuda_devices);

// The c10d group for a requested "auto", "gloo" or "nccl" (train.distributed_backend) on a
// device: auto is NCCL on GPUs when this libtorch has it, else Gloo (which also all-reduces CUDA
// tensors, through host memory). Throws std::invalid_argument when NCCL is asked for and cannot
// be had (no NCCL in this libtorch, or a CPU device) or the name is unknown.
std::string collective_backend(const std::string& requested, bool device_is_cuda,
                               bool nccl_available);

}  // namespace ego3dpose
