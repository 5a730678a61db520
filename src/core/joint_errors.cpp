#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <ego3dpose/core/joint_errors.hpp>

namespace ego3dpose {

namespace {

constexpr size_t kBins = static_cast<size_t>(JointErrorModel::kBins);

// Pool-adjacent-violators: the weighted least-squares fit to `values` that never decreases.
// Bins of weight 0 take their neighbours' value.
std::vector<double> non_decreasing(const std::vector<double>& values,
                                   const std::vector<double>& weights) {
  struct Block {
    double sum = 0.0, weight = 0.0;
    size_t count = 0;
  };
  std::vector<Block> blocks;
  for (size_t i = 0; i < values.size(); ++i) {
    if (weights[i] <= 0.0) {
      // An empty bin joins the block before it (or starts the first one, valued later).
      if (blocks.empty()) blocks.push_back({0.0, 0.0, 0});
      ++blocks.back().count;
      continue;
    }
    blocks.push_back({values[i] * weights[i], weights[i], 1});
    while (blocks.size() > 1) {
      Block& last = blocks.back();
      Block& before = blocks[blocks.size() - 2];
      if (before.weight > 0.0 && before.sum / before.weight <= last.sum / last.weight) break;
      before.sum += last.sum;
      before.weight += last.weight;
      before.count += last.count;
      blocks.pop_back();
    }
  }
  std::vector<double> out;
  for (const Block& b : blocks)
    out.insert(out.end(), b.count, b.weight > 0.0 ? b.sum / b.weight : 0.0);
  // A leading block of empty bins takes the first fitted value.
  const auto first = std::find_if(weights.begin(), weights.end(), [](double w) { return w > 0; });
  if (first != weights.end()) {
    const auto k = static_cast<size_t>(first - weights.begin());
    for (size_t i = 0; i < k; ++i)
      out[i] = out[k];
  }
  return out;
}

std::vector<double> non_increasing(const std::vector<double>& values,
                                   const std::vector<double>& weights) {
  std::vector<double> negated(values.size());
  std::transform(values.begin(), values.end(), negated.begin(), [](double v) { return -v; });
  std::vector<double> fitted = non_decreasing(negated, weights);
  for (double& v : fitted)
    v = -v;
  return fitted;
}

size_t bin_of(const std::vector<float>& edges, float score) {
  return static_cast<size_t>(std::upper_bound(edges.begin(), edges.end(), score) - edges.begin());
}

float frame_mean(const float* peaks, size_t count) {
  double sum = 0.0;
  for (size_t k = 0; k < count; ++k)
    sum += static_cast<double>(peaks[k]);
  return count == 0 ? 0.0F : static_cast<float>(sum / static_cast<double>(count));
}

}  // namespace

const char* joint_error_score_name(JointErrorModel::Score score) {
  switch (score) {
    case JointErrorModel::Score::kViewSum:
      return "view_sum";
    case JointErrorModel::Score::kViewMax:
      return "view_max";
    case JointErrorModel::Score::kFrameMean:
      return "frame_mean";
  }
  return "?";
}

float JointErrorModel::score(const Joint& joint, const float* peaks, float mean) const {
  if (joint.score == Score::kFrameMean || joint.heatmap < 0) return mean;
  const float left = peaks[static_cast<size_t>(joint.heatmap)];
  const float right = peaks[heatmap_joints_ + static_cast<size_t>(joint.heatmap)];
  return joint.score == Score::kViewSum ? left + right : std::max(left, right);
}

JointErrorModel JointErrorModel::fit(const Skeleton& skeleton, const std::vector<float>& peaks,
                                     const std::vector<float>& errors_mm, double within_m) {
  const size_t nj = static_cast<size_t>(skeleton.num_joints());
  const size_t nh = skeleton.heatmap_joints().size();
  if (nj == 0 || errors_mm.size() % nj != 0) {
    throw std::invalid_argument(
        fmt::format("joint errors: {} errors are not a whole number of frames of {} joints",
                    errors_mm.size(), nj));
  }
  const size_t frames = errors_mm.size() / nj;
  if (peaks.size() != frames * 2 * nh) {
    throw std::invalid_argument(
        fmt::format("joint errors: {} peak values for {} frames of {} heatmap joints in two views",
                    peaks.size(), frames, nh));
  }
  if (frames < 20 * kBins) {
    throw std::invalid_argument(
        fmt::format("joint errors: {} frames are too few to fit {} bins per joint (at least {})",
                    frames, kBins, 20 * kBins));
  }
  if (!(within_m > 0.0)) throw std::invalid_argument("joint errors: within_m must be positive");
  JointErrorModel model;
  model.heatmap_joints_ = nh;
  model.within_m_ = within_m;
  std::vector<float> means(frames);
  for (size_t i = 0; i < frames; ++i)
    means[i] = frame_mean(&peaks[i * 2 * nh], 2 * nh);
  const double within_mm = 1000.0 * within_m;
  for (size_t j = 0; j < nj; ++j) {
    const auto& heatmap_joints = skeleton.heatmap_joints();
    const auto it = std::find(heatmap_joints.begin(), heatmap_joints.end(), static_cast<int>(j));
    const int heatmap =
        it == heatmap_joints.end() ? -1 : static_cast<int>(it - heatmap_joints.begin());
    std::vector<Score> candidates = {Score::kFrameMean};
    if (heatmap >= 0) candidates = {Score::kViewSum, Score::kViewMax, Score::kFrameMean};
    double best_residual = INFINITY;
    for (Score candidate : candidates) {
      Joint joint;
      joint.score = candidate;
      joint.heatmap = heatmap;
      std::vector<float> scores(frames);
      for (size_t i = 0; i < frames; ++i)
        scores[i] = model.score(joint, &peaks[i * 2 * nh], means[i]);
      std::vector<float> sorted = scores;
      std::sort(sorted.begin(), sorted.end());
      for (size_t b = 1; b < kBins; ++b)
        joint.edges.push_back(sorted[b * frames / kBins]);
      std::vector<double> error_sum(kBins, 0.0), within(kBins, 0.0), count(kBins, 0.0);
      for (size_t i = 0; i < frames; ++i) {
        const size_t b = bin_of(joint.edges, scores[i]);
        const double e = static_cast<double>(errors_mm[i * nj + j]);
        error_sum[b] += e;
        within[b] += e <= within_mm ? 1.0 : 0.0;
        count[b] += 1.0;
      }
      std::vector<double> mean_error(kBins, 0.0), share(kBins, 0.0);
      for (size_t b = 0; b < kBins; ++b) {
        if (count[b] > 0.0) {
          mean_error[b] = error_sum[b] / count[b];
          share[b] = within[b] / count[b];
        }
      }
      const std::vector<double> fitted = non_increasing(mean_error, count);
      const std::vector<double> confidence = non_decreasing(share, count);
      double residual = 0.0;
      for (size_t i = 0; i < frames; ++i) {
        const double d =
            static_cast<double>(errors_mm[i * nj + j]) - fitted[bin_of(joint.edges, scores[i])];
        residual += d * d;
      }
      if (residual < best_residual) {
        best_residual = residual;
        joint.error_mm.assign(fitted.begin(), fitted.end());
        joint.confidence.assign(confidence.begin(), confidence.end());
        if (model.joints_.size() == j) {
          model.joints_.push_back(joint);
        } else {
          model.joints_[j] = joint;
        }
      }
    }
  }
  return model;
}

void JointErrorModel::predict(const float* peaks, float* error_mm, float* confidence) const {
  const float mean = frame_mean(peaks, 2 * heatmap_joints_);
  for (size_t j = 0; j < joints_.size(); ++j) {
    const Joint& joint = joints_[j];
    const size_t b = bin_of(joint.edges, score(joint, peaks, mean));
    error_mm[j] = joint.error_mm[b];
    confidence[j] = joint.confidence[b];
  }
}

std::string JointErrorModel::to_json() const {
  nlohmann::json joints = nlohmann::json::array();
  for (const Joint& joint : joints_) {
    joints.push_back({{"score", joint_error_score_name(joint.score)},
                      {"heatmap", joint.heatmap},
                      {"edges", joint.edges},
                      {"error_mm", joint.error_mm},
                      {"confidence", joint.confidence}});
  }
  return nlohmann::json{{"bins", kBins},
                        {"heatmap_joints", heatmap_joints_},
                        {"within_m", within_m_},
                        {"joints", joints}}
      .dump();
}

JointErrorModel JointErrorModel::from_json(const std::string& text, const std::string& what) {
  const auto fail = [&](const std::string& problem) -> JointErrorModel {
    throw std::runtime_error(what + ": joint error tables: " + problem);
  };
  JointErrorModel model;
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    if (j.at("bins").get<size_t>() != kBins) {
      return fail(fmt::format("{} bins, this build reads {}", j.at("bins").get<size_t>(), kBins));
    }
    model.heatmap_joints_ = j.at("heatmap_joints").get<size_t>();
    model.within_m_ = j.at("within_m").get<double>();
    if (!(model.within_m_ > 0.0)) return fail("within_m must be positive");
    for (const nlohmann::json& entry : j.at("joints")) {
      Joint joint;
      const std::string score = entry.at("score").get<std::string>();
      if (score == "view_sum") {
        joint.score = Score::kViewSum;
      } else if (score == "view_max") {
        joint.score = Score::kViewMax;
      } else if (score == "frame_mean") {
        joint.score = Score::kFrameMean;
      } else {
        return fail("unknown score '" + score + "'");
      }
      joint.heatmap = entry.at("heatmap").get<int>();
      joint.edges = entry.at("edges").get<std::vector<float>>();
      joint.error_mm = entry.at("error_mm").get<std::vector<float>>();
      joint.confidence = entry.at("confidence").get<std::vector<float>>();
      const std::string name = fmt::format("joint {}", model.joints_.size());
      if (joint.heatmap >= static_cast<int>(model.heatmap_joints_) ||
          (joint.heatmap < 0 && joint.score != Score::kFrameMean)) {
        return fail(name + ": heatmap index out of range");
      }
      if (joint.edges.size() != kBins - 1 || joint.error_mm.size() != kBins ||
          joint.confidence.size() != kBins) {
        return fail(name + ": tables of the wrong size");
      }
      const auto finite = [](const std::vector<float>& v) {
        return std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); });
      };
      if (!finite(joint.edges) || !finite(joint.error_mm) || !finite(joint.confidence)) {
        return fail(name + ": a value is not finite");
      }
      if (!std::is_sorted(joint.edges.begin(), joint.edges.end()) ||
          !std::is_sorted(joint.error_mm.rbegin(), joint.error_mm.rend()) ||
          !std::is_sorted(joint.confidence.begin(), joint.confidence.end()) ||
          joint.confidence.front() < 0.0F || joint.confidence.back() > 1.0F ||
          joint.error_mm.back() < 0.0F) {
        return fail(name + ": tables are not monotone or out of range");
      }
      model.joints_.push_back(std::move(joint));
    }
  } catch (const nlohmann::json::exception& e) {
    return fail(e.what());
  }
  if (model.joints_.empty()) return fail("no joints");
  return model;
}

