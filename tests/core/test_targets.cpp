// Training targets (reference §4.3, §4.4, §2.4) against the golden vectors of reference §11.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/core/targets.hpp>

namespace ego3dpose::targets {
namespace {

constexpr int kSize = 64;
constexpr size_t kPlane = static_cast<size_t>(kSize) * kSize;
constexpr double kGoldenTol = 1e-4;

// Reference §11: a synthetic skeleton in the left-camera frame (cm) and its fisheye 2D joints.
std::vector<Eigen::Vector3d> golden_pts3d() {
  return {{0, -8, 5},     {0, 5, 10},    {-18, 12, 15},  {18, 12, 15},
          {-28, 35, 20},  {28, 35, 20},  {-30, 55, 35},  {26, 52, 12},
          {-12, 60, 40},  {12, 60, 40},  {-14, 100, 55}, {14, 100, 50},
          {-15, 140, 70}, {15, 138, 65}, {-15, 145, 85}, {15, 143, 80}};
}

std::vector<Eigen::Vector2d> golden_pts2d() {
  return {{510.85715, 75.541317},   {510.881372, 740.757113}, {159.684182, 745.233127},
          {862.07889, 745.267698},  {217.385056, 877.981326}, {804.387683, 878.010217},
          {296.110647, 904.865902}, {739.422531, 968.196328}, {426.574076, 932.68652},
          {595.202645, 932.694819}, {448.328286, 957.980479}, {574.761522, 967.35032},
          {461.852269, 968.79937},  {561.216885, 974.130357}, {465.224618, 952.540209},
          {557.726401, 957.635595}};
}

struct GoldenLimb {
  double pixel_length;
  double theta;
  double sum_unblurred_sq;
  double max_blurred;
  double sum_blurred;
  double cos_map_max;
};

const std::array<GoldenLimb, 14> kGolden = {{
    {22.951607, -0.253328, 15.696931, 0.383081, 23.023722, 0.74171},
    {22.951656, -0.253328, 15.696931, 0.383081, 23.023722, 0.74171},
    {10.046638, -0.196783, 7.533747, 0.383758, 10.266874, 0.752703},
    {10.046073, -0.196783, 7.533747, 0.383758, 10.266874, 0.752703},
    {6.199347, -0.641115, 4.651383, 0.361216, 6.42914, 0.578978},
    {7.946788, 0.4372, 5.994887, 0.384493, 8.338108, 0.696655},
    {21.383911, -0.477006, 14.515357, 0.375815, 21.257679, 0.667729},
    {21.382273, -0.477006, 14.515357, 0.375815, 21.257679, 0.667729},
    {3.085131, -0.35836, 2.633437, 0.312797, 3.316571, 0.585852},
    {3.514678, -0.244685, 2.633437, 0.312797, 3.316571, 0.60696},
    {2.082436, -0.358668, 2.171573, 0.274254, 2.57971, 0.513603},
    {1.946678, -0.375843, 2.171573, 0.274254, 2.57971, 0.510221},
    {2.037825, -1.249046, 2.0, 0.255689, 1.995301, 0.161712},
    {2.053751, -1.249046, 2.0, 0.255689, 1.995301, 0.161712},
}};

// Reference §11: limb 4's blurred map, rows 53..59, cols 13..19.
const std::array<std::array<double, 7>, 7> kLimb4Window = {{
    {0.015157, 0.031314, 0.031903, 0.019594, 0.008386, 0.002918, 0.000954},
    {0.069465, 0.146603, 0.157959, 0.110627, 0.061194, 0.030120, 0.012699},
    {0.121403, 0.269807, 0.328054, 0.287606, 0.215821, 0.142407, 0.075353},
    {0.084974, 0.210137, 0.312689, 0.361216, 0.361216, 0.312689, 0.210137},
    {0.025846, 0.075353, 0.142407, 0.215821, 0.287606, 0.328054, 0.269807},
    {0.003662, 0.012699, 0.030120, 0.061194, 0.110627, 0.157959, 0.146603},
    {0.000238, 0.000954, 0.002918, 0.008386, 0.019594, 0.031903, 0.031314},
}};

// The σ = 1 kernel, taps 0..4 (reference §4.3).
const std::array<double, 5> kKernelHalf = {0.39894346935609776, 0.24197144565660073,
                                           0.053991127420704395, 0.004431861620031266,
                                           0.00013383062461474175};
constexpr double kDiscretePeak = 0.15915589174187972;

float at(const std::vector<float>& maps, size_t channel, int row, int col) {
  return maps[channel * kPlane + static_cast<size_t>(row) * kSize + static_cast<size_t>(col)];
}

const float* plane(const std::vector<float>& maps, size_t channel) {
  return maps.data() + channel * kPlane;
}

double plane_max(const std::vector<float>& maps, size_t channel) {
  return static_cast<double>(
      *std::max_element(plane(maps, channel), plane(maps, channel) + kPlane));
}

double plane_sum(const std::vector<float>& maps, size_t channel) {
  return std::accumulate(plane(maps, channel), plane(maps, channel) + kPlane, 0.0);
}

// 2D joints in heatmap pixels, for hand-made cases (the default image is 1024 px, stride 16).
std::vector<Eigen::Vector2d> grid_joints(const Skeleton& skeleton, Eigen::Vector2d fill) {
  return std::vector<Eigen::Vector2d>(static_cast<size_t>(skeleton.num_joints()), fill * 16.0);
}

// The value line_aa gave pixel (x, y), or −1 if it did not emit it. The reference's emission order
// differs from a plain walk's, and no pixel is emitted twice, so pixels are compared as a set.
double value_at(const std::vector<LinePixel>& px, int x, int y) {
  for (const LinePixel& p : px) {
    if (p.x == x && p.y == y) return p.value;
  }
  return -1.0;
}

TEST(LineAa, GoldenShallowSegment) {
  const std::vector<LinePixel> px = line_aa(10, 10, 20, 14);
  ASSERT_EQ(px.size(), 23u);
  const std::array<LinePixel, 8> head = {{{10, 10, 1.0},
                                          {10, 11, 0.0715},
                                          {11, 10, 0.6286},
                                          {12, 10, 0.2572},
                                          {11, 11, 0.4429},
                                          {12, 11, 0.8143},
                                          {13, 11, 0.8143},
                                          {13, 12, 0.2572}}};
  EXPECT_EQ(px.front().x, head[0].x);
  EXPECT_EQ(px.front().y, head[0].y);
  for (size_t i = 0; i < head.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_NEAR(value_at(px, head[i].x, head[i].y), head[i].value, kGoldenTol);
  }
  EXPECT_EQ(px.back().x, 20);
  EXPECT_EQ(px.back().y, 14);
  EXPECT_NEAR(px.back().value, 1.0, 1e-12);
}

TEST(LineAa, GoldenSteepSegmentAndNoPixelTwice) {
  const std::vector<LinePixel> px = line_aa(3, 40, 9, 30);
  ASSERT_EQ(px.size(), 23u);
  const std::array<LinePixel, 5> head = {
      {{3, 40, 1.0}, {4, 40, 0.1425}, {3, 39, 0.4855}, {4, 39, 0.657}, {4, 38, 0.8285}}};
  EXPECT_EQ(px.front().x, head[0].x);
  EXPECT_EQ(px.front().y, head[0].y);
  for (size_t i = 0; i < head.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_NEAR(value_at(px, head[i].x, head[i].y), head[i].value, kGoldenTol);
  }
  for (size_t i = 0; i < px.size(); ++i) {
    EXPECT_GE(px[i].value, 0.0);
    EXPECT_LE(px[i].value, 1.0);
    for (size_t j = i + 1; j < px.size(); ++j) {
      EXPECT_FALSE(px[i].x == px[j].x && px[i].y == px[j].y) << "pixel emitted twice";
    }
  }
}

TEST(LineAa, ZeroLengthIsOnePixelOfOne) {
  const std::vector<LinePixel> px = line_aa(5, 7, 5, 7);
  ASSERT_EQ(px.size(), 1u);
  EXPECT_EQ(px[0].x, 5);
  EXPECT_EQ(px[0].y, 7);
  EXPECT_DOUBLE_EQ(px[0].value, 1.0);
}

TEST(PeGolden, PixelLengthsAndTheta) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<float> lengths;
  std::vector<float> raw;
  limb_line_maps(sk, golden_pts2d(), {}, lengths, raw);
  const std::vector<float> theta = limb_theta(sk, golden_pts3d());
  ASSERT_EQ(lengths.size(), 14u);
  ASSERT_EQ(theta.size(), 14u);
  for (size_t l = 0; l < 14; ++l) {
    SCOPED_TRACE(l);
    EXPECT_NEAR(lengths[l], kGolden[l].pixel_length, kGoldenTol);
    EXPECT_NEAR(theta[l], kGolden[l].theta, kGoldenTol);
  }
}

TEST(PeGolden, UnblurredLineEnergy) {
  // Σ of squared un-blurred line values: the rint-rounded 64-grid endpoints drawn with line_aa
  // (every golden limb lies inside the map, so no pixel is clipped).
  const Skeleton& sk = unrealego_skeleton();
  const std::vector<Eigen::Vector2d> pts2d = golden_pts2d();
  for (size_t l = 0; l < 14; ++l) {
    SCOPED_TRACE(l);
    const Limb limb = sk.limbs()[l];
    const Eigen::Vector2d a = pts2d[static_cast<size_t>(limb.parent)] / 16.0;
    const Eigen::Vector2d b = pts2d[static_cast<size_t>(limb.child)] / 16.0;
    double sum_sq = 0.0;
    for (const LinePixel& px : line_aa(
             static_cast<int>(std::nearbyint(a.x())), static_cast<int>(std::nearbyint(a.y())),
             static_cast<int>(std::nearbyint(b.x())), static_cast<int>(std::nearbyint(b.y())))) {
      ASSERT_TRUE(px.x >= 0 && px.x < kSize && px.y >= 0 && px.y < kSize);
      sum_sq += px.value * px.value;
    }
    EXPECT_NEAR(sum_sq, kGolden[l].sum_unblurred_sq, kGoldenTol);
  }
}

TEST(PeGolden, BlurredMapsMaxAndSum) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<float> lengths;
  std::vector<float> raw;
  limb_line_maps(sk, golden_pts2d(), {}, lengths, raw);
  ASSERT_EQ(raw.size(), 14 * kPlane);
  for (size_t l = 0; l < 14; ++l) {
    SCOPED_TRACE(l);
    EXPECT_NEAR(plane_max(raw, l), kGolden[l].max_blurred, kGoldenTol);
    EXPECT_NEAR(plane_sum(raw, l), kGolden[l].sum_blurred, kGoldenTol);
  }
}

