#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Cholesky>
#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/calib/stereo_calibration.hpp>
#include <ego3dpose/core/logging.hpp>

namespace ego3dpose::calib {
namespace {

constexpr int kIntrinsics = 8;  // fx, fy, cx, cy, k1..k4 (no skew)
constexpr int kPose = 6;        // rotation increment (axis-angle), translation increment
constexpr std::array<const char*, 2> kSide{"left", "right"};

using Intrinsics = Eigen::Matrix<double, kIntrinsics, 1>;

KannalaBrandtCamera::Params to_params(const Intrinsics& v, const CameraImageInfo& image) {
  KannalaBrandtCamera::Params p;
  p.width = image.width;
  p.height = image.height;
  p.fx = v[0];
  p.fy = v[1];
  p.cx = v[2];
  p.cy = v[3];
  p.k1 = v[4];
  p.k2 = v[5];
  p.k3 = v[6];
  p.k4 = v[7];
  p.image_circle_radius = image.circle_radius;
  return p;
}

// A camera for projecting during the fit: every ray maps (no field-of-view limit, no circle).
KannalaBrandtCamera fit_camera(const Intrinsics& v, const CameraImageInfo& image) {
  KannalaBrandtCamera::Params p = to_params(v, image);
  p.image_circle_radius = 0.0;
  p.max_incidence_angle = M_PI;
  return KannalaBrandtCamera(p);
}

Eigen::Isometry3d apply_increment(const Eigen::Isometry3d& T, const double* delta) {
  const Eigen::Vector3d omega(delta[0], delta[1], delta[2]);
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const double angle = omega.norm();
  const Eigen::Matrix3d dR = angle > 0.0
                                 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix()
                                 : Eigen::Matrix3d::Identity();
  out.linear() = dR * T.linear();
  out.translation() = T.translation() + Eigen::Vector3d(delta[3], delta[4], delta[5]);
  return out;
}

double rotation_angle(const Eigen::Matrix3d& R) {
  return Eigen::AngleAxisd(R).angle();
}

// The state the fit moves: both cameras' intrinsics, the extrinsic, one pose per view.
struct FitState {
  std::array<Intrinsics, 2> intrinsics;
  Eigen::Isometry3d T_right_from_left = Eigen::Isometry3d::Identity();
  std::vector<Eigen::Isometry3d> T_left_from_target;  // per view (unused views keep identity)
};

// One camera's corners of one view, as the fit uses them.
struct Block {
  int view = 0;
  int camera = 0;                       // 0 left, 1 right
  std::vector<Eigen::Vector3d> points;  // in the target frame
  std::vector<Eigen::Vector2d> pixels;
  bool used = true;
};

class Problem {
 public:
  Problem(std::vector<Block>& blocks, std::array<CameraImageInfo, 2> images, int views)
      : blocks_(blocks), images_(images), views_(views) {}

  int parameter_count() const { return 2 * kIntrinsics + kPose + kPose * views_; }

  // Residuals (projected − observed, pixels) of one block.
  Eigen::VectorXd residuals(const FitState& s, const Block& b) const {
    const KannalaBrandtCamera camera = fit_camera(s.intrinsics[b.camera], images_[b.camera]);
    Eigen::Isometry3d T = s.T_left_from_target[b.view];
    if (b.camera == 1) T = s.T_right_from_left * T;
    Eigen::VectorXd r(2 * b.points.size());
    for (size_t i = 0; i < b.points.size(); ++i) {
      r.segment<2>(2 * i) = camera.project(T * b.points[i]).pixel - b.pixels[i];
    }
    return r;
  }

  double cost(const FitState& s) const {
    double total = 0.0;
    for (const Block& b : blocks_) {
      if (b.used) total += residuals(s, b).squaredNorm();
    }
    return total;
  }

  // Moves the state by a step in the parameter vector's layout.
  FitState step(const FitState& s, const Eigen::VectorXd& delta) const {
    FitState out = s;
    for (int c = 0; c < 2; ++c)
      out.intrinsics[c] += delta.segment<kIntrinsics>(c * kIntrinsics);
    out.T_right_from_left = apply_increment(s.T_right_from_left, delta.data() + 2 * kIntrinsics);
    for (int v = 0; v < views_; ++v) {
      out.T_left_from_target[v] =
          apply_increment(s.T_left_from_target[v], delta.data() + pose_offset(v));
    }
    return out;
  }

