#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include <c10/util/string_utils.h>
#include <torch/optim/serialize.h>
#include <torch/utils.h>

#include <ego3dpose/model/nn/dadapt_sgd.hpp>

namespace ego3dpose::model {
namespace {

std::string param_key(const torch::Tensor& p) {
  // The key torch's own optimisers use for per-parameter state.
  return c10::guts::to_string(p.unsafeGetTensorImpl());
}

void check_options(const DAdaptSGDOptions& o) {
  if (!(o.lr() >= 0.0) || !std::isfinite(o.lr())) {
    throw std::invalid_argument("DAdaptSGD: lr must be a finite number >= 0, got " +
                                std::to_string(o.lr()));
  }
  if (!(o.growth_rate() >= 1.0)) {
    throw std::invalid_argument("DAdaptSGD: growth_rate must be >= 1, got " +
                                std::to_string(o.growth_rate()));
  }
  if (!(o.d0() > 0.0) || !std::isfinite(o.d0())) {
    throw std::invalid_argument("DAdaptSGD: d0 must be a finite number > 0, got " +
                                std::to_string(o.d0()));
  }
}

}  // namespace

DAdaptSGDOptions::DAdaptSGDOptions(double lr) : lr_(lr) {}

double DAdaptSGDOptions::get_lr() const {
  return lr();
}
void DAdaptSGDOptions::set_lr(const double lr) {
  this->lr(lr);
}

void DAdaptSGDOptions::serialize(torch::serialize::OutputArchive& archive) const {
  _TORCH_OPTIM_SERIALIZE_TORCH_ARG(lr);
  _TORCH_OPTIM_SERIALIZE_TORCH_ARG(growth_rate);
  _TORCH_OPTIM_SERIALIZE_TORCH_ARG(d0);
  _TORCH_OPTIM_SERIALIZE_TORCH_ARG(d);
  _TORCH_OPTIM_SERIALIZE_TORCH_ARG(numerator);
  _TORCH_OPTIM_SERIALIZE_TORCH_ARG(g0_norm);
  _TORCH_OPTIM_SERIALIZE_TORCH_ARG(k);
}

void DAdaptSGDOptions::serialize(torch::serialize::InputArchive& archive) {
  _TORCH_OPTIM_DESERIALIZE_TORCH_ARG(double, lr);
  _TORCH_OPTIM_DESERIALIZE_TORCH_ARG(double, growth_rate);
  _TORCH_OPTIM_DESERIALIZE_TORCH_ARG(double, d0);
  _TORCH_OPTIM_DESERIALIZE_TORCH_ARG(double, d);
  _TORCH_OPTIM_DESERIALIZE_TORCH_ARG(double, numerator);
  _TORCH_OPTIM_DESERIALIZE_TORCH_ARG(double, g0_norm);
  _TORCH_OPTIM_DESERIALIZE_TORCH_ARG(int64_t, k);
}

void DAdaptSGDParamState::serialize(torch::serialize::OutputArchive& archive) const {
  _TORCH_OPTIM_SERIALIZE_TORCH_ARG(s);
  _TORCH_OPTIM_SERIALIZE_TORCH_ARG(x0);
}

void DAdaptSGDParamState::serialize(torch::serialize::InputArchive& archive) {
  _TORCH_OPTIM_DESERIALIZE_TORCH_ARG(torch::Tensor, s);
  _TORCH_OPTIM_DESERIALIZE_TORCH_ARG(torch::Tensor, x0);
}

DAdaptSGD::DAdaptSGD(std::vector<torch::optim::OptimizerParamGroup> param_groups,
                     DAdaptSGDOptions defaults)
    : Optimizer(std::move(param_groups), std::make_unique<DAdaptSGDOptions>(defaults)) {
  check_options(defaults);
  for (const auto& group : param_groups_) {
    check_options(static_cast<const DAdaptSGDOptions&>(group.options()));
  }
  if (param_groups_.empty()) throw std::invalid_argument("DAdaptSGD: no parameters to optimise");
  DAdaptSGDOptions& g = global_state();
  if (g.k() == 0 && g.d() <= 0.0) g.d(g.d0());
}

DAdaptSGD::DAdaptSGD(std::vector<torch::Tensor> params, DAdaptSGDOptions defaults)
    : DAdaptSGD(std::vector<torch::optim::OptimizerParamGroup>{torch::optim::OptimizerParamGroup(
                    std::move(params))},
                defaults) {}

DAdaptSGDOptions& DAdaptSGD::global_state() {
  return static_cast<DAdaptSGDOptions&>(param_groups_.front().options());
}

const DAdaptSGDOptions& DAdaptSGD::global_state() const {
  return static_cast<const DAdaptSGDOptions&>(param_groups_.front().options());
}

double DAdaptSGD::d() const {
  return global_state().d();
}
double DAdaptSGD::numerator() const {
  return global_state().numerator();
}
double DAdaptSGD::g0_norm() const {
  return global_state().g0_norm();
}
int64_t DAdaptSGD::steps() const {
  return global_state().k();
}

torch::Tensor DAdaptSGD::step(LossClosure closure) {
  torch::NoGradGuard no_grad;
  torch::Tensor loss;
  if (closure != nullptr) {
    at::AutoGradMode enable_grad(true);
    loss = closure();
  }
  DAdaptSGDOptions& g = global_state();

  if (g.k() == 0) {
    torch::Tensor g_sq;
    for (const auto& group : param_groups_) {
      for (const auto& p : group.params()) {
        if (!p.grad().defined()) continue;
        const torch::Tensor sq = p.grad().pow(2).sum().to(torch::kDouble);
        g_sq = g_sq.defined() ? g_sq + sq : sq;
      }
    }
    if (!g_sq.defined()) return loss;
    const double g0 = std::sqrt(g_sq.item<double>());
    if (!std::isfinite(g0)) {
      throw std::runtime_error("DAdaptSGD: the first gradient is not finite (norm " +
                               std::to_string(g0) + "); skip such steps before calling step()");
    }
    if (g0 == 0.0) return loss;  // nothing to scale by yet; measure again next step
    g.g0_norm(g0);
  }

  const double d = g.d();
  torch::Tensor numerator_add;
  torch::Tensor s_sq;
  for (auto& group : param_groups_) {
    const double dlr = d * group.options().get_lr() / g.g0_norm();
    for (auto& p : group.params()) {
      if (!p.grad().defined()) continue;
      const torch::Tensor& grad = p.grad();
      if (grad.is_sparse()) throw std::invalid_argument("DAdaptSGD: sparse gradients unsupported");
      auto it = state_.find(param_key(p));
      if (it == state_.end()) {
        auto fresh = std::make_unique<DAdaptSGDParamState>();
        fresh->s(torch::zeros_like(p, torch::MemoryFormat::Preserve));
        fresh->x0(p.detach().clone());
        it = state_.emplace(param_key(p), std::move(fresh)).first;
      }
      auto& st = static_cast<DAdaptSGDParamState&>(*it->second);
      torch::Tensor& s = st.s();
      // ⟨g, s⟩ with s before this step's update.
      const torch::Tensor dot = (dlr * torch::dot(grad.flatten(), s.flatten())).to(torch::kDouble);
      numerator_add = numerator_add.defined() ? numerator_add + dot : dot;
      s.add_(grad, dlr);
      const torch::Tensor sq = torch::dot(s.flatten(), s.flatten()).to(torch::kDouble);
      s_sq = s_sq.defined() ? s_sq + sq : sq;
    }
  }
  if (!s_sq.defined()) return loss;
  g.numerator(g.numerator() + numerator_add.item<double>());
  const double s_norm_sq = s_sq.item<double>();
  if (s_norm_sq == 0.0) return loss;

  const double d_hat = 2.0 * g.numerator() / std::sqrt(s_norm_sq);
  g.d(std::max(d, std::min(d_hat, d * g.growth_rate())));

  for (auto& group : param_groups_) {
    for (auto& p : group.params()) {
      auto it = state_.find(param_key(p));
      if (it == state_.end()) continue;
      const auto& st = static_cast<const DAdaptSGDParamState&>(*it->second);
      p.copy_(st.x0() - st.s());
    }
  }
  g.k(g.k() + 1);
  return loss;
}

void DAdaptSGD::save(torch::serialize::OutputArchive& archive) const {
  torch::optim::serialize<DAdaptSGDParamState, DAdaptSGDOptions>(archive, *this);
}

void DAdaptSGD::load(torch::serialize::InputArchive& archive) {
  // torch's loader restores per-parameter state only; the group options carry this optimiser's
  // adaptive state, so read them back too.
  torch::optim::serialize<DAdaptSGDParamState, DAdaptSGDOptions>(archive, *this);
  torch::serialize::InputArchive groups_archive;
  archive.read("param_groups", groups_archive);
  std::vector<std::pair<std::vector<std::string>, std::unique_ptr<torch::optim::OptimizerOptions>>>
      saved;
  torch::optim::detail::serialize<DAdaptSGDOptions>(groups_archive, saved);
  for (size_t i = 0; i < saved.size() && i < param_groups_.size(); ++i) {
    check_options(static_cast<const DAdaptSGDOptions&>(*saved[i].second));
    param_groups_[i].set_options(std::move(saved[i].second));
  }
}

}  // namespace ego3dpose::model
