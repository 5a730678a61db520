#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/publish/vmc.hpp>

namespace ego3dpose::publish {

namespace {

void append_big_endian(std::string& out, uint32_t v) {
  const char bytes[4] = {static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                         static_cast<char>(v >> 8), static_cast<char>(v)};
  out.append(bytes, 4);
}

// OSC string: the bytes, a NUL, then NULs up to a multiple of 4.
void append_osc_string(std::string& out, std::string_view s) {
  out += s;
  out.append(4 - s.size() % 4, '\0');
}

void append_osc_float(std::string& out, float value) {
  uint32_t bits = 0;
  std::memcpy(&bits, &value, sizeof(bits));
  append_big_endian(out, bits);
}

// The in-place encoders of the per-pose path: `out` keeps its capacity from the last pose.
void write_bone_message(std::string& out, std::string_view address, std::string_view name,
                        const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  out.clear();
  append_osc_string(out, address);
  append_osc_string(out, ",sfffffff");
  append_osc_string(out, name);
  for (double v : {p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()})
    append_osc_float(out, static_cast<float>(v));
}

void begin_bundle(std::string& out) {
  out.clear();
  append_osc_string(out, "#bundle");
  append_big_endian(out, 0);  // time tag 1: "immediately"
  append_big_endian(out, 1);
}

void add_to_bundle(std::string& bundle, const std::string& message) {
  append_big_endian(bundle, static_cast<uint32_t>(message.size()));
  bundle += message;
}

// The next datagram buffer of `frame`, cleared (grown only the first time).
std::string& next_packet(VmcFrame& frame) {
  if (frame.count == frame.packets.size()) frame.packets.emplace_back();
  std::string& packet = frame.packets[frame.count++];
  packet.clear();
  return packet;
}

}  // namespace

void VmcConfig::load(ConfigReader& reader) {
  reader.get("enabled", enabled);
  reader.get("host", host);
  reader.check(!host.empty(), "host", "must not be empty");
  reader.get("port", port);
  reader.check(port >= 1 && port <= 65535, "port", "must be a UDP port 1..65535");
  reader.get("bundle", bundle);
  reader.get("root_yaw_flip", root_yaw_flip);
}

YAML::Node VmcConfig::to_yaml() const {
  YAML::Node node;
  node["enabled"] = enabled;
  node["host"] = host;
  node["port"] = port;
  node["bundle"] = bundle;
  node["root_yaw_flip"] = root_yaw_flip;
  return node;
}

OscWriter::OscWriter(std::string address) : address_(std::move(address)) {}

OscWriter& OscWriter::add(int32_t value) {
  tags_ += 'i';
  append_big_endian(arguments_, static_cast<uint32_t>(value));
  return *this;
}

OscWriter& OscWriter::add(float value) {
  tags_ += 'f';
  append_osc_float(arguments_, value);
  return *this;
}

OscWriter& OscWriter::add(const std::string& value) {
  tags_ += 's';
  append_osc_string(arguments_, value);
  return *this;
}

std::string OscWriter::bytes() const {
  std::string out;
  append_osc_string(out, address_);
  append_osc_string(out, tags_);
  out += arguments_;
  return out;
}

std::string osc_bundle(const std::vector<std::string>& messages) {
  std::string out;
  begin_bundle(out);
  for (const std::string& m : messages)
    add_to_bundle(out, m);
  return out;
}

void encode_vmc_frame(const HumanoidPose& pose, double time_s, const VmcConfig& receiver,
                      VmcFrame& out) {
  constexpr size_t kMessages = 3 + kNumHumanoidBones;
  out.messages.resize(kMessages);
  std::string& ok = out.messages[0];
  ok.clear();
  append_osc_string(ok, "/VMC/Ext/OK");
  append_osc_string(ok, ",i");
  append_big_endian(ok, 1);
  std::string& time = out.messages[1];
  time.clear();
  append_osc_string(time, "/VMC/Ext/T");
  append_osc_string(time, ",f");
  append_osc_float(time, static_cast<float>(time_s));
  const Eigen::Quaterniond root =
      receiver.root_yaw_flip ? Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()))
                             : Eigen::Quaterniond::Identity();
  write_bone_message(out.messages[2], "/VMC/Ext/Root/Pos", "root", Eigen::Vector3d::Zero(), root);
  for (int b = 0; b < kNumHumanoidBones; ++b) {
    const auto bone = static_cast<HumanoidBone>(b);
    const auto i = static_cast<size_t>(b);
    write_bone_message(out.messages[3 + i], "/VMC/Ext/Bone/Pos", bone_name(bone),
                       pose.local_position[i], pose.local_rotation[i]);
  }

  out.count = 0;
  if (!receiver.bundle) {
    for (const std::string& m : out.messages)
      next_packet(out) += m;
    return;
  }
  // Greedy packing: a bundle costs 16 bytes of header and 4 per element.
  std::string* bundle = nullptr;
  for (const std::string& m : out.messages) {
    if (bundle == nullptr || bundle->size() + 4 + m.size() > kMaxPacketBytes) {
      bundle = &next_packet(out);
      begin_bundle(*bundle);
    }
    add_to_bundle(*bundle, m);
  }
}