TEST(PeGolden, Limb4WindowAndArgmax) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<float> lengths;
  std::vector<float> raw;
  limb_line_maps(sk, golden_pts2d(), {}, lengths, raw);
  for (int r = 0; r < 7; ++r) {
    for (int c = 0; c < 7; ++c) {
      EXPECT_NEAR(at(raw, 4, 53 + r, 13 + c),
                  kLimb4Window[static_cast<size_t>(r)][static_cast<size_t>(c)], kGoldenTol)
          << "row " << 53 + r << " col " << 13 + c;
    }
  }
  // numpy's argmax: the first maximum in row-major order. (56,16) and (56,17) tie in exact
  // arithmetic, so allow float rounding between them.
  const float* p = plane(raw, 4);
  const size_t first_max = static_cast<size_t>(std::max_element(p, p + kPlane) - p);
  const double max = static_cast<double>(p[first_max]);
  EXPECT_NEAR(static_cast<double>(at(raw, 4, 56, 16)), max, 1e-6);
  for (size_t i = 0; i < 56 * kSize + 16; ++i) {
    EXPECT_LT(static_cast<double>(p[i]), max - 1e-6) << "an earlier pixel " << i << " is a maximum";
  }
}

TEST(PeGolden, LoaderMapsCosMaximaAndSinSigns) {
  const Skeleton& sk = unrealego_skeleton();
  const ViewTargets t = make_view_targets(sk, golden_pts2d(), golden_pts3d());
  ASSERT_EQ(t.pe_maps.size(), 28 * kPlane);
  for (size_t l = 0; l < 14; ++l) {
    SCOPED_TRACE(l);
    EXPECT_NEAR(plane_max(t.pe_maps, l), kGolden[l].cos_map_max, kGoldenTol);
    const double sin_max = plane_max(t.pe_maps, 14 + l);
    if (l == 5) {
      EXPECT_NEAR(sin_max, 0.325592, kGoldenTol);
    } else {
      EXPECT_LE(sin_max, 0.0);
      const float* s = plane(t.pe_maps, 14 + l);
      EXPECT_LT(*std::min_element(s, s + kPlane), 0.0f) << "sin map should carry the limb";
    }
  }
}

