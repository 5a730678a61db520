#include <charconv>
#include <cstdlib>
#include <stdexcept>

#include <fmt/format.h>

#include <ego3dpose/core/distributed_env.hpp>

namespace ego3dpose {

namespace {

using Lookup = std::function<std::optional<std::string>(const char*)>;

// The first of `names` that is set, parsed as an integer in [min, max]; nullopt when none is.
std::optional<long> integer_variable(const Lookup& lookup, std::initializer_list<const char*> names,
                                     long min, long max) {
  for (const char* name : names) {
    const std::optional<std::string> value = lookup(name);
    if (!value) continue;
    long parsed = 0;
    const char* end = value->data() + value->size();
    const auto [ptr, ec] = std::from_chars(value->data(), end, parsed);
    if (ec != std::errc() || ptr != end || value->empty()) {
      throw std::invalid_argument(
          fmt::format("environment variable {}='{}' is not an integer", name, *value));
    }
    if (parsed < min || parsed > max) {
      throw std::invalid_argument(
          fmt::format("environment variable {}={} is outside [{}, {}]", name, parsed, min, max));
    }
    return parsed;
  }
  return std::nullopt;
}

}  // namespace

DistributedEnv DistributedEnv::from(const Lookup& lookup) {
  constexpr long kMaxWorkers = 1 << 20;
  DistributedEnv env;
  const auto world = integer_variable(lookup, {"WORLD_SIZE", "SLURM_NTASKS"}, 1, kMaxWorkers);
  const auto rank = integer_variable(lookup, {"RANK", "SLURM_PROCID"}, 0, kMaxWorkers);
  if (!world && !rank) return env;
  if (!world || !rank) {
    throw std::invalid_argument(
        fmt::format("environment: {} is set but {} is not (a data-parallel worker needs both)",
                    world ? "WORLD_SIZE" : "RANK", world ? "RANK" : "WORLD_SIZE"));
  }
  env.world_size = static_cast<int>(*world);
  env.rank = static_cast<int>(*rank);
  if (env.rank >= env.world_size) {
    throw std::invalid_argument(
        fmt::format("environment: RANK={} is not below WORLD_SIZE={}", env.rank, env.world_size));
  }
  const auto local_world =
      integer_variable(lookup, {"LOCAL_WORLD_SIZE", "SLURM_NTASKS_PER_NODE"}, 1, env.world_size);
  env.local_world_size = static_cast<int>(local_world.value_or(env.world_size));
  const auto local_rank =
      integer_variable(lookup, {"LOCAL_RANK", "SLURM_LOCALID"}, 0, env.local_world_size - 1);
  env.local_rank = static_cast<int>(local_rank.value_or(
      env.local_world_size == env.world_size ? env.rank : env.rank % env.local_world_size));
  if (const auto addr = lookup("MASTER_ADDR")) {
    if (addr->empty()) throw std::invalid_argument("environment variable MASTER_ADDR is empty");
    env.master_addr = *addr;
  }
  const auto port = integer_variable(lookup, {"MASTER_PORT"}, 1, 65535);
  if (env.distributed() && !port) {
    throw std::invalid_argument(fmt::format(
        "environment: WORLD_SIZE={} but MASTER_PORT is not set (the rendezvous port of rank 0)",
        env.world_size));
  }
  if (port) env.master_port = static_cast<uint16_t>(*port);
  return env;
}

DistributedEnv DistributedEnv::from_process_environment() {
  return from([](const char* name) -> std::optional<std::string> {
    const char* value = std::getenv(name);
    if (value == nullptr) return std::nullopt;
    return std::string(value);
  });
}

std::vector<std::pair<std::string, std::string>> DistributedEnv::variables() const {
  return {{"RANK", std::to_string(rank)},
          {"WORLD_SIZE", std::to_string(world_size)},
          {"LOCAL_RANK", std::to_string(local_rank)},
          {"LOCAL_WORLD_SIZE", std::to_string(local_world_size)},
          {"MASTER_ADDR", master_addr},
          {"MASTER_PORT", std::to_string(master_port)}};
}

std::vector<size_t> rank_share(const std::vector<size_t>& global_batch, int rank, int world_size) {
  if (world_size < 1 || rank < 0 || rank >= world_size) {
    throw std::invalid_argument(
        fmt::format("rank_share: rank {} of world size {}", rank, world_size));
  }
  const auto world = static_cast<size_t>(world_size);
  if (global_batch.size() % world != 0) {
    throw std::invalid_argument(
        fmt::format("a global batch of {} samples does not split evenly over {} processes: make "
                    "train.batch_size a multiple of the world size",
                    global_batch.size(), world_size));
  }
  const size_t share = global_batch.size() / world;
  const auto first =
      global_batch.begin() + static_cast<std::ptrdiff_t>(share * static_cast<size_t>(rank));
  return {first, first + static_cast<std::ptrdiff_t>(share)};
}

std::string training_device(const std::string& requested, const DistributedEnv& env,
                            int cuda_devices) {
  if (requested == "cpu") return requested;
  const auto not_a_device = [&] {
    return std::invalid_argument(
        fmt::format("'{}' is not a device: use cpu, cuda or cuda:N", requested));
  };
  std::optional<int> index;  // unset for "cuda": the local rank's
  if (requested.rfind("cuda:", 0) == 0) {
    const char* begin = requested.data() + 5;
    const char* end = requested.data() + requested.size();
    int parsed = -1;
    const auto [ptr, ec] = std::from_chars(begin, end, parsed);
    if (ec != std::errc() || ptr != end || begin == end || parsed < 0) throw not_a_device();
    index = parsed;
  } else if (requested != "cuda") {
    throw not_a_device();
  }
  if (cuda_devices <= 0) {
    throw std::invalid_argument(
        fmt::format("{}: no CUDA device is visible (this libtorch is built without CUDA, or "
                    "CUDA_VISIBLE_DEVICES hides them all); use cpu",
                    requested));
  }
  if (!index) {
    if (env.local_rank >= cuda_devices) {
      throw std::invalid_argument(fmt::format(
          "cuda: local worker {} of {} needs its own GPU and {} {} visible: start at most {} "
          "workers on this machine",
          env.local_rank, env.local_world_size, cuda_devices, cuda_devices == 1 ? "is" : "are",
          cuda_devices));
    }
    return fmt::format("cuda:{}", env.local_rank);
  }
  if (*index >= cuda_devices) {
    throw std::invalid_argument(fmt::format("{}: only {} CUDA device{} visible (cuda:0..cuda:{})",
                                            requested, cuda_devices,
                                            cuda_devices == 1 ? " is" : "s are", cuda_devices - 1));
  }
  if (env.local_world_size > 1) {
    throw std::invalid_argument(fmt::format(
        "{} would put all {} workers of this machine on one GPU: use cuda (one GPU per local "
        "worker, cuda:LOCAL_RANK)",
        requested, env.local_world_size));
  }
  return requested;
}

std::string collective_backend(const std::string& requested, bool device_is_cuda,
                               bool nccl_available) {
  if (requested == "gloo") return requested;
  if (requested == "auto") return device_is_cuda && nccl_available ? "nccl" : "gloo";
  if (requested != "nccl") {
    throw std::invalid_argument(
        fmt::format("'{}' is not a c10d group: use auto, gloo or nccl", requested));
  }
  if (!nccl_available) {
    throw std::invalid_argument(
        "nccl: this libtorch has no NCCL group (it is built without CUDA); use gloo or auto");
  }
  if (!device_is_cuda) {
    throw std::invalid_argument("nccl all-reduces GPU tensors only: set train.device to cuda");
  }
  return requested;
}

}  // namespace ego3dpose
