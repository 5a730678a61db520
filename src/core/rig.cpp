#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/calibration_io.hpp>
#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/rig.hpp>

namespace ego3dpose {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

std::unique_ptr<CameraModel> load_camera_inline(ConfigReader& cam) {
  std::string model;
  cam.require("model", model);
  if (model == "kannala_brandt") {
    KannalaBrandtCamera::Params p;
    cam.require("width", p.width);
    cam.require("height", p.height);
    cam.require("fx", p.fx);
    cam.require("fy", p.fy);
    cam.require("cx", p.cx);
    cam.require("cy", p.cy);
    cam.get("skew", p.skew);
    std::vector<double> k{0, 0, 0, 0};
    cam.get("k", k);
    cam.check(k.size() == 4, "k", "must have 4 coefficients (k1..k4)");
    p.k1 = k[0];
    p.k2 = k[1];
    p.k3 = k[2];
    p.k4 = k[3];
    cam.get("image_circle_radius", p.image_circle_radius);
    double max_deg = 0.0;
    cam.get("max_incidence_angle_deg", max_deg);
    p.max_incidence_angle = max_deg * kDegToRad;
    if (const auto problem = camera_parameter_problem(p)) cam.fail(problem->key, problem->problem);
    return std::make_unique<KannalaBrandtCamera>(p);
  }
  if (model == "ocam") {
    OcamCamera::Params p;
    cam.require("width", p.width);
    cam.require("height", p.height);
    cam.get("poly_cam2world", p.poly_cam2world);
    cam.require("poly_world2cam", p.poly_world2cam);
    std::vector<double> center;
    cam.require("center", center);
    cam.check(center.size() == 2, "center", "must be [u, v] in pixels");
    p.center_u = center[0];
    p.center_v = center[1];
    std::vector<double> affine{1, 0, 0};
    cam.get("affine", affine);
    cam.check(affine.size() == 3, "affine", "must be [c, d, e]");
    p.c = affine[0];
    p.d = affine[1];
    p.e = affine[2];
    std::string convention = "unrealego";
    cam.get("convention", convention);
    if (convention == "unrealego") {
      p.convention = OcamCamera::Convention::kUnrealEgo;
    } else if (convention == "ocamcalib") {
      p.convention = OcamCamera::Convention::kOCamCalib;
    } else {
      cam.fail("convention", "must be unrealego or ocamcalib, got '" + convention + "'");
    }
    cam.get("image_circle_radius", p.image_circle_radius);
    double max_deg = 0.0;
    cam.get("max_incidence_angle_deg", max_deg);
    p.max_incidence_angle = max_deg * kDegToRad;
    if (const auto problem = camera_parameter_problem(p)) cam.fail(problem->key, problem->problem);
    std::unique_ptr<CameraModel> out = std::make_unique<OcamCamera>(p);
    if (cam.has("pixel_transform")) {
      ConfigReader t = cam.child("pixel_transform");
      PixelTransform pt;
      t.require("scale_u", pt.scale_u);
      t.require("scale_v", pt.scale_v);
      t.require("offset_u", pt.offset_u);
      t.require("offset_v", pt.offset_v);
      int w = p.width, h = p.height;
      t.require("width", w);
      t.require("height", h);
      out = out->transformed(pt, w, h);
    }
    return out;
  }
  cam.fail("model", "must be kannala_brandt or ocam, got '" + model + "'");
}

std::unique_ptr<CameraModel> load_camera(ConfigReader& cam, const std::string& rig_dir) {
  if (!cam.has("file")) return load_camera_inline(cam);
  std::string file, format;
  cam.require("file", file);
  cam.require("format", format);
  std::filesystem::path path(file);
  if (path.is_relative()) path = std::filesystem::path(rig_dir) / path;
  try {
    if (format == "unrealego_json") {
      OcamLoadOptions options;
      std::string order = "code";
      cam.get("center_order", order);
      if (order == "code") {
        options.center_order = OcamCamera::CenterOrder::kCode;
      } else if (order == "readme") {
        options.center_order = OcamCamera::CenterOrder::kReadme;
      } else {
        cam.fail("center_order", "must be code or readme, got '" + order + "'");
      }
      return load_unrealego_calibration(path.string(), options);
    }
    if (format == "ocamcalib_txt") return load_ocamcalib_txt(path.string());
    if (format == "opencv_yaml") return load_opencv_fisheye_yaml(path.string());
  } catch (const CalibrationError& e) {
    throw ConfigError(cam.source() + ": " + cam.path() + ".file: " + e.what());
  }
  cam.fail("format", "must be unrealego_json, ocamcalib_txt or opencv_yaml, got '" + format + "'");
}

Eigen::Isometry3d load_pose(ConfigReader& pose) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  std::vector<double> t{0, 0, 0};
  pose.get("translation", t);
  pose.check(t.size() == 3, "translation", "must be [x, y, z] in metres");
  for (double v : t) {
    pose.check(std::isfinite(v) && std::abs(v) <= 10.0, "translation",
               "must be finite and within 10 m of the device frame's origin");
  }
  T.translation() = Eigen::Vector3d(t[0], t[1], t[2]);
  const bool has_q = pose.has("rotation_wxyz");
  const bool has_m = pose.has("rotation_matrix");
  pose.check(!(has_q && has_m), "rotation_wxyz", "and rotation_matrix are exclusive: give one");
  if (has_q) {
    std::vector<double> q;
    pose.get("rotation_wxyz", q);
    pose.check(q.size() == 4, "rotation_wxyz", "must be a quaternion [w, x, y, z]");
    Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
    pose.check(std::abs(quat.norm() - 1.0) < 1e-3, "rotation_wxyz", "must be a unit quaternion");
    T.linear() = quat.normalized().toRotationMatrix();
  } else if (has_m) {
    const YAML::Node m = pose.raw("rotation_matrix");
    Eigen::Matrix3d R;
    pose.check(m.IsSequence() && m.size() == 3, "rotation_matrix", "must be 3 rows of 3 numbers");
    std::vector<double> row;
    for (int r = 0; r < 3; ++r) {
      pose.check(m[r].IsSequence() && m[r].size() == 3, "rotation_matrix",
                 "must be 3 rows of 3 numbers");
      for (int c = 0; c < 3; ++c) {
        double value = 0.0;
        pose.check(m[r][c].IsScalar() && YAML::convert<double>::decode(m[r][c], value),
                   "rotation_matrix", "must be 3 rows of 3 numbers");
        R(r, c) = value;
      }
    }
    pose.check(
        (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-4 && R.determinant() > 0,
        "rotation_matrix", "must be a rotation (orthonormal, determinant +1)");
    T.linear() = R;
  }
  return T;
}

void emit_camera(YAML::Emitter& out, const CameraModel& camera) {
  out << YAML::BeginMap;
  if (auto* kb = dynamic_cast<const KannalaBrandtCamera*>(&camera)) {
    const auto& p = kb->params();
    out << YAML::Key << "model" << YAML::Value << "kannala_brandt";
    out << YAML::Key << "width" << YAML::Value << p.width;
    out << YAML::Key << "height" << YAML::Value << p.height;
    out << YAML::Key << "fx" << YAML::Value << p.fx << YAML::Key << "fy" << YAML::Value << p.fy;
    out << YAML::Key << "cx" << YAML::Value << p.cx << YAML::Key << "cy" << YAML::Value << p.cy;
    out << YAML::Key << "skew" << YAML::Value << p.skew;
    out << YAML::Key << "k" << YAML::Value << YAML::Flow
        << std::vector<double>{p.k1, p.k2, p.k3, p.k4};
    out << YAML::Key << "image_circle_radius" << YAML::Value << p.image_circle_radius;
    out << YAML::Key << "max_incidence_angle_deg" << YAML::Value
        << kb->max_incidence_angle() / kDegToRad;
  } else if (auto* oc = dynamic_cast<const OcamCamera*>(&camera)) {
    const auto& p = oc->params();
    out << YAML::Key << "model" << YAML::Value << "ocam";
    out << YAML::Key << "width" << YAML::Value << p.width;
    out << YAML::Key << "height" << YAML::Value << p.height;
    out << YAML::Key << "convention" << YAML::Value
        << (p.convention == OcamCamera::Convention::kUnrealEgo ? "unrealego" : "ocamcalib");
    out << YAML::Key << "poly_cam2world" << YAML::Value << YAML::Flow << p.poly_cam2world;
    out << YAML::Key << "poly_world2cam" << YAML::Value << YAML::Flow << p.poly_world2cam;
    out << YAML::Key << "center" << YAML::Value << YAML::Flow
        << std::vector<double>{p.center_u, p.center_v};
    out << YAML::Key << "affine" << YAML::Value << YAML::Flow << std::vector<double>{p.c, p.d, p.e};
    out << YAML::Key << "image_circle_radius" << YAML::Value << p.image_circle_radius;
    out << YAML::Key << "max_incidence_angle_deg" << YAML::Value
        << oc->max_incidence_angle() / kDegToRad;
    const PixelTransform& t = oc->pixel_transform();
    if (t.scale_u != 1.0 || t.scale_v != 1.0 || t.offset_u != 0.0 || t.offset_v != 0.0 ||
        oc->width() != p.width || oc->height() != p.height) {
      out << YAML::Key << "pixel_transform" << YAML::Value << YAML::BeginMap;
      out << YAML::Key << "scale_u" << YAML::Value << t.scale_u;
      out << YAML::Key << "scale_v" << YAML::Value << t.scale_v;
      out << YAML::Key << "offset_u" << YAML::Value << t.offset_u;
      out << YAML::Key << "offset_v" << YAML::Value << t.offset_v;
      out << YAML::Key << "width" << YAML::Value << oc->width();
      out << YAML::Key << "height" << YAML::Value << oc->height();
      out << YAML::EndMap;
    }
  }
  out << YAML::EndMap;
}

void emit_pose(YAML::Emitter& out, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  out << YAML::BeginMap;
  out << YAML::Key << "translation" << YAML::Value << YAML::Flow
      << std::vector<double>{T.translation().x(), T.translation().y(), T.translation().z()};
  out << YAML::Key << "rotation_wxyz" << YAML::Value << YAML::Flow
      << std::vector<double>{q.w(), q.x(), q.y(), q.z()};
  out << YAML::EndMap;
}

}  // namespace

