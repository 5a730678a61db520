#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/core/targets.hpp>
#include <ego3dpose/model/lifter_context.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/nn/geometric_lifter.hpp>
#include <ego3dpose/model/nn/networks.hpp>

#include "../support/temp_dir.hpp"
#include "model_test_util.hpp"

namespace ego3dpose::model {
namespace {

// An equidistant 190° fisheye filling a 64×64 input, like the benchmark rig's preprocessed view.
KannalaBrandtCamera fisheye(int size = 64) {
  KannalaBrandtCamera::Params p;
  p.width = p.height = size;
  p.image_circle_radius = 0.5 * size;
  p.fx = p.fy = p.image_circle_radius / (95.0 * M_PI / 180.0);
  p.cx = p.cy = 0.5 * (size - 1);
  return KannalaBrandtCamera(p);
}

// The benchmark's geometry: cameras 10 cm apart along x, the right one yawed 5° inwards.
Eigen::Isometry3d left_from_right() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(5.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.1, 0.0, 0.0);
  return T;
}

TEST(HeatmapKeypoints, FindsTheSubPixelCentreOfABlob) {
  // A σ = 1 Gaussian centred between heatmap pixels, in channel 1 of the right view.
  const int64_t h = 16, s = 64;
  torch::Tensor maps = torch::zeros({1, 4, h, h});
  const double cx = 5.3, cy = 9.6;
  for (int64_t y = 0; y < h; ++y) {
    for (int64_t x = 0; x < h; ++x) {
      const double dx = static_cast<double>(x) - cx, dy = static_cast<double>(y) - cy;
      maps[0][3][y][x] = std::exp(-0.5 * (dx * dx + dy * dy));
    }
  }
  torch::Tensor uv, conf;
  heatmap_keypoints(maps, s, 2, uv, conf);
  ASSERT_EQ(uv.sizes(), (torch::IntArrayRef{1, 2, 2, 2}));
  // Heatmap pixel x is input pixel 4x + 1.5.
  // The window truncates the blob off-centre: a bias of a few hundredths of a heatmap pixel.
  EXPECT_NEAR(uv[0][1][1][0].item<double>(), 4 * cx + 1.5, 0.25);
  EXPECT_NEAR(uv[0][1][1][1].item<double>(), 4 * cy + 1.5, 0.25);
  EXPECT_NEAR(conf[0][1][1].item<double>(), std::exp(-0.5 * (0.09 + 0.16)), 1e-5);
  // Window 0 is the plain maximum (the heatmap pixel's centre); an all-zero map stays finite.
  heatmap_keypoints(maps, s, 0, uv, conf);
  EXPECT_FLOAT_EQ(uv[0][1][1][0].item<float>(), 4 * 5 + 1.5F);
  EXPECT_TRUE(torch::isfinite(uv).all().item<bool>());
  EXPECT_FLOAT_EQ(conf[0][0][0].item<float>(), 0.0F);
}

TEST(HeatmapKeypoints, ReadsSubpixelTargetsBackAtTheirJoints) {
  // The targets' pixel convention and the keypoint reader's must agree: a joint drawn into a
  // sub-pixel target map is read back where it was, while the reference's cell-snapped maps
  // lose up to a cell (4 input pixels) per axis.
  const Skeleton& sk = unrealego_skeleton();
  targets::TargetOptions options;
  options.image_size = 256;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(12.0, 243.0);
  std::vector<Eigen::Vector2d> pts(static_cast<size_t>(sk.num_joints()));
  for (auto& p : pts)
    p = {u(rng), u(rng)};
  auto read_back = [&](bool subpixel) {
    options.subpixel_joints = subpixel;
    const std::vector<float> maps = targets::joint_heatmaps(sk, pts, options);
    const int64_t c = static_cast<int64_t>(sk.heatmap_joints().size());
    // Both views show the same maps (the reader wants [B, 2·C, H, W]).
    torch::Tensor one = torch::from_blob(const_cast<float*>(maps.data()), {1, c, 64, 64}).clone();
    torch::Tensor uv, conf;
    heatmap_keypoints(torch::cat({one, one}, 1), 256, 2, uv, conf);
    double worst = 0.0, mean = 0.0;
    for (int64_t k = 0; k < c; ++k) {
      const Eigen::Vector2d want =
          pts[static_cast<size_t>(sk.heatmap_joints()[static_cast<size_t>(k)])];
      const Eigen::Vector2d got(uv[0][0][k][0].item<double>(), uv[0][0][k][1].item<double>());
      worst = std::max(worst, (got - want).norm());
      mean += (got - want).norm() / static_cast<double>(c);
    }
    return std::make_pair(worst, mean);
  };
  const auto [subpixel_worst, subpixel_mean] = read_back(true);
  const auto [snapped_worst, snapped_mean] = read_back(false);
  // The window's truncation of an off-centre blob leaves a bias of < 0.05 cells per axis.
  EXPECT_LT(subpixel_worst, 0.3);
  EXPECT_GT(snapped_mean, 1.0);  // uniform over a 4-px cell: ~1.5 px on average
  EXPECT_GT(snapped_worst, 2.0);
}

using test_util::tiny_lifter_config;

// Saves a lifter model's checkpoint in `dir` and loads it back.
Ego3DPoseNet save_and_load(Ego3DPoseNet& net, const ModelConfig& config, const test::TempDir& dir,
                           CheckpointInfo& read_info) {
  CheckpointInfo info;
  info.model = config;
  info.stage = "lifter";
  save_model(dir.file("m.ckpt"), info, net);
  return load_model(dir.file("m.ckpt"), &read_info);
}

TEST(LifterGeometry, RaysMatchTheCameraModel) {
  const KannalaBrandtCamera cam = fisheye();
  const LifterGeometry g = LifterGeometry::from_cameras(cam, cam, left_from_right(), 65);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(4.0, 59.0);
  const Eigen::Matrix3d R = left_from_right().linear();
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d px(u(rng), u(rng));
    if ((px - cam.principal_point()).norm() > 0.95 * cam.image_circle_radius()) continue;
    const Eigen::Vector3d want_left = cam.unproject(px);
    const Eigen::Vector3d want_right = R * cam.unproject(px);
    const double angle_left = std::acos(std::clamp(
        static_cast<double>(g.ray(0, px.cast<float>()).cast<double>().dot(want_left)), -1.0, 1.0));
    const double angle_right = std::acos(std::clamp(
        static_cast<double>(g.ray(1, px.cast<float>()).cast<double>().dot(want_right)), -1.0, 1.0));
    EXPECT_LT(angle_left, 0.1 * M_PI / 180.0) << px.transpose();
    EXPECT_LT(angle_right, 0.1 * M_PI / 180.0) << px.transpose();
  }
  EXPECT_NEAR(g.max_ray_angle(g), 0.0, 1e-6);
}

