// `ego3dpose bench smoothing --model CKPT --sequence DIR [--min-cutoff HZ] [--beta B]`: what
// the One Euro smoothing does on a recorded sequence — jitter (RMS joint acceleration), the
// latency it adds (the time shift that best aligns smoothed with raw) and, where the sequence
// has ground truth, MPJPE with and without it. The filter is timed by the recorded capture
// timestamps, so running the network offline gives exactly what the daemon would send.
#include <cmath>
#include <iostream>
#include <limits>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/one_euro.hpp>
#include <ego3dpose/data/euroc.hpp>
#include <ego3dpose/data/unrealego_format.hpp>
#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

#include "commands.hpp"
#include "serving.hpp"

namespace ego3dpose::app {
namespace {

struct BenchSmoothingArgs {
  std::string model;
  std::string sequence;
  SmoothingConfig smoothing;
  int threads = 2;
};

using Track = std::vector<PoseFrame>;

Eigen::Vector3d joint(const PoseFrame& p, size_t j) {
  return {p.joints_m[3 * j], p.joints_m[3 * j + 1], p.joints_m[3 * j + 2]};
}

// RMS over joints and frames of ‖p(t+1) − 2p(t) + p(t−1)‖, in mm per frame².
double jitter_mm(const Track& track) {
  double sum = 0.0;
  size_t n = 0;
  for (size_t t = 1; t + 1 < track.size(); ++t) {
    for (size_t j = 0; j < unrealego::kNumJoints; ++j) {
      sum += (joint(track[t + 1], j) - 2.0 * joint(track[t], j) + joint(track[t - 1], j))
                 .squaredNorm();
      ++n;
    }
  }
  return n ? 1000.0 * std::sqrt(sum / static_cast<double>(n)) : 0.0;
}

// The delay d (0..300 ms, 1 ms steps) minimising the mean distance between smoothed(t) and
// raw(t − d), raw interpolated linearly between frames.
double lag_ms(const Track& raw, const Track& smoothed) {
  double best_d = 0.0, best = std::numeric_limits<double>::infinity();
  for (int d_ms = 0; d_ms <= 300; ++d_ms) {
    double sum = 0.0;
    size_t n = 0;
    size_t k = 0;
    for (size_t t = 0; t < smoothed.size(); ++t) {
      const int64_t want = smoothed[t].times.capture_ns - int64_t{d_ms} * 1'000'000;
      while (k + 1 < raw.size() && raw[k + 1].times.capture_ns <= want)
        ++k;
      if (k + 1 >= raw.size() || raw[k].times.capture_ns > want) continue;
      const double span =
          static_cast<double>(raw[k + 1].times.capture_ns - raw[k].times.capture_ns);
      const double a = static_cast<double>(want - raw[k].times.capture_ns) / span;
      for (size_t j = 0; j < unrealego::kNumJoints; ++j) {
        const Eigen::Vector3d r = (1 - a) * joint(raw[k], j) + a * joint(raw[k + 1], j);
        sum += (joint(smoothed[t], j) - r).norm();
        ++n;
      }
    }
    if (n && sum / static_cast<double>(n) < best) {
      best = sum / static_cast<double>(n);
      best_d = d_ms;
    }
  }
  return best_d;
}

double mpjpe_mm(const Track& track, const std::vector<std::vector<Eigen::Vector3d>>& truth) {
  double sum = 0.0;
  size_t n = 0;
  for (size_t t = 0; t < track.size(); ++t) {
    if (truth[t].empty()) continue;
    for (size_t j = 0; j < unrealego::kNumJoints; ++j) {
      sum += (joint(track[t], j) - truth[t][j]).norm();
      ++n;
    }
  }
  return n ? 1000.0 * sum / static_cast<double>(n) : std::nan("");
}

void run(const BenchSmoothingArgs& args) {
  const data::EurocSequence sequence = data::read_euroc(args.sequence);
  model::PoseEstimatorConfig ec;
  ec.checkpoint = args.model;
  ec.threads = args.threads;
  model::PoseEstimator estimator(ec);
  EstimatorModel network(estimator);
  preproc::PreprocConfig pc;
  pc.output_size = estimator.image_size();
  preproc::StereoPreprocessor preprocessor(sequence.rig, pc);
  std::vector<float> input(preprocessor.output_floats());

  Track raw;
  std::vector<std::vector<Eigen::Vector3d>> truth;
  for (size_t i = 0; i < sequence.timestamps_ns.size(); ++i) {
    const cv::Mat left = cv::imread(sequence.image_paths[0][i], cv::IMREAD_COLOR);
    const cv::Mat right = cv::imread(sequence.image_paths[1][i], cv::IMREAD_COLOR);
    if (preprocessor.run(left, right, preproc::ChannelOrder::kBgr, input.data()) !=
        preproc::Status::kOk) {
      throw std::runtime_error(sequence.image_paths[0][i] + ": cannot be preprocessed");
    }
    PoseFrame pose;
    pose.sequence = i;
    pose.times.capture_ns = sequence.timestamps_ns[i];
    network.estimate(input.data(), pose);
    raw.push_back(pose);
    std::vector<Eigen::Vector3d> gt;
    if (i < sequence.ground_truth_paths.size() && !sequence.ground_truth_paths[i].empty()) {
      const std::string& path = sequence.ground_truth_paths[i];
      const data::FrameRecord rec = data::read_frame_json(path);
      const Eigen::Vector3d pelvis = rec.pelvis(0, path);
      for (const Eigen::Vector3d& p : rec.pts3d(0, path))
        gt.push_back(p - pelvis);
    }
    truth.push_back(std::move(gt));
  }
  SmoothingConfig config = args.smoothing;
  config.enabled = true;
  PoseSmoother smoother(config);
  Track smoothed = raw;
  for (PoseFrame& p : smoothed)
    smoother.apply(p);

  std::cout << fmt::format("{} frames of {}; One Euro min_cutoff {} Hz, beta {}, d_cutoff {} Hz\n",
                           raw.size(), args.sequence, config.min_cutoff_hz, config.beta,
                           config.d_cutoff_hz);
  std::cout << fmt::format(
      "jitter (RMS joint acceleration): raw {:.2f} mm/frame^2, smoothed {:.2f}"
      " ({:.0f}% less)\n",
      jitter_mm(raw), jitter_mm(smoothed), 100.0 * (1.0 - jitter_mm(smoothed) / jitter_mm(raw)));
  std::cout << fmt::format("added latency (best alignment of smoothed with raw): {:.0f} ms\n",
                           lag_ms(raw, smoothed));
  const double raw_error = mpjpe_mm(raw, truth);
  if (std::isfinite(raw_error)) {
    std::cout << fmt::format("MPJPE against ground truth: raw {:.1f} mm, smoothed {:.1f} mm\n",
                             raw_error, mpjpe_mm(smoothed, truth));
  }
}

}  // namespace

void add_bench_smoothing_command(CLI::App& app) {
  CLI::App* bench = app.get_subcommand("bench");
  auto args = std::make_shared<BenchSmoothingArgs>();
  auto* cmd = bench->add_subcommand(
      "smoothing", "Jitter and added latency of the One Euro smoothing on a recorded sequence");
  cmd->add_option("--model", args->model, "Checkpoint")->required()->check(CLI::ExistingFile);
  cmd->add_option("--sequence", args->sequence, "EuRoC/TUM-VI sequence folder")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--min-cutoff", args->smoothing.min_cutoff_hz, "Cutoff at rest, Hz")
      ->capture_default_str();
  cmd->add_option("--beta", args->smoothing.beta, "Cutoff rise per m/s")->capture_default_str();
  cmd->add_option("--threads", args->threads, "Network threads")->capture_default_str();
  cmd->callback([args] { run(*args); });
}

}  // namespace ego3dpose::app
