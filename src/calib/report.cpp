#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/calib/report.hpp>

namespace ego3dpose::calib {

CoverageMap::CoverageMap(const CameraImageInfo& image, int columns, int rows)
    : image_(image),
      columns_(columns),
      rows_(rows),
      inside_(static_cast<size_t>(columns * rows), 1),
      covered_(static_cast<size_t>(columns * rows), 0) {
  if (image.width <= 0 || image.height <= 0 || columns < 1 || rows < 1) {
    throw std::invalid_argument("CoverageMap: needs an image size and a grid");
  }
  if (image.circle_radius <= 0.0) return;
  // A cell counts when its centre lies inside the image circle.
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < columns; ++c) {
      const Eigen::Vector2d centre((c + 0.5) * image.width / columns,
                                   (r + 0.5) * image.height / rows);
      inside_[static_cast<size_t>(r * columns + c)] =
          (centre - image.circle_centre).norm() <= image.circle_radius;
    }
  }
}

int CoverageMap::cell_of(double u, double v) const {
  const int c = static_cast<int>(std::floor(u * columns_ / image_.width));
  const int r = static_cast<int>(std::floor(v * rows_ / image_.height));
  if (c < 0 || r < 0 || c >= columns_ || r >= rows_) return -1;
  return r * columns_ + c;
}

int CoverageMap::would_add(const TargetObservation& observation) const {
  std::vector<char> seen(covered_.size(), 0);
  int added = 0;
  for (const auto& p : observation.pixels) {
    const int cell = cell_of(p.x(), p.y());
    if (cell < 0 || covered_[static_cast<size_t>(cell)] || seen[static_cast<size_t>(cell)])
      continue;
    seen[static_cast<size_t>(cell)] = 1;
    ++added;
  }
  return added;
}

int CoverageMap::add(const TargetObservation& observation) {
  int added = 0;
  for (const auto& p : observation.pixels) {
    const int cell = cell_of(p.x(), p.y());
    if (cell < 0 || covered_[static_cast<size_t>(cell)]) continue;
    covered_[static_cast<size_t>(cell)] = 1;
    ++added;
  }
  return added;
}

double CoverageMap::fraction() const {
  int inside = 0, covered = 0;
  for (size_t i = 0; i < inside_.size(); ++i) {
    inside += inside_[i];
    covered += inside_[i] && covered_[i];
  }
  return inside == 0 ? 0.0 : static_cast<double>(covered) / inside;
}

std::vector<std::string> CoverageMap::rows() const {
  std::vector<std::string> out;
  for (int r = 0; r < rows_; ++r) {
    std::string line;
    for (int c = 0; c < columns_; ++c) {
      const size_t i = static_cast<size_t>(r * columns_ + c);
      line += covered_[i] ? '#' : (inside_[i] ? '.' : ' ');
    }
    out.push_back(std::move(line));
  }
  return out;
}

std::string coverage_text(const CoverageMap& left, const CoverageMap& right) {
  const auto l = left.rows();
  const auto r = right.rows();
  const size_t width = l.empty() ? 0 : l.front().size();
  std::string text =
      fmt::format("{:<{}}   {}\n", fmt::format("left {:.0f} %", 100 * left.fraction()), width + 2,
                  fmt::format("right {:.0f} %", 100 * right.fraction()));
  for (size_t i = 0; i < std::max(l.size(), r.size()); ++i) {
    text +=
        fmt::format("|{:<{}}|   |{}|\n", i < l.size() ? l[i] : "", width, i < r.size() ? r[i] : "");
  }
  return text;
}

