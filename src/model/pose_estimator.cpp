#include <cmath>
#include <stdexcept>

#include <torch/torch.h>

#include <ego3dpose/core/config_reader.hpp>
#include <ego3dpose/core/joint_errors.hpp>
#include <ego3dpose/core/logging.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/model/nn/checkpoint.hpp>
#include <ego3dpose/model/nn/networks.hpp>
#include <ego3dpose/model/pose_estimator.hpp>

namespace ego3dpose::model {

void PoseEstimatorConfig::load(ConfigReader& reader) {
  reader.require("checkpoint", checkpoint);
  reader.get("threads", threads);
  reader.check(threads >= 1, "threads", "must be at least 1");
  reader.get("warmup_runs", warmup_runs);
  reader.check(warmup_runs >= 0, "warmup_runs", "must not be negative");
  reader.get("device", device);
  try {
    (void)torch::Device(device);
  } catch (const c10::Error&) {
    reader.fail("device", "must be 'cpu', 'cuda' or 'cuda:N', got '" + device + "'");
  }
  reader.get("channels_last", channels_last);
  reader.get("fold_batchnorm", fold_batchnorm);
  if (reader.has("mirror_average")) {
    bool on = false;
    reader.get("mirror_average", on);
    mirror_average = on;
  }
}

std::vector<size_t> history_slots(const std::vector<int64_t>& times_ns, int history,
                                  int64_t interval_ns) {
  if (times_ns.empty()) throw std::invalid_argument("history_slots: no current frame");
  std::vector<size_t> slots{times_ns.size() - 1};
  const int64_t now = times_ns.back();
  for (int k = 1; k <= history; ++k) {
    const int64_t target = now - k * interval_ns;
    size_t best = slots.back();
    int64_t best_gap = std::llabs(times_ns[best] - target);
    for (size_t i = slots.back(); i-- > 0;) {
      const int64_t gap = std::llabs(times_ns[i] - target);
      if (gap < best_gap) {
        best = i;
        best_gap = gap;
      }
      if (times_ns[i] < target) break;  // older frames are only farther
    }
    slots.push_back(2 * best_gap <= interval_ns ? best : slots.back());
  }
  return slots;
}

struct PoseEstimator::Impl {
  PoseEstimatorConfig config;
  CheckpointInfo info;
  Ego3DPoseNet net{nullptr};
  torch::Device device{torch::kCPU};
  std::vector<Limb> limbs;
  // The checkpoint's joint error tables: fitted told nothing, and (optional) told down, for the
  // frames whose context has it.
  std::optional<JointErrorModel> joint_errors, joint_errors_with_down;
  // A temporal lifter's earlier frames: capture times and keypoints ((2, NH, 2), (2, NH)).
  std::vector<int64_t> history_ns;
  std::vector<torch::Tensor> history_uv, history_confidence;
  int slow_frames_in_a_row = 0;
  bool warned_slow_frames = false;
  static constexpr int kSlowFramesToWarn = 10;

  int history() const { return net->lifter ? info.model.lifter.history : 0; }

