#pragma once
// VMC protocol output (OSC over UDP) as a Performer: avatar software (VSeeFace, Warudo, VNyan,
// EVMC4U in Unity) receives the humanoid bone rotations of every pose (docs/clients.md).
//
// Per pose: /VMC/Ext/OK 1, /VMC/Ext/T <time s>, /VMC/Ext/Root/Pos "root" p q, and
// /VMC/Ext/Bone/Pos <bone> p q for every bone of publish::HumanoidBone, with the local
// positions and rotations of solve_humanoid (Unity axes, quaternions x y z w). Bundled (OSC
// bundles of at most kMaxPacketBytes each, so no datagram is fragmented) or one datagram per
// message, per receiver.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include <ego3dpose/core/pose_frame.hpp>
#include <ego3dpose/publish/humanoid.hpp>

namespace YAML {
class Node;
}

namespace ego3dpose {
class ConfigReader;
}

namespace ego3dpose::publish {

inline constexpr size_t kMaxPacketBytes = 1400;

// The `vmc` section of config/ego3dpose.yaml: where to send, and how that receiver wants it.
struct VmcConfig {
  bool enabled = true;
  std::string host = "127.0.0.1";  // an IPv4/IPv6 address or a host name
  int port = 39539;                // the VMC default of VSeeFace, Warudo and VNyan
  bool bundle = true;              // OSC bundles (false: one datagram per message)
  bool root_yaw_flip = false;      // turn the avatar 180° about up (for a mirrored view)

  void load(ConfigReader& reader);
  YAML::Node to_yaml() const;
};

// One OSC message or bundle, encoded (OSC 1.0: big-endian, 4-byte aligned strings).
class OscWriter {
 public:
  explicit OscWriter(std::string address);
  OscWriter& add(int32_t value);
  OscWriter& add(float value);
  OscWriter& add(const std::string& value);
  // The encoded message: address, type tags, arguments.
  std::string bytes() const;

 private:
  std::string address_;
  std::string tags_ = ",";
  std::string arguments_;
};

// Wraps encoded messages in one bundle with the "immediately" time tag.
std::string osc_bundle(const std::vector<std::string>& messages);

// One pose's datagrams in buffers that are reused from pose to pose: once their capacity has
// grown (the first pose), encoding into them allocates nothing.
struct VmcFrame {
  std::vector<std::string> messages;  // the encoded OSC messages
  std::vector<std::string> packets;   // the first `count` are the datagrams to send
  size_t count = 0;
};

// The datagrams of one pose for one receiver: bundles of at most kMaxPacketBytes, or one per
// message when the receiver does not take bundles.
void encode_vmc_frame(const HumanoidPose& pose, double time_s, const VmcConfig& receiver,
                      VmcFrame& out);
std::vector<std::string> encode_vmc_frame(const HumanoidPose& pose, double time_s,
                                          const VmcConfig& receiver);

// Sends every pose to the configured receiver over UDP. Never blocks (a full socket buffer
// drops the datagram and counts it); a receiver that is not running costs nothing.
// Thread contract: thread-bound (the pipeline's publishing thread).
class VmcSender {
 public:
  // `avatar_from_camera`: see publish::avatar_from_camera. Throws std::runtime_error naming a
  // host that does not resolve.
  VmcSender(const VmcConfig& config, const Eigen::Matrix3d& avatar_from_camera);
  // With the rig's camera mounting (`device_from_camera`: T_device_from_left's rotation): a pose
  // that knows down (PoseFrame::down_device) stands the avatar upright and turns its head as the
  // headset is turned (gravity_aligned_avatar_from_camera, head_in_avatar); one that does not
  // falls back to avatar_from_camera(device_from_camera).
  VmcSender(const VmcConfig& config, const Eigen::Matrix3d& avatar_from_camera,
            const Eigen::Matrix3d& device_from_camera);
  ~VmcSender();
  VmcSender(const VmcSender&) = delete;
  VmcSender& operator=(const VmcSender&) = delete;

  // Poses marked invalid (no signal) are not sent: the avatar holds its last pose.
  void send(const PoseFrame& pose);
  uint64_t datagrams_sent() const { return sent_; }
  uint64_t datagrams_dropped() const { return dropped_; }

 private:
  VmcConfig config_;
  Eigen::Matrix3d avatar_from_camera_;
  std::optional<Eigen::Matrix3d> device_from_camera_;
  int fd_ = -1;
  std::vector<unsigned char> address_;  // the resolved sockaddr
  int64_t first_capture_ns_ = -1;
  VmcFrame frame_;  // reused: sending allocates nothing per pose
  uint64_t sent_ = 0, dropped_ = 0;
};

}  // namespace ego3dpose::publish