TEST(GeometricLifter, RaysAndTriangulationRecoverAKnownPoint) {
  const KannalaBrandtCamera cam = fisheye();
  const Eigen::Isometry3d T = left_from_right();
  LifterConfig config;
  config.ray_grid = 129;
  GeometricLifter lifter(config, 1, 1, 64);
  lifter->set_geometry(LifterGeometry::from_cameras(cam, cam, T, config.ray_grid));
  // Points a hand or a knee can be at: 0.3–0.9 m below and in front of the glasses.
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.2, 0.5, 0.3), Eigen::Vector3d(-0.3, 0.4, 0.5),
                                   Eigen::Vector3d(0.05, 0.8, 0.2)}) {
    const Eigen::Vector2d l = cam.project(p).pixel;
    const Eigen::Vector2d r = cam.project(T.inverse() * p).pixel;
    torch::Tensor uv = torch::tensor({static_cast<float>(l.x()), static_cast<float>(l.y()),
                                      static_cast<float>(r.x()), static_cast<float>(r.y())})
                           .view({1, 2, 1, 2});
    const torch::Tensor rays = lifter->rays(uv);
    const torch::Tensor point =
        triangulate_midpoint(rays.select(1, 0), rays.select(1, 1), lifter->right_origin);
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(point[0][0][k].item<double>(), p[k], 0.01) << p.transpose();
  }
  // Parallel rays (a point at infinity) stay finite, at the depth limit.
  const torch::Tensor ray = torch::tensor({0.0F, 0.0F, 1.0F}).view({1, 3});
  const torch::Tensor far =
      triangulate_midpoint(ray, ray, torch::tensor({0.1F, 0.0F, 0.0F}), 0.05, 4.0);
  EXPECT_NEAR(far[0][2].item<double>(), 4.0, 1e-4);
}

