// VMC output: OSC encoding byte for byte, packets under the MTU, and a real OSC receiver
// (liblo's oscdump, installed by scripts/setup.sh) decoding what VmcSender sends.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/publish/vmc.hpp>

#include "support/ports.hpp"
#include "support/temp_dir.hpp"

namespace ego3dpose::publish {
namespace {

using namespace std::chrono_literals;

HumanoidPose some_pose() {
  HumanoidPose h;
  for (int b = 0; b < kNumHumanoidBones; ++b) {
    const auto i = static_cast<size_t>(b);
    h.local_rotation[i] =
        Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * b, Eigen::Vector3d(1, 2, 3).normalized()));
    h.global_rotation[i] = h.local_rotation[i];
    h.local_position[i] = Eigen::Vector3d(0.01 * b, 0.02, -0.03);
  }
  return h;
}

TEST(Osc, EncodesMessagesAndBundlesByTheSpec) {
  // OSC 1.0: NUL-terminated strings padded to 4 bytes, big-endian arguments.
  const std::string m =
      OscWriter("/ab").add(int32_t{258}).add(1.0f).add(std::string("xyzw")).bytes();
  const std::string want = std::string("/ab\0,ifs\0\0\0\0", 12) + std::string("\0\0\x01\x02", 4) +
                           std::string("\x3f\x80\0\0", 4) + std::string("xyzw\0\0\0\0", 8);
  EXPECT_EQ(m, want);
  const std::string b = osc_bundle({m});
  EXPECT_EQ(b.substr(0, 16), std::string("#bundle\0\0\0\0\0\0\0\0\x01", 16));
  EXPECT_EQ(b.substr(16, 4), std::string("\0\0\0\x1c", 4));  // element size 28
  EXPECT_EQ(b.substr(20), m);
}

TEST(Vmc, AFrameFitsInBundlesUnderTheMtuOrGoesOutAsSingleMessages) {
  VmcConfig bundled;
  const auto packets = encode_vmc_frame(some_pose(), 1.5, bundled);
  ASSERT_GE(packets.size(), 2u) << "21 bones do not fit one 1400-byte bundle";
  size_t bones = 0;
  for (const auto& p : packets) {
    EXPECT_LE(p.size(), kMaxPacketBytes);
    EXPECT_EQ(p.rfind("#bundle", 0), 0u);
    for (size_t at = p.find("/VMC/Ext/Bone/Pos"); at != std::string::npos;
         at = p.find("/VMC/Ext/Bone/Pos", at + 1))
      ++bones;
  }
  EXPECT_EQ(bones, static_cast<size_t>(kNumHumanoidBones));
  VmcConfig single;
  single.bundle = false;
  const auto messages = encode_vmc_frame(some_pose(), 1.5, single);
  EXPECT_EQ(messages.size(), 3u + kNumHumanoidBones);  // OK, T, Root, bones
  EXPECT_EQ(messages[0].rfind("/VMC/Ext/OK", 0), 0u);
}

TEST(Vmc, ConfigErrorsNameTheKey) {
  auto reader = ConfigReader::from_string("vmc: {port: 70000}\n", "test.yaml");
  VmcConfig c;
  auto section = reader.child("vmc");
  try {
    c.load(section);
    FAIL() << "port 70000 accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("vmc.port"), std::string::npos) << e.what();
  }
}

