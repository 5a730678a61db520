#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string_view>

#include <nlohmann/json.hpp>

#include <ego3dpose/sim/motion.hpp>

namespace ego3dpose::sim {
namespace {

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw MotionError(path + ": cannot open motion file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool parse_double(std::string_view token, double& out) {
  // from_chars rejects a leading '+', which some exporters write.
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, out);
  return ec == std::errc() && ptr == end;
}

// Whitespace tokenizer that remembers line numbers, for BVH's free-form hierarchy.
class Tokens {
 public:
  Tokens(const std::string& text, std::string source) : text_(text), source_(std::move(source)) {}

  bool next(std::string_view& token) {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) return false;
    const size_t start = pos_;
    while (pos_ < text_.size() && !std::isspace(static_cast<unsigned char>(text_[pos_])))
      ++pos_;
    token = std::string_view(text_).substr(start, pos_ - start);
    token_line_ = line_;
    return true;
  }
  std::string_view expect_any(const char* what) {
    std::string_view token;
    if (!next(token)) fail(std::string("unexpected end of file, expected ") + what);
    return token;
  }
  void expect(std::string_view word) {
    std::string_view token = expect_any(std::string(word).c_str());
    if (token != word) {
      fail("expected '" + std::string(word) + "', found '" + std::string(token) + "'");
    }
  }
  double number(const char* what) {
    std::string_view token = expect_any(what);
    double value = 0.0;
    if (!parse_double(token, value)) {
      fail(std::string("expected a number for ") + what + ", found '" + std::string(token) + "'");
    }
    return value;
  }
  [[noreturn]] void fail(const std::string& message) const {
    throw MotionError(source_ + ":" + std::to_string(token_line_) + ": " + message);
  }
  // Moves to the start of the next line (the MOTION data is line-oriented).
  void skip_to_next_line() {
    while (pos_ < text_.size() && text_[pos_] != '\n')
      ++pos_;
    if (pos_ < text_.size()) {
      ++pos_;
      ++line_;
    }
  }
  bool next_line(std::string_view& line, int& line_number) {
    if (pos_ >= text_.size()) return false;
    const size_t start = pos_;
    while (pos_ < text_.size() && text_[pos_] != '\n')
      ++pos_;
    line = std::string_view(text_).substr(start, pos_ - start);
    line_number = line_;
    if (pos_ < text_.size()) {
      ++pos_;
      ++line_;
    }
    return true;
  }
  const std::string& source() const { return source_; }

 private:
  const std::string& text_;
  std::string source_;
  size_t pos_ = 0;
  int line_ = 1;
  int token_line_ = 1;
};

enum class Channel { kXpos, kYpos, kZpos, kXrot, kYrot, kZrot };

struct BvhJoint {
  std::vector<Channel> channels;
};

Channel parse_channel(Tokens& tokens) {
  std::string_view token = tokens.expect_any("a channel name");
  std::string lower(token);
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (lower == "xposition") return Channel::kXpos;
  if (lower == "yposition") return Channel::kYpos;
  if (lower == "zposition") return Channel::kZpos;
  if (lower == "xrotation") return Channel::kXrot;
  if (lower == "yrotation") return Channel::kYrot;
  if (lower == "zrotation") return Channel::kZrot;
  tokens.fail("unknown channel '" + std::string(token) + "'");
}

