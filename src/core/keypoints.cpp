#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string_view>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <ego3dpose/core/atomic_file.hpp>
#include <ego3dpose/core/keypoints.hpp>

namespace ego3dpose {

namespace {

constexpr const char* kMagic = "ego3dpose-keypoints 1";

struct Layout {
  size_t heatmaps = 0, joints = 0, limbs = 0;
  size_t floats() const { return 2 * heatmaps * 2 * 2 + 2 * heatmaps * 2 + joints * 3 + limbs * 3; }
};

Layout layout_of(const KeypointSample& s) {
  return {s.confidence[0].size(), s.pose_local_m.size() / 3, s.limb_directions.size() / 3};
}

bool consistent(const KeypointSample& s, const Layout& l) {
  for (size_t v = 0; v < 2; ++v) {
    if (s.uv[v].size() != 2 * l.heatmaps || s.confidence[v].size() != l.heatmaps ||
        s.gt_uv[v].size() != 2 * l.heatmaps || s.gt_state[v].size() != l.heatmaps) {
      return false;
    }
  }
  return s.pose_local_m.size() == 3 * l.joints && s.limb_directions.size() == 3 * l.limbs;
}

}  // namespace

void write_keypoint_file(const std::string& path, const std::vector<KeypointSample>& samples,
                         int image_size, bool mirror_averaged) {
  const Layout l = samples.empty() ? Layout{} : layout_of(samples.front());
  nlohmann::json header = {{"image_size", image_size}, {"heatmaps", l.heatmaps},
                           {"joints", l.joints},       {"limbs", l.limbs},
                           {"count", samples.size()},  {"mirror_averaged", mirror_averaged}};
  // "down" is stored for every sample when any has it (NaN where one does not); files written
  // before it existed have no such key.
  const bool with_down = std::any_of(samples.begin(), samples.end(),
                                     [](const KeypointSample& s) { return !s.down_left.empty(); });
  header["down_left"] = with_down;
  std::vector<float> data;
  data.reserve(samples.size() * (l.floats() + (with_down ? 3 : 0)));
  for (size_t i = 0; i < samples.size(); ++i) {
    const KeypointSample& s = samples[i];
    if (!consistent(s, l)) {
      throw std::invalid_argument(path + ": sample " + std::to_string(i) + " ('" + s.id +
                                  "') has other sizes than the first sample");
    }
    header["ids"].push_back(s.id);
    header["categories"].push_back(s.category);
    for (size_t v = 0; v < 2; ++v) {
      data.insert(data.end(), s.uv[v].begin(), s.uv[v].end());
      data.insert(data.end(), s.confidence[v].begin(), s.confidence[v].end());
      data.insert(data.end(), s.gt_uv[v].begin(), s.gt_uv[v].end());
      for (JointViewState state : s.gt_state[v])
        data.push_back(static_cast<float>(state));
    }
    data.insert(data.end(), s.pose_local_m.begin(), s.pose_local_m.end());
    data.insert(data.end(), s.limb_directions.begin(), s.limb_directions.end());
    if (!with_down) continue;
    if (s.down_left.empty()) {
      data.insert(data.end(), 3, std::numeric_limits<float>::quiet_NaN());
    } else if (s.down_left.size() == 3) {
      data.insert(data.end(), s.down_left.begin(), s.down_left.end());
    } else {
      throw std::invalid_argument(path + ": sample " + std::to_string(i) + " ('" + s.id +
                                  "') has " + std::to_string(s.down_left.size()) +
                                  " down values, not 3");
    }
  }
  std::string contents = std::string(kMagic) + "\n" + header.dump() + "\n";
  const size_t offset = contents.size();
  contents.resize(offset + data.size() * sizeof(float));
  if (!data.empty()) std::memcpy(&contents[offset], data.data(), data.size() * sizeof(float));
  write_file_atomically(path, contents);
}

KeypointSet read_keypoint_file(const std::string& path, int* image_size, bool* mirror_averaged) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open keypoint file");
  std::string magic, header_line;
  std::getline(in, magic);
  if (magic != kMagic) {
    throw std::runtime_error(path + ": not a keypoint file (first line is not '" +
                             std::string(kMagic) + "')");
  }
  std::getline(in, header_line);
  nlohmann::json header;
  Layout l;
  size_t count = 0;
  bool with_down = false;
  try {
    header = nlohmann::json::parse(header_line);
    l.heatmaps = header.at("heatmaps").get<size_t>();
    l.joints = header.at("joints").get<size_t>();
    l.limbs = header.at("limbs").get<size_t>();
    count = header.at("count").get<size_t>();
    if (image_size != nullptr) *image_size = header.at("image_size").get<int>();
    if (mirror_averaged != nullptr) {
      // Absent in files written before the key existed: those were read without it.
      *mirror_averaged = header.contains("mirror_averaged") &&
                         header.at("mirror_averaged") == nlohmann::json(true);
    }
    with_down = header.contains("down_left") && header.at("down_left") == nlohmann::json(true);
    if (count > 0 &&
        (header.at("ids").size() != count || header.at("categories").size() != count)) {
      throw std::runtime_error("ids/categories do not match count");
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": bad keypoint file header: " + e.what());
  }
  const size_t per_sample = l.floats() + (with_down ? 3 : 0);
  std::vector<float> data(count * per_sample);
  in.read(reinterpret_cast<char*>(data.data()),
          static_cast<std::streamsize>(data.size() * sizeof(float)));
  if (static_cast<size_t>(in.gcount()) != data.size() * sizeof(float)) {
    throw std::runtime_error(path + ": truncated keypoint file (" + std::to_string(count) +
                             " samples announced)");
  }
  std::vector<KeypointSample> samples(count);
  const float* p = data.data();
  auto take = [&p](std::vector<float>& out, size_t n) {
    out.assign(p, p + n);
    p += n;
  };
  for (size_t i = 0; i < count; ++i) {
    KeypointSample& s = samples[i];
    s.id = header["ids"][i].get<std::string>();
    s.category = header["categories"][i].get<std::string>();
    for (size_t v = 0; v < 2; ++v) {
      take(s.uv[v], 2 * l.heatmaps);
      take(s.confidence[v], l.heatmaps);
      take(s.gt_uv[v], 2 * l.heatmaps);
      s.gt_state[v].resize(l.heatmaps);
      for (size_t k = 0; k < l.heatmaps; ++k) {
        const float state = *p++;
        if (!(state >= 0.0F && state <= 2.0F)) {
          throw std::runtime_error(path + ": sample '" + s.id + "' has an invalid joint state");
        }
        s.gt_state[v][k] = static_cast<JointViewState>(static_cast<int>(state));
      }
    }
    take(s.pose_local_m, 3 * l.joints);
    take(s.limb_directions, 3 * l.limbs);
    if (!with_down) continue;
    take(s.down_left, 3);
    if (std::isnan(s.down_left[0])) {
      s.down_left.clear();
    } else if (!(std::abs(Eigen::Map<const Eigen::Vector3f>(s.down_left.data()).norm() - 1.0F) <
                 1e-3F)) {
      throw std::runtime_error(path + ": sample '" + s.id + "' has a down vector that is not unit");
    }
  }
  return KeypointSet(std::move(samples));
}

