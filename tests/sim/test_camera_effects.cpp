// Camera effects: the rotation blur follows the lens (each pixel moves as its ray does when the
// camera turns), blurs along the motion and nowhere else, sensor noise grows with the signal, a
// take's draws stay in their ranges, and the generator applies them deterministically.
#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/camera_effects.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::sim {
namespace {

StereoRig default_rig() {
  return load_rig(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/glasses-kb-1024.yaml");
}

std::unique_ptr<CameraModel> network_view(const CameraModel& c, int size) {
  return preproc::ViewPreprocessor(preproc::plan_egocap_crop(c, size, false),
                                   preproc::PreprocConfig{})
      .output_camera(c);
}

TEST(RotationBlur, PixelMotionIsTheRotatedRaysReprojection) {
  const StereoRig rig = default_rig();
  const auto camera = network_view(*rig.left, 128);
  const RotationBlur blur(*camera);
  const Eigen::Vector3d angle(0.004, -0.006, 0.01);  // radians, camera frame
  // The camera turning by `angle` sees a fixed direction turned by −angle.
  const Eigen::Matrix3d R_new_from_old =
      Eigen::AngleAxisd(-angle.norm(), angle.normalized()).toRotationMatrix();
  int checked = 0;
  for (int y = 8; y < 128; y += 20) {
    for (int x = 8; x < 128; x += 20) {
      const Eigen::Vector2d pixel(x, y);
      if ((pixel - camera->principal_point()).norm() > 0.9 * camera->image_circle_radius())
        continue;
      const Eigen::Vector3d ray = camera->unproject(pixel);
      const Projection moved = camera->project(R_new_from_old * ray);
      ASSERT_TRUE(moved.valid);
      const Eigen::Vector2f predicted = blur.pixel_motion(x, y, angle);
      EXPECT_NEAR(predicted.x(), moved.pixel.x() - x, 0.02) << x << "," << y;
      EXPECT_NEAR(predicted.y(), moved.pixel.y() - y, 0.02) << x << "," << y;
      ++checked;
    }
  }
  EXPECT_GT(checked, 10);
  // Turning about the optical axis does not move its own pixel.
  const Eigen::Vector2d c = camera->principal_point();
  const Eigen::Vector2f roll =
      blur.pixel_motion(static_cast<int>(std::lround(c.x())), static_cast<int>(std::lround(c.y())),
                        Eigen::Vector3d(0, 0, 0.05));
  EXPECT_LT(roll.norm(), 0.05f * 1.5f);  // within the half pixel the rounding moves it
}

TEST(RotationBlur, BlursAlongTheMotionOnly) {
  const StereoRig rig = default_rig();
  const auto camera = network_view(*rig.left, 128);
  const RotationBlur blur(*camera);
  // Vertical stripes 4 pixels wide (a period of 8: about the motion below, which smears them
  // out).
  cv::Mat stripes(128, 128, CV_8UC3);
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x)
      stripes.at<cv::Vec3b>(y, x) = cv::Vec3b::all((x / 4) % 2 ? 220 : 30);
  cv::Mat same = stripes.clone();
  blur.apply(same, Eigen::Vector3d::Zero(), 0.01);
  EXPECT_EQ(cv::norm(same, stripes, cv::NORM_INF), 0.0) << "no rotation, no blur";

  // Turning about the camera's y axis (image vertical) moves the centre horizontally: across the
  // stripes, which smear; turning about x moves it vertically: along them, which stay sharp.
  const int cx = static_cast<int>(camera->principal_point().x());
  const int cy = static_cast<int>(camera->principal_point().y());
  const cv::Rect centre(cx - 10, cy - 10, 20, 20);
  // A very fast turn over a long exposure: about 7 pixels of motion at 128 pixels (half that at
  // the usual 3 rad/s and 12 ms at 256).
  const Eigen::Vector3d omega_y(0.0, 6.0, 0.0);  // rad/s
  const double exposure = 0.03;
  ASSERT_GT(std::abs(blur.pixel_motion(cx, cy, omega_y * exposure).x()), 4.0f);
  cv::Mat across = stripes.clone(), along = stripes.clone();
  blur.apply(across, omega_y, exposure);
  blur.apply(along, Eigen::Vector3d(6.0, 0.0, 0.0), exposure);
  cv::Scalar mean, stddev;
  cv::meanStdDev(stripes(centre), mean, stddev);
  const double sharp = stddev[0];
  cv::meanStdDev(across(centre), mean, stddev);
  EXPECT_LT(stddev[0], 0.5 * sharp) << "stripes across the motion are smeared";
  cv::meanStdDev(along(centre), mean, stddev);
  EXPECT_GT(stddev[0], 0.9 * sharp) << "stripes along the motion stay sharp";
}

TEST(SensorNoise, GrowsWithTheSignal) {
  auto measured = [](int level, double read, double shot) {
    cv::Mat flat(200, 200, CV_8UC3, cv::Scalar::all(level));
    add_sensor_noise(flat, read, shot, 7);
    cv::Scalar mean, stddev;
    cv::meanStdDev(flat.reshape(1), mean, stddev);
    return stddev[0];
  };
  const double dark = measured(40, 0.0, 0.5), bright = measured(160, 0.0, 0.5);
  EXPECT_NEAR(dark, std::sqrt(0.5 * 40), 0.3);
  EXPECT_NEAR(bright / dark, 2.0, 0.15);  // σ ∝ √I
  EXPECT_NEAR(measured(100, 3.0, 0.0), 3.0, 0.2);
  EXPECT_EQ(measured(100, 0.0, 0.0), 0.0);
}

TEST(TakeEffects, DrawsStayInTheirRanges) {
  CameraEffectsOptions options;
  options.enabled = true;
  std::mt19937_64 rng(3);
  for (int i = 0; i < 200; ++i) {
    const TakeCameraEffects take = draw_take_effects(options, rng);
    EXPECT_GE(take.exposure_s, options.exposure_min_s * 0.999);
    EXPECT_LE(take.exposure_s, options.exposure_max_s * 1.001);
    EXPECT_LE(take.read_noise, options.read_noise_max);
    EXPECT_LE(take.shot_noise, options.shot_noise_max);
    for (double t = 0; t < 5; t += 0.37) {
      EXPECT_LE(std::abs(take.gain_at(t) - 1.0), options.exposure_drift + 1e-12);
    }
  }
}

TEST(TakeEffects, TheGeneratorAppliesThemDeterministically) {
  const StereoRig rig = default_rig();
  SynthConfig config;
  config.motion_paths.clear();
  SynthConfig with_effects = config;
  with_effects.camera_effects.enabled = true;
  auto render = [&](const SynthConfig& c) {
    const SynthGenerator gen(c, rig, network_view(*rig.left, 64), network_view(*rig.right, 64), 9);
    return gen.render_frame(gen.make_sequence(3), 5).images[0];
  };
  const cv::Mat plain = render(config), a = render(with_effects), b = render(with_effects);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << "the same seed gives the same image";
  EXPECT_GT(cv::norm(a, plain, cv::NORM_L1), 0.0) << "the effects change the image";

  ConfigReader bad = ConfigReader::from_string(
      "camera_effects: {enabled: true, exposure_min_s: 0.01, exposure_max_s: 0.001}\n",
      "synth.yaml");
  SynthConfig d;
  try {
    d.load(bad);
    FAIL() << "accepted an exposure range upside down";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("exposure_max_s"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ego3dpose::sim
