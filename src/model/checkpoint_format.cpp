#include <array>
#include <cstring>
#include <ctime>

#include <nlohmann/json.hpp>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/model/checkpoint_format.hpp>

#ifndef EGO3DPOSE_SOURCE_REVISION
#define EGO3DPOSE_SOURCE_REVISION "unknown"
#endif

namespace ego3dpose::model {

namespace {

using nlohmann::json;

constexpr std::array<char, 16> kMagic = {'E', 'G', 'O', '3', 'D', 'P', 'O',  'S',
                                         'E', '-', 'C', 'K', 'P', 'T', '\n', '\0'};
constexpr size_t kFixedHeader = kMagic.size() + sizeof(uint32_t) + sizeof(uint64_t);
// Metadata larger than this is not ours (protects against a huge allocation on a foreign file).
constexpr uint64_t kMaxMetadataBytes = 64ULL << 20;

uint64_t fnv1a64(const char* data, size_t size) {
  uint64_t h = 1469598103934665603ULL;
  for (size_t i = 0; i < size; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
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

// Field readers that check the JSON type first: nlohmann's get<int64_t>() of a float such as
// 3e19 is undefined behaviour (found by fuzzing the frame JSON reader).
const json& field(const json& object, const char* key, const std::string& what) {
  if (!object.is_object()) throw CheckpointError(what + ": checkpoint metadata is not an object");
  const auto it = object.find(key);
  if (it == object.end()) {
    throw CheckpointError(what + ": checkpoint metadata lacks the field '" + key + "'");
  }
  return *it;
}

std::string string_field(const json& object, const char* key, const std::string& what) {
  const json& v = field(object, key, what);
  if (!v.is_string())
    throw CheckpointError(what + ": checkpoint field '" + key + "' is not a string");
  return v.get<std::string>();
}

int64_t int_field(const json& object, const char* key, const std::string& what) {
  const json& v = field(object, key, what);
  if (!v.is_number_integer() || (v.is_number_unsigned() && v.get<uint64_t>() > INT64_MAX)) {
    throw CheckpointError(what + ": checkpoint field '" + key + "' is not a 64-bit integer");
  }
  return v.get<int64_t>();
}

uint64_t unsigned_field(const json& object, const char* key, const std::string& what) {
  const json& v = field(object, key, what);
  if (!v.is_number_unsigned()) {
    throw CheckpointError(what + ": checkpoint field '" + key + "' is not an unsigned integer");
  }
  return v.get<uint64_t>();
}

}  // namespace

std::string build_source_revision() {
  return EGO3DPOSE_SOURCE_REVISION;
}

namespace {

// Magic, version, metadata length and metadata: everything before the sections.
std::string encode_header(const CheckpointInfo& info,
                          const std::map<std::string, std::string>& sections) {
  json meta;
  meta["format"] = "ego3dpose-checkpoint";
  meta["model"] = json::parse(info.model.to_json());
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
  json list = json::array();
  for (const auto& [name, bytes] : sections) {
    list.push_back({{"name", name},
                    {"bytes", bytes.size()},
                    {"fnv1a64", fnv1a64(bytes.data(), bytes.size())}});
  }
  meta["sections"] = list;
  const std::string meta_text = meta.dump(2);

  std::string out(kMagic.data(), kMagic.size());
  put<uint32_t>(out, kCheckpointVersion);
  put<uint64_t>(out, meta_text.size());
  out += meta_text;
  return out;
}

// The metadata's fields and the sections that follow it at `offset`.
CheckpointFile checkpoint_from_metadata(const json& meta, const std::string& data, size_t offset,
                                        const std::string& what) {
  CheckpointFile file;
  CheckpointInfo& info = file.info;
  try {
    ConfigReader reader =
        ConfigReader::from_string(field(meta, "model", what).dump(), what + " (model config)");
    info.model.load(reader);
    info.model.validate();
  } catch (const ConfigError& e) {
    throw CheckpointError(what + ": bad model config in checkpoint: " + e.what());
  } catch (const std::invalid_argument& e) {
    throw CheckpointError(what + ": bad model config in checkpoint: " + e.what());
  }
  info.stage = string_field(meta, "stage", what);
  info.epoch = int_field(meta, "epoch", what);
  info.step = int_field(meta, "step", what);
  info.source_revision = string_field(meta, "source_revision", what);
  info.created_utc = string_field(meta, "created_utc", what);
  if (meta.contains("training_config")) {
    info.training_config = string_field(meta, "training_config", what);
  }
  const json& sections = field(meta, "sections", what);
  if (!sections.is_array()) throw CheckpointError(what + ": checkpoint 'sections' is not a list");
  for (const json& s : sections) {
    const std::string name = string_field(s, "name", what);
    const uint64_t bytes = unsigned_field(s, "bytes", what);
    if (bytes > data.size() - offset) {
      throw CheckpointError(what + ": truncated checkpoint: section '" + name + "' needs " +
                            std::to_string(bytes) + " bytes at offset " + std::to_string(offset) +
                            ", the file has " + std::to_string(data.size()) + " bytes");
    }
    if (fnv1a64(data.data() + offset, bytes) != unsigned_field(s, "fnv1a64", what)) {
      throw CheckpointError(what + ": checkpoint section '" + name +
                            "' is corrupt (checksum mismatch)");
    }
    if (!file.sections.emplace(name, data.substr(offset, bytes)).second) {
      throw CheckpointError(what + ": checkpoint has two sections named '" + name + "'");
    }
    offset += bytes;
  }
  if (offset != data.size()) {
    throw CheckpointError(what + ": checkpoint has " + std::to_string(data.size() - offset) +
                          " unexpected trailing bytes");
  }
  return file;
}

}  // namespace

std::string encode_checkpoint(const CheckpointInfo& info,
                              const std::map<std::string, std::string>& sections) {
  std::string out = encode_header(info, sections);
  for (const auto& kv : sections)
    out += kv.second;
  return out;
}

CheckpointFile parse_checkpoint(const std::string& data, const std::string& what) {
  if (data.size() < kMagic.size() || std::memcmp(data.data(), kMagic.data(), kMagic.size()) != 0) {
    throw CheckpointError(what + ": not an ego3dpose checkpoint (no EGO3DPOSE-CKPT header)");
  }
  if (data.size() < kFixedHeader) throw CheckpointError(what + ": truncated checkpoint header");
  const auto version = get_at<uint32_t>(data, kMagic.size());
  if (version != kCheckpointVersion) {
    throw CheckpointError(what + ": checkpoint format version " + std::to_string(version) +
                          " is not supported (this build reads version " +
                          std::to_string(kCheckpointVersion) + ")");
  }
  const auto meta_len = get_at<uint64_t>(data, kMagic.size() + sizeof(uint32_t));
  if (meta_len > kMaxMetadataBytes || meta_len > data.size() - kFixedHeader) {
    throw CheckpointError(what + ": truncated checkpoint (metadata of " + std::to_string(meta_len) +
                          " bytes, file has " + std::to_string(data.size()) + ")");
  }
  json meta;
  try {
    meta = json::parse(data.begin() + kFixedHeader,
                       data.begin() + static_cast<std::ptrdiff_t>(kFixedHeader + meta_len));
  } catch (const json::exception& e) {
    throw CheckpointError(what + ": corrupt checkpoint metadata: " + e.what());
  }
  try {
    return checkpoint_from_metadata(meta, data, kFixedHeader + meta_len, what);
  } catch (const json::exception& e) {
    throw CheckpointError(what + ": malformed checkpoint metadata: " + e.what());
  }
}

void write_checkpoint(const std::string& path, const CheckpointInfo& info,
                      const std::map<std::string, std::string>& sections) {
  // Streamed, not encode_checkpoint's one string: the paper model's weights alone are 700 MB.
  const std::string header = encode_header(info, sections);
  write_file_atomically(path, [&](std::ostream& out) {
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    for (const auto& kv : sections) {
      out.write(kv.second.data(), static_cast<std::streamsize>(kv.second.size()));
    }
  });
}

CheckpointFile read_checkpoint(const std::string& path) {
  std::string data;
  try {
    data = read_file(path);
  } catch (const std::exception& e) {
    throw CheckpointError(e.what());  // "<path>: cannot open: <reason>"
  }
  return parse_checkpoint(data, path);
}

}  // namespace ego3dpose::model
