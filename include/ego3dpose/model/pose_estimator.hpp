#pragma once
// Inference: loads a checkpoint and turns preprocessed stereo pairs into 3D poses.
// Torch-free public header (pimpl), so the daemon and the CLI do not include libtorch.
//
// Thread contract: thread-bound. One thread at a time may call estimate*(); libtorch's intra-op
// thread count is process-wide and is set from the config at construction.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <ego3dpose/model/lifter_context.hpp>
#include <ego3dpose/model/lifter_geometry.hpp>
#include <ego3dpose/model/model_config.hpp>

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::model {

struct PoseEstimatorConfig {
  std::string checkpoint;      // path of an ego3dpose checkpoint (required)
  int threads = 2;             // libtorch intra-op threads
  int warmup_runs = 2;         // forward passes at load, so the first real frame is not slow
  std::string device = "cpu";  // "cpu" or "cuda" / "cuda:N" with a CUDA libtorch
  bool channels_last = true;   // NHWC memory (oneDNN's fast path on CPU); same results
  bool fold_batchnorm = true;  // BatchNorm folded into the layers before it; same results
  // Overrides the checkpoint's model.lifter.mirror_average (docs/model.md "Mirror averaging"):
  // false halves stage 1's cost at some accuracy; true caches keypoints of a stage 1 for a lifter
  // trained with it. Unset: the checkpoint's setting.
  std::optional<bool> mirror_average;

  // Keys: checkpoint (required), threads, warmup_runs, device, channels_last, fold_batchnorm,
  // mirror_average.
  void load(ConfigReader& reader);
};

struct PoseEstimate {
  // J×3 joints, metres, pelvis-relative, in the left camera's orientation (x right, y down,
  // z forward), reference §1.1 order.
  std::vector<float> joints_m;
  // L×3 unit parent→child limb directions in the same frame, reference §1.2 order. From the limb
  // path when the variant has one, else from the predicted joints.
  std::vector<float> limb_directions;
  // L: ‖raw limb-path output‖ (trained towards 1; the only confidence-like signal the released
  // network has, reference §10.4). Empty when the variant has no limb path.
  std::vector<float> limb_norms;
  // 2·J×2: each eye's joints (left eye first) as (u, v) pixels of the S×S input image, at the
  // peak of the joint's heatmap (the heatmap's pixel centre, so quantised to S/H pixels); NaN
  // for joints without a heatmap (the head). Empty when the variant has no joint heatmaps.
  std::vector<float> joints_2d_px;
  // 2·NH×2 and 2·NH: each eye's heatmap joints (skeleton().heatmap_joints() order, left eye
  // first) at the sub-pixel peak of their heatmap, in S×S input pixels, and the peak values:
  // what the geometric lifter lifts (docs/model.md). Empty without joint heatmaps.
  std::vector<float> keypoints_uv;
  std::vector<float> keypoint_confidence;
  // J each: the joint's expected error (mm) and the chance it is within the tables' distance
  // (10 cm) of the truth, from the checkpoint's joint error tables (core/joint_errors.hpp, fitted
  // by `ego3dpose keypoints --fit-joint-errors`). Empty when the checkpoint has none.
  std::vector<float> joint_error_mm;
  std::vector<float> joint_confidence;
  // Only when asked for: [2·NH][H][W] joint maps (left, right) and [2·K·L][H][W] PE maps, K per
  // limb (trig: L cos, L sin, R cos, R sin); empty when the variant has no such maps.
  std::vector<float> joint_heatmaps;
  std::vector<float> pe_heatmaps;
};

// The frames a temporal lifter reads: for slot k = 0…history, an index into `times_ns` (stored
// capture times, ascending, the last one the current frame's) of the frame nearest
// now − k·interval_ns, never newer than the previous slot's; a slot with no frame within half an
// interval of its time repeats the slot before it (a still history, as where a stream starts or
// after a gap).
std::vector<size_t> history_slots(const std::vector<int64_t>& times_ns, int history,
                                  int64_t interval_ns);

class PoseEstimator {
 public:
  // Loads the checkpoint (CheckpointError on a bad file), moves it to the device, sets the
  // thread count and runs the warm-up passes.
  explicit PoseEstimator(const PoseEstimatorConfig& config);
  ~PoseEstimator();
  PoseEstimator(PoseEstimator&&) noexcept;
  PoseEstimator& operator=(PoseEstimator&&) noexcept;
  PoseEstimator(const PoseEstimator&) = delete;
  PoseEstimator& operator=(const PoseEstimator&) = delete;

  const ModelConfig& model_config() const;
  // The input normalisation the network was trained with (check it against preprocessing).
  const Normalisation& normalisation() const;
  int image_size() const;
  // The cameras the geometric lifter was trained for (none without a lifter): compare them with
  // the serving rig's (LifterGeometry::max_ray_angle).
  std::optional<LifterGeometry> lifter_geometry() const;
  // Floats of one stereo pair: 2×3×S×S (left view then right, RGB planes).
  size_t floats_per_pair() const;

  // One pair: `stereo_chw` holds floats_per_pair() floats as preprocessing writes them.
  // `capture_ns`: the pair's capture time, for a temporal lifter (below). `context`: what is
  // known of the frame besides its images, read by a lifter with model.lifter.gravity_input or
  // height_input (ignored otherwise; nothing known by default).
  PoseEstimate estimate(const float* stereo_chw, bool with_heatmaps = false,
                        std::optional<int64_t> capture_ns = std::nullopt,
                        const LifterContext& context = {});
  // `batch` pairs, back to back; `contexts`: none, or one per pair.
  std::vector<PoseEstimate> estimate_batch(const float* stereo_chw, int batch,
                                           bool with_heatmaps = false,
                                           const std::vector<LifterContext>& contexts = {});
  // Whether the checkpoint states per-joint errors (PoseEstimate::joint_error_mm).
  bool states_joint_errors() const;
  // Whether the model reads down and height (model.lifter.gravity_input, height_input).
  bool reads_gravity() const;
  bool reads_height() const;

  // A temporal lifter (model.lifter.history > 0; docs/model.md "Temporal lifting") also reads
  // earlier frames' keypoints: every estimate*() call adds its pairs to the estimator's history.
  // With capture times, each earlier slot takes the stored frame nearest its time
  // (history_slots); without (and within a batch) consecutive pairs count as
  // model.lifter.history_interval_s apart. Time going backwards starts a new history, and so
  // does reset_history() (a new sequence, a restarted replay).
  void reset_history();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ego3dpose::model