void parse_joint_body(Tokens& tokens, int index, SourceMotion& motion, std::vector<BvhJoint>& bvh) {
  tokens.expect("{");
  bool has_offset = false;
  while (true) {
    std::string_view token = tokens.expect_any("OFFSET, CHANNELS, JOINT, End or }");
    if (token == "}") break;
    if (token == "OFFSET") {
      Eigen::Vector3d offset;
      for (int k = 0; k < 3; ++k)
        offset[k] = tokens.number("OFFSET");
      motion.joints[static_cast<size_t>(index)].offset = offset;
      has_offset = true;
    } else if (token == "CHANNELS") {
      const double count = tokens.number("the CHANNELS count");
      if (count < 0 || count > 6 || count != std::floor(count)) {
        tokens.fail("CHANNELS count must be an integer 0..6");
      }
      auto& channels = bvh[static_cast<size_t>(index)].channels;
      channels.clear();
      for (int k = 0; k < static_cast<int>(count); ++k)
        channels.push_back(parse_channel(tokens));
    } else if (token == "JOINT") {
      std::string name(tokens.expect_any("a joint name"));
      motion.joints.push_back(SourceJoint{name, index, Eigen::Vector3d::Zero()});
      bvh.emplace_back();
      parse_joint_body(tokens, static_cast<int>(motion.joints.size()) - 1, motion, bvh);
    } else if (token == "End") {
      tokens.expect("Site");
      motion.joints.push_back(SourceJoint{motion.joints[static_cast<size_t>(index)].name + "_End",
                                          index, Eigen::Vector3d::Zero()});
      bvh.emplace_back();
      parse_joint_body(tokens, static_cast<int>(motion.joints.size()) - 1, motion, bvh);
    } else {
      tokens.fail("unexpected '" + std::string(token) + "' in joint '" +
                  motion.joints[static_cast<size_t>(index)].name + "'");
    }
  }
  if (!has_offset) {
    tokens.fail("joint '" + motion.joints[static_cast<size_t>(index)].name + "' has no OFFSET");
  }
}

Eigen::Quaterniond axis_rotation(Channel channel, double degrees) {
  const double radians = degrees * M_PI / 180.0;
  switch (channel) {
    case Channel::kXrot:
      return Eigen::Quaterniond(Eigen::AngleAxisd(radians, Eigen::Vector3d::UnitX()));
    case Channel::kYrot:
      return Eigen::Quaterniond(Eigen::AngleAxisd(radians, Eigen::Vector3d::UnitY()));
    case Channel::kZrot:
      return Eigen::Quaterniond(Eigen::AngleAxisd(radians, Eigen::Vector3d::UnitZ()));
    default:
      return Eigen::Quaterniond::Identity();
  }
}

// Samples a clip at arbitrary (increasing) source times.
SourceMotion resample_timed(const SourceMotion& motion, const std::vector<double>& frame_times,
                            double out_dt) {
  SourceMotion out;
  out.source = motion.source;
  out.joints = motion.joints;
  out.frame_time_s = out_dt;
  const size_t n = motion.num_frames();
  if (n == 0) return out;
  const double duration = frame_times.back();
  const size_t out_frames = static_cast<size_t>(std::floor(duration / out_dt + 1e-9)) + 1;
  out.rotations.reserve(out_frames);
  out.translations.reserve(out_frames);
  size_t k = 0;
  for (size_t f = 0; f < out_frames; ++f) {
    const double t = std::min(static_cast<double>(f) * out_dt, duration);
    while (k + 1 < n - 1 && frame_times[k + 1] <= t)
      ++k;
    const size_t k1 = std::min(k + 1, n - 1);
    const double span = frame_times[k1] - frame_times[k];
    const double a = span > 1e-12 ? std::clamp((t - frame_times[k]) / span, 0.0, 1.0) : 0.0;
    std::vector<Eigen::Quaterniond> rotations(motion.joints.size());
    std::vector<Eigen::Vector3d> translations(motion.joints.size());
    for (size_t j = 0; j < motion.joints.size(); ++j) {
      rotations[j] = motion.rotations[k][j].slerp(a, motion.rotations[k1][j]);
      translations[j] = (1.0 - a) * motion.translations[k][j] + a * motion.translations[k1][j];
    }
    out.rotations.push_back(std::move(rotations));
    out.translations.push_back(std::move(translations));
  }
  return out;
}

}  // namespace

int SourceMotion::find_joint(const std::string& name) const {
  for (size_t j = 0; j < joints.size(); ++j) {
    if (joints[j].name == name) return static_cast<int>(j);
  }
  return -1;
}