  // Normal equations JᵀJ and Jᵀr by central differences, block by block (each block depends on
  // its camera's intrinsics, its view's pose, and for the right camera the extrinsic).
  void normal_equations(const FitState& s, Eigen::MatrixXd& H, Eigen::VectorXd& g) const {
    const int n = parameter_count();
    H.setZero(n, n);
    g.setZero(n);
    for (const Block& b : blocks_) {
      if (!b.used) continue;
      std::vector<int> columns;
      for (int i = 0; i < kIntrinsics; ++i)
        columns.push_back(b.camera * kIntrinsics + i);
      if (b.camera == 1) {
        for (int i = 0; i < kPose; ++i)
          columns.push_back(2 * kIntrinsics + i);
      }
      for (int i = 0; i < kPose; ++i)
        columns.push_back(pose_offset(b.view) + i);
      const Eigen::VectorXd r = residuals(s, b);
      Eigen::MatrixXd J(r.size(), static_cast<Eigen::Index>(columns.size()));
      for (size_t k = 0; k < columns.size(); ++k) {
        const int column = columns[k];
        const double h = step_size(s, column);
        Eigen::VectorXd delta = Eigen::VectorXd::Zero(n);
        delta[column] = h;
        const Eigen::VectorXd plus = residuals(step(s, delta), b);
        delta[column] = -h;
        const Eigen::VectorXd minus = residuals(step(s, delta), b);
        J.col(static_cast<Eigen::Index>(k)) = (plus - minus) / (2.0 * h);
      }
      const Eigen::MatrixXd JtJ = J.transpose() * J;
      const Eigen::VectorXd Jtr = J.transpose() * r;
      for (size_t a = 0; a < columns.size(); ++a) {
        g[columns[a]] += Jtr[static_cast<Eigen::Index>(a)];
        for (size_t c = 0; c < columns.size(); ++c) {
          H(columns[a], columns[c]) +=
              JtJ(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(c));
        }
      }
    }
  }

 private:
  int pose_offset(int view) const { return 2 * kIntrinsics + kPose + kPose * view; }

  double step_size(const FitState& s, int column) const {
    if (column < 2 * kIntrinsics) {
      const int i = column % kIntrinsics;
      return i < 4 ? 1e-4 * std::max(1.0, std::abs(s.intrinsics[column / kIntrinsics][i])) : 1e-6;
    }
    return 1e-7;
  }

