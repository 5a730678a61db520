#pragma once
// The network input of one view of a training sample, shared by the dataset sources.

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include <ego3dpose/core/camera.hpp>
#include <ego3dpose/preproc/preprocess.hpp>

namespace ego3dpose::data {

// The EgoCap crop and resize of `image` (seen through `camera`; view 0 left, 1 right, mirrored
// as `config` says) into `out` as 3×S×S floats. Returns the crop plan, which maps the view's
// labels into the network's pixels. Throws DatasetError naming `path` when the image does not fit.
preproc::CropPlan preprocess_view(const CameraModel& camera, const cv::Mat& image, int view,
                                  const preproc::PreprocConfig& config, const std::string& path,
                                  std::vector<float>& out);

}  // namespace ego3dpose::data
