// `ego3dpose eval --model FILE --data DIR [--split test] [--json OUT] [--set KEY=VALUE]...`:
// MPJPE and PA-MPJPE of a checkpoint on a dataset split, overall, per motion category and per
// joint (the layout of the paper's Table 1), in millimetres. `--split test,unseen` scores several
// splits side by side, with each one's MPJPE over the first's.
//
// The options are the keys of a small config that `--set` overrides (applied last):
//   data: {root: --data, split: --split, rig: camera models of the stored images ("" = the
//          dataset's rig.yaml)}
//   estimator: PoseEstimatorConfig's keys (checkpoint: --model, threads: --threads, device,
//              channels_last, fold_batchnorm, mirror_average, warmup_runs)
//   batch: --batch
//   context: what a lifter with model.lifter.gravity_input / height_input is told besides the
//            images (docs/model.md "Gravity and height"): {gravity: bool, height: bool (both
//            false, or --context gravity,height), tilt_error_deg: 2.0 (the IMU's down, tilted
//            per frame), height_error_m: 0.04 (the stated height's error, one per sequence)}
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>
#include <numeric>
#include <random>
#include <sstream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/joint_errors.hpp>
#include <ego3dpose/core/metrics.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/loader.hpp>
#include <ego3dpose/model/pose_estimator.hpp>

#include "app_config.hpp"
#include "chart.hpp"
#include "commands.hpp"
#include "lifter_data.hpp"
#include "serving.hpp"
#include "synth_setup.hpp"

namespace ego3dpose::app {
namespace {

struct EvalArgs {
  std::string model;
  std::string data;
  std::string split = "test";
  std::string json;
  std::string cdf;  // PNG of the per-joint error CDF
  int threads = 2;
  int batch = 8;
  std::string context = "none";  // --context: none, gravity, height or gravity,height
  std::vector<std::string> set;  // --set KEY=VALUE
};

// What the evaluation runs with: the options above, then --set.
struct EvalSettings {
  model::PoseEstimatorConfig estimator;
  std::string root;
  std::string split;
  std::string rig;
  int batch = 8;
  model::LifterContextOptions context;
};

EvalSettings load_settings(const EvalArgs& args) {
  YAML::Node options;
  options["data"]["root"] = args.data;
  options["data"]["split"] = args.split;
  options["data"]["rig"] = "";
  options["estimator"]["checkpoint"] = args.model;
  options["estimator"]["threads"] = args.threads;
  options["batch"] = args.batch;
  const model::LifterContextOptions told = context_choice(args.context);
  options["context"]["gravity"] = told.gravity;
  options["context"]["height"] = told.height;
  YAML::Emitter text;
  text << options;
  ConfigReader reader =
      ConfigReader::from_string(text.c_str(), "eval options", parse_set_options(args.set));
  EvalSettings s;
  ConfigReader estimator = reader.child("estimator");
  s.estimator.load(estimator);
  ConfigReader data = reader.child("data");
  data.get("root", s.root);
  if (s.root.empty()) data.fail("root", "is not set: pass the dataset folder with --data DIR");
  data.get("split", s.split);
  data.get("rig", s.rig);
  reader.get("batch", s.batch);
  reader.check(s.batch >= 1, "batch", "must be at least 1");
  ConfigReader context = reader.child("context");
  context.get("gravity", s.context.gravity);
  context.get("height", s.context.height);
  s.context.load_errors(context);
  reader.warn_unknown_keys();
  return s;
}

nlohmann::json summary_json(const metrics::ErrorSummary& s, const Skeleton& skeleton,
                            const std::vector<int>& joints) {
  nlohmann::json j;
  j["frames"] = s.frames;
  j["mpjpe_mm"] = s.mpjpe_mm;
  j["pa_mpjpe_mm"] = s.pa_mpjpe_mm;
  for (size_t k = 0; k < joints.size(); ++k) {
    j["per_joint_mm"][skeleton.joint(joints[k]).name] = s.per_joint_mm[k];
    j["per_joint_pa_mm"][skeleton.joint(joints[k]).name] = s.per_joint_pa_mm[k];
  }
  return j;
}

// Stage 1's own accuracy: the distance between the peak of each predicted joint heatmap and the
// peak of its target, in input pixels, for the joints whose target peak lies inside the map. It
// tells a 2D error from a lifting error when the 3D figures are poor.
class HeatmapPeakErrors {
 public:
  HeatmapPeakErrors(const Skeleton& skeleton, int image_size, int heatmap_size)
      : heatmap_joints_(skeleton.heatmap_joints()),
        num_joints_(skeleton.num_joints()),
        size_(heatmap_size),
        scale_(static_cast<double>(image_size) / heatmap_size) {}