  std::vector<Block>& blocks_;
  std::array<CameraImageInfo, 2> images_;
  int views_;
};

enum class Free { kPosesOnly, kEverything };

// Levenberg–Marquardt (Marquardt's diagonal scaling). Returns the final cost.
double minimise(const Problem& problem, FitState& state, int max_iterations, Free free) {
  double cost = problem.cost(state);
  double lambda = 1e-3;
  Eigen::MatrixXd H;
  Eigen::VectorXd g;
  for (int iteration = 0; iteration < max_iterations; ++iteration) {
    problem.normal_equations(state, H, g);
    if (free == Free::kPosesOnly) {  // hold both cameras and the extrinsic
      constexpr int kHeld = 2 * kIntrinsics + kPose;
      H.topRows(kHeld).setZero();
      H.leftCols(kHeld).setZero();
      H.diagonal().head(kHeld).setOnes();
      g.head(kHeld).setZero();
    }
    bool improved = false;
    for (int attempt = 0; attempt < 12 && !improved; ++attempt) {
      Eigen::MatrixXd A = H;
      A.diagonal() += lambda * H.diagonal().cwiseMax(1e-9);
      const Eigen::VectorXd delta = A.ldlt().solve(-g);
      if (!delta.allFinite()) {
        lambda *= 10.0;
        continue;
      }
      const FitState candidate = problem.step(state, delta);
      const double candidate_cost = problem.cost(candidate);
      if (std::isfinite(candidate_cost) && candidate_cost < cost) {
        const double relative = (cost - candidate_cost) / std::max(cost, 1e-300);
        state = candidate;
        cost = candidate_cost;
        lambda = std::max(lambda / 3.0, 1e-9);
        improved = true;
        if (relative < 1e-10) return cost;
      } else {
        lambda *= 4.0;
      }
    }
    if (!improved) break;  // no step lowers the cost: at a minimum
  }
  return cost;
}

double rms(const Eigen::VectorXd& r) {
  return r.size() == 0 ? 0.0 : std::sqrt(r.squaredNorm() / (0.5 * static_cast<double>(r.size())));
}

// A target pose from one observation through a camera that maps rays beyond 90°: the rays are
// turned so that their mean is the optical axis of a virtual pinhole camera, where OpenCV's planar
// PnP applies, and the result is turned back.
std::optional<Eigen::Isometry3d> pose_from_rays(const CameraModel& camera, const Block& b) {
  std::vector<Eigen::Vector3d> rays;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& pixel : b.pixels) {
    rays.push_back(camera.unproject(pixel));
    mean += rays.back();
  }
  if (mean.norm() < 1e-9) return std::nullopt;
  const Eigen::Matrix3d R_virtual_from_cam =
      Eigen::Quaterniond::FromTwoVectors(mean.normalized(), Eigen::Vector3d::UnitZ())
          .toRotationMatrix();
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (size_t i = 0; i < rays.size(); ++i) {
    const Eigen::Vector3d r = R_virtual_from_cam * rays[i];
    if (r.z() < 0.05) continue;  // beyond ~87° from the mean: no use to a pinhole
    object.emplace_back(b.points[i].x(), b.points[i].y(), b.points[i].z());
    image.emplace_back(r.x() / r.z(), r.y() / r.z());
  }
  if (object.size() < 4) return std::nullopt;
  cv::Mat rvec, tvec;
  const cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
  if (!cv::solvePnP(object, image, K, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_IPPE)) {
    return std::nullopt;
  }
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d T_virtual_from_target = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      T_virtual_from_target.linear()(i, j) = R.at<double>(i, j);
    T_virtual_from_target.translation()[i] = tvec.at<double>(i);
  }
  Eigen::Isometry3d R_cam_from_virtual = Eigen::Isometry3d::Identity();
  R_cam_from_virtual.linear() = R_virtual_from_cam.transpose();
  return R_cam_from_virtual * T_virtual_from_target;
}

// Radius of an observation's farthest corner from the image centre, as a fraction of the image
// circle (or of half the shorter side when the image has no circle).
double outermost_corner(const Block& b, const CameraImageInfo& image) {
  const Eigen::Vector2d centre =
      image.circle_radius > 0.0
          ? image.circle_centre
          : Eigen::Vector2d(0.5 * (image.width - 1), 0.5 * (image.height - 1));
  const double radius =
      image.circle_radius > 0.0 ? image.circle_radius : 0.5 * std::min(image.width, image.height);
  double farthest = 0.0;
  for (const auto& p : b.pixels)
    farthest = std::max(farthest, (p - centre).norm() / radius);
  return farthest;
}

// OpenCV's fisheye calibration of one camera on the blocks given: the fit's starting point.
std::optional<Intrinsics> opencv_fisheye_intrinsics(const std::vector<const Block*>& blocks,
                                                    const CameraImageInfo& image, double& rms_px) {
  std::vector<std::vector<cv::Point3d>> object;
  std::vector<std::vector<cv::Point2d>> pixels;
  for (const Block* b : blocks) {
    auto& o = object.emplace_back();
    auto& p = pixels.emplace_back();
    for (size_t i = 0; i < b->points.size(); ++i) {
      o.emplace_back(b->points[i].x(), b->points[i].y(), b->points[i].z());
      p.emplace_back(b->pixels[i].x(), b->pixels[i].y());
    }
  }
  cv::Matx33d K;
  cv::Vec4d D;
  std::vector<cv::Vec3d> rvecs, tvecs;
  try {
    rms_px = cv::fisheye::calibrate(
        object, pixels, cv::Size(image.width, image.height), K, D, rvecs, tvecs,
        cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW,
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-10));
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
  if (!std::isfinite(rms_px) || K(0, 0) <= 0.0 || K(1, 1) <= 0.0) return std::nullopt;
  Intrinsics v;
  v << K(0, 0), K(1, 1), K(0, 2), K(1, 2), D[0], D[1], D[2], D[3];
  return v;
}

