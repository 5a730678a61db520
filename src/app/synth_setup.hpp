#pragma once
// The synthetic generator as `ego3dpose synth` builds it from a synth config (motion paths and
// the rig resolved against the config's folder, the render cameras of the image mode), shared
// with the lifter's motion source so that both plan exactly the same sequences.

#include <array>
#include <memory>
#include <string>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/data/unrealego_format.hpp>
#include <ego3dpose/model/lifter_geometry.hpp>
#include <ego3dpose/sim/motion_keypoints.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::app {

struct SynthSetup {
  std::string config_path;  // the file read; empty when the defaults were used
  sim::SynthConfig config;
  StereoRig rig;  // the rig file's, before SynthGenerator's baseline override
  std::array<std::unique_ptr<CameraModel>, 2> render;  // models of the images rendered
};

// `config_path` empty: config/synth/default.yaml. `rig_override`, when not empty, replaces the
// config's `rig:` (a path as given, relative to the working folder): the same motion, subjects
// and splits through another rig. Throws ConfigError naming a missing file.
SynthSetup load_synth_setup(const std::string& config_path, const std::string& rig_override = "");

// The models of the S×S network inputs that preprocessing makes from images of `stored`
// (the data loader's crop, so lifter geometry and loader agree).
std::unique_ptr<CameraModel> network_input_camera(const CameraModel& stored, int eye,
                                                  int image_size);

// The ray table (grid × grid per view) of the S×S network inputs made from images of these
// cameras: what the lifter sees, and what two rigs must share for one model to serve both.
model::LifterGeometry network_input_rays(const CameraModel& stored_left,
                                         const CameraModel& stored_right,
                                         const Eigen::Isometry3d& T_left_from_right, int image_size,
                                         int grid);

// The pose augmentation a config section asks for (bone_noise_rad, limb_swap, head_turn_deg,
// random_arms; sim::PoseAugmentation): the lifter's `motion` and stage 1's `data.stream`. Throws
// ConfigError naming the key of a value out of range.
sim::PoseAugmentation read_pose_augmentation(ConfigReader& section);

// The sim's ground truth of one rendered frame as a dataset record (the joints UnrealEgo's JSON
// names, plus the pelvis), as `synth` writes it; `width`×`height`: the rendered images' size.
data::FrameRecord frame_record(const sim::Sequence& seq, const sim::RenderedFrame& frame, int width,
                               int height, int64_t timestamp_ns);

}  // namespace ego3dpose::app
