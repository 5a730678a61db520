#include "daemon.hpp"

#include <cmath>
#include <exception>
#include <filesystem>
#include <iostream>
#include <optional>
#include <vector>

#include <fmt/format.h>
#include <pthread.h>
#include <signal.h>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/heap.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/pipeline/pipeline.hpp>
#include <ego3dpose/pipeline/systemd_notify.hpp>
#include <ego3dpose/publish/pose_server.hpp>

#include "app_config.hpp"
#include "serving.hpp"
#include "sources.hpp"

namespace ego3dpose::app {

std::string default_viewer_root() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  return (exe.parent_path().parent_path() / "share" / "ego3dpose" / "viewer").string();
}

namespace {

ConfigReader::Overrides overrides_of(const DaemonOptions& o) {
  ConfigReader::Overrides out;
  auto add = [&](const char* key, const std::string& value) { out.emplace_back(key, value); };
  if (o.source) add("capture.source", *o.source);
  if (o.replay) add("capture.replay.path", *o.replay);
  if (o.rate) {
    add("capture.replay.rate", fmt::format("{}", *o.rate));
    add("synthetic.rate_hz", fmt::format("{}", *o.rate));
  }
  if (o.loop) add("capture.replay.loop", *o.loop ? "true" : "false");
  if (o.model) add("model.checkpoint", *o.model);
  if (o.bind) add("publish.bind_address", *o.bind);
  if (o.tcp_port) add("publish.tcp_port", std::to_string(*o.tcp_port));
  if (o.json_port) add("publish.json_port", std::to_string(*o.json_port));
  if (o.websocket_port) add("publish.websocket_port", std::to_string(*o.websocket_port));
  if (o.log_level) add("logging.level", *o.log_level);
  if (o.vmc) {
    const size_t colon = o.vmc->rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == o.vmc->size()) {
      throw ConfigError("--vmc '" + *o.vmc + "': expected HOST:PORT, e.g. 127.0.0.1:39539");
    }
    add("vmc.enabled", "true");
    add("vmc.host", o.vmc->substr(0, colon));
    add("vmc.port", o.vmc->substr(colon + 1));
  }
  if (o.no_vmc) add("vmc.enabled", "false");
  return out;
}

std::string yaml_text(const YAML::Node& node) {
  YAML::Emitter out;
  out << node;
  return out.c_str();
}

// SIGHUP: re-read the config and apply what can change without a restart (log levels); say
// which other changes need one.
void reload(const DaemonOptions& options, AppConfig& running) {
  auto logger = log::get("daemon");
  try {
    AppConfig fresh = load_app_config(options.config, overrides_of(options));
    if (fresh.publish.viewer_root.empty()) fresh.publish.viewer_root = default_viewer_root();
    log::configure(fresh.logging);
    running.logging = fresh.logging;
    const std::string before = yaml_text(running.to_yaml());
    const std::string after = yaml_text(fresh.to_yaml());
    if (before != after) {
      logger->warn("reload: logging applied; other changed settings take effect after a restart");
    } else {
      logger->info("reload: config unchanged apart from logging");
    }
  } catch (const std::exception& e) {
    logger->error("reload failed, keeping the running config: {}", e.what());
  }
}

}  // namespace

