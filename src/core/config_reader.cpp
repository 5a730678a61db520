#include <cstdint>
#include <fstream>
#include <sstream>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>

namespace ego3dpose {

std::string yaml_type_name(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
      return "null";
    case YAML::NodeType::Scalar:
      return "'" + node.Scalar() + "'";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a mapping";
    case YAML::NodeType::Undefined:
      break;
  }
  return "nothing";
}

namespace {

// Keys must be plain strings; a list or mapping used as a key is a config error, not a crash.
std::string key_text(const YAML::Node& key, const std::string& source) {
  if (!key.IsScalar()) {
    const YAML::Mark mark = key.Mark();
    throw ConfigError(source + (mark.is_null() ? "" : ":" + std::to_string(mark.line + 1)) +
                      ": a key must be a plain string, got " + yaml_type_name(key));
  }
  return key.Scalar();
}

}  // namespace

ConfigReader::ConfigReader(YAML::Node node, std::string path, std::shared_ptr<State> state)
    : node_(std::move(node)), path_(std::move(path)), state_(std::move(state)) {}

ConfigReader ConfigReader::from_file(const std::string& path) {
  std::string text;
  try {
    text = read_file(path);
  } catch (const std::runtime_error& e) {
    throw ConfigError(e.what());
  }
  return from_string(text, path);
}

ConfigReader ConfigReader::from_file(const std::string& path, const Overrides& overrides) {
  ConfigReader reader = from_file(path);
  reader.apply(overrides);
  return reader;
}

ConfigReader ConfigReader::from_string(const std::string& text, const std::string& source_name,
                                       const Overrides& overrides) {
  ConfigReader reader = from_string(text, source_name);
  reader.apply(overrides);
  return reader;
}

void ConfigReader::apply(const Overrides& overrides) {
  for (const auto& [key, value] : overrides) {
    YAML::Node parsed;
    try {
      parsed = YAML::Load(value);
    } catch (const YAML::Exception& e) {
      throw ConfigError("command line: " + key + "=" + value + ": not a YAML value: " + e.msg);
    }
    // Walk (creating) the mappings down to the key. yaml-cpp's operator[] on a non-const node
    // returns handles into the same tree, so assigning through them edits the root.
    std::vector<YAML::Node> nodes{node_};
    size_t start = 0;
    for (;;) {
      const size_t dot = key.find('.', start);
      const std::string part = key.substr(start, dot == std::string::npos ? dot : dot - start);
      if (part.empty()) throw ConfigError("command line: '" + key + "' is not a key path");
      if (nodes.back().IsDefined() && !nodes.back().IsMap() && !nodes.back().IsNull()) {
        throw ConfigError("command line: " + key + ": '" + part +
                          "' is inside a value that is not a mapping");
      }
      if (dot == std::string::npos) {
        nodes.back()[part] = parsed;
        break;
      }
      nodes.push_back(nodes.back()[part]);
      start = dot + 1;
    }
  }
  if (!overrides.empty()) state_->source += " (with command-line overrides)";
}

ConfigReader ConfigReader::from_string(const std::string& text, const std::string& source_name) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source_name + ":" + std::to_string(e.mark.line + 1) +
                      ": not valid YAML: " + e.msg);
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) {
    throw ConfigError(source_name + ": the top level must be a mapping of keys, got " +
                      yaml_type_name(root));
  }
  auto state = std::make_shared<State>();
  state->source = source_name;
  return ConfigReader(root, "", state);
}