  void add(const StereoSample& sample, const model::PoseEstimate& estimate) {
    if (estimate.joints_2d_px.empty()) return;  // a variant without joint heatmaps
    const size_t plane = static_cast<size_t>(size_) * static_cast<size_t>(size_);
    for (size_t view = 0; view < 2; ++view) {
      const std::vector<float>& maps = sample.targets[view].joint_heatmaps;
      if (maps.size() != heatmap_joints_.size() * plane) continue;
      for (size_t k = 0; k < heatmap_joints_.size(); ++k) {
        const float* map = maps.data() + k * plane;
        const auto peak = std::max_element(map, map + plane);
        if (*peak < 0.99F) continue;  // the target's peak is off the map: no 2D label to score
        const auto index = static_cast<int>(peak - map);
        const double gt_u = scale_ * (index % size_ + 0.5) - 0.5;
        const double gt_v = scale_ * (index / size_ + 0.5) - 0.5;
        const size_t at =
            (view * static_cast<size_t>(num_joints_) + static_cast<size_t>(heatmap_joints_[k])) * 2;
        errors_px_.push_back(std::hypot(static_cast<double>(estimate.joints_2d_px[at]) - gt_u,
                                        static_cast<double>(estimate.joints_2d_px[at + 1]) - gt_v));
      }
    }
  }

  // Empty when nothing was scored.
  nlohmann::json summary() const {
    if (errors_px_.empty()) return nullptr;
    std::vector<double> sorted = errors_px_;
    std::sort(sorted.begin(), sorted.end());
    const double mean =
        std::accumulate(sorted.begin(), sorted.end(), 0.0) / static_cast<double>(sorted.size());
    const auto within = [&](double px) {
      const auto n = std::upper_bound(sorted.begin(), sorted.end(), px) - sorted.begin();
      return 100.0 * static_cast<double>(n) / static_cast<double>(sorted.size());
    };
    return {{"joints", sorted.size()},
            {"median_px", sorted[sorted.size() / 2]},
            {"mean_px", mean},
            {"within_8px_percent", within(8.0)},
            {"within_16px_percent", within(16.0)}};
  }

