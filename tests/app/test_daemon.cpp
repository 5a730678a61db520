// End to end on loopback: the real ego3dposed process replays a recorded sequence with a real
// (small, untrained) checkpoint, and clients over binary TCP and WebSocket receive every pose in
// order, equal to running the PoseEstimator directly on the same frames.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <opencv2/core.hpp>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/imu.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/data/euroc.hpp>
#include <ego3dpose/data/imu_csv.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/nn/networks.hpp>
#include <ego3dpose/model/pose_estimator.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/publish/client.hpp>
#include <ego3dpose/publish/humanoid.hpp>

#include "model/model_test_util.hpp"
#include "support/avatar_poses.hpp"
#include "support/fake_systemd.hpp"
#include "support/ports.hpp"
#include "support/sequences.hpp"
#include "support/temp_dir.hpp"
#include "support/ws_client.hpp"

namespace ego3dpose {
namespace {

using namespace std::chrono_literals;

constexpr int kImageSize = 64;
constexpr int kFrames = 6;

StereoRig small_rig() {
  KannalaBrandtCamera::Params p;
  p.width = p.height = kImageSize;
  p.fx = p.fy = 19.3;
  p.cx = p.cy = 31.5;
  p.image_circle_radius = 32;
  StereoRig rig;
  rig.name = "e2e";
  rig.left = std::make_unique<KannalaBrandtCamera>(p);
  rig.right = std::make_unique<KannalaBrandtCamera>(p);
  rig.T_device_from_left.translation() = Eigen::Vector3d(-0.05, 0, 0);
  rig.T_device_from_right.translation() = Eigen::Vector3d(0.05, 0, 0);
  return rig;
}

// The presets' components at tiny widths, 64×64 input: quick to load and run.
model::ModelConfig tiny_model() {
  return model::test_util::tiny_config();
}

struct Fixture {
  test::TempDir dir;
  std::string sequence;
  std::string checkpoint;
  std::string config;
  uint16_t tcp_port = 0, json_port = 0, ws_port = 0;
  std::vector<std::array<cv::Mat, 2>> frames;

  Fixture() {
    sequence = dir.file("sequence");
    const StereoRig rig = small_rig();
    data::EurocWriter writer(sequence, rig);
    std::mt19937 rng(7);
    for (int i = 0; i < kFrames; ++i) {
      std::array<cv::Mat, 2> pair;
      for (auto& image : pair) {
        image = cv::Mat(kImageSize, kImageSize, CV_8UC3);
        cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
      }
      writer.write_frame(1'000'000'000LL + i * 33'333'333LL, pair[0], pair[1]);
      frames.push_back(pair);
    }
    writer.finish();

    torch::manual_seed(3);
    model::Ego3DPoseNet net(tiny_model());
    model::CheckpointInfo info;
    info.model = tiny_model();
    info.stage = "untrained";
    checkpoint = dir.file("tiny.ckpt");
    model::save_model(checkpoint, info, net);

    const std::vector<uint16_t> ports = test::free_ports(3);
    tcp_port = ports[0];
    json_port = ports[1];
    ws_port = ports[2];
    config = dir.write("ego3dpose.yaml", "rig: " + std::string(EGO3DPOSE_SOURCE_DIR) +
                                             "/config/rigs/glasses-kb-1024.yaml\n"
                                             "preproc: {output_size: 64}\n"
                                             "capture:\n  source: replay_euroc\n  replay: {path: " +
                                             sequence +
                                             ", rate: 10, loop: true}\n"
                                             "model: {checkpoint: " +
                                             checkpoint +
                                             ", threads: 1, warmup_runs: 1}\n"
                                             "publish: {tcp_port: " +
                                             std::to_string(tcp_port) +
                                             ", json_port: " + std::to_string(json_port) +
                                             ", websocket_port: " + std::to_string(ws_port) +
                                             ", queue_depth: 64}\n"
                                             "pipeline: {status_period_ms: 200}\n"
                                             // No test sends to the avatar apps' default port.
                                             "vmc: {enabled: false}\n");
  }
};

// A VMC receiver on a free loopback UDP port: what an avatar app would get.
class UdpReceiver {
 public:
  UdpReceiver() : fd_(::socket(AF_INET, SOCK_DGRAM, 0)) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port = ntohs(a.sin_port);
    timeval timeout{5, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  }
  ~UdpReceiver() { ::close(fd_); }
  // One datagram, or "" after 5 s of silence.
  std::string receive() {
    std::string buffer(65536, '\0');
    const ssize_t n = ::recv(fd_, buffer.data(), buffer.size(), 0);
    buffer.resize(n > 0 ? static_cast<size_t>(n) : 0);
    return buffer;
  }
  uint16_t port = 0;

