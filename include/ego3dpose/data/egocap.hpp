#pragma once
// EgoCap's annotation files (reference §9) and the right-view mirroring. Calibration files are
// read by core (load_ocamcalib_txt) and the 1280×1024 → 1024×1024 crop is preproc's
// (plan_egocap_crop); data::EgoCapSource (egocap_source.hpp) ties them into training samples.
//
// Every reader returns metres and full-resolution sensor pixels (1280×1024, centre of the
// top-left pixel at (0, 0)), joints in EgoCap's order (reference §1.3, core's egocap_skeleton()),
// and throws DatasetError whose message starts with the file's path (and the line or dataset).
//
// Thread contract: free functions without shared state. read_egocap_hdf5 calls libhdf5, which
// Debian builds thread-safe.

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace ego3dpose::data {

inline constexpr int kEgoCapJoints = 18;
// The sensor the calibration files and every 2D annotation refer to (the stored training images
// are half that size).
inline constexpr int kEgoCapSensorWidth = 1280;
inline constexpr int kEgoCapSensorHeight = 1024;
// dataset.txt's coordinates are at half resolution (reference §9).
inline constexpr double kEgoCap2DScale = 2.0;
// The validation sequence's camera 1 runs this many frames behind camera 0: the right view of
// cam0 frame f is cam1 frame f − 85 (reference §9).
inline constexpr int kEgoCapCam1FrameOffset = 85;
inline constexpr int egocap_cam1_frame(int cam0_frame) {
  return cam0_frame - kEgoCapCam1FrameOffset;
}

struct EgoCapPose {
  int frame = 0;
  std::vector<Eigen::Vector3d> joints_m;  // 18, EgoCap order (reference §1.3), metres
};

// `dataset3D.mddd`: per line a frame index then 18 × (x, y, z) in millimetres. Blank lines and
// lines starting with '#' are skipped, and so are header lines before the first data line that
// do not start with a number or hold a single number (EgoTAP skips the first line and lines
// starting with "Skeletool", the software that writes .mddd files). Throws DatasetError naming
// the file and line.
std::vector<EgoCapPose> read_egocap_mddd(const std::string& path);

// One annotated image of `dataset.txt` (validation_v003_2D; training_v000 has one in the same
// layout). The file is a sequence of 24-line blocks, blank lines ignored:
//
//   # 4586                                  '#' and the example number (optional)
//   ./images/S7_v003_cam0_frame-3922.jpg    the image, relative to the file's folder
//   3                                       three dimension lines: channels,
//   512                                       height,
//   640                                       width (of the annotated image)
//   18                                      the joint count, which must be 18
//   n0 n1 n2                                18 lines, one per joint in EgoCap order
//
// The point used is (2·n1, 2·n2) in sensor pixels (the annotations are at half resolution);
// n0 is ignored (reference §9). The layout is the one public parsers of the file read (a block of
// 24 lines; an image line containing "./images/"); the reference only fixes the coordinate lines.
// Subject, camera and frame come from the image's name: "S<subject>_..." (optional),
// "cam<k>" and "frame-<n>" (or "frame_<n>") are required.
struct EgoCap2DAnnotation {
  int example = -1;   // the number after '#', −1 when there is none
  std::string image;  // as written
  int subject = -1;   // −1 when the name does not start with S<n>_
  int camera = 0;
  int frame = 0;
  std::array<int, 3> dimensions{};         // channels, height, width, as written
  std::vector<Eigen::Vector2d> joints_px;  // 18, (2·n1, 2·n2), sensor pixels
  int line = 0;                            // of the '#' line, for messages
};

// Parses the whole file strictly: anything out of place (a missing or extra line, a wrong count
// of numbers, something that is not a number, NaN or infinity, a joint count other than 18, the
// same subject/camera/frame twice) is a DatasetError naming the file and line.
std::vector<EgoCap2DAnnotation> read_egocap_2d(const std::string& path);

// One row of the training annotations `Ego_pose_stereo_cleaned.hdf5` (EgoTAP's
// EgoCapDataloader3D): a stereo pair.
struct EgoCapTrainingFrame {
  int subject = 0;
  std::array<int, 2> frame{};  // image frame number of camera 0 and camera 1
  // Per camera, pose_2d × (1280, 1024): sensor pixels, as the file gives them (the right view's
  // conventions are EgoCapSource's).
  std::array<std::vector<Eigen::Vector2d>, 2> joints_px;
  // pose_3d in metres with z negated: the training set's z axis is flipped against the
  // validation set's (reference §9), so both readers return the same frame.
  std::vector<Eigen::Vector3d> joints_m;
};

// Datasets and the shapes accepted (N frames; EgoTAP indexes pose_2d[i][camera] and
// frame_index[i, camera]):
//   pose_2d        N×2×18×2   float32/float64, normalised (x, y) per camera and joint
//   pose_3d        N×18×3     float32/float64, millimetres
//   subject_index  N or N×1   an integer type (or floats holding whole numbers)
//   frame_index    N×2        likewise, per camera
// Anything else (a missing dataset, another rank or size, another type, N differing between
// datasets, a non-finite value, an index outside int range) is a DatasetError naming the file and
// the dataset. HDF5's own error printing is silenced while reading: errors come only as ours.
std::vector<EgoCapTrainingFrame> read_egocap_hdf5(const std::string& path);

// EgoCap's left/right joint swap (reference §9: [0,1,6,7,8,9,2,3,4,5,14,15,16,17,10,11,12,13]).
const std::vector<int>& egocap_mirror_order();
// Mirrors 2D joints horizontally in an image `width` pixels wide (x → width − x, as EgoTAP) and
// swaps left and right joints.
std::vector<Eigen::Vector2d> egocap_mirror_2d(const std::vector<Eigen::Vector2d>& pts2d, int width);

}  // namespace ego3dpose::data
