#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <ego3dpose/data/egocap.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

namespace ego3dpose::data {
namespace {

std::string at_line(const std::string& path, int line) {
  return path + ":" + std::to_string(line) + ": ";
}

std::vector<std::string> tokens_of(const std::string& line) {
  std::istringstream ss(line);
  std::vector<std::string> out;
  std::string token;
  while (ss >> token)
    out.push_back(token);
  return out;
}

// Locale-independent and strict: the whole token, no leading '+', no hex.
bool parse_double(const std::string& token, double& value) {
  const char* end = token.data() + token.size();
  const auto result = std::from_chars(token.data(), end, value);
  return result.ec == std::errc() && result.ptr == end;
}

bool parse_int(const std::string& token, int& value) {
  const char* end = token.data() + token.size();
  const auto result = std::from_chars(token.data(), end, value);
  return result.ec == std::errc() && result.ptr == end;
}

// The number after `key` in `name` (e.g. "cam" in "S7_v003_cam1_frame-22"), where `key` is
// followed by one of `separators` (empty: directly) and then digits; false when there is none.
bool number_after(const std::string& name, const std::string& key, const std::string& separators,
                  int& value) {
  for (size_t at = name.find(key); at != std::string::npos; at = name.find(key, at + 1)) {
    size_t begin = at + key.size();
    if (!separators.empty()) {
      if (begin >= name.size() || separators.find(name[begin]) == std::string::npos) continue;
      ++begin;
    }
    size_t end = begin;
    while (end < name.size() && std::isdigit(static_cast<unsigned char>(name[end])))
      ++end;
    if (end > begin && parse_int(name.substr(begin, end - begin), value)) return true;
  }
  return false;
}

}  // namespace

std::vector<EgoCapPose> read_egocap_mddd(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw DatasetError(path + ": cannot open");
  std::vector<EgoCapPose> out;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::vector<std::string> tokens = tokens_of(line);
    if (tokens.empty() || tokens[0][0] == '#') continue;
    double leading = 0.0;
    // A header (a title, "Skeletool ...", a count) before the first pose.
    if (out.empty() && (!parse_double(tokens[0], leading) || tokens.size() == 1)) continue;
    std::vector<double> values;
    for (const std::string& token : tokens) {
      double v = 0.0;
      if (!parse_double(token, v) || !std::isfinite(v)) {
        throw DatasetError(at_line(path, number) + "'" + token + "' is not a number");
      }
      values.push_back(v);
    }
    if (values.size() != 1 + kEgoCapJoints * 3) {
      throw DatasetError(at_line(path, number) + std::to_string(values.size()) +
                         " numbers, expected a frame index and 54 coordinates");
    }
    EgoCapPose pose;
    if (!(std::abs(values[0]) < 1e9) || values[0] != std::floor(values[0])) {
      throw DatasetError(at_line(path, number) + "frame index is not a whole number");
    }
    pose.frame = static_cast<int>(values[0]);
    for (int j = 0; j < kEgoCapJoints; ++j) {
      const auto k = static_cast<size_t>(1 + 3 * j);
      pose.joints_m.emplace_back(0.001 * values[k], 0.001 * values[k + 1], 0.001 * values[k + 2]);
    }
    out.push_back(std::move(pose));
  }
  return out;
}

