#include <ego3dpose/preproc/preprocess.hpp>

#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/core/rig.hpp>

namespace ego3dpose::preproc {
namespace {

KannalaBrandtCamera egocap_like_camera(double cx = 641.3) {
  KannalaBrandtCamera::Params p;
  p.width = 1280;
  p.height = 1024;
  p.fx = p.fy = 310.0;
  p.cx = cx;
  p.cy = 511.5;
  p.k1 = 0.01;
  return KannalaBrandtCamera(p);
}

TEST(CropPlan, EgoCapSizedImagesCropASquareAroundTheFocalCentre) {
  const auto plan = plan_egocap_crop(egocap_like_camera(641.3), 256, false);
  EXPECT_EQ(plan.crop, cv::Rect(641 - 512, 0, 1024, 1024));
  EXPECT_DOUBLE_EQ(plan.source_to_output.scale_u, 0.25);
  // A pixel centre maps through the crop and the ×1/4 resize: u' = (u − x0 + 0.5)/4 − 0.5.
  const Eigen::Vector2d out = plan.source_to_output.apply({641.0, 511.0});
  EXPECT_DOUBLE_EQ(out.x(), (641.0 - 129 + 0.5) / 4 - 0.5);
  EXPECT_DOUBLE_EQ(out.y(), (511.0 + 0.5) / 4 - 0.5);
}

TEST(CropPlan, SquareImagesAreNotCropped) {
  KannalaBrandtCamera::Params p;
  p.width = p.height = 1024;
  p.fx = p.fy = 300;
  p.cx = 511.1;  // UnrealEgo's centre is not exactly the middle: still no crop
  p.cy = 510.9;
  const auto plan = plan_egocap_crop(KannalaBrandtCamera(p), 256, false);
  EXPECT_EQ(plan.crop, cv::Rect(0, 0, 1024, 1024));
}

// Draws a bright dot where the camera sees a 3D point, preprocesses, and compares the dot's
// centroid in the output with the adjusted camera's projection.
Eigen::Vector2d dot_centroid(const std::vector<float>& chw, int size) {
  double sum = 0, su = 0, sv = 0;
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const float v = chw[static_cast<size_t>(y * size + x)];  // R plane
      const double w = std::max(0.0, static_cast<double>(v) + 2.0);  // black ≈ −2.1
      sum += w;
      su += w * x;
      sv += w * y;
    }
  }
  return {su / sum, sv / sum};
}

class CropIntrinsics : public ::testing::TestWithParam<std::tuple<double, bool, Interpolation>> {};

TEST_P(CropIntrinsics, AdjustedCameraProjectsWhereTheImageShowsThePoint) {
  const auto [cx, flip, interpolation] = GetParam();
  const KannalaBrandtCamera camera = egocap_like_camera(cx);
  PreprocConfig config;
  config.interpolation = interpolation;
  const CropPlan plan = plan_egocap_crop(camera, config.output_size, flip);
  ViewPreprocessor pre(plan, config);
  const auto out_camera = pre.output_camera(camera);
  std::vector<float> chw(3 * 256 * 256);
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(0.2, 0.3, 1.0), Eigen::Vector3d(-0.6, 0.1, 0.5), Eigen::Vector3d(0.9, -0.7, 0.3)}) {
    const Eigen::Vector2d px = camera.project(p).pixel;
    // Analytic: the adjusted model equals the original followed by the pixel map.
    EXPECT_LT((out_camera->project(p).pixel - plan.source_to_output.apply(px)).norm(), 1e-9);
    // In the image: a Gaussian blob (σ = 8 px, band-limited so that even the sparse linear
    // filter samples its centroid faithfully) centred on the projection.
    cv::Mat image(1024, 1280, CV_8UC3, cv::Scalar::all(0));
    const double sigma = 8.0;
    for (int y = static_cast<int>(px.y()) - 40; y <= static_cast<int>(px.y()) + 40; ++y) {
      for (int x = static_cast<int>(px.x()) - 40; x <= static_cast<int>(px.x()) + 40; ++x) {
        if (x < 0 || y < 0 || x >= image.cols || y >= image.rows) continue;
        const double d2 = (x - px.x()) * (x - px.x()) + (y - px.y()) * (y - px.y());
        image.at<cv::Vec3b>(y, x) = cv::Vec3b::all(
            cv::saturate_cast<uint8_t>(255.0 * std::exp(-d2 / (2 * sigma * sigma))));
      }
    }
    ASSERT_EQ(pre.run(image, ChannelOrder::kBgr, chw.data()), Status::kOk);
    const Eigen::Vector2d seen = dot_centroid(chw, 256);
    EXPECT_LT((seen - out_camera->project(p).pixel).norm(), 0.05)
        << "seen " << seen.transpose() << " model " << out_camera->project(p).pixel.transpose();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Preprocess, CropIntrinsics,
    ::testing::Values(std::make_tuple(641.3, false, Interpolation::kArea),
                      std::make_tuple(641.3, true, Interpolation::kArea),
                      std::make_tuple(450.8, false, Interpolation::kLinear),
                      std::make_tuple(830.2, true, Interpolation::kLinear)));