TEST(PeMaps, ChannelLayoutIsAmplitudeTimesCosThenSin) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<float> lengths;
  std::vector<float> raw;
  limb_line_maps(sk, golden_pts2d(), {}, lengths, raw);
  const ViewTargets t = make_view_targets(sk, golden_pts2d(), golden_pts3d());
  EXPECT_EQ(t.pixel_lengths, lengths);
  for (size_t l = 0; l < 14; ++l) {
    const double th = static_cast<double>(t.limb_theta[l]);
    for (size_t i = 0; i < kPlane; i += 7) {
      const double v = static_cast<double>(raw[l * kPlane + i]);
      EXPECT_NEAR(static_cast<double>(t.pe_maps[l * kPlane + i]), 2.0 * v * std::cos(th), 1e-6);
      EXPECT_NEAR(static_cast<double>(t.pe_maps[(14 + l) * kPlane + i]), 2.0 * v * std::sin(th),
                  1e-6);
    }
  }
}

TEST(PeMaps, LineAndAngleAreOneMapPerLimb) {
  // The paper's Table 5 alternatives: R alone, and R·θ.
  const Skeleton& sk = unrealego_skeleton();
  std::vector<float> lengths;
  std::vector<float> raw;
  limb_line_maps(sk, golden_pts2d(), {}, lengths, raw);
  TargetOptions line;
  line.pe_representation = PeRepresentation::kLine;
  TargetOptions angle;
  angle.pe_representation = PeRepresentation::kAngle;
  const ViewTargets l = make_view_targets(sk, golden_pts2d(), golden_pts3d(), line);
  const ViewTargets a = make_view_targets(sk, golden_pts2d(), golden_pts3d(), angle);
  ASSERT_EQ(l.pe_maps.size(), 14 * kPlane);
  ASSERT_EQ(a.pe_maps.size(), 14 * kPlane);
  EXPECT_EQ(l.pixel_lengths, lengths);
  EXPECT_EQ(a.pixel_lengths, lengths);
  for (size_t limb = 0; limb < 14; ++limb) {
    const double th = static_cast<double>(a.limb_theta[limb]);
    for (size_t i = 0; i < kPlane; i += 7) {
      const double v = static_cast<double>(raw[limb * kPlane + i]);
      EXPECT_NEAR(static_cast<double>(l.pe_maps[limb * kPlane + i]), 2.0 * v, 1e-6);
      EXPECT_NEAR(static_cast<double>(a.pe_maps[limb * kPlane + i]), 2.0 * v * th, 1e-6);
    }
  }
}

