#include "app_config.hpp"

#include <algorithm>
#include <filesystem>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <Eigen/LU>

#include <ego3dpose/core/config_reader.hpp>

namespace ego3dpose::app {

namespace fs = std::filesystem;

void SyntheticSourceConfig::load(ConfigReader& reader) {
  reader.get("synth_config", synth_config);
  int64_t s = static_cast<int64_t>(seed);
  reader.get("seed", s);
  reader.check(s >= 0, "seed", "must not be negative");
  seed = static_cast<uint64_t>(s);
  reader.get("rate_hz", rate_hz);
  reader.check(rate_hz >= 0 && rate_hz <= 240, "rate_hz", "must be in [0, 240] (0 = flat out)");
}

YAML::Node SyntheticSourceConfig::to_yaml() const {
  YAML::Node node;
  node["synth_config"] = synth_config;
  node["seed"] = seed;
  node["rate_hz"] = rate_hz;
  return node;
}

void WearerConfig::load(ConfigReader& reader) {
  reader.get("imu", imu);
  reader.check(!imu.empty() && imu.find_first_of(" /\t") == std::string::npos, "imu",
               "must be auto, none, an IIO device (iio:device0) or an IIO driver name (bmi160), "
               "got '" +
                   imu + "'");
  reader.get("imu_rate_hz", imu_rate_hz);
  reader.check(imu_rate_hz >= 50.0 && imu_rate_hz <= 2000.0, "imu_rate_hz",
               "must be between 50 and 2000 Hz");
  std::vector<double> rotation(imu_rotation.begin(), imu_rotation.end());
  reader.get("imu_rotation", rotation);
  reader.check(rotation.size() == 9, "imu_rotation",
               "must be 9 numbers: R_device_from_imu row by row");
  // A rotation (orthonormal, determinant +1: a mirrored mount is a wiring mistake), checked as
  // the rig file's rotation_matrix is.
  const Eigen::Matrix3d R =
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rotation.data());
  reader.check(
      (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-3 && R.determinant() > 0,
      "imu_rotation", "is not a rotation (rows must be orthonormal, determinant +1)");
  std::copy(rotation.begin(), rotation.end(), imu_rotation.begin());
  reader.get("height_m", height_m);
  reader.check(height_m == 0.0 || (height_m >= 0.5 && height_m <= 2.5), "height_m",
               "must be 0 (not given) or a standing height in metres between 0.5 and 2.5");
}

YAML::Node WearerConfig::to_yaml() const {
  YAML::Node node;
  node["imu"] = imu;
  node["imu_rate_hz"] = imu_rate_hz;
  node["imu_rotation"] = std::vector<double>(imu_rotation.begin(), imu_rotation.end());
  node["height_m"] = height_m;
  return node;
}

YAML::Node AppConfig::to_yaml() const {
  YAML::Node node;
  node["logging"] = logging.to_yaml();
  node["rig"] = rig;
  node["preproc"] = preproc.to_yaml();
  node["capture"] = capture.to_yaml();
  node["synthetic"] = synthetic.to_yaml();
  YAML::Node m;
  m["checkpoint"] = model.checkpoint;
  m["threads"] = model.threads;
  m["warmup_runs"] = model.warmup_runs;
  m["device"] = model.device;
  m["channels_last"] = model.channels_last;
  m["fold_batchnorm"] = model.fold_batchnorm;
  if (model.mirror_average) m["mirror_average"] = *model.mirror_average;
  node["model"] = m;
  node["smoothing"] = smoothing.to_yaml();
  node["wearer"] = wearer.to_yaml();
  node["publish"] = publish.to_yaml();
  node["vmc"] = vmc.to_yaml();
  node["pipeline"] = pipeline.to_yaml();
  return node;
}

std::string resolve_config_path(const std::string& config_file, const std::string& path) {
  if (path.empty() || fs::path(path).is_absolute()) return path;
  const auto dir = fs::path(config_file).parent_path();
  const auto beside = dir / path;
  const auto above = dir.parent_path() / path;
  // Beside the config file, else beside its folder (config/x.yaml naming "config/rigs/.."), else
  // the working folder (a --set override typed relative to it); beside when none exists, so an
  // error names the place the config file implies.
  if (fs::exists(beside)) return beside.lexically_normal().string();
  if (fs::exists(above)) return above.lexically_normal().string();
  if (fs::exists(path)) return path;
  return beside.lexically_normal().string();
}

AppConfig load_app_config(const std::string& path,
                          const std::vector<std::pair<std::string, std::string>>& overrides) {
  ConfigReader root = ConfigReader::from_file(path, overrides);
  AppConfig config;
  ConfigReader logging = root.child("logging");
  config.logging.load(logging);
  root.get("rig", config.rig);
  config.rig = resolve_config_path(path, config.rig);
  root.check(fs::exists(config.rig), "rig", "names a rig file that does not exist: " + config.rig);
  ConfigReader preproc = root.child("preproc");
  config.preproc.load(preproc);
  ConfigReader capture = root.child("capture");
  config.capture.load(capture);
  if (!config.capture.replay_path.empty()) {
    config.capture.replay_path = resolve_config_path(path, config.capture.replay_path);
  }
  ConfigReader synthetic = root.child("synthetic");
  config.synthetic.load(synthetic);
  config.synthetic.synth_config = resolve_config_path(path, config.synthetic.synth_config);
  ConfigReader model = root.child("model");
  config.model.load(model);
  config.model.checkpoint = resolve_config_path(path, config.model.checkpoint);
  ConfigReader smoothing = root.child("smoothing");
  config.smoothing.load(smoothing);
  ConfigReader wearer = root.child("wearer");
  config.wearer.load(wearer);
  ConfigReader publish = root.child("publish");
  config.publish.load(publish);
  ConfigReader vmc = root.child("vmc");
  config.vmc.load(vmc);
  ConfigReader pipeline = root.child("pipeline");
  config.pipeline.load(pipeline);
  root.warn_unknown_keys();
  return config;
}

void add_set_option(CLI::App& cmd, std::vector<std::string>& out) {
  cmd.add_option("--set", out,
                 "Override a config key: KEY=VALUE, a dotted key and a YAML value "
                 "(e.g. train.batch_size=8); repeatable, applied in order")
      ->type_name("KEY=VALUE");
}

ConfigReader::Overrides parse_set_options(const std::vector<std::string>& assignments) {
  ConfigReader::Overrides out;
  for (const std::string& a : assignments) {
    const size_t eq = a.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw ConfigError("command line: --set '" + a + "' must be KEY=VALUE, e.g. data.root=DIR");
    }
    out.emplace_back(a.substr(0, eq), a.substr(eq + 1));
  }
  return out;
}

std::string yaml_string(const std::string& text) {
  YAML::Emitter out;
  out << YAML::DoubleQuoted << text;
  return out.c_str();
}

}  // namespace ego3dpose::app
