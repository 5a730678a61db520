// Fuzz target: the daemon's config file (config/ego3dpose.yaml) and synth configs.
//
// Input: YAML text. When it starts with "#!", that first line holds command-line overrides
// ("a.b=value;c=value", as `--set` passes them) applied on top of the rest.
// Expected outcome for bad input: ConfigError. Anything else escaping, a crash, UB or a leak is
// a bug. A config that loads must also survive the daemon's start-up print: its to_yaml() text
// must load again and print the same.

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include <ego3dpose/capture/capture_config.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/publish/publish_config.hpp>
#include <ego3dpose/sim/synth.hpp>

#include "fuzz_support.hpp"

namespace {

using ego3dpose::ConfigError;
using ego3dpose::ConfigReader;

// The sections the daemon loads, in load_app_config's order (src/app/app_config.cpp). The
// model section needs libtorch and is left out of fuzz builds.
struct Sections {
  ego3dpose::LoggingConfig logging;
  std::string rig;
  ego3dpose::preproc::PreprocConfig preproc;
  ego3dpose::capture::CaptureConfig capture;
  ego3dpose::publish::PublishConfig publish;
  ego3dpose::pipeline::PipelineConfig pipeline;
};

Sections load_sections(ConfigReader& root) {
  Sections s;
  ConfigReader logging = root.child("logging");
  s.logging.load(logging);
  root.get("rig", s.rig);
  ConfigReader preproc = root.child("preproc");
  s.preproc.load(preproc);
  ConfigReader capture = root.child("capture");
  s.capture.load(capture);
  ConfigReader publish = root.child("publish");
  s.publish.load(publish);
  ConfigReader pipeline = root.child("pipeline");
  s.pipeline.load(pipeline);
  (void)root.unknown_keys();
  return s;
}

// What the daemon prints at start-up (AppConfig::to_yaml), for the sections fuzzed here.
std::string print(const Sections& s) {
  YAML::Node node(YAML::NodeType::Map);
  node["logging"] = s.logging.to_yaml();
  node["rig"] = s.rig;
  node["preproc"] = s.preproc.to_yaml();
  node["capture"] = s.capture.to_yaml();
  node["publish"] = s.publish.to_yaml();
  node["pipeline"] = s.pipeline.to_yaml();
  YAML::Emitter out;
  out << node;
  return out.c_str();
}

[[noreturn]] void bug(const std::string& what, const std::string& first,
                      const std::string& second) {
  std::fprintf(stderr, "fuzz_config: %s\n--- first print ---\n%s\n--- second ---\n%s\n",
               what.c_str(), first.c_str(), second.c_str());
  std::abort();
}

ConfigReader read(const std::string& text) {
  if (text.rfind("#!", 0) != 0) return ConfigReader::from_string(text, "fuzz.yaml");
  const size_t eol = text.find('\n');
  const std::string line = text.substr(2, eol == std::string::npos ? eol : eol - 2);
  ConfigReader::Overrides overrides;
  size_t start = 0;
  while (start <= line.size()) {
    const size_t end = std::min(line.find(';', start), line.size());
    const std::string item = line.substr(start, end - start);
    const size_t eq = item.find('=');
    if (eq != std::string::npos) overrides.emplace_back(item.substr(0, eq), item.substr(eq + 1));
    start = end + 1;
  }
  const std::string body = eol == std::string::npos ? std::string() : text.substr(eol + 1);
  return ConfigReader::from_file(ego3dpose::fuzz::write_scratch("config.yaml", body), overrides);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  ego3dpose::fuzz::quiet_logging();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::string first;
  try {
    ConfigReader root = read(text);
    first = print(load_sections(root));
  } catch (const ConfigError&) {
    first.clear();
  }
  if (!first.empty()) {
    std::string second;
    try {
      ConfigReader again = ConfigReader::from_string(first, "printed.yaml");
      second = print(load_sections(again));
    } catch (const ConfigError& e) {
      bug(std::string("the printed config does not load: ") + e.what(), first, "");
    }
    if (second != first) bug("the printed config does not print the same", first, second);
  }

  // Synth configs (config/synth/*.yaml) are files of their own.
  try {
    ConfigReader synth_root = ConfigReader::from_string(text, "synth.yaml");
    ego3dpose::sim::SynthConfig synth;
    synth.load(synth_root);
  } catch (const ConfigError&) {
  }
  return 0;
}
