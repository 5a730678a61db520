// EgoCap's 3D annotation reader and right-view mirroring, on a fixture written here.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/egocap.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

namespace ego3dpose::data {
namespace {

namespace fs = std::filesystem;

TEST(EgoCap, ReadsMdddInMetres) {
  const fs::path file =
      fs::temp_directory_path() / ("ego3dpose_egocap_" + std::to_string(::getpid()) + ".mddd");
  {
    std::ofstream out(file);
    out << "# EgoCap 3D\n";
    for (int f : {85, 86}) {
      out << f;
      for (int j = 0; j < 18; ++j)
        out << " " << 10 * j << " " << -20 * j << " " << 1000 + f;
      out << "\n";
    }
    out << "\n87 1 2 3\n";
  }
  try {
    read_egocap_mddd(file.string());
    FAIL();
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find(file.string() + ":5: 4 numbers"), std::string::npos)
        << e.what();
  }
  // Drop the bad line and read again.
  {
    std::ifstream in(file);
    std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    all.erase(all.find("87 1 2 3"));
    std::ofstream(file) << all;
  }
  const auto poses = read_egocap_mddd(file.string());
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(poses[1].frame, 86);
  ASSERT_EQ(poses[1].joints_m.size(), static_cast<size_t>(egocap_skeleton().num_joints()));
  EXPECT_NEAR((poses[1].joints_m[3] - Eigen::Vector3d(0.03, -0.06, 1.086)).norm(), 0.0, 1e-12);
  fs::remove(file);
  EXPECT_THROW(read_egocap_mddd(file.string()), DatasetError);
}

TEST(EgoCap, MirrorSwapsSidesAndFlipsX) {
  std::vector<Eigen::Vector2d> pts;
  for (int j = 0; j < 18; ++j)
    pts.emplace_back(100 + j, 200 + j);
  const auto m = egocap_mirror_2d(pts, 1280);
  // left_shoulder (2) takes right_shoulder's (6) point, mirrored.
  const Skeleton& s = egocap_skeleton();
  EXPECT_EQ(s.joint(2).name, "left_shoulder");
  EXPECT_EQ(s.joint(6).name, "right_shoulder");
  EXPECT_DOUBLE_EQ(m[2].x(), 1280 - 106.0);
  EXPECT_DOUBLE_EQ(m[2].y(), 206.0);
  EXPECT_DOUBLE_EQ(m[0].x(), 1280 - 100.0);
  // Mirroring twice is the identity.
  const auto back = egocap_mirror_2d(m, 1280);
  for (int j = 0; j < 18; ++j)
    EXPECT_EQ(back[static_cast<size_t>(j)], pts[static_cast<size_t>(j)]);
  EXPECT_THROW(egocap_mirror_2d({}, 1280), DatasetError);
}

}  // namespace
}  // namespace ego3dpose::data
