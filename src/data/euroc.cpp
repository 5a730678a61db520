#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/data/euroc.hpp>
#include <ego3dpose/data/imu_csv.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

namespace ego3dpose::data {
namespace {

namespace fs = std::filesystem;

fs::path cam_dir(const std::string& root, int cam) {
  return fs::path(root) / "mav0" / ("cam" + std::to_string(cam));
}

std::string sensor_yaml(const CameraModel& camera, const Eigen::Isometry3d& T_device_from_cam,
                        int cam) {
  const auto* kb = dynamic_cast<const KannalaBrandtCamera*>(&camera);
  if (!kb) {
    throw DatasetError("EuRoC writer: camera " + std::to_string(cam) + " is '" + camera.kind() +
                       "'; the layout stores Kannala-Brandt (pinhole + equidistant) cameras only");
  }
  const auto& p = kb->params();
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "sensor_type" << YAML::Value << "camera";
  out << YAML::Key << "comment" << YAML::Value << "ego3dpose cam" + std::to_string(cam);
  out << YAML::Key << "T_BS" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "cols" << YAML::Value << 4 << YAML::Key << "rows" << YAML::Value << 4;
  out << YAML::Key << "data" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c)
      out << T_device_from_cam(r, c);
  }
  out << YAML::EndSeq << YAML::EndMap;
  out << YAML::Key << "rate_hz" << YAML::Value << 30;
  out << YAML::Key << "resolution" << YAML::Value << YAML::Flow << YAML::BeginSeq << p.width
      << p.height << YAML::EndSeq;
  out << YAML::Key << "camera_model" << YAML::Value << "pinhole";
  out << YAML::Key << "intrinsics" << YAML::Value << YAML::Flow << YAML::BeginSeq << p.fx << p.fy
      << p.cx << p.cy << YAML::EndSeq;
  out << YAML::Key << "distortion_model" << YAML::Value << "equidistant";
  out << YAML::Key << "distortion_coefficients" << YAML::Value << YAML::Flow << YAML::BeginSeq
      << p.k1 << p.k2 << p.k3 << p.k4 << YAML::EndSeq;
  out << YAML::Key << "image_circle_radius" << YAML::Value << p.image_circle_radius;
  out << YAML::Key << "max_incidence_angle" << YAML::Value << p.max_incidence_angle;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

void read_sensor(const fs::path& path, std::unique_ptr<CameraModel>& camera, Eigen::Isometry3d& T) {
  YAML::Node n;
  try {
    n = YAML::LoadFile(path.string());
  } catch (const YAML::Exception& e) {
    throw DatasetError(path.string() + ": " + e.what());
  }
  try {
    const std::string model = n["camera_model"].as<std::string>();
    const std::string distortion =
        n["distortion_model"] ? n["distortion_model"].as<std::string>() : "none";
    if (model != "pinhole" || (distortion != "equidistant" && distortion != "none")) {
      throw DatasetError(path.string() + ": camera_model '" + model + "' with distortion_model '" +
                         distortion + "' is not supported (pinhole + equidistant is)");
    }
    const auto res = n["resolution"].as<std::vector<int>>();
    const auto intr = n["intrinsics"].as<std::vector<double>>();
    std::vector<double> k(4, 0.0);
    if (n["distortion_coefficients"]) k = n["distortion_coefficients"].as<std::vector<double>>();
    if (res.size() != 2 || intr.size() != 4 || k.size() != 4) {
      throw DatasetError(path.string() +
                         ": resolution needs 2, intrinsics 4, distortion_coefficients 4 numbers");
    }
    KannalaBrandtCamera::Params p;
    p.width = res[0];
    p.height = res[1];
    p.fx = intr[0];
    p.fy = intr[1];
    p.cx = intr[2];
    p.cy = intr[3];
    p.k1 = k[0];
    p.k2 = k[1];
    p.k3 = k[2];
    p.k4 = k[3];
    if (n["image_circle_radius"]) p.image_circle_radius = n["image_circle_radius"].as<double>();
    if (n["max_incidence_angle"]) p.max_incidence_angle = n["max_incidence_angle"].as<double>();
    camera = std::make_unique<KannalaBrandtCamera>(p);
    T = Eigen::Isometry3d::Identity();
    if (n["T_BS"]) {
      const auto data = n["T_BS"]["data"].as<std::vector<double>>();
      if (data.size() != 16) throw DatasetError(path.string() + ": T_BS.data needs 16 numbers");
      Eigen::Matrix4d m;
      for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c)
          m(r, c) = data[static_cast<size_t>(4 * r + c)];
      }
      T.matrix() = m;
    }
  } catch (const YAML::Exception& e) {
    throw DatasetError(path.string() + ": " + e.what());
  } catch (const std::invalid_argument& e) {
    throw DatasetError(path.string() + ": " + e.what());
  }
}