// The starting intrinsics of one camera: OpenCV on every observation, else on the central ones
// only (OpenCV's model cannot place corners near or beyond 90° off the axis).
Intrinsics initial_intrinsics(const std::vector<Block>& blocks, int camera,
                              const CameraImageInfo& image) {
  std::vector<const Block*> all, central;
  for (const Block& b : blocks) {
    if (b.camera != camera || !b.used) continue;
    all.push_back(&b);
    if (outermost_corner(b, image) < 0.65) central.push_back(&b);
  }
  double rms_px = 0.0;
  constexpr double kUsableRms = 2.0;
  const auto logger = log::get("calib");
  for (const auto* set : {&all, &central}) {
    if (set->size() < 3) continue;
    const auto v = opencv_fisheye_intrinsics(*set, image, rms_px);
    logger->debug("{} camera: OpenCV's fisheye calibration on {} views: {}", kSide[camera],
                  set->size(),
                  v ? fmt::format("RMS {:.3f} px, f ({:.2f}, {:.2f}), c ({:.2f}, {:.2f})", rms_px,
                                  (*v)[0], (*v)[1], (*v)[2], (*v)[3])
                    : std::string("failed"));
    if (v && rms_px < kUsableRms) return *v;
  }
  throw CalibrationError(fmt::format(
      "calibrate: OpenCV's fisheye calibration of the {} camera did not converge on {} views "
      "({} near the image centre); check that the target's size and square count match the "
      "printed board, and add views with the target nearer the centre",
      kSide[camera], all.size(), central.size()));
}

double median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

size_t corner_count(const std::vector<Block>& blocks) {
  size_t n = 0;
  for (const Block& b : blocks) {
    if (b.used) n += b.points.size();
  }
  return n;
}

Eigen::Isometry3d medoid(const std::vector<Eigen::Isometry3d>& transforms) {
  size_t best = 0;
  double best_total = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < transforms.size(); ++i) {
    double total = 0.0;
    for (const auto& other : transforms) {
      const Eigen::Isometry3d d = transforms[i].inverse() * other;
      total += rotation_angle(d.linear()) + 10.0 * d.translation().norm();  // 1 cm ≈ 0.1 rad
    }
    if (total < best_total) {
      best_total = total;
      best = i;
    }
  }
  return transforms[best];
}

int count_used(const std::vector<Block>& blocks, int camera) {
  return static_cast<int>(std::count_if(
      blocks.begin(), blocks.end(), [&](const Block& b) { return b.used && b.camera == camera; }));
}

int count_stereo(const std::vector<Block>& blocks, int views) {
  std::vector<int> seen(static_cast<size_t>(views), 0);
  for (const Block& b : blocks) {
    if (b.used) ++seen[static_cast<size_t>(b.view)];
  }
  return static_cast<int>(std::count(seen.begin(), seen.end(), 2));
}

}  // namespace

