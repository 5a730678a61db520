#include "training_batches.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include <Eigen/Core>
#include <fmt/format.h>

#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/core/targets.hpp>

namespace ego3dpose::model {

namespace {

void check_size(const std::vector<float>& v, size_t expected, const StereoSample& s,
                const char* field) {
  if (v.size() != expected) {
    throw std::invalid_argument(fmt::format("sample '{}': {} has {} values, the model expects {}",
                                            s.id, field, v.size(), expected));
  }
}

void append(std::vector<float>& to, const std::vector<float>& from) {
  to.insert(to.end(), from.begin(), from.end());
}

// Both views' body-part masks from the sample's 2D joints.
void append_body_part_masks(const StereoSample& sample, const ModelConfig& m,
                            std::vector<float>& to) {
  const Skeleton& skeleton = m.skeleton();
  const auto nj = static_cast<size_t>(skeleton.num_joints());
  for (const auto& uv : sample.joints_2d_px) {
    if (uv.size() != 2 * nj) {
      throw std::invalid_argument(fmt::format(
          "sample '{}': variant {} draws its body-part masks from the 2D joints, and the "
          "sample has {} joints_2d_px values instead of {}",
          sample.id, to_string(m.variant), uv.size(), 2 * nj));
    }
    // The masks' pixels, as the reference scales its labels (no half-pixel shift).
    const int size = m.body_part_size();
    const double scale = static_cast<double>(size) / m.image_size;
    std::vector<Eigen::Vector2d> pts(nj);
    for (size_t j = 0; j < nj; ++j)
      pts[j] = scale * Eigen::Vector2d(uv[2 * j], uv[2 * j + 1]);
    append(to,
           targets::body_part_masks(skeleton, pts, size, targets::body_part_thickness_px(size)));
  }
}

}  // namespace

HostBatch gather_batch(const SampleSource& source, const std::vector<size_t>& indices,
                       const ModelConfig& m) {
  const auto s = static_cast<size_t>(m.image_size);
  const auto h = static_cast<size_t>(m.heatmap_size());
  const auto nh = static_cast<size_t>(m.num_heatmaps());
  const auto nl = static_cast<size_t>(m.num_limbs());
  const auto npe = static_cast<size_t>(m.num_pe_maps());
  const auto nj = static_cast<size_t>(m.num_joints());
  const size_t b = indices.size();
  const bool body_parts = variant_parts(m.variant).body_part_segmentation;
  HostBatch out;
  out.size = b;
  out.left.reserve(b * 3 * s * s);
  out.right.reserve(b * 3 * s * s);
  out.joint_gt.reserve(b * 2 * nh * h * h);
  out.pe_gt.reserve(b * 2 * npe * h * h);
  for (size_t i : indices) {
    const StereoSample sample = source.load(i);
    if (sample.image_size != m.image_size) {
      throw std::invalid_argument(fmt::format("sample '{}': image size {}, the model takes {}",
                                              sample.id, sample.image_size, m.image_size));
    }
    check_size(sample.images[0], 3 * s * s, sample, "left image");
    check_size(sample.images[1], 3 * s * s, sample, "right image");
    append(out.left, sample.images[0]);
    append(out.right, sample.images[1]);
    for (const auto& t : sample.targets) {
      check_size(t.joint_heatmaps, nh * h * h, sample, "joint_heatmaps");
      append(out.joint_gt, t.joint_heatmaps);
    }
    for (const auto& t : sample.targets) {
      check_size(t.pe_maps, npe * h * h, sample, "pe_maps");
      append(out.pe_gt, t.pe_maps);
      check_size(t.pixel_lengths, nl, sample, "pixel_lengths");
      append(out.pixel_lengths, t.pixel_lengths);
    }
    check_size(sample.pose_local_m, nj * 3, sample, "pose_local_m");
    for (float p : sample.pose_local_m) {
      out.pose.push_back(static_cast<float>(static_cast<double>(p) / m.normalisation.pose_unit_m));
    }
    check_size(sample.limb_directions, nl * 3, sample, "limb_directions");
    append(out.limb_rot, sample.limb_directions);
    if (body_parts) append_body_part_masks(sample, m, out.body_part_masks);
  }
  return out;
}

BatchPrefetcher::BatchPrefetcher(std::vector<std::vector<size_t>> batches, Builder build,
                                 int threads, size_t depth)
    : batches_(std::move(batches)), build_(std::move(build)), depth_(std::max<size_t>(depth, 1)) {
  for (int t = 0; t < threads && static_cast<size_t>(t) < batches_.size(); ++t)
    workers_.emplace_back([this] { work(); });
}

BatchPrefetcher::~BatchPrefetcher() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& w : workers_)
    w.join();
}

void BatchPrefetcher::work() {
  while (true) {
    size_t k = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] {
        return stopping_ || next_to_claim_ >= batches_.size() ||
               next_to_claim_ < next_to_return_ + depth_;
      });
      if (stopping_ || next_to_claim_ >= batches_.size()) return;
      k = next_to_claim_++;
    }
    // Every claimed batch is handed over, built or failed, so the consumer never waits forever.
    Built built;
    try {
      built.batch = build_(batches_[k]);
    } catch (...) {
      built.error = std::current_exception();
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      // After a failure nothing beyond it will be asked for.
      if (built.error) stopping_ = true;
      ready_[k] = std::move(built);
    }
    cv_.notify_all();
  }
}

HostBatch BatchPrefetcher::next() {
  if (next_to_return_ >= batches_.size()) {
    throw std::logic_error("batch prefetcher: all " + std::to_string(batches_.size()) +
                           " batches were handed out");
  }
  if (workers_.empty()) return build_(batches_[next_to_return_++]);
  Built built;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    // Batches are claimed in order, so this one is claimed or will be within depth_.
    cv_.wait(lock, [&] { return ready_.count(next_to_return_) > 0; });
    auto it = ready_.find(next_to_return_);
    built = std::move(it->second);
    ready_.erase(it);
    ++next_to_return_;
  }
  cv_.notify_all();
  if (built.error) std::rethrow_exception(built.error);
  return std::move(*built.batch);
}

}  // namespace ego3dpose::model