namespace {

// Splits "…/frame_N" into its sequence ("…") and N; false for another form.
bool split_frame_id(const std::string& id, std::string_view& sequence, long& frame) {
  static constexpr std::string_view kTag = "/frame_";
  const size_t at = id.rfind(kTag);
  if (at == std::string::npos || at + kTag.size() >= id.size()) return false;
  const char* first = id.data() + at + kTag.size();
  const char* last = id.data() + id.size();
  const auto [end, error] = std::from_chars(first, last, frame);
  if (error != std::errc() || end != last) return false;
  sequence = std::string_view(id).substr(0, at);
  return true;
}

}  // namespace

bool is_next_frame(const std::string& earlier, const std::string& later) {
  std::string_view a, b;
  long fa = 0, fb = 0;
  return split_frame_id(earlier, a, fa) && split_frame_id(later, b, fb) && a == b && fb == fa + 1;
}

std::vector<size_t> history_windows(const KeypointSource& source, int history) {
  if (history < 0) throw std::invalid_argument("history_windows: history must not be negative");
  const auto window = static_cast<size_t>(history) + 1;
  std::vector<size_t> out;
  out.reserve(source.size() * window);
  for (size_t i = 0; i < source.size(); ++i) {
    size_t j = i;
    out.push_back(i);
    for (size_t k = 1; k < window; ++k) {
      if (j > 0 && is_next_frame(source.at(j - 1).id, source.at(j).id)) --j;
      out.push_back(j);
    }
  }
  return out;
}