TEST(GeometricLifter, StartsAtTheMeanPoseAndSurvivesACheckpoint) {
  ModelConfig config = tiny_lifter_config();
  config.normalisation.pose_unit_m = 1.0;
  Ego3DPoseNet net(config);
  ASSERT_TRUE(net->lifter);
  EXPECT_FALSE(net->autoencoder);  // the paper's stage 2 is not built alongside
  const KannalaBrandtCamera cam = fisheye();
  net->lifter->set_geometry(LifterGeometry::from_cameras(cam, cam, left_from_right(), 17));
  const int64_t nj = config.num_joints();
  std::vector<float> mean(static_cast<size_t>(3 * nj)), std(mean.size(), 0.2F);
  for (size_t i = 0; i < mean.size(); ++i)
    mean[i] = 0.01F * static_cast<float>(i);
  net->lifter->set_pose_statistics(mean, std);
  net->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor left = torch::randn({2, 3, 64, 64});
  const torch::Tensor right = torch::randn({2, 3, 64, 64});
  const Ego3DPoseOutput out = net->forward(left, right);
  ASSERT_EQ(out.stage2.pose.sizes(), (torch::IntArrayRef{2, nj, 3}));
  EXPECT_TRUE(torch::allclose(out.stage2.pose[1].flatten(), torch::tensor(mean), 1e-5, 1e-6));
  ASSERT_EQ(out.keypoints_uv.sizes(), (torch::IntArrayRef{2, 2, config.num_heatmaps(), 2}));

  // The geometry and the standardisation travel in the checkpoint.
  test::TempDir dir;
  CheckpointInfo read_info;
  Ego3DPoseNet loaded = save_and_load(net, config, dir, read_info);
  EXPECT_TRUE(read_info.model.lifter.enabled);
  EXPECT_EQ(read_info.model.lifter.hidden, 32);
  loaded->eval();
  EXPECT_NEAR(loaded->lifter->geometry().max_ray_angle(net->lifter->geometry()), 0.0, 1e-6);
  EXPECT_TRUE(torch::allclose(loaded->forward(left, right).stage2.pose, out.stage2.pose));
}

// A seeded tiny lifter model in metres, its lifter given the benchmark-like geometry.
Ego3DPoseNet seeded_lifter_net(ModelConfig& config, uint64_t seed) {
  config.normalisation.pose_unit_m = 1.0;
  torch::manual_seed(seed);
  Ego3DPoseNet net(config);
  const KannalaBrandtCamera cam = fisheye();
  net->lifter->set_geometry(LifterGeometry::from_cameras(cam, cam, left_from_right(), 17));
  return net;
}