std::vector<EgoCap2DAnnotation> read_egocap_2d(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw DatasetError(path + ": cannot open");
  // What the next non-blank line must be.
  enum class Expect { kHeader, kImage, kDimension, kCount, kJoint };
  Expect expect = Expect::kHeader;
  size_t dimensions_read = 0;
  EgoCap2DAnnotation current;
  std::vector<EgoCap2DAnnotation> out;
  std::map<std::array<int, 3>, int> seen;  // (subject, camera, frame) → line of its '#'
  auto unfinished = [&]() {
    const std::string frame = "the frame of line " + std::to_string(current.line);
    switch (expect) {
      case Expect::kImage:
        return frame + " has no image line";
      case Expect::kDimension:
        return frame + " has " + std::to_string(dimensions_read) + " of 3 dimension lines";
      case Expect::kCount:
        return frame + " has no joint count line";
      case Expect::kJoint:
        return frame + " has " + std::to_string(current.joints_px.size()) + " of " +
               std::to_string(kEgoCapJoints) + " joint lines";
      case Expect::kHeader:
        break;
    }
    return frame + " is complete";
  };
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::vector<std::string> tokens = tokens_of(line);
    if (tokens.empty()) continue;
    const std::string where = at_line(path, number);
    if (tokens[0][0] == '#') {
      if (expect != Expect::kHeader)
        throw DatasetError(where + "a new frame starts, but " + unfinished());
      current = EgoCap2DAnnotation{};
      current.line = number;
      // "# 4586", "#4586" or a bare "#".
      std::vector<std::string> rest = tokens;
      rest[0].erase(0, 1);
      if (rest[0].empty()) rest.erase(rest.begin());
      if (rest.size() > 1 || (rest.size() == 1 && !parse_int(rest[0], current.example))) {
        throw DatasetError(where + "a frame header is '#' and an example number, found '" + line +
                           "'");
      }
      expect = Expect::kImage;
      continue;
    }
    switch (expect) {
      case Expect::kHeader:
        throw DatasetError(where + "expected '#' starting a frame (a frame has exactly " +
                           std::to_string(kEgoCapJoints) + " joint lines), found '" + line + "'");
      case Expect::kImage: {
        double ignored = 0.0;
        if (tokens.size() != 1 || parse_double(tokens[0], ignored)) {
          throw DatasetError(where + "expected the image path of the frame of line " +
                             std::to_string(current.line) + ", found '" + line + "'");
        }
        current.image = tokens[0];
        const std::string name = std::filesystem::path(current.image).filename().string();
        if (!number_after(name, "cam", "", current.camera) ||
            !number_after(name, "frame", "-_", current.frame)) {
          throw DatasetError(where + "cannot tell the camera and frame from the image name '" +
                             name + "' (expected ..._cam<k>_frame-<n>.jpg)");
        }
        int subject = 0;
        size_t digits = 1;
        while (digits < name.size() && std::isdigit(static_cast<unsigned char>(name[digits])))
          ++digits;
        if (name[0] == 'S' && digits > 1 && digits < name.size() && name[digits] == '_' &&
            parse_int(name.substr(1, digits - 1), subject)) {
          current.subject = subject;
        }
        expect = Expect::kDimension;
        dimensions_read = 0;
        break;
      }
      case Expect::kDimension: {
        static const char* kNames[] = {"channels", "height", "width"};
        int value = 0;
        if (tokens.size() != 1 || !parse_int(tokens[0], value) || value < 1 || value > (1 << 16)) {
          throw DatasetError(where + "expected the image " + kNames[dimensions_read] +
                             " (a positive whole number), found '" + line + "'");
        }
        current.dimensions[dimensions_read++] = value;
        if (dimensions_read == current.dimensions.size()) expect = Expect::kCount;
        break;
      }
      case Expect::kCount: {
        int count = 0;
        if (tokens.size() != 1 || !parse_int(tokens[0], count)) {
          throw DatasetError(where + "expected the joint count, found '" + line + "'");
        }
        if (count != kEgoCapJoints) {
          throw DatasetError(where + "the frame has " + std::to_string(count) +
                             " joints; EgoCap has " + std::to_string(kEgoCapJoints));
        }
        expect = Expect::kJoint;
        break;
      }
      case Expect::kJoint: {
        if (tokens.size() != 3) {
          throw DatasetError(where + std::to_string(tokens.size()) +
                             " numbers on a joint line, expected 3 (n0 n1 n2)");
        }
        double n[3];
        for (size_t k = 0; k < 3; ++k) {
          if (!parse_double(tokens[k], n[k]) || !std::isfinite(n[k])) {
            throw DatasetError(where + "'" + tokens[k] + "' is not a finite number");
          }
        }
        current.joints_px.emplace_back(kEgoCap2DScale * n[1], kEgoCap2DScale * n[2]);
        if (current.joints_px.size() == static_cast<size_t>(kEgoCapJoints)) {
          const std::array<int, 3> key{current.subject, current.camera, current.frame};
          const auto [it, inserted] = seen.emplace(key, current.line);
          if (!inserted) {
            throw DatasetError(at_line(path, current.line) + "'" + current.image +
                               "' repeats subject " + std::to_string(current.subject) +
                               ", camera " + std::to_string(current.camera) + ", frame " +
                               std::to_string(current.frame) + " of line " +
                               std::to_string(it->second));
          }
          out.push_back(std::move(current));
          current = EgoCap2DAnnotation{};
          expect = Expect::kHeader;
        }
        break;
      }
    }
  }
  if (expect != Expect::kHeader) {
    throw DatasetError(at_line(path, number) + "the file ends, but " + unfinished());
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