// oscdump as a child process writing one line per message to `out`.
class OscDump {
 public:
  OscDump(uint16_t port, const std::string& out) {
    pid_ = ::fork();
    if (pid_ == 0) {
      FILE* f = std::freopen(out.c_str(), "w", stdout);
      (void)f;
      const std::string p = std::to_string(port);
      ::execlp("oscdump", "oscdump", "-L", p.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    std::this_thread::sleep_for(300ms);  // let it bind
  }
  ~OscDump() { stop(); }
  // Stops it; false if it had exited by itself (not installed, port taken).
  bool stop() {
    if (pid_ <= 0) return false;
    int status = 0;
    const bool running = ::waitpid(pid_, &status, WNOHANG) == 0;
    if (running) {
      ::kill(pid_, SIGTERM);
      ::waitpid(pid_, &status, 0);
    }
    pid_ = -1;
    return running;
  }

 private:
  pid_t pid_ = -1;
};

PoseFrame arms_out_pose() {
  // Pelvis-relative joints in the camera frame of an identity-mounted camera (y down).
  const float j[16][3] = {
      {0, -0.75f, 0},    {0, -0.55f, 0},   {-0.18f, -0.5f, 0},    {0.18f, -0.5f, 0},
      {-0.4f, -0.3f, 0}, {0.4f, -0.3f, 0}, {-0.6f, -0.1f, 0},     {0.6f, -0.1f, 0},
      {-0.1f, 0, 0},     {0.1f, 0, 0},     {-0.1f, 0.45f, 0},     {0.1f, 0.45f, 0},
      {-0.1f, 0.88f, 0}, {0.1f, 0.88f, 0}, {-0.1f, 0.88f, 0.14f}, {0.1f, 0.88f, 0.14f}};
  PoseFrame pose;
  for (size_t i = 0; i < 16; ++i)
    for (size_t k = 0; k < 3; ++k)
      pose.joints_m[i * 3 + k] = j[i][k];
  pose.valid = true;
  pose.times.capture_ns = 5'000'000'000;
  return pose;
}

TEST(Vmc, ARealOscReceiverGetsEveryBoneOfEveryFrame) {
  test::TempDir dir;
  const std::string out = dir.file("oscdump.txt");
  const uint16_t port = test::free_port(SOCK_DGRAM);
  OscDump receiver(port, out);

  VmcConfig config;
  config.port = port;
  const Eigen::Matrix3d a = avatar_from_camera(Eigen::Matrix3d::Identity());
  VmcSender sender(config, a);
  PoseFrame pose = arms_out_pose();
  constexpr int kFrames = 5;
  for (int f = 0; f < kFrames; ++f) {
    sender.send(pose);
    pose.times.capture_ns += 33'333'333;
    std::this_thread::sleep_for(20ms);
  }
  PoseFrame lost = pose;
  lost.valid = false;
  sender.send(lost);  // not sent: the avatar holds its pose
  std::this_thread::sleep_for(300ms);
  ASSERT_TRUE(receiver.stop()) << "oscdump is not running (not installed? run scripts/setup.sh)";
  EXPECT_EQ(sender.datagrams_dropped(), 0u);

  std::ifstream in(out);
  std::map<std::string, int> bone_counts;
  int frames_t = 0, ok = 0, roots = 0;
  std::string left_upper_arm;
  for (std::string line; std::getline(in, line);) {
    std::istringstream words(line);
    std::string first, address, types;
    words >> first;
    address = first.rfind("/VMC", 0) == 0 ? first : (words >> address, address);
    words >> types;
    if (address == "/VMC/Ext/T") ++frames_t;
    if (address == "/VMC/Ext/OK") ++ok;
    if (address == "/VMC/Ext/Root/Pos") ++roots;
    if (address == "/VMC/Ext/Bone/Pos") {
      EXPECT_EQ(types, "sfffffff") << line;
      std::string name;
      words >> name;
      ++bone_counts[name];
      if (name == "\"LeftUpperArm\"") left_upper_arm = line;
    }
  }
  EXPECT_EQ(frames_t, kFrames);
  EXPECT_EQ(ok, kFrames);
  EXPECT_EQ(roots, kFrames);
  ASSERT_EQ(bone_counts.size(), static_cast<size_t>(kNumHumanoidBones));
  for (const auto& [name, count] : bone_counts)
    EXPECT_EQ(count, kFrames) << name;

  // The values survive the wire: the left upper arm's quaternion as the solver computed it.
  const HumanoidPose h = solve_humanoid(arms_out_pose(), a);
  const Eigen::Quaterniond q = h.local_rotation[static_cast<size_t>(HumanoidBone::kLeftUpperArm)];
  std::istringstream words(left_upper_arm.substr(left_upper_arm.find("\"LeftUpperArm\"") + 14));
  double v[7];
  for (double& x : v)
    words >> x;
  EXPECT_NEAR(v[3], q.x(), 1e-5);
  EXPECT_NEAR(v[4], q.y(), 1e-5);
  EXPECT_NEAR(v[5], q.z(), 1e-5);
  EXPECT_NEAR(v[6], q.w(), 1e-5);
  EXPECT_GT(q.angularDistance(Eigen::Quaterniond::Identity()), 0.3) << "the arm is raised";
}

TEST(Vmc, AnUnknownHostIsAClearError) {
  VmcConfig config;
  config.host = "no-such-host.invalid";
  try {
    VmcSender sender(config, Eigen::Matrix3d::Identity());
    FAIL() << "resolved an invalid host";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no-such-host.invalid"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ego3dpose::publish