int run_daemon(const DaemonOptions& options) {
  const HeapPolicy heap = keep_large_blocks();  // before any thread or tensor (core/heap.hpp)
  // Signals are taken synchronously by the main thread; every thread started later inherits
  // the mask, so no capture or inference thread is interrupted by them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  auto logger = log::get("daemon");
  AppConfig config;
  try {
    config = load_app_config(options.config, overrides_of(options));
  } catch (const ConfigError& e) {
    std::cerr << "ego3dposed: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "ego3dposed: " << options.config << ": " << e.what() << "\n";
    return 2;
  }
  log::configure(config.logging);
  if (config.publish.viewer_root.empty()) config.publish.viewer_root = default_viewer_root();
  logger->info("ego3dposed {} starting with {}", EGO3DPOSE_VERSION, options.config);
  logger->info("heap: {}", heap.reason);
  logger->info("effective config:\n{}", yaml_text(config.to_yaml()));

  pipeline::SystemdNotifier notifier;
  try {
    check_source_matches_rig(config, options.config);
    SourceSetup setup =
        make_source(config, options.system_calls ? *options.system_calls : capture::real_syscalls(),
                    options.iio_system_calls);
    logger->info("source: {}", setup.source->describe());
    logger->info("cameras: left {}; right {}", setup.rig.left->describe(),
                 setup.rig.right->describe());

    model::PoseEstimator estimator(config.model);
    if (estimator.image_size() != config.preproc.output_size) {
      throw ConfigError(fmt::format("{}: preproc.output_size is {} but the model {} takes {}x{}",
                                    options.config, config.preproc.output_size,
                                    config.model.checkpoint, estimator.image_size(),
                                    estimator.image_size()));
    }
    logger->info("model {} loaded and warmed up", config.model.checkpoint);
    preproc::StereoPreprocessor preprocessor(setup.rig, config.preproc);
    if (const auto trained = estimator.lifter_geometry()) {
      // The lifter's rays are the trained rig's: another rig's images give wrong 3D, quietly.
      const model::LifterGeometry serving = model::LifterGeometry::from_cameras(
          preprocessor.output_camera(0), preprocessor.output_camera(1),
          setup.rig.T_left_from_right(), trained->grid);
      if (const auto mismatch =
              lifter_rig_mismatch(*trained, serving, config.model.checkpoint, setup.rig.name)) {
        logger->warn("{}", *mismatch);
      } else {
        logger->info(
            "the model's lifter was trained for these cameras (rays within {:.2f} "
            "degrees)",
            trained->max_ray_angle(serving) * 180.0 / M_PI);
      }
    }

    publish::PoseServer server(
        config.publish,
        publish::make_hello(unrealego_skeleton(), std::string("ego3dpose ") + EGO3DPOSE_VERSION));
    server.start();
    logger->info("serving on {}: binary tcp {}, json lines {}, websocket {}",
                 config.publish.bind_address, server.tcp_port(), server.json_port(),
                 server.websocket_port());
    if (config.publish.websocket_enabled && config.publish.viewer_enabled) {
      logger->info("viewer page: http://{}:{}/ (files from {})", config.publish.bind_address,
                   server.websocket_port(), config.publish.viewer_root);
    }

    EstimatorModel model(estimator, config.smoothing);
    model.set_wearer(setup.rig, config.wearer.height_m);
    if (estimator.reads_gravity() && !setup.gravity) {
      logger->info("the model reads gravity, but {} has no IMU: poses are camera-only",
                   setup.source->describe());
    }
    if (estimator.reads_height() && config.wearer.height_m == 0.0) {
      logger->info("the model reads the wearer's height; wearer.height_m is not given");
    }
    ServerSink sink(server);
    std::vector<pipeline::PoseSink*> sinks{&sink};
    std::optional<VmcSink> vmc;
    if (config.vmc.enabled) {
      vmc.emplace(config.vmc, setup.rig);
      sinks.push_back(&*vmc);
      logger->info("VMC to {}:{}", config.vmc.host, config.vmc.port);
    }
    pipeline::Pipeline pipeline(*setup.source, preprocessor, model, sinks, config.pipeline,
                                &notifier);
    if (setup.gravity) {
      pipeline.set_gravity_source(setup.gravity.get());
      logger->info("down from {}", setup.gravity->describe());
    }
    const auto started = pipeline.start();
    if (!started.ok) {
      logger->error("source {} did not start: {}", setup.source->describe(), started.message);
      server.stop();
      return 1;
    }
    notifier.ready(fmt::format("serving on {}:{}", config.publish.bind_address, server.tcp_port()));

    int exit_code = 0;
    for (;;) {
      timespec wait{0, 100'000'000};
      const int sig = sigtimedwait(&signals, nullptr, &wait);
      if (sig == SIGTERM || sig == SIGINT) {
        logger->info("{}: stopping", sig == SIGTERM ? "SIGTERM" : "SIGINT");
        break;
      }
      if (sig == SIGHUP) {
        notifier.reloading(pipeline::monotonic_now_ns());
        reload(options, config);
        notifier.ready();
        continue;
      }
      if (pipeline.failed()) {
        // Exit non-zero so that systemd restarts the service (Restart=on-failure).
        logger->error("stopping: the pipeline failed: {}", pipeline.failure());
        exit_code = 1;
        break;
      }
      if (options.max_poses && pipeline.poses_published() >= options.max_poses) break;
      if (options.exit_at_end && pipeline.status().state == "finished") {
        logger->info("the source ended");
        break;
      }
    }
    notifier.stopping();
    pipeline.stop();
    server.stop();
    logger->info("stopped after {} poses", pipeline.poses_published());
    return exit_code;
  } catch (const ConfigError& e) {
    logger->error("{}", e.what());
    std::cerr << "ego3dposed: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    logger->error("{}", e.what());
    std::cerr << "ego3dposed: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace ego3dpose::app