TEST(PeMaps, DepthWeightsTheLineByTheEndpointsDepth) {
  // Limb 0 (neck → upperarm_l) drawn horizontally from column 10 to 50 of row 40, its endpoints
  // 1 m and 3 m deep: along the line the map is R × the depth interpolated between them.
  const Skeleton& sk = unrealego_skeleton();
  std::vector<Eigen::Vector2d> pts2d = grid_joints(sk, {32.0, 32.0});
  pts2d[1] = Eigen::Vector2d(10.0, 40.0) * 16.0;
  pts2d[2] = Eigen::Vector2d(50.0, 40.0) * 16.0;
  std::vector<Eigen::Vector3d> pts3d(16, Eigen::Vector3d(0.0, 0.0, 0.5));
  pts3d[1] = {-0.2, 0.0, 1.0};
  pts3d[2] = {0.2, 0.0, 3.0};
  TargetOptions depth;
  depth.pe_representation = PeRepresentation::kDepth;
  const ViewTargets d = make_view_targets(sk, pts2d, pts3d, depth);
  const ViewTargets line = [&] {
    TargetOptions o;
    o.pe_representation = PeRepresentation::kLine;
    return make_view_targets(sk, pts2d, pts3d, o);
  }();
  ASSERT_EQ(d.pe_maps.size(), 14 * kPlane);
  for (int col : {20, 30, 40}) {
    SCOPED_TRACE(col);
    const double w = 1.0 + 2.0 * (col - 10) / 40.0;
    EXPECT_NEAR(static_cast<double>(at(d.pe_maps, 0, 40, col)),
                w * static_cast<double>(at(line.pe_maps, 0, 40, col)), 1e-4);
  }
  EXPECT_GT(at(d.pe_maps, 0, 40, 48), 2.2f * at(d.pe_maps, 0, 40, 12));
  // The normaliser: 41 px × the mean depth of 2 m.
  EXPECT_NEAR(d.pixel_lengths[0], 82.0, 1e-4);
  // A limb behind the image plane weighs 0 (never negative), and its normaliser stays ≥ 1.
  pts3d[1].z() = pts3d[2].z() = -0.4;
  const ViewTargets behind = make_view_targets(sk, pts2d, pts3d, depth);
  EXPECT_EQ(plane_max(behind.pe_maps, 0), 0.0);
  EXPECT_EQ(*std::min_element(behind.pe_maps.begin(), behind.pe_maps.end()), 0.0f);
  EXPECT_EQ(behind.pixel_lengths[0], 1.0f);
}

TEST(PeMaps, RepresentationNamesRoundTrip) {
  for (const char* name : {"trig", "line", "angle", "depth"})
    EXPECT_EQ(to_string(pe_representation_from_string(name)), name);
  EXPECT_EQ(pe_maps_per_limb(PeRepresentation::kTrig), 2);
  EXPECT_EQ(pe_maps_per_limb(PeRepresentation::kDepth), 1);
  try {
    (void)pe_representation_from_string("sin");
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'sin'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("trig, line, angle, depth"), std::string::npos);
  }
}

TEST(PeMaps, EndpointsRoundHalfToEven) {
  // Limb 0 is neck(1) → upperarm_l(2). A vertical limb at x = 2.5 is drawn in column 2 and one at
  // x = 3.5 in column 4 (numpy rint), never at 3.
  const Skeleton& sk = unrealego_skeleton();
  for (const auto& [x, expected_col] : std::vector<std::pair<double, int>>{{2.5, 2}, {3.5, 4}}) {
    std::vector<Eigen::Vector2d> pts = grid_joints(sk, {40.0, 40.0});
    pts[1] = Eigen::Vector2d(x, 10.0) * 16.0;
    pts[2] = Eigen::Vector2d(x, 20.0) * 16.0;
    std::vector<float> lengths;
    std::vector<float> raw;
    limb_line_maps(sk, pts, {}, lengths, raw);
    EXPECT_NEAR(lengths[0], 11.0, 1e-6);
    int best = -1;
    float best_v = -1.0f;
    for (int c = 0; c < kSize; ++c) {
      if (at(raw, 0, 15, c) > best_v) {
        best_v = at(raw, 0, 15, c);
        best = c;
      }
    }
    EXPECT_EQ(best, expected_col) << "x = " << x;
  }
}

TEST(PeMaps, PartlyVisibleLimbIsDrawnPartlyAndFarEndpointsAreSafe) {
  // A horizontal limb on row 30 from column 50 to far off the right edge: columns 50..63 carry the
  // line, whether the far end is 20 px or 10⁹ px away.
  const Skeleton& sk = unrealego_skeleton();
  std::vector<float> near_raw;
  std::vector<float> far_raw;
  std::vector<float> lengths;
  std::vector<Eigen::Vector2d> pts = grid_joints(sk, {10.0, 10.0});
  pts[1] = Eigen::Vector2d(50.0, 30.0) * 16.0;
  pts[2] = Eigen::Vector2d(84.0, 30.0) * 16.0;
  limb_line_maps(sk, pts, {}, lengths, near_raw);
  EXPECT_NEAR(lengths[0], 35.0, 1e-5);
  pts[2] = Eigen::Vector2d(1e9, 30.0) * 16.0;
  limb_line_maps(sk, pts, {}, lengths, far_raw);
  EXPECT_GT(lengths[0], 1e8f);
  for (size_t i = 0; i < kPlane; ++i)
    ASSERT_FLOAT_EQ(near_raw[i], far_raw[i]) << i;
  // Inside a long line the blur keeps ≈ the centre tap's 0.399; at the line's start and at the
  // map's edge half the kernel is missing (≈ 0.279).
  EXPECT_NEAR(at(near_raw, 0, 30, 56), 0.39894, 1e-4);
  EXPECT_GT(at(near_raw, 0, 30, 63), 0.25f);
  EXPECT_GT(at(near_raw, 0, 30, 50), 0.25f);
  EXPECT_LT(at(near_raw, 0, 30, 45), 0.01f);
}

