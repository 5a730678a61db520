#pragma once
// The geometric lifter's data on the app side (docs/model.md "Geometric lifting"): stage 1's
// keypoints over a dataset split, the pool of simulated keypoints from motion capture, and the
// `train` path for configs with train.stages: lifter.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <ego3dpose/core/keypoints.hpp>
#include <ego3dpose/core/sample.hpp>
#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/sim/motion_keypoints.hpp>

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::app {

// Runs `estimator` over every sample of `source` in order (a prefetching loader, batches of
// `batch`), calling `fn` for each sample with its estimate; progress on stderr. Returns the
// number of samples that could not be read (logged and skipped). For a temporal lifter each
// sequence's frames go through in order, its history started afresh where a sequence starts
// (sample ids "…/frame_N"). `context_of` (optional): what the lifter is told of each sample
// besides its images (model::LifterContext).
size_t for_each_estimate(
    model::PoseEstimator& estimator, const SampleSource& source, int batch,
    const std::function<void(const StereoSample&, const model::PoseEstimate&)>& fn,
    const std::function<model::LifterContext(const StereoSample&)>& context_of = {});

// One frame's keypoints: the estimate's sub-pixel 2D joints and peak values with the sample's
// ground truth. Throws std::invalid_argument when either lacks them.
KeypointSample keypoint_sample(const StereoSample& sample, const model::PoseEstimate& estimate);

// Down in the left camera's frame for the samples of a keypoint file written before such files
// kept it, from their frames' JSON (ids are "<sequence folder>/frame_N"; the frame's camera
// poses). Returns how many samples it filled; throws data::DatasetError naming a missing file.
size_t fill_down_from_frames(KeypointSet& set);

// What `--context` (of eval and keypoints) asks the lifter to be told: "none", "gravity",
// "height" or "gravity,height" (either order) set the options' flags; anything else is a
// ConfigError naming the option.
model::LifterContextOptions context_choice(const std::string& text);

// Stage 1's keypoints of every `every`-th frame of `source` (consecutive frames of a sequence
// are nearly the same pose, so a subsample keeps most of the variety at a fraction of the time).
std::vector<KeypointSample> compute_keypoints(model::PoseEstimator& estimator,
                                              const SampleSource& source, int batch, int every = 1);

// Simulated stage-2 samples: producer threads plan sequences from motion capture
// (MotionKeypointStream) into a bounded pool, newest replacing oldest; draw() picks samples
// uniformly from the pool and gives each drawn sample fresh stage-1-like errors.
// Thread contract: draw() from one thread; the producers are internal.
class SimulatedKeypointPool {
 public:
  SimulatedKeypointPool(std::unique_ptr<sim::SynthGenerator> generator,
                        const std::array<const CameraModel*, 2>& input_cameras,
                        KeypointErrorModel errors, size_t capacity, int first_sequence,
                        int producers, uint64_t seed, sim::PoseAugmentation augmentation = {});
  ~SimulatedKeypointPool();
  SimulatedKeypointPool(const SimulatedKeypointPool&) = delete;
  SimulatedKeypointPool& operator=(const SimulatedKeypointPool&) = delete;

  // Blocks until the pool holds at least `min_fill` samples (or is full).
  // `n` windows of `window` consecutive frames of one sequence, current frame first, their errors
  // copied from consecutive measured frames (KeypointErrorModel::simulate_windows).
  std::vector<KeypointSample> draw(size_t n, size_t window = 1);
  size_t produced() const { return produced_.load(); }
  double produced_per_second() const;

 private:
  void produce(int first_sequence, int stride);

  std::unique_ptr<sim::SynthGenerator> generator_;
  std::array<std::unique_ptr<CameraModel>, 2> cameras_;
  KeypointErrorModel errors_;
  sim::PoseAugmentation augmentation_;
  size_t capacity_;
  size_t min_fill_;
  std::vector<KeypointSample> pool_;
  size_t next_slot_ = 0;
  std::mutex mutex_;
  std::condition_variable filled_;
  std::atomic<bool> stop_{false};
  std::atomic<size_t> produced_{0};
  std::chrono::steady_clock::time_point start_;
  std::string failure_;  // a producer's exception, reported by draw()
  std::mt19937_64 rng_;
  std::vector<std::thread> threads_;
};

// `ego3dpose train` for a config with train.stages: lifter. `config_file` resolves the motion
// section's relative paths.
void run_lifter_training(ConfigReader& root, const std::string& config_file,
                         const std::string& out_dir);

}  // namespace ego3dpose::app
