#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/calibration_io.hpp>

namespace ego3dpose {
namespace {

std::string read_text(const std::string& path) {
  try {
    return read_file(path);
  } catch (const std::runtime_error& e) {
    throw CalibrationError(std::string(e.what()) + " (calibration file)");
  }
}

[[noreturn]] void bad(const std::string& path, const std::string& field, const std::string& what) {
  throw CalibrationError(path + ": " + field + " " + what);
}

// With the line: "file:line: field what" (line 0: unknown, left out).
[[noreturn]] void bad(const std::string& path, int line, const std::string& field,
                      const std::string& what) {
  if (line <= 0) bad(path, field, what);
  throw CalibrationError(path + ":" + std::to_string(line) + ": " + field + " " + what);
}

std::vector<double> json_numbers(const nlohmann::json& doc, const std::string& path,
                                 const char* field, size_t min_size, size_t exact_size = 0) {
  if (!doc.contains(field)) bad(path, field, "is missing");
  const auto& v = doc.at(field);
  if (!v.is_array()) bad(path, field, "must be a list of numbers");
  std::vector<double> out;
  for (const auto& x : v) {
    if (!x.is_number()) bad(path, field, "must contain only numbers");
    out.push_back(x.get<double>());
    if (!std::isfinite(out.back())) bad(path, field, "contains a non-finite number");
  }
  if (exact_size && out.size() != exact_size) {
    bad(path, field,
        "needs exactly " + std::to_string(exact_size) + " values, has " +
            std::to_string(out.size()));
  }
  if (out.size() < min_size) {
    bad(path, field,
        "needs at least " + std::to_string(min_size) + " values, has " +
            std::to_string(out.size()));
  }
  return out;
}

int positive_int(double value, const std::string& path, const char* field) {
  if (value < 1 || value > 1e5 || value != std::floor(value)) {
    bad(path, field, "must hold positive integer sizes");
  }
  return static_cast<int>(value);
}

std::unique_ptr<OcamCamera> make_ocam(const OcamCamera::Params& p, const std::string& path) {
  try {
    return std::make_unique<OcamCamera>(p);
  } catch (const std::invalid_argument& e) {
    throw CalibrationError(path + ": " + e.what());
  }
}

}  // namespace

std::unique_ptr<OcamCamera> load_unrealego_calibration(const std::string& path,
                                                       const OcamLoadOptions& options) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(read_text(path));
  } catch (const nlohmann::json::exception& e) {  // parse errors and numbers out of range
    throw CalibrationError(path + ": not valid JSON (" + e.what() + ")");
  }
  if (!doc.is_object()) throw CalibrationError(path + ": the top level must be a JSON object");

  OcamCamera::Params p;
  const auto size = json_numbers(doc, path, "size", 2, 2);
  p.width = positive_int(size[0], path, "size");  // [width, height] (UnrealEgo's README)
  p.height = positive_int(size[1], path, "size");
  const auto center = json_numbers(doc, path, "image_center", 2, 2);
  if (options.center_order == OcamCamera::CenterOrder::kCode) {
    p.center_u = center[1];  // Ego3DPose's code: xc := image_center[1]
    p.center_v = center[0];
  } else {
    p.center_u = center[0];
    p.center_v = center[1];
  }
  p.poly_cam2world = json_numbers(doc, path, "polynomialC2W", 2);
  p.poly_world2cam = json_numbers(doc, path, "polynomialW2C", 2);
  const auto affine = json_numbers(doc, path, "affine", 3, 3);
  p.c = affine[0];
  p.d = affine[1];
  p.e = affine[2];
  if (doc.contains("imageCircleRadius")) {
    if (!doc["imageCircleRadius"].is_number()) bad(path, "imageCircleRadius", "must be a number");
    p.image_circle_radius = doc["imageCircleRadius"].get<double>();
    if (p.image_circle_radius < 0) bad(path, "imageCircleRadius", "must not be negative");
  }
  std::string name;
  if (doc.contains("name")) {
    if (!doc["name"].is_string()) bad(path, "name", "must be a string");
    name = doc["name"].get<std::string>();
  }
  p.convention = name == "unreal_ego_pose" ? OcamCamera::Convention::kUnrealEgo
                                           : OcamCamera::Convention::kOCamCalib;
  if (const auto problem = camera_parameter_problem(p)) {
    static const std::map<std::string, std::string> kJsonKey = {
        {"width", "size"},
        {"height", "size"},
        {"center", "image_center"},
        {"poly_world2cam", "polynomialW2C"},
        {"poly_cam2world", "polynomialC2W"},
        {"image_circle_radius", "imageCircleRadius"}};
    const auto key = kJsonKey.find(problem->key);
    bad(path, key == kJsonKey.end() ? problem->key : key->second, problem->problem);
  }
  return make_ocam(p, path);
}

