#include <algorithm>
#include <filesystem>
#include <numeric>
#include <random>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/gravity.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/loader.hpp>

#include "view_input.hpp"

namespace ego3dpose::data {

preproc::CropPlan preprocess_view(const CameraModel& camera, const cv::Mat& image, int view,
                                  const preproc::PreprocConfig& config, const std::string& path,
                                  std::vector<float>& out) {
  const int s = config.output_size;
  const bool flip = view == 0 ? config.flip_left : config.flip_right;
  const preproc::CropPlan plan = preproc::plan_egocap_crop(camera, s, flip);
  preproc::ViewPreprocessor pre(plan, config);
  out.resize(3 * static_cast<size_t>(s) * static_cast<size_t>(s));
  const preproc::Status status = pre.run(image, preproc::ChannelOrder::kBgr, out.data());
  if (status != preproc::Status::kOk) {
    throw DatasetError(path + ": " + preproc::describe(status, image, plan));
  }
  return plan;
}

namespace {

namespace fs = std::filesystem;

// A stand-in model for images without calibration: only its size and centre are used (the crop
// is centred on the principal point).
std::unique_ptr<CameraModel> centred_model(int width, int height) {
  KannalaBrandtCamera::Params p;
  p.width = width;
  p.height = height;
  p.fx = p.fy = 0.3 * height;
  p.cx = 0.5 * (width - 1);
  p.cy = 0.5 * (height - 1);
  return std::make_unique<KannalaBrandtCamera>(p);
}

// The left camera's joints relative to its pelvis (metres, the layout's frame).
std::vector<Eigen::Vector3d> pelvis_relative(const FrameRecord& rec,
                                             const std::vector<Eigen::Vector3d>& left_pts3d,
                                             const std::string& json_path) {
  const Eigen::Vector3d pelvis = rec.pelvis(0, json_path);
  std::vector<Eigen::Vector3d> local;
  local.reserve(left_pts3d.size());
  for (const auto& p : left_pts3d)
    local.push_back(p - pelvis);
  return local;
}

std::vector<float> flatten(const std::vector<Eigen::Vector3d>& points) {
  std::vector<float> out;
  out.reserve(3 * points.size());
  for (const auto& p : points) {
    for (int k = 0; k < 3; ++k)
      out.push_back(static_cast<float>(p[k]));
  }
  return out;
}

}  // namespace

DatasetSource::DatasetSource(std::string root, std::vector<FrameRef> frames, SourceOptions options)
    : root_(std::move(root)), frames_(std::move(frames)), options_(std::move(options)) {
  std::string rig_path = options_.rig_path;
  if (rig_path.empty() && fs::exists(fs::path(root_) / "rig.yaml")) {
    rig_path = (fs::path(root_) / "rig.yaml").string();
  }
  if (!rig_path.empty()) {
    const StereoRig rig = load_rig(rig_path);
    cameras_[0] = rig.left->clone();
    cameras_[1] = rig.right->clone();
    rig_path_ = rig_path;
  }
}

std::unique_ptr<DatasetSource> DatasetSource::open(const std::string& root,
                                                   const std::string& split,
                                                   SourceOptions options) {
  return std::make_unique<DatasetSource>(root, index_split(root, split), std::move(options));
}

StereoSample DatasetSource::load(size_t index) const {
  const FrameRef& ref = frames_.at(index);
  const FrameRecord rec = read_frame_json(ref.json_path);
  std::array<cv::Mat, 2> images;
  std::array<std::unique_ptr<CameraModel>, 2> fallback;
  std::array<const CameraModel*, 2> cameras{};
  for (int v = 0; v < 2; ++v) {
    const auto i = static_cast<size_t>(v);
    const std::string& path = ref.image_paths[i];
    images[i] = cv::imread(path, cv::IMREAD_COLOR);
    if (images[i].empty()) throw DatasetError(path + ": missing or not a decodable image");
    cameras[i] = cameras_[i].get();
    if (cameras[i] &&
        (cameras[i]->width() != images[i].cols || cameras[i]->height() != images[i].rows)) {
      // Serving crops with the rig's camera; a stand-in here would train on other crops.
      throw DatasetError(fmt::format(
          "{}: the image is {}x{} but the {} camera of rig {} is {}x{}: it is not the rig these "
          "images were taken with (give the right rig, or fix the dataset's rig.yaml)",
          path, images[i].cols, images[i].rows, v == 0 ? "left" : "right", rig_path_,
          cameras[i]->width(), cameras[i]->height()));
    }
    if (!cameras[i]) {
      if (!told_uncalibrated_.exchange(true)) {
        log::get("data")->warn(
            "{}: no rig.yaml and no rig given: crops are centred on each image, not on a "
            "calibrated principal point",
            root_);
      }
      fallback[i] = centred_model(images[i].cols, images[i].rows);
      cameras[i] = fallback[i].get();
    }
  }
  return sample_from_frame(rec, images, cameras, options_, ref);
}

StereoSample sample_from_frame(const FrameRecord& rec, const std::array<cv::Mat, 2>& images,
                               const std::array<const CameraModel*, 2>& cameras,
                               const SourceOptions& options, const FrameRef& ref) {
  const Skeleton& skeleton = unrealego_skeleton();
  const int S = options.preproc.output_size;
  StereoSample sample;
  sample.image_size = S;
  std::array<std::vector<Eigen::Vector3d>, 2> pts3d;
  std::array<std::vector<Eigen::Vector2d>, 2> pts2d;
  for (int v = 0; v < 2; ++v) {
    const auto i = static_cast<size_t>(v);
    const cv::Mat& image = images[i];
    const preproc::CropPlan plan = preprocess_view(*cameras[i], image, v, options.preproc,
                                                   ref.image_paths[i], sample.images[i]);
    pts3d[i] = rec.pts3d(v, ref.json_path);
    // 2D joints are in the stored image's pixels; scale them when the JSON says the image had
    // another size (e.g. UnrealEgo's 1024 labels with images stored smaller).
    const double sx = rec.image_width > 0 ? static_cast<double>(image.cols) / rec.image_width : 1.0;
    const double sy =
        rec.image_height > 0 ? static_cast<double>(image.rows) / rec.image_height : 1.0;
    for (const auto& p : rec.pts2d(v, ref.json_path)) {
      const Eigen::Vector2d in_image(sx * (p.x() + 0.5) - 0.5, sy * (p.y() + 0.5) - 0.5);
      pts2d[i].push_back(plan.source_to_output.apply(in_image));
    }
    for (size_t j = 0; j < pts2d[i].size(); ++j) {
      const Eigen::Vector2d& p = pts2d[i][j];
      sample.joints_2d_px[i].push_back(static_cast<float>(p.x()));
      sample.joints_2d_px[i].push_back(static_cast<float>(p.y()));
      uint8_t state = 0;
      if (rec.has_visibility) {
        const JointRecord& jr = rec.joints.at(skeleton.joint(static_cast<int>(j)).name);
        state = !jr.in_view[i] ? 0 : jr.occluded[i] ? 1 : 2;
      } else {
        state = p.x() >= -0.5 && p.y() >= -0.5 && p.x() < S - 0.5 && p.y() < S - 0.5 ? 2 : 0;
      }
      sample.joint_states[i].push_back(state);
    }
  }
  targets::TargetOptions target_options;
  target_options.image_size = S;
  target_options.pe_representation = options.pe_representation;
  target_options.subpixel_joints = options.subpixel_joint_targets;
  const std::vector<float> left_theta = targets::limb_theta(skeleton, pts3d[0]);
  for (int v = 0; v < 2; ++v) {
    const auto i = static_cast<size_t>(v);
    const std::vector<float>* theta =
        (v == 1 && options.theta == targets::ThetaSource::kLeftForBoth) ? &left_theta : nullptr;
    sample.targets[i] =
        targets::make_view_targets(skeleton, pts2d[i], pts3d[i], target_options, theta);
  }
  const std::vector<Eigen::Vector3d> local = pelvis_relative(rec, pts3d[0], ref.json_path);
  sample.pose_local_m = flatten(local);
  sample.limb_directions = targets::limb_orientations(skeleton, local);
  if (rec.has_camera_poses) {
    const Eigen::Vector3f down = down_in_camera(rec.T_world_from_cam[0].rotation());
    sample.down_left.assign(down.data(), down.data() + 3);
  }
  // The UnrealEgo id where there is one (ours record it; real UnrealEgo has it as the folder
  // above the motion), else our motion name.
  sample.category = !rec.unrealego_category.empty() ? rec.unrealego_category
                    : !rec.category.empty()         ? rec.category
                                                    : ref.category_id;
  sample.id = ref.sequence_dir + "/" + ref.stem;
  return sample;
}

std::vector<float> DatasetSource::pose_local_m(size_t index) const {
  const FrameRef& ref = frames_.at(index);
  const FrameRecord rec = read_frame_json(ref.json_path);
  return flatten(pelvis_relative(rec, rec.pts3d(0, ref.json_path), ref.json_path));
}

BatchLoader::BatchLoader(const SampleSource& source, LoaderOptions options)
    : source_(source), options_(options) {
  if (options_.batch_size == 0) throw std::invalid_argument("loader: batch_size must be positive");
  if (options_.threads < 1) options_.threads = 1;
  if (options_.prefetch_batches == 0) options_.prefetch_batches = 1;
}

BatchLoader::~BatchLoader() {
  stop_workers();
}

size_t BatchLoader::batches_per_epoch() const {
  const size_t n = source_.size();
  return options_.drop_last ? n / options_.batch_size
                            : (n + options_.batch_size - 1) / options_.batch_size;
}

void BatchLoader::stop_workers() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& t : workers_)
    t.join();
  workers_.clear();
}

