#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <map>
#include <stdexcept>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <ego3dpose/core/calibration_io.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/egocap.hpp>
#include <ego3dpose/data/egocap_source.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

#include "view_input.hpp"

namespace ego3dpose::data {
namespace {

namespace fs = std::filesystem;

// The validation sequence franzi_01 is subject 7 in dataset.txt's image names.
constexpr int kValidationSubject = 7;

std::unique_ptr<CameraModel> load_calibration(const fs::path& file) {
  try {
    return load_ocamcalib_txt(file.string());
  } catch (const CalibrationError& e) {
    throw DatasetError(e.what());  // already starts with the path
  }
}

std::string training_image(const fs::path& root, int subject, int camera, int frame) {
  char name[96];
  std::snprintf(name, sizeof name, "S%d_v000_cam%d_frame-%04d.jpg", subject, camera, frame);
  return (root / "training_v000" / "images" / name).string();
}

std::string validation_image(const fs::path& root, int camera, int frame) {
  return (root / "validation_v003_3D" / "images" / ("franzi_01-cam" + std::to_string(camera)) /
          ("frame-" + std::to_string(frame) + ".jpg"))
      .string();
}

}  // namespace

std::unique_ptr<EgoCapSource> EgoCapSource::open(const std::string& root_dir,
                                                 const std::string& split,
                                                 EgoCapSourceOptions options) {
  const fs::path root(root_dir);
  const fs::path calibration = options.calibration_dir.empty()
                                   ? root / "validation_v003_3D" / "cameraCalibration"
                                   : fs::path(options.calibration_dir);
  auto left = load_calibration(calibration / "stereo_c00_f_calibration.txt");
  auto right = load_calibration(calibration / "stereo_c01_f_calibration.txt");
  std::vector<Frame> frames;
  size_t unannotated = 0;
  if (split == "train") {
    const std::string hdf5 =
        options.hdf5_path.empty()
            ? (root / "EgoCapDataloader3D" / "Ego_pose_stereo_cleaned.hdf5").string()
            : options.hdf5_path;
    const auto& subjects = options.train_subjects;
    for (auto& row : read_egocap_hdf5(hdf5)) {
      if (std::find(subjects.begin(), subjects.end(), row.subject) == subjects.end()) continue;
      Frame f;
      f.subject = row.subject;
      f.frame = row.frame;
      for (int c = 0; c < 2; ++c)
        f.image_paths[static_cast<size_t>(c)] =
            training_image(root, row.subject, c, row.frame[static_cast<size_t>(c)]);
      f.joints_px = std::move(row.joints_px);
      f.joints_m = std::move(row.joints_m);
      f.flip_right_image = true;
      frames.push_back(std::move(f));
    }
  } else if (split == "validation" || split == "test") {
    const auto poses = read_egocap_mddd((root / "validation_v003_3D" / "dataset3D.mddd").string());
    const auto annotations = read_egocap_2d((root / "validation_v003_2D" / "dataset.txt").string());
    std::map<std::pair<int, int>, const EgoCap2DAnnotation*> by_view;  // (camera, frame)
    for (const auto& a : annotations) {
      if (a.subject == kValidationSubject) by_view[{a.camera, a.frame}] = &a;
    }
    for (const auto& pose : poses) {
      const std::array<int, 2> frame{pose.frame, egocap_cam1_frame(pose.frame)};
      const auto a0 = by_view.find({0, frame[0]});
      const auto a1 = by_view.find({1, frame[1]});
      if (a0 == by_view.end() || a1 == by_view.end()) {
        ++unannotated;
        continue;
      }
      Frame f;
      f.subject = kValidationSubject;
      f.frame = frame;
      for (int c = 0; c < 2; ++c)
        f.image_paths[static_cast<size_t>(c)] =
            validation_image(root, c, frame[static_cast<size_t>(c)]);
      f.joints_px[0] = a0->second->joints_px;
      f.joints_px[1] = egocap_mirror_2d(a1->second->joints_px, kEgoCapSensorWidth);
      f.joints_m = pose.joints_m;
      frames.push_back(std::move(f));
    }
    if (unannotated > 0) {
      log::get("data")->warn(
          "{}: {} of {} poses of dataset3D.mddd left out: dataset.txt lacks the 2D of a view",
          root_dir, unannotated, poses.size());
    }
  } else {
    throw std::invalid_argument("EgoCap split '" + split + "': expected train, validation or test");
  }
  return std::make_unique<EgoCapSource>(std::move(frames), std::move(left), std::move(right),
                                        std::move(options), unannotated);
}

EgoCapSource::EgoCapSource(std::vector<Frame> frames, std::unique_ptr<CameraModel> left,
                           std::unique_ptr<CameraModel> right, EgoCapSourceOptions options,
                           size_t unannotated)
    : frames_(std::move(frames)), options_(std::move(options)), unannotated_(unannotated) {
  if (!left || !right) throw std::invalid_argument("EgoCapSource: both cameras are needed");
  cameras_[0] = std::move(left);
  cameras_[1] = std::move(right);
  for (const Frame& f : frames_) {
    if (f.joints_m.size() != static_cast<size_t>(kEgoCapJoints) ||
        f.joints_px[0].size() != static_cast<size_t>(kEgoCapJoints) ||
        f.joints_px[1].size() != static_cast<size_t>(kEgoCapJoints)) {
      throw std::invalid_argument("EgoCapSource: frame '" + f.image_paths[0] +
                                  "' does not have 18 joints per view");
    }
  }
}

StereoSample EgoCapSource::load(size_t index) const {
  const Frame& f = frames_.at(index);
  const Skeleton& skeleton = egocap_skeleton();
  const int S = options_.preproc.output_size;
  StereoSample sample;
  sample.image_size = S;
  std::array<std::vector<Eigen::Vector2d>, 2> pts2d;
  for (int v = 0; v < 2; ++v) {
    const auto i = static_cast<size_t>(v);
    const std::string& path = f.image_paths[i];
    cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
    if (image.empty()) throw DatasetError(path + ": missing or not a decodable image");
    if (v == 1 && f.flip_right_image) {
      cv::Mat flipped;
      cv::flip(image, flipped, 1);
      image = flipped;
    }
    // The stored image is the sensor's or a scaled copy of it (training: half size); the
    // calibration and the labels follow it.
    const CameraModel& sensor = *cameras_[i];
    if (static_cast<int64_t>(image.cols) * sensor.height() !=
        static_cast<int64_t>(image.rows) * sensor.width()) {
      throw DatasetError(path + ": the image is " + std::to_string(image.cols) + "x" +
                         std::to_string(image.rows) + ", not a scaled copy of the calibrated " +
                         std::to_string(sensor.width()) + "x" + std::to_string(sensor.height()));
    }
    const double s = static_cast<double>(image.cols) / sensor.width();
    PixelTransform to_image;
    to_image.scale_u = to_image.scale_v = s;
    to_image.offset_u = to_image.offset_v = 0.5 * s - 0.5;
    const auto camera = sensor.transformed(to_image, image.cols, image.rows);
    const preproc::CropPlan plan =
        preprocess_view(*camera, image, v, options_.preproc, path, sample.images[i]);
    for (const auto& p : f.joints_px[i])
      pts2d[i].push_back(plan.source_to_output.apply(to_image.apply(p)));
  }
  targets::TargetOptions target_options;
  target_options.image_size = S;
  target_options.pe_representation = options_.pe_representation;
  // Both views use camera 0's pose (reference §9), so θ is the same whichever view gives it.
  const std::vector<float> left_theta = targets::limb_theta(skeleton, f.joints_m);
  for (int v = 0; v < 2; ++v) {
    const auto i = static_cast<size_t>(v);
    const std::vector<float>* theta =
        (v == 1 && options_.theta == targets::ThetaSource::kLeftForBoth) ? &left_theta : nullptr;
    sample.targets[i] =
        targets::make_view_targets(skeleton, pts2d[i], f.joints_m, target_options, theta);
  }
  for (const auto& p : f.joints_m) {
    for (int k = 0; k < 3; ++k)
      sample.pose_local_m.push_back(static_cast<float>(p[k]));
  }
  sample.limb_directions = targets::limb_orientations(skeleton, f.joints_m);
  sample.category = "S" + std::to_string(f.subject);
  sample.id = sample.category + "/frame-" + std::to_string(f.frame[0]);
  return sample;
}

}  // namespace ego3dpose::data
