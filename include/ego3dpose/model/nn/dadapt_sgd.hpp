#pragma once
// D-Adaptation SGD (Defazio & Mishchenko; the facebookresearch/dadaptation 3.1 algorithm the
// reference pins, reference §7) as a torch::optim::Optimizer: dual averaging whose step size
// d·lr/‖g₀‖ adapts d from a lower bound on the distance to the solution.
//
// Only the configuration the reference trains with is implemented: momentum 0, weight decay 0.
// With momentum 0 the iterate is the dual-averaging point itself, x = x₀ − s.
//
// Per step, with the group's lr η (a scheduler's multiplier; 1.0 = the adapted step itself):
//   on the first step g₀ = ‖g‖₂ over every parameter with a gradient;
//   dlr = d·η/g₀;  numerator += dlr·⟨g, s⟩ (s before the update);  s += dlr·g;
//   d̂ = 2·numerator/‖s‖;  d = max(d, min(d̂, d·growth_rate));  x = x₀ − s;  k += 1.
// A step whose ‖s‖ is 0 changes nothing and does not count (k stays). A first gradient that is 0
// everywhere leaves g₀ unmeasured (the reference would divide by zero); the next step measures it.
//
// The adaptive state (d, numerator, g₀, k) is global to the optimiser, as in the reference; it
// lives in the first parameter group's options (like the reference's group dict) and is saved
// and restored by save()/load() together with each parameter's s and x₀, so training resumes
// exactly. Each group's lr scales that group's steps.
//
// Thread contract: thread-bound, like every torch optimiser.
// Internal to src/model and its tests; includes torch.

#include <memory>
#include <vector>

#include <torch/optim/optimizer.h>
#include <torch/serialize/archive.h>
#include <torch/types.h>

namespace ego3dpose::model {

struct DAdaptSGDOptions : public torch::optim::OptimizerCloneableOptions<DAdaptSGDOptions> {
  DAdaptSGDOptions(double lr = 1.0);  // NOLINT(google-explicit-constructor): torch's idiom
  TORCH_ARG(double, lr);
  TORCH_ARG(double, growth_rate) = 1.02;  // the reference's setting (the library's default is ∞)
  TORCH_ARG(double, d0) = 1e-6;
  // The adaptive state, written by step(); d starts at d0 on the first step.
  TORCH_ARG(double, d) = 0.0;
  TORCH_ARG(double, numerator) = 0.0;
  TORCH_ARG(double, g0_norm) = 0.0;
  TORCH_ARG(int64_t, k) = 0;

 public:
  void serialize(torch::serialize::InputArchive& archive) override;
  void serialize(torch::serialize::OutputArchive& archive) const override;
  double get_lr() const override;
  void set_lr(const double lr) override;
};

struct DAdaptSGDParamState
    : public torch::optim::OptimizerCloneableParamState<DAdaptSGDParamState> {
  TORCH_ARG(torch::Tensor, s);   // Σ dlr·g: the dual-averaging sum
  TORCH_ARG(torch::Tensor, x0);  // the parameter's value when it first got a gradient

 public:
  void serialize(torch::serialize::InputArchive& archive) override;
  void serialize(torch::serialize::OutputArchive& archive) const override;
};

class DAdaptSGD : public torch::optim::Optimizer {
 public:
  DAdaptSGD(std::vector<torch::optim::OptimizerParamGroup> param_groups,
            DAdaptSGDOptions defaults = {});
  explicit DAdaptSGD(std::vector<torch::Tensor> params, DAdaptSGDOptions defaults = {});

  // Runs `closure` (with gradients enabled) first when given and returns its loss.
  torch::Tensor step(LossClosure closure = nullptr) override;

  // Saves/loads every group's options (including the adaptive state) and per-parameter state.
  // load() needs an optimiser over the same parameter groups, in the same order.
  void save(torch::serialize::OutputArchive& archive) const override;
  void load(torch::serialize::InputArchive& archive) override;

  // The adaptive state (from the first group).
  double d() const;
  double numerator() const;
  double g0_norm() const;
  int64_t steps() const;  // k: the number of steps that updated the parameters

 private:
  DAdaptSGDOptions& global_state();
  const DAdaptSGDOptions& global_state() const;
};

}  // namespace ego3dpose::model