  // A temporal lifter's pose for the batch's keypoints, each pair after the history and the
  // pairs before it in the batch; `capture_ns` (may be null): the pairs' capture times.
  torch::Tensor lift_with_history(const torch::Tensor& uv, const torch::Tensor& confidence,
                                  const int64_t* capture_ns, const torch::Tensor& context) {
    const int h = history();
    const auto interval =
        static_cast<int64_t>(std::llround(info.model.lifter.history_interval_s * 1e9));
    std::vector<torch::Tensor> window_uv, window_confidence;
    for (int64_t b = 0; b < uv.size(0); ++b) {
      const int64_t now = capture_ns != nullptr ? capture_ns[b]
                          : history_ns.empty()  ? 0
                                                : history_ns.back() + interval;
      if (!history_ns.empty() && now <= history_ns.back()) reset();
      const int64_t gap = history_ns.empty() ? 0 : now - history_ns.back();
      // Slower frames than the lifter was trained on leave slots without a frame of their own.
      // One late frame (a camera hiccup) is not that: only a run of them is reported.
      slow_frames_in_a_row = 2 * gap > 3 * interval ? slow_frames_in_a_row + 1 : 0;
      if (slow_frames_in_a_row == kSlowFramesToWarn && !warned_slow_frames) {
        log::get("model")->warn(
            "'{}': frames arrive {:.0f} ms apart, but its temporal lifter reads frames {:.0f} ms "
            "apart; the slots between repeat the frame after them, which costs accuracy",
            config.checkpoint, 1e-6 * static_cast<double>(gap),
            1e-6 * static_cast<double>(interval));
        warned_slow_frames = true;
      }
      history_ns.push_back(now);
      history_uv.push_back(uv[b]);
      history_confidence.push_back(confidence[b]);
      // What no slot can reach any more: older than the window and half an interval.
      size_t stale = 0;
      while (2 * (now - history_ns[stale]) > (2 * h + 1) * interval)
        ++stale;
      const auto drop = static_cast<std::ptrdiff_t>(stale);
      history_ns.erase(history_ns.begin(), history_ns.begin() + drop);
      history_uv.erase(history_uv.begin(), history_uv.begin() + drop);
      history_confidence.erase(history_confidence.begin(), history_confidence.begin() + drop);
      std::vector<torch::Tensor> frames_uv, frames_confidence;
      for (size_t slot : history_slots(history_ns, h, interval)) {
        frames_uv.push_back(history_uv[slot]);
        frames_confidence.push_back(history_confidence[slot]);
      }
      window_uv.push_back(torch::stack(frames_uv));
      window_confidence.push_back(torch::stack(frames_confidence));
    }
    return net->lift(torch::stack(window_uv), torch::stack(window_confidence), context);
  }

  // The batch's context rows (B, lifter_context_features) on the device; undefined when the
  // model reads none.
  torch::Tensor context_tensor(const LifterContext* contexts, int batch) const {
    const LifterConfig& lifter = info.model.lifter;
    const int c = lifter_context_features(lifter);
    if (!net->lifter || c == 0) return {};
    std::vector<float> rows;
    rows.reserve(static_cast<size_t>(batch * c));
    for (int b = 0; b < batch; ++b) {
      const std::vector<float> row =
          lifter_context_row(lifter, contexts != nullptr ? contexts[b] : LifterContext{});
      rows.insert(rows.end(), row.begin(), row.end());
    }
    return torch::tensor(rows).view({batch, c}).to(device);
  }

  void reset() {
    history_ns.clear();
    history_uv.clear();
    history_confidence.clear();
  }

