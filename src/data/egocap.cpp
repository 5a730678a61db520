#include <cmath>
#include <fstream>
#include <sstream>

#include <ego3dpose/data/egocap.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

namespace ego3dpose::data {

std::vector<EgoCapPose> read_egocap_mddd(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw DatasetError(path + ": cannot open");
  std::vector<EgoCapPose> out;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream ss(line);
    std::vector<double> values;
    std::string token;
    while (ss >> token) {
      try {
        size_t used = 0;
        const double v = std::stod(token, &used);
        if (used != token.size() || !std::isfinite(v)) throw std::invalid_argument(token);
        values.push_back(v);
      } catch (const std::exception&) {
        throw DatasetError(path + ":" + std::to_string(number) + ": '" + token +
                           "' is not a number");
      }
    }
    if (values.size() != 1 + 18 * 3) {
      throw DatasetError(path + ":" + std::to_string(number) + ": " +
                         std::to_string(values.size()) +
                         " numbers, expected a frame index and 54 coordinates");
    }
    EgoCapPose pose;
    pose.frame = static_cast<int>(values[0]);
    if (pose.frame != values[0]) {
      throw DatasetError(path + ":" + std::to_string(number) +
                         ": frame index is not a whole number");
    }
    for (int j = 0; j < 18; ++j) {
      const auto k = static_cast<size_t>(1 + 3 * j);
      pose.joints_m.emplace_back(0.001 * values[k], 0.001 * values[k + 1], 0.001 * values[k + 2]);
    }
    out.push_back(std::move(pose));
  }
  return out;
}

const std::vector<int>& egocap_mirror_order() {
  static const std::vector<int> order = {0, 1,  6,  7,  8,  9,  2,  3,  4,
                                         5, 14, 15, 16, 17, 10, 11, 12, 13};
  return order;
}

std::vector<Eigen::Vector2d> egocap_mirror_2d(const std::vector<Eigen::Vector2d>& pts2d,
                                              int width) {
  const auto& order = egocap_mirror_order();
  if (pts2d.size() != order.size()) {
    throw DatasetError("egocap_mirror_2d: expected 18 joints, got " + std::to_string(pts2d.size()));
  }
  std::vector<Eigen::Vector2d> out(pts2d.size());
  for (size_t j = 0; j < order.size(); ++j) {
    const Eigen::Vector2d& p = pts2d[static_cast<size_t>(order[j])];
    out[j] = Eigen::Vector2d(width - p.x(), p.y());
  }
  return out;
}

}  // namespace ego3dpose::data
