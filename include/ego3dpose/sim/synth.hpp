#pragma once
// The synthetic data generator: a motion library (mocap files and/or procedural motion), random
// subjects, environments and glasses mounts, rendered through the rig's cameras.
//
// Sequences are planned deterministically from (seed, sequence index), so any sequence can be
// (re)made on its own: generation is resumable and parallel. Splits are by motion and subject:
// every motion and every subject belongs to exactly one of train / validation / test, and takes
// named in `unseen_takes` to none of them but to a fourth split, unseen (docs/datasets.md
// "The unseen-motion benchmark").
//
// Thread contract: a SynthGenerator is immutable after construction; make_sequence and
// render_frame may run on several threads at once.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <ego3dpose/core/imu.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/sim/body.hpp>
#include <ego3dpose/sim/camera_effects.hpp>
#include <ego3dpose/sim/makehuman.hpp>
#include <ego3dpose/sim/mesh_body.hpp>
#include <ego3dpose/sim/name_pattern.hpp>
#include <ego3dpose/sim/photo_library.hpp>
#include <ego3dpose/sim/renderer.hpp>
#include <ego3dpose/sim/retarget.hpp>

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::sim {

// kUnseen: sequences of held-out takes (SynthConfig::unseen_takes) on the test split's subjects;
// nothing of those takes is in any other split.
enum class Split { kTrain, kValidation, kTest, kUnseen };
constexpr int kNumSplits = 4;
const char* split_name(Split split);  // "train", "validation", "test", "unseen"
// The split of a motion or subject identity (a stable hash: ~80 / 10 / 10 % of train /
// validation / test).
Split split_of(const std::string& identity);

struct SynthConfig {
  std::string rig;                       // rig file; "" = config/rigs/glasses-kb-1024.yaml
  std::string image_mode = "direct256";  // "direct256" or "native"
  std::string sensor = "1024x1024";      // native size: "1024x1024" or "1280x1024"
  double baseline_m = 0.0;  // > 0: move the cameras to this distance (about their midpoint)
  double fps = 30.0;
  int frames_per_sequence = 40;
  int frame_stride = 2;  // motion frames between dataset frames
  int subjects = 40;
  std::vector<std::string> motion_paths;  // BVH / DeepMimic files or folders; "" entries skipped
  double mocap_fraction = 0.7;            // share of sequences from files when there are any
  bool procedural = true;
  bool mirror = true;
  double speed_min = 0.8, speed_max = 1.25;
  double noise_rad = 0.02;
  // Held-out takes: motion files whose stem matches one of these glob patterns (e.g. "006_*",
  // every take of CMU subject 6) form the unseen split and are in no other (not in training's
  // frames, nor in the lifter's motion samples, which plan training-split sequences). A share
  // `unseen_fraction` of the sequences is drawn from them. Empty: no unseen split.
  std::vector<std::string> unseen_takes;
  double unseen_fraction = 0.1;
  // Share of the training split's takes that training may use (a take-count ablation: 0.25,
  // 0.5, 1); the others are dropped from every split. 1: all of them.
  double train_take_fraction = 1.0;
  // "capsules" (the default), "mesh": human-looking bodies, each subject one of body_meshes
  // (binary glTF, skinned on the UE mannequin skeleton: ../shared/data/body/*.glb), or "mixed":
  // each sequence is drawn with mesh bodies with probability mesh_fraction, else with capsules.
  // "makehuman": every subject its own MakeHuman body (shape, skin, outfit, shoes, hair; see
  // sim/makehuman.hpp) from the pack in `makehuman_pack` (../shared/data/body/makehuman). With
  // body: mixed, a share `makehuman_fraction` of the sequences is drawn with those bodies (after
  // the mesh share, from the same draw: 0, the default, leaves the mixed draw as it was).
  std::string body = "capsules";
  std::vector<std::string> body_meshes;
  double mesh_fraction = 0.5;  // body: mixed only
  std::string makehuman_pack;
  double makehuman_fraction = 0.0;  // body: mixed only
  HeadMount mount;
  SubjectOptions subject_options;
  bool augment = true;
  AugmentOptions augment_options;
  // Motion blur from head rotation, signal-dependent sensor noise and auto-exposure drift
  // (sim/camera_effects.hpp), applied with the augmentation; off unless `camera_effects.enabled`.
  CameraEffectsOptions camera_effects;
  // Photographs on the floors and walls of a share `photos.fraction` of the rooms and outdoor
  // scenes (sim/photo_library.hpp); none: the procedural textures alone.
  PhotoLibraryConfig photos;
  // The head-mounted IMU each sequence writes (imu0/data.csv; issue 35): sampled at `rate_hz`
  // along the device's path through the mount, with the errors of a BMI088-class part drawn
  // once per subject (core/imu.hpp).
  struct Imu {
    bool enabled = true;
    double rate_hz = 200.0;
  } imu;
  int threads = 2;

  void load(ConfigReader& reader);
};

// Everything that is fixed for one sequence.
struct Sequence {
  int index = 0;
  Split split = Split::kTrain;
  std::string motion_id;  // split identity of the motion
  MotionClip clip;        // retargeted to the subject, placed in the environment
  // The same motion without the per-frame pose noise (noise_rad), which the images show but a
  // head does not make: the IMU's path (imu.enabled only; empty otherwise).
  MotionClip imu_clip;
  Subject subject;
  int subject_index = 0;  // the subject's identity within the seed (its IMU errors, its mesh)
  Environment environment;
  Eigen::Isometry3d T_head_from_device = Eigen::Isometry3d::Identity();
  int body_mesh = -1;                 // index into body_meshes; −1: capsules
  bool makehuman_body = false;        // drawn as the subject's MakeHuman body
  std::vector<size_t> frame_indices;  // clip frames used, one per dataset frame
  // Relative folder like UnrealEgo's: <environment>/<subject>/<category>/<motion>_<index>.
  std::string relative_path() const;
};

struct RenderedFrame {
  std::array<cv::Mat, 2> images;  // BGR, render size
  std::array<cv::Mat, 2> labels;  // capsule index per pixel (when asked for)
  std::array<ViewGroundTruth, 2> views;
  Eigen::Isometry3d T_world_from_device = Eigen::Isometry3d::Identity();
  BodyPose pose;
  double ground_z = 0.0;
};

class SynthGenerator {
 public:
  // `render_left/right`: the models of the images to render (the rig's own for "native", the
  // preprocessed 256×256 model for "direct256"; the caller derives them with preproc so the
  // crop is the serving crop).
  SynthGenerator(const SynthConfig& config, const StereoRig& rig,
                 std::unique_ptr<CameraModel> render_left,
                 std::unique_ptr<CameraModel> render_right, uint64_t seed);

  Sequence make_sequence(int index) const;
  // The split make_sequence(index) assigns, without planning the sequence.
  Split sequence_split(int index) const;
  RenderedFrame render_frame(const Sequence& sequence, size_t frame, bool with_labels = false,
                             bool augment = true) const;
  // What the subject's IMU (config.imu) reports from the sequence's first frame to frame
  // `frames - 1`, on the frames' timeline (frame f at 1e9 · f · frame_stride / fps ns): the
  // device's path is a spline through the clip's poses (every motion frame, not only the
  // dataset's), so rates and accelerations are defined between frames.
  std::vector<ImuSample> imu_samples(const Sequence& sequence, size_t frames) const;

  const CameraModel& render_camera(int eye) const {
    return rays_[static_cast<size_t>(eye)]->camera();
  }
  const StereoRig& rig() const { return rig_; }
  size_t library_size() const { return library_.size(); }
  // Stems of the library's held-out takes (the unseen split's), sorted.
  std::vector<std::string> unseen_take_ids() const;
  // Stems of the library's takes in a split (train, validation, test or unseen), sorted.
  std::vector<std::string> take_ids(Split split) const;
  const SynthConfig& config() const { return config_; }

 private:
  struct LibraryClip {
    std::string id;  // file stem (split identity)
    Split split = Split::kTrain;
    SourceMotion motion;
    const JointMap* map = nullptr;
    std::string category, unrealego_category;
  };
  void load_library();
  enum class BodyLook { kCapsules, kMesh, kMakeHuman };
  BodyLook body_look(int sequence_index) const;
  void apply_camera_effects(const Sequence& seq, size_t frame, int eye,
                            const Eigen::Isometry3d& T_world_from_cam, cv::Mat& image) const;
  bool has_unseen_ = false;  // some library clip is held out (the unseen split is drawn)

  SynthConfig config_;
  StereoRig rig_;
  std::array<std::unique_ptr<CameraRays>, 2> rays_;
  std::array<cv::Mat, 2> masks_;
  std::array<std::unique_ptr<RotationBlur>, 2> rotation_blur_;  // camera_effects only
  PhotoLibrary photos_;                                         // photos.fraction > 0 only
  uint64_t seed_;
  std::vector<JointMap> maps_;
  std::vector<LibraryClip> library_;
  std::vector<MeshBody> meshes_;
  std::unique_ptr<MakeHumanBodyCache> makehuman_;  // body: makehuman (or mixed with a share)
};

// Native camera model for a sensor name: the rig camera itself ("1024x1024"), or padded
// horizontally to 1280×1024 (EgoCap's sensor size) with the same lens.
std::unique_ptr<CameraModel> sensor_camera(const CameraModel& rig_camera,
                                           const std::string& sensor);

}  // namespace ego3dpose::sim