StereoCalibration calibrate_stereo(const CalibrationTarget& target,
                                   const std::vector<StereoView>& views,
                                   const CameraImageInfo& left_image,
                                   const CameraImageInfo& right_image,
                                   const StereoCalibrationOptions& options) {
  const std::array<CameraImageInfo, 2> images{left_image, right_image};
  for (int c = 0; c < 2; ++c) {
    if (images[c].width < 16 || images[c].height < 16) {
      throw CalibrationError(fmt::format("calibrate: the {} camera's images are {}x{} pixels",
                                         kSide[c], images[c].width, images[c].height));
    }
  }
  const int view_count = static_cast<int>(views.size());
  StereoCalibration out;
  out.views.resize(views.size());
  std::vector<Block> blocks;
  for (int v = 0; v < view_count; ++v) {
    out.views[v].name = views[v].name;
    for (int c = 0; c < 2; ++c) {
      const TargetObservation& o = c == 0 ? views[v].left : views[v].right;
      ObservationReport& report = c == 0 ? out.views[v].left : out.views[v].right;
      report.corners = static_cast<int>(o.size());
      if (o.size() == 0) {
        report.reason = "target not found";
        continue;
      }
      if (static_cast<int>(o.size()) < options.min_corners) {
        report.reason = fmt::format("{} corners, fewer than {}", o.size(), options.min_corners);
        continue;
      }
      Block& b = blocks.emplace_back();
      b.view = v;
      b.camera = c;
      for (size_t i = 0; i < o.size(); ++i) {
        if (o.ids[i] < 0 || o.ids[i] >= target.corner_count()) {
          throw CalibrationError(
              fmt::format("calibrate: view '{}' has corner id {} of a target "
                          "with {} corners",
                          views[v].name, o.ids[i], target.corner_count()));
        }
        b.points.push_back(target.corner_in_target(o.ids[i]));
        b.pixels.push_back(o.pixels[i]);
      }
    }
  }
  auto check_enough = [&](const char* when) {
    const int stereo = count_stereo(blocks, view_count);
    if (stereo < options.min_stereo_views) {
      throw CalibrationError(fmt::format(
          "calibrate: {} of {} views show the target in both images{}; at least {} are needed "
          "(left camera: {} usable views, right: {}). Move the target through both cameras' "
          "fields of view, nearer and farther, tilted",
          stereo, view_count, when, options.min_stereo_views, count_used(blocks, 0),
          count_used(blocks, 1)));
    }
  };
  check_enough("");

  // Start: each camera alone through OpenCV, the views' poses from rays, the extrinsic as the
  // most central of the per-view estimates.
  FitState state;
  state.T_left_from_target.assign(views.size(), Eigen::Isometry3d::Identity());
  std::array<std::vector<std::optional<Eigen::Isometry3d>>, 2> T_cam_from_target;
  for (int c = 0; c < 2; ++c) {
    state.intrinsics[c] = initial_intrinsics(blocks, c, images[c]);
    T_cam_from_target[c].assign(views.size(), std::nullopt);
    const KannalaBrandtCamera camera = fit_camera(state.intrinsics[c], images[c]);
    for (Block& b : blocks) {
      if (b.camera != c) continue;
      T_cam_from_target[c][b.view] = pose_from_rays(camera, b);
      if (!T_cam_from_target[c][b.view]) {
        b.used = false;
        (c == 0 ? out.views[b.view].left : out.views[b.view].right).reason =
            "no target pose fits its corners";
      }
    }
  }
  std::vector<Eigen::Isometry3d> extrinsics;
  for (int v = 0; v < view_count; ++v) {
    if (T_cam_from_target[0][v] && T_cam_from_target[1][v]) {
      extrinsics.push_back(*T_cam_from_target[1][v] * T_cam_from_target[0][v]->inverse());
    }
  }
  check_enough(" with a pose");
  if (extrinsics.empty()) throw CalibrationError("calibrate: no view gives both cameras a pose");
  state.T_right_from_left = medoid(extrinsics);
  for (int v = 0; v < view_count; ++v) {
    if (T_cam_from_target[0][v]) {
      state.T_left_from_target[v] = *T_cam_from_target[0][v];
    } else if (T_cam_from_target[1][v]) {
      state.T_left_from_target[v] = state.T_right_from_left.inverse() * *T_cam_from_target[1][v];
    }
  }

  // Fit in stages, so that a view whose starting pose is far off cannot drag the cameras away:
  // every pose alone with the cameras held; then everything on the views that already fit; then
  // the others again, their poses from the refined cameras.
  Problem problem(blocks, images, view_count);
  const auto logger = log::get("calib");
  minimise(problem, state, options.max_iterations, Free::kPosesOnly);
  std::vector<size_t> deferred;
  {
    std::vector<double> values;
    for (const Block& b : blocks) {
      if (b.used) values.push_back(rms(problem.residuals(state, b)));
    }
    const double limit = std::max(5.0, 3.0 * median(values));
    for (size_t i = 0; i < blocks.size(); ++i) {
      if (blocks[i].used && rms(problem.residuals(state, blocks[i])) > limit) {
        blocks[i].used = false;
        deferred.push_back(i);
      }
    }
  }
  check_enough(" that fit the starting cameras");
  double cost = minimise(problem, state, options.max_iterations, Free::kEverything);
  logger->debug("fit on {} observations: RMS {:.3f} px; {} deferred",
                blocks.size() - deferred.size(),
                std::sqrt(cost / static_cast<double>(std::max<size_t>(1, corner_count(blocks)))),
                deferred.size());
  if (!deferred.empty()) {
    for (size_t i : deferred) {
      Block& b = blocks[i];
      b.used = true;
      const bool other_used = std::any_of(blocks.begin(), blocks.end(), [&](const Block& o) {
        return o.used && o.view == b.view && o.camera != b.camera;
      });
      if (other_used) continue;  // its pose is already fitted through the other camera
      const KannalaBrandtCamera camera = fit_camera(state.intrinsics[b.camera], images[b.camera]);
      if (auto T = pose_from_rays(camera, b)) {
        state.T_left_from_target[b.view] =
            b.camera == 0 ? *T : state.T_right_from_left.inverse() * *T;
      }
    }
    minimise(problem, state, options.max_iterations, Free::kPosesOnly);
    cost = minimise(problem, state, options.max_iterations, Free::kEverything);
  }

  // Drop corners that fit far worse than the rest, then reject the worst observation while it
  // is far worse than the rest; fit again after each.
  while (true) {
    std::vector<double> errors;
    for (const Block& b : blocks) {
      if (!b.used) continue;
      const Eigen::VectorXd r = problem.residuals(state, b);
      for (Eigen::Index i = 0; i < r.size() / 2; ++i)
        errors.push_back(r.segment<2>(2 * i).norm());
    }
    const double corner_limit = std::max(options.max_corner_error_px, 5.0 * median(errors));
    size_t dropped = 0;
    for (Block& b : blocks) {
      if (!b.used) continue;
      const Eigen::VectorXd r = problem.residuals(state, b);
      size_t kept = 0;
      for (size_t i = 0; i < b.points.size(); ++i) {
        if (r.segment<2>(2 * static_cast<Eigen::Index>(i)).norm() > corner_limit) continue;
        b.points[kept] = b.points[i];
        b.pixels[kept] = b.pixels[i];
        ++kept;
      }
      ObservationReport& report = b.camera == 0 ? out.views[b.view].left : out.views[b.view].right;
      report.outlier_corners += static_cast<int>(b.points.size() - kept);
      dropped += b.points.size() - kept;
      b.points.resize(kept);
      b.pixels.resize(kept);
      if (static_cast<int>(kept) < options.min_corners) {
        b.used = false;
        report.reason = fmt::format("{} of its corners fit worse than {:.2f} px",
                                    report.outlier_corners, corner_limit);
      }
    }
    if (dropped > 0) {
      logger->debug("dropped {} corners worse than {:.2f} px", dropped, corner_limit);
      check_enough(" after dropping corners that fit badly");
      cost = minimise(problem, state, options.max_iterations, Free::kEverything);
      continue;
    }
    std::vector<std::pair<double, size_t>> scores;
    std::vector<double> values;
    for (size_t i = 0; i < blocks.size(); ++i) {
      if (!blocks[i].used) continue;
      scores.emplace_back(rms(problem.residuals(state, blocks[i])), i);
      values.push_back(scores.back().first);
    }
    const double threshold = std::max(options.max_view_rms_px, 3.0 * median(values));
    const auto worst = std::max_element(scores.begin(), scores.end());
    if (worst->first <= threshold) break;
    Block& b = blocks[worst->second];
    b.used = false;
    (b.camera == 0 ? out.views[b.view].left : out.views[b.view].right).reason = fmt::format(
        "reprojection RMS {:.2f} px, above {:.2f} px (the larger of the limit and 3x the median)",
        worst->first, threshold);
    check_enough(" after rejecting views that fit badly");
    cost = minimise(problem, state, options.max_iterations, Free::kEverything);
  }
  if (!std::isfinite(cost)) throw CalibrationError("calibrate: the fit diverged");

  // Report.
  std::array<double, 2> squares{0.0, 0.0};
  std::array<double, 2> counts{0.0, 0.0};
  for (const Block& b : blocks) {
    const Eigen::VectorXd r = problem.residuals(state, b);
    ObservationReport& report = b.camera == 0 ? out.views[b.view].left : out.views[b.view].right;
    report.rms_px = rms(r);
    report.used = b.used;
    if (b.used) {
      squares[b.camera] += r.squaredNorm();
      counts[b.camera] += static_cast<double>(b.points.size());
    }
  }
  out.left = to_params(state.intrinsics[0], images[0]);
  out.right = to_params(state.intrinsics[1], images[1]);
  out.T_left_from_right = state.T_right_from_left.inverse();
  out.left_rms_px = std::sqrt(squares[0] / std::max(counts[0], 1.0));
  out.right_rms_px = std::sqrt(squares[1] / std::max(counts[1], 1.0));
  out.rms_px = std::sqrt((squares[0] + squares[1]) / std::max(counts[0] + counts[1], 1.0));
  out.stereo_views_used = count_stereo(blocks, view_count);
  out.T_left_from_target.assign(views.size(), std::nullopt);
  for (const Block& b : blocks) {
    if (b.used) out.T_left_from_target[b.view] = state.T_left_from_target[b.view];
  }
  return out;
}