StereoRig::StereoRig(const StereoRig& other)
    : name(other.name),
      left(other.left ? other.left->clone() : nullptr),
      right(other.right ? other.right->clone() : nullptr),
      T_device_from_left(other.T_device_from_left),
      T_device_from_right(other.T_device_from_right) {}

StereoRig& StereoRig::operator=(const StereoRig& other) {
  if (this != &other) *this = StereoRig(other);
  return *this;
}

StereoRig load_rig(const std::string& path) {
  ConfigReader root = ConfigReader::from_file(path);
  const std::string dir = std::filesystem::path(path).parent_path().string();
  StereoRig rig;
  root.get("name", rig.name);
  std::string description;
  root.get("device_frame", description);
  for (const char* side : {"left", "right"}) {
    if (!root.has(side)) root.fail(side, "is required: the rig needs a left and a right camera");
  }
  for (const char* side : {"left", "right"}) {
    ConfigReader eye = root.child(side);
    if (!eye.has("camera")) eye.fail("camera", "is required");
    ConfigReader cam = eye.child("camera");
    std::unique_ptr<CameraModel> model;
    try {
      model = load_camera(cam, dir);
    } catch (const std::invalid_argument& e) {
      throw ConfigError(path + ": " + cam.path() + ": " + e.what());
    }
    ConfigReader pose = eye.child("T_device_from_cam");
    const Eigen::Isometry3d T = load_pose(pose);
    if (std::string(side) == "left") {
      rig.left = std::move(model);
      rig.T_device_from_left = T;
    } else {
      rig.right = std::move(model);
      rig.T_device_from_right = T;
    }
  }
  root.warn_unknown_keys();
  return rig;
}

void save_rig(const StereoRig& rig, const std::string& path) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "name" << YAML::Value << rig.name;
  const std::pair<const char*, std::pair<const CameraModel*, const Eigen::Isometry3d*>> eyes[] = {
      {"left", {rig.left.get(), &rig.T_device_from_left}},
      {"right", {rig.right.get(), &rig.T_device_from_right}}};
  for (const auto& [side, eye] : eyes) {
    if (!eye.first) throw std::invalid_argument(std::string("save_rig: no ") + side + " camera");
    out << YAML::Key << side << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "camera" << YAML::Value;
    emit_camera(out, *eye.first);
    out << YAML::Key << "T_device_from_cam" << YAML::Value;
    emit_pose(out, *eye.second);
    out << YAML::EndMap;
  }
  out << YAML::EndMap;
  write_file_atomically(path, std::string(out.c_str()) + "\n");
}

}  // namespace ego3dpose