std::vector<std::string> encode_vmc_frame(const HumanoidPose& pose, double time_s,
                                          const VmcConfig& receiver) {
  VmcFrame frame;
  encode_vmc_frame(pose, time_s, receiver, frame);
  frame.packets.resize(frame.count);
  return std::move(frame.packets);
}

VmcSender::VmcSender(const VmcConfig& config, const Eigen::Matrix3d& avatar_from_camera)
    : config_(config), avatar_from_camera_(avatar_from_camera) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* found = nullptr;
  const std::string port = std::to_string(config_.port);
  const int rc = ::getaddrinfo(config_.host.c_str(), port.c_str(), &hints, &found);
  if (rc != 0 || found == nullptr) {
    throw std::runtime_error("vmc.host '" + config_.host + "': " + ::gai_strerror(rc));
  }
  const auto* raw = reinterpret_cast<const unsigned char*>(found->ai_addr);
  address_.assign(raw, raw + found->ai_addrlen);
  fd_ = ::socket(found->ai_family, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  ::freeaddrinfo(found);
  if (fd_ < 0) throw std::runtime_error(std::string("vmc: socket: ") + std::strerror(errno));
}

VmcSender::VmcSender(const VmcConfig& config, const Eigen::Matrix3d& avatar_from_camera,
                     const Eigen::Matrix3d& device_from_camera)
    : VmcSender(config, avatar_from_camera) {
  device_from_camera_ = device_from_camera;
}

VmcSender::~VmcSender() {
  if (fd_ >= 0) ::close(fd_);
}

void VmcSender::send(const PoseFrame& pose) {
  if (!pose.valid) return;
  if (first_capture_ns_ < 0) first_capture_ns_ = pose.times.capture_ns;
  const double time_s = 1e-9 * static_cast<double>(pose.times.capture_ns - first_capture_ns_);
  HumanoidPose humanoid;
  if (device_from_camera_ && pose.has_down()) {
    const Eigen::Vector3d down_in_camera =
        device_from_camera_->transpose() *
        Eigen::Vector3d(static_cast<double>(pose.down_device[0]),
                        static_cast<double>(pose.down_device[1]),
                        static_cast<double>(pose.down_device[2]));
    const Eigen::Matrix3d upright =
        gravity_aligned_avatar_from_camera(down_in_camera, *device_from_camera_);
    const Eigen::Quaterniond head = head_in_avatar(upright, *device_from_camera_);
    humanoid = solve_humanoid(pose, upright, &head);
  } else {
    humanoid = solve_humanoid(pose, avatar_from_camera_);
  }
  encode_vmc_frame(humanoid, time_s, config_, frame_);
  for (size_t i = 0; i < frame_.count; ++i) {
    const std::string& packet = frame_.packets[i];
    const ssize_t n = ::sendto(fd_, packet.data(), packet.size(), MSG_NOSIGNAL,
                               reinterpret_cast<const sockaddr*>(address_.data()),
                               static_cast<socklen_t>(address_.size()));
    // EAGAIN (buffer full) or ECONNREFUSED (an ICMP error from an earlier datagram: nobody is
    // listening yet): the datagram is lost, as UDP allows.
    if (n == static_cast<ssize_t>(packet.size()))
      ++sent_;
    else
      ++dropped_;
  }
}

}  // namespace ego3dpose::publish
