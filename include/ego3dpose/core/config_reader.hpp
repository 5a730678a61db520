#pragma once
// Typed config loading from YAML with messages that name the file, the key path and the line.
//
// Usage: a section's `load(ConfigReader&)` reads its keys with `get` (optional, keeps the
// default) or `require`; `child("name")` descends; unknown keys are collected and warned about
// once the whole file has been read (`warn_unknown_keys`).
//
// Thread contract: thread-bound; a reader and its children are used by one thread at a time.

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace ego3dpose {

// A bad config or rig file; the message is complete and ready to show a user.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ConfigReader {
 public:
  // Parses the file; throws ConfigError for a missing file or a YAML syntax error.
  static ConfigReader from_file(const std::string& path);
  // The same with "a.b.c" = YAML value overrides applied on top (command-line options); a bad
  // override key or value is a ConfigError naming it.
  using Overrides = std::vector<std::pair<std::string, std::string>>;
  static ConfigReader from_file(const std::string& path, const Overrides& overrides);
  static ConfigReader from_string(const std::string& text, const std::string& source_name);
  static ConfigReader from_string(const std::string& text, const std::string& source_name,
                                  const Overrides& overrides);

  // Optional key: leaves `out` (the default) unchanged when absent or null.
  template <typename T>
  void get(const std::string& key, T& out);
  // Required key.
  template <typename T>
  void require(const std::string& key, T& out);
  // A nested mapping (an empty one when absent).
  ConfigReader child(const std::string& key);
  bool has(const std::string& key) const;
  // The raw YAML value of a key (marked as known), for shapes the typed getters do not cover.
  YAML::Node raw(const std::string& key) { return lookup(key); }
  // The keys of this mapping, in file order.
  std::vector<std::string> keys() const;
  // Marks every key below this node as known (for free-form sections such as per-module levels).
  void accept_all();

  // Checks a condition on a value already read; throws ConfigError naming the key if false.
  void check(bool ok, const std::string& key, const std::string& problem) const;
  [[noreturn]] void fail(const std::string& key, const std::string& problem) const;

  // Keys present in the file that no `get`/`require`/`child` asked for ("a.b.c" paths).
  std::vector<std::string> unknown_keys() const;
  // Logs each unknown key as a warning on the "config" logger.
  void warn_unknown_keys() const;

  const std::string& source() const { return state_->source; }
  const std::string& path() const { return path_; }
  const YAML::Node& node() const { return node_; }

 private:
  struct State {
    std::string source;
    std::set<std::string> used;  // full key paths
  };
  ConfigReader(YAML::Node node, std::string path, std::shared_ptr<State> state);
  void apply(const Overrides& overrides);  // at the root, before any key is read
  std::string full_key(const std::string& key) const;
  std::string location(const YAML::Node& node) const;
  YAML::Node lookup(const std::string& key);
  template <typename T>
  void convert(const std::string& key, const YAML::Node& value, T& out) const;
  void collect_unknown(const YAML::Node& node, const std::string& path,
                       std::vector<std::string>& out) const;

  YAML::Node node_;
  std::string path_;  // key path of this node ("" at the root)
  std::shared_ptr<State> state_;
};

// Names of the YAML types, for messages.
std::string yaml_type_name(const YAML::Node& node);

using Float3 = std::array<float, 3>;
using StringMap = std::map<std::string, std::string>;

// Conversions the reader supports (defined in config_reader.cpp).
#define EGO3DPOSE_DECLARE_CONVERT(T) \
  template <>                        \
  void ConfigReader::convert<T>(const std::string& key, const YAML::Node& value, T& out) const;
EGO3DPOSE_DECLARE_CONVERT(bool)
EGO3DPOSE_DECLARE_CONVERT(int)
EGO3DPOSE_DECLARE_CONVERT(int64_t)
EGO3DPOSE_DECLARE_CONVERT(double)
EGO3DPOSE_DECLARE_CONVERT(float)
EGO3DPOSE_DECLARE_CONVERT(std::string)
EGO3DPOSE_DECLARE_CONVERT(std::vector<double>)
EGO3DPOSE_DECLARE_CONVERT(std::vector<std::string>)
EGO3DPOSE_DECLARE_CONVERT(Float3)
EGO3DPOSE_DECLARE_CONVERT(StringMap)
#undef EGO3DPOSE_DECLARE_CONVERT

template <typename T>
void ConfigReader::get(const std::string& key, T& out) {
  YAML::Node value = lookup(key);
  if (!value || value.IsNull()) return;
  convert(key, value, out);
}

template <typename T>
void ConfigReader::require(const std::string& key, T& out) {
  YAML::Node value = lookup(key);
  if (!value || value.IsNull()) fail(key, "is required but missing");
  convert(key, value, out);
}

}  // namespace ego3dpose
