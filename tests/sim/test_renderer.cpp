// The renderer and its ground truth: 2D labels are the rig's projection of the 3D labels,
// visible joints are on the body in the image, results are deterministic, and the direct
// 256×256 path matches crop-and-resize of the native render.
#include <cmath>
#include <numeric>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include <ego3dpose/core/rig.hpp>
#include <ego3dpose/preproc/preprocess.hpp>
#include <ego3dpose/sim/synth.hpp>

namespace ego3dpose::sim {
namespace {

StereoRig default_rig() {
  return load_rig(std::string(EGO3DPOSE_SOURCE_DIR) + "/config/rigs/glasses-kb-1024.yaml");
}

std::unique_ptr<CameraModel> camera_256(const CameraModel& native) {
  return preproc::ViewPreprocessor(preproc::plan_egocap_crop(native, 256, false),
                                   preproc::PreprocConfig{})
      .output_camera(native);
}

SynthConfig test_config() {
  SynthConfig c;
  c.frames_per_sequence = 12;
  c.frame_stride = 5;
  c.motion_paths.clear();  // procedural only: no files needed
  return c;
}

std::unique_ptr<SynthGenerator> generator_256(uint64_t seed, SynthConfig config = test_config()) {
  const StereoRig rig = default_rig();
  return std::make_unique<SynthGenerator>(config, rig, camera_256(*rig.left),
                                          camera_256(*rig.right), seed);
}

TEST(GroundTruth, TwoDIsTheRigProjectionOfThreeD) {
  const StereoRig rig = default_rig();
  const auto gen = generator_256(3);
  const preproc::CropPlan plan = preproc::plan_egocap_crop(*rig.left, 256, false);
  for (int s = 0; s < 4; ++s) {
    const Sequence seq = gen->make_sequence(s);
    for (size_t f = 0; f < seq.frame_indices.size(); f += 4) {
      const RenderedFrame frame = gen->render_frame(seq, f, false, false);
      // The rig's two cameras share an orientation: left − right is one vector for all joints.
      const Eigen::Vector3d baseline =
          frame.views[0].p_joint_in_cam[0] - frame.views[1].p_joint_in_cam[0];
      EXPECT_NEAR(baseline.norm(), rig.baseline_m(), 1e-9);
      for (size_t j = 0; j < 16; ++j) {
        // The native 1024 model projects the 3D label to the native pixel; the preprocessing crop
        // maps it to the 256 label.
        const Projection native = rig.left->project(frame.views[0].p_joint_in_cam[j]);
        const Eigen::Vector2d expected = plan.source_to_output.apply(native.pixel);
        EXPECT_NEAR((expected - frame.views[0].pts2d[j]).norm(), 0.0, 1e-6);
        EXPECT_NEAR(
            ((frame.views[0].p_joint_in_cam[j] - frame.views[1].p_joint_in_cam[j]) - baseline)
                .norm(),
            0.0, 1e-9);
        // Camera-frame joints are the world joints seen from the camera pose.
        const Eigen::Vector3d world =
            frame.views[1].T_world_from_cam * frame.views[1].p_joint_in_cam[j];
        EXPECT_NEAR(
            (world - frame.pose.p_world[static_cast<size_t>(unrealego_body_joints()[j])]).norm(),
            0.0, 1e-9);
      }
    }
  }
}

TEST(GroundTruth, VisibleJointsAreRenderedOnTheBody) {
  const auto gen = generator_256(11);
  int visible = 0, on_body = 0, in_view = 0;
  for (int s = 0; s < 6; ++s) {
    const Sequence seq = gen->make_sequence(s);
    for (size_t f = 0; f < seq.frame_indices.size(); f += 3) {
      const RenderedFrame frame = gen->render_frame(seq, f, true, false);
      for (size_t v = 0; v < 2; ++v) {
        for (int j = 0; j < 16; ++j) {
          const auto& gt = frame.views[v];
          if (gt.in_view[static_cast<size_t>(j)]) ++in_view;
          if (!gt.visible(j)) continue;
          ++visible;
          const Eigen::Vector2d p = gt.pts2d[static_cast<size_t>(j)];
          const int x = static_cast<int>(std::lround(p.x())),
                    y = static_cast<int>(std::lround(p.y()));
          ASSERT_TRUE(x >= 0 && y >= 0 && x < 256 && y < 256);
          if (frame.labels[v].at<uint8_t>(y, x) != kBackgroundLabel) ++on_body;
        }
      }
    }
  }
  EXPECT_GT(in_view, 200);
  EXPECT_GT(visible, 100);
  // Rounding to the pixel centre can step off a thin limb's silhouette now and then.
  EXPECT_GE(on_body, visible * 97 / 100) << on_body << " of " << visible;
}

TEST(Renderer, DeterministicForASeed) {
  const auto a = generator_256(5);
  const auto b = generator_256(5);
  const auto c = generator_256(6);
  const Sequence sa = a->make_sequence(2), sb = b->make_sequence(2), sc = c->make_sequence(2);
  const RenderedFrame fa = a->render_frame(sa, 3), fb = b->render_frame(sb, 3),
                      fc = c->render_frame(sc, 3);
  for (size_t v = 0; v < 2; ++v) {
    EXPECT_EQ(cv::norm(fa.images[v], fb.images[v], cv::NORM_INF), 0.0);
    EXPECT_EQ(fa.views[v].pts2d[6], fb.views[v].pts2d[6]);
  }
  EXPECT_GT(cv::norm(fa.images[0], fc.images[0], cv::NORM_L1), 0.0);
  EXPECT_EQ(sa.relative_path(), sb.relative_path());
}

TEST(Renderer, Direct256MatchesCropAndResizeOfTheNativeRender) {
  const StereoRig rig = default_rig();
  const SynthConfig config = test_config();
  SynthGenerator native(config, rig, rig.left->clone(), rig.right->clone(), 9);
  const auto direct = generator_256(9);
  preproc::PreprocConfig pc;
  preproc::ViewPreprocessor pre_native(preproc::plan_egocap_crop(*rig.left, 256, false), pc);
  preproc::ViewPreprocessor pre_direct(
      preproc::plan_egocap_crop(direct->render_camera(0), 256, false), pc);
  double total = 0.0;
  size_t count = 0;
  for (int s = 0; s < 3; ++s) {
    const Sequence seq = native.make_sequence(s);
    const RenderedFrame big = native.render_frame(seq, 4, false, false);
    const RenderedFrame small = direct->render_frame(direct->make_sequence(s), 4, false, false);
    ASSERT_EQ(big.images[0].cols, 1024);
    ASSERT_EQ(small.images[0].cols, 256);
    std::vector<float> a(3 * 256 * 256), b(3 * 256 * 256);
    ASSERT_EQ(pre_native.run(big.images[0], preproc::ChannelOrder::kBgr, a.data()),
              preproc::Status::kOk);
    ASSERT_EQ(pre_direct.run(small.images[0], preproc::ChannelOrder::kBgr, b.data()),
              preproc::Status::kOk);
    for (size_t i = 0; i < a.size(); ++i) {
      // Back to 0..255 units (std ≈ 0.225 per channel).
      total += static_cast<double>(std::abs(a[i] - b[i])) * 0.225 * 255.0;
      ++count;
    }
  }
  const double mean_abs = total / static_cast<double>(count);
  // Stated tolerance (docs/datasets.md): mean absolute difference under 4 grey levels; the
  // difference is aliasing (one ray per 256-pixel vs the average of 16 native rays).
  EXPECT_LT(mean_abs, 4.0) << mean_abs;
  std::printf("direct-256 vs crop-and-resize: mean |diff| %.2f grey levels\n", mean_abs);
}

TEST(Rig, GlassesLookForwardAndDownFromInFrontOfTheEyes) {
  const auto gen = generator_256(4);
  for (int s = 0; s < 5; ++s) {
    const Sequence seq = gen->make_sequence(s);
    const RenderedFrame frame = gen->render_frame(seq, 0, false, false);
    const Eigen::Matrix3d R_head = frame.pose.R_world_head.toRotationMatrix();
    for (size_t v = 0; v < 2; ++v) {
      const Eigen::Isometry3d& T = frame.views[v].T_world_from_cam;
      const Eigen::Vector3d axis_in_head = R_head.transpose() * T.linear().col(2);
      EXPECT_GT(axis_in_head.x(), 0.4);   // forward
      EXPECT_LT(axis_in_head.z(), -0.4);  // and down
      const Eigen::Vector3d pos_in_head =
          R_head.transpose() * (T.translation() - frame.pose.p_world[kHead]);
      EXPECT_GT(pos_in_head.x(), 0.08);  // in front of the face
    }
    EXPECT_NEAR((frame.views[0].T_world_from_cam.translation() -
                 frame.views[1].T_world_from_cam.translation())
                    .norm(),
                0.10, 1e-9);
    EXPECT_GE(seq.subject.height_m, 1.5);
    EXPECT_LE(seq.subject.height_m, 2.0);
  }
}

TEST(Renderer, ImageCircleIsBlackOutside) {
  const auto gen = generator_256(2);
  const RenderedFrame f = gen->render_frame(gen->make_sequence(0), 0);  // with augmentation
  EXPECT_EQ(f.images[0].at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(f.images[1].at<cv::Vec3b>(255, 255), cv::Vec3b(0, 0, 0));
  EXPECT_GT(cv::norm(f.images[0].at<cv::Vec3b>(128, 128)), 10.0);
}

}  // namespace
}  // namespace ego3dpose::sim

namespace ego3dpose::sim {
namespace {

// UnrealEgo's own OCam calibration (reference §3.1): the renderer takes any core camera model.
TEST(Renderer, RendersThroughAnOcamModel) {
  OcamCamera::Params p;
  p.poly_cam2world = {-516.7691300636768,   0,
                      0.001827567433476,    -0.000009458375642153957,
                      4.460350926140045e-8, -9.434841474792276e-11,
                      8.099831344095236e-14};
  p.poly_world2cam = {541.084422,  133.996745, -53.833198, 60.96083,    -24.78051,
                      12.451492,   -30.240511, 26.90122,   116.38499,   -133.991117,
                      -141.904687, 184.05592,  107.45616,  -125.552875, -55.66342,
                      44.209519,   18.234651,  -6.410899,  -2.737066};
  p.width = p.height = 1024;
  p.center_u = 510.8730105600536;
  p.center_v = 511.1183388444314;
  p.c = 0.999997845608931;
  p.d = -0.00003641214346960503;
  p.e = -0.0000492182252254407;
  p.image_circle_radius = 512;
  const OcamCamera native(p);
  const auto cam =
      native.transformed(PixelTransform{0.25, 0.25, 0.25 * 0.5 - 0.5, 0.25 * 0.5 - 0.5}, 256, 256);
  const CameraRays rays(*cam);
  // Most of the image circle has rays.
  EXPECT_GT(static_cast<double>(rays.valid_pixels()), 0.9 * M_PI * 128 * 128);
  StereoRig rig = default_rig();
  rig.left = cam->clone();
  rig.right = cam->clone();
  SynthGenerator gen(test_config(), rig, cam->clone(), cam->clone(), 8);
  const Sequence seq = gen.make_sequence(1);
  const RenderedFrame f = gen.render_frame(seq, 2, true, false);
  int body = 0;
  for (int y = 0; y < 256; ++y) {
    for (int x = 0; x < 256; ++x)
      body += f.labels[0].at<uint8_t>(y, x) != kBackgroundLabel ? 1 : 0;
  }
  EXPECT_GT(body, 1000);  // the wearer is in view
  for (size_t j = 0; j < 16; ++j) {
    EXPECT_NEAR((cam->project(f.views[0].p_joint_in_cam[j]).pixel - f.views[0].pts2d[j]).norm(),
                0.0, 1e-9);
  }
}

}  // namespace
}  // namespace ego3dpose::sim