StereoRig rig_from_calibration(const StereoCalibration& calibration, const std::string& name,
                               double pitch_deg) {
  StereoRig rig;
  rig.name = name;
  rig.left = std::make_unique<KannalaBrandtCamera>(calibration.left);
  rig.right = std::make_unique<KannalaBrandtCamera>(calibration.right);
  const double pitch = pitch_deg * M_PI / 180.0;
  // The default rig's convention: the left camera's optical axis is (0, sin p, cos p) in the
  // device frame.
  Eigen::Matrix3d R_device_from_left;
  R_device_from_left << 1.0, 0.0, 0.0, 0.0, std::cos(pitch), std::sin(pitch), 0.0, -std::sin(pitch),
      std::cos(pitch);
  const Eigen::Vector3d midpoint_in_left = 0.5 * calibration.T_left_from_right.translation();
  rig.T_device_from_left.linear() = R_device_from_left;
  rig.T_device_from_left.translation() = -R_device_from_left * midpoint_in_left;
  rig.T_device_from_right = rig.T_device_from_left * calibration.T_left_from_right;
  return rig;
}

CameraImageInfo estimate_image_circle(const std::vector<cv::Mat>& frames) {
  if (frames.empty()) throw CalibrationError("calibrate: no images to find the image circle in");
  CameraImageInfo info;
  cv::Mat brightest;
  for (const cv::Mat& frame : frames) {
    cv::Mat grey = frame;
    if (frame.type() == CV_8UC3) cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
    if (brightest.empty()) {
      brightest = grey.clone();
    } else if (grey.size() != brightest.size()) {
      throw CalibrationError("calibrate: the images of one camera differ in size");
    } else {
      cv::max(brightest, grey, brightest);
    }
  }
  info.width = brightest.cols;
  info.height = brightest.rows;
  cv::Mat inside = brightest > 24;
  cv::morphologyEx(inside, inside, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
  cv::Mat eroded;
  cv::erode(inside, eroded, cv::Mat());
  const cv::Mat edge = inside & ~eroded;
  // The circle's rim, less where the image's own border cuts it: an algebraic circle fit (Kåsa).
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  int points = 0;
  for (int v = 2; v < edge.rows - 2; ++v) {
    for (int u = 2; u < edge.cols - 2; ++u) {
      if (!edge.at<uint8_t>(v, u)) continue;
      const Eigen::Vector3d row(u, v, 1.0);
      A += row * row.transpose();
      b += row * (static_cast<double>(u) * u + static_cast<double>(v) * v);
      ++points;
    }
  }
  const double inside_fraction = cv::countNonZero(inside) / static_cast<double>(inside.total());
  if (points < 100 || inside_fraction > 0.99) return info;  // no black surround
  const Eigen::Vector3d x = A.ldlt().solve(b);
  info.circle_centre = {0.5 * x[0], 0.5 * x[1]};
  const double r2 = x[2] + info.circle_centre.squaredNorm();
  // The rim pixels lie half a pixel inside the true edge.
  if (r2 > 0.0) info.circle_radius = std::sqrt(r2) + 0.5;
  return info;
}

}  // namespace ego3dpose::calib
