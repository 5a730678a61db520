// The human meshes of ../shared/data/body: read from binary glTF into the sim frame, and posed by
// our joints with linear blend skinning — the rest pose gives back the mesh, a rigid motion of
// the body moves it rigidly, a bent elbow carries the hand with it, a taller and broader subject
// scales it; files that are not glTF, or are cut short, get an error naming the file.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include <ego3dpose/sim/mesh_body.hpp>

namespace ego3dpose::sim {
namespace {

const std::string kBodyDir = std::string(EGO3DPOSE_SHARED_DIR) + "/data/body/";

const MeshBody& male() {
  static const MeshBody body(load_glb(kBodyDir + "human-male.glb"));
  return body;
}

float largest_distance(const std::vector<Eigen::Vector3f>& a,
                       const std::vector<Eigen::Vector3f>& b) {
  float largest = 0.0f;
  for (size_t i = 0; i < a.size(); ++i)
    largest = std::max(largest, (a[i] - b[i]).norm());
  return largest;
}

TEST(Gltf, ReadsTheSharedMeshesInTheSimFrame) {
  for (const char* file : {"human-male.glb", "human-female.glb"}) {
    SCOPED_TRACE(file);
    const SkinnedMesh mesh = load_glb(kBodyDir + file);
    EXPECT_EQ(mesh.joint_names.size(), 66u);
    EXPECT_GT(mesh.triangles.size(), 10000u);
    float lowest = 1e9f, highest = -1e9f;
    for (const auto& p : mesh.positions) {
      lowest = std::min(lowest, p.z());
      highest = std::max(highest, p.z());
    }
    EXPECT_NEAR(lowest, 0.0f, 0.01f);  // standing on the ground, z up
    EXPECT_NEAR(highest, 1.82f, 0.03f);
    // The body faces +x (toes ahead of the ankle) and its left is +y.
    const auto& rest = mesh.joint_rest_positions;
    EXPECT_GT(rest[mesh.joint_index("ball_l")].x(), rest[mesh.joint_index("foot_l")].x() + 0.1);
    EXPECT_GT(rest[mesh.joint_index("upperarm_l")].y(), 0.1);
    EXPECT_LT(rest[mesh.joint_index("upperarm_r")].y(), -0.1);
    for (const auto& w : mesh.skin_weights)
      EXPECT_NEAR(w[0] + w[1] + w[2] + w[3], 1.0f, 1e-5f);
  }
  EXPECT_EQ(load_glb(kBodyDir + "human-male.glb").positions.size(), 7399u);
  EXPECT_EQ(load_glb(kBodyDir + "human-female.glb").positions.size(), 24037u);
}

TEST(MeshBody, TheRestPoseGivesBackTheMesh) {
  std::vector<Eigen::Vector3f> posed;
  male().pose(male().rest_pose(), 1.0, posed);
  EXPECT_LT(largest_distance(posed, male().mesh().positions), 1e-5f);
}

TEST(MeshBody, ARigidMotionOfTheBodyMovesTheMeshRigidly) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(1.5, -0.4, 0.05);
  BodyPose moved = male().rest_pose();
  for (auto& p : moved.p_world)
    p = T * p;
  moved.R_world_head = Eigen::Quaterniond(T.linear());
  std::vector<Eigen::Vector3f> posed;
  male().pose(moved, 1.0, posed);
  std::vector<Eigen::Vector3f> expected;
  for (const auto& p : male().mesh().positions)
    expected.push_back((T.cast<float>() * p));
  EXPECT_LT(largest_distance(posed, expected), 1e-4f);
}

TEST(MeshBody, ABentElbowCarriesTheHandWithIt) {
  const BodyPose rest = male().rest_pose();
  BodyPose bent = rest;
  // The left forearm turned 90° about the vertical through the elbow (towards the front).
  const Eigen::Vector3d elbow = rest.p_world[kLowerarmL];
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  bent.p_world[kHandL] = elbow + R * (rest.p_world[kHandL] - elbow);
  std::vector<Eigen::Vector3f> posed;
  male().pose(bent, 1.0, posed);
  int hand_vertices = 0;
  for (size_t v = 0; v < posed.size(); ++v) {
    if (male().vertex_segment()[v] != kSegHandL) continue;
    // Vertices skinned to the hand alone move rigidly with the hand joint, and turn with the
    // forearm (up to its twist, which is the smallest rotation's: millimetres here).
    const auto& w = male().mesh().skin_weights[v];
    if (w[0] < 0.999f) continue;
    ++hand_vertices;
    const Eigen::Vector3d rest_vertex = male().mesh().positions[v].cast<double>();
    EXPECT_NEAR((posed[v].cast<double>() - bent.p_world[kHandL]).norm(),
                (rest_vertex - rest.p_world[kHandL]).norm(), 1e-4);
    EXPECT_LT((posed[v].cast<double>() - (elbow + R * (rest_vertex - elbow))).norm(), 0.01);
  }
  EXPECT_GT(hand_vertices, 50);
  // The right arm did not move.
  for (size_t v = 0; v < posed.size(); ++v) {
    if (male().vertex_segment()[v] == kSegHandR) {
      EXPECT_LT((posed[v] - male().mesh().positions[v]).norm(), 1e-5f);
    }
  }
}

TEST(MeshBody, ATallerAndBroaderSubjectScalesTheMesh) {
  BodyPose tall = male().rest_pose();
  for (auto& p : tall.p_world)
    p *= 1.1;  // about the feet's origin
  std::vector<Eigen::Vector3f> posed;
  male().pose(tall, 1.1, posed);
  std::vector<Eigen::Vector3f> expected;
  for (const auto& p : male().mesh().positions)
    expected.push_back(1.1f * p);
  EXPECT_LT(largest_distance(posed, expected), 1e-4f);
}

TEST(Gltf, FilesThatAreNotGltfOrAreCutShortAreNamed) {
  const std::string dir = ::testing::TempDir();
  const std::string text = dir + "/not-a-mesh.glb";
  std::ofstream(text) << "hello";
  try {
    load_glb(text);
    FAIL();
  } catch (const MeshError& e) {
    EXPECT_NE(std::string(e.what()).find(text + ": not a binary glTF"), std::string::npos)
        << e.what();
  }
  // The male mesh cut in half: its chunks or accessors run past the end.
  const std::string source = kBodyDir + "human-male.glb";
  std::string bytes(std::filesystem::file_size(source), '\0');
  std::ifstream(source, std::ios::binary)
      .read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  const std::string cut = dir + "/cut.glb";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  try {
    load_glb(cut);
    FAIL();
  } catch (const MeshError& e) {
    EXPECT_NE(std::string(e.what()).find(cut), std::string::npos) << e.what();
  }
  EXPECT_THROW(load_glb(dir + "/missing.glb"), MeshError);
}

}  // namespace
}  // namespace ego3dpose::sim