KeypointErrorModel KeypointErrorModel::fit(const KeypointSource& measured, int image_size,
                                           int neighbours) {
  if (measured.size() == 0) throw std::invalid_argument("keypoint error model: no samples");
  if (neighbours < 0) {
    throw std::invalid_argument("keypoint error model: neighbours must not be negative");
  }
  KeypointErrorModel m;
  m.image_size_ = image_size;
  m.neighbours_ = neighbours;
  const size_t nh = measured.at(0).confidence[0].size();
  if (neighbours > 0) {
    m.pose_dims_ = measured.at(0).pose_local_m.size();
    if (m.pose_dims_ == 0) {
      throw std::invalid_argument(
          "keypoint error model: choosing frames by pose needs the measured samples' 3D poses");
    }
    m.poses_.reserve(m.pose_dims_ * measured.size());
  }
  m.pools_.resize(nh);
  m.pair_pools_.resize(nh);
  for (size_t i = 0; i < measured.size(); ++i) {
    const KeypointSample& s = measured.at(i);
    std::array<std::vector<Entry>, 2> entries;
    std::array<std::vector<bool>, 2> usable;
    for (size_t v = 0; v < 2; ++v) {
      if (s.confidence[v].size() != nh || s.uv[v].size() != 2 * nh || s.gt_uv[v].size() != 2 * nh ||
          s.gt_state[v].size() != nh) {
        throw std::invalid_argument("keypoint error model: sample '" + s.id +
                                    "' has other joint counts than the first");
      }
      for (size_t k = 0; k < nh; ++k) {
        const JointViewState state = s.gt_state[v][k];
        Entry e;
        e.confidence = s.confidence[v][k];
        e.du = s.uv[v][2 * k];
        e.dv = s.uv[v][2 * k + 1];
        if (state != JointViewState::kOutOfView) {
          e.du -= s.gt_uv[v][2 * k];
          e.dv -= s.gt_uv[v][2 * k + 1];
        }
        const bool ok = std::isfinite(e.du) && std::isfinite(e.dv) && std::isfinite(e.confidence);
        if (ok) m.pools_[k][static_cast<size_t>(state)].push_back(e);
        entries[v].push_back(e);
        usable[v].push_back(ok);
      }
    }
    Frame frame;
    for (size_t k = 0; k < nh; ++k) {
      frame.entries.push_back({entries[0][k], entries[1][k]});
      frame.pair.push_back(255);
      if (!usable[0][k] || !usable[1][k]) continue;
      const size_t pair =
          3 * static_cast<size_t>(s.gt_state[0][k]) + static_cast<size_t>(s.gt_state[1][k]);
      m.pair_pools_[k][pair].push_back({entries[0][k], entries[1][k]});
      frame.pair.back() = static_cast<uint8_t>(pair);
    }
    m.frames_.push_back(std::move(frame));
    m.previous_.push_back(i > 0 && is_next_frame(measured.at(i - 1).id, s.id) ? i - 1 : i);
    if (neighbours > 0) {
      if (s.pose_local_m.size() != m.pose_dims_) {
        throw std::invalid_argument("keypoint error model: sample '" + s.id + "' has " +
                                    std::to_string(s.pose_local_m.size()) +
                                    " pose values, the first " + std::to_string(m.pose_dims_));
      }
      float norm = 0.0F;
      for (float x : s.pose_local_m)
        norm += x * x;
      m.poses_.insert(m.poses_.end(), s.pose_local_m.begin(), s.pose_local_m.end());
      m.pose_norms_.push_back(norm);
    }
  }
  // A (joint, state) pool may be empty on a small split (a joint never out of view, say): borrow
  // the other in-view state's pool for in-view states, else the same state of all joints.
  std::array<std::vector<Entry>, 3> all;
  for (const auto& joint : m.pools_) {
    for (size_t st = 0; st < 3; ++st)
      all[st].insert(all[st].end(), joint[st].begin(), joint[st].end());
  }
  if (all[1].empty() && all[2].empty()) {
    throw std::invalid_argument("keypoint error model: no measured joint in view");
  }
  for (auto& joint : m.pools_) {
    for (size_t st = 0; st < 3; ++st) {
      if (!joint[st].empty()) continue;
      const size_t other = st == 1 ? 2 : 1;
      if (st == 0) {
        joint[st] = all[0];  // may stay empty: simulate() then refuses out-of-view joints
      } else if (!joint[other].empty()) {
        joint[st] = joint[other];
      } else {
        joint[st] = !all[st].empty() ? all[st] : all[other];
      }
    }
  }
  return m;
}

