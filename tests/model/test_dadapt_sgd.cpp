// D-Adaptation SGD (reference §7): convergence on problems with a known minimiser, the d schedule,
// the lr multiplier, and exact resumption from a saved state.
#include <cmath>
#include <sstream>
#include <vector>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <ego3dpose/model/nn/dadapt_sgd.hpp>

namespace ego3dpose::model {
namespace {

// f(x) = ½ (x − x*)ᵀ diag(a) (x − x*), curvatures a in [1, 1.5]: minimiser x*, minimum 0.
struct Quadratic {
  torch::Tensor a;
  torch::Tensor x_star;
  Quadratic() {
    torch::manual_seed(5);
    a = 1.0 + 0.5 * torch::rand({12}, torch::kDouble);
    x_star = 3.0 * torch::randn({12}, torch::kDouble);
  }
  torch::Tensor operator()(const torch::Tensor& x) const {
    return 0.5 * (a * (x - x_star).pow(2)).sum();
  }
};

torch::Tensor step_on(DAdaptSGD& opt, const torch::Tensor& x,
                      const std::function<torch::Tensor(const torch::Tensor&)>& f) {
  return opt.step([&] {
    opt.zero_grad();
    torch::Tensor loss = f(x);
    loss.backward();
    return loss;
  });
}

TEST(DAdaptSGD, ConvergesToTheMinimiserOfAQuadratic) {
  const Quadratic f;
  torch::Tensor x = torch::zeros({12}, torch::kDouble).requires_grad_(true);
  DAdaptSGD opt({x}, DAdaptSGDOptions(1.0));
  EXPECT_EQ(opt.d(), 1e-6);
  // d starts at 1e-6 and may grow ×1.02 per step, so ≈ 700 steps pass before the step size
  // reaches the problem's scale (‖x0 − x*‖ ≈ 10); then it converges like gradient descent.
  for (int i = 0; i < 1200; ++i)
    step_on(opt, x, f);
  EXPECT_LT((x.detach() - f.x_star).norm().item<double>(), 1e-6);
  EXPECT_EQ(opt.steps(), 1200);
  // D-Adaptation's d is a lower bound on the distance to the solution.
  EXPECT_GT(opt.d(), 1.0);
  EXPECT_LE(opt.d(), (f.x_star).norm().item<double>() * (1.0 + 1e-9));
}

TEST(DAdaptSGD, ConvergesInFloat32LikeTheNetworks) {
  const Quadratic f;
  torch::Tensor x = torch::zeros({12}, torch::kFloat).requires_grad_(true);
  DAdaptSGD opt({x});
  const auto f32 = [&f](const torch::Tensor& v) { return f(v.to(torch::kDouble)); };
  for (int i = 0; i < 1200; ++i)
    step_on(opt, x, f32);
  EXPECT_EQ(x.scalar_type(), torch::kFloat);
  EXPECT_LT((x.detach().to(torch::kDouble) - f.x_star).norm().item<double>(), 1e-4);
}

TEST(DAdaptSGD, SolvesLeastSquares) {
  // A linear regression y = X w + noise; the least-squares solution solves the normal equations.
  torch::manual_seed(9);
  const int64_t n = 256;
  const torch::Tensor X = torch::randn({n, 6}, torch::kDouble);
  const torch::Tensor y =
      X.matmul(torch::tensor({1.5, -2.0, 0.5, 3.0, -1.0, 0.25}, torch::kDouble)) +
      0.1 * torch::randn({n}, torch::kDouble);
  const torch::Tensor w_ls = torch::linalg_solve(X.t().matmul(X), X.t().matmul(y));
  torch::Tensor w = torch::zeros({6}, torch::kDouble).requires_grad_(true);
  torch::Tensor b = torch::zeros({1}, torch::kDouble).requires_grad_(true);  // second parameter
  DAdaptSGD opt({w, b});
  const auto loss = [&](const torch::Tensor&) { return 0.5 * (X.matmul(w) + b - y).pow(2).mean(); };
  for (int i = 0; i < 1500; ++i)
    step_on(opt, w, loss);
  // With the intercept b also free, the optimum has b ≈ the residual mean; compare the joint
  // solution of [X 1].
  const torch::Tensor Xa = torch::cat({X, torch::ones({n, 1}, torch::kDouble)}, 1);
  const torch::Tensor wa = torch::linalg_solve(Xa.t().matmul(Xa), Xa.t().matmul(y));
  EXPECT_LT((w.detach() - wa.slice(0, 0, 6)).abs().max().item<double>(), 1e-5);
  EXPECT_NEAR(b.item<double>(), wa[6].item<double>(), 1e-5);
  EXPECT_LT((w.detach() - w_ls).abs().max().item<double>(), 0.05);  // b is small
}

TEST(DAdaptSGD, DNeverDecreasesAndGrowsAtMostByTheGrowthRate) {
  const Quadratic f;
  torch::Tensor x = torch::zeros({12}, torch::kDouble).requires_grad_(true);
  DAdaptSGD opt({x});
  double previous = opt.d();
  int grew = 0;
  for (int i = 0; i < 1000; ++i) {
    step_on(opt, x, f);
    EXPECT_GE(opt.d(), previous) << "step " << i;
    EXPECT_LE(opt.d(), previous * 1.02 * (1.0 + 1e-12)) << "step " << i;
    if (opt.d() > previous) ++grew;
    previous = opt.d();
  }
  EXPECT_GT(grew, 500);  // it did adapt, most of the time at the full rate
  // Another growth rate bounds the growth by that rate.
  torch::Tensor z = torch::zeros({12}, torch::kDouble).requires_grad_(true);
  DAdaptSGD fast({z}, DAdaptSGDOptions(1.0).growth_rate(1.5));
  double last = fast.d();
  double max_ratio = 0.0;
  for (int i = 0; i < 30; ++i) {
    step_on(fast, z, f);
    max_ratio = std::max(max_ratio, fast.d() / last);
    last = fast.d();
  }
  EXPECT_NEAR(max_ratio, 1.5, 1e-9);
}

TEST(DAdaptSGD, ZeroLrMultiplierLeavesParametersUnchanged) {
  const Quadratic f;
  torch::Tensor x = torch::zeros({12}, torch::kDouble).requires_grad_(true);
  DAdaptSGD opt({x}, DAdaptSGDOptions(0.0));
  for (int i = 0; i < 5; ++i)
    step_on(opt, x, f);
  EXPECT_TRUE(torch::equal(x.detach(), torch::zeros({12}, torch::kDouble)));
  EXPECT_EQ(opt.steps(), 0);  // ‖s‖ = 0: no step counted

  // After real progress, a multiplier of 0 (the schedule's end) freezes the parameters.
  opt.param_groups()[0].options().set_lr(1.0);
  for (int i = 0; i < 800; ++i)
    step_on(opt, x, f);
  const torch::Tensor before = x.detach().clone();
  EXPECT_GT((before).norm().item<double>(), 1.0);
  opt.param_groups()[0].options().set_lr(0.0);
  for (int i = 0; i < 5; ++i)
    step_on(opt, x, f);
  EXPECT_TRUE(torch::equal(x.detach(), before));
}

TEST(DAdaptSGD, GroupLrScalesOnlyItsGroup) {
  torch::Tensor a = torch::zeros({3}, torch::kDouble).requires_grad_(true);
  torch::Tensor b = torch::zeros({3}, torch::kDouble).requires_grad_(true);
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(std::vector<torch::Tensor>{a});
  groups.emplace_back(std::vector<torch::Tensor>{b},
                      std::make_unique<DAdaptSGDOptions>(DAdaptSGDOptions(0.0)));
  DAdaptSGD opt(std::move(groups));
  const torch::Tensor target = torch::tensor({1.0, 2.0, 3.0}, torch::kDouble);
  for (int i = 0; i < 900; ++i) {
    opt.step([&] {
      opt.zero_grad();
      torch::Tensor loss = (a - target).pow(2).sum() + (b - target).pow(2).sum();
      loss.backward();
      return loss;
    });
  }
  EXPECT_LT((a.detach() - target).norm().item<double>(), 1e-3);
  EXPECT_TRUE(torch::equal(b.detach(), torch::zeros({3}, torch::kDouble)));
}

TEST(DAdaptSGD, StepReturnsTheClosureLossAndSkipsAZeroFirstGradient) {
  torch::Tensor x = torch::zeros({4}, torch::kDouble).requires_grad_(true);
  DAdaptSGD opt({x});
  // At x = x* the first gradient is 0: nothing to normalise by, so nothing happens.
  const torch::Tensor l0 = opt.step([&] {
    opt.zero_grad();
    torch::Tensor loss = x.pow(2).sum();
    loss.backward();
    return loss;
  });
  EXPECT_EQ(l0.item<double>(), 0.0);
  EXPECT_EQ(opt.steps(), 0);
  EXPECT_EQ(opt.g0_norm(), 0.0);
  const torch::Tensor target = torch::full({4}, 2.0, torch::kDouble);
  const torch::Tensor l1 = opt.step([&] {
    opt.zero_grad();
    torch::Tensor loss = (x - target).pow(2).sum();
    loss.backward();
    return loss;
  });
  EXPECT_EQ(l1.item<double>(), 16.0);
  EXPECT_EQ(opt.steps(), 1);
  EXPECT_NEAR(opt.g0_norm(), 8.0, 1e-12);  // ‖2·(x − target)‖ = ‖(−4, −4, −4, −4)‖
  // The first step moves by dlr·g = (d0/‖g‖)·g: a step of length d0 toward the target.
  EXPECT_NEAR(x.detach().norm().item<double>(), 1e-6, 1e-15);
}

TEST(DAdaptSGD, SaveLoadContinueEqualsUninterruptedRun) {
  const Quadratic f;
  const auto make_params = [] {
    torch::manual_seed(1);
    return std::vector<torch::Tensor>{torch::randn({8}, torch::kDouble).requires_grad_(true),
                                      torch::randn({4}, torch::kDouble).requires_grad_(true)};
  };
  const auto loss_of = [&f](const std::vector<torch::Tensor>& p) {
    return f(torch::cat({p[0], p[1]}));
  };
  const auto run = [&](DAdaptSGD& opt, std::vector<torch::Tensor>& p, int steps) {
    for (int i = 0; i < steps; ++i) {
      opt.step([&] {
        opt.zero_grad();
        torch::Tensor loss = loss_of(p);
        loss.backward();
        return loss;
      });
    }
  };
  // Uninterrupted: 300 + 200 steps.
  std::vector<torch::Tensor> ref = make_params();
  DAdaptSGD ref_opt(ref);
  run(ref_opt, ref, 300);
  // Interrupted after 300: save the optimiser (and the parameter values), rebuild, load, go on.
  std::vector<torch::Tensor> first = make_params();
  DAdaptSGD first_opt(first);
  run(first_opt, first, 300);
  std::stringstream saved;
  torch::save(first_opt, saved);
  run(ref_opt, ref, 200);

  std::vector<torch::Tensor> resumed = make_params();
  {
    torch::NoGradGuard no_grad;
    for (size_t i = 0; i < resumed.size(); ++i)
      resumed[i].copy_(first[i]);
  }
  DAdaptSGD resumed_opt(resumed);
  torch::load(resumed_opt, saved);
  EXPECT_EQ(resumed_opt.d(), first_opt.d());
  EXPECT_EQ(resumed_opt.numerator(), first_opt.numerator());
  EXPECT_EQ(resumed_opt.g0_norm(), first_opt.g0_norm());
  EXPECT_EQ(resumed_opt.steps(), 300);
  run(resumed_opt, resumed, 200);
  for (size_t i = 0; i < ref.size(); ++i) {
    EXPECT_TRUE(torch::equal(resumed[i].detach(), ref[i].detach())) << "parameter " << i;
  }
  EXPECT_EQ(resumed_opt.d(), ref_opt.d());
  EXPECT_EQ(resumed_opt.steps(), ref_opt.steps());

  // A fresh optimiser that is not loaded starts over (d back at d0) and so diverges from the run.
  std::vector<torch::Tensor> restarted = make_params();
  {
    torch::NoGradGuard no_grad;
    for (size_t i = 0; i < restarted.size(); ++i)
      restarted[i].copy_(first[i]);
  }
  DAdaptSGD restarted_opt(restarted);
  run(restarted_opt, restarted, 200);
  EXPECT_FALSE(torch::equal(restarted[0].detach(), ref[0].detach()));
}

TEST(DAdaptSGD, RejectsBadOptions) {
  torch::Tensor x = torch::zeros({2}).requires_grad_(true);
  EXPECT_THROW(DAdaptSGD({x}, DAdaptSGDOptions(-1.0)), std::invalid_argument);
  EXPECT_THROW(DAdaptSGD({x}, DAdaptSGDOptions(1.0).growth_rate(0.9)), std::invalid_argument);
  EXPECT_THROW(DAdaptSGD({x}, DAdaptSGDOptions(1.0).d0(0.0)), std::invalid_argument);
}

}  // namespace
}  // namespace ego3dpose::model
