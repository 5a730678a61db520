#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

namespace ego3dpose::data {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const char* kViewNames[2] = {"camera_left", "camera_right"};

json vec(const Eigen::Vector3d& v) {
  return json::array({v.x(), v.y(), v.z()});
}
json vec(const Eigen::Vector2d& v) {
  return json::array({v.x(), v.y()});
}

json pose_json(const Eigen::Isometry3d& T) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) {
    rows.push_back(json::array({T(r, 0), T(r, 1), T(r, 2), T(r, 3)}));
  }
  return rows;
}

template <int N>
Eigen::Matrix<double, N, 1> read_vec(const json& j, const std::string& what,
                                     const std::string& source) {
  if (!j.is_array() || j.size() != N) {
    throw DatasetError(source + ": " + what + " must be an array of " + std::to_string(N) +
                       " numbers");
  }
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) {
    if (!j[static_cast<size_t>(i)].is_number()) {
      throw DatasetError(source + ": " + what + " must hold numbers");
    }
    v[i] = j[static_cast<size_t>(i)].get<double>();
  }
  return v;
}

Eigen::Isometry3d read_pose(const json& j, const std::string& what, const std::string& source) {
  if (!j.is_array() || j.size() != 4)
    throw DatasetError(source + ": " + what + " must be a 4x4 matrix");
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    m.row(r) = read_vec<4>(j[static_cast<size_t>(r)], what, source).transpose();
  Eigen::Isometry3d T;
  T.matrix() = m;
  return T;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError(path + ": cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

std::vector<Eigen::Vector3d> FrameRecord::pts3d(int view, const std::string& source) const {
  std::vector<Eigen::Vector3d> out;
  for (const auto& j : unrealego_skeleton().joints()) {
    auto it = joints.find(j.name);
    if (it == joints.end()) throw DatasetError(source + ": joint '" + j.name + "' missing");
    out.push_back(it->second.pts3d[static_cast<size_t>(view)]);
  }
  return out;
}

std::vector<Eigen::Vector2d> FrameRecord::pts2d(int view, const std::string& source) const {
  std::vector<Eigen::Vector2d> out;
  for (const auto& j : unrealego_skeleton().joints()) {
    auto it = joints.find(j.name);
    if (it == joints.end()) throw DatasetError(source + ": joint '" + j.name + "' missing");
    out.push_back(it->second.pts2d[static_cast<size_t>(view)]);
  }
  return out;
}

Eigen::Vector3d FrameRecord::pelvis(int view, const std::string& source) const {
  auto it = joints.find("pelvis");
  if (it == joints.end()) throw DatasetError(source + ": joint 'pelvis' missing");
  return it->second.pts3d[static_cast<size_t>(view)];
}

std::string frame_to_json(const FrameRecord& frame) {
  json j;
  j["units"] = "m";
  j["ground_z_value"] = frame.ground_z_m;
  j["image_size"] = json::array({frame.image_width, frame.image_height});
  j["timestamp_ns"] = frame.timestamp_ns;
  j["category"] = frame.category;
  j["unrealego_category"] = frame.unrealego_category;
  j["subject"] = frame.subject;
  j["environment"] = frame.environment;
  j["motion"] = frame.motion;
  j["device"] = {{"T_world_from_device", pose_json(frame.T_world_from_device)}};
  for (int v = 0; v < 2; ++v) {
    j[kViewNames[v]] = {
        {"T_world_from_cam", pose_json(frame.T_world_from_cam[static_cast<size_t>(v)])}};
  }
  json joints = json::object();
  for (const auto& [name, r] : frame.joints) {
    json e;
    e["trans"] = vec(r.trans);
    for (int v = 0; v < 2; ++v) {
      const std::string view = kViewNames[v];
      const auto i = static_cast<size_t>(v);
      e[view + "_pts3d"] = vec(r.pts3d[i]);
      e[view + "_pts2d"] = vec(r.pts2d[i]);
      if (frame.has_visibility) {
        e[view + "_in_view"] = r.in_view[i];
        e[view + "_occluded"] = r.occluded[i];
      }
    }
    joints[name] = e;
  }
  j["joints"] = joints;
  return j.dump();
}

void write_frame_json(const std::string& path, const FrameRecord& frame) {
  const std::string text = frame_to_json(frame);
  write_file_replace(path, text.data(), text.size());
}

namespace {

// An image side: an integer that fits an int, 0 when unknown (a float such as 4e100 converted
// to int is undefined behaviour, found by fuzzing).
int image_side(const json& v) {
  if (!v.is_number_integer() || v.get<int64_t>() < 0 || v.get<int64_t>() > (1 << 20)) {
    throw json::type_error::create(302, "image_size must hold integers from 0 to 2^20", &v);
  }
  return static_cast<int>(v.get<int64_t>());
}

FrameRecord frame_from_json(const json& j, const std::string& source) {
  FrameRecord f;
  const json units = j.value("units", json("cm"));
  if (units != "m" && units != "cm") {
    throw DatasetError(source + ": \"units\" must be \"m\" or \"cm\", got " + units.dump());
  }
  const bool metres = units == "m";
  const double scale = metres ? 1.0 : 0.01;
  if (j.contains("ground_z_value") && j["ground_z_value"].is_number()) {
    f.ground_z_m = scale * j["ground_z_value"].get<double>();
  }
  try {
    if (j.contains("image_size")) {
      f.image_width = image_side(j["image_size"].at(0));
      f.image_height = image_side(j["image_size"].at(1));
    }
    if (j.contains("timestamp_ns")) {
      // An integer only: converting a huge float to int64 is undefined behaviour.
      if (!j["timestamp_ns"].is_number_integer()) {
        throw json::type_error::create(302, "timestamp_ns must be an integer", &j);
      }
      f.timestamp_ns = j["timestamp_ns"].get<int64_t>();
    }
    f.category = j.value("category", std::string());
    f.unrealego_category = j.value("unrealego_category", std::string());
    f.subject = j.value("subject", std::string());
    f.environment = j.value("environment", std::string());
    f.motion = j.value("motion", std::string());
  } catch (const json::exception& e) {
    throw DatasetError(source + ": bad metadata: " + e.what());
  }
  if (j.contains("device")) {
    f.T_world_from_device = read_pose(j["device"].value("T_world_from_device", json()),
                                      "device.T_world_from_device", source);
  }
  int camera_poses = 0;
  for (int v = 0; v < 2; ++v) {
    if (j.contains(kViewNames[v])) {
      const json& cam = j[kViewNames[v]];
      if (cam.is_object() && cam.contains("T_world_from_cam")) {
        f.T_world_from_cam[static_cast<size_t>(v)] = read_pose(
            cam["T_world_from_cam"], std::string(kViewNames[v]) + ".T_world_from_cam", source);
        ++camera_poses;
      }
    }
  }
  f.has_camera_poses = camera_poses == 2;
  for (const auto& [name, e] : j["joints"].items()) {
    if (!e.is_object()) throw DatasetError(source + ": joints." + name + " is not an object");
    JointRecord r;
    const std::string where = "joints." + name + ".";
    if (e.contains("trans")) r.trans = scale * read_vec<3>(e["trans"], where + "trans", source);
    bool complete = true;
    for (int v = 0; v < 2; ++v) {
      const std::string view = kViewNames[v];
      const auto i = static_cast<size_t>(v);
      if (!e.contains(view + "_pts3d") || !e.contains(view + "_pts2d")) {
        complete = false;
        continue;
      }
      r.pts3d[i] = scale * read_vec<3>(e[view + "_pts3d"], where + view + "_pts3d", source);
      r.pts2d[i] = read_vec<2>(e[view + "_pts2d"], where + view + "_pts2d", source);
      if (e.contains(view + "_in_view")) {
        r.in_view[i] = e[view + "_in_view"].get<bool>();
        r.occluded[i] = e.value(view + "_occluded", false);
        f.has_visibility = true;
      }
    }
    // Real files hold ~70 more bones; the ones we use must be complete.
    if (!complete) {
      if (unrealego_skeleton().find(name) || name == "pelvis") {
        throw DatasetError(source + ": " + where + "camera_*_pts3d/pts2d missing");
      }
      continue;
    }
    f.joints[name] = r;
  }
  return f;
}

}  // namespace

FrameRecord parse_frame_json(const std::string& text, const std::string& source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw DatasetError(source + ": not valid JSON: " + e.what());
  }
  if (!j.is_object() || !j.contains("joints") || !j["joints"].is_object()) {
    throw DatasetError(source + ": no \"joints\" object");
  }
  try {
    return frame_from_json(j, source);
  } catch (const json::exception& e) {
    // A field of the wrong type (e.g. "units": 6.3e19 or "camera_left_in_view": 1).
    throw DatasetError(source + ": bad field: " + e.what());
  }
}

FrameRecord read_frame_json(const std::string& path) {
  return parse_frame_json(read_text(path), path);
}

bool natural_less(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (std::isdigit(static_cast<unsigned char>(a[i])) &&
        std::isdigit(static_cast<unsigned char>(b[j]))) {
      size_t i2 = i, j2 = j;
      while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2])))
        ++i2;
      while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2])))
        ++j2;
      const std::string na = a.substr(i, i2 - i), nb = b.substr(j, j2 - j);
      const std::string ta = na.substr(std::min(na.find_first_not_of('0'), na.size()));
      const std::string tb = nb.substr(std::min(nb.find_first_not_of('0'), nb.size()));
      if (ta.size() != tb.size()) return ta.size() < tb.size();
      if (ta != tb) return ta < tb;
      i = i2;
      j = j2;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