namespace {

cv::Mat camera_panel(const CalibrationTarget& target, const std::vector<StereoView>& views,
                     const StereoCalibration& calibration, const cv::Mat& background, int camera) {
  const KannalaBrandtCamera::Params& params = camera == 0 ? calibration.left : calibration.right;
  KannalaBrandtCamera::Params unbounded = params;
  unbounded.image_circle_radius = 0.0;
  unbounded.max_incidence_angle = M_PI;
  const KannalaBrandtCamera model(unbounded);
  cv::Mat panel;
  if (background.empty()) {
    panel = cv::Mat(params.height, params.width, CV_8UC3, cv::Scalar(0, 0, 0));
  } else {
    if (background.type() == CV_8UC1) {
      cv::cvtColor(background, panel, cv::COLOR_GRAY2BGR);
    } else {
      panel = background.clone();
    }
    panel *= 0.45;
  }
  const Eigen::Isometry3d T_cam_from_left =
      camera == 0 ? Eigen::Isometry3d::Identity() : calibration.T_left_from_right.inverse();
  const int radius = std::max(1, params.width / 400);
  int used = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    const ObservationReport& report =
        camera == 0 ? calibration.views[v].left : calibration.views[v].right;
    if (!report.used || !calibration.T_left_from_target[v]) continue;
    ++used;
    const TargetObservation& o = camera == 0 ? views[v].left : views[v].right;
    const Eigen::Isometry3d T = T_cam_from_left * *calibration.T_left_from_target[v];
    for (size_t i = 0; i < o.size(); ++i) {
      const double error =
          (model.project(T * target.corner_in_target(o.ids[i])).pixel - o.pixels[i]).norm();
      const cv::Scalar colour = error < 0.5   ? cv::Scalar(80, 220, 80)
                                : error < 1.0 ? cv::Scalar(40, 220, 240)
                                              : cv::Scalar(60, 60, 255);
      cv::circle(panel,
                 cv::Point(static_cast<int>(std::lround(o.pixels[i].x())),
                           static_cast<int>(std::lround(o.pixels[i].y()))),
                 radius, colour, cv::FILLED, cv::LINE_AA);
    }
  }
  if (params.image_circle_radius > 0.0) {
    cv::circle(panel, cv::Point(static_cast<int>(params.cx), static_cast<int>(params.cy)),
               static_cast<int>(params.image_circle_radius), cv::Scalar(200, 160, 60), 1,
               cv::LINE_AA);
  }
  const double rms = camera == 0 ? calibration.left_rms_px : calibration.right_rms_px;
  const double scale = std::max(0.5, params.width / 900.0);
  const std::string caption = fmt::format("{}: RMS {:.3f} px, {} views, f {:.1f}",
                                          camera == 0 ? "left" : "right", rms, used, params.fx);
  cv::putText(panel, caption, cv::Point(10, static_cast<int>(30 * scale)), cv::FONT_HERSHEY_SIMPLEX,
              0.8 * scale, cv::Scalar(255, 255, 255), std::max(1, static_cast<int>(2 * scale)),
              cv::LINE_AA);
  return panel;
}

}  // namespace

cv::Mat draw_calibration_report(const CalibrationTarget& target,
                                const std::vector<StereoView>& views,
                                const StereoCalibration& calibration,
                                const cv::Mat& left_background, const cv::Mat& right_background) {
  cv::Mat left = camera_panel(target, views, calibration, left_background, 0);
  cv::Mat right = camera_panel(target, views, calibration, right_background, 1);
  if (right.rows != left.rows) {
    cv::resize(right, right, cv::Size(right.cols * left.rows / right.rows, left.rows));
  }
  cv::Mat both;
  cv::hconcat(left, right, both);
  return both;
}

std::string calibration_summary(const StereoCalibration& c) {
  std::ostringstream out;
  out << fmt::format("{:<24} {:>22} {:>22}\n", "view", "left", "right");
  auto cell = [](const ObservationReport& r) {
    if (r.used) {
      return fmt::format("{} corners {:.3f} px{}", r.corners, r.rms_px,
                         r.outlier_corners > 0 ? fmt::format(" -{}", r.outlier_corners) : "");
    }
    return fmt::format("unused ({})", r.corners);
  };
  for (const ViewReport& v : c.views) {
    out << fmt::format("{:<24} {:>22} {:>22}\n", v.name, cell(v.left), cell(v.right));
    for (const auto& [side, r] : {std::pair{"left", &v.left}, std::pair{"right", &v.right}}) {
      if (!r->used && !r->reason.empty()) out << fmt::format("    {}: {}\n", side, r->reason);
    }
  }
  for (const auto& [side, p, rms] : {std::tuple{"left", &c.left, c.left_rms_px},
                                     std::tuple{"right", &c.right, c.right_rms_px}}) {
    out << fmt::format(
        "{}: f ({:.3f}, {:.3f}) px, centre ({:.3f}, {:.3f}) px, k ({:.5f}, {:.5f}, {:.5f}, "
        "{:.5f}), image circle {:.1f} px, RMS {:.3f} px\n",
        side, p->fx, p->fy, p->cx, p->cy, p->k1, p->k2, p->k3, p->k4, p->image_circle_radius, rms);
  }
  const Eigen::AngleAxisd rotation(c.T_left_from_right.linear());
  const Eigen::Vector3d t = c.T_left_from_right.translation();
  out << fmt::format(
      "right camera in the left's frame: ({:+.4f}, {:+.4f}, {:+.4f}) m (baseline {:.4f} m), "
      "rotated {:.3f} deg\n",
      t.x(), t.y(), t.z(), t.norm(), rotation.angle() * 180.0 / M_PI);
  out << fmt::format("{} stereo views used; RMS over every corner {:.3f} px\n", c.stereo_views_used,
                     c.rms_px);
  return out.str();
}

}  // namespace ego3dpose::calib
