// GCC 12 reports -Wnull-dereference false positives inside inlined nlohmann::json, c10::Dict and
// std::streambuf code here (system headers, but the inlining point is this file).
#pragma GCC diagnostic ignored "-Wnull-dereference"

#include <array>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iterator>
#include <sstream>

#include <nlohmann/json.hpp>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>

#ifndef EGO3DPOSE_SOURCE_REVISION
#define EGO3DPOSE_SOURCE_REVISION "unknown"
#endif

namespace ego3dpose::model {

namespace {

constexpr std::array<char, 16> kMagic = {'E', 'G', 'O', '3', 'D', 'P', 'O',  'S',
                                         'E', '-', 'C', 'K', 'P', 'T', '\n', '\0'};
// Metadata larger than this is not ours (protects against a huge allocation on a foreign file).
constexpr uint64_t kMaxMetadataBytes = 64ULL << 20;

uint64_t fnv1a64(const std::string& data) {
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : data) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}

template <typename T>
void put(std::string& out, T value) {
  char buf[sizeof(T)];
  std::memcpy(buf, &value, sizeof(T));  // x86-64 and aarch64 are little-endian
  out.append(buf, sizeof(T));
}

template <typename T>
T get_at(const std::string& data, size_t offset) {
  T value;
  std::memcpy(&value, data.data() + offset, sizeof(T));
  return value;
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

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

}  // namespace

std::string build_source_revision() {
  return EGO3DPOSE_SOURCE_REVISION;
}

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
      throw CheckpointError(what + ": missing tensor '" + key + "'");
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

void write_checkpoint(const std::string& path, const CheckpointInfo& info,
                      const std::map<std::string, std::string>& sections) {
  nlohmann::json meta;
  meta["format"] = "ego3dpose-checkpoint";
  meta["model"] = nlohmann::json::parse(info.model.to_json());
  meta["preset"] = info.model.preset;
  meta["variant"] = to_string(info.model.variant);
  meta["joint_set"] = info.model.joint_set;
  meta["stage"] = info.stage;
  meta["epoch"] = info.epoch;
  meta["step"] = info.step;
  meta["source_revision"] =
      info.source_revision.empty() ? build_source_revision() : info.source_revision;
  meta["created_utc"] = info.created_utc.empty() ? utc_now() : info.created_utc;
  meta["training_config"] = info.training_config;
  nlohmann::json list = nlohmann::json::array();
  for (const auto& [name, bytes] : sections) {
    list.push_back({{"name", name}, {"bytes", bytes.size()}, {"fnv1a64", fnv1a64(bytes)}});
  }
  meta["sections"] = list;
  const std::string meta_text = meta.dump(2);

  std::string header(kMagic.data(), kMagic.size());
  put<uint32_t>(header, kCheckpointVersion);
  put<uint64_t>(header, meta_text.size());
  header += meta_text;
  write_file_atomically(path, [&](std::ostream& out) {
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    for (const auto& kv : sections) {
      out.write(kv.second.data(), static_cast<std::streamsize>(kv.second.size()));
    }
  });
}

CheckpointFile read_checkpoint(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CheckpointError(path + ": cannot open checkpoint: " + std::strerror(errno));
  const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t fixed = kMagic.size() + sizeof(uint32_t) + sizeof(uint64_t);
  if (data.size() < kMagic.size() || std::memcmp(data.data(), kMagic.data(), kMagic.size()) != 0) {
    throw CheckpointError(path + ": not an ego3dpose checkpoint (no EGO3DPOSE-CKPT header)");
  }
  if (data.size() < fixed) throw CheckpointError(path + ": truncated checkpoint header");
  const auto version = get_at<uint32_t>(data, kMagic.size());
  if (version != kCheckpointVersion) {
    throw CheckpointError(path + ": checkpoint format version " + std::to_string(version) +
                          " is not supported (this build reads version " +
                          std::to_string(kCheckpointVersion) + ")");
  }
  const auto meta_len = get_at<uint64_t>(data, kMagic.size() + sizeof(uint32_t));
  if (meta_len > kMaxMetadataBytes || fixed + meta_len > data.size()) {
    throw CheckpointError(path + ": truncated checkpoint (metadata of " + std::to_string(meta_len) +
                          " bytes, file has " + std::to_string(data.size()) + ")");
  }
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(data.substr(fixed, meta_len));
  } catch (const nlohmann::json::exception& e) {
    throw CheckpointError(path + ": corrupt checkpoint metadata: " + e.what());
  }
  CheckpointFile file;
  try {
    CheckpointInfo& info = file.info;
    ConfigReader reader =
        ConfigReader::from_string(meta.at("model").dump(), path + " (model config)");
    info.model.load(reader);
    info.stage = meta.at("stage").get<std::string>();
    info.epoch = meta.at("epoch").get<int64_t>();
    info.step = meta.at("step").get<int64_t>();
    info.source_revision = meta.at("source_revision").get<std::string>();
    info.created_utc = meta.at("created_utc").get<std::string>();
    info.training_config = meta.value("training_config", std::string());
    size_t offset = fixed + meta_len;
    for (const auto& s : meta.at("sections")) {
      const auto name = s.at("name").get<std::string>();
      const auto bytes = s.at("bytes").get<uint64_t>();
      if (offset + bytes > data.size()) {
        throw CheckpointError(path + ": truncated checkpoint: section '" + name + "' needs " +
                              std::to_string(bytes) + " bytes at offset " + std::to_string(offset) +
                              ", the file has " + std::to_string(data.size()) + " bytes");
      }
      std::string body = data.substr(offset, bytes);
      if (fnv1a64(body) != s.at("fnv1a64").get<uint64_t>()) {
        throw CheckpointError(path + ": checkpoint section '" + name +
                              "' is corrupt (checksum mismatch)");
      }
      file.sections[name] = std::move(body);
      offset += bytes;
    }
    if (offset != data.size()) {
      throw CheckpointError(path + ": checkpoint has " + std::to_string(data.size() - offset) +
                            " unexpected trailing bytes");
    }
  } catch (const nlohmann::json::exception& e) {
    throw CheckpointError(path + ": checkpoint metadata lacks a field: " + e.what());
  } catch (const ConfigError& e) {
    throw CheckpointError(path + ": bad model config in checkpoint: " + e.what());
  }
  return file;
}

void save_model(const std::string& path, const CheckpointInfo& info, Ego3DPoseNet& net) {
  CheckpointInfo i = info;
  i.model = net->config;
  write_checkpoint(path, i, {{"model", serialize_module(*net)}});
}

Ego3DPoseNet load_model(const std::string& path, CheckpointInfo* info) {
  CheckpointFile file = read_checkpoint(path);
  auto it = file.sections.find("model");
  if (it == file.sections.end()) throw CheckpointError(path + ": checkpoint has no model weights");
  Ego3DPoseNet net(file.info.model);
  deserialize_module(*net, it->second, path);
  if (info != nullptr) *info = file.info;
  return net;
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