std::vector<Eigen::Isometry3d> SourceMotion::global_transforms(size_t frame) const {
  std::vector<Eigen::Isometry3d> out(joints.size());
  const auto& rotation = rotations.at(frame);
  const auto& translation = translations.at(frame);
  for (size_t j = 0; j < joints.size(); ++j) {
    Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
    local.linear() = rotation[j].toRotationMatrix();
    local.translation() = joints[j].offset + translation[j];
    const int parent = joints[j].parent;
    out[j] = parent < 0 ? local : out[static_cast<size_t>(parent)] * local;
  }
  return out;
}

SourceMotion parse_bvh(const std::string& text, const std::string& source_name) {
  Tokens tokens(text, source_name);
  SourceMotion motion;
  motion.source = source_name;
  std::vector<BvhJoint> bvh;
  tokens.expect("HIERARCHY");
  tokens.expect("ROOT");
  motion.joints.push_back(
      SourceJoint{std::string(tokens.expect_any("the root name")), -1, Eigen::Vector3d::Zero()});
  bvh.emplace_back();
  parse_joint_body(tokens, 0, motion, bvh);
  tokens.expect("MOTION");
  tokens.expect("Frames:");
  const double frames = tokens.number("Frames");
  if (frames < 0 || frames != std::floor(frames)) tokens.fail("Frames must be a whole number");
  // Every frame needs a line of its own: a count beyond the file's size is a lie, and must not
  // reach a cast or a reserve().
  if (frames > static_cast<double>(text.size())) {
    tokens.fail("Frames says " + std::to_string(frames) + " but the file is only " +
                std::to_string(text.size()) + " bytes long");
  }
  tokens.expect("Frame");
  tokens.expect("Time:");
  motion.frame_time_s = tokens.number("Frame Time");
  if (!(motion.frame_time_s > 0.0)) tokens.fail("Frame Time must be positive");
  tokens.skip_to_next_line();

  size_t channel_count = 0;
  for (const auto& j : bvh)
    channel_count += j.channels.size();
  const size_t frame_count = static_cast<size_t>(frames);
  motion.rotations.reserve(frame_count);
  motion.translations.reserve(frame_count);
  std::vector<double> values;
  values.reserve(channel_count);
  std::string_view line;
  int line_number = 0;
  while (motion.rotations.size() < frame_count) {
    if (!tokens.next_line(line, line_number)) {
      throw MotionError(source_name + ": header says " + std::to_string(frame_count) +
                        " frames but the file ends after " +
                        std::to_string(motion.rotations.size()));
    }
    values.clear();
    size_t p = 0;
    while (p < line.size()) {
      while (p < line.size() && std::isspace(static_cast<unsigned char>(line[p])))
        ++p;
      if (p >= line.size()) break;
      const size_t start = p;
      while (p < line.size() && !std::isspace(static_cast<unsigned char>(line[p])))
        ++p;
      double value = 0.0;
      std::string_view token = line.substr(start, p - start);
      if (!parse_double(token, value) || !std::isfinite(value)) {
        throw MotionError(source_name + ":" + std::to_string(line_number) + ": frame " +
                          std::to_string(motion.rotations.size()) + ": '" + std::string(token) +
                          "' is not a number");
      }
      values.push_back(value);
    }
    if (values.empty()) continue;  // blank line
    if (values.size() != channel_count) {
      throw MotionError(source_name + ":" + std::to_string(line_number) + ": frame " +
                        std::to_string(motion.rotations.size()) + " has " +
                        std::to_string(values.size()) + " values, the hierarchy has " +
                        std::to_string(channel_count) + " channels");
    }
    std::vector<Eigen::Quaterniond> rotations(bvh.size(), Eigen::Quaterniond::Identity());
    std::vector<Eigen::Vector3d> translations(bvh.size(), Eigen::Vector3d::Zero());
    size_t v = 0;
    for (size_t j = 0; j < bvh.size(); ++j) {
      Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
      for (Channel channel : bvh[j].channels) {
        const double value = values[v++];
        switch (channel) {
          case Channel::kXpos:
            translations[j].x() = value;
            break;
          case Channel::kYpos:
            translations[j].y() = value;
            break;
          case Channel::kZpos:
            translations[j].z() = value;
            break;
          default:
            q = q * axis_rotation(channel, value);
            break;
        }
      }
      rotations[j] = q.normalized();
    }
    motion.rotations.push_back(std::move(rotations));
    motion.translations.push_back(std::move(translations));
  }
  return motion;
}