TEST(GeometricLifter, AnEnsembleAveragesItsMembersAndKeepsThemInItsCheckpoint) {
  ModelConfig config = tiny_lifter_config();
  config.lifter.members = 3;
  Ego3DPoseNet net = seeded_lifter_net(config, 4);
  GeometricLifter& lifter = net->lifter;
  ASSERT_EQ(lifter->members.size(), 3U);
  {
    torch::NoGradGuard no_grad;
    for (LifterMlp& member : lifter->members)
      member->output->weight.normal_(0.0, 0.05);  // three different estimates
  }
  // The first member's layers keep the names of a one-member lifter's.
  const auto names = lifter->named_parameters().keys();
  EXPECT_NE(std::find(names.begin(), names.end(), "output.weight"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "member2.output.weight"), names.end());
  lifter->eval();
  torch::NoGradGuard no_grad;
  const int64_t nh = config.num_heatmaps();
  const torch::Tensor uv = 10.0 + 40.0 * torch::rand({4, 2, nh, 2});
  const torch::Tensor confidence = torch::rand({4, 2, nh});
  const std::vector<torch::Tensor> each = lifter->forward_members_standardised(uv, confidence);
  ASSERT_EQ(each.size(), 3U);
  EXPECT_FALSE(torch::allclose(each[0], each[1]));
  const torch::Tensor mean = (each[0] + each[1] + each[2]) / 3.0;
  EXPECT_TRUE(torch::allclose(lifter->forward_standardised(uv, confidence), mean, 1e-5, 1e-6));

  test::TempDir dir;
  CheckpointInfo read_info;
  Ego3DPoseNet loaded = save_and_load(net, config, dir, read_info);
  EXPECT_EQ(read_info.model.lifter.members, 3);
  loaded->eval();
  EXPECT_TRUE(
      torch::allclose(loaded->lifter->forward_standardised(uv, confidence), mean, 1e-5, 1e-6));

  // Training switches every member's dropout on, the first one's included.
  lifter->train();
  const std::vector<torch::Tensor> noisy = lifter->forward_members_standardised(uv, confidence);
  EXPECT_FALSE(torch::allclose(noisy[0], lifter->forward_members_standardised(uv, confidence)[0]));
}

TEST(GeometricLifter, ATemporalLifterReadsItsWindowAndTakesOneFrameAsAStillHistory) {
  ModelConfig config = tiny_lifter_config();
  config.lifter.history = 2;
  Ego3DPoseNet net = seeded_lifter_net(config, 6);
  GeometricLifter& lifter = net->lifter;
  ASSERT_EQ(lifter->window(), 3);
  {
    torch::NoGradGuard no_grad;
    lifter->members.front()->output->weight.normal_(0.0, 0.05);
  }
  net->eval();
  torch::NoGradGuard no_grad;
  const int64_t nh = config.num_heatmaps();
  const torch::Tensor uv = 10.0 + 40.0 * torch::rand({4, 2, nh, 2});
  const torch::Tensor confidence = torch::rand({4, 2, nh});
  const torch::Tensor still_uv = uv.unsqueeze(1).repeat({1, 3, 1, 1, 1});
  const torch::Tensor still_confidence = confidence.unsqueeze(1).repeat({1, 3, 1, 1});
  const torch::Tensor one = lifter->forward(uv, confidence);
  EXPECT_TRUE(torch::allclose(lifter->forward(still_uv, still_confidence), one, 1e-5, 1e-6));
  // The earlier frames count: the same current frame after a moving history gives another pose.
  torch::Tensor moving_uv = still_uv.clone();
  moving_uv.narrow(1, 1, 2).add_(5.0);
  EXPECT_FALSE(torch::allclose(lifter->forward(moving_uv, still_confidence), one, 1e-3, 1e-4));
  EXPECT_THROW(lifter->forward(still_uv.narrow(1, 0, 2), still_confidence.narrow(1, 0, 2)),
               std::invalid_argument);
  // Mirror averaging mirrors every frame of a window.
  net->set_mirror_average(true);
  EXPECT_TRUE(torch::allclose(net->lift(still_uv, still_confidence), net->lift(uv, confidence),
                              1e-5, 1e-6));

  test::TempDir dir;
  CheckpointInfo read_info;
  Ego3DPoseNet loaded = save_and_load(net, config, dir, read_info);
  EXPECT_EQ(read_info.model.lifter.history, 2);
  EXPECT_DOUBLE_EQ(read_info.model.lifter.history_interval_s, config.lifter.history_interval_s);
  loaded->eval();
  EXPECT_TRUE(torch::allclose(loaded->lifter->forward(moving_uv, still_confidence),
                              lifter->forward(moving_uv, still_confidence), 1e-5, 1e-6));
}

