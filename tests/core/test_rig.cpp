#include <cmath>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>

#include "support/temp_dir.hpp"
#include "support/unrealego_fixture.hpp"

namespace ego3dpose {
namespace {

const std::string kDefaultRig =
    std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/glasses-kb-1024.yaml";

TEST(Rig, DefaultRigIsAForwardDownStereoPair) {
  const StereoRig rig = load_rig(kDefaultRig);
  EXPECT_EQ(rig.name, "glasses-kb-1024");
  EXPECT_NEAR(rig.baseline_m(), 0.10, 1e-12);
  EXPECT_EQ(rig.left->kind(), "kannala_brandt");
  EXPECT_GE(rig.left->max_incidence_angle() * 2 * 180 / M_PI, 180.0);
  // The optical axis points forward and down in the device frame.
  const Eigen::Vector3d axis = rig.T_device_from_left.linear().col(2);
  EXPECT_GT(axis.y(), 0.5);
  EXPECT_GT(axis.z(), 0.5);
  // A foot 1.5 m below the eyes and 0.3 m ahead is in view of both cameras.
  const Eigen::Vector3d p_foot_in_device(0.1, 1.5, 0.3);
  EXPECT_TRUE(rig.left->project(rig.T_device_from_left.inverse() * p_foot_in_device).valid);
  EXPECT_TRUE(rig.right->project(rig.T_device_from_right.inverse() * p_foot_in_device).valid);
}

TEST(Rig, SaveThenLoadReproducesProjections) {
  test::TempDir dir;
  StereoRig rig = load_rig(kDefaultRig);
  // Swap in an OCam right camera with a crop applied, the hardest case to serialise.
  rig.right =
      OcamCamera(test::unrealego_params()).transformed({0.25, 0.25, -0.375, -0.375}, 256, 256);
  const auto path = dir.file("saved.yaml");
  save_rig(rig, path);
  const StereoRig loaded = load_rig(path);
  EXPECT_EQ(loaded.name, rig.name);
  EXPECT_TRUE(loaded.T_device_from_right.isApprox(rig.T_device_from_right, 1e-12));
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(0.1, 0.5, 0.4), Eigen::Vector3d(-0.3, 0.9, 0.2)}) {
    EXPECT_LT((loaded.left->project(p).pixel - rig.left->project(p).pixel).norm(), 1e-9);
    EXPECT_LT((loaded.right->project(p).pixel - rig.right->project(p).pixel).norm(), 1e-9);
  }
  EXPECT_EQ(loaded.right->width(), 256);
}

TEST(Rig, LoadsCalibrationFilesRelativeToTheRig) {
  test::TempDir dir;
  dir.write("left.json", test::unrealego_calibration_json());
  const auto path = dir.write("rig.yaml", R"(name: file-rig
left:
  camera: {file: left.json, format: unrealego_json}
right:
  camera: {file: left.json, format: unrealego_json, center_order: readme}
  T_device_from_cam: {translation: [0.1, 0, 0], rotation_wxyz: [1, 0, 0, 0]}
)");
  const StereoRig rig = load_rig(path);
  EXPECT_EQ(rig.left->kind(), "ocam");
  EXPECT_NEAR(rig.left->project({10, 20, 30}).pixel.x(), 648.086878, 1e-5);
  EXPECT_NEAR(rig.baseline_m(), 0.1, 1e-12);
}