std::vector<std::string> read_split(const std::string& root, const std::string& split) {
  const std::string path = (fs::path(root) / (split + ".txt")).string();
  std::ifstream in(path);
  if (!in) throw DatasetError(path + ": cannot open split file");
  std::vector<std::string> out;
  std::string line;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' '))
      line.pop_back();
    if (line.empty()) continue;
    for (const char* prefix : {"./UnrealEgoData/", "./"}) {
      if (line.rfind(prefix, 0) == 0) {
        line = line.substr(std::string(prefix).size());
        break;
      }
    }
    out.push_back((fs::path(root) / line).string());
  }
  return out;
}

void write_split(const std::string& root, const std::string& split,
                 const std::vector<std::string>& sequence_dirs) {
  std::string text;
  for (const auto& d : sequence_dirs)
    text += "./" + d + "\n";
  write_file_atomically((fs::path(root) / (split + ".txt")).string(), text);
}

std::vector<FrameRef> list_sequence(const std::string& sequence_dir) {
  const fs::path dir(sequence_dir);
  const fs::path json_dir = dir / "json";
  std::vector<FrameRef> out;
  std::error_code ec;
  if (!fs::is_directory(json_dir, ec)) throw DatasetError(json_dir.string() + ": no json folder");
  std::vector<std::string> stems;
  for (const auto& e : fs::directory_iterator(json_dir, ec)) {
    if (e.path().extension() == ".json" && e.path().filename().string()[0] != '.') {
      stems.push_back(e.path().stem().string());
    }
  }
  std::sort(stems.begin(), stems.end(), natural_less);
  const std::string category = dir.parent_path().filename().string();
  for (const auto& stem : stems) {
    FrameRef r;
    r.sequence_dir = dir.string();
    r.stem = stem;
    r.json_path = (json_dir / (stem + ".json")).string();
    r.image_paths[0] = (dir / "fisheye_final_image" / "camera_left" / (stem + ".png")).string();
    r.image_paths[1] = (dir / "fisheye_final_image" / "camera_right" / (stem + ".png")).string();
    r.category_id = category;
    out.push_back(std::move(r));
  }
  return out;
}

std::vector<FrameRef> index_split(const std::string& root, const std::string& split) {
  std::vector<FrameRef> out;
  for (const auto& seq : read_split(root, split)) {
    auto frames = list_sequence(seq);
    out.insert(out.end(), frames.begin(), frames.end());
  }
  return out;
}

void write_file_replace(const std::string& path, const void* data, size_t size) {
  const fs::path target(path);
  const fs::path temp = target.parent_path() /
                        ("." + target.filename().string() + ".tmp." + std::to_string(::getpid()));
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) throw DatasetError(temp.string() + ": cannot create");
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!out) throw DatasetError(temp.string() + ": write failed");
  }
  std::error_code ec;
  fs::rename(temp, target, ec);
  if (ec) {
    fs::remove(temp, ec);
    throw DatasetError(path + ": rename failed");
  }
}

}  // namespace ego3dpose::data