  std::vector<PoseEstimate> run(const float* data, int batch, bool with_heatmaps,
                                const int64_t* capture_ns = nullptr,
                                const LifterContext* contexts = nullptr) {
    c10::InferenceMode inference;
    const int64_t s = info.model.image_size;
    // from_blob does not copy; the tensor is used only inside this call, while `data` lives.
    torch::Tensor pairs =
        torch::from_blob(const_cast<float*>(data), {batch, 2, 3, s, s}, torch::kFloat);
    const auto format =
        config.channels_last ? at::MemoryFormat::ChannelsLast : at::MemoryFormat::Contiguous;
    torch::Tensor left = pairs.select(1, 0).to(device).contiguous(format);
    torch::Tensor right = pairs.select(1, 1).to(device).contiguous(format);
    Ego3DPoseOutput out;
    const torch::Tensor context = context_tensor(contexts, batch);
    if (history() > 0 || context.defined()) {
      // Stage 1 as forward() runs it; the lifter then reads the history instead of forward()'s
      // still one, and the context forward() does not know.
      net->stage1(left, right, out.joint_heatmaps, out.pe_heatmaps);
      heatmap_keypoints(out.joint_heatmaps, s, info.model.lifter.peak_window, out.keypoints_uv,
                        out.keypoint_confidence);
      out.stage2.pose =
          history() > 0
              ? lift_with_history(out.keypoints_uv, out.keypoint_confidence, capture_ns, context)
              : net->lift(out.keypoints_uv, out.keypoint_confidence, context);
    } else {
      out = net->forward(left, right, /*reconstruct=*/false);
    }

    const double unit = info.model.normalisation.pose_unit_m;
    torch::Tensor pose =
        (out.stage2.pose.to(torch::kCPU).to(torch::kDouble) * unit).to(torch::kFloat).contiguous();
    torch::Tensor rot;
    if (out.stage2.limb_rot.defined()) rot = out.stage2.limb_rot.to(torch::kCPU).contiguous();
    // The 2D joints: each heatmap's peak (argmax over its H·W pixels), on the device.
    torch::Tensor peaks;
    if (out.joint_heatmaps.defined()) {
      peaks = out.joint_heatmaps.flatten(2).argmax(2).to(torch::kCPU).contiguous();
    }
    torch::Tensor keypoints_uv = out.keypoints_uv, keypoint_confidence = out.keypoint_confidence;
    if (out.joint_heatmaps.defined() && !keypoints_uv.defined()) {
      heatmap_keypoints(out.joint_heatmaps, s, info.model.lifter.peak_window, keypoints_uv,
                        keypoint_confidence);
    }
    if (keypoints_uv.defined()) {
      keypoints_uv = keypoints_uv.to(torch::kCPU).contiguous();
      keypoint_confidence = keypoint_confidence.to(torch::kCPU).contiguous();
    }
    torch::Tensor joint_maps, pe_maps;
    if (with_heatmaps) {
      if (out.joint_heatmaps.defined()) {
        joint_maps = out.joint_heatmaps.to(torch::kCPU).contiguous();
      }
      if (out.pe_heatmaps.defined()) pe_maps = out.pe_heatmaps.to(torch::kCPU).contiguous();
    }
    const int64_t nj = info.model.num_joints();
    const int64_t nl = info.model.num_limbs();
    std::vector<PoseEstimate> results(static_cast<size_t>(batch));
    for (int b = 0; b < batch; ++b) {
      PoseEstimate& e = results[static_cast<size_t>(b)];
      const float* p = pose.data_ptr<float>() + b * nj * 3;
      e.joints_m.assign(p, p + nj * 3);
      e.limb_directions.resize(static_cast<size_t>(nl * 3));
      if (rot.defined()) e.limb_norms.resize(static_cast<size_t>(nl));
      for (int64_t l = 0; l < nl; ++l) {
        float v[3];
        if (rot.defined()) {
          const float* r = rot.data_ptr<float>() + b * nl * 3 + l * 3;
          v[0] = r[0];
          v[1] = r[1];
          v[2] = r[2];
        } else {
          const Limb& limb = limbs[static_cast<size_t>(l)];
          for (int k = 0; k < 3; ++k)
            v[k] = p[limb.child * 3 + k] - p[limb.parent * 3 + k];
        }
        const float n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        if (rot.defined()) e.limb_norms[static_cast<size_t>(l)] = n;
        for (int k = 0; k < 3; ++k) {
          e.limb_directions[static_cast<size_t>(l * 3 + k)] = n > 0.0F ? v[k] / n : 0.0F;
        }
      }
      if (peaks.defined()) fill_joints_2d(peaks.data_ptr<int64_t>() + b * peaks.size(1), e);
      if (keypoints_uv.defined()) {
        const int64_t per = keypoints_uv.numel() / batch;
        const float* uv = keypoints_uv.data_ptr<float>() + b * per;
        e.keypoints_uv.assign(uv, uv + per);
        const float* c = keypoint_confidence.data_ptr<float>() + b * (per / 2);
        e.keypoint_confidence.assign(c, c + per / 2);
        const bool told_down = contexts != nullptr && contexts[b].down_left.has_value() &&
                               net->lifter && info.model.lifter.gravity_input;
        const std::optional<JointErrorModel>& tables =
            told_down && joint_errors_with_down ? joint_errors_with_down : joint_errors;
        if (tables) {
          e.joint_error_mm.resize(tables->num_joints());
          e.joint_confidence.resize(tables->num_joints());
          tables->predict(e.keypoint_confidence.data(), e.joint_error_mm.data(),
                          e.joint_confidence.data());
        }
      }
      auto copy_maps = [b](const torch::Tensor& maps, std::vector<float>& target) {
        if (!maps.defined()) return;
        const int64_t per = maps.numel() / maps.size(0);
        const float* m = maps.data_ptr<float>() + b * per;
        target.assign(m, m + per);
      };
      copy_maps(joint_maps, e.joint_heatmaps);
      copy_maps(pe_maps, e.pe_heatmaps);
    }
    return results;
  }

