// libtorch parity for the parameter-set tools (one TU, libtorch headers compile slowly):
//  - gmap::nn::AdamW against torch::optim::AdamW over many steps (float and double, amsgrad,
//    a learning-rate change between steps);
//  - gmap::nn::clip_grad_norm against torch::nn::utils::clip_grad_norm_;
//  - a state_dict written from libtorch modules with libtorch's own tensor bytes (an independent
//    safetensors writer, tools/torch_safetensors) read by gmap::io::read_safetensors and loaded
//    by name with gmap::nn::load_state_dict.
#include <gtest/gtest.h>
#include <torch/torch.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "gmap/core/tolerance.hpp"
#include "gmap/io/safetensors.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/optim/clip_grad_norm.hpp"
#include "gmap/nn/state_dict.hpp"
#include "torch_safetensors/torch_safetensors.hpp"

namespace {

template <class Scalar>
constexpr torch::ScalarType torch_type() {
  return sizeof(Scalar) == 8 ? torch::kDouble : torch::kFloat;
}

// gmap-side copies of libtorch tensors: each held as a row-major matrix (rows = size(0) or 1).
template <class Scalar>
struct Mirror {
  std::vector<gmap::RowMatrix<Scalar>> values, grads;
  std::vector<gmap::nn::Parameter<Scalar>> params;
  explicit Mirror(const std::vector<torch::Tensor>& ts) {
    values.reserve(ts.size());
    grads.reserve(ts.size());
    for (std::size_t i = 0; i < ts.size(); ++i) {
      const auto& t = ts[i];
      const Eigen::Index rows = t.dim() >= 2 ? t.size(0) : 1;
      const Eigen::Index cols = t.numel() / rows;
      values.emplace_back(rows, cols);
      grads.emplace_back(gmap::RowMatrix<Scalar>::Zero(rows, cols));
      copy(t, values.back());
      std::string name = std::to_string(i);
      name.insert(0, 1, 'p');
      params.push_back({name,
                        {values.back().data(), rows, cols},
                        {grads.back().data(), rows, cols},
                        std::vector<std::int64_t>(t.sizes().begin(), t.sizes().end()),
                        true});
    }
  }
  static void copy(const torch::Tensor& t, gmap::RowMatrix<Scalar>& m) {
    const torch::Tensor c = t.detach().to(torch_type<Scalar>()).contiguous();
    std::memcpy(m.data(), c.data_ptr(), std::size_t(m.size()) * sizeof(Scalar));
  }
};

// max |a - b| / (1 + |b|) between a libtorch tensor and its gmap mirror.
template <class Scalar>
double max_rel_diff(const torch::Tensor& t, const gmap::RowMatrix<Scalar>& m) {
  gmap::RowMatrix<Scalar> tm(m.rows(), m.cols());
  Mirror<Scalar>::copy(t, tm);
  return ((tm - m).array().abs() / (1 + tm.array().abs())).maxCoeff();
}

template <class T>
class TorchOptimTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(TorchOptimTest, Scalars);

TYPED_TEST(TorchOptimTest, AdamWMatchesLibtorchStepForStep) {
  using Scalar = TypeParam;
  for (bool amsgrad : {false, true}) {
    torch::manual_seed(1234);
    const auto opts = torch::TensorOptions().dtype(torch_type<Scalar>());
    std::vector<torch::Tensor> params = {torch::randn({8, 5}, opts), torch::randn({5}, opts),
                                         torch::randn({3, 4, 1}, opts)};
    for (auto& p : params) p.set_requires_grad(true);
    Mirror<Scalar> gm(params);
    gmap::nn::AdamWOptions o;
    o.lr = 2e-3;
    o.beta1 = 0.85;
    o.beta2 = 0.995;
    o.eps = 1e-7;
    o.weight_decay = 0.05;
    o.amsgrad = amsgrad;
    torch::optim::AdamW topt(params, torch::optim::AdamWOptions(o.lr)
                                         .betas({o.beta1, o.beta2})
                                         .eps(o.eps)
                                         .weight_decay(o.weight_decay)
                                         .amsgrad(o.amsgrad));
    gmap::nn::AdamW<Scalar> gopt(gm.params, o);
    const int steps = 40;
    double worst = 0;
    for (int t = 1; t <= steps; ++t) {
      if (t == 20) {  // a schedule changing lr between steps, on both sides
        static_cast<torch::optim::AdamWOptions&>(topt.param_groups()[0].options()).lr(1e-2);
        gopt.set_lr(1e-2);
      }
      for (std::size_t i = 0; i < params.size(); ++i) {
        // Gradients shrink over time so v decays and the step size varies.
        torch::Tensor g = torch::randn(params[i].sizes(), opts) * (1.0 / t) + 0.1;
        params[i].mutable_grad() = g;
        Mirror<Scalar>::copy(g, gm.grads[i]);
      }
      topt.step();
      gopt.step();
      for (std::size_t i = 0; i < params.size(); ++i) {
        // Same operations in the same order: a few roundings per step, accumulated.
        const double tolerance = 8.0 * t * gmap::tol<Scalar>::eps();
        const double diff = max_rel_diff(params[i], gm.values[i]);
        worst = std::max(worst, diff);
        ASSERT_LE(diff, tolerance) << "amsgrad=" << amsgrad << " step " << t << " parameter " << i;
      }
    }
    std::cout << "[ info     ] " << (sizeof(Scalar) == 8 ? "double" : "float")
              << " amsgrad=" << amsgrad << ": max |p_gmap - p_torch| / (1 + |p_torch|) over "
              << steps << " steps = " << worst << " (" << worst / gmap::tol<Scalar>::eps()
              << " eps)\n";
    // The moments too (torch keeps them in its per-parameter state).
    auto& state = static_cast<torch::optim::AdamWParamState&>(
        *topt.state().at(c10::guts::to_string(params[0].unsafeGetTensorImpl())));
    EXPECT_LE(max_rel_diff(state.exp_avg(), gopt.state()[0].exp_avg),
              64 * gmap::tol<Scalar>::eps());
    EXPECT_LE(max_rel_diff(state.exp_avg_sq(), gopt.state()[0].exp_avg_sq),
              64 * gmap::tol<Scalar>::eps());
    EXPECT_EQ(state.step(), steps);
    EXPECT_EQ(gopt.steps(), steps);
  }
}

TYPED_TEST(TorchOptimTest, WeightDecayExclusionMatchesTwoLibtorchParamGroups) {
  using Scalar = TypeParam;
  torch::manual_seed(77);
  const auto opts = torch::TensorOptions().dtype(torch_type<Scalar>());
  std::vector<torch::Tensor> params = {torch::randn({6, 4}, opts), torch::randn({4}, opts)};
  for (auto& p : params) p.set_requires_grad(true);
  Mirror<Scalar> gm(params);  // p1 has shape (4): excluded by the Point-MAE rule
  gmap::nn::AdamWOptions o;
  o.lr = 1e-2;
  o.weight_decay = 0.3;
  gmap::nn::AdamW<Scalar> gopt(gm.params, o);
  gopt.exclude_from_weight_decay(gmap::nn::point_mae_no_weight_decay<Scalar>);
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(std::vector<torch::Tensor>{params[0]},
                      std::make_unique<torch::optim::AdamWOptions>(
                          torch::optim::AdamWOptions(o.lr).weight_decay(o.weight_decay)));
  groups.emplace_back(std::vector<torch::Tensor>{params[1]},
                      std::make_unique<torch::optim::AdamWOptions>(
                          torch::optim::AdamWOptions(o.lr).weight_decay(0.0)));
  torch::optim::AdamW topt(std::move(groups));
  for (int t = 1; t <= 25; ++t) {
    for (std::size_t i = 0; i < params.size(); ++i) {
      torch::Tensor g = torch::randn(params[i].sizes(), opts);
      params[i].mutable_grad() = g;
      Mirror<Scalar>::copy(g, gm.grads[i]);
    }
    topt.step();
    gopt.step();
    for (std::size_t i = 0; i < params.size(); ++i)
      ASSERT_LE(max_rel_diff(params[i], gm.values[i]), 8.0 * t * gmap::tol<Scalar>::eps())
          << "step " << t << " parameter " << i;
  }
}

TYPED_TEST(TorchOptimTest, ClipGradNormMatchesLibtorch) {
  using Scalar = TypeParam;
  for (double norm_type : {2.0, 1.0, 3.0, double(INFINITY)}) {
    for (double max_norm : {0.5, 100.0}) {
      torch::manual_seed(99);
      const auto opts = torch::TensorOptions().dtype(torch_type<Scalar>());
      std::vector<torch::Tensor> params = {torch::randn({6, 7}, opts), torch::randn({7}, opts)};
      Mirror<Scalar> gm(params);
      for (std::size_t i = 0; i < params.size(); ++i) {
        params[i].set_requires_grad(true);
        torch::Tensor g = torch::randn(params[i].sizes(), opts);
        params[i].mutable_grad() = g;
        Mirror<Scalar>::copy(g, gm.grads[i]);
      }
      const double total_torch = torch::nn::utils::clip_grad_norm_(params, max_norm, norm_type);
      const Scalar total = gmap::nn::clip_grad_norm(gm.params, max_norm, norm_type);
      const double rtol = 32 * gmap::tol<Scalar>::eps();
      EXPECT_NEAR(double(total), total_torch, rtol * total_torch) << norm_type;
      for (std::size_t i = 0; i < params.size(); ++i)
        EXPECT_LE(max_rel_diff(params[i].grad(), gm.grads[i]), rtol) << norm_type << " " << i;
    }
  }
}

struct TorchModel : torch::nn::Module {
  torch::nn::Conv1d conv{torch::nn::Conv1dOptions(3, 5, 1)};
  torch::nn::BatchNorm1d bn{5};
  torch::nn::LayerNorm norm{torch::nn::LayerNormOptions({5})};
  torch::nn::Linear fc{5, 4};
  TorchModel() {
    register_module("conv", conv);
    register_module("bn", bn);
    register_module("norm", norm);
    register_module("fc", fc);
  }
};

TEST(TorchSafetensors, LibtorchWrittenStateDictLoadsByName) {
  torch::manual_seed(5);
  TorchModel model;
  model.train();
  model.bn->forward(model.conv->forward(torch::randn({2, 3, 7})));  // running stats, counter
  model.bn->forward(model.conv->forward(torch::randn({2, 3, 7})));
  {
    torch::NoGradGuard no_grad;
    model.norm->weight.uniform_(0.5, 1.5);  // not the default ones
    model.norm->bias.normal_();
  }
  auto tensors = gmap_tools::torch_state_dict(model, "encoder.");
  // Every dtype the reader converts, with values from libtorch's own conversions.
  const torch::Tensor base = torch::randn({3, 2}, torch::kDouble) * 3;
  tensors.emplace_back("extra.f16", base.to(torch::kHalf));
  tensors.emplace_back("extra.bf16", base.to(torch::kBFloat16));
  tensors.emplace_back("extra.f64", base);
  tensors.emplace_back("extra.i32", torch::arange(-3, 3, torch::kInt));
  tensors.emplace_back("extra.u8", torch::arange(250, 256, torch::kByte));
  tensors.emplace_back("extra.mask", base.gt(0));
  tensors.emplace_back("extra.scalar", torch::tensor(2.5, torch::kFloat).reshape({}));

  const auto path = std::filesystem::temp_directory_path() /
                    ("gmap_torch_state_dict_" + std::to_string(::getpid()) + ".safetensors");
  gmap_tools::write_safetensors_from_torch(path.string(), tensors, {{"format", "pt"}});
  gmap::io::Metadata meta;
  const gmap::io::TensorMap map = gmap::io::read_safetensors(path, &meta);
  std::filesystem::remove(path);
  EXPECT_EQ(meta.at("format"), "pt");
  ASSERT_EQ(map.size(), tensors.size());
  for (const auto& [name, t] : tensors) {
    SCOPED_TRACE(name);
    const auto it = map.find(name);
    ASSERT_NE(it, map.end());
    EXPECT_EQ(gmap::io::dtype_name(it->second.dtype),
              gmap_tools::safetensors_dtype(t.scalar_type()));
    EXPECT_EQ(it->second.shape, std::vector<std::int64_t>(t.sizes().begin(), t.sizes().end()));
    // libtorch's exact conversion to double is the oracle: values must be identical.
    const torch::Tensor d = t.detach().to(torch::kDouble).contiguous();
    ASSERT_EQ(it->second.values.size(), std::size_t(d.numel()));
    for (std::int64_t k = 0; k < d.numel(); ++k)
      ASSERT_EQ(it->second.values[std::size_t(k)], d.data_ptr<double>()[k]) << k;
  }
  EXPECT_EQ(map.at("encoder.bn.num_batches_tracked").values[0], 2.0);
  EXPECT_EQ(map.at("encoder.conv.weight").shape, (std::vector<std::int64_t>{5, 3, 1}));

  // Load the module's tensors by name into gmap parameters declared the way gmap's layers
  // declare them: Conv1d weight as a 5×3 (out, in) matrix, vectors as 1×C.
  struct Decl {
    std::string name;
    Eigen::Index rows, cols;
    std::vector<std::int64_t> shape;
    bool trainable;
  };
  const std::vector<Decl> decls = {{"conv.weight", 5, 3, {5, 3}, true},
                                   {"conv.bias", 1, 5, {5}, true},
                                   {"bn.weight", 1, 5, {5}, true},
                                   {"bn.bias", 1, 5, {5}, true},
                                   {"bn.running_mean", 1, 5, {5}, false},
                                   {"bn.running_var", 1, 5, {5}, false},
                                   {"bn.num_batches_tracked", 1, 1, {}, false},
                                   {"norm.weight", 1, 5, {5}, true},
                                   {"norm.bias", 1, 5, {5}, true},
                                   {"fc.weight", 4, 5, {4, 5}, true},
                                   {"fc.bias", 1, 4, {4}, true}};
  std::vector<gmap::RowMatrix<float>> values, grads;
  values.reserve(decls.size());
  grads.reserve(decls.size());
  std::vector<gmap::nn::Parameter<float>> params;
  for (const auto& d : decls) {
    values.emplace_back(gmap::RowMatrix<float>::Zero(d.rows, d.cols));
    grads.emplace_back(gmap::RowMatrix<float>::Zero(d.rows, d.cols));
    params.push_back({d.name,
                      {values.back().data(), d.rows, d.cols},
                      {grads.back().data(), d.rows, d.cols},
                      d.shape,
                      d.trainable});
  }
  const auto report =
      gmap::nn::load_state_dict(params, map, gmap::nn::LoadMode::Lenient, "encoder.");
  EXPECT_TRUE(report.ok()) << report.to_string();
  EXPECT_EQ(report.loaded.size(), decls.size());
  for (std::size_t i = 0; i < decls.size(); ++i) {
    const torch::Tensor t = model.named_parameters(true).contains(decls[i].name)
                                ? model.named_parameters()[decls[i].name]
                                : model.named_buffers()[decls[i].name];
    const torch::Tensor f = t.detach().to(torch::kFloat).contiguous().reshape({-1});
    for (Eigen::Index k = 0; k < values[i].size(); ++k)
      ASSERT_EQ(values[i].data()[k], f.data_ptr<float>()[k]) << decls[i].name << "[" << k << "]";
  }
  // Strict loading without the prefix names every tensor as unexpected and every parameter as
  // missing.
  try {
    gmap::nn::load_state_dict(params, map);
    FAIL();
  } catch (const gmap::runtime_error& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("missing (11): bn.bias"), std::string::npos) << w;
    EXPECT_NE(w.find("unexpected (18): encoder.bn.bias"), std::string::npos) << w;
  }
}

}  // namespace
