#pragma once
// Training frames rendered while training runs, never repeating (docs/model.md "Training on a
// rendered stream"): sample i is one frame of its own planned sequence, from the training split of
// a synth config's sequences beyond the rendered dataset's, made into a sample by the dataset
// loader's own code (data::sample_from_frame). So a streamed frame is exactly the sample `synth`
// and DatasetSource would give for it, and stage 1 never sees an image twice.
//
// Thread contract: immutable after construction; load() is safe from several threads at once.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>

#include <ego3dpose/core/sample.hpp>
#include <ego3dpose/data/loader.hpp>
#include <ego3dpose/sim/motion_keypoints.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::app {

struct RenderedStreamOptions {
  std::string synth_config;  // "" = config/synth/default.yaml
  std::string rig;           // "" = the synth config's
  uint64_t seed = 0;         // the synth seed: with the config, it fixes subjects and splits
  // Sequences from this index on; pick it beyond the dataset's so no streamed frame is one that
  // the dataset holds (the benchmark renders sequences 0..674).
  int first_sequence = 1000000;
  size_t samples_per_epoch = 8000;  // the trainer's epoch: validation and checkpoint after each
  // Poses stage 1 gets wrong most are drawn more often (docs/results.md, "Where the error
  // goes"): a frame of its sequence is chosen with a chance proportional to 1 + hard_pose_weight
  // × its hard joints (a calf, foot or toe visible in a view; a hand visible in neither).
  // 0: every frame of the sequence alike.
  double hard_pose_weight = 0.0;
  // Poses beyond the motions' own, rendered (the lifter's pose augmentation,
  // sim::PoseAugmentation): limbs of other training sequences, bone noise, a turned head, random
  // arms. None by default.
  sim::PoseAugmentation pose_augmentation;
};

class RenderedStreamSource final : public SampleSource {
 public:
  // Throws ConfigError naming a missing or bad synth config.
  RenderedStreamSource(const RenderedStreamOptions& options, data::SourceOptions sample_options);

  // Every index the sequence numbering allows (hundreds of millions).
  size_t size() const override;
  size_t epoch_size() const override { return options_.samples_per_epoch; }
  StereoSample load(size_t index) const override;

  // The sequence index and frame that sample `index` renders. Throws std::runtime_error when
  // none of the kSearchLimit sequences from its first on is a training sequence (a config whose
  // training split is nearly empty).
  std::pair<int, size_t> frame_of(size_t index) const;
  const sim::SynthGenerator& generator() const { return *generator_; }
  // The models of the rendered images (what the loader crops with).
  const CameraModel& camera(int eye) const { return generator_->render_camera(eye); }

  // Sequences reserved per sample: the first of them in the training split is taken; where none
  // is, the first training sequence among the kSearchLimit from the sample's first on.
  static constexpr int kCandidates = 8;
  static constexpr int kSearchLimit = 1024;

  // A frame's hard joints (RenderedStreamOptions::hard_pose_weight) from its ground truth.
  static int hard_joints(const KeypointSample& frame);

 private:
  // frame_of; with `sequence`, the planned sequence is left there (load renders it).
  std::pair<int, size_t> choose(size_t index, sim::Sequence* sequence) const;
  size_t pick_frame(const sim::Sequence& sequence, uint64_t draw) const;

  RenderedStreamOptions options_;
  data::SourceOptions sample_options_;
  std::unique_ptr<sim::SynthGenerator> generator_;
  // Plans the (augmented) sequences and, with hard_pose_weight > 0, their ground truth; null
  // with neither.
  std::unique_ptr<sim::MotionKeypointStream> ground_truth_;
};

}  // namespace ego3dpose::app
