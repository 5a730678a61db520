#include "lifter_data.hpp"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>

#include <fmt/format.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/gravity.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/loader.hpp>
#include <ego3dpose/data/unrealego_format.hpp>
#include <ego3dpose/model/lifter_trainer.hpp>

#include "app_config.hpp"
#include "synth_setup.hpp"

namespace ego3dpose::app {

namespace fs = std::filesystem;

size_t for_each_estimate(
    model::PoseEstimator& estimator, const SampleSource& source, int batch_size,
    const std::function<void(const StereoSample&, const model::PoseEstimate&)>& fn,
    const std::function<model::LifterContext(const StereoSample&)>& context_of) {
  data::LoaderOptions lo;
  lo.batch_size = static_cast<size_t>(batch_size);
  lo.shuffle = false;
  lo.threads = 1;  // the other core runs the network
  data::BatchLoader loader(source, lo);
  loader.start_epoch(0);
  std::vector<StereoSample> batch;
  std::vector<float> input;
  std::vector<model::LifterContext> contexts;
  const size_t per_pair = estimator.floats_per_pair();
  size_t done = 0;
  // A temporal lifter reads each frame's predecessors: a batch goes through in runs of one
  // sequence's consecutive frames, and a run that does not continue the last starts a history.
  const bool temporal =
      estimator.model_config().lifter.enabled && estimator.model_config().lifter.history > 0;
  std::string last_id;
  while (loader.next(batch)) {
    for (size_t first = 0; first < batch.size();) {
      size_t end = first + 1;
      if (!temporal) {
        end = batch.size();
      } else {
        while (end < batch.size() && is_next_frame(batch[end - 1].id, batch[end].id))
          ++end;
        if (!is_next_frame(last_id, batch[first].id)) estimator.reset_history();
        last_id = batch[end - 1].id;
      }
      input.resize((end - first) * per_pair);
      for (size_t b = first; b < end; ++b) {
        const size_t view = per_pair / 2;
        const size_t at = (b - first) * per_pair;
        std::copy(batch[b].images[0].begin(), batch[b].images[0].end(),
                  input.begin() + static_cast<std::ptrdiff_t>(at));
        std::copy(batch[b].images[1].begin(), batch[b].images[1].end(),
                  input.begin() + static_cast<std::ptrdiff_t>(at + view));
      }
      contexts.clear();
      if (context_of) {
        for (size_t b = first; b < end; ++b)
          contexts.push_back(context_of(batch[b]));
      }
      const auto estimates =
          estimator.estimate_batch(input.data(), static_cast<int>(end - first), false, contexts);
      for (size_t b = first; b < end; ++b)
        fn(batch[b], estimates[b - first]);
      first = end;
    }
    done += batch.size();
    std::cerr << fmt::format("\r{} / {} frames", done, source.size()) << std::flush;
  }
  std::cerr << "\n";
  if (loader.skipped())
    std::cerr << loader.skipped() << " frames could not be read and were skipped\n";
  return loader.skipped();
}

namespace {

// Writes one frame's keypoints into `k`, reusing its vectors' storage (see compute_keypoints).
void fill_keypoint_sample(KeypointSample& k, const StereoSample& sample,
                          const model::PoseEstimate& estimate) {
  const Skeleton& skeleton = unrealego_skeleton();
  const std::vector<int>& heatmap_joints = skeleton.heatmap_joints();
  const size_t nh = heatmap_joints.size();
  const auto nj = static_cast<size_t>(skeleton.num_joints());
  if (estimate.keypoints_uv.size() != 4 * nh || estimate.keypoint_confidence.size() != 2 * nh) {
    throw std::invalid_argument(
        "sample '" + sample.id +
        "': the model gives no 2D joints (a variant without joint heatmaps)");
  }
  for (size_t v = 0; v < 2; ++v) {
    if (sample.joints_2d_px[v].size() != 2 * nj || sample.joint_states[v].size() != nj) {
      throw std::invalid_argument("sample '" + sample.id + "': no ground-truth 2D joints");
    }
    k.uv[v].assign(estimate.keypoints_uv.begin() + static_cast<std::ptrdiff_t>(v * 2 * nh),
                   estimate.keypoints_uv.begin() + static_cast<std::ptrdiff_t>((v + 1) * 2 * nh));
    k.confidence[v].assign(
        estimate.keypoint_confidence.begin() + static_cast<std::ptrdiff_t>(v * nh),
        estimate.keypoint_confidence.begin() + static_cast<std::ptrdiff_t>((v + 1) * nh));
    k.gt_uv[v].clear();
    k.gt_state[v].clear();
    for (int j : heatmap_joints) {
      const auto i = static_cast<size_t>(j);
      k.gt_uv[v].push_back(sample.joints_2d_px[v][2 * i]);
      k.gt_uv[v].push_back(sample.joints_2d_px[v][2 * i + 1]);
      k.gt_state[v].push_back(
          static_cast<JointViewState>(std::min<uint8_t>(2, sample.joint_states[v][i])));
    }
  }
  k.pose_local_m.assign(sample.pose_local_m.begin(), sample.pose_local_m.end());
  k.limb_directions.assign(sample.limb_directions.begin(), sample.limb_directions.end());
  k.down_left.assign(sample.down_left.begin(), sample.down_left.end());
  k.category.assign(sample.category);
  k.id.assign(sample.id);
}

// Storage for one frame's keypoints of the UnrealEgo skeleton, allocated ahead.
void reserve_keypoint_sample(KeypointSample& k) {
  const Skeleton& skeleton = unrealego_skeleton();
  const size_t nh = skeleton.heatmap_joints().size();
  const auto nj = static_cast<size_t>(skeleton.num_joints());
  for (size_t v = 0; v < 2; ++v) {
    k.uv[v].reserve(2 * nh);
    k.confidence[v].reserve(nh);
    k.gt_uv[v].reserve(2 * nh);
    k.gt_state[v].reserve(nh);
  }
  k.pose_local_m.reserve(3 * nj);
  k.limb_directions.reserve(3 * nj);  // fewer limbs than joints
  k.category.reserve(16);
  k.id.reserve(128);
}

}  // namespace

model::LifterContextOptions context_choice(const std::string& text) {
  if (text != "none" && text != "gravity" && text != "height" && text != "gravity,height" &&
      text != "height,gravity") {
    throw ConfigError("--context: '" + text + "' is not none, gravity, height or gravity,height");
  }
  model::LifterContextOptions options;
  options.gravity = text.find("gravity") != std::string::npos;
  options.height = text.find("height") != std::string::npos;
  return options;
}

size_t fill_down_from_frames(KeypointSet& set) {
  size_t filled = 0;
  for (KeypointSample& s : set.samples()) {
    if (!s.down_left.empty()) continue;
    const size_t slash = s.id.rfind('/');
    if (slash == std::string::npos) continue;  // not a dataset frame: stays unknown
    const std::string json =
        (fs::path(s.id.substr(0, slash)) / "json" / (s.id.substr(slash + 1) + ".json")).string();
    const data::FrameRecord frame = data::read_frame_json(json);
    if (!frame.has_camera_poses) continue;
    const Eigen::Vector3f down = down_in_camera(frame.T_world_from_cam[0].rotation());
    s.down_left.assign(down.data(), down.data() + 3);
    ++filled;
  }
  return filled;
}

KeypointSample keypoint_sample(const StereoSample& sample, const model::PoseEstimate& estimate) {
  KeypointSample k;
  fill_keypoint_sample(k, sample, estimate);
  return k;
}

namespace {

// Every n-th sample of another source.
class StridedSource final : public SampleSource {
 public:
  StridedSource(const SampleSource& source, size_t every) : source_(source), every_(every) {}
  size_t size() const override { return (source_.size() + every_ - 1) / every_; }
  StereoSample load(size_t index) const override { return source_.load(index * every_); }

