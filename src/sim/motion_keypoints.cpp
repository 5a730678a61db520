#include <cmath>
#include <random>
#include <stdexcept>

#include <ego3dpose/core/gravity.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/core/targets.hpp>
#include <ego3dpose/sim/motion_keypoints.hpp>

namespace ego3dpose::sim {

KeypointSample keypoint_sample_from_ground_truth(const std::array<ViewGroundTruth, 2>& views) {
  const Skeleton& skeleton = unrealego_skeleton();
  const std::vector<int>& heatmap_joints = skeleton.heatmap_joints();
  KeypointSample s;
  for (size_t v = 0; v < 2; ++v) {
    for (int j : heatmap_joints) {
      const auto i = static_cast<size_t>(j);
      s.gt_uv[v].push_back(static_cast<float>(views[v].pts2d[i].x()));
      s.gt_uv[v].push_back(static_cast<float>(views[v].pts2d[i].y()));
      s.gt_state[v].push_back(!views[v].in_view[i]   ? JointViewState::kOutOfView
                              : views[v].occluded[i] ? JointViewState::kOccluded
                                                     : JointViewState::kVisible);
    }
  }
  std::vector<Eigen::Vector3d> local;
  for (const Eigen::Vector3d& p : views[0].p_joint_in_cam) {
    local.push_back(p - views[0].p_pelvis_in_cam);
    for (int k = 0; k < 3; ++k)
      s.pose_local_m.push_back(static_cast<float>(local.back()[k]));
  }
  s.limb_directions = targets::limb_orientations(skeleton, local);
  return s;
}

MotionKeypointStream::MotionKeypointStream(const SynthGenerator& generator,
                                           std::array<std::unique_ptr<CameraModel>, 2> cameras,
                                           Split split, int first_sequence, int stride,
                                           PoseAugmentation augmentation)
    : generator_(generator),
      cameras_(std::move(cameras)),
      split_(split),
      next_index_(first_sequence),
      stride_(stride),
      augmentation_(augmentation) {
  if (!cameras_[0] || !cameras_[1]) {
    throw std::invalid_argument("motion keypoints: both input camera models are needed");
  }
  if (stride_ < 1) throw std::invalid_argument("motion keypoints: stride must be at least 1");
  if (augmentation_.bone_noise_rad < 0.0 || augmentation_.head_turn_deg < 0.0 ||
      !(augmentation_.limb_swap >= 0.0 && augmentation_.limb_swap <= 1.0) ||
      !(augmentation_.random_arms >= 0.0 && augmentation_.random_arms <= 1.0)) {
    throw std::invalid_argument(
        "motion keypoints: bone noise and head turn must not be negative and the limb-swap and "
        "random-arms shares must lie in [0, 1]");
  }
}

Sequence MotionKeypointStream::augmented_sequence(int index) const {
  Sequence seq = generator_.make_sequence(index);
  if (!augmentation_.any()) return seq;
  std::mt19937_64 rng(0x5eed0f11f7ab1e5ULL ^
                      (static_cast<uint64_t>(index) * 0x9E3779B97F4A7C15ULL));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (u(rng) < augmentation_.limb_swap) {
    // A donor of the same split, so no other split's motion leaks into training.
    int donor = index + 1 + static_cast<int>(rng() % 100000);
    while (generator_.sequence_split(donor) != seq.split)
      ++donor;
    static constexpr std::array<Limbs, 4> kChoices = {Limbs::kLegs, Limbs::kArms, Limbs::kLeftArm,
                                                      Limbs::kRightArm};
    seq.clip = with_limbs_of(seq.clip, generator_.make_sequence(donor).clip,
                             kChoices[static_cast<size_t>(rng() % kChoices.size())]);
  }
  if (augmentation_.bone_noise_rad > 0.0)
    seq.clip = with_noise(seq.clip, augmentation_.bone_noise_rad, rng);
  if (augmentation_.head_turn_deg > 0.0) {
    std::normal_distribution<double> angle(0.0, augmentation_.head_turn_deg * M_PI / 180.0);
    const double yaw = angle(rng), pitch = angle(rng), roll = angle(rng);
    seq.clip = with_head_turned(
        seq.clip, Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                     Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                                     Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX())));
  }
  // Drawn last and only when asked for, so streams without it keep their draws.
  if (augmentation_.random_arms > 0.0 && u(rng) < augmentation_.random_arms) {
    static constexpr std::array<Limbs, 4> kArms = {Limbs::kArms, Limbs::kArms, Limbs::kLeftArm,
                                                   Limbs::kRightArm};
    seq.clip = with_random_arms(seq.clip, kArms[static_cast<size_t>(rng() % kArms.size())], rng);
  }
  return seq;
}

std::vector<KeypointSample> MotionKeypointStream::samples_of(const Sequence& seq) const {
  std::vector<KeypointSample> out;
  const StereoRig& rig = generator_.rig();
  for (size_t f = 0; f < seq.frame_indices.size(); ++f) {
    const BodyPose& pose = seq.clip.frames.at(seq.frame_indices[f]);
    const std::vector<Capsule> capsules = body_capsules(seq.subject, pose);
    const Eigen::Isometry3d T_world_from_device = world_from_head(pose) * seq.T_head_from_device;
    std::array<ViewGroundTruth, 2> views;
    Eigen::Matrix3d R_world_from_left = Eigen::Matrix3d::Identity();
    for (size_t eye = 0; eye < 2; ++eye) {
      const Eigen::Isometry3d T_world_from_cam =
          T_world_from_device * (eye == 0 ? rig.T_device_from_left : rig.T_device_from_right);
      views[eye] = compute_ground_truth(*cameras_[eye], T_world_from_cam, pose, capsules);
      if (eye == 0) R_world_from_left = T_world_from_cam.rotation();
    }
    KeypointSample s = keypoint_sample_from_ground_truth(views);
    const Eigen::Vector3f down = down_in_camera(R_world_from_left);
    s.down_left.assign(down.data(), down.data() + 3);
    s.category =
        seq.clip.unrealego_category.empty() ? seq.clip.category : seq.clip.unrealego_category;
    s.id = "motion/" + seq.relative_path() + "/frame_" + std::to_string(f);
    out.push_back(std::move(s));
  }
  return out;
}

std::vector<KeypointSample> MotionKeypointStream::next_sequence() {
  // Each index's split is a hash (about 80 / 10 / 10 %), so the loop ends.
  for (;;) {
    const int index = next_index_;
    next_index_ += stride_;
    if (generator_.sequence_split(index) == split_) return samples_of(augmented_sequence(index));
  }
}

}  // namespace ego3dpose::sim