std::string rig_error(const std::string& text) {
  test::TempDir dir;
  const auto path = dir.write("bad.yaml", text);
  try {
    load_rig(path);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Rig, BadRigFilesGetMessagesNamingTheKey) {
  EXPECT_NE(rig_error("name: x\nleft:\n  camera: {model: ocam}\n").find("right is required"),
            std::string::npos);
  const auto unknown_model =
      rig_error("left:\n  camera: {model: pinhole}\nright:\n  camera: {model: pinhole}\n");
  EXPECT_NE(unknown_model.find("left.camera.model must be kannala_brandt or ocam, got 'pinhole'"),
            std::string::npos)
      << unknown_model;
  const auto bad_rotation = rig_error(
      "left:\n  camera: {model: kannala_brandt, width: 10, height: 10, fx: 1, fy: 1, cx: 5, cy: "
      "5}\n"
      "  T_device_from_cam: {rotation_matrix: [[1, 0, 0], [0, 2, 0], [0, 0, 1]]}\n"
      "right:\n  camera: {model: kannala_brandt, width: 10, height: 10, fx: 1, fy: 1, cx: 5, cy: "
      "5}\n");
  EXPECT_NE(bad_rotation.find("left.T_device_from_cam.rotation_matrix must be a rotation"),
            std::string::npos)
      << bad_rotation;
  // Found by fuzz_rig: a non-number in the matrix escaped as a yaml-cpp exception.
  const auto not_a_number = rig_error(
      "left:\n  camera: {model: kannala_brandt, width: 10, height: 10, fx: 1, fy: 1, cx: 5, cy: "
      "5}\n"
      "  T_device_from_cam: {rotation_matrix: [[x, 0, 0], [0, 1, 0], [0, 0, 1]]}\n"
      "right:\n  camera: {model: kannala_brandt, width: 10, height: 10, fx: 1, fy: 1, cx: 5, cy: "
      "5}\n");
  EXPECT_NE(not_a_number.find("rotation_matrix must be 3 rows of 3 numbers"), std::string::npos)
      << not_a_number;
  const auto missing_file = rig_error(
      "left:\n  camera: {file: nope.json, format: unrealego_json}\nright:\n  camera: {file: "
      "nope.json, format: unrealego_json}\n");
  EXPECT_NE(missing_file.find("nope.json: cannot open"), std::string::npos) << missing_file;
  const auto missing_fx = rig_error(
      "left:\n  camera: {model: kannala_brandt, width: 10, height: 10, fy: 1, cx: 5, cy: 5}\n"
      "right:\n  camera: {model: kannala_brandt, width: 10, height: 10, fy: 1, cx: 5, cy: 5}\n");
  EXPECT_NE(missing_fx.find("left.camera.fx is required but missing"), std::string::npos)
      << missing_fx;
}

TEST(Rig, InlineCameraValuesMustBeNumbersACameraCanHave) {
  // The left camera with one value replaced.
  auto rig_with = [](const std::string& key, const std::string& value) {
    std::map<std::string, std::string> left = {{"width", "640"}, {"height", "480"}, {"fx", "300"},
                                               {"fy", "300"},    {"cx", "320"},     {"cy", "240"}};
    left[key] = value;
    std::string camera = "model: kannala_brandt";
    for (const auto& [k, v] : left)
      camera += ", " + k + ": " + v;
    return rig_error("name: x\nleft:\n  camera: {" + camera +
                     "}\n"
                     "right:\n  camera: {model: kannala_brandt, width: 640, height: 480, fx: 300, "
                     "fy: 300, cx: 320, cy: 240}\n");
  };
  // `rig show` once printed "f (nan, ...)" for this.
  std::string msg = rig_with("fx", ".nan");
  EXPECT_NE(msg.find("left.camera.fx is not a finite number"), std::string::npos) << msg;
  EXPECT_NE(msg.find("bad.yaml:3"), std::string::npos) << "file and line: " << msg;
  msg = rig_with("k", "[0, .inf, 0, 0]");
  EXPECT_NE(msg.find("left.camera.k is not a finite number"), std::string::npos) << msg;
  msg = rig_with("cy", "-5000");
  EXPECT_NE(msg.find("left.camera.cy is -5000 pixels, outside -480..960"), std::string::npos)
      << msg;
  msg = rig_with("max_incidence_angle_deg", "270");
  EXPECT_NE(msg.find("left.camera.max_incidence_angle_deg is 270 degrees"), std::string::npos)
      << msg;
  msg = rig_error(
      "left:\n  camera: {model: ocam, width: 64, height: 64, poly_world2cam: [30, .nan], "
      "center: [32, 32]}\nright:\n  camera: {model: ocam, width: 64, height: 64, "
      "poly_world2cam: [30, 1], center: [32, 32]}\n");
  EXPECT_NE(msg.find("left.camera.poly_world2cam is not a finite number"), std::string::npos)
      << msg;
  msg = rig_error(
      "left:\n  camera: {model: kannala_brandt, width: 10, height: 10, fx: 1, fy: 1, "
      "cx: 5, cy: 5}\n  T_device_from_cam: {translation: [.nan, 0, 0]}\n"
      "right:\n  camera: {model: kannala_brandt, width: 10, height: 10, fx: 1, fy: 1, "
      "cx: 5, cy: 5}\n");
  EXPECT_NE(msg.find("left.T_device_from_cam.translation must be finite"), std::string::npos)
      << msg;
}

}  // namespace
}  // namespace ego3dpose
