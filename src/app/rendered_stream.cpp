#include "rendered_stream.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include <ego3dpose/core/skeleton.hpp>

#include "synth_setup.hpp"

namespace ego3dpose::app {

namespace {

// SplitMix64's finaliser: a well-mixed frame choice for each sample index.
uint64_t mix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

}  // namespace

RenderedStreamSource::RenderedStreamSource(const RenderedStreamOptions& options,
                                           data::SourceOptions sample_options)
    : options_(options), sample_options_(std::move(sample_options)) {
  if (options_.first_sequence < 0) {
    throw std::invalid_argument("rendered stream: first_sequence must not be negative");
  }
  if (options_.samples_per_epoch == 0) {
    throw std::invalid_argument("rendered stream: samples_per_epoch must be positive");
  }
  SynthSetup setup = load_synth_setup(options_.synth_config, options_.rig);
  generator_ =
      std::make_unique<sim::SynthGenerator>(setup.config, setup.rig, std::move(setup.render[0]),
                                            std::move(setup.render[1]), options_.seed);
  if (!(options_.hard_pose_weight >= 0.0) || !std::isfinite(options_.hard_pose_weight)) {
    throw std::invalid_argument("rendered stream: hard_pose_weight must be a number >= 0");
  }
  if (options_.hard_pose_weight > 0.0 || options_.pose_augmentation.any()) {
    // The ground truth through the rendered images' own cameras, without rendering.
    ground_truth_ = std::make_unique<sim::MotionKeypointStream>(
        *generator_,
        std::array<std::unique_ptr<CameraModel>, 2>{camera(0).clone(), camera(1).clone()},
        sim::Split::kTrain, options_.first_sequence, 1, options_.pose_augmentation);
  }
}

int RenderedStreamSource::hard_joints(const KeypointSample& frame) {
  // Heatmap-joint indices of the joints that are hard when seen, and of those hard when hidden.
  static const std::array<std::vector<size_t>, 2> kHard = [] {
    const Skeleton& skeleton = unrealego_skeleton();
    const std::vector<int>& heatmap_joints = skeleton.heatmap_joints();
    auto heatmap_index = [&](const char* name) {
      const auto it =
          std::find(heatmap_joints.begin(), heatmap_joints.end(), skeleton.index_of(name));
      return static_cast<size_t>(it - heatmap_joints.begin());
    };
    std::array<std::vector<size_t>, 2> hard;
    for (const char* name : {"calf_l", "calf_r", "foot_l", "foot_r", "ball_l", "ball_r"})
      hard[0].push_back(heatmap_index(name));
    for (const char* name : {"hand_l", "hand_r"})
      hard[1].push_back(heatmap_index(name));
    return hard;
  }();
  auto visible = [&](size_t k) {
    for (const auto& view : frame.gt_state) {
      if (k < view.size() && view[k] == JointViewState::kVisible) return true;
    }
    return false;
  };
  int hard = 0;
  for (size_t k : kHard[0])
    hard += visible(k) ? 1 : 0;
  for (size_t k : kHard[1])
    hard += visible(k) ? 0 : 1;
  return hard;
}

size_t RenderedStreamSource::pick_frame(const sim::Sequence& sequence, uint64_t draw) const {
  std::vector<double> cumulative;
  double total = 0.0;
  for (const KeypointSample& frame : ground_truth_->samples_of(sequence)) {
    total += 1.0 + options_.hard_pose_weight * hard_joints(frame);
    cumulative.push_back(total);
  }
  // The draw's top 53 bits as a uniform number in [0, total).
  const double u = static_cast<double>(draw >> 11) * 0x1.0p-53 * total;
  const auto it = std::upper_bound(cumulative.begin(), cumulative.end(), u);
  return std::min(static_cast<size_t>(it - cumulative.begin()), cumulative.size() - 1);
}

size_t RenderedStreamSource::size() const {
  return static_cast<size_t>(INT_MAX - options_.first_sequence) / kCandidates;
}

std::pair<int, size_t> RenderedStreamSource::frame_of(size_t index) const {
  return choose(index, nullptr);
}

std::pair<int, size_t> RenderedStreamSource::choose(size_t index, sim::Sequence* sequence) const {
  if (index >= size()) {
    throw std::out_of_range(
        fmt::format("rendered stream: sample {} is beyond its {} samples", index, size()));
  }
  const int base = options_.first_sequence + static_cast<int>(index) * kCandidates;
  // Past its own candidates (none in the training split: about once in 50,000 samples for the
  // benchmark's split) a sample takes the next training sequence after them, which a later
  // sample may show too; only a nearly empty training split runs out.
  const int last = static_cast<int>(
      std::min<int64_t>(INT_MAX, static_cast<int64_t>(base) + kSearchLimit) - base);
  for (int k = 0; k < last; ++k) {
    if (generator_->sequence_split(base + k) != sim::Split::kTrain) continue;
    const auto frames = static_cast<uint64_t>(generator_->config().frames_per_sequence);
    size_t frame = static_cast<size_t>(mix(index) % frames);
    if (sequence == nullptr && options_.hard_pose_weight <= 0.0) return {base + k, frame};
    sim::Sequence planned = ground_truth_ ? ground_truth_->augmented_sequence(base + k)
                                          : generator_->make_sequence(base + k);
    if (options_.hard_pose_weight > 0.0) frame = pick_frame(planned, mix(index));
    if (sequence != nullptr) *sequence = std::move(planned);
    return {base + k, frame};
  }
  throw std::runtime_error(fmt::format(
      "rendered stream: none of sequences {}..{} is in the training split (does the synth "
      "config leave any motions and subjects for training?)",
      base, base + last - 1));
}

StereoSample RenderedStreamSource::load(size_t index) const {
  sim::Sequence sequence;
  const auto [sequence_index, frame_index] = choose(index, &sequence);
  const sim::RenderedFrame frame = generator_->render_frame(sequence, frame_index);
  const sim::SynthConfig& config = generator_->config();
  const int64_t timestamp_ns =
      std::llround(1e9 * static_cast<double>(frame_index) * config.frame_stride / config.fps);
  const data::FrameRecord record =
      frame_record(sequence, frame, frame.images[0].cols, frame.images[0].rows, timestamp_ns);
  data::FrameRef ref;
  ref.sequence_dir = "rendered/" + sequence.relative_path();
  ref.stem = "frame_" + std::to_string(frame_index);
  ref.json_path = ref.sequence_dir + "/" + ref.stem + " (ground truth)";
  ref.image_paths = {ref.sequence_dir + "/" + ref.stem + " (left image)",
                     ref.sequence_dir + "/" + ref.stem + " (right image)"};
  ref.category_id = sequence.clip.unrealego_category;
  return data::sample_from_frame(record, frame.images, {&camera(0), &camera(1)}, sample_options_,
                                 ref);
}

}  // namespace ego3dpose::app