SourceMotion read_bvh(const std::string& path) {
  return parse_bvh(read_text(path), path);
}

SourceMotion read_deepmimic(const std::string& path, const std::string& character_path) {
  using nlohmann::json;
  const std::string char_path =
      character_path.empty()
          ? (std::filesystem::path(path).parent_path() / "humanoid3d_character.txt").string()
          : character_path;
  json character;
  try {
    character = json::parse(read_text(char_path));
  } catch (const json::exception& e) {
    throw MotionError(char_path + ": not valid JSON: " + e.what());
  }
  SourceMotion motion;
  motion.source = path;
  enum class Kind { kRoot, kSpherical, kRevolute, kFixed };
  std::vector<Kind> kinds;
  try {
    const json& joints = character.at("Skeleton").at("Joints");
    for (size_t j = 0; j < joints.size(); ++j) {
      const json& joint = joints[j];
      SourceJoint sj;
      sj.name = joint.at("Name").get<std::string>();
      sj.parent = joint.at("Parent").get<int>();
      sj.offset = {joint.at("AttachX").get<double>(), joint.at("AttachY").get<double>(),
                   joint.at("AttachZ").get<double>()};
      if (sj.parent >= static_cast<int>(j) || (sj.parent < 0 && j != 0)) {
        throw MotionError(char_path + ": joint '" + sj.name + "' has parent " +
                          std::to_string(sj.parent) + "; parents must come first");
      }
      const std::string type = joint.at("Type").get<std::string>();
      if (j == 0) {
        kinds.push_back(Kind::kRoot);
      } else if (type == "spherical") {
        kinds.push_back(Kind::kSpherical);
      } else if (type == "revolute") {
        kinds.push_back(Kind::kRevolute);
      } else if (type == "fixed") {
        kinds.push_back(Kind::kFixed);
      } else {
        throw MotionError(char_path + ": joint '" + sj.name + "' has unknown type '" + type + "'");
      }
      motion.joints.push_back(sj);
    }
  } catch (const json::exception& e) {
    throw MotionError(char_path + ": bad character definition: " + e.what());
  }
  size_t expected = 1;  // dt
  for (Kind k : kinds) {
    expected += k == Kind::kRoot ? 7 : k == Kind::kSpherical ? 4 : k == Kind::kRevolute ? 1 : 0;
  }

  json doc;
  try {
    doc = json::parse(read_text(path));
  } catch (const json::exception& e) {
    throw MotionError(path + ": not valid JSON: " + e.what());
  }
  if (!doc.is_object() || !doc.contains("Frames") || !doc["Frames"].is_array()) {
    throw MotionError(path + ": missing the \"Frames\" array");
  }
  const json& frames = doc["Frames"];
  std::vector<double> times;
  double t = 0.0;
  for (size_t f = 0; f < frames.size(); ++f) {
    const json& frame = frames[f];
    if (!frame.is_array() || frame.size() != expected) {
      throw MotionError(path + ": frame " + std::to_string(f) + " has " +
                        std::to_string(frame.is_array() ? frame.size() : 0) +
                        " numbers, the character needs " + std::to_string(expected));
    }
    std::vector<double> v(expected);
    for (size_t i = 0; i < expected; ++i) {
      if (!frame[i].is_number()) {
        throw MotionError(path + ": frame " + std::to_string(f) + " value " + std::to_string(i) +
                          " is not a number");
      }
      v[i] = frame[i].get<double>();
    }
    std::vector<Eigen::Quaterniond> rotations(kinds.size(), Eigen::Quaterniond::Identity());
    std::vector<Eigen::Vector3d> translations(kinds.size(), Eigen::Vector3d::Zero());
    size_t i = 1;
    auto quat = [&](size_t at) {
      Eigen::Quaterniond q(v[at], v[at + 1], v[at + 2], v[at + 3]);
      if (q.norm() < 1e-6) {
        throw MotionError(path + ": frame " + std::to_string(f) + " has a zero quaternion");
      }
      return q.normalized();
    };
    for (size_t j = 0; j < kinds.size(); ++j) {
      switch (kinds[j]) {
        case Kind::kRoot:
          translations[j] = {v[i], v[i + 1], v[i + 2]};
          rotations[j] = quat(i + 3);
          i += 7;
          break;
        case Kind::kSpherical:
          rotations[j] = quat(i);
          i += 4;
          break;
        case Kind::kRevolute:
          rotations[j] = Eigen::AngleAxisd(v[i], Eigen::Vector3d::UnitZ());
          i += 1;
          break;
        case Kind::kFixed:
          break;
      }
    }
    motion.rotations.push_back(std::move(rotations));
    motion.translations.push_back(std::move(translations));
    times.push_back(t);
    t += v[0];
  }
  if (motion.rotations.empty()) throw MotionError(path + ": no frames");
  const double dt = frames[0][0].get<double>();
  if (!(dt > 0.0)) throw MotionError(path + ": frame 0 has a non-positive duration");
  motion.frame_time_s = dt;
  bool uniform = true;
  for (size_t f = 0; f + 1 < times.size(); ++f) {
    if (std::abs(times[f + 1] - times[f] - dt) > 1e-6) uniform = false;
  }
  if (uniform) return motion;
  for (size_t f = 1; f < times.size(); ++f) {
    if (times[f] < times[f - 1]) throw MotionError(path + ": negative frame duration");
  }
  return resample_timed(motion, times, dt);
}