TEST(PeMaps, NonFiniteJointDrawsNothing) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<Eigen::Vector2d> pts = golden_pts2d();
  pts[2] = Eigen::Vector2d(std::nan(""), 3.0);
  std::vector<float> lengths;
  std::vector<float> raw;
  limb_line_maps(sk, pts, {}, lengths, raw);
  EXPECT_EQ(lengths[0], 1.0f);
  EXPECT_EQ(plane_max(raw, 0), 0.0);
  EXPECT_NEAR(plane_max(raw, 1), kGolden[1].max_blurred, kGoldenTol);  // neighbours unaffected
}

TEST(JointHeatmaps, KernelProfileAndUnitPeakAtFlooredPixel) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<Eigen::Vector2d> pts(16);
  for (int j = 0; j < 16; ++j) {
    // Fractional positions spread over the map; ⌊p/16⌋ = (col 3j + 5, row 60 − 3j).
    pts[static_cast<size_t>(j)] = {(3.0 * j + 5.0) * 16.0 + 15.9, (60.0 - 3.0 * j) * 16.0 + 0.3};
  }
  const std::vector<float> maps = joint_heatmaps(sk, pts);
  ASSERT_EQ(maps.size(), 15 * kPlane);
  for (size_t k = 0; k < 15; ++k) {
    SCOPED_TRACE(k);
    const int j = static_cast<int>(k) + 1;  // channel k is joint k + 1: the head has no map
    const int col = 3 * j + 5;
    const int row = 60 - 3 * j;
    EXPECT_FLOAT_EQ(at(maps, k, row, col), 1.0f);
    EXPECT_FLOAT_EQ(static_cast<float>(plane_max(maps, k)), 1.0f);
    for (int d = 1; d <= 4; ++d) {
      const double expected = kKernelHalf[static_cast<size_t>(d)] / kKernelHalf[0];
      if (row + d < kSize) {
        EXPECT_NEAR(at(maps, k, row + d, col), expected, 1e-7);
      }
      if (col - d >= 0) {
        EXPECT_NEAR(at(maps, k, row, col - d), expected, 1e-7);
      }
    }
    if (row + 5 < kSize) {
      EXPECT_EQ(at(maps, k, row + 5, col), 0.0f);
    }
  }
}

TEST(JointHeatmaps, OffMapJointGivesZeroChannelAndEdgeJointItsTail) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<Eigen::Vector2d> pts = grid_joints(sk, {32.0, 32.0});
  pts[1] = {-200.0, 500.0};                     // 12.5 px left of the map
  pts[2] = {std::nan(""), 500.0};               // no 2D position
  pts[3] = Eigen::Vector2d(-1.5, 20.0) * 16.0;  // column −2: its tail reaches column 0
  pts[4] = Eigen::Vector2d(65.2, 20.0) * 16.0;  // column 65: its tail reaches column 63
  pts[5] = Eigen::Vector2d(20.0, 68.0) * 16.0;  // row 68: just beyond the 4-px reach
  const std::vector<float> maps = joint_heatmaps(sk, pts);
  EXPECT_EQ(plane_max(maps, 0), 0.0);
  EXPECT_EQ(plane_max(maps, 1), 0.0);
  EXPECT_EQ(plane_max(maps, 4), 0.0);
  const double tail2 = kKernelHalf[2] / kKernelHalf[0];
  EXPECT_NEAR(at(maps, 2, 20, 0), tail2, 1e-7);
  EXPECT_NEAR(plane_max(maps, 2), tail2, 1e-7);
  EXPECT_NEAR(at(maps, 3, 20, 63), tail2, 1e-7);
  EXPECT_FLOAT_EQ(at(maps, 5, 32, 32), 1.0f);
}