TEST(Preprocess, NormalisesToImageNetStatisticsInRgbOrder) {
  KannalaBrandtCamera::Params p;
  p.width = p.height = 512;
  p.fx = p.fy = 150;
  p.cx = p.cy = 255.5;
  const KannalaBrandtCamera camera(p);
  PreprocConfig config;
  ViewPreprocessor pre(plan_egocap_crop(camera, 256, false), config);
  cv::Mat bgr(512, 512, CV_8UC3, cv::Scalar(10, 128, 250));  // B, G, R
  std::vector<float> chw(3 * 256 * 256);
  ASSERT_EQ(pre.run(bgr, ChannelOrder::kBgr, chw.data()), Status::kOk);
  EXPECT_NEAR(chw[0], (250 / 255.0 - 0.485) / 0.229, 1e-5);          // R plane
  EXPECT_NEAR(chw[65536 + 77], (128 / 255.0 - 0.456) / 0.224, 1e-5);  // G plane
  EXPECT_NEAR(chw[2 * 65536 + 999], (10 / 255.0 - 0.406) / 0.225, 1e-5);
  // RGB input gives the same tensor with the channels read the other way round.
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  std::vector<float> chw2(chw.size());
  ASSERT_EQ(pre.run(rgb, ChannelOrder::kRgb, chw2.data()), Status::kOk);
  EXPECT_EQ(chw, chw2);
  // Grey input is replicated to three channels.
  cv::Mat grey(512, 512, CV_8UC1, cv::Scalar(100));
  ASSERT_EQ(pre.run(grey, ChannelOrder::kBgr, chw.data()), Status::kOk);
  EXPECT_NEAR(chw[0], (100 / 255.0 - 0.485) / 0.229, 1e-5);
  EXPECT_NEAR(chw[2 * 65536], (100 / 255.0 - 0.406) / 0.225, 1e-5);
}

TEST(Preprocess, ViewToImageInvertsTheNormalisation) {
  KannalaBrandtCamera::Params p;
  p.width = p.height = 64;
  p.fx = p.fy = 20;
  p.cx = p.cy = 31.5;
  const KannalaBrandtCamera camera(p);
  PreprocConfig config;
  config.mean = {0.5f, 0.25f, 0.75f};  // not the defaults: the inverse must use the config's
  config.std = {0.2f, 0.3f, 0.1f};
  config.output_size = 64;  // no resampling: the round trip is exact up to rounding
  ViewPreprocessor pre(plan_egocap_crop(camera, 64, false), config);
  cv::Mat bgr(64, 64, CV_8UC3);
  cv::randu(bgr, cv::Scalar::all(0), cv::Scalar::all(256));
  std::vector<float> chw(3 * 64 * 64);
  ASSERT_EQ(pre.run(bgr, ChannelOrder::kBgr, chw.data()), Status::kOk);
  cv::Mat back;
  view_to_image(chw.data(), 64, config, back);
  ASSERT_EQ(back.type(), CV_8UC3);
  ASSERT_EQ(back.size(), bgr.size());
  EXPECT_LE(cv::norm(back, bgr, cv::NORM_INF), 1.0) << "BGR order and values preserved";
}

TEST(Preprocess, FillsBlackWhereTheSquareLeavesTheImage) {
  const KannalaBrandtCamera camera = egocap_like_camera(300.0);  // crop starts at x = −212
  PreprocConfig config;
  ViewPreprocessor pre(plan_egocap_crop(camera, 256, false), config);
  cv::Mat white(1024, 1280, CV_8UC3, cv::Scalar::all(255));
  std::vector<float> chw(3 * 256 * 256);
  ASSERT_EQ(pre.run(white, ChannelOrder::kBgr, chw.data()), Status::kOk);
  const float black = (0 - 0.485f) / 0.229f, full = (1 - 0.485f) / 0.229f;
  EXPECT_NEAR(chw[128 * 256 + 10], black, 1e-5);   // column 10 ↔ source x ≈ −170
  EXPECT_NEAR(chw[128 * 256 + 100], full, 1e-5);   // source x ≈ 190
}