void KeypointErrorModel::draw(size_t joint, JointViewState state, std::mt19937_64& rng,
                              Entry& out) const {
  const auto& pool = pools_[joint][static_cast<size_t>(state)];
  if (pool.empty()) {
    throw std::invalid_argument(
        "keypoint error model: a joint is out of view, and none was measured out of view");
  }
  out = pool[static_cast<size_t>(rng() % pool.size())];
}

void KeypointErrorModel::simulate(KeypointSample& sample, std::mt19937_64& rng) const {
  simulate_from(frames_[choose_frames({&sample}, rng).front()], sample, rng);
}

void KeypointErrorModel::simulate(std::vector<KeypointSample>& samples,
                                  std::mt19937_64& rng) const {
  simulate_windows(samples, 1, rng);
}

void KeypointErrorModel::simulate_windows(std::vector<KeypointSample>& samples, size_t window,
                                          std::mt19937_64& rng) const {
  if (window == 0 || samples.size() % window != 0) {
    throw std::invalid_argument("keypoint error model: " + std::to_string(samples.size()) +
                                " samples are not whole windows of " + std::to_string(window));
  }
  std::vector<const KeypointSample*> current;
  for (size_t i = 0; i < samples.size(); i += window)
    current.push_back(&samples[i]);
  const std::vector<size_t> chosen = choose_frames(current, rng);
  for (size_t w = 0; w < chosen.size(); ++w) {
    size_t m = chosen[w];
    for (size_t k = 0; k < window; ++k) {
      simulate_from(frames_[m], samples[w * window + k], rng);
      m = previous_[m];
    }
  }
}