std::map<int64_t, std::string> read_csv(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw DatasetError(path.string() + ": cannot open");
  std::map<int64_t, std::string> out;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' '))
      line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const size_t comma = line.find(',');
    if (comma == std::string::npos) {
      throw DatasetError(path.string() + ":" + std::to_string(number) +
                         ": expected 'timestamp,filename'");
    }
    try {
      size_t used = 0;
      const int64_t t = std::stoll(line.substr(0, comma), &used);
      if (used != comma) throw std::invalid_argument("trailing characters");
      std::string name = line.substr(comma + 1);
      while (!name.empty() && name.front() == ' ')
        name.erase(name.begin());
      out[t] = name;
    } catch (const std::exception&) {
      throw DatasetError(path.string() + ":" + std::to_string(number) + ": bad timestamp '" +
                         line.substr(0, comma) + "'");
    }
  }
  return out;
}

}  // namespace

EurocWriter::EurocWriter(std::string root, const StereoRig& rig) : root_(std::move(root)) {
  for (int c = 0; c < 2; ++c) {
    fs::create_directories(cam_dir(root_, c) / "data");
    const CameraModel& cam = c == 0 ? *rig.left : *rig.right;
    write_file_atomically(
        (cam_dir(root_, c) / "sensor.yaml").string(),
        sensor_yaml(cam, c == 0 ? rig.T_device_from_left : rig.T_device_from_right, c));
  }
  fs::create_directories(fs::path(root_) / "mav0" / "ground_truth");
  const fs::path csv = cam_dir(root_, 0) / "data.csv";
  if (fs::exists(csv)) {
    for (const auto& [t, name] : read_csv(csv)) {
      if (fs::exists(cam_dir(root_, 0) / "data" / name) &&
          fs::exists(cam_dir(root_, 1) / "data" / name)) {
        times_.push_back(t);
      }
    }
  }
}

bool EurocWriter::has_frame(int64_t t_ns) const {
  return std::find(times_.begin(), times_.end(), t_ns) != times_.end();
}

void EurocWriter::write_frame(int64_t t_ns, const cv::Mat& left_bgr, const cv::Mat& right_bgr) {
  const std::string name = std::to_string(t_ns) + ".png";
  for (int c = 0; c < 2; ++c) {
    std::vector<uint8_t> buf;
    cv::imencode(".png", c == 0 ? left_bgr : right_bgr, buf, {cv::IMWRITE_PNG_COMPRESSION, 1});
    write_file_replace((cam_dir(root_, c) / "data" / name).string(), buf.data(), buf.size());
  }
  times_.push_back(t_ns);
}

void EurocWriter::write_ground_truth(int64_t t_ns, const std::string& json) {
  write_file_replace(
      (fs::path(root_) / "mav0" / "ground_truth" / (std::to_string(t_ns) + ".json")).string(),
      json.data(), json.size());
}

void EurocWriter::finish() {
  std::vector<int64_t> sorted = times_;
  std::sort(sorted.begin(), sorted.end());
  sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
  std::string text = "#timestamp [ns],filename\n";
  for (int64_t t : sorted)
    text += std::to_string(t) + "," + std::to_string(t) + ".png\n";
  for (int c = 0; c < 2; ++c)
    write_file_atomically((cam_dir(root_, c) / "data.csv").string(), text);
}

EurocSequence read_euroc(const std::string& root) {
  EurocSequence seq;
  seq.rig.name = fs::path(root).filename().string();
  std::array<std::map<int64_t, std::string>, 2> lists;
  for (int c = 0; c < 2; ++c) {
    std::unique_ptr<CameraModel> camera;
    Eigen::Isometry3d T;
    read_sensor(cam_dir(root, c) / "sensor.yaml", camera, T);
    (c == 0 ? seq.rig.left : seq.rig.right) = std::move(camera);
    (c == 0 ? seq.rig.T_device_from_left : seq.rig.T_device_from_right) = T;
    lists[static_cast<size_t>(c)] = read_csv(cam_dir(root, c) / "data.csv");
  }
  for (const auto& [t, name] : lists[0]) {
    auto it = lists[1].find(t);
    if (it == lists[1].end()) {
      ++seq.unpaired;
      continue;
    }
    seq.timestamps_ns.push_back(t);
    seq.image_paths[0].push_back((cam_dir(root, 0) / "data" / name).string());
    seq.image_paths[1].push_back((cam_dir(root, 1) / "data" / it->second).string());
    const fs::path gt = fs::path(root) / "mav0" / "ground_truth" / (std::to_string(t) + ".json");
    seq.ground_truth_paths.push_back(fs::exists(gt) ? gt.string() : std::string());
  }
  for (const auto& [t, name] : lists[1]) {
    if (!lists[0].count(t)) ++seq.unpaired;
  }
  const fs::path imu = fs::path(root) / "mav0" / "imu0" / "data.csv";
  if (fs::exists(imu)) seq.imu = read_imu_csv(imu.string());
  return seq;
}

}  // namespace ego3dpose::data