std::unique_ptr<OcamCamera> load_ocamcalib_txt(const std::string& path) {
  std::istringstream text(read_text(path));
  // Five data lines in order, each after a '#' comment; blank lines between them.
  static const char* kFields[] = {"cam2world polynomial", "world2cam polynomial",
                                  "centre (row, column)", "affine (c, d, e)",
                                  "image size (height, width)"};
  std::vector<std::vector<double>> rows;
  std::vector<int> line_numbers;
  std::string line;
  int line_number = 0;
  while (std::getline(text, line) && rows.size() < 5) {
    ++line_number;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream fields(line);
    std::vector<double> values;
    std::string token;
    while (fields >> token) {
      try {
        size_t used = 0;
        values.push_back(std::stod(token, &used));
        if (used != token.size()) throw std::invalid_argument(token);
      } catch (const std::exception&) {
        throw CalibrationError(path + ":" + std::to_string(line_number) + ": " +
                               kFields[rows.size()] + ": '" + token + "' is not a number");
      }
    }
    rows.push_back(std::move(values));
    line_numbers.push_back(line_number);
  }
  if (rows.size() < 5) {
    throw CalibrationError(path + ": " + kFields[rows.size()] +
                           " is missing (an OCamCalib file has 5 data lines, found " +
                           std::to_string(rows.size()) + ")");
  }
  auto where = [&](size_t i) { return path + ":" + std::to_string(line_numbers[i]) + ": "; };
  auto polynomial = [&](size_t i) {
    const auto& row = rows[i];
    // Compared as doubles: a huge count must not be cast to an integer.
    if (row.empty() || row[0] < 1 || row[0] != static_cast<double>(row.size() - 1)) {
      throw CalibrationError(where(i) + kFields[i] +
                             ": the first number must be the count of the coefficients after it");
    }
    return std::vector<double>(row.begin() + 1, row.end());
  };
  OcamCamera::Params p;
  p.convention = OcamCamera::Convention::kOCamCalib;
  p.poly_cam2world = polynomial(0);
  p.poly_world2cam = polynomial(1);
  if (rows[2].size() != 2) throw CalibrationError(where(2) + kFields[2] + ": needs 2 numbers");
  p.center_v = rows[2][0];  // OCamCalib's xc is the row
  p.center_u = rows[2][1];
  if (rows[3].size() != 3) throw CalibrationError(where(3) + kFields[3] + ": needs 3 numbers");
  p.c = rows[3][0];
  p.d = rows[3][1];
  p.e = rows[3][2];
  // Bounded before the cast: converting 5e15 to int is undefined behaviour (found by fuzzing).
  constexpr double kMaxSide = 1 << 16;
  if (rows[4].size() != 2 || !(rows[4][0] >= 1 && rows[4][0] <= kMaxSide) ||
      !(rows[4][1] >= 1 && rows[4][1] <= kMaxSide) || rows[4][0] != std::floor(rows[4][0]) ||
      rows[4][1] != std::floor(rows[4][1])) {
    throw CalibrationError(where(4) + kFields[4] + ": needs 2 integers from 1 to 65536");
  }
  p.height = static_cast<int>(rows[4][0]);
  p.width = static_cast<int>(rows[4][1]);
  if (const auto problem = camera_parameter_problem(p)) {  // std::stod reads "nan" and "inf"
    static const std::map<std::string, size_t> kRow = {
        {"poly_cam2world", 0}, {"poly_world2cam", 1}, {"center", 2}, {"affine", 3}};
    const auto row = kRow.find(problem->key);
    const size_t i = row == kRow.end() ? 4 : row->second;
    throw CalibrationError(where(i) + kFields[i] + ": " + problem->key + " " + problem->problem);
  }
  return make_ocam(p, path);
}

