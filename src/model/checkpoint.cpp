// GCC 12 reports -Wnull-dereference false positives inside inlined c10::Dict and
// std::streambuf code here (system headers, but the inlining point is this file).
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>

namespace ego3dpose::model {

namespace {

std::string archive_bytes(torch::serialize::OutputArchive& archive) {
  std::ostringstream stream(std::ios::binary);
  archive.save_to(stream);
  return stream.str();
}

void load_archive(torch::serialize::InputArchive& archive, const std::string& bytes,
                  const std::string& what) {
  try {
    archive.load_from(bytes.data(), bytes.size());
  } catch (const c10::Error& e) {
    throw CheckpointError(what +
                          ": not a readable libtorch archive: " + e.what_without_backtrace());
  }
}

// Buffers added after checkpoints were first shipped, with the value that reproduces the older
// networks exactly; every other tensor must be present. Matched on the last name component so
// that the autoencoder loads the same with or without its parent module.
struct LateBuffer {
  const char* name;
  double identity;
};
constexpr LateBuffer kLateBuffers[] = {{kPoseMeanBuffer, 0.0}, {kPoseStdBuffer, 1.0}};

const LateBuffer* late_buffer(const std::string& key) {
  const size_t dot = key.rfind('.');
  const std::string last = dot == std::string::npos ? key : key.substr(dot + 1);
  for (const LateBuffer& b : kLateBuffers) {
    if (last == b.name) return &b;
  }
  return nullptr;
}

}  // namespace

std::string serialize_module(const torch::nn::Module& module) {
  torch::serialize::OutputArchive archive;
  for (const auto& p : module.named_parameters(true)) {
    archive.write(p.key(), p.value().contiguous(), /*is_buffer=*/false);
  }
  for (const auto& b : module.named_buffers(true)) {
    archive.write(b.key(), b.value().contiguous(), /*is_buffer=*/true);
  }
  return archive_bytes(archive);
}

void deserialize_module(torch::nn::Module& module, const std::string& bytes,
                        const std::string& what) {
  torch::serialize::InputArchive archive;
  load_archive(archive, bytes, what);
  torch::NoGradGuard no_grad;
  auto load_one = [&](const std::string& key, torch::Tensor& target, bool is_buffer) {
    torch::Tensor value;
    if (!archive.try_read(key, value, is_buffer)) {
      const LateBuffer* late = is_buffer ? late_buffer(key) : nullptr;
      if (late == nullptr) throw CheckpointError(what + ": missing tensor '" + key + "'");
      target.fill_(late->identity);
      return;
    }
    if (value.sizes() != target.sizes()) {
      std::ostringstream msg;
      msg << what << ": tensor '" << key << "' has shape " << value.sizes()
          << ", the model expects " << target.sizes();
      throw CheckpointError(msg.str());
    }
    target.copy_(value.to(target.device(), target.scalar_type()));
  };
  for (auto& p : module.named_parameters(true))
    load_one(p.key(), p.value(), false);
  for (auto& b : module.named_buffers(true))
    load_one(b.key(), b.value(), true);
}

std::string serialize_optimizer(const torch::optim::Optimizer& optimizer) {
  torch::serialize::OutputArchive archive;
  optimizer.save(archive);
  return archive_bytes(archive);
}

void deserialize_optimizer(torch::optim::Optimizer& optimizer, const std::string& bytes,
                           const std::string& what) {
  torch::serialize::InputArchive archive;
  load_archive(archive, bytes, what);
  try {
    optimizer.load(archive);
  } catch (const c10::Error& e) {
    throw CheckpointError(
        what + ": optimiser state does not fit this optimiser: " + e.what_without_backtrace());
  }
}

void save_model(const std::string& path, const CheckpointInfo& info, Ego3DPoseNet& net) {
  CheckpointInfo i = info;
  i.model = net->config;
  write_checkpoint(path, i, {{"model", serialize_module(*net)}});
}

Ego3DPoseNet load_model(const std::string& path, CheckpointInfo* info,
                        std::map<std::string, std::string>* sections) {
  CheckpointFile file = read_checkpoint(path);
  auto it = file.sections.find("model");
  if (it == file.sections.end()) throw CheckpointError(path + ": checkpoint has no model weights");
  Ego3DPoseNet net(file.info.model);
  deserialize_module(*net, it->second, path);
  if (info != nullptr) *info = file.info;
  if (sections != nullptr) {
    file.sections.erase("model");
    *sections = std::move(file.sections);
  }
  return net;
}

void copy_heatmap_networks(Ego3DPoseNet& net, const std::string& path) {
  CheckpointInfo base_info;
  Ego3DPoseNet base = load_model(path, &base_info);
  // The heatmap networks are the children named heatmap_* (heatmap_j, heatmap_p, heatmap_shared,
  // EgoGlass's heatmap_left and heatmap_right).
  const auto base_children = base->named_children();
  for (const auto& child : net->named_children()) {
    if (child.key().rfind("heatmap_", 0) != 0) continue;
    const auto* src = base_children.find(child.key());
    if (src == nullptr) {
      throw CheckpointError(path + ": its stage 1 (preset " + base_info.model.preset +
                            ", variant " + to_string(base_info.model.variant) + ") lacks the " +
                            child.key() + " network the model needs");
    }
    deserialize_module(*child.value(), serialize_module(**src), path);
  }
}

int load_torchvision_resnet18(ResNet18Encoder& encoder, const std::string& path) {
  if (encoder->options.width != 64) {
    throw CheckpointError(path +
                          ": torchvision ResNet-18 weights need trunk width 64, the model "
                          "has " +
                          std::to_string(encoder->options.width));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CheckpointError(path + ": cannot open weight file: " + std::strerror(errno));
  const std::vector<char> data((std::istreambuf_iterator<char>(in)),
                               std::istreambuf_iterator<char>());
  c10::IValue value;
  try {
    value = torch::pickle_load(data);
  } catch (const c10::Error& e) {
    throw CheckpointError(path + ": not a torch.save'd file: " + e.what_without_backtrace());
  }
  if (!value.isGenericDict()) {
    throw CheckpointError(path + ": expected a dict of tensors (torch.save of a plain dict)");
  }
  std::map<std::string, torch::Tensor> weights;
  for (const auto& kv : value.toGenericDict()) {
    if (!kv.key().isString() || !kv.value().isTensor()) {
      throw CheckpointError(path + ": expected a dict of name → tensor");
    }
    weights[kv.key().toStringRef()] = kv.value().toTensor();
  }
  torch::NoGradGuard no_grad;
  int loaded = 0;
  auto load_one = [&](const std::string& key, torch::Tensor& target, bool optional) {
    auto it = weights.find(key);
    if (it == weights.end()) {
      if (optional) return;
      throw CheckpointError(path + ": missing tensor '" + key + "'");
    }
    if (it->second.sizes() != target.sizes()) {
      std::ostringstream msg;
      msg << path << ": tensor '" << key << "' has shape " << it->second.sizes()
          << ", ResNet-18 expects " << target.sizes();
      throw CheckpointError(msg.str());
    }
    target.copy_(it->second.to(target.device(), target.scalar_type()));
    ++loaded;
  };
  for (auto& p : encoder->named_parameters(true))
    load_one(p.key(), p.value(), false);
  for (auto& b : encoder->named_buffers(true)) {
    // Old torchvision files predate num_batches_tracked.
    const bool optional = b.key().find("num_batches_tracked") != std::string::npos;
    load_one(b.key(), b.value(), optional);
  }
  return loaded;
}

void save_tensor_dict(const std::map<std::string, torch::Tensor>& tensors,
                      const std::string& path) {
  c10::Dict<std::string, torch::Tensor> dict;
  for (const auto& [name, tensor] : tensors)
    dict.insert(name, tensor.detach().contiguous());
  const std::vector<char> bytes = torch::pickle_save(c10::IValue(dict));
  write_file_atomically(path, std::string(bytes.begin(), bytes.end()));
}

void save_torchvision_format(const ResNet18Encoder& encoder, const std::string& path) {
  std::map<std::string, torch::Tensor> tensors;
  for (const auto& p : encoder->named_parameters(true))
    tensors[p.key()] = p.value();
  for (const auto& b : encoder->named_buffers(true))
    tensors[b.key()] = b.value();
  save_tensor_dict(tensors, path);
}

}  // namespace ego3dpose::model