TEST(LifterGeometry, MirrorAsymmetryIsZeroForAMirroredPairAndTheYawOtherwise) {
  const KannalaBrandtCamera cam = fisheye();
  Eigen::Isometry3d mirrored = Eigen::Isometry3d::Identity();
  mirrored.translation() = Eigen::Vector3d(0.1, 0.0, 0.0);  // equal cameras, side by side
  EXPECT_LT(LifterGeometry::from_cameras(cam, cam, mirrored, 33).mirror_asymmetry(),
            0.01 * M_PI / 180.0);
  // Only the right camera yawed 5°: no longer its own mirror image, by about the yaw.
  const double yawed =
      LifterGeometry::from_cameras(cam, cam, left_from_right(), 33).mirror_asymmetry() * 180.0 /
      M_PI;
  EXPECT_GT(yawed, 4.5);
  EXPECT_LT(yawed, 10.5);
}

// Mirror averaging (model.lifter.mirror_average): left/right joints pair up, the averaged maps
// are the mean of the pair's and the mapped-back mirror image's, and averaging the mirror image
// gives the mirror image of the average (a missing flip, view swap or joint swap on one side
// breaks it).
TEST(MirrorAverage, JointOrderSwapsLeftAndRightOnly) {
  const Skeleton& skeleton = unrealego_skeleton();
  const std::vector<int64_t> order = mirrored_heatmap_order(skeleton);
  const std::vector<int>& joints = skeleton.heatmap_joints();
  ASSERT_EQ(order.size(), joints.size());
  for (size_t k = 0; k < order.size(); ++k) {
    const std::string name = skeleton.joint(joints[k]).name;
    const std::string partner = skeleton.joint(joints[static_cast<size_t>(order[k])]).name;
    EXPECT_EQ(order[static_cast<size_t>(order[k])], static_cast<int64_t>(k)) << name;
    if (name.size() > 2 && name.substr(name.size() - 2) == "_l") {
      EXPECT_EQ(partner, name.substr(0, name.size() - 2) + "_r");
    } else if (name.size() > 2 && name.substr(name.size() - 2) == "_r") {
      EXPECT_EQ(partner, name.substr(0, name.size() - 2) + "_l");
    } else {
      EXPECT_EQ(partner, name);
    }
  }
}