namespace {

// The file line of a node of load_opencv_yaml() (yaml-cpp counts from 0); 0 when unknown.
int line_of(const YAML::Node& node) {
  return node && node.Mark().line >= 0 ? node.Mark().line + 1 : 0;
}

std::string scalar_text(const YAML::Node& node) {
  if (!node.IsScalar())
    return node.IsSequence() ? "a list" : node.IsMap() ? "a mapping" : "nothing";
  return node.Scalar();
}

// FileStorage writes "%YAML:1.0", which YAML 1.2 parsers reject; the rest parses as YAML.
YAML::Node load_opencv_yaml(const std::string& path) {
  std::string text = read_text(path);
  if (text.rfind("%YAML", 0) == 0) {
    // Commented out rather than cut, so that yaml-cpp's line numbers stay the file's.
    text.insert(0, "#");
  }
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw CalibrationError(path + ":" + std::to_string(e.mark.line + 1) +
                           ": not valid OpenCV YAML: " + e.msg);
  }
}

std::vector<double> opencv_matrix(const YAML::Node& root, const std::string& path,
                                  std::initializer_list<const char*> names, size_t expected,
                                  std::string& used_name) {
  for (const char* name : names) {
    const YAML::Node m = root[name];
    if (!m) continue;
    used_name = name;
    const YAML::Node data = m.IsMap() ? m["data"] : m;
    if (!data || !data.IsSequence()) bad(path, name, "must be an opencv-matrix with a data list");
    std::vector<double> out;
    for (const auto& x : data) {
      try {
        out.push_back(x.as<double>());
      } catch (const YAML::Exception&) {
        bad(path, name, "data must contain only numbers");
      }
    }
    if (out.size() != expected) {
      bad(path, name,
          "must have " + std::to_string(expected) + " values, has " + std::to_string(out.size()));
    }
    return out;
  }
  std::string list;
  for (const char* name : names)
    list += std::string(list.empty() ? "" : " or ") + name;
  bad(path, list, "is missing");
}

int yaml_int(const YAML::Node& root, const std::string& path, const char* name) {
  if (!root[name]) bad(path, name, "is missing");
  try {
    const int v = root[name].as<int>();
    if (v < 1) bad(path, name, "must be positive");
    return v;
  } catch (const YAML::Exception&) {
    bad(path, name, "must be an integer");
  }
}

}  // namespace

std::unique_ptr<KannalaBrandtCamera> load_opencv_fisheye_yaml(const std::string& path) {
  const YAML::Node root = load_opencv_yaml(path);
  if (!root.IsMap()) throw CalibrationError(path + ": the top level must be a mapping");
  std::string k_name, d_name;
  const auto K = opencv_matrix(root, path, {"camera_matrix", "K"}, 9, k_name);
  const auto D = opencv_matrix(root, path, {"distortion_coefficients", "D"}, 4, d_name);
  KannalaBrandtCamera::Params p;
  p.width = yaml_int(root, path, "image_width");
  p.height = yaml_int(root, path, "image_height");
  p.fx = K[0];
  p.fy = K[4];
  p.cx = K[2];
  p.cy = K[5];
  if (p.fx == 0.0 || p.fy == 0.0) bad(path, k_name, "has a zero focal length");
  p.skew = K[1] / p.fx;  // cv::fisheye: K(0,1) = fx·alpha
  p.k1 = D[0];
  p.k2 = D[1];
  p.k3 = D[2];
  p.k4 = D[3];
  if (const YAML::Node r = root["image_circle_radius"]) {
    if (!r.IsScalar() || !YAML::convert<double>::decode(r, p.image_circle_radius)) {
      bad(path, line_of(r), "image_circle_radius",
          "must be a number, got '" + scalar_text(r) + "'");
    }
  }
  if (const auto problem = camera_parameter_problem(p)) {
    // The inline names (fx, k, width, ...) of camera_parameter_problem, as this file has them.
    const std::string& key = problem->key;
    const std::string field = key == "k"                     ? d_name
                              : key == "width"               ? std::string("image_width")
                              : key == "height"              ? std::string("image_height")
                              : key == "image_circle_radius" ? key
                                                             : k_name;
    const std::string value = field == key ? "" : " (" + key + ")";
    bad(path, line_of(root[field]), field + value, problem->problem);
  }
  return std::make_unique<KannalaBrandtCamera>(p);
}

}  // namespace ego3dpose
