#pragma once
// The UnrealEgo dataset layout (reference §2.1, §4.1), which our synthetic datasets also use:
//
//   <root>/<Environment>/.../<CategoryID>/<Motion>/            one folder per sequence
//       json/frame_<i>.json                                     per-frame ground truth
//       fisheye_final_image/camera_left/frame_<i>.png           (UnrealEgo2 naming)
//       fisheye_final_image/camera_right/frame_<i>.png
//   <root>/train.txt, validation.txt, test.txt                  one sequence path per line
//
// Per-frame JSON: `joints` → {name: {trans, camera_left_pts3d, camera_right_pts3d,
// camera_left_pts2d, camera_right_pts2d}} for the 16 joints of reference §1.1 and `pelvis`, and
// `ground_z_value`. Real UnrealEgo files are centimetres; ours say `"units": "m"` and add per-view
// visibility (`camera_left_in_view`, `camera_left_occluded`, ...), the device and camera poses
// and the motion category. Readers return metres either way.
//
// Thread contract: free functions without shared state.

#include <array>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Geometry>

namespace ego3dpose::data {

// A dataset file that is missing or malformed; the message starts with the path.
class DatasetError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct JointRecord {
  Eigen::Vector3d trans = Eigen::Vector3d::Zero();  // world frame (UE4 global for UnrealEgo)
  std::array<Eigen::Vector3d, 2> pts3d{Eigen::Vector3d::Zero(),
                                       Eigen::Vector3d::Zero()};  // OpenCV cam, m
  std::array<Eigen::Vector2d, 2> pts2d{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};  // pixels
  // Absent in real UnrealEgo files: then in_view is derived from the image bounds by readers
  // that need it, and occluded is false.
  std::array<bool, 2> in_view{true, true};
  std::array<bool, 2> occluded{false, false};
};

struct FrameRecord {
  std::map<std::string, JointRecord> joints;  // the 16 UnrealEgo names + "pelvis"
  double ground_z_m = 0.0;
  bool has_visibility = false;
  // Ours only (identity / empty for UnrealEgo files).
  Eigen::Isometry3d T_world_from_device = Eigen::Isometry3d::Identity();
  std::array<Eigen::Isometry3d, 2> T_world_from_cam{Eigen::Isometry3d::Identity(),
                                                    Eigen::Isometry3d::Identity()};
  bool has_camera_poses = false;   // both T_world_from_cam were in the file
  std::string category;            // our motion name
  std::string unrealego_category;  // "001".."030" or ""
  std::string subject, environment, motion;
  int image_width = 0, image_height = 0;
  int64_t timestamp_ns = 0;

  // 16×3 camera-frame joints of a view in reference §1.1 order; throws DatasetError naming
  // `source` and the missing joint.
  std::vector<Eigen::Vector3d> pts3d(int view, const std::string& source) const;
  std::vector<Eigen::Vector2d> pts2d(int view, const std::string& source) const;
  Eigen::Vector3d pelvis(int view, const std::string& source) const;
};

// Our JSON (metres), written atomically.
std::string frame_to_json(const FrameRecord& frame);
void write_frame_json(const std::string& path, const FrameRecord& frame);
// Reads ours or a real UnrealEgo file (centimetres unless `"units": "m"`).
FrameRecord read_frame_json(const std::string& path);
FrameRecord parse_frame_json(const std::string& text, const std::string& source);

// One frame of a dataset: where its files are.
struct FrameRef {
  std::string sequence_dir;
  std::string stem;  // "frame_12"
  std::string json_path;
  std::array<std::string, 2> image_paths;
  std::string category_id;  // the folder above the motion folder (reference §4.1)
};

// Sequence folders of a split file ("train", "validation", "test"); lines may start with
// "./UnrealEgoData/" (real UnrealEgo) or "./". Throws DatasetError naming the file.
std::vector<std::string> read_split(const std::string& root, const std::string& split);
void write_split(const std::string& root, const std::string& split,
                 const std::vector<std::string>& sequence_dirs);
// Frames of one sequence, natural-sorted; frames whose JSON exists are listed (their images
// are checked when loaded).
std::vector<FrameRef> list_sequence(const std::string& sequence_dir);
// All frames of a split.
std::vector<FrameRef> index_split(const std::string& root, const std::string& split);

// "frame_2" < "frame_10".
bool natural_less(const std::string& a, const std::string& b);

// Writes a file via a temporary beside it and a rename (no fsync: per-frame files of a dataset
// being generated; a crash leaves no half file, and generation resumes).
void write_file_replace(const std::string& path, const void* data, size_t size);

}  // namespace ego3dpose::data
