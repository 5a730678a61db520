#pragma once
// Stage-2 training data without images: both views' 2D joints as stage 1 reports them (or as a
// model of stage 1's errors simulates them from ground truth), with the 3D pose they belong to.
// The geometric lifter trains on these (docs/model.md "Geometric lifting").
//
// Also: a binary file of such samples (stage 1's outputs over a dataset split, cached once), and
// the empirical model of stage 1's 2D errors fitted on such a file.
//
// Thread contract: plain values and free functions; KeypointErrorModel is immutable after fit()
// and its const methods are safe from any thread.

#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace ego3dpose {

// What the ground truth says of a joint in one view.
enum class JointViewState : uint8_t {
  kOutOfView = 0,  // outside the field of view or the image circle
  kOccluded = 1,   // in view, behind another body part
  kVisible = 2,
};

struct KeypointSample {
  // Per view (0 = left, 1 = right), per heatmap joint (Skeleton::heatmap_joints() order):
  // uv: NH×2 input pixels of the S×S network input; confidence: NH heatmap peak values.
  std::array<std::vector<float>, 2> uv;
  std::array<std::vector<float>, 2> confidence;
  // Ground truth in the same layout: NH×2 pixels (may lie outside the image) and NH states.
  std::array<std::vector<float>, 2> gt_uv;
  std::array<std::vector<JointViewState>, 2> gt_state;
  std::vector<float> pose_local_m;     // J×3, pelvis-relative, left camera's orientation
  std::vector<float> limb_directions;  // L×3
  // Unit "down" in the left camera's frame (3 floats, the truth; the lifter's inputs add an
  // attitude filter's error to it), or empty where the data does not say.
  std::vector<float> down_left;
  std::string category;
  std::string id;
};

class KeypointSource {
 public:
  virtual ~KeypointSource() = default;
  virtual size_t size() const = 0;
  virtual const KeypointSample& at(size_t index) const = 0;
};

// Samples held in memory (e.g. read from a keypoint file).
class KeypointSet final : public KeypointSource {
 public:
  KeypointSet() = default;
  explicit KeypointSet(std::vector<KeypointSample> samples) : samples_(std::move(samples)) {}
  size_t size() const override { return samples_.size(); }
  const KeypointSample& at(size_t index) const override { return samples_.at(index); }
  std::vector<KeypointSample>& samples() { return samples_; }
  const std::vector<KeypointSample>& samples() const { return samples_; }

 private:
  std::vector<KeypointSample> samples_;
};

// Keypoint files: a header line, a JSON description (image size, joint counts, ids,
// categories) and the float arrays. Written atomically. Every sample must have the same sizes;
// throws std::invalid_argument otherwise. Reading throws std::runtime_error naming the file and
// the problem (wrong magic, truncated, sizes that disagree). `mirror_averaged`: whether stage 1's
// maps were averaged with the mirror image's (model.lifter.mirror_average), kept in the header
// so that a lifter is not trained on keypoints read another way than it will read them; files
// written before the key existed read as false.
void write_keypoint_file(const std::string& path, const std::vector<KeypointSample>& samples,
                         int image_size, bool mirror_averaged = false);
KeypointSet read_keypoint_file(const std::string& path, int* image_size = nullptr,
                               bool* mirror_averaged = nullptr);

// Sequences of samples (a temporal lifter's windows, docs/model.md "Temporal lifting"). Sample ids
// end in "/frame_N", N the frame's place in its sequence: whether `later` is the frame right
// after `earlier` in the same sequence.
bool is_next_frame(const std::string& earlier, const std::string& later);
// For every sample of `source`, whose samples are a split's frames in order, the indices of its
// window: itself, then its `history` predecessors, nearest first (N × (history + 1) indices).
// Where a sequence starts, its first frame stands in for the frames before it, as at the start of
// a live stream.
std::vector<size_t> history_windows(const KeypointSource& source, int history);

