#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/contact_sheet.hpp>

namespace ego3dpose::data {

cv::Mat draw_skeleton(const cv::Mat& bgr, const std::vector<Eigen::Vector2d>& pts2d,
                      const std::vector<JointState>& states) {
  cv::Mat out = bgr.clone();
  const Skeleton& skeleton = unrealego_skeleton();
  const double scale = std::max(1.0, out.cols / 256.0);
  const int thickness = static_cast<int>(std::lround(scale));
  auto pt = [&](size_t j) {
    return cv::Point(static_cast<int>(std::lround(pts2d[j].x())),
                     static_cast<int>(std::lround(pts2d[j].y())));
  };
  for (int j = 1; j < skeleton.num_joints() && static_cast<size_t>(j) < pts2d.size(); ++j) {
    const auto c = static_cast<size_t>(j), p = static_cast<size_t>(skeleton.joint(j).parent);
    if (states[c] == JointState::kOutOfView || states[p] == JointState::kOutOfView) continue;
    cv::line(out, pt(p), pt(c), cv::Scalar(255, 160, 40), thickness, cv::LINE_AA);
  }
  for (size_t j = 0; j < pts2d.size(); ++j) {
    if (states[j] == JointState::kOutOfView) continue;
    const cv::Scalar colour =
        states[j] == JointState::kVisible ? cv::Scalar(60, 230, 60) : cv::Scalar(0, 140, 255);
    cv::circle(out, pt(j), static_cast<int>(std::lround(2.5 * scale)), colour, cv::FILLED,
               cv::LINE_AA);
  }
  return out;
}

cv::Mat contact_sheet(const std::vector<cv::Mat>& tiles, const std::vector<std::string>& captions,
                      int columns, int tile_size) {
  const int n = static_cast<int>(tiles.size());
  columns = std::max(1, std::min(columns, std::max(n, 1)));
  const int rows = std::max(1, (n + columns - 1) / columns);
  const int caption_h = 18;
  cv::Mat sheet(rows * (tile_size + caption_h), columns * tile_size, CV_8UC3,
                cv::Scalar(32, 32, 32));
  for (int i = 0; i < n; ++i) {
    const int r = i / columns, c = i % columns;
    cv::Mat tile;
    cv::resize(tiles[static_cast<size_t>(i)], tile, cv::Size(tile_size, tile_size), 0, 0,
               cv::INTER_AREA);
    tile.copyTo(sheet(cv::Rect(c * tile_size, r * (tile_size + caption_h), tile_size, tile_size)));
    if (static_cast<size_t>(i) < captions.size()) {
      cv::putText(sheet, captions[static_cast<size_t>(i)],
                  cv::Point(c * tile_size + 4, r * (tile_size + caption_h) + tile_size + 13),
                  cv::FONT_HERSHEY_SIMPLEX, 0.38, cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
    }
  }
  return sheet;
}

}  // namespace ego3dpose::data
