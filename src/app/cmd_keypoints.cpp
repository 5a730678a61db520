// `ego3dpose keypoints --model FILE --data DIR --split S --out FILE`: stage 1's sub-pixel 2D
// joints and peak values for every frame of a dataset split, with the ground truth, in a
// keypoint file (core/keypoints.hpp): what the geometric lifter trains and is chosen on, cached
// once instead of running stage 1 in every lifter experiment. With a lifter model it also reports
// the lifter's error per joint and by what the cameras see of the joint; `--from FILE` reports on
// existing keypoint files without running stage 1. `--fit-joint-errors OUT` fits the per-joint
// expected errors and confidences the daemon states (core/joint_errors.hpp) on those files' frames
// and writes the model with them; a model that has them also gets their reliability reported.
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <map>
#include <numeric>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <ego3dpose/core/joint_errors.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/loader.hpp>
#include <ego3dpose/model/checkpoint_format.hpp>
#include <ego3dpose/model/lifter_trainer.hpp>

#include "commands.hpp"
#include "lifter_data.hpp"

namespace ego3dpose::app {

namespace {

struct KeypointsArgs {
  std::string model;
  std::string data;
  std::string split = "validation";
  std::string out;
  int threads = 2;
  int batch = 16;
  int every = 1;
  // Existing keypoint files: report on each instead of running stage 1.
  std::vector<std::string> from;
  // Fit the stated per-joint errors on the --from files' frames and write the model with them.
  std::string fit_joint_errors;
  // Replace stage 1's outputs by errors drawn from this keypoint file's error model (the
  // lifter's simulated training inputs) before reporting: real against simulated errors on the
  // same frames and poses.
  std::string simulate_errors_from;
  uint64_t seed = 1;
  bool mirror_average = false;   // on even if the checkpoint's model has it off
  std::string context = "none";  // what the lifter is told: none, gravity, height, gravity,height
};

// Where the lifter's error goes: per joint, split by what the ground truth says the cameras see
// of the joint (visible in at least one view, in view but occluded in both, out of both views).
// Then the MPJPE per motion category.
// Returns the errors (frames × J, mm).
std::vector<float> print_lifter_errors(const std::string& model, const KeypointSet& set,
                                       int threads, const model::LifterContextOptions& context) {
  const std::vector<float> errors = model::lifter_joint_errors_mm(model, set, threads, context);
  const Skeleton& skeleton = unrealego_skeleton();
  const auto nj = static_cast<size_t>(skeleton.num_joints());
  const std::vector<int>& heatmap_joints = skeleton.heatmap_joints();
  std::cout << fmt::format(
      "lifter MPJPE on these keypoints ({}{}): {:.2f} mm\n",
      context.gravity ? fmt::format("down tilted {:.1f}° RMS", context.tilt_error_deg)
                      : std::string("no gravity"),
      context.height ? fmt::format(", height ±{:.0f} mm", 1000.0 * context.height_error_m)
                     : std::string(", no height"),
      std::accumulate(errors.begin(), errors.end(), 0.0) / static_cast<double>(errors.size()));
  std::cout << fmt::format("{:<14} {:>9} {:>20} {:>20} {:>20}\n", "joint", "all mm",
                           "seen mm (share)", "occluded mm (share)", "out of view mm (share)");
  for (size_t j = 0; j < nj; ++j) {
    std::array<double, 3> sum{};
    std::array<size_t, 3> count{};
    double all = 0.0;
    const auto k = std::find(heatmap_joints.begin(), heatmap_joints.end(), static_cast<int>(j));
    for (size_t i = 0; i < set.size(); ++i) {
      const double e = errors[i * nj + j];
      all += e;
      if (k == heatmap_joints.end()) continue;  // the head has no 2D label
      const auto h = static_cast<size_t>(k - heatmap_joints.begin());
      const auto& st = set.at(i).gt_state;
      const size_t c =
          st[0][h] == JointViewState::kVisible || st[1][h] == JointViewState::kVisible     ? 0
          : st[0][h] == JointViewState::kOccluded || st[1][h] == JointViewState::kOccluded ? 1
                                                                                           : 2;
      sum[c] += e;
      ++count[c];
    }
    std::string line = fmt::format("{:<14} {:>9.1f}", skeleton.joint(static_cast<int>(j)).name,
                                   all / static_cast<double>(set.size()));
    for (size_t c = 0; c < 3; ++c) {
      line += count[c] == 0
                  ? fmt::format(" {:>20}", "-")
                  : fmt::format(
                        " {:>12.1f} ({:>4.0f}%)", sum[c] / static_cast<double>(count[c]),
                        100.0 * static_cast<double>(count[c]) / static_cast<double>(set.size()));
    }
    std::cout << line << "\n";
  }
  std::map<std::string, std::pair<double, size_t>> categories;
  for (size_t i = 0; i < set.size(); ++i) {
    auto& [sum, count] = categories[set.at(i).category];
    sum += std::accumulate(errors.begin() + static_cast<std::ptrdiff_t>(i * nj),
                           errors.begin() + static_cast<std::ptrdiff_t>((i + 1) * nj), 0.0);
    count += nj;
  }
  std::cout << fmt::format("{:<34} {:>7} {:>10}\n", "category", "frames", "MPJPE mm");
  for (const auto& [name, sum_count] : categories) {
    std::cout << fmt::format("{:<34} {:>7} {:>10.1f}\n", name, sum_count.second / nj,
                             sum_count.first / static_cast<double>(sum_count.second));
  }
  return errors;
}

// Stage 1's peak values of every sample: frames × 2·NH, the left view's then the right's.
std::vector<float> keypoint_peaks(const KeypointSet& set) {
  std::vector<float> peaks;
  for (const KeypointSample& s : set.samples()) {
    for (const auto& view : s.confidence)
      peaks.insert(peaks.end(), view.begin(), view.end());
  }
  return peaks;
}

// The stated errors' reliability by decile (docs/model.md "Per-joint confidence").
void print_reliability(const JointErrorModel& stated, const std::vector<float>& peaks,
                       const std::vector<float>& errors) {
  const size_t nj = stated.num_joints();
  const size_t nh2 = 2 * stated.num_heatmap_joints();
  if (errors.size() % nj != 0 || peaks.size() != errors.size() / nj * nh2) {
    throw std::invalid_argument(
        "keypoints: the model's joint error tables do not fit these keypoints' joints");
  }
  std::vector<float> expected(errors.size()), confidence(errors.size());
  for (size_t i = 0; i < errors.size() / nj; ++i)
    stated.predict(&peaks[i * nh2], &expected[i * nj], &confidence[i * nj]);
  const StatedErrorReport report =
      stated_error_report(expected, confidence, errors, stated.within_m());
  std::string deciles;
  for (const ReliabilityBin& b : report.deciles)
    deciles +=
        fmt::format("{}{:.0f} / {:.0f}", deciles.empty() ? "" : ", ", b.stated_mm, b.measured_mm);
  std::cout << fmt::format(
      "stated errors by decile (stated / measured mm): {}; worst miss {:.0f} %; mean confidence "
      "{:.3f}, share within {:.0f} mm {:.3f}\n",
      deciles, 100.0 * report.worst_relative_miss, report.mean_confidence,
      1000.0 * stated.within_m(), report.share_within);
}

// Reports on one set of keypoints: stage 1's 2D error and, with a lifter, the lifter's error per
// joint and category and the reliability of the errors the model states. Returns the lifter's
// errors (frames × J; empty without a lifter).
std::vector<float> report(const KeypointsArgs& args, KeypointSet& set, int image_size,
                          const model::CheckpointFile& checkpoint) {
  const KeypointErrorModel errors = KeypointErrorModel::fit(set, image_size);
  std::cout << fmt::format("median 2D error: {:.2f} px visible, {:.2f} px occluded\n",
                           errors.median_error_px(JointViewState::kVisible),
                           errors.median_error_px(JointViewState::kOccluded));
  if (!args.simulate_errors_from.empty()) {
    int measured_size = 0;
    const KeypointSet measured = read_keypoint_file(args.simulate_errors_from, &measured_size);
    if (measured_size != image_size) {
      throw std::invalid_argument(fmt::format("{}: keypoints of {} px inputs, the frames are {} px",
                                              args.simulate_errors_from, measured_size,
                                              image_size));
    }
    const KeypointErrorModel simulated = KeypointErrorModel::fit(measured, image_size);
    std::mt19937_64 rng(args.seed);
    for (KeypointSample& s : set.samples())
      simulated.simulate(s, rng);
    std::cout << fmt::format("stage 1's outputs replaced by errors simulated from '{}' (seed {})\n",
                             args.simulate_errors_from, args.seed);
  }
  if (!checkpoint.info.model.lifter.enabled) return {};
  const model::LifterContextOptions context = context_choice(args.context);
  if (context.gravity) {
    if (const size_t filled = fill_down_from_frames(set); filled > 0)
      std::cout << fmt::format("down from the frames' JSON for {} samples\n", filled);
  }
  std::vector<float> lifter_errors = print_lifter_errors(args.model, set, args.threads, context);
  // The tables the daemon would use for these frames: told down, those for frames with it.
  auto it = checkpoint.sections.find("joint_errors");
  if (context.gravity && checkpoint.sections.count("joint_errors_with_down") != 0)
    it = checkpoint.sections.find("joint_errors_with_down");
  if (it != checkpoint.sections.end()) {
    print_reliability(JointErrorModel::from_json(it->second, args.model), keypoint_peaks(set),
                      lifter_errors);
  }
  return lifter_errors;
}

void run_keypoints(const KeypointsArgs& args) {
  const model::CheckpointFile checkpoint = model::read_checkpoint(args.model);
  if (!args.fit_joint_errors.empty() &&
      (args.from.empty() || !checkpoint.info.model.lifter.enabled)) {
    throw std::invalid_argument(
        "keypoints: --fit-joint-errors needs --from keypoint files and a model with a lifter");
  }
  if (args.from.empty()) {
    if (args.data.empty() || args.out.empty()) {
      throw std::invalid_argument("keypoints: pass --data and --out (or --from FILE)");
    }
    model::PoseEstimatorConfig ec;
    ec.checkpoint = args.model;
    ec.threads = args.threads;
    if (args.mirror_average) ec.mirror_average = true;
    model::PoseEstimator estimator(ec);
    const int image_size = estimator.image_size();
    data::SourceOptions options;
    options.preproc.output_size = image_size;
    const auto source = data::DatasetSource::open(args.data, args.split, options);
    if (source->size() == 0) {
      throw std::runtime_error(args.data + ": the " + args.split + " split is empty");
    }
    KeypointSet set(compute_keypoints(estimator, *source, args.batch, args.every));
    const auto folder = std::filesystem::path(args.out).parent_path();
    if (!folder.empty()) std::filesystem::create_directories(folder);
    write_keypoint_file(args.out, set.samples(), image_size,
                        estimator.model_config().lifter.mirror_average);
    std::cout << fmt::format("{}: {} frames\n", args.out, set.size());
    report(args, set, image_size, checkpoint);
    return;
  }
  // Each file on its own (a temporal lifter's windows stay within one file), pooled for the fit.
  std::vector<float> peaks, errors;
  for (const std::string& path : args.from) {
    int image_size = 0;
    KeypointSet set = read_keypoint_file(path, &image_size);
    if (args.from.size() > 1) std::cout << fmt::format("== {}: {} frames\n", path, set.size());
    const std::vector<float> e = report(args, set, image_size, checkpoint);
    const std::vector<float> p = keypoint_peaks(set);
    errors.insert(errors.end(), e.begin(), e.end());
    peaks.insert(peaks.end(), p.begin(), p.end());
  }
  if (args.fit_joint_errors.empty()) return;
  const JointErrorModel fitted = JointErrorModel::fit(unrealego_skeleton(), peaks, errors);
  std::map<std::string, std::string> sections = checkpoint.sections;
  // Told down, the tables for frames the daemon has an IMU for; else those for frames without.
  const std::string section =
      context_choice(args.context).gravity ? "joint_errors_with_down" : "joint_errors";
  sections[section] = fitted.to_json();
  model::write_checkpoint(args.fit_joint_errors, checkpoint.info, sections);
  std::string scores;
  for (size_t j = 0; j < fitted.num_joints(); ++j) {
    scores += fmt::format("{}{} {}", j == 0 ? "" : ", ",
                          unrealego_skeleton().joint(static_cast<int>(j)).name,
                          joint_error_score_name(fitted.score_of(j)));
  }
  std::cout << fmt::format(
      "joint error tables fitted on {} frames (told {}; scores: {}); "
      "written with the model to {} as its section {}\n",
      errors.size() / fitted.num_joints(), args.context, scores, args.fit_joint_errors, section);
  std::cout << "on the fitting frames: ";
  print_reliability(fitted, peaks, errors);
}

}  // namespace

void add_keypoints_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "keypoints", "Cache stage 1's 2D joints of a dataset split (the geometric lifter's data)");
  auto args = std::make_shared<KeypointsArgs>();
  cmd->add_option("--model", args->model, "Checkpoint with trained joint heatmaps")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--data", args->data, "Dataset folder (UnrealEgo layout)")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--split", args->split, "train, validation, test or unseen (held-out takes)")
      ->check(CLI::IsMember({"train", "validation", "test", "unseen"}));
  cmd->add_option("--out", args->out, "Keypoint file to write");
  cmd->add_option("--from", args->from,
                  "Report on these keypoint files (and the model's lifter) instead of computing "
                  "one (repeat for several)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--fit-joint-errors", args->fit_joint_errors,
                  "Fit the per-joint expected errors and confidences the daemon states on the "
                  "--from files' frames (validation splits) and write the model with them here");
  cmd->add_option("--simulate-errors", args->simulate_errors_from,
                  "Before reporting, replace stage 1's outputs by errors simulated from this "
                  "keypoint file's error model (real against simulated errors, same frames)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--seed", args->seed, "Seed of --simulate-errors");
  cmd->add_flag("--mirror-average", args->mirror_average,
                "Average stage 1's maps with its maps of the mirrored pair (for a lifter with "
                "model.lifter.mirror_average)");
  cmd->add_option("--context", args->context,
                  "What a lifter with gravity/height inputs is told when its error is reported: "
                  "none, gravity, height or gravity,height (the truth with an IMU's and a stated "
                  "height's errors, fixed seed)")
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "libtorch threads")->check(CLI::PositiveNumber);
  cmd->add_option("--batch", args->batch, "Pairs per forward pass")->check(CLI::PositiveNumber);
  cmd->add_option("--every", args->every, "Only every N-th frame of the split")
      ->check(CLI::PositiveNumber);
  cmd->callback([args] { run_keypoints(*args); });
}

}  // namespace ego3dpose::app
