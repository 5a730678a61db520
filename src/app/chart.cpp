#include "chart.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <ego3dpose/core/atomic_file.hpp>

namespace ego3dpose::app {

namespace {

const cv::Scalar kColours[] = {{180, 119, 31},  {14, 127, 255}, {44, 160, 44},   {40, 39, 214},
                               {189, 103, 148}, {75, 86, 140},  {194, 119, 227}, {127, 127, 127}};

// A "nice" tick step covering `range` with about `count` ticks.
double tick_step(double range, int count) {
  const double raw = range / count;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * magnitude) return m * magnitude;
  return 10.0 * magnitude;
}

std::string tick_label(double v) {
  if (v != 0.0 && (std::abs(v) < 1e-2 || std::abs(v) >= 1e5)) return fmt::format("{:.0e}", v);
  return fmt::format("{:g}", v);
}

}  // namespace

void write_line_chart(const std::string& path, const std::vector<Series>& series,
                      const ChartOptions& options) {
  const int left = 90, right = 30, top = 50, bottom = 70;
  cv::Mat image(options.height, options.width, CV_8UC3, cv::Scalar::all(255));
  const int w = options.width - left - right, h = options.height - top - bottom;
  const auto ty = [&](double y) { return options.log_y ? std::log10(std::max(y, 1e-12)) : y; };
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const Series& s : series) {
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, ty(s.y[i]));
      y1 = std::max(y1, ty(s.y[i]));
    }
  }
  if (!(x1 > x0)) x1 = x0 + 1;
  if (!(y1 > y0)) y1 = y0 + 1;
  if (!options.log_y) y0 = std::min(y0, 0.0);
  const auto px = [&](double x) { return left + static_cast<int>((x - x0) / (x1 - x0) * w); };
  const auto py = [&](double y) {
    return top + h - static_cast<int>((ty(y) - y0) / (y1 - y0) * h);
  };
  const cv::Scalar ink(40, 40, 40), grid(225, 225, 225);
  const int font = cv::FONT_HERSHEY_SIMPLEX;

  const double xs = tick_step(x1 - x0, 8);
  for (double x = std::ceil(x0 / xs) * xs; x <= x1 + 1e-9; x += xs) {
    cv::line(image, {px(x), top}, {px(x), top + h}, grid);
    cv::putText(image, tick_label(x), {px(x) - 15, top + h + 22}, font, 0.45, ink);
  }
  if (options.log_y) {
    // 1, 2, 5 × 10^k: a range under one decade still gets labelled ticks.
    for (double e = std::floor(y0); e <= std::ceil(y1); e += 1.0) {
      for (double m : {1.0, 2.0, 5.0}) {
        const double v = std::log10(m) + e;
        if (v < y0 - 1e-9 || v > y1 + 1e-9) continue;
        const int y = top + h - static_cast<int>((v - y0) / (y1 - y0) * h);
        cv::line(image, {left, y}, {left + w, y}, grid);
        cv::putText(image, tick_label(m * std::pow(10.0, e)), {8, y + 5}, font, 0.45, ink);
      }
    }
  } else {
    const double ys = tick_step(y1 - y0, 6);
    for (double y = std::ceil(y0 / ys) * ys; y <= y1 + 1e-9; y += ys) {
      cv::line(image, {left, py(y)}, {left + w, py(y)}, grid);
      cv::putText(image, tick_label(y), {8, py(y) + 5}, font, 0.45, ink);
    }
  }
  cv::rectangle(image, {left, top}, {left + w, top + h}, ink);
  cv::putText(image, options.title, {left, 24}, font, 0.7, ink, 2);
  cv::putText(image, options.x_label, {left + w / 2 - 60, options.height - 20}, font, 0.55, ink);
  cv::putText(image, options.y_label, {8, top - 6}, font, 0.5, ink);

  for (size_t k = 0; k < series.size(); ++k) {
    const Series& s = series[k];
    const cv::Scalar colour = kColours[k % (sizeof(kColours) / sizeof(kColours[0]))];
    std::vector<cv::Point> points;
    for (size_t i = 0; i < s.x.size(); ++i)
      if (std::isfinite(s.y[i])) points.emplace_back(px(s.x[i]), py(s.y[i]));
    cv::polylines(image, points, false, colour, s.thickness, cv::LINE_AA);
    const int ly = top + 20 + 22 * static_cast<int>(k);
    cv::line(image, {left + w - 230, ly - 5}, {left + w - 200, ly - 5}, colour, 3);
    cv::putText(image, s.label, {left + w - 192, ly}, font, 0.5, ink);
  }

  std::vector<uchar> png;
  if (!cv::imencode(".png", image, png)) throw std::runtime_error(path + ": PNG encoding failed");
  write_file_atomically(path, std::string(png.begin(), png.end()));
}

}  // namespace ego3dpose::app