std::string ConfigReader::full_key(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

std::string ConfigReader::location(const YAML::Node& node) const {
  const YAML::Mark mark = node.Mark();
  if (mark.is_null()) return state_->source;
  return state_->source + ":" + std::to_string(mark.line + 1);
}

YAML::Node ConfigReader::lookup(const std::string& key) {
  state_->used.insert(full_key(key));
  if (!node_.IsMap()) return YAML::Node();
  return node_[key];
}

bool ConfigReader::has(const std::string& key) const {
  return node_.IsMap() && node_[key] && !node_[key].IsNull();
}

std::vector<std::string> ConfigReader::keys() const {
  std::vector<std::string> out;
  if (!node_.IsMap()) return out;
  for (const auto& kv : node_)
    out.push_back(key_text(kv.first, state_->source));
  return out;
}

ConfigReader ConfigReader::child(const std::string& key) {
  YAML::Node value = lookup(key);
  if (!value || value.IsNull()) {
    return ConfigReader(YAML::Node(YAML::NodeType::Map), full_key(key), state_);
  }
  if (!value.IsMap()) fail(key, "must be a mapping of keys, got " + yaml_type_name(value));
  return ConfigReader(value, full_key(key), state_);
}

void ConfigReader::accept_all() {
  std::vector<std::string> below;
  collect_unknown(node_, path_, below);
  for (auto& k : below)
    state_->used.insert(k);
}

void ConfigReader::check(bool ok, const std::string& key, const std::string& problem) const {
  if (!ok) fail(key, problem);
}

void ConfigReader::fail(const std::string& key, const std::string& problem) const {
  YAML::Node value = node_.IsMap() ? node_[key] : YAML::Node();
  const std::string where = (value && !value.IsNull()) ? location(value) : location(node_);
  throw ConfigError(where + ": " + full_key(key) + " " + problem);
}

void ConfigReader::collect_unknown(const YAML::Node& node, const std::string& path,
                                   std::vector<std::string>& out) const {
  if (!node.IsMap()) return;
  for (const auto& kv : node) {
    const std::string name = key_text(kv.first, state_->source);
    const std::string key = path.empty() ? name : path + "." + name;
    out.push_back(key);
    collect_unknown(kv.second, key, out);
  }
}

std::vector<std::string> ConfigReader::unknown_keys() const {
  std::vector<std::string> all;
  collect_unknown(node_, path_, all);
  std::vector<std::string> out;
  for (const auto& key : all) {
    if (state_->used.count(key)) continue;
    // Keys below an unknown key are reported once, through that key.
    const auto dot = key.rfind('.');
    const std::string parent = dot == std::string::npos ? "" : key.substr(0, dot);
    if (parent.empty() || state_->used.count(parent)) out.push_back(key);
  }
  return out;
}

void ConfigReader::warn_unknown_keys() const {
  for (const auto& key : unknown_keys()) {
    log::get("config")->warn("{}: unknown key '{}' (ignored; check its spelling)", state_->source,
                             key);
  }
}

// --- conversions -----------------------------------------------------------------------------

namespace {

template <typename T>
const char* type_word();
template <>
const char* type_word<bool>() {
  return "true or false";
}
template <>
const char* type_word<int>() {
  return "an integer";
}
template <>
const char* type_word<int64_t>() {
  return "an integer";
}
template <>
const char* type_word<double>() {
  return "a number";
}
template <>
const char* type_word<float>() {
  return "a number";
}
template <>
const char* type_word<std::string>() {
  return "a string";
}

template <typename T>
bool scalar_as(const YAML::Node& value, T& out) {
  if (!value.IsScalar()) return false;
  try {
    out = value.as<T>();
    return true;
  } catch (const YAML::Exception&) {
    return false;
  }
}

}  // namespace

#define EGO3DPOSE_SCALAR_CONVERT(T)                                                              \
  template <>                                                                                    \
  void ConfigReader::convert<T>(const std::string& key, const YAML::Node& value, T& out) const { \
    if (!scalar_as(value, out)) {                                                                \
      fail(key, std::string("must be ") + type_word<T>() + ", got " + yaml_type_name(value));    \
    }                                                                                            \
  }
EGO3DPOSE_SCALAR_CONVERT(bool)
EGO3DPOSE_SCALAR_CONVERT(int)
EGO3DPOSE_SCALAR_CONVERT(int64_t)
EGO3DPOSE_SCALAR_CONVERT(double)
EGO3DPOSE_SCALAR_CONVERT(float)
EGO3DPOSE_SCALAR_CONVERT(std::string)
#undef EGO3DPOSE_SCALAR_CONVERT

template <>
void ConfigReader::convert<std::vector<double>>(const std::string& key, const YAML::Node& value,
                                                std::vector<double>& out) const {
  if (!value.IsSequence()) fail(key, "must be a list of numbers, got " + yaml_type_name(value));
  std::vector<double> result;
  for (size_t i = 0; i < value.size(); ++i) {
    double x = 0.0;
    if (!scalar_as(value[i], x)) {
      fail(key,
           "element " + std::to_string(i) + " must be a number, got " + yaml_type_name(value[i]));
    }
    result.push_back(x);
  }
  out = std::move(result);
}

template <>
void ConfigReader::convert<std::vector<std::string>>(const std::string& key,
                                                     const YAML::Node& value,
                                                     std::vector<std::string>& out) const {
  if (!value.IsSequence()) fail(key, "must be a list of strings, got " + yaml_type_name(value));
  std::vector<std::string> result;
  for (size_t i = 0; i < value.size(); ++i) {
    std::string x;
    if (!scalar_as(value[i], x)) {
      fail(key,
           "element " + std::to_string(i) + " must be a string, got " + yaml_type_name(value[i]));
    }
    result.push_back(x);
  }
  out = std::move(result);
}

template <>
void ConfigReader::convert<Float3>(const std::string& key, const YAML::Node& value,
                                   Float3& out) const {
  std::vector<double> v;
  convert(key, value, v);
  if (v.size() != 3) fail(key, "must have 3 elements, got " + std::to_string(v.size()));
  for (size_t i = 0; i < 3; ++i)
    out[i] = static_cast<float>(v[i]);
}

template <>
void ConfigReader::convert<StringMap>(const std::string& key, const YAML::Node& value,
                                      StringMap& out) const {
  if (!value.IsMap()) fail(key, "must be a mapping, got " + yaml_type_name(value));
  std::map<std::string, std::string> result;
  for (const auto& kv : value) {
    std::string v;
    if (!scalar_as(kv.second, v)) {
      fail(key, "entry '" + key_text(kv.first, state_->source) + "' must be a string");
    }
    const std::string name = key_text(kv.first, state_->source);
    result[name] = v;
    state_->used.insert(full_key(key) + "." + name);
  }
  out = std::move(result);
}

}  // namespace ego3dpose