std::vector<ReliabilityBin> reliability_by_decile(const std::vector<float>& stated_mm,
                                                  const std::vector<float>& measured_mm) {
  if (stated_mm.size() != measured_mm.size()) {
    throw std::invalid_argument("reliability: stated and measured errors differ in count");
  }
  std::vector<size_t> order(stated_mm.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return stated_mm[a] < stated_mm[b]; });
  std::vector<ReliabilityBin> bins;
  const size_t n = order.size();
  for (size_t d = 0; d < 10 && n > 0; ++d) {
    ReliabilityBin bin;
    for (size_t k = d * n / 10; k < (d + 1) * n / 10; ++k) {
      bin.stated_mm += static_cast<double>(stated_mm[order[k]]);
      bin.measured_mm += static_cast<double>(measured_mm[order[k]]);
      ++bin.count;
    }
    if (bin.count == 0) continue;
    bin.stated_mm /= static_cast<double>(bin.count);
    bin.measured_mm /= static_cast<double>(bin.count);
    bins.push_back(bin);
  }
  return bins;
}

StatedErrorReport stated_error_report(const std::vector<float>& stated_mm,
                                      const std::vector<float>& confidence,
                                      const std::vector<float>& measured_mm, double within_m) {
  if (confidence.size() != measured_mm.size()) {
    throw std::invalid_argument("reliability: confidences and measured errors differ in count");
  }
  StatedErrorReport report;
  report.deciles = reliability_by_decile(stated_mm, measured_mm);
  report.worst_relative_miss = worst_relative_miss(report.deciles);
  if (measured_mm.empty()) return report;
  for (size_t k = 0; k < measured_mm.size(); ++k) {
    report.mean_confidence += static_cast<double>(confidence[k]);
    report.share_within += static_cast<double>(measured_mm[k]) <= 1000.0 * within_m ? 1.0 : 0.0;
  }
  report.mean_confidence /= static_cast<double>(measured_mm.size());
  report.share_within /= static_cast<double>(measured_mm.size());
  return report;
}

double worst_relative_miss(const std::vector<ReliabilityBin>& bins) {
  double worst = 0.0;
  for (const ReliabilityBin& b : bins) {
    if (b.measured_mm > 0.0) {
      worst = std::max(worst, std::abs(b.measured_mm - b.stated_mm) / b.measured_mm);
    }
  }
  return worst;
}

}  // namespace ego3dpose
