#include <ego3dpose/core/skeleton.hpp>

#include <gtest/gtest.h>

namespace ego3dpose {
namespace {

TEST(Skeleton, UnrealEgoMatchesTheReferenceJointSet) {
  const Skeleton& s = unrealego_skeleton();
  ASSERT_EQ(s.num_joints(), unrealego::kNumJoints);
  EXPECT_EQ(s.parents(), (std::vector<int>{0, 0, 1, 1, 2, 3, 4, 5, 2, 3, 8, 9, 10, 11, 12, 13}));
  EXPECT_EQ(s.joint(8).name, "thigh_l");
  EXPECT_EQ(s.index_of("ball_r"), 15);
  EXPECT_EQ(s.heatmap_joints().size(), static_cast<size_t>(unrealego::kNumHeatmaps));
  EXPECT_EQ(s.heatmap_joints().front(), 1);  // no head heatmap
  EXPECT_EQ(s.evaluated_joints().size(), 16u);
}

TEST(Skeleton, LimbsFollowReferenceOrder) {
  const Skeleton& s = unrealego_skeleton();
  ASSERT_EQ(s.num_limbs(), unrealego::kNumLimbs);
  // ℓ ↔ child ℓ + 2 (reference §1.2).
  const std::vector<std::pair<int, int>> expected = {{1, 2},  {1, 3},  {2, 4},  {3, 5}, {4, 6},
                                                     {5, 7},  {2, 8},  {3, 9},  {8, 10}, {9, 11},
                                                     {10, 12}, {11, 13}, {12, 14}, {13, 15}};
  for (size_t l = 0; l < expected.size(); ++l) {
    EXPECT_EQ(s.limbs()[l].parent, expected[l].first) << l;
    EXPECT_EQ(s.limbs()[l].child, expected[l].second) << l;
  }
}

TEST(Skeleton, EgoCapDropsTheHead) {
  const Skeleton& s = egocap_skeleton();
  ASSERT_EQ(s.num_joints(), 18);
  EXPECT_EQ(s.parents(),
            (std::vector<int>{0, 0, 1, 2, 3, 4, 1, 6, 7, 8, 2, 10, 11, 12, 6, 14, 15, 16}));
  EXPECT_FALSE(s.joint(0).evaluated);
  EXPECT_EQ(s.evaluated_joints().size(), 17u);
  EXPECT_EQ(s.estimated_joints().front(), 1);
  EXPECT_EQ(s.heatmap_joints().size(), 17u);
  EXPECT_EQ(s.num_limbs(), 16);
}

TEST(Skeleton, LookupsNameTheMissingJoint) {
  EXPECT_FALSE(unrealego_skeleton().find("pelvis").has_value());
  try {
    unrealego_skeleton().index_of("tail");
    FAIL() << "expected an exception";
  } catch (const std::out_of_range& e) {
    EXPECT_NE(std::string(e.what()).find("'tail'"), std::string::npos);
  }
  EXPECT_EQ(&skeleton_by_name("egocap"), &egocap_skeleton());
  EXPECT_THROW(skeleton_by_name("h36m"), std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose
