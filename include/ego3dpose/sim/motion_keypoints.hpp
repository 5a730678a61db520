#pragma once
// Stage-2 training samples straight from motion capture, without rendering: sequences planned
// exactly as the renderer's (SynthGenerator::make_sequence: motion window, speed, mirroring,
// subject, glasses mount), and for every frame the ground truth the renderer would write (2D
// joints through the network inputs' camera models, in-view and occlusion flags from the same
// capsules, the pelvis-relative pose). Cheap enough for millions of samples; a model of stage 1's
// errors (KeypointErrorModel) then turns the ground-truth 2D into stage-1-like inputs.
//
// Thread contract: thread-bound (holds a sequence counter); several streams may share one
// SynthGenerator across threads.

#include <array>
#include <memory>
#include <vector>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/core/keypoints.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::sim {

// One frame's sample from both views' ground truth (uv and confidence left empty).
KeypointSample keypoint_sample_from_ground_truth(const std::array<ViewGroundTruth, 2>& views);

// Poses beyond the motions' own for the simulated samples, so that the lifter learns less of the
// training motions by heart (docs/model.md "Geometric lifting"). Each sequence's draws are seeded
// by its index, so a stream is reproducible.
struct PoseAugmentation {
  // Per-bone direction noise (with_noise) on top of the synth config's noise_rad.
  double bone_noise_rad = 0.0;
  // Share of sequences whose legs, arms or one arm come from another training sequence
  // (with_limbs_of).
  double limb_swap = 0.0;
  // Standard deviation of the head's turn about the neck (yaw, pitch and roll, each drawn once a
  // sequence; with_head_turned), degrees.
  double head_turn_deg = 0.0;
  // Share of sequences whose arms (both, or one) follow random paths through their reach
  // (with_random_arms): arm poses that no training motion holds.
  double random_arms = 0.0;
  bool any() const {
    return bone_noise_rad > 0.0 || limb_swap > 0.0 || head_turn_deg > 0.0 || random_arms > 0.0;
  }
};

class MotionKeypointStream {
 public:
  // `input_cameras`: the models of the S×S network inputs (the preprocessed views). Sequences are
  // taken from index `first_sequence` on, one in `stride`, keeping those of `split`; pick
  // `first_sequence` beyond the rendered dataset's sequences so that no frame is one it holds.
  MotionKeypointStream(const SynthGenerator& generator,
                       std::array<std::unique_ptr<CameraModel>, 2> input_cameras, Split split,
                       int first_sequence, int stride = 1, PoseAugmentation augmentation = {});

  // Every frame of the next sequence of the split.
  std::vector<KeypointSample> next_sequence();
  // The frames of one planned sequence.
  std::vector<KeypointSample> samples_of(const Sequence& sequence) const;
  // The planned sequence of `index` with the stream's pose augmentation.
  Sequence augmented_sequence(int index) const;

 private:
  const SynthGenerator& generator_;
  std::array<std::unique_ptr<CameraModel>, 2> cameras_;
  Split split_;
  int next_index_;
  int stride_;
  PoseAugmentation augmentation_;
};

}  // namespace ego3dpose::sim