 private:
  int fd_;
};

// The daemon as a child process, told where "systemd" listens.
class Daemon {
 public:
  Daemon(const std::vector<std::string>& args, const std::string& notify_socket) {
    pid_ = ::fork();
    if (pid_ == 0) {
      ::setenv("NOTIFY_SOCKET", notify_socket.c_str(), 1);
      std::vector<char*> argv;
      std::string bin = EGO3DPOSED_BIN;
      argv.push_back(bin.data());
      std::vector<std::string> copy = args;
      for (auto& a : copy)
        argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(bin.c_str(), argv.data());
      ::_exit(127);
    }
  }
  ~Daemon() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  // SIGTERM, then the exit code (or -1 if it did not exit within the timeout).
  int terminate(std::chrono::seconds timeout) {
    ::kill(pid_, SIGTERM);
    return wait(timeout);
  }
  int wait(std::chrono::seconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      ::usleep(10'000);
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
};

TEST(Daemon, ReplaysASequenceToTcpAndWebSocketClientsInOrder) {
  Fixture f;
  test::FakeSystemd systemd(f.dir.file("notify.sock"));
  UdpReceiver vmc;
  Daemon daemon({"--config", f.config, "--vmc", "127.0.0.1:" + std::to_string(vmc.port)},
                systemd.path());
  ASSERT_TRUE(systemd.wait_for("READY=1", 60s)) << "the daemon never became ready";
  // --vmc turns VMC on at the address given (the config has it off).
  EXPECT_NE(vmc.receive().find("/VMC/Ext/"), std::string::npos) << "no VMC datagram arrived";

  auto tcp = publish::PoseClient::connect("127.0.0.1", f.tcp_port, 5s);
  test::WsClient ws(f.ws_port);
  std::string text;
  ASSERT_FALSE(ws.read(text));  // hello
  ASSERT_TRUE(
      std::holds_alternative<publish::HelloMessage>(publish::decode_server_json(text).value()));

  constexpr int kPoses = 12;  // two loops of the sequence
  std::vector<PoseFrame> from_tcp, from_ws;
  while (from_tcp.size() < kPoses) {
    auto pose = tcp->read_pose(5s);
    ASSERT_TRUE(pose.ok()) << pose.error();
    from_tcp.push_back(pose.value());
  }
  while (from_ws.size() < kPoses) {
    ASSERT_FALSE(ws.read(text));
    auto message = publish::decode_server_json(text);
    ASSERT_TRUE(message.ok()) << message.error();
    if (auto* pose = std::get_if<PoseFrame>(&message.value())) from_ws.push_back(*pose);
  }

  // Every pose, in order: both transports got the same poses over the span both listened to
  // (the pipeline itself may drop a frame on a loaded machine; no client may lose one).
  std::vector<uint64_t> tcp_sequences, ws_sequences;
  for (const auto& pose : from_tcp)
    tcp_sequences.push_back(pose.sequence);
  for (const auto& pose : from_ws)
    ws_sequences.push_back(pose.sequence);
  EXPECT_TRUE(std::is_sorted(tcp_sequences.begin(), tcp_sequences.end()));
  EXPECT_TRUE(std::is_sorted(ws_sequences.begin(), ws_sequences.end()));
  const test::SharedSpan shared = test::shared_span(tcp_sequences, ws_sequences);
  EXPECT_GE(shared.a.size(), kPoses / 2u);
  EXPECT_EQ(shared.a, shared.b) << "one transport lost poses the other received";

  // The right content: the estimator run here on the same frames gives the same joints.
  model::PoseEstimatorConfig ec;
  ec.checkpoint = f.checkpoint;
  ec.threads = 1;
  model::PoseEstimator estimator(ec);
  const data::EurocSequence recorded = data::read_euroc(f.sequence);
  preproc::PreprocConfig pc;
  pc.output_size = kImageSize;
  preproc::StereoPreprocessor pre(recorded.rig, pc);
  std::vector<float> input(pre.output_floats());
  auto check = [&](const PoseFrame& pose, double tolerance) {
    const auto& pair = f.frames[pose.sequence % kFrames];
    ASSERT_EQ(pre.run(pair[0], pair[1], preproc::ChannelOrder::kBgr, input.data()),
              preproc::Status::kOk);
    const model::PoseEstimate expected = estimator.estimate(input.data());
    for (size_t k = 0; k < expected.joints_m.size(); ++k) {
      EXPECT_NEAR(pose.joints_m[k], expected.joints_m[k], tolerance) << "seq " << pose.sequence;
    }
    EXPECT_TRUE(pose.valid);
  };
  for (const auto& pose : from_tcp)
    check(pose, 1e-6);  // binary: float32 as computed
  for (const auto& pose : from_ws)
    check(pose, 1e-5);  // JSON: decimal text

  EXPECT_EQ(daemon.terminate(15s), 0) << "SIGTERM must stop the daemon cleanly";
}

// ---- VMC with the headset's IMU: the avatar stands upright while the wearer looks down ----------

// A checkpoint whose network outputs `joints_m` (camera axes, metres) whatever it sees: the pose
// decoder's weights zero, its bias the pose in the network's units.
std::string fixed_pose_checkpoint(const test::TempDir& dir, const std::vector<float>& joints_m) {
  torch::manual_seed(5);
  const model::ModelConfig config = tiny_model();
  model::Ego3DPoseNet net(config);
  {
    torch::NoGradGuard no_grad;
    net->autoencoder->pose_decoder->out->weight.zero_();
    auto& bias = net->autoencoder->pose_decoder->out->bias;
    for (size_t i = 0; i < joints_m.size(); ++i)
      bias[static_cast<int64_t>(i)] =
          joints_m[i] / static_cast<float>(config.normalisation.pose_unit_m);
  }
  model::CheckpointInfo info;
  info.model = config;
  info.stage = "untrained";
  const std::string path = dir.file("fixed-pose.ckpt");
  model::save_model(path, info, net);
  return path;
}

// Every bone's local rotation in one VMC datagram (an OSC bundle of /VMC/Ext/Bone/Pos messages,
// big-endian: name, position x y z, quaternion x y z w).
std::map<std::string, Eigen::Quaterniond> vmc_bone_rotations(const std::string& datagram) {
  std::map<std::string, Eigen::Quaterniond> out;
  const auto big_endian = [&](size_t at) {
    uint32_t v = 0;
    for (size_t k = 0; k < 4; ++k)
      v = (v << 8) | static_cast<uint8_t>(datagram[at + k]);
    return v;
  };
  const auto osc_string = [&](size_t& at) {
    const std::string s(datagram.c_str() + at);
    at += (s.size() / 4 + 1) * 4;
    return s;
  };
  if (datagram.rfind("#bundle", 0) != 0) return out;
  for (size_t at = 16; at + 4 <= datagram.size();) {
    const size_t size = big_endian(at);
    size_t m = at + 4;
    at = m + size;
    if (osc_string(m) != "/VMC/Ext/Bone/Pos" || osc_string(m) != ",sfffffff") continue;
    const std::string name = osc_string(m);
    float v[7];
    for (float& x : v) {
      const uint32_t bits = big_endian(m);
      std::memcpy(&x, &bits, sizeof x);
      m += 4;
    }
    out[name] = Eigen::Quaterniond(v[6], v[3], v[4], v[5]);
  }
  return out;
}

// The global rotation of every bone, chained from the hips as the avatar software does.
std::map<publish::HumanoidBone, Eigen::Quaterniond> global_rotations(
    const std::map<std::string, Eigen::Quaterniond>& local) {
  std::map<publish::HumanoidBone, Eigen::Quaterniond> global;
  for (int b = 0; b < publish::kNumHumanoidBones; ++b) {  // parents come first
    const auto bone = static_cast<publish::HumanoidBone>(b);
    const Eigen::Quaterniond q = local.at(std::string(publish::bone_name(bone)));
    const auto parent = publish::bone_parent(bone);
    global[bone] = parent == bone ? q : global.at(parent) * q;
  }
  return global;
}

double tilt_from_up_deg(const std::map<publish::HumanoidBone, Eigen::Quaterniond>& global,
                        publish::HumanoidBone bone) {
  const Eigen::Vector3d d = global.at(bone) * publish::rest_direction(bone);
  return std::acos(std::clamp(d.y(), -1.0, 1.0)) * 180.0 / M_PI;
}

// The daemon replays a recording whose IMU says the headset is pitched 40° down, with a network
// that sees an upright person through it: the avatar it drives over VMC stands upright (spine
// and neck within 5° of vertical, legs hanging) and its head looks 40° down. Without the IMU the
// same poses lean the avatar back by the head's pitch.
TEST(Daemon, WithTheHeadsetsImuTheVmcAvatarStaysUprightWhileTheWearerLooksDown) {
  constexpr double kPitchDeg = 40.0;
  const double pitch = kPitchDeg * M_PI / 180.0;
  test::TempDir dir;
  const std::string sequence = dir.file("pitched");
  {
    data::EurocWriter writer(sequence, small_rig());
    cv::Mat image(kImageSize, kImageSize, CV_8UC3, cv::Scalar(90, 120, 150));
    for (int i = 0; i < kFrames; ++i)
      writer.write_frame(1'000'000'000LL + i * 33'333'333LL, image, image);
    writer.finish();
  }
  // The device (x right, y down, z forward) pitched down about its x axis, in a z-up world.
  Eigen::Matrix3d level;
  level.col(0) = -Eigen::Vector3d::UnitY();
  level.col(1) = -Eigen::Vector3d::UnitZ();
  level.col(2) = Eigen::Vector3d::UnitX();
  const Eigen::Matrix3d world_from_device =
      level * Eigen::AngleAxisd(-pitch, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Trajectory still = [&](int64_t) {
    DevicePose pose;
    pose.R_world_from_device = Eigen::Quaterniond(world_from_device);
    pose.p_device_in_world = {0, 0, 1.7};
    return pose;
  };
  std::filesystem::create_directories(sequence + "/mav0/imu0");
  data::write_imu_csv(sequence + "/mav0/imu0/data.csv",
                      ideal_imu_samples(still, 500'000'000LL, 1'400'000'000LL, 200.0));

  // The upright person as the pitched camera (the rig's left camera is the device) sees them.
  Eigen::Matrix3d avatar_from_camera;
  avatar_from_camera.col(0) = Eigen::Vector3d::UnitX();
  avatar_from_camera.col(1) = Eigen::Vector3d(0.0, -std::cos(pitch), -std::sin(pitch));
  avatar_from_camera.col(2) = Eigen::Vector3d(0.0, -std::sin(pitch), std::cos(pitch));
  std::vector<float> joints(48, 0.0F);
  for (const auto& [name, p] : test::t_pose()) {
    const Eigen::Vector3d c = avatar_from_camera.transpose() * p;
    for (int k = 0; k < 3; ++k)
      joints[static_cast<size_t>(unrealego_skeleton().index_of(name) * 3 + k)] =
          static_cast<float>(c[k]);
  }
  const std::string checkpoint = fixed_pose_checkpoint(dir, joints);

  const auto avatar = [&](const std::string& imu) {
    const std::vector<uint16_t> ports = test::free_ports(3);
    UdpReceiver vmc;
    const std::string config = dir.write(
        "vmc-" + imu + ".yaml",
        "rig: " + std::string(EGO3DPOSE_SOURCE_DIR) +
            "/config/rigs/glasses-kb-1024.yaml\n"
            "preproc: {output_size: 64}\n"
            "capture:\n  source: replay_euroc\n  replay: {path: " +
            sequence + ", rate: 10, loop: true}\nmodel: {checkpoint: " + checkpoint +
            ", threads: 1, warmup_runs: 1}\npublish: {tcp_port: " + std::to_string(ports[0]) +
            ", json_port: " + std::to_string(ports[1]) +
            ", websocket_port: " + std::to_string(ports[2]) + "}\nwearer: {imu: " + imu +
            "}\nvmc: {enabled: true, host: 127.0.0.1, port: " + std::to_string(vmc.port) + "}\n");
    test::FakeSystemd systemd(dir.file("notify-" + imu + ".sock"));
    Daemon daemon({"--config", config}, systemd.path());
    EXPECT_TRUE(systemd.wait_for("READY=1", 60s)) << "the daemon never became ready";
    std::map<std::string, Eigen::Quaterniond> bones;
    for (int i = 0; i < 50 && bones.size() < static_cast<size_t>(publish::kNumHumanoidBones); ++i)
      for (const auto& [name, q] : vmc_bone_rotations(vmc.receive()))
        bones[name] = q;
    EXPECT_EQ(daemon.terminate(15s), 0);
    return bones;
  };

  const auto upright = avatar("auto");
  ASSERT_EQ(upright.size(), static_cast<size_t>(publish::kNumHumanoidBones));
  const auto global = global_rotations(upright);
  EXPECT_LT(tilt_from_up_deg(global, publish::HumanoidBone::kSpine), 5.0);
  EXPECT_LT(tilt_from_up_deg(global, publish::HumanoidBone::kNeck), 5.0);
  EXPECT_GT(tilt_from_up_deg(global, publish::HumanoidBone::kLeftUpperLeg), 175.0);
  const Eigen::Vector3d gaze = global.at(publish::HumanoidBone::kHead) * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(std::asin(-gaze.y()) * 180.0 / M_PI, kPitchDeg, 5.0) << "the head looks down";

  const auto leaning = avatar("none");
  ASSERT_EQ(leaning.size(), static_cast<size_t>(publish::kNumHumanoidBones));
  EXPECT_NEAR(tilt_from_up_deg(global_rotations(leaning), publish::HumanoidBone::kSpine), kPitchDeg,
              5.0)
      << "without the IMU the head is taken as level and the body leans back";
}

// ego3dposed on the bundled rig and `config_text`, run to its exit: the exit code (-1 if it did
// not exit normally) and what it wrote to stderr.
std::pair<int, std::string> run_to_exit(const std::string& config_text) {
  test::TempDir dir;
  const auto config =
      dir.write("ego3dpose.yaml", "rig: " + std::string(EGO3DPOSE_SOURCE_DIR) +
                                      "/config/rigs/glasses-kb-1024.yaml\n" + config_text);
  const std::string out = dir.file("stderr.txt");
  const std::string command = std::string(EGO3DPOSED_BIN) + " --config " + config + " 2> " + out;
  const int status = std::system(command.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_file(out)};
}

TEST(Daemon, BadConfigExitsWithAMessageNamingTheKey) {
  const auto [code, text] =
      run_to_exit("model: {checkpoint: any.ckpt}\npublish:\n  tcp_port: many\n");
  EXPECT_EQ(code, 2);
  EXPECT_NE(text.find("publish.tcp_port must be an integer, got 'many'"), std::string::npos)
      << text;
}

TEST(Daemon, ACameraModeTheRigDoesNotDescribeIsRefusedAtStartupNamingBoth) {
  // The installed config once paired a 2560x960 side-by-side camera with the 1024x1024 rig:
  // every frame was rejected, forever. Now the daemon refuses to start, and says why.
  const auto [code, text] = run_to_exit(
      "model: {checkpoint: any.ckpt}\ncapture: {source: v4l2_sbs, width: 2560, height: 960}\n"
      "vmc: {enabled: false}\n");
  EXPECT_EQ(code, 2);
  for (const char* part : {"2560x960", "two 1280x960 eyes", "rig 'glasses-kb-1024'",
                           "calibrated at 1024x1024", "ego3dpose.yaml"}) {
    EXPECT_NE(text.find(part), std::string::npos) << part << " not in: " << text;
  }
}

TEST(Daemon, MissingModelFailsStartupWithTheFileName) {
  Fixture f;
  test::FakeSystemd systemd(f.dir.file("notify.sock"));
  Daemon daemon({"--config", f.config, "--model", f.dir.file("nope.ckpt")}, systemd.path());
  EXPECT_EQ(daemon.wait(30s), 1);
  EXPECT_FALSE(systemd.wait_for("READY=1", 100ms));
}

}  // namespace
}  // namespace ego3dpose