TEST(JointHeatmaps, SubpixelTargetsCentreOnTheExactPosition) {
  const Skeleton& sk = unrealego_skeleton();
  TargetOptions subpixel;
  subpixel.subpixel_joints = true;
  // At a cell's centre (input pixel 16c + 7.5) the map is the quantised one exactly.
  std::vector<Eigen::Vector2d> centred(16);
  for (int j = 0; j < 16; ++j) {
    centred[static_cast<size_t>(j)] = {16.0 * (3 * j + 5) + 7.5, 16.0 * (60 - 3 * j) + 7.5};
  }
  const std::vector<float> quantised = joint_heatmaps(sk, centred);
  const std::vector<float> exact = joint_heatmaps(sk, centred, subpixel);
  ASSERT_EQ(exact.size(), quantised.size());
  for (size_t i = 0; i < exact.size(); ++i)
    ASSERT_NEAR(exact[i], quantised[i], 1e-6) << i;

  // Elsewhere the map's centroid is the joint's continuous position (p + ½) / 16 − ½ in cells,
  // where the quantised map's stays on the cell: what a keypoint read from the maps can recover.
  std::vector<Eigen::Vector2d> pts = grid_joints(sk, {32.0, 32.0});
  const std::array<Eigen::Vector2d, 3> cases = {{{300.3, 411.9}, {512.0, 100.25}, {73.6, 900.1}}};
  for (size_t i = 0; i < cases.size(); ++i)
    pts[i + 1] = cases[i];
  const std::vector<float> maps = joint_heatmaps(sk, pts, subpixel);
  const std::vector<float> snapped = joint_heatmaps(sk, pts);
  for (size_t i = 0; i < cases.size(); ++i) {
    SCOPED_TRACE(i);
    auto centroid = [](const std::vector<float>& m, size_t channel) {
      double total = 0.0, x = 0.0, y = 0.0;
      for (int r = 0; r < kSize; ++r) {
        for (int c = 0; c < kSize; ++c) {
          const double v = at(m, channel, r, c);
          total += v;
          x += v * c;
          y += v * r;
        }
      }
      return Eigen::Vector2d(x / total, y / total);
    };
    const Eigen::Vector2d want =
        (cases[i] + Eigen::Vector2d::Constant(0.5)) / 16.0 - Eigen::Vector2d::Constant(0.5);
    const Eigen::Vector2d got = centroid(maps, i);
    EXPECT_NEAR(got.x(), want.x(), 2e-3);
    EXPECT_NEAR(got.y(), want.y(), 2e-3);
    EXPECT_GT((centroid(snapped, i) - want).norm(), 0.1);
    EXPECT_LE(plane_max(maps, i), 1.0);
    EXPECT_GT(plane_max(maps, i), std::exp(-0.5 * 0.5));  // at most half a cell per axis away
  }

  // Off the map or without a position: an empty channel, as for quantised targets.
  pts[1] = {-200.0, 500.0};
  pts[2] = {std::nan(""), 500.0};
  const std::vector<float> off = joint_heatmaps(sk, pts, subpixel);
  EXPECT_EQ(plane_max(off, 0), 0.0);
  EXPECT_EQ(plane_max(off, 1), 0.0);
}

TEST(JointHeatmaps, EqualsPaddedCanvasBlurWithReflectBorders) {
  // The EgoTAP recipe literally: a single pixel on a canvas padded by 4, scipy's reflect blur,
  // crop, divide by the discrete peak 0.15915589174187972.
  const Skeleton& sk = unrealego_skeleton();
  std::vector<Eigen::Vector2d> pts = grid_joints(sk, {0.0, 0.0});
  const std::array<Eigen::Vector2d, 4> cases = {
      {{0.2, 0.7}, {63.9, 63.1}, {-3.5, 30.0}, {30.0, 66.5}}};
  for (size_t i = 0; i < cases.size(); ++i)
    pts[i + 1] = cases[i] * 16.0;
  const std::vector<float> maps = joint_heatmaps(sk, pts);
  constexpr int kPad = 4;
  constexpr int kCanvas = kSize + 2 * kPad;
  for (size_t i = 0; i < cases.size(); ++i) {
    SCOPED_TRACE(i);
    std::vector<float> canvas(static_cast<size_t>(kCanvas) * kCanvas, 0.0f);
    const int row = static_cast<int>(std::floor(cases[i].y())) + kPad;
    const int col = static_cast<int>(std::floor(cases[i].x())) + kPad;
    canvas[static_cast<size_t>(row) * kCanvas + static_cast<size_t>(col)] = 1.0f;
    gaussian_blur_sigma1(canvas, kCanvas, kCanvas, BorderMode::kReflect);
    for (int r = 0; r < kSize; ++r) {
      for (int c = 0; c < kSize; ++c) {
        const double expected =
            static_cast<double>(
                canvas[static_cast<size_t>(r + kPad) * kCanvas + static_cast<size_t>(c + kPad)]) /
            kDiscretePeak;
        ASSERT_NEAR(at(maps, i, r, c), expected, 1e-6) << r << "," << c;
      }
    }
  }
}

