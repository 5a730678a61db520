#pragma once
// Pictures for a person to check a dataset by eye: frames with the ground-truth skeleton drawn
// over them, tiled into one image.
//
// Thread contract: free functions without shared state.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

namespace ego3dpose::data {

enum class JointState { kVisible, kOccluded, kOutOfView };

// A copy of `bgr` with the UnrealEgo skeleton (reference §1.1 bones) drawn: joints green when
// visible, orange when occluded, none when out of view; bones blue.
cv::Mat draw_skeleton(const cv::Mat& bgr, const std::vector<Eigen::Vector2d>& pts2d,
                      const std::vector<JointState>& states);

// Tiles images (all resized to `tile_size`) into a grid with `columns` columns and a caption
// under each.
cv::Mat contact_sheet(const std::vector<cv::Mat>& tiles, const std::vector<std::string>& captions,
                      int columns, int tile_size = 256);

}  // namespace ego3dpose::data