  // `peak` holds 2·NH flat argmax indices (left view's heatmap joints, then the right's).
  void fill_joints_2d(const int64_t* peak, PoseEstimate& e) const {
    const std::vector<int>& heatmap_joints = info.model.skeleton().heatmap_joints();
    const int64_t nj = info.model.num_joints();
    const int64_t nh = static_cast<int64_t>(heatmap_joints.size());
    const int64_t h = info.model.heatmap_size();
    // Heatmap pixel centres in input pixels (centre of the top-left pixel = 0 in both).
    const float scale = static_cast<float>(info.model.image_size) / static_cast<float>(h);
    e.joints_2d_px.assign(static_cast<size_t>(2 * nj * 2), std::nanf(""));
    for (int64_t view = 0; view < 2; ++view) {
      for (int64_t k = 0; k < nh; ++k) {
        const int64_t index = peak[view * nh + k];
        const auto joint = static_cast<int64_t>(heatmap_joints[static_cast<size_t>(k)]);
        float* uv = e.joints_2d_px.data() + (view * nj + joint) * 2;
        uv[0] = scale * (static_cast<float>(index % h) + 0.5f) - 0.5f;
        uv[1] = scale * (static_cast<float>(index / h) + 0.5f) - 0.5f;
      }
    }
  }
};

PoseEstimator::PoseEstimator(const PoseEstimatorConfig& config) : impl_(std::make_unique<Impl>()) {
  impl_->config = config;
  torch::set_num_threads(config.threads);
  set_inference_float_mode();
  impl_->device = torch::Device(config.device);
  std::map<std::string, std::string> sections;
  impl_->net = load_model(config.checkpoint, &impl_->info, &sections);
  for (auto [name, tables] :
       {std::pair{"joint_errors", &impl_->joint_errors},
        std::pair{"joint_errors_with_down", &impl_->joint_errors_with_down}}) {
    const auto it = sections.find(name);
    if (it == sections.end()) continue;
    try {
      *tables = JointErrorModel::from_json(it->second, config.checkpoint);
    } catch (const std::runtime_error& e) {
      throw CheckpointError(e.what());
    }
    const Skeleton& skeleton = impl_->info.model.skeleton();
    if ((*tables)->num_joints() != static_cast<size_t>(skeleton.num_joints()) ||
        (*tables)->num_heatmap_joints() != skeleton.heatmap_joints().size() ||
        !variant_parts(impl_->info.model.variant).joint_heatmaps) {
      throw CheckpointError(config.checkpoint +
                            ": its joint error tables are for another skeleton than its model's");
    }
  }
  if (impl_->joint_errors_with_down && !impl_->joint_errors) {
    throw CheckpointError(config.checkpoint +
                          ": it has joint error tables for frames told down but none for frames "
                          "told nothing");
  }
  if (config.mirror_average) {
    try {
      impl_->net->set_mirror_average(*config.mirror_average);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(config.checkpoint + ": " + e.what());
    }
    impl_->info.model.lifter.mirror_average = *config.mirror_average;
  }
  if (impl_->info.model.lifter.mirror_average && impl_->net->lifter) {
    // Mirroring is only right for a rig that is its own mirror image; say so when it is not. A
    // lifter that was never trained (a stage-1 checkpoint, read for its keypoints) has no rig yet.
    const LifterGeometry geometry = impl_->net->lifter->geometry();
    const double asymmetry = geometry.mirror_asymmetry() * 180.0 / M_PI;
    if (geometry.right_origin_m.norm() > 0.0F && asymmetry > 1.0) {
      log::get("model")->warn(
          "'{}': mirror averaging assumes a left-right symmetric rig, but the model's cameras "
          "are {:.1f}° from their mirror image; set model.mirror_average: false if its poses "
          "are worse than without",
          config.checkpoint, asymmetry);
    }
  }
  impl_->net->eval();
  impl_->net->to(impl_->device);
  if (config.channels_last) to_channels_last(*impl_->net);
  if (config.fold_batchnorm) fold_batchnorm(*impl_->net);
  impl_->limbs = impl_->info.model.skeleton().limbs();
  std::vector<float> zeros(floats_per_pair(), 0.0F);
  for (int i = 0; i < config.warmup_runs; ++i)
    (void)impl_->run(zeros.data(), 1, false);
  impl_->reset();
  log::get("model")->info(
      "loaded '{}' (preset {}, variant {}, stage {}, revision {}) on {} with {} "
      "threads{}",
      config.checkpoint, impl_->info.model.preset, to_string(impl_->info.model.variant),
      impl_->info.stage, impl_->info.source_revision, config.device, config.threads,
      impl_->info.model.lifter.mirror_average ? ", mirror-averaged" : "");
}

PoseEstimator::~PoseEstimator() = default;
PoseEstimator::PoseEstimator(PoseEstimator&&) noexcept = default;
PoseEstimator& PoseEstimator::operator=(PoseEstimator&&) noexcept = default;

const ModelConfig& PoseEstimator::model_config() const {
  return impl_->info.model;
}
const Normalisation& PoseEstimator::normalisation() const {
  return impl_->info.model.normalisation;
}
std::optional<LifterGeometry> PoseEstimator::lifter_geometry() const {
  if (!impl_->net->lifter) return std::nullopt;
  return impl_->net->lifter->geometry();
}

int PoseEstimator::image_size() const {
  return impl_->info.model.image_size;
}
size_t PoseEstimator::floats_per_pair() const {
  const auto s = static_cast<size_t>(image_size());
  return 2 * 3 * s * s;
}

PoseEstimate PoseEstimator::estimate(const float* stereo_chw, bool with_heatmaps,
                                     std::optional<int64_t> capture_ns,
                                     const LifterContext& context) {
  return impl_->run(stereo_chw, 1, with_heatmaps, capture_ns ? &*capture_ns : nullptr, &context)
      .front();
}

bool PoseEstimator::states_joint_errors() const {
  return impl_->joint_errors.has_value();
}

bool PoseEstimator::reads_gravity() const {
  return impl_->net->lifter && impl_->info.model.lifter.gravity_input;
}
bool PoseEstimator::reads_height() const {
  return impl_->net->lifter && impl_->info.model.lifter.height_input;
}

void PoseEstimator::reset_history() {
  impl_->reset();
}

std::vector<PoseEstimate> PoseEstimator::estimate_batch(
    const float* stereo_chw, int batch, bool with_heatmaps,
    const std::vector<LifterContext>& contexts) {
  if (batch < 1) throw std::invalid_argument("PoseEstimator::estimate_batch: batch must be ≥ 1");
  if (!contexts.empty() && contexts.size() != static_cast<size_t>(batch)) {
    throw std::invalid_argument(
        "PoseEstimator::estimate_batch: " + std::to_string(contexts.size()) + " contexts for " +
        std::to_string(batch) + " pairs");
  }
  return impl_->run(stereo_chw, batch, with_heatmaps, nullptr,
                    contexts.empty() ? nullptr : contexts.data());
}

}  // namespace ego3dpose::model