TEST(GaussianBlur, KernelTapsAndBorderModes) {
  // An impulse in the middle of a 9×9 map: the blur is the outer product of the 9-tap kernel.
  std::vector<float> map(81, 0.0f);
  map[4 * 9 + 4] = 1.0f;
  gaussian_blur_sigma1(map, 9, 9, BorderMode::kConstantZero);
  for (int d = 0; d <= 4; ++d) {
    EXPECT_NEAR(map[4 * 9 + static_cast<size_t>(4 + d)],
                kKernelHalf[0] * kKernelHalf[static_cast<size_t>(d)], 1e-8);
  }
  EXPECT_NEAR(map[4 * 9 + 4], kDiscretePeak, 1e-8);
  // A 1×1 map: every tap mirrors back onto the pixel (reflect keeps the value), while zero
  // borders keep only the centre tap in each direction.
  std::vector<float> one{2.0f};
  gaussian_blur_sigma1(one, 1, 1, BorderMode::kReflect);
  EXPECT_NEAR(one[0], 2.0, 1e-6);
  one = {2.0f};
  gaussian_blur_sigma1(one, 1, 1, BorderMode::kConstantZero);
  EXPECT_NEAR(one[0], 2.0 * kDiscretePeak, 1e-6);
  // The offset addresses one channel of a stack and leaves the others alone.
  std::vector<float> stack(3 * 81, 0.0f);
  stack[81 + 40] = 1.0f;
  stack[2 * 81 + 40] = 1.0f;
  gaussian_blur_sigma1(stack, 9, 9, BorderMode::kConstantZero, 81);
  EXPECT_NEAR(stack[81 + 40], kDiscretePeak, 1e-8);
  EXPECT_EQ(stack[2 * 81 + 40], 1.0f);
  EXPECT_THROW(gaussian_blur_sigma1(stack, 9, 9, BorderMode::kConstantZero, 2 * 81 + 1),
               std::invalid_argument);
}

TEST(LimbTheta, AxisAlignedLimbGivesPlusMinusHalfPiNotNan) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<Eigen::Vector3d> pts = golden_pts3d();
  pts[2] = pts[1] + Eigen::Vector3d(0, 0, -7);  // limb 0: parent farther along z than the child
  pts[3] = pts[1] + Eigen::Vector3d(0, 0, 4);   // limb 1: parent nearer
  pts[4] = pts[2];                              // limb 2: zero length
  const std::vector<float> theta = limb_theta(sk, pts);
  EXPECT_NEAR(theta[0], M_PI / 2, 1e-6);
  EXPECT_NEAR(theta[1], -M_PI / 2, 1e-6);
  EXPECT_TRUE(std::isfinite(theta[2]));
  EXPECT_EQ(theta[2], 0.0f);
  pts[5] = Eigen::Vector3d(std::nan(""), 0, 0);
  EXPECT_THROW(limb_theta(sk, pts), std::invalid_argument);
}

TEST(StereoTargets, ThetaSourcePerViewOrLeftForBoth) {
  const Skeleton& sk = unrealego_skeleton();
  // The right view's 3D joints: the body rotated 0.3 rad about y and shifted, so every limb's θ
  // differs from the left view's (2D joints kept equal to isolate the θ choice).
  std::array<std::vector<Eigen::Vector3d>, 2> pts3d{golden_pts3d(), golden_pts3d()};
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  for (Eigen::Vector3d& p : pts3d[1])
    p = rot * p + Eigen::Vector3d(-6, 0, 0);
  const std::array<std::vector<Eigen::Vector2d>, 2> pts2d{golden_pts2d(), golden_pts2d()};

  TargetOptions per_view;
  const auto a = make_stereo_targets(sk, pts2d, pts3d, per_view);
  EXPECT_EQ(a[0].limb_theta, limb_theta(sk, pts3d[0]));
  EXPECT_EQ(a[1].limb_theta, limb_theta(sk, pts3d[1]));
  EXPECT_NE(a[0].limb_theta, a[1].limb_theta);

  TargetOptions left_for_both;
  left_for_both.theta_source = ThetaSource::kLeftForBoth;
  const auto b = make_stereo_targets(sk, pts2d, pts3d, left_for_both);
  EXPECT_EQ(b[1].limb_theta, a[0].limb_theta);
  // Same 2D joints in both views here, so with the left θ the right maps equal the left ones.
  EXPECT_EQ(b[1].pe_maps, a[0].pe_maps);
  EXPECT_NE(a[1].pe_maps, a[0].pe_maps);
  // The joint heatmaps and pixel lengths never depend on θ.
  EXPECT_EQ(b[1].joint_heatmaps, a[1].joint_heatmaps);
  EXPECT_EQ(b[1].pixel_lengths, a[1].pixel_lengths);

  const std::vector<float> wrong(13, 0.0f);
  EXPECT_THROW(make_view_targets(sk, pts2d[0], pts3d[0], {}, &wrong), std::invalid_argument);
}

TEST(ImageSize, PreprocessedInputUsesStrideFour) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<Eigen::Vector2d> pts(16, Eigen::Vector2d(128.0, 64.0));
  TargetOptions options;
  options.image_size = 256;
  const std::vector<float> maps = joint_heatmaps(sk, pts, options);
  EXPECT_FLOAT_EQ(at(maps, 0, 16, 32), 1.0f);
  EXPECT_THROW(joint_heatmaps(sk, std::vector<Eigen::Vector2d>(15), options),
               std::invalid_argument);
}

