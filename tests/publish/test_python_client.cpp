// clients/python/ego3dpose_client.py against a real PoseServer: it must decode both encodings.

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/publish/pose_server.hpp>

namespace ego3dpose::publish {
namespace {

using namespace std::chrono_literals;

std::string client_script() {
  return std::string(EGO3DPOSE_SOURCE_DIR) + "/clients/python/ego3dpose_client.py";
}

bool have_python() {
  return std::system("python3 -c 'import sys' > /dev/null 2>&1") == 0;
}

std::shared_ptr<const PoseFrame> make_pose(uint64_t seq) {
  auto p = std::make_shared<PoseFrame>();
  p->sequence = seq;
  p->times.capture_ns = 1'000'000 + static_cast<int64_t>(seq);
  for (size_t i = 0; i < p->joints_m.size(); ++i)
    p->joints_m[i] = 0.5f * static_cast<float>(i) - static_cast<float>(seq);
  p->limb_directions.fill(0.25f);
  p->valid = true;
  p->confidence = 0.75f;
  return p;
}

// Runs the client with --raw for `count` poses, in lock-step: each pose is published once the
// client has printed the one before. Returns the client's output lines as JSON.
std::vector<nlohmann::json> run_client(PoseServer& server, const std::string& args, int count) {
  const std::string command = "python3 " + client_script() + " --raw --timeout 10 --count " +
                              std::to_string(count) + " " + args;
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(command.c_str(), "r"), pclose);
  std::vector<nlohmann::json> lines;
  if (!pipe) return lines;
  // The client is connected once the server counts it; only then are poses published.
  if (!server.wait_for_clients(1, 10s)) return lines;
  char buffer[65536];
  for (int seq = 1; seq <= count; ++seq) {
    server.publish(make_pose(static_cast<uint64_t>(seq)));
    bool got = false;
    while (!got && fgets(buffer, sizeof buffer, pipe.get()) != nullptr) {
      lines.push_back(nlohmann::json::parse(buffer));
      got = lines.back()["type"] == "pose" && lines.back()["seq"] == seq;
    }
    if (!got) break;  // the client exited early; the caller's checks say how
  }
  while (fgets(buffer, sizeof buffer, pipe.get()) != nullptr)
    lines.push_back(nlohmann::json::parse(buffer));
  pipe.reset();                             // the client has exited
  server.publish_status(PipelineStatus{});  // its reset frees the slot for the next run
  server.wait_for_clients_at_most(0, 10s);
  return lines;
}

void expect_hello_and_three_poses(const std::vector<nlohmann::json>& lines,
                                  const std::string& encoding) {
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0]["type"], "hello");
  EXPECT_EQ(lines[0]["joints"][1]["name"], "neck_01");
  for (uint64_t seq = 1; seq <= 3; ++seq) {
    const auto& pose = lines[seq];
    EXPECT_EQ(pose["type"], "pose");
    EXPECT_EQ(pose["_encoding"], encoding);
    EXPECT_EQ(pose["seq"], seq);
    const auto want = make_pose(seq);
    for (size_t j = 0; j < 16; ++j) {
      for (size_t k = 0; k < 3; ++k) {
        EXPECT_EQ(pose["joints"][j][k].get<float>(), want->joints_m[3 * j + k]) << j << " " << k;
      }
    }
    EXPECT_EQ(pose["limb_directions"][13][2].get<float>(), 0.25f);
    EXPECT_EQ(pose["confidence"].get<float>(), 0.75f);
  }
}

TEST(PythonClient, DecodesBinaryAndJsonLinesAndSwitchesFormat) {
  if (!have_python()) GTEST_SKIP() << "python3 not installed";
  PublishConfig config;
  config.tcp_port = 0;
  config.json_port = 0;
  config.websocket_enabled = false;
  PoseServer server(config, make_hello(unrealego_skeleton(), "test"));
  server.start();
  expect_hello_and_three_poses(run_client(server, "--port " + std::to_string(server.tcp_port()), 3),
                               "binary");
  expect_hello_and_three_poses(
      run_client(server, "--port " + std::to_string(server.json_port()), 3), "json");
  // Asking for JSON on the binary port: a binary hello, then (once the subscribe is read) a JSON
  // hello and JSON poses; poses published before the switch may still come in binary.
  const auto lines =
      run_client(server, "--format json --port " + std::to_string(server.tcp_port()), 20);
  ASSERT_GE(lines.size(), 22u);
  EXPECT_EQ(lines[0]["type"], "hello");
  EXPECT_EQ(lines[0]["_encoding"], "binary");
  bool switched = false;
  uint64_t next_seq = 1;
  for (size_t i = 1; i < lines.size(); ++i) {
    if (lines[i]["type"] == "hello") {
      EXPECT_EQ(lines[i]["_encoding"], "json");
      switched = true;
    } else {
      EXPECT_EQ(lines[i]["type"], "pose");
      EXPECT_EQ(lines[i]["seq"], next_seq++);
      if (switched) {
        EXPECT_EQ(lines[i]["_encoding"], "json");
      }
    }
  }
  EXPECT_TRUE(switched);
  EXPECT_EQ(next_seq, 21u);
}

}  // namespace
}  // namespace ego3dpose::publish