 private:
  std::vector<int> heatmap_joints_;
  int num_joints_;
  int size_;
  double scale_;
  std::vector<double> errors_px_;
};

// The share of joints under each error threshold (0..500 mm): all joints, and per joint group.
void write_cdf(const std::string& path, const std::vector<double>& errors, const Skeleton& skeleton,
               const std::vector<int>& joints) {
  const struct {
    const char* label;
    std::vector<std::string> prefixes;
  } groups[] = {{"all joints", {""}},
                {"head, neck, shoulders", {"head", "neck", "upperarm"}},
                {"elbows, hands", {"lowerarm", "hand"}},
                {"hips, knees", {"thigh", "calf"}},
                {"ankles, toes", {"foot", "ball"}}};
  std::vector<Series> series;
  for (const auto& g : groups) {
    std::vector<double> selected;
    for (size_t i = 0; i < errors.size(); ++i) {
      const std::string& name = skeleton.joint(joints[i % joints.size()]).name;
      for (const std::string& p : g.prefixes)
        if (name.rfind(p, 0) == 0) {
          selected.push_back(errors[i]);
          break;
        }
    }
    std::sort(selected.begin(), selected.end());
    Series s{g.label, {}, {}, series.empty() ? 3 : 2};
    for (double t = 0; t <= 500.0; t += 5.0) {
      const auto below = std::upper_bound(selected.begin(), selected.end(), t) - selected.begin();
      s.x.push_back(t);
      s.y.push_back(selected.empty() ? 0.0
                                     : 100.0 * static_cast<double>(below) /
                                           static_cast<double>(selected.size()));
    }
    series.push_back(std::move(s));
  }
  ChartOptions options;
  options.title = "Per-joint error CDF";
  options.x_label = "error threshold (mm)";
  options.y_label = "% of joints within";
  write_line_chart(path, series, options);
  std::cerr << "error CDF: " << path << "\n";
}

// What the lifter was told, for the report: what was asked for and the model reads.
std::string context_description(const model::LifterContextOptions& c,
                                const model::PoseEstimator& estimator) {
  const bool gravity = c.gravity && estimator.reads_gravity();
  const bool height = c.height && estimator.reads_height();
  std::string text = gravity && height ? "camera, gravity and height"
                     : gravity         ? "camera and gravity"
                     : height          ? "camera and height"
                                       : "camera only";
  if (gravity) text += fmt::format(", down tilted {:.1f}° RMS", c.tilt_error_deg);
  if (height) text += fmt::format(", height ±{:.0f} mm", 1000.0 * c.height_error_m);
  return text;
}

// One split's scores: printed, and returned as the JSON layout of a single-split run.
nlohmann::json evaluate_split(model::PoseEstimator& estimator, const EvalSettings& settings,
                              const std::string& split, const std::string& cdf_path) {
  data::SourceOptions options;
  options.preproc.output_size = estimator.image_size();
  options.rig_path = settings.rig;
  const auto source = data::DatasetSource::open(settings.root, split, options);
  if (source->size() == 0)
    throw std::runtime_error(settings.root + ": the " + split + " split is empty");
  std::optional<std::string> rig_mismatch;
  if (const auto trained = estimator.lifter_geometry()) {
    // Scoring a model on images of cameras it was not trained for is a measurement worth making
    // (another rig's "before"), but never by accident.
    const StereoRig rig =
        load_rig(settings.rig.empty() ? (std::filesystem::path(settings.root) / "rig.yaml").string()
                                      : settings.rig);
    rig_mismatch =
        lifter_rig_mismatch(*trained,
                            network_input_rays(*rig.left, *rig.right, rig.T_left_from_right(),
                                               estimator.image_size(), trained->grid),
                            settings.estimator.checkpoint, rig.name);
    if (rig_mismatch) std::cerr << "warning: " << *rig_mismatch << "\n";
  }

  const Skeleton& skeleton = unrealego_skeleton();
  const std::vector<int> joints = skeleton.evaluated_joints();
  metrics::MetricAccumulator accumulator(joints);
  // A frame's tilt error is drawn from its id, a stated height's from its sequence (one person):
  // the same figures on every run.
  std::function<model::LifterContext(const StereoSample&)> context_of;
  if (settings.context.gravity || settings.context.height) {
    context_of = [&settings](const StereoSample& sample) {
      const std::string sequence = sample.id.substr(0, sample.id.rfind('/'));
      model::LifterContextOptions gravity = settings.context, height = settings.context;
      gravity.height = false;
      height.gravity = false;
      std::mt19937_64 frame_rng(std::hash<std::string>{}(sample.id));
      std::mt19937_64 sequence_rng(std::hash<std::string>{}(sequence));
      model::LifterContext c = model::lifter_context_from_truth(
          sample.down_left, sample.pose_local_m, gravity, frame_rng);
      c.height_m = model::lifter_context_from_truth(sample.down_left, sample.pose_local_m, height,
                                                    sequence_rng)
                       .height_m;
      return c;
    };
  }
  HeatmapPeakErrors peaks(skeleton, estimator.image_size(), estimator.image_size() / 4);
  // What the model states of each joint (its joint error tables), beside what is measured.
  std::vector<float> stated_mm, measured_mm, stated_confidence;
  for_each_estimate(
      estimator, *source, settings.batch,
      [&](const StereoSample& sample, const model::PoseEstimate& estimate) {
        metrics::Pose pred(skeleton.num_joints(), 3), gt(skeleton.num_joints(), 3);
        for (int j = 0; j < skeleton.num_joints(); ++j) {
          for (int c = 0; c < 3; ++c) {
            const size_t i = static_cast<size_t>(j * 3 + c);
            pred(j, c) = estimate.joints_m[i];
            gt(j, c) = sample.pose_local_m[i];
          }
        }
        accumulator.add(sample.category, pred, gt);
        peaks.add(sample, estimate);
        if (!estimate.joint_error_mm.empty()) {
          for (int j : joints) {
            const auto i = static_cast<size_t>(j);
            stated_mm.push_back(estimate.joint_error_mm[i]);
            stated_confidence.push_back(estimate.joint_confidence[i]);
            measured_mm.push_back(static_cast<float>(1000.0 * (pred.row(j) - gt.row(j)).norm()));
          }
        }
      },
      context_of);

  const auto overall = accumulator.overall();
  const std::string told = context_description(settings.context, estimator);
  std::cout << fmt::format("{} on {} ({} split, {} frames; {})\n", settings.estimator.checkpoint,
                           settings.root, split, overall.frames, told);
  std::cout << fmt::format("{:<34} {:>7} {:>10} {:>12}\n", "category", "frames", "MPJPE mm",
                           "PA-MPJPE mm");
  std::cout << fmt::format("{:<34} {:>7} {:>10.1f} {:>12.1f}\n", "all", overall.frames,
                           overall.mpjpe_mm, overall.pa_mpjpe_mm);
  const auto categories = accumulator.per_category();
  for (const auto& [name, s] : categories) {
    std::cout << fmt::format("{:<34} {:>7} {:>10.1f} {:>12.1f}\n", name, s.frames, s.mpjpe_mm,
                             s.pa_mpjpe_mm);
  }
  std::cout << fmt::format("\n{:<14} {:>10} {:>12}\n", "joint", "MPJPE mm", "PA-MPJPE mm");
  for (size_t k = 0; k < joints.size(); ++k) {
    std::cout << fmt::format("{:<14} {:>10.1f} {:>12.1f}\n", skeleton.joint(joints[k]).name,
                             overall.per_joint_mm[k], overall.per_joint_pa_mm[k]);
  }
  const nlohmann::json peak_summary = peaks.summary();
  if (!peak_summary.is_null()) {
    std::cout << fmt::format(
        "\njoint heatmap peaks (stage 1, {} joints in view): median {:.1f} px, mean {:.1f} px "
        "from the target's peak; {:.1f} % within 8 px, {:.1f} % within 16 px of the {}-px input\n",
        peak_summary["joints"].get<size_t>(), peak_summary["median_px"].get<double>(),
        peak_summary["mean_px"].get<double>(), peak_summary["within_8px_percent"].get<double>(),
        peak_summary["within_16px_percent"].get<double>(), estimator.image_size());
  }
  nlohmann::json stated;
  if (!stated_mm.empty()) {
    const StatedErrorReport report =
        stated_error_report(stated_mm, stated_confidence, measured_mm,
                            JointErrorModel::kDefaultWithinM);  // share_within_100mm
    const std::vector<ReliabilityBin>& bins = report.deciles;
    std::cout << "\nstated joint errors by decile of the stated error (the model's joint error "
                 "tables):\n";
    std::cout << fmt::format("{:>8} {:>12} {:>12} {:>8}\n", "decile", "stated mm", "measured mm",
                             "miss");
    for (size_t d = 0; d < bins.size(); ++d) {
      const ReliabilityBin& b = bins[d];
      std::cout << fmt::format("{:>8} {:>12.1f} {:>12.1f} {:>7.0f}%\n", d + 1, b.stated_mm,
                               b.measured_mm,
                               100.0 * (b.stated_mm - b.measured_mm) / b.measured_mm);
      stated["deciles"].push_back(
          {{"stated_mm", b.stated_mm}, {"measured_mm", b.measured_mm}, {"count", b.count}});
    }
    stated["worst_relative_miss"] = report.worst_relative_miss;
    stated["mean_confidence"] = report.mean_confidence;
    stated["share_within_100mm"] = report.share_within;
    std::cout << fmt::format(
        "worst miss {:.0f} %; mean confidence {:.3f}, share of joints within 100 mm {:.3f}\n",
        100.0 * report.worst_relative_miss, report.mean_confidence, report.share_within);
  }
  nlohmann::json out;
  out["model"] = settings.estimator.checkpoint;
  out["data"] = settings.root;
  out["split"] = split;
  out["context"] = told;
  out["overall"] = summary_json(overall, skeleton, joints);
  if (!peak_summary.is_null()) out["heatmap_peaks"] = peak_summary;
  if (!stated.is_null()) out["stated_joint_errors"] = stated;
  if (rig_mismatch) out["rig_mismatch"] = *rig_mismatch;
  for (const auto& [name, s] : categories)
    out["categories"][name] = summary_json(s, skeleton, joints);
  if (!cdf_path.empty()) write_cdf(cdf_path, accumulator.all_joint_errors_mm(), skeleton, joints);
  return out;
}

// "test,unseen" → {"test", "unseen"}; empty names are refused.
std::vector<std::string> split_list(const std::string& text) {
  std::vector<std::string> names;
  std::stringstream in(text);
  std::string name;
  while (std::getline(in, name, ',')) {
    if (name.empty())
      throw ConfigError("eval options: data.split: '" + text + "' has an empty name");
    if (std::find(names.begin(), names.end(), name) != names.end())
      throw ConfigError("eval options: data.split: '" + text + "' names " + name + " twice");
    names.push_back(name);
  }
  if (names.empty()) throw ConfigError("eval options: data.split: is empty");
  return names;
}

void run(const EvalArgs& args) {
  const EvalSettings settings = load_settings(args);
  const std::vector<std::string> splits = split_list(settings.split);
  model::PoseEstimator estimator(settings.estimator);
  if ((settings.context.gravity && !estimator.reads_gravity()) ||
      (settings.context.height && !estimator.reads_height())) {
    std::cerr << "warning: " << settings.estimator.checkpoint << " reads no "
              << (settings.context.gravity && !estimator.reads_gravity() ? "gravity" : "height")
              << " (model.lifter.gravity_input / height_input); it is scored without\n";
  }
  if (splits.size() == 1) {
    const nlohmann::json out = evaluate_split(estimator, settings, splits[0], args.cdf);
    if (!args.json.empty()) write_file_atomically(args.json, out.dump(2) + "\n");
    return;
  }
  // Several splits side by side (e.g. test,unseen): each one's scores, then how far each falls
  // behind the first (the unseen benchmark's ratio, docs/datasets.md).
  nlohmann::json out;
  out["model"] = settings.estimator.checkpoint;
  out["data"] = settings.root;
  out["split"] = settings.split;
  for (const std::string& split : splits) {
    const std::string cdf =
        args.cdf.empty()
            ? std::string()
            : (std::filesystem::path(args.cdf).parent_path() /
               (std::filesystem::path(args.cdf).stem().string() + "-" + split + ".png"))
                  .string();
    out["splits"][split] = evaluate_split(estimator, settings, split, cdf);
    std::cout << "\n";
  }
  const double first = out["splits"][splits[0]]["overall"]["mpjpe_mm"].get<double>();
  std::cout << fmt::format("{:<12} {:>10} {:>12} {:>12}\n", "split", "MPJPE mm", "PA-MPJPE mm",
                           fmt::format("/ {}", splits[0]));
  for (const std::string& split : splits) {
    const nlohmann::json& overall = out["splits"][split]["overall"];
    const double ratio = overall["mpjpe_mm"].get<double>() / first;
    std::cout << fmt::format("{:<12} {:>10.1f} {:>12.1f} {:>12.3f}\n", split,
                             overall["mpjpe_mm"].get<double>(),
                             overall["pa_mpjpe_mm"].get<double>(), ratio);
    if (split != splits[0]) out["mpjpe_ratio_to_" + splits[0]][split] = ratio;
  }
  if (!args.json.empty()) write_file_atomically(args.json, out.dump(2) + "\n");
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  auto* cmd = app.add_subcommand("eval", "MPJPE / PA-MPJPE of a model on a dataset split");
  cmd->add_option("--model", args->model, "Checkpoint")->required()->check(CLI::ExistingFile);
  cmd->add_option("--data", args->data, "Dataset root (UnrealEgo layout; data.root)")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--split", args->split,
                  "train, validation, test or unseen (held-out takes); several, comma-separated, "
                  "are scored side by side")
      ->capture_default_str();
  cmd->add_option("--json", args->json, "Also write the results as JSON");
  cmd->add_option("--cdf", args->cdf, "Also draw the per-joint error CDF as a PNG");
  cmd->add_option("--threads", args->threads, "Network threads")->capture_default_str();
  cmd->add_option("--batch", args->batch, "Pairs per forward pass")->capture_default_str();
  cmd->add_option("--context", args->context,
                  "What the lifter is told besides the images: none, gravity, height or "
                  "gravity,height (the truth with an IMU's and a stated height's errors; "
                  "context.* keys)")
      ->capture_default_str();
  add_set_option(*cmd, args->set);
  cmd->callback([args] { run(*args); });
}

}  // namespace ego3dpose::app