TEST(LimbOrientations, UnitParentToChildVectors) {
  const Skeleton& sk = unrealego_skeleton();
  std::vector<Eigen::Vector3d> pose = golden_pts3d();
  pose[15] = pose[13];  // limb 13 of zero length
  const std::vector<float> dirs = limb_orientations(sk, pose);
  ASSERT_EQ(dirs.size(), 42u);
  // Limb 0: neck (0, 5, 10) → upperarm_l (−18, 12, 15).
  const Eigen::Vector3d d0 = Eigen::Vector3d(-18, 7, 5).normalized();
  EXPECT_NEAR(dirs[0], d0.x(), 1e-6);
  EXPECT_NEAR(dirs[1], d0.y(), 1e-6);
  EXPECT_NEAR(dirs[2], d0.z(), 1e-6);
  for (size_t l = 0; l < 13; ++l) {
    const Eigen::Vector3d u(dirs[3 * l], dirs[3 * l + 1], dirs[3 * l + 2]);
    EXPECT_NEAR(u.norm(), 1.0, 1e-6);
    const Limb limb = sk.limbs()[l];
    const Eigen::Vector3d bone =
        pose[static_cast<size_t>(limb.child)] - pose[static_cast<size_t>(limb.parent)];
    EXPECT_GT(u.dot(bone), 0.0);
  }
  EXPECT_EQ(dirs[39], 0.0f);
  EXPECT_EQ(dirs[40], 0.0f);
  EXPECT_EQ(dirs[41], 0.0f);
}

TEST(BodyPartMasks, ChainsAreTheArmsAndLegsOfEachJointSet) {
  const Skeleton& ue = unrealego_skeleton();
  const auto chains = body_part_chains(ue);
  ASSERT_EQ(chains.size(), static_cast<size_t>(kBodyParts));
  // Reference §1.4: 2→4→6, 3→5→7, 8→10→12, 9→11→13.
  EXPECT_EQ(chains[0], (std::vector<int>{2, 4, 6}));
  EXPECT_EQ(chains[1], (std::vector<int>{3, 5, 7}));
  EXPECT_EQ(chains[2], (std::vector<int>{8, 10, 12}));
  EXPECT_EQ(chains[3], (std::vector<int>{9, 11, 13}));
  // EgoCap: 2→3→4, 6→7→8, 10→11→12, 14→15→16.
  const auto egocap = body_part_chains(egocap_skeleton());
  EXPECT_EQ(egocap[0], (std::vector<int>{2, 3, 4}));
  EXPECT_EQ(egocap[3], (std::vector<int>{14, 15, 16}));
  EXPECT_DOUBLE_EQ(body_part_thickness_px(256), 30.0);
  EXPECT_DOUBLE_EQ(body_part_thickness_px(64), 7.5);
}

TEST(BodyPartMasks, ThickRoundCappedLinesAlongEachChain) {
  const Skeleton& sk = unrealego_skeleton();
  constexpr int kMask = 256;
  constexpr size_t kMaskPlane = static_cast<size_t>(kMask) * kMask;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Eigen::Vector2d> pts(16, Eigen::Vector2d(nan, nan));
  // Left arm: a horizontal bone 50.9 → 150 (truncated to 50) on row 100, then down to row 200.
  pts[2] = {50.9, 100.7};
  pts[4] = {150.0, 100.0};
  pts[6] = {150.0, 200.0};
  // Right leg: its middle joint is missing, so neither of its bones is drawn.
  pts[9] = {10.0, 10.0};
  pts[13] = {20.0, 20.0};
  const std::vector<float> masks = body_part_masks(sk, pts, kMask, 30.0);
  ASSERT_EQ(masks.size(), 4 * kMaskPlane);
  const auto at = [&](int part, int x, int y) {
    return masks[static_cast<size_t>(part) * kMaskPlane + static_cast<size_t>(y) * kMask +
                 static_cast<size_t>(x)];
  };
  EXPECT_EQ(at(0, 100, 100), 1.0F);
  EXPECT_EQ(at(0, 100, 115), 1.0F);  // 15 px from the bone: inside
  EXPECT_EQ(at(0, 100, 116), 0.0F);
  EXPECT_EQ(at(0, 35, 100), 1.0F);  // the round cap around the truncated endpoint (50, 100)
  EXPECT_EQ(at(0, 34, 100), 0.0F);
  EXPECT_EQ(at(0, 39, 89), 0.0F);  // 15.6 px from the endpoint: outside the cap
  EXPECT_EQ(at(0, 165, 200), 1.0F);
  EXPECT_EQ(at(0, 166, 200), 0.0F);
  EXPECT_EQ(at(0, 150, 215), 1.0F);
  for (const float v : masks)
    ASSERT_TRUE(v == 0.0F || v == 1.0F);
  for (int part : {1, 2, 3}) {
    const float* plane = masks.data() + static_cast<size_t>(part) * kMaskPlane;
    EXPECT_EQ(std::accumulate(plane, plane + kMaskPlane, 0.0), 0.0) << part;
  }
  // A bone running far off the image draws only its part inside, without walking the far end.
  pts[8] = {128.0, 128.0};
  pts[10] = {1e12, 128.0};
  pts[12] = {1e12, 1e12};
  const std::vector<float> far = body_part_masks(sk, pts, kMask, 30.0);
  EXPECT_EQ(far[2 * kMaskPlane + 128 * kMask + 255], 1.0F);
  EXPECT_EQ(far[2 * kMaskPlane + 128 * kMask + 112], 0.0F);  // 16 px behind the joint
  EXPECT_THROW(body_part_masks(sk, std::vector<Eigen::Vector2d>(15), kMask, 30.0),
               std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose::targets
