#pragma once
// Training and evaluation samples from an EgoCap folder (reference §9), laid out as EgoTAP
// expects it:
//
//   <root>/training_v000/images/S<s>_v000_cam<c>_frame-<%04d>.jpg        640×512
//   <root>/EgoCapDataloader3D/Ego_pose_stereo_cleaned.hdf5             training 2D and 3D
//   <root>/validation_v003_3D/images/franzi_01-cam<c>/frame-<f>.jpg
//   <root>/validation_v003_3D/dataset3D.mddd                           validation 3D
//   <root>/validation_v003_3D/cameraCalibration/stereo_c0<c>_f_calibration.txt
//   <root>/validation_v003_2D/dataset.txt                              validation 2D
//
// A sample is made as DatasetSource makes one (the same preprocessing, core's targets), in
// EgoCap's 18-joint order (core's egocap_skeleton()): 17 joint heatmaps, 16 PE limbs,
// pose_local_m 18×3. Conventions (reference §9; docs/datasets.md "EgoCap"):
// - 3D: mm → m; the training set's z is negated (the readers do both); the pose is used as given,
//   in camera 0's frame: EgoTAP sets the pelvis to 0 and takes that as the "local" pose (EgoCap
//   has no pelvis joint). Both views' targets use camera 0's pose (the cam1 transform is ignored).
// - Right view, training: the stored camera-1 image is mirrored; it is flipped back before
//   preprocessing and its 2D labels are used as they are.
// - Right view, validation: the image is used as stored; its 2D labels are mirrored
//   (x → 1280 − x) and left/right swapped (egocap_mirror_2d). The cam1 frame is cam0's − 85.
// - Either way the calibration describes the image as the sensor saw it; a half-size stored
//   image gets the calibration and labels scaled to it.
//
// Thread contract: load() is safe from several threads at once (SampleSource); the annotations
// and cameras are read once, in open().

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/core/sample.hpp>
#include <ego3dpose/core/targets.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

namespace ego3dpose::data {

struct EgoCapSourceOptions {
  preproc::PreprocConfig preproc;
  targets::ThetaSource theta = targets::ThetaSource::kPerView;
  targets::PeRepresentation pe_representation = targets::PeRepresentation::kTrig;
  // Empty: <root>/EgoCapDataloader3D/Ego_pose_stereo_cleaned.hdf5.
  std::string hdf5_path;
  // Empty: <root>/validation_v003_3D/cameraCalibration (EgoTAP reads both splits' from there).
  std::string calibration_dir;
  // Rows of the HDF5 file that make the training split (EgoTAP's train.txt: S1..S6).
  std::vector<int> train_subjects{1, 2, 3, 4, 5, 6};
};

class EgoCapSource final : public SampleSource {
 public:
  struct Frame {
    int subject = 0;
    std::array<int, 2> frame{};  // image frame number per camera
    std::array<std::string, 2> image_paths;
    // Per camera, sensor pixels (1280×1024) of the image as the sensor saw it, i.e. after the
    // right view's conventions above.
    std::array<std::vector<Eigen::Vector2d>, 2> joints_px;
    std::vector<Eigen::Vector3d> joints_m;  // 18, camera 0's frame, metres
    bool flip_right_image = false;          // the stored right image is mirrored (training)
  };

  // `split`: "train", or "validation" / "test" (one sequence, franzi_01 = S7, as in EgoTAP).
  // Throws DatasetError naming the file that is missing or bad, std::invalid_argument for an
  // unknown split.
  static std::unique_ptr<EgoCapSource> open(const std::string& root, const std::string& split,
                                            EgoCapSourceOptions options = {});

  // Cameras of the sensor images (the calibration files' size); `unannotated` as below.
  EgoCapSource(std::vector<Frame> frames, std::unique_ptr<CameraModel> left,
               std::unique_ptr<CameraModel> right, EgoCapSourceOptions options,
               size_t unannotated = 0);

  size_t size() const override { return frames_.size(); }
  // Throws DatasetError naming the image that is missing or bad.
  StereoSample load(size_t index) const override;
  const Frame& frame(size_t index) const { return frames_.at(index); }
  // Validation poses left out because dataset.txt lacks the 2D of one of their views.
  size_t unannotated() const { return unannotated_; }

 private:
  std::vector<Frame> frames_;
  std::unique_ptr<CameraModel> cameras_[2];
  EgoCapSourceOptions options_;
  size_t unannotated_ = 0;
};

}  // namespace ego3dpose::data