TEST(MirrorAverage, AveragesThePairWithItsMirrorImageAndCommutesWithMirroring) {
  torch::manual_seed(3);
  ModelConfig config = tiny_lifter_config();
  config.lifter.mirror_average = true;
  Ego3DPoseNet net(config);
  net->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor left = torch::randn({2, 3, 64, 64});
  const torch::Tensor right = torch::randn({2, 3, 64, 64});
  torch::Tensor averaged, pe, back;
  net->mirror_averaged_heatmaps(left, right, averaged, pe, &back);
  torch::Tensor plain, plain_pe;
  net->heatmaps(left, right, plain, plain_pe);
  EXPECT_TRUE(torch::allclose(averaged, 0.5 * (plain + back), 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(pe, plain_pe, 1e-5, 1e-6));
  EXPECT_FALSE(torch::allclose(back, plain, 1e-2, 1e-3));  // a random net is not symmetric

  // The mirror image of the pair, averaged, is the average mirrored: views swapped, maps
  // flipped, left/right joints swapped.
  torch::Tensor of_mirror, unused;
  net->mirror_averaged_heatmaps(right.flip({3}), left.flip({3}), of_mirror, unused);
  const int64_t nh = config.num_heatmaps();
  const torch::Tensor order = torch::tensor(mirrored_heatmap_order(config.skeleton()));
  const torch::Tensor expected = torch::cat({averaged.narrow(1, nh, nh).index_select(1, order),
                                             averaged.narrow(1, 0, nh).index_select(1, order)},
                                            1)
                                     .flip({3});
  EXPECT_TRUE(torch::allclose(of_mirror, expected, 1e-4, 1e-5));

  // forward() reads its keypoints from the averaged maps; the setting travels in the checkpoint.
  const Ego3DPoseOutput out = net->forward(left, right);
  EXPECT_TRUE(torch::allclose(out.joint_heatmaps, averaged, 1e-5, 1e-6));
  test::TempDir dir;
  CheckpointInfo read_info;
  (void)save_and_load(net, config, dir, read_info);
  EXPECT_TRUE(read_info.model.lifter.mirror_average);
}

// The mirror image of a pair, as geometry: a body seen by a rig that is its own mirror image,
// and the mirrored body (reflected through the mid-plane, left and right swapped) seen by the
// same rig. The keypoints and pose the model reads for the mirror image are those of the mirrored
// body.
TEST(MirrorAverage, MirroredKeypointsAndPoseAreThoseOfTheMirroredBody) {
  const KannalaBrandtCamera cam = fisheye(64);
  const Eigen::Vector3d right_centre(0.1, 0.0, 0.0);  // equal cameras side by side
  const Skeleton& skeleton = unrealego_skeleton();
  const std::vector<int>& heatmap_joints = skeleton.heatmap_joints();
  const auto nj = static_cast<int64_t>(skeleton.num_joints());
  const auto nh = static_cast<int64_t>(heatmap_joints.size());
  const std::vector<int64_t> joint_order = mirrored_joint_order(skeleton);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> lateral(-0.4, 0.5), depth(0.3, 1.2);
  std::vector<Eigen::Vector3d> body(static_cast<size_t>(nj));
  for (auto& p : body)
    p = Eigen::Vector3d(lateral(rng), lateral(rng), depth(rng));
  // Reflection through the plane x = 0.05 (the baseline's bisector), partners swapped.
  std::vector<Eigen::Vector3d> mirrored(body.size());
  for (size_t j = 0; j < body.size(); ++j) {
    const Eigen::Vector3d& q = body[static_cast<size_t>(joint_order[j])];
    mirrored[j] = Eigen::Vector3d(right_centre.x() - q.x(), q.y(), q.z());
  }
  auto keypoints = [&](const std::vector<Eigen::Vector3d>& points) {
    torch::Tensor uv = torch::zeros({1, 2, nh, 2});
    for (int64_t view = 0; view < 2; ++view) {
      for (int64_t k = 0; k < nh; ++k) {
        const Eigen::Vector3d p =
            points[static_cast<size_t>(heatmap_joints[static_cast<size_t>(k)])] -
            (view == 1 ? right_centre : Eigen::Vector3d::Zero());
        const Eigen::Vector2d px = cam.project(p).pixel;
        uv[0][view][k][0] = px.x();
        uv[0][view][k][1] = px.y();
      }
    }
    return uv;
  };
  auto pose = [&](const std::vector<Eigen::Vector3d>& points) {
    torch::Tensor t = torch::zeros({1, nj, 3});
    for (int64_t j = 0; j < nj; ++j)
      for (int64_t c = 0; c < 3; ++c)
        t[0][j][c] = points[static_cast<size_t>(j)][c] - points[0][c];  // pelvis-relative
    return t;
  };
  const torch::Tensor confidence = torch::rand({1, 2, nh});
  torch::Tensor mirrored_uv, mirrored_confidence;
  mirror_keypoints(keypoints(body), confidence, mirrored_heatmap_order(skeleton), 64, mirrored_uv,
                   mirrored_confidence);
  EXPECT_LT((mirrored_uv - keypoints(mirrored)).abs().max().item<double>(), 1e-3);
  // Each mirrored joint's peak value is its partner's, from the other view.
  const std::vector<int64_t> heatmap_order = mirrored_heatmap_order(skeleton);
  EXPECT_FLOAT_EQ(mirrored_confidence[0][0][2].item<float>(),
                  confidence[0][1][heatmap_order[2]].item<float>());

  const torch::Tensor right_origin = torch::tensor({0.1F, 0.0F, 0.0F});
  EXPECT_LT((mirror_pose(pose(mirrored), joint_order, right_origin) - pose(body))
                .abs()
                .max()
                .item<double>(),
            1e-6);
  EXPECT_LT(
      (mirror_pose(mirror_pose(pose(body), joint_order, right_origin), joint_order, right_origin) -
       pose(body))
          .abs()
          .max()
          .item<double>(),
      1e-6);
}

// A model config that must be refused, with an error naming `key`.
void expect_refused_naming(const std::string& yaml, const std::string& key) {
  ModelConfig c;
  ConfigReader reader = ConfigReader::from_string(yaml, "m.yaml");
  try {
    c.load(reader);
    FAIL() << "accepted: " << yaml;
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
  }
}

// A lifter whose output depends on its inputs (a new one starts at the mean pose).
void randomise_lifter_output(GeometricLifter& lifter) {
  torch::NoGradGuard no_grad;
  for (LifterMlp& member : lifter->members)
    member->output->weight.normal_(0.0, 0.3);
}

// Rows of lifter_context_row for `batch` frames with different downs and heights.
torch::Tensor context_rows(const LifterConfig& lifter, int64_t batch) {
  std::vector<float> rows;
  for (int64_t b = 0; b < batch; ++b) {
    LifterContext c;
    c.down_left = Eigen::Vector3f(0.3F * static_cast<float>(b), 1.0F, 0.5F).normalized();
    c.height_m = 1.6F + 0.1F * static_cast<float>(b);
    const std::vector<float> row = lifter_context_row(lifter, c);
    rows.insert(rows.end(), row.begin(), row.end());
  }
  return torch::tensor(rows).view({batch, lifter_context_features(lifter)});
}

TEST(GeometricLifter, ReadsItsContextAfterTheKeypointsAndUnknownAsZeros) {
  ModelConfig config = tiny_lifter_config();
  config.lifter.gravity_input = true;
  config.lifter.height_input = true;
  Ego3DPoseNet net = seeded_lifter_net(config, 4);
  randomise_lifter_output(net->lifter);
  net->eval();
  torch::NoGradGuard no_grad;
  const int64_t nh = config.num_heatmaps();
  const torch::Tensor uv = torch::rand({3, 2, nh, 2}) * 63.0;
  const torch::Tensor confidence = torch::rand({3, 2, nh});
  const torch::Tensor context = context_rows(config.lifter, 3);
  const torch::Tensor features = net->lifter->features(uv, confidence, context);
  const int64_t keypoint_features = lifter_features_per_joint() * nh;
  ASSERT_EQ(features.size(1), keypoint_features + 6);
  EXPECT_TRUE(torch::equal(features.narrow(1, keypoint_features, 6), context));
  EXPECT_TRUE(torch::equal(net->lifter->features(uv, confidence).narrow(1, keypoint_features, 6),
                           torch::zeros({3, 6})));
  // What it is told changes the pose; a context of another shape is refused.
  EXPECT_FALSE(torch::allclose(net->lifter->forward(uv, confidence, context),
                               net->lifter->forward(uv, confidence), 1e-3, 1e-4));
  EXPECT_THROW((void)net->lifter->forward(uv, confidence, context.narrow(1, 0, 4)),
               std::invalid_argument);
  // A model without a context reads the keypoints alone, as before.
  ModelConfig plain = tiny_lifter_config();
  EXPECT_EQ(seeded_lifter_net(plain, 4)->lifter->features(uv, confidence).size(1),
            keypoint_features);
}

// With gravity_frame the lifter reads its keypoints in an upright frame (down along +y) where
// down is known and in the camera's where it is not, and gives its pose back in the camera's.
TEST(GeometricLifter, AGravityFrameLifterReadsUprightKeypointsAndAnswersInTheCamerasFrame) {
  ModelConfig config = tiny_lifter_config();
  config.lifter.gravity_input = true;
  config.lifter.gravity_frame = true;
  Ego3DPoseNet net = seeded_lifter_net(config, 8);
  randomise_lifter_output(net->lifter);
  net->eval();
  torch::NoGradGuard no_grad;
  const int64_t nh = config.num_heatmaps();
  const torch::Tensor uv = torch::rand({2, 2, nh, 2}) * 63.0;
  const torch::Tensor confidence = torch::rand({2, 2, nh});
  LifterContext known;
  known.down_left = Eigen::Vector3f(0.0F, 0.6F, 0.8F);  // a camera pitched down
  std::vector<float> rows = lifter_context_row(config.lifter, known);
  const std::vector<float> unknown = lifter_context_row(config.lifter, {});
  rows.insert(rows.end(), unknown.begin(), unknown.end());
  const torch::Tensor context = torch::tensor(rows).view({2, 4});

  const torch::Tensor r = net->lifter->upright_from_camera(context, 2);
  // A rotation taking down to +y; the identity where down is unknown.
  EXPECT_TRUE(torch::allclose(torch::matmul(r[0], torch::tensor({0.0F, 0.6F, 0.8F})),
                              torch::tensor({0.0F, 1.0F, 0.0F}), 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(torch::matmul(r[0], r[0].t()), torch::eye(3), 1e-5, 1e-6));
  EXPECT_NEAR(torch::det(r[0]).item<float>(), 1.0F, 1e-5F);
  EXPECT_TRUE(torch::allclose(r[1], torch::eye(3)));
  // Its features: the camera frame's rotated (the left ray of the first joint).
  ModelConfig plain_config = config;
  plain_config.lifter.gravity_frame = false;
  Ego3DPoseNet plain = seeded_lifter_net(plain_config, 8);
  const torch::Tensor f = net->lifter->features(uv, confidence, context);
  const torch::Tensor g = plain->lifter->features(uv, confidence, context);
  EXPECT_TRUE(
      torch::allclose(f[0].narrow(0, 0, 3), torch::matmul(r[0], g[0].narrow(0, 0, 3)), 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(f[1], g[1]));
  // The pose comes back in the camera's frame: the upright output turned by Rᵀ.
  const torch::Tensor upright_pose =
      net->lifter->pose_m(net->lifter->forward_standardised(uv, confidence, context));
  const torch::Tensor pose = net->lifter->forward(uv, confidence, context);
  EXPECT_TRUE(torch::allclose(pose[0], torch::matmul(upright_pose[0], r[0]), 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(pose[1], upright_pose[1], 1e-5, 1e-6));
  // It needs gravity_input.
  expect_refused_naming("preset: lite\nlifter: {enabled: true, gravity_frame: true}\n",
                        "gravity_frame");
}

// Mirror averaging lifts the mirror image of the pair too; the mirror image's down is the
// pair's reflected through the plane between the cameras, so mirroring the whole input (both
// keypoints and down) mirrors the pose.
TEST(MirrorAverage, TheMirrorImageIsLiftedWithDownReflected) {
  ModelConfig config = tiny_lifter_config();
  config.lifter.mirror_average = true;
  config.lifter.gravity_input = true;
  config.lifter.height_input = true;
  Ego3DPoseNet net = seeded_lifter_net(config, 6);
  randomise_lifter_output(net->lifter);
  net->eval();
  torch::NoGradGuard no_grad;
  const Skeleton& skeleton = unrealego_skeleton();
  const int64_t nh = config.num_heatmaps();
  const torch::Tensor uv = torch::rand({3, 2, nh, 2}) * 63.0;
  const torch::Tensor confidence = torch::rand({3, 2, nh});
  const torch::Tensor context = context_rows(config.lifter, 3);
  torch::Tensor mirrored_uv, mirrored_confidence;
  mirror_keypoints(uv, confidence, mirrored_heatmap_order(skeleton), 64, mirrored_uv,
                   mirrored_confidence);
  // The cameras sit along x (left_from_right): the mirror plane's normal is x.
  torch::Tensor reflected = context.clone();
  reflected.select(1, 0).neg_();
  const torch::Tensor pose = net->lift(uv, confidence, context);
  const torch::Tensor of_mirror = net->lift(mirrored_uv, mirrored_confidence, reflected);
  const torch::Tensor expected =
      mirror_pose(pose, mirrored_joint_order(skeleton), net->lifter->right_origin);
  EXPECT_TRUE(torch::allclose(of_mirror, expected, 1e-4, 1e-5));
  EXPECT_FALSE(
      torch::allclose(net->lift(mirrored_uv, mirrored_confidence, context), expected, 1e-3, 1e-4));
}

TEST(MirrorAverage, AVariantWithoutJointHeatmapsIsRefusedNamingTheKey) {
  expect_refused_naming("preset: lite\nvariant: sm\nlifter: {mirror_average: true}\n",
                        "mirror_average");
}

TEST(GeometricLifter, AVariantWithoutJointHeatmapsIsRefused) {
  ModelConfig config = test_util::tiny_config(Variant::kSmOnly);
  config.lifter.enabled = true;
  EXPECT_THROW(config.validate(), std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose::model
