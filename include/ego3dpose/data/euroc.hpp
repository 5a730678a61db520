#pragma once
// Recorded stereo sequences in the EuRoC / TUM-VI layout, for replay:
//
//   <root>/mav0/cam0/data/<t_ns>.png      left images, named by their timestamp (int64 ns)
//   <root>/mav0/cam0/data.csv             "#timestamp [ns],filename" then one line per image
//   <root>/mav0/cam0/sensor.yaml          camera: TUM-VI style (pinhole + equidistant =
//                                         Kannala–Brandt k1..k4, resolution, T_BS)
//   <root>/mav0/cam1/...                  right camera likewise
//   <root>/mav0/imu0/data.csv             the IMU, when the recording has one (data/imu_csv.hpp)
//   <root>/mav0/ground_truth/<t_ns>.json  ours only: per-frame ground truth (our frame JSON)
//
// T_BS in sensor.yaml is the camera's pose in the body (device) frame: T_device_from_cam.
//
// Thread contract: EurocWriter is thread-bound; read_euroc is a free function.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <ego3dpose/core/imu.hpp>
#include <ego3dpose/core/rig.hpp>

namespace ego3dpose::data {

class EurocWriter {
 public:
  // Writes both sensor.yaml files now (Kannala–Brandt cameras only; throws otherwise). Existing
  // data.csv rows are kept, so an interrupted recording can be resumed.
  EurocWriter(std::string root, const StereoRig& rig);

  bool has_frame(int64_t t_ns) const;
  void write_frame(int64_t t_ns, const cv::Mat& left_bgr, const cv::Mat& right_bgr);
  void write_ground_truth(int64_t t_ns, const std::string& json);
  // Rewrites both data.csv files (atomically), sorted by time.
  void finish();

 private:
  std::string root_;
  std::vector<int64_t> times_;
};

struct EurocSequence {
  StereoRig rig;
  // Pairs with the same timestamp in both cameras, in time order.
  std::vector<int64_t> timestamps_ns;
  std::array<std::vector<std::string>, 2> image_paths;
  std::vector<std::string> ground_truth_paths;  // "" where there is none
  size_t unpaired = 0;                          // images present in only one camera
  std::vector<ImuSample> imu;  // mav0/imu0/data.csv, on the images' clock; empty without one
};

// Throws DatasetError naming the file that is missing or malformed.
EurocSequence read_euroc(const std::string& root);

}  // namespace ego3dpose::data
