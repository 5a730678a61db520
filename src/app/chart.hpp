#pragma once
// Line charts as PNG (OpenCV drawing; no plotting library is packaged for us): the per-joint
// error CDF of `ego3dpose eval --cdf` and the loss curves of `ego3dpose plot-loss`.

#include <string>
#include <vector>

namespace ego3dpose::app {

struct Series {
  std::string label;
  std::vector<double> x, y;
  int thickness = 2;
};

struct ChartOptions {
  std::string title, x_label, y_label;
  bool log_y = false;  // loss curves
  int width = 960, height = 600;
};

// Draws the series and writes the PNG atomically; throws std::runtime_error naming the path.
void write_line_chart(const std::string& path, const std::vector<Series>& series,
                      const ChartOptions& options);

}  // namespace ego3dpose::app