std::vector<size_t> KeypointErrorModel::choose_frames(
    const std::vector<const KeypointSample*>& samples, std::mt19937_64& rng) const {
  std::vector<size_t> chosen;
  chosen.reserve(samples.size());
  if (neighbours_ == 0) {
    for (size_t i = 0; i < samples.size(); ++i)
      chosen.push_back(static_cast<size_t>(rng() % frames_.size()));
    return chosen;
  }
  const auto dims = static_cast<Eigen::Index>(pose_dims_);
  const auto frames = static_cast<Eigen::Index>(frames_.size());
  const auto n = static_cast<Eigen::Index>(samples.size());
  Eigen::MatrixXf queries(dims, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const KeypointSample& s = *samples[static_cast<size_t>(i)];
    if (s.pose_local_m.size() != pose_dims_) {
      throw std::invalid_argument("keypoint error model: sample '" + s.id + "' has " +
                                  std::to_string(s.pose_local_m.size()) +
                                  " pose values, the measured ones " + std::to_string(pose_dims_));
    }
    queries.col(i) = Eigen::Map<const Eigen::VectorXf>(s.pose_local_m.data(), dims);
  }
  const Eigen::Map<const Eigen::MatrixXf> poses(poses_.data(), dims, frames);
  const Eigen::Map<const Eigen::VectorXf> norms(pose_norms_.data(), frames);
  // ‖p − q‖² = ‖p‖² − 2 p·q + ‖q‖²; a query's own norm does not change which frames are nearest.
  Eigen::MatrixXf score = -2.0F * (poses.transpose() * queries);
  score.colwise() += norms;
  const size_t k = std::min(static_cast<size_t>(neighbours_), frames_.size());
  std::vector<std::pair<float, size_t>> nearest;
  for (Eigen::Index i = 0; i < n; ++i) {
    // The k smallest scores in one pass: `nearest` holds them, its largest at the front.
    nearest.clear();
    const float* column = score.col(i).data();
    for (size_t f = 0; f < frames_.size(); ++f) {
      if (nearest.size() < k) {
        nearest.emplace_back(column[f], f);
        std::push_heap(nearest.begin(), nearest.end());
      } else if (column[f] < nearest.front().first) {
        std::pop_heap(nearest.begin(), nearest.end());
        nearest.back() = {column[f], f};
        std::push_heap(nearest.begin(), nearest.end());
      }
    }
    chosen.push_back(nearest[static_cast<size_t>(rng() % nearest.size())].second);
  }
  return chosen;
}

void KeypointErrorModel::simulate_from(const Frame& frame, KeypointSample& sample,
                                       std::mt19937_64& rng) const {
  const size_t nh = pools_.size();
  const float hi = static_cast<float>(image_size_) - 1.0F;
  for (size_t v = 0; v < 2; ++v) {
    if (sample.gt_uv[v].size() != 2 * nh || sample.gt_state[v].size() != nh) {
      throw std::invalid_argument("keypoint error model: sample '" + sample.id + "' has " +
                                  std::to_string(sample.gt_state[v].size()) +
                                  " joints per view, the model " + std::to_string(nh));
    }
    sample.uv[v].resize(2 * nh);
    sample.confidence[v].resize(nh);
  }
  for (size_t k = 0; k < nh; ++k) {
    const std::array<JointViewState, 2> states{sample.gt_state[0][k], sample.gt_state[1][k]};
    const size_t pair = 3 * static_cast<size_t>(states[0]) + static_cast<size_t>(states[1]);
    std::array<Entry, 2> e;
    const auto& pairs = pair_pools_[k][pair];
    if (frame.pair[k] == pair) {
      e = frame.entries[k];
    } else if (pairs.size() >= kMinPairs) {
      e = pairs[static_cast<size_t>(rng() % pairs.size())];
    } else {
      draw(k, states[0], rng, e[0]);
      draw(k, states[1], rng, e[1]);
    }
    for (size_t v = 0; v < 2; ++v) {
      float u = e[v].du, w = e[v].dv;
      if (states[v] != JointViewState::kOutOfView) {
        u += sample.gt_uv[v][2 * k];
        w += sample.gt_uv[v][2 * k + 1];
      }
      sample.uv[v][2 * k] = std::clamp(u, 0.0F, hi);
      sample.uv[v][2 * k + 1] = std::clamp(w, 0.0F, hi);
      sample.confidence[v][k] = e[v].confidence;
    }
  }
}

const std::vector<KeypointErrorModel::Entry>& KeypointErrorModel::pool(int heatmap_joint,
                                                                       JointViewState state) const {
  return pools_.at(static_cast<size_t>(heatmap_joint)).at(static_cast<size_t>(state));
}

double KeypointErrorModel::median_error_px(JointViewState state) const {
  std::vector<double> errors;
  for (const auto& joint : pools_) {
    for (const Entry& e : joint[static_cast<size_t>(state)])
      errors.push_back(std::hypot(static_cast<double>(e.du), static_cast<double>(e.dv)));
  }
  if (errors.empty()) return 0.0;
  auto mid = errors.begin() + static_cast<std::ptrdiff_t>(errors.size() / 2);
  std::nth_element(errors.begin(), mid, errors.end());
  return *mid;
}

}  // namespace ego3dpose