void BatchLoader::start_epoch(int epoch) {
  stop_workers();
  order_.resize(source_.size());
  std::iota(order_.begin(), order_.end(), size_t{0});
  if (options_.shuffle) {
    std::mt19937_64 rng(options_.seed * 0x9E3779B97F4A7C15ULL + static_cast<uint64_t>(epoch));
    // Fisher–Yates with our own draws: std::shuffle's use of the engine is implementation-defined.
    for (size_t i = order_.size(); i > 1; --i)
      std::swap(order_[i - 1], order_[rng() % i]);
  }
  num_batches_ = batches_per_epoch();
  next_to_claim_ = 0;
  next_to_return_ = 0;
  ready_.clear();
  stopping_ = false;
  for (int t = 0; t < options_.threads; ++t)
    workers_.emplace_back([this] { worker(); });
}

void BatchLoader::worker() {
  auto logger = log::get("data");
  while (true) {
    size_t b = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] {
        return stopping_ || next_to_claim_ >= num_batches_ ||
               next_to_claim_ < next_to_return_ + options_.prefetch_batches;
      });
      if (stopping_ || next_to_claim_ >= num_batches_) return;
      b = next_to_claim_++;
    }
    std::vector<StereoSample> batch;
    const size_t begin = b * options_.batch_size;
    const size_t end = std::min(begin + options_.batch_size, order_.size());
    for (size_t k = begin; k < end; ++k) {
      try {
        batch.push_back(source_.load(order_[k]));
      } catch (const std::exception& e) {
        ++skipped_;
        logger->warn("skipped sample {}: {}", order_[k], e.what());
      }
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ready_[b] = std::move(batch);
    }
    cv_.notify_all();
  }
}

bool BatchLoader::next(std::vector<StereoSample>& batch) {
  while (true) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (workers_.empty() || next_to_return_ >= num_batches_) return false;
    cv_.wait(lock, [&] { return ready_.count(next_to_return_) > 0; });
    batch = std::move(ready_[next_to_return_]);
    ready_.erase(next_to_return_);
    ++next_to_return_;
    lock.unlock();
    cv_.notify_all();
    if (!batch.empty()) return true;
  }
}

}  // namespace ego3dpose::data