 private:
  const SampleSource& source_;
  size_t every_;
};

}  // namespace

std::vector<KeypointSample> compute_keypoints(model::PoseEstimator& estimator,
                                              const SampleSource& source, int batch, int every) {
  const StridedSource strided(source, static_cast<size_t>(std::max(1, every)));
  // Every result's storage is allocated here, before any image or tensor. Allocated one by one
  // between each batch's freed images and tensors, these small blocks that live to the end split
  // the heap's free blocks, so every batch needed fresh memory: the process grew by about 2 MB a
  // frame over a training split (2.8 GB for 1,096 frames, 0.8 GB with nothing kept).
  std::vector<KeypointSample> out(strided.size());
  for (KeypointSample& k : out)
    reserve_keypoint_sample(k);
  size_t filled = 0;
  for_each_estimate(estimator, strided, batch,
                    [&](const StereoSample& s, const model::PoseEstimate& e) {
                      fill_keypoint_sample(out.at(filled++), s, e);
                    });
  out.resize(filled);  // frames that could not be read leave no result
  return out;
}

SimulatedKeypointPool::SimulatedKeypointPool(std::unique_ptr<sim::SynthGenerator> generator,
                                             const std::array<const CameraModel*, 2>& cameras,
                                             KeypointErrorModel errors, size_t capacity,
                                             int first_sequence, int producers, uint64_t seed,
                                             sim::PoseAugmentation augmentation)
    : generator_(std::move(generator)),
      cameras_{cameras[0]->clone(), cameras[1]->clone()},
      errors_(std::move(errors)),
      augmentation_(augmentation),
      capacity_(std::max<size_t>(capacity, 1)),
      min_fill_(std::min<size_t>(capacity_, 20000)),
      start_(std::chrono::steady_clock::now()),
      rng_(seed) {
  pool_.reserve(capacity_);
  for (int p = 0; p < std::max(1, producers); ++p) {
    threads_.emplace_back([this, first_sequence, p, producers] {
      produce(first_sequence + p, std::max(1, producers));
    });
  }
}

SimulatedKeypointPool::~SimulatedKeypointPool() {
  stop_ = true;
  filled_.notify_all();
  for (auto& t : threads_)
    t.join();
}

void SimulatedKeypointPool::produce(int first_sequence, int stride) {
  try {
    sim::MotionKeypointStream stream(*generator_, {cameras_[0]->clone(), cameras_[1]->clone()},
                                     sim::Split::kTrain, first_sequence, stride, augmentation_);
    while (!stop_) {
      std::vector<KeypointSample> samples = stream.next_sequence();
      std::lock_guard<std::mutex> lock(mutex_);
      for (auto& s : samples) {
        if (pool_.size() < capacity_) {
          pool_.push_back(std::move(s));
        } else {
          pool_[next_slot_] = std::move(s);
          next_slot_ = (next_slot_ + 1) % capacity_;
        }
      }
      produced_ += samples.size();
      filled_.notify_all();
    }
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(mutex_);
    failure_ = e.what();
    filled_.notify_all();
  }
}

std::vector<KeypointSample> SimulatedKeypointPool::draw(size_t n, size_t window) {
  std::vector<KeypointSample> out;
  out.reserve(n * window);
  {
    std::unique_lock<std::mutex> lock(mutex_);
    filled_.wait(lock, [&] { return pool_.size() >= min_fill_ || !failure_.empty(); });
    if (!failure_.empty()) throw std::runtime_error("motion keypoints: " + failure_);
    for (size_t i = 0; i < n; ++i) {
      // A sequence's frames sit in consecutive slots (the ring may have overwritten the one
      // before, which the ids tell); its first frame stands in for the frames before it.
      size_t slot = rng_() % pool_.size();
      out.push_back(pool_[slot]);
      for (size_t k = 1; k < window; ++k) {
        const size_t before = (slot + pool_.size() - 1) % pool_.size();
        if (is_next_frame(pool_[before].id, pool_[slot].id)) slot = before;
        out.push_back(pool_[slot]);
      }
    }
  }
  errors_.simulate_windows(out, window, rng_);
  return out;
}

double SimulatedKeypointPool::produced_per_second() const {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  return static_cast<double>(produced_.load()) / std::max(s, 1e-9);
}

namespace {

// Why a keypoint file does not fit a lifter whose model.lifter.mirror_average is the opposite.
std::string mirror_mismatch(const std::string& file, bool file_mirror_averaged) {
  return fmt::format(
      "'{}' holds keypoints read {} mirror averaging, but model.lifter.mirror_average is {}: "
      "compute them again (ego3dpose keypoints{}) or remove the file",
      file, file_mirror_averaged ? "with" : "without", file_mirror_averaged ? "false" : "true",
      file_mirror_averaged ? "" : " --mirror-average");
}

// Reads a split's keypoints from `file`, computing and caching them first if it is missing.
// `mirror_average`: the lifter's setting, so that its keypoints are read as it will read them.
// `with_down`: a lifter that reads gravity; a file written without down gets it from the frames
// and is written again.
KeypointSet cached_keypoints(const std::string& file, const std::string& model_path,
                             const std::string& root, const std::string& split, int threads,
                             int every, bool mirror_average, bool with_down) {
  auto log = log::get("model");
  if (!fs::exists(file)) {
    log->info("computing stage 1's keypoints of the {} split of '{}' into '{}'", split, root, file);
    model::PoseEstimatorConfig ec;
    ec.checkpoint = model_path;
    ec.threads = threads;
    ec.mirror_average = mirror_average;
    model::PoseEstimator estimator(ec);
    data::SourceOptions options;
    options.preproc.output_size = estimator.image_size();
    const auto source = data::DatasetSource::open(root, split, options);
    fs::create_directories(fs::path(file).parent_path());
    write_keypoint_file(file, compute_keypoints(estimator, *source, 16, every),
                        estimator.image_size(), mirror_average);
  }
  bool file_mirror_averaged = false;
  int image_size = 0;
  KeypointSet set = read_keypoint_file(file, &image_size, &file_mirror_averaged);
  if (file_mirror_averaged != mirror_average) {
    throw std::invalid_argument(mirror_mismatch(file, file_mirror_averaged));
  }
  if (with_down) {
    if (const size_t filled = fill_down_from_frames(set); filled > 0) {
      log->info("'{}': down in the left camera for {} samples from their frames' JSON", file,
                filled);
      write_keypoint_file(file, set.samples(), image_size, mirror_average);
    }
  }
  return set;
}

// A keypoint file named by config `key`, refused (naming the key) unless it holds keypoints of
// `image_size`-pixel network inputs.
KeypointSet read_keypoints_of_size(const ConfigReader& section, const std::string& key,
                                   const std::string& file, const model::ModelConfig& model) {
  int file_image_size = 0;
  bool file_mirror_averaged = false;
  KeypointSet set = read_keypoint_file(file, &file_image_size, &file_mirror_averaged);
  if (file_image_size != model.image_size) {
    section.fail(key, fmt::format("'{}' holds keypoints of {} px images, the model's are {} px",
                                  file, file_image_size, model.image_size));
  }
  if (file_mirror_averaged != model.lifter.mirror_average) {
    section.fail(key, mirror_mismatch(file, file_mirror_averaged));
  }
  return set;
}

}  // namespace

void run_lifter_training(ConfigReader& root, const std::string& config_file,
                         const std::string& out_dir) {
  auto log = log::get("model");
  model::ModelConfig model;
  ConfigReader m = root.child("model");
  model.load(m);
  model.validate();
  if (!model.lifter.enabled)
    m.fail("lifter", "train.stages: lifter needs model.lifter.enabled: true");
  ConfigReader t = root.child("train");
  std::string stages;
  t.get("stages", stages);
  std::string base;
  t.require("init_checkpoint", base);
  base = resolve_config_path(config_file, base);
  ConfigReader lt = t.child("lifter");
  model::LifterTrainerConfig config;
  config.load(lt);

  ConfigReader d = root.child("data");
  std::string kind = "dataset";
  d.get("kind", kind);
  d.check(kind == "dataset", "kind",
          "the lifter trains on a rendered dataset's keypoints: dataset");
  std::string data_root;
  d.get("root", data_root);
  if (data_root.empty()) d.fail("root", "is not set: pass the dataset folder with --data DIR");
  std::string keypoints_dir = (fs::path(out_dir) / "keypoints").string();
  if (d.has("keypoints_dir")) {
    d.get("keypoints_dir", keypoints_dir);
    keypoints_dir = resolve_config_path(config_file, keypoints_dir);
  }
  int train_every = 4;  // training frames whose keypoints are cached (validation: all)
  d.get("keypoints_every", train_every);
  d.check(train_every >= 1, "keypoints_every", "must be at least 1");
  // Stage 1's keypoints on further renders of training motions (`ego3dpose keypoints`), e.g.
  // frames stage 1 never trained on, whose errors are those it makes on new images.
  std::vector<std::string> extra_train_keypoints;
  d.get("extra_train_keypoints", extra_train_keypoints);
  for (std::string& file : extra_train_keypoints)
    file = resolve_config_path(config_file, file);

  ConfigReader mo = root.child("motion");
  std::string synth_config;  // default: the benchmark's (config/synth/benchmark.yaml)
  mo.get("synth_config", synth_config);
  synth_config = synth_config.empty()
                     ? (fs::path(sim::default_synth_config_dir()) / "benchmark.yaml").string()
                     : resolve_config_path(config_file, synth_config);
  std::string synth_rig;  // instead of the synth config's (a per-rig fine-tune)
  mo.get("rig", synth_rig);
  if (!synth_rig.empty()) synth_rig = resolve_config_path(config_file, synth_rig);
  int64_t synth_seed = 2027;
  mo.get("seed", synth_seed);
  // Instead of the synth config's: the share of its training takes the motion samples may use
  // (the take-count ablation, scripts/experiments/take_fraction.sh). Unset: the config's.
  double train_take_fraction = -1.0;
  if (mo.has("train_take_fraction")) {
    mo.get("train_take_fraction", train_take_fraction);
    mo.check(train_take_fraction > 0.0 && train_take_fraction <= 1.0, "train_take_fraction",
             "must be in (0, 1]");
  }
  int first_sequence = 1000000;
  mo.get("first_sequence", first_sequence);
  mo.check(first_sequence >= 0, "first_sequence", "must not be negative");
  int64_t pool_size = 200000;
  mo.get("pool_size", pool_size);
  mo.check(pool_size >= 1000, "pool_size", "must be at least 1000");
  int producers = 1;
  mo.get("threads", producers);
  mo.check(producers >= 1, "threads", "must be at least 1");
  // Whose stage-1 errors the simulated samples copy: the training split's cached keypoints
  // ("train"), which leaves the validation split a fair judge, or the validation split's
  // ("validation", the old default: it makes validation look better than test, docs/results.md
  // "Pose augmentation"), or those and data.extra_train_keypoints' ("train_and_extra": stage 1's
  // errors on other looks than the training split's). `error_keypoints`, a keypoint file,
  // overrides them all.
  std::string errors_from = "validation";
  mo.get("errors_from", errors_from);
  mo.check(
      errors_from == "train" || errors_from == "validation" || errors_from == "train_and_extra",
      "errors_from", "must be train, validation or train_and_extra");
  std::string error_keypoints;
  mo.get("error_keypoints", error_keypoints);
  if (!error_keypoints.empty()) error_keypoints = resolve_config_path(config_file, error_keypoints);
  const bool errors_from_train = error_keypoints.empty() && errors_from != "validation";
  const bool errors_include_extra = errors_from_train && errors_from == "train_and_extra";
  // Each simulated sample copies the errors of one of this many measured frames nearest its pose
  // (0: of any frame; KeypointErrorModel).
  int error_neighbours = 0;
  mo.get("error_neighbours", error_neighbours);
  mo.check(error_neighbours >= 0, "error_neighbours", "must not be negative");
  const sim::PoseAugmentation augmentation = read_pose_augmentation(mo);
  root.warn_unknown_keys();
  if (model.lifter.history > 0 && train_every > 1 &&
      (config.real_fraction > 0.0 || errors_from_train)) {
    d.fail("keypoints_every",
           fmt::format("is {}, but a temporal lifter (model.lifter.history {}) learns from "
                       "consecutive frames of stage 1: set it to 1",
                       train_every, model.lifter.history));
  }

  // The cameras of the network inputs, from the dataset's own rig file (what the loader crops).
  const StereoRig rig = load_rig((fs::path(data_root) / "rig.yaml").string());
  model::LifterTrainInputs inputs;
  inputs.base_checkpoint = base;
  inputs.geometry = network_input_rays(*rig.left, *rig.right, rig.T_left_from_right(),
                                       model.image_size, model.lifter.ray_grid);

  const KeypointSet validation = cached_keypoints(
      (fs::path(keypoints_dir) / "validation.kpt").string(), base, data_root, "validation",
      config.threads, 1, model.lifter.mirror_average, model.lifter.gravity_input);
  const bool simulated = config.real_fraction < 1.0;
  KeypointSet train_keypoints;
  if (config.real_fraction > 0.0 || (simulated && errors_from_train)) {
    train_keypoints = cached_keypoints(
        (fs::path(keypoints_dir) / fmt::format("train-every{}.kpt", train_every)).string(), base,
        data_root, "train", config.threads, train_every, model.lifter.mirror_average,
        model.lifter.gravity_input);
  }
  // The training split's keypoints and the extra files': the real samples, and with
  // errors_from train_and_extra what the error model is fitted on.
  KeypointSet real_train;
  if (config.real_fraction > 0.0 || (simulated && errors_include_extra)) {
    real_train = train_keypoints;
    for (const std::string& file : extra_train_keypoints) {
      KeypointSet extra = read_keypoints_of_size(d, "extra_train_keypoints", file, model);
      if (model.lifter.gravity_input) fill_down_from_frames(extra);
      if (!extra.samples().empty() && !real_train.samples().empty() &&
          (extra.samples().front().uv[0].size() != real_train.samples().front().uv[0].size() ||
           extra.samples().front().pose_local_m.size() !=
               real_train.samples().front().pose_local_m.size())) {
        d.fail("extra_train_keypoints",
               fmt::format("'{}' has other joints than the dataset's keypoints", file));
      }
      log->info("{} more training frames of stage 1's keypoints from '{}'", extra.size(), file);
      real_train.samples().insert(real_train.samples().end(), extra.samples().begin(),
                                  extra.samples().end());
    }
  }
  if (config.real_fraction > 0.0) inputs.real_train = &real_train;
  inputs.validation = &validation;

  std::unique_ptr<SimulatedKeypointPool> pool;
  if (simulated) {
    KeypointSet error_source;
    if (!error_keypoints.empty())
      error_source = read_keypoints_of_size(mo, "error_keypoints", error_keypoints, model);
    const KeypointSet& fitted_on = !error_keypoints.empty() ? error_source
                                   : errors_include_extra   ? real_train
                                   : errors_from_train      ? train_keypoints
                                                            : validation;
    const std::string errors_of =
        !error_keypoints.empty() ? "'" + error_keypoints + "'"
        : errors_from_train      ? fmt::format("the training split (1 frame in {}){}", train_every,
                                          errors_include_extra && !extra_train_keypoints.empty()
                                                   ? fmt::format(" and {} extra keypoint files",
                                                                 extra_train_keypoints.size())
                                                   : std::string())
                                 : std::string("the validation split");
    KeypointErrorModel errors =
        KeypointErrorModel::fit(fitted_on, model.image_size, error_neighbours);
    log->info(
        "stage-1 error model from {} frames of {}: median error {:.1f} px visible, {:.1f} px "
        "occluded; errors of {}",
        fitted_on.size(), errors_of, errors.median_error_px(JointViewState::kVisible),
        errors.median_error_px(JointViewState::kOccluded),
        error_neighbours > 0 ? fmt::format("one of the {} frames nearest in pose", error_neighbours)
                             : std::string("any frame"));
    SynthSetup setup = load_synth_setup(synth_config, synth_rig);
    if (train_take_fraction > 0.0) setup.config.train_take_fraction = train_take_fraction;
    const std::unique_ptr<CameraModel> sim_left =
        network_input_camera(*setup.render[0], 0, model.image_size);
    const std::unique_ptr<CameraModel> sim_right =
        network_input_camera(*setup.render[1], 1, model.image_size);
    const double difference = inputs.geometry.max_ray_angle(
        network_input_rays(*setup.render[0], *setup.render[1], rig.T_left_from_right(),
                           model.image_size, model.lifter.ray_grid));
    if (difference > 1e-3) {
      throw ConfigError(fmt::format(
          "{}: motion.synth_config '{}' describes other cameras than the dataset's rig.yaml (rays "
          "differ by up to {:.2f} degrees)",
          config_file, synth_config, difference * 180.0 / M_PI));
    }
    // A temporal lifter reads its simulated windows at the motion source's frame interval; the
    // checkpoint's history_interval_s must say the same, or serving picks other frames.
    const double frame_interval_s = setup.config.frame_stride / setup.config.fps;
    if (model.lifter.history > 0 &&
        std::abs(model.lifter.history_interval_s - frame_interval_s) > 0.01 * frame_interval_s) {
      throw ConfigError(fmt::format(
          "{}: model.lifter.history_interval_s is {:.4f} s, but the frames of motion.synth_config "
          "'{}' are {:.4f} s apart (frame_stride {} at {} fps): set it to that",
          config_file, model.lifter.history_interval_s, synth_config, frame_interval_s,
          setup.config.frame_stride, setup.config.fps));
    }
    auto generator = std::make_unique<sim::SynthGenerator>(
        setup.config, setup.rig, std::move(setup.render[0]), std::move(setup.render[1]),
        static_cast<uint64_t>(synth_seed));
    log->info(
        "motion samples from {} training takes (train_take_fraction {}) and procedural motion",
        generator->take_ids(sim::Split::kTrain).size(), setup.config.train_take_fraction);
    pool = std::make_unique<SimulatedKeypointPool>(
        std::move(generator), std::array<const CameraModel*, 2>{sim_left.get(), sim_right.get()},
        std::move(errors), static_cast<size_t>(pool_size), first_sequence, producers,
        config.seed + 101, augmentation);
    inputs.simulated = [&pool](size_t n, size_t window) { return pool->draw(n, window); };
  }
  const model::LifterTrainSummary summary = model::train_lifter(config, model, inputs, out_dir);
  std::cout << fmt::format("lifter: {} steps, {:.0f} samples/s, best validation MPJPE {:.2f} mm\n",
                           summary.steps, summary.samples_per_second, summary.best_validation_mm);
  if (pool) {
    std::cout << fmt::format("motion source: {} samples made, {:.0f} samples/s\n", pool->produced(),
                             pool->produced_per_second());
  }
  std::cout << "model: " << summary.model_path << "\n";
}

}  // namespace ego3dpose::app