TEST(Preprocess, RejectsFramesThatDoNotMatchTheCalibration) {
  const KannalaBrandtCamera camera = egocap_like_camera();
  ViewPreprocessor pre(plan_egocap_crop(camera, 256, false), PreprocConfig{});
  std::vector<float> chw(3 * 256 * 256);
  cv::Mat small(512, 640, CV_8UC3, cv::Scalar::all(0));
  EXPECT_EQ(pre.run(small, ChannelOrder::kBgr, chw.data()), Status::kWrongSize);
  EXPECT_NE(describe(Status::kWrongSize, small, pre.plan()).find("640x512"), std::string::npos);
  cv::Mat floats(1024, 1280, CV_32FC3);
  EXPECT_EQ(pre.run(floats, ChannelOrder::kBgr, chw.data()), Status::kWrongType);
  EXPECT_EQ(pre.run(cv::Mat(), ChannelOrder::kBgr, chw.data()), Status::kEmpty);
}

TEST(StereoPreprocessor, WritesLeftThenRightAndMirrorsOnRequest) {
  StereoRig rig;
  rig.left = egocap_like_camera().clone();
  rig.right = egocap_like_camera().clone();
  PreprocConfig config;
  config.flip_right = true;
  StereoPreprocessor pre(rig, config);
  ASSERT_EQ(pre.output_floats(), 2u * 3 * 256 * 256);
  // Left half of the crop bright, right half dark.
  cv::Mat image(1024, 1280, CV_8UC3, cv::Scalar::all(0));
  image(cv::Rect(0, 0, 641, 1024)).setTo(cv::Scalar::all(255));
  std::vector<float> out(pre.output_floats());
  ASSERT_EQ(pre.run(image, image, ChannelOrder::kBgr, out.data()), Status::kOk);
  const size_t right = pre.floats_per_view();
  EXPECT_GT(out[100 * 256 + 20], 2.0f);           // left eye: bright on the left
  EXPECT_LT(out[right + 100 * 256 + 20], -2.0f);  // right eye mirrored: dark on the left
  EXPECT_GT(out[right + 100 * 256 + 235], 2.0f);
  // The mirrored eye's camera model mirrors too.
  const Eigen::Vector3d p(0.5, 0.1, 1.0);
  EXPECT_NEAR(pre.output_camera(0).project(p).pixel.x() + pre.output_camera(1).project(p).pixel.x(),
              255.0, 1e-9);
}

}  // namespace
}  // namespace ego3dpose::preproc

namespace ego3dpose::preproc {
namespace {

TEST(Preprocess, AreaFilterMatchesOpenCvInterArea) {
  KannalaBrandtCamera::Params p;
  p.width = p.height = 1024;
  p.fx = p.fy = 300;
  p.cx = p.cy = 511.5;
  const KannalaBrandtCamera camera(p);
  cv::Mat image(1024, 1024, CV_8UC3);
  cv::randu(image, 0, 255);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 2.0);  // natural-image-like correlations
  for (const int size : {256, 300}) {  // 256: the fused integer box path; 300: cv::resize
    PreprocConfig config;
    config.output_size = size;
    ViewPreprocessor pre(plan_egocap_crop(camera, size, false), config);
    std::vector<float> chw(3 * static_cast<size_t>(size * size));
    ASSERT_EQ(pre.run(image, ChannelOrder::kBgr, chw.data()), Status::kOk);
    cv::Mat expected;
    cv::resize(image, expected, cv::Size(size, size), 0, 0, cv::INTER_AREA);
    double worst = 0;
    for (int y = 0; y < size; ++y) {
      for (int x = 0; x < size; ++x) {
        const double r = static_cast<double>(chw[static_cast<size_t>(y * size + x)]) * 0.229 + 0.485;
        worst = std::max(worst, std::abs(r * 255.0 - expected.at<cv::Vec3b>(y, x)[2]));
      }
    }
    // OpenCV rounds its result to 8 bits; we keep the exact mean.
    EXPECT_LE(worst, 0.5 + 1e-3) << size;
  }
}

}  // namespace
}  // namespace ego3dpose::preproc
