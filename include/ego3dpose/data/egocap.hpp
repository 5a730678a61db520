#pragma once
// EgoCap pieces (reference §9): the 3D annotation file of its validation/test sequence and the
// right-view annotation mirroring. Calibration files are read by core (load_ocamcalib_txt) and
// the 1280×1024 → 1024×1024 crop is preproc's (plan_egocap_crop).
//
// Thread contract: free functions without shared state.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace ego3dpose::data {

struct EgoCapPose {
  int frame = 0;
  std::vector<Eigen::Vector3d> joints_m;  // 18, EgoCap order (reference §1.3), metres
};

// `dataset3D.mddd`: per line a frame index then 18 × (x, y, z) in millimetres. Blank lines and
// lines starting with '#' are skipped. Throws DatasetError naming the file and line.
std::vector<EgoCapPose> read_egocap_mddd(const std::string& path);

// EgoCap's left/right joint swap (reference §9: [0,1,6,7,8,9,2,3,4,5,14,15,16,17,10,11,12,13]).
const std::vector<int>& egocap_mirror_order();
// Mirrors 2D joints horizontally in an image `width` pixels wide (x → width − x, as EgoTAP) and
// swaps left and right joints.
std::vector<Eigen::Vector2d> egocap_mirror_2d(const std::vector<Eigen::Vector2d>& pts2d, int width);

}  // namespace ego3dpose::data