// An empirical model of stage 1's 2D errors: for every heatmap joint and ground-truth state, the
// measured (prediction − truth, peak value) pairs of a validation split (for joints out of view,
// where the truth has no pixel, the predicted pixel itself). Simulating draws, per joint, both
// views' measured errors from one frame where the joint had the same pair of states, so that
// outliers, per-joint accuracy, the confidence that goes with an error and the agreement of the
// two views' errors (a joint mistaken for another in both views triangulates to a plausible
// wrong point) come from stage 1 itself rather than from a fitted distribution. A pair of states
// measured fewer than kMinPairs times falls back to independent draws per view. Errors of
// different joints are correlated too (a leg mistaken for the other moves all its joints): each
// simulated frame starts from one measured frame and keeps its errors for every joint whose pair
// of states matches, drawing the others as above.
//
// Which measured frame: any (`neighbours` = 0), or one of the `neighbours` frames whose 3D pose
// (pose_local_m) is nearest the simulated sample's. Stage 1's errors depend on the pose: a
// hidden foot is put where feet usually are, so its error is the foot's distance from there. An
// error copied from an unrelated pose makes the 2D of hidden joints look like an unbiased
// measurement, which the real keypoints are not (docs/results.md, "Errors that follow the pose").
class KeypointErrorModel {
 public:
  struct Entry {
    float du = 0.0F, dv = 0.0F;  // error (or, out of view, the predicted pixel)
    float confidence = 0.0F;
  };
  // From samples with both predictions and ground truth. Throws std::invalid_argument when a
  // (joint, state) pool a simulation may need is empty and no fallback exists.
  // Simulated pixels are kept inside the S×S image, as stage 1's always are.
  // `neighbours` > 0 needs every measured sample's 3D pose, all of one size.
  static KeypointErrorModel fit(const KeypointSource& measured, int image_size, int neighbours = 0);
  static constexpr size_t kMinPairs = 20;

  // Fills `sample.uv` and `sample.confidence` from its ground truth (and, choosing frames by
  // pose, its pose_local_m, of the measured samples' size).
  void simulate(KeypointSample& sample, std::mt19937_64& rng) const;
  // The same for many samples; the nearest-pose search is one matrix product for all of them.
  void simulate(std::vector<KeypointSample>& samples, std::mt19937_64& rng) const;
  // Windows of consecutive frames, `window` samples each, current frame first (history_windows'
  // order): each window copies the errors of consecutive measured frames (the measured samples'
  // ids tell their sequences), so that stage 1's errors persist from frame to frame as they do.
  // The measured frame of a window's current frame is chosen as simulate() chooses.
  void simulate_windows(std::vector<KeypointSample>& samples, size_t window,
                        std::mt19937_64& rng) const;

  int neighbours() const { return neighbours_; }

  int num_heatmaps() const { return static_cast<int>(pools_.size()); }
  const std::vector<Entry>& pool(int heatmap_joint, JointViewState state) const;
  // Median pixel error of the in-view entries of one state over all joints (for reports).
  double median_error_px(JointViewState state) const;

 private:
  std::vector<std::array<std::vector<Entry>, 3>> pools_;  // [joint][state]
  // [joint][3·left state + right state]: (left, right) entries of one frame.
  std::vector<std::array<std::vector<std::array<Entry, 2>>, 9>> pair_pools_;
  // Per measured frame: [joint] (left, right) entries and the pair-of-states index.
  struct Frame {
    std::vector<std::array<Entry, 2>> entries;
    std::vector<uint8_t> pair;  // 3·left state + right state; 255 = unusable
  };
  std::vector<Frame> frames_;
  std::vector<size_t> previous_;  // per measured frame: the one before it (itself at a start)
  // Choosing frames by pose: the measured poses (pose_dims_ × frames, column-major) and their
  // squared norms.
  int neighbours_ = 0;
  size_t pose_dims_ = 0;
  std::vector<float> poses_;
  std::vector<float> pose_norms_;
  void draw(size_t joint, JointViewState state, std::mt19937_64& rng, Entry& out) const;
  // The measured frame each sample copies (at random, or one of its nearest poses).
  std::vector<size_t> choose_frames(const std::vector<const KeypointSample*>& samples,
                                    std::mt19937_64& rng) const;
  void simulate_from(const Frame& frame, KeypointSample& sample, std::mt19937_64& rng) const;
  int image_size_ = 0;
};

}  // namespace ego3dpose
