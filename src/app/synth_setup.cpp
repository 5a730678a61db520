#include "synth_setup.hpp"

#include <filesystem>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/retarget.hpp>

namespace ego3dpose::app {

namespace fs = std::filesystem;

namespace {

std::string resolve(const std::string& path, const fs::path& base) {
  if (path.empty() || fs::path(path).is_absolute()) return path;
  return (base / path).lexically_normal().string();
}

}  // namespace

SynthSetup load_synth_setup(const std::string& path, const std::string& rig_override) {
  SynthSetup s;
  fs::path config_dir = sim::default_synth_config_dir();
  const std::string config_path = path.empty() ? (config_dir / "default.yaml").string() : path;
  if (fs::exists(config_path)) {
    ConfigReader reader = ConfigReader::from_file(config_path);
    s.config.load(reader);
    reader.warn_unknown_keys();
    config_dir = fs::path(config_path).parent_path();
    s.config_path = config_path;
  } else if (!path.empty()) {
    throw ConfigError(config_path + ": no such config file");
  }
  for (auto& p : s.config.motion_paths)
    p = resolve(p, config_dir);
  for (auto& p : s.config.body_meshes)
    p = resolve(p, config_dir);
  for (auto* list : {&s.config.photos.floors, &s.config.photos.grounds, &s.config.photos.walls,
                     &s.config.photos.skies}) {
    for (auto& p : *list)
      p = resolve(p, config_dir);
  }
  s.config.makehuman_pack = resolve(s.config.makehuman_pack, config_dir);
  if (!rig_override.empty()) s.config.rig = fs::absolute(rig_override).lexically_normal().string();
  s.config.rig =
      s.config.rig.empty()
          ? (fs::path(sim::default_synth_config_dir()) / ".." / "rigs" / "glasses-kb-1024.yaml")
                .lexically_normal()
                .string()
          : resolve(s.config.rig, config_dir);
  s.rig = load_rig(s.config.rig);
  std::array<std::unique_ptr<CameraModel>, 2> native = {
      sim::sensor_camera(*s.rig.left, s.config.sensor),
      sim::sensor_camera(*s.rig.right, s.config.sensor)};
  for (size_t e = 0; e < 2; ++e) {
    if (s.config.image_mode == "direct256") {
      const preproc::PreprocConfig pc;
      s.render[e] = preproc::ViewPreprocessor(preproc::plan_egocap_crop(*native[e], 256, false), pc)
                        .output_camera(*native[e]);
    } else {
      s.render[e] = native[e]->clone();
    }
  }
  return s;
}

std::unique_ptr<CameraModel> network_input_camera(const CameraModel& stored, int eye,
                                                  int image_size) {
  preproc::PreprocConfig pc;
  pc.output_size = image_size;
  const bool flip = eye == 0 ? pc.flip_left : pc.flip_right;
  return preproc::ViewPreprocessor(preproc::plan_egocap_crop(stored, image_size, flip), pc)
      .output_camera(stored);
}

// The sim's ground truth as a dataset record (the joints UnrealEgo's JSON names, plus pelvis).
model::LifterGeometry network_input_rays(const CameraModel& stored_left,
                                         const CameraModel& stored_right,
                                         const Eigen::Isometry3d& T_left_from_right, int image_size,
                                         int grid) {
  return model::LifterGeometry::from_cameras(*network_input_camera(stored_left, 0, image_size),
                                             *network_input_camera(stored_right, 1, image_size),
                                             T_left_from_right, grid);
}

data::FrameRecord frame_record(const sim::Sequence& seq, const sim::RenderedFrame& frame, int width,
                               int height, int64_t timestamp_ns) {
  data::FrameRecord r;
  r.has_visibility = true;
  r.ground_z_m = 0.0;
  r.T_world_from_device = frame.T_world_from_device;
  r.category = seq.clip.category;
  r.unrealego_category = seq.clip.unrealego_category;
  r.subject = seq.subject.id;
  r.environment = seq.environment.name;
  r.motion = seq.motion_id;
  r.image_width = width;
  r.image_height = height;
  r.timestamp_ns = timestamp_ns;
  const Skeleton& skeleton = unrealego_skeleton();
  const auto& body = sim::unrealego_body_joints();
  for (int v = 0; v < 2; ++v)
    r.T_world_from_cam[static_cast<size_t>(v)] =
        frame.views[static_cast<size_t>(v)].T_world_from_cam;
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    data::JointRecord jr;
    const auto i = static_cast<size_t>(j);
    jr.trans = frame.pose.p_world[static_cast<size_t>(body[i])];
    for (size_t v = 0; v < 2; ++v) {
      jr.pts3d[v] = frame.views[v].p_joint_in_cam[i];
      jr.pts2d[v] = frame.views[v].pts2d[i];
      jr.in_view[v] = frame.views[v].in_view[i];
      jr.occluded[v] = frame.views[v].occluded[i];
    }
    r.joints[skeleton.joint(j).name] = jr;
  }
  data::JointRecord pelvis;
  pelvis.trans = frame.pose.p_world[sim::kPelvis];
  for (size_t v = 0; v < 2; ++v) {
    pelvis.pts3d[v] = frame.views[v].p_pelvis_in_cam;
    pelvis.pts2d[v] = frame.views[v].pelvis_2d;
  }
  r.joints["pelvis"] = pelvis;
  return r;
}

sim::PoseAugmentation read_pose_augmentation(ConfigReader& section) {
  sim::PoseAugmentation augmentation;
  section.get("bone_noise_rad", augmentation.bone_noise_rad);
  section.check(augmentation.bone_noise_rad >= 0.0, "bone_noise_rad", "must not be negative");
  section.get("head_turn_deg", augmentation.head_turn_deg);
  section.check(augmentation.head_turn_deg >= 0.0, "head_turn_deg", "must not be negative");
  section.get("limb_swap", augmentation.limb_swap);
  section.check(augmentation.limb_swap >= 0.0 && augmentation.limb_swap <= 1.0, "limb_swap",
                "must lie in [0, 1]");
  section.get("random_arms", augmentation.random_arms);
  section.check(augmentation.random_arms >= 0.0 && augmentation.random_arms <= 1.0, "random_arms",
                "must lie in [0, 1]");
  return augmentation;
}

}  // namespace ego3dpose::app