SourceMotion resample(const SourceMotion& motion, double fps, double speed) {
  if (!(fps > 0.0) || !(speed > 0.0)) {
    throw std::invalid_argument("resample: fps and speed must be positive");
  }
  std::vector<double> times(motion.num_frames());
  for (size_t f = 0; f < times.size(); ++f) {
    times[f] = static_cast<double>(f) * motion.frame_time_s / speed;
  }
  return resample_timed(motion, times, 1.0 / fps);
}

SourceMotion keep_joints(const SourceMotion& motion, const std::vector<std::string>& names) {
  std::vector<bool> keep(motion.joints.size(), false);
  for (const auto& name : names) {
    for (int j = motion.find_joint(name); j >= 0 && !keep[static_cast<size_t>(j)];
         j = motion.joints[static_cast<size_t>(j)].parent) {
      keep[static_cast<size_t>(j)] = true;
    }
  }
  std::vector<int> new_index(motion.joints.size(), -1);
  SourceMotion out;
  out.source = motion.source;
  out.frame_time_s = motion.frame_time_s;
  std::vector<size_t> kept;
  for (size_t j = 0; j < motion.joints.size(); ++j) {
    if (!keep[j]) continue;
    SourceJoint joint = motion.joints[j];
    joint.parent = joint.parent < 0 ? -1 : new_index[static_cast<size_t>(joint.parent)];
    new_index[j] = static_cast<int>(out.joints.size());
    out.joints.push_back(joint);
    kept.push_back(j);
  }
  out.rotations.resize(motion.num_frames());
  out.translations.resize(motion.num_frames());
  for (size_t f = 0; f < motion.num_frames(); ++f) {
    for (size_t j : kept) {
      out.rotations[f].push_back(motion.rotations[f][j]);
      out.translations[f].push_back(motion.translations[f][j]);
    }
  }
  return out;
}

SourceMotion slice(const SourceMotion& motion, size_t begin, size_t end) {
  end = std::min(end, motion.num_frames());
  begin = std::min(begin, end);
  SourceMotion out;
  out.source = motion.source;
  out.joints = motion.joints;
  out.frame_time_s = motion.frame_time_s;
  out.rotations.assign(motion.rotations.begin() + static_cast<std::ptrdiff_t>(begin),
                       motion.rotations.begin() + static_cast<std::ptrdiff_t>(end));
  out.translations.assign(motion.translations.begin() + static_cast<std::ptrdiff_t>(begin),
                          motion.translations.begin() + static_cast<std::ptrdiff_t>(end));
  return out;
}

}  // namespace ego3dpose::sim
