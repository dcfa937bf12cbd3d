// Tests for gmap/nn/optim/adamw.hpp against a plain reference written from the algorithm
// (Loshchilov & Hutter 2019, Algorithm 2, in PyTorch's form), in long double.
#include "gmap/nn/optim/adamw.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <random>
#include <string>
#include <vector>

#include "error_check.hpp"
#include "gmap/core/tolerance.hpp"

// ---- allocation counter (to check that step() does not allocate) ----
// GCC 12 flags free() inside a replaced operator delete as "mismatched" once it inlines the
// replaced operator new (which calls malloc): a false positive for replacement functions.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
namespace {
std::atomic<long> g_allocations{0};
}
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

template class gmap::nn::AdamW<float>;
template class gmap::nn::AdamW<double>;

namespace {

// A parameter block owning its storage, handing out gmap::nn::Parameter views.
template <class Scalar>
struct Block {
  std::string name;
  gmap::RowMatrix<Scalar> value, grad;
  bool trainable = true;
  gmap::nn::Parameter<Scalar> view() {
    return {name,
            Eigen::Map<gmap::RowMatrix<Scalar>>(value.data(), value.rows(), value.cols()),
            Eigen::Map<gmap::RowMatrix<Scalar>>(grad.data(), grad.rows(), grad.cols()),
            {value.rows(), value.cols()},
            trainable};
  }
};

template <class Scalar>
std::vector<Block<Scalar>> make_blocks(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n;
  std::vector<Block<Scalar>> blocks;
  const int shapes[][2] = {{3, 4}, {1, 4}, {5, 1}, {2, 2}};
  for (int k = 0; k < 4; ++k) {
    Block<Scalar> b;
    b.name = std::to_string(k);
    b.name.insert(0, 1, 'p');
    b.value.resize(shapes[k][0], shapes[k][1]);
    b.grad.setZero(shapes[k][0], shapes[k][1]);
    for (Eigen::Index i = 0; i < b.value.size(); ++i) b.value.data()[i] = Scalar(n(rng));
    blocks.push_back(std::move(b));
  }
  return blocks;
}

template <class Scalar>
std::vector<gmap::nn::Parameter<Scalar>> views(std::vector<Block<Scalar>>& blocks) {
  std::vector<gmap::nn::Parameter<Scalar>> v;
  for (auto& b : blocks) v.push_back(b.view());
  return v;
}

// The reference: one parameter entry, the textbook form with m̂ and v̂.
struct RefEntry {
  long double p, m = 0, v = 0, vmax = 0;
};
void reference_step(RefEntry& e, long double g, int t, const gmap::nn::AdamWOptions& o) {
  e.p -= (long double)o.lr * o.weight_decay * e.p;  // decoupled decay, before the update
  e.m = o.beta1 * e.m + (1 - (long double)o.beta1) * g;
  e.v = o.beta2 * e.v + (1 - (long double)o.beta2) * g * g;
  const long double m_hat = e.m / (1 - std::pow((long double)o.beta1, t));
  long double v_used = e.v;
  if (o.amsgrad) v_used = e.vmax = std::max(e.vmax, e.v);  // PyTorch takes the max of raw v
  const long double v_hat = v_used / (1 - std::pow((long double)o.beta2, t));
  e.p -= o.lr * m_hat / (std::sqrt(v_hat) + o.eps);
}

// Deterministic gradient sequence: a smooth function of (step, index) plus the parameter.
double gradient_at(int t, int block, Eigen::Index i, double p) {
  return std::sin(0.7 * t + 1.3 * block + 0.37 * double(i)) * (1.0 + 0.1 * block) + 0.5 * p;
}

template <class T>
class AdamWTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(AdamWTest, Scalars);

TYPED_TEST(AdamWTest, MatchesTheReferenceOverManySteps) {
  using Scalar = TypeParam;
  for (bool amsgrad : {false, true}) {
    gmap::nn::AdamWOptions o;
    o.lr = 3e-3;
    o.weight_decay = 0.05;
    o.amsgrad = amsgrad;
    auto blocks = make_blocks<Scalar>(11);
    std::vector<std::vector<RefEntry>> ref(blocks.size());
    for (std::size_t b = 0; b < blocks.size(); ++b)
      for (Eigen::Index i = 0; i < blocks[b].value.size(); ++i)
        ref[b].push_back(RefEntry{(long double)blocks[b].value.data()[i]});
    gmap::nn::AdamW<Scalar> opt(views(blocks), o);
    const int steps = 60;
    double max_err = 0;
    for (int t = 1; t <= steps; ++t) {
      if (t == 30) opt.set_lr(o.lr = 1e-2);  // a schedule changing lr between steps
      for (std::size_t b = 0; b < blocks.size(); ++b)
        for (Eigen::Index i = 0; i < blocks[b].value.size(); ++i) {
          // Both sides see the same gradient, rounded to Scalar as the layer would produce it.
          const Scalar g = Scalar(gradient_at(t, int(b), i, double(blocks[b].value.data()[i])));
          blocks[b].grad.data()[i] = g;
          reference_step(ref[b][std::size_t(i)], (long double)g, t, o);
        }
      opt.step();
      EXPECT_EQ(opt.steps(), t);
      for (std::size_t b = 0; b < blocks.size(); ++b)
        for (Eigen::Index i = 0; i < blocks[b].value.size(); ++i) {
          const double err =
              std::abs(double(blocks[b].value.data()[i]) - double(ref[b][std::size_t(i)].p));
          max_err = std::max(max_err, err);
          // Each step changes p by at most ~lr, computed with a handful of roundings of
          // magnitude ≤ |p| ≈ 1: allow 16 eps per step of accumulated rounding.
          ASSERT_LE(err, 16.0 * t * gmap::tol<Scalar>::eps() *
                             (1 + std::abs(double(ref[b][std::size_t(i)].p))))
              << "amsgrad=" << amsgrad << " step " << t << " block " << b << " entry " << i;
        }
      // The moments agree too.
      const auto& m = opt.state()[1].exp_avg;
      EXPECT_NEAR(double(m(0, 2)), double(ref[1][2].m), 64 * gmap::tol<Scalar>::eps());
    }
    EXPECT_LT(max_err, 1e-2);  // sanity: the comparison above was not vacuous
  }
}

TYPED_TEST(AdamWTest, WeightDecayIsDecoupledFromTheMoments) {
  using Scalar = TypeParam;
  auto blocks = make_blocks<Scalar>(3);
  const auto initial = blocks[0].value;
  gmap::nn::AdamWOptions o;
  o.lr = 0.1;
  o.weight_decay = 0.5;
  gmap::nn::AdamW<Scalar> opt(views(blocks), o);
  for (int t = 0; t < 5; ++t) opt.step();  // zero gradients: only the decay acts
  const double factor = std::pow(1.0 - 0.1 * 0.5, 5);
  for (Eigen::Index i = 0; i < initial.size(); ++i)
    EXPECT_NEAR(double(blocks[0].value.data()[i]), factor * double(initial.data()[i]),
                8 * gmap::tol<Scalar>::eps());
  // Adam with L2 regularization would have fed λp into m and v; AdamW leaves them at zero.
  EXPECT_EQ(opt.state()[0].exp_avg.norm(), Scalar(0));
  EXPECT_EQ(opt.state()[0].exp_avg_sq.norm(), Scalar(0));
}

TYPED_TEST(AdamWTest, ExcludedParametersGetNoWeightDecay) {
  using Scalar = TypeParam;
  auto blocks = make_blocks<Scalar>(4);
  blocks[1].name = "fc.bias";
  blocks[3].name = "cls_token";
  auto params = views(blocks);
  params[2].shape = {5};  // a 1-D parameter (e.g. a norm weight)
  gmap::nn::AdamWOptions o;
  o.lr = 0.1;
  o.weight_decay = 0.5;
  gmap::nn::AdamW<Scalar> opt(params, o);
  opt.exclude_from_weight_decay(gmap::nn::point_mae_no_weight_decay<Scalar>);
  EXPECT_TRUE(opt.decays(0));
  EXPECT_FALSE(opt.decays(1));
  EXPECT_FALSE(opt.decays(2));
  EXPECT_FALSE(opt.decays(3));
  const auto before0 = blocks[0].value, before1 = blocks[1].value, before3 = blocks[3].value;
  opt.step();  // zero gradients: only decay could act
  EXPECT_TRUE(blocks[0].value.isApprox(before0 * Scalar(1 - 0.05)));
  EXPECT_EQ(blocks[1].value, before1);
  EXPECT_EQ(blocks[3].value, before3);
  // The rule itself, on names and shapes.
  gmap::RowMatrix<Scalar> m(2, 2);
  auto param = [&](std::string name, std::vector<std::int64_t> shape) {
    return gmap::nn::Parameter<Scalar>{name, {m.data(), 2, 2}, {m.data(), 2, 2}, shape, true};
  };
  EXPECT_FALSE(gmap::nn::point_mae_no_weight_decay(param("blocks.0.attn.qkv.weight", {2, 2})));
  EXPECT_TRUE(gmap::nn::point_mae_no_weight_decay(param("blocks.0.attn.qkv.bias", {2, 2})));
  EXPECT_TRUE(gmap::nn::point_mae_no_weight_decay(param("norm.weight", {4})));
  EXPECT_TRUE(gmap::nn::point_mae_no_weight_decay(param("mask_token", {1, 1, 4})));
  EXPECT_TRUE(gmap::nn::point_mae_no_weight_decay(param("bn.num_batches_tracked", {})));
  EXPECT_FALSE(gmap::nn::point_mae_no_weight_decay(param("encoder.conv.weight", {2, 2, 1})));
}

TYPED_TEST(AdamWTest, MinimizesAQuadratic) {
  using Scalar = TypeParam;
  Block<Scalar> b;
  b.name = "x";
  b.value = gmap::RowMatrix<Scalar>::Constant(1, 4, Scalar(5));
  b.grad = gmap::RowMatrix<Scalar>::Zero(1, 4);
  const gmap::RowMatrix<Scalar> target =
      (gmap::RowMatrix<Scalar>(1, 4) << 1, -2, 0.5, 0).finished();
  gmap::nn::AdamWOptions o;
  o.lr = 0.05;
  o.weight_decay = 0;
  gmap::nn::AdamW<Scalar> opt({b.view()}, o);
  for (int t = 0; t < 2000; ++t) {
    b.grad = Scalar(2) * (b.value - target);  // d/dx |x - target|²
    opt.step();
  }
  EXPECT_LT((b.value - target).norm(), Scalar(1e-2));
}

TYPED_TEST(AdamWTest, SkipsBuffersAndZeroesGradients) {
  using Scalar = TypeParam;
  auto blocks = make_blocks<Scalar>(5);
  blocks[2].trainable = false;
  blocks[2].grad.resize(0, 0);  // buffers have no gradient
  const auto frozen = blocks[2].value;
  for (auto& b : blocks)
    if (b.trainable) b.grad.setConstant(Scalar(0.3));
  gmap::nn::AdamW<Scalar> opt(views(blocks), {});
  opt.step();
  EXPECT_EQ(blocks[2].value, frozen);
  EXPECT_EQ(opt.state()[2].exp_avg.size(), 0);
  EXPECT_EQ(blocks[0].grad(0, 0), Scalar(0.3));  // step() does not clear gradients
  opt.zero_grad();
  for (auto& b : blocks)
    EXPECT_EQ(b.grad.size() == 0 ? Scalar(0) : b.grad.cwiseAbs().maxCoeff(), Scalar(0));
}

TYPED_TEST(AdamWTest, StepDoesNotAllocate) {
  using Scalar = TypeParam;
  auto blocks = make_blocks<Scalar>(9);
  for (auto& b : blocks) b.grad.setConstant(Scalar(0.1));
  gmap::nn::AdamWOptions o;
  o.amsgrad = true;
  gmap::nn::AdamW<Scalar> opt(views(blocks), o);
  opt.step();
  const long before = g_allocations.load();
  for (int t = 0; t < 10; ++t) opt.step();
  opt.zero_grad();
  EXPECT_EQ(g_allocations.load(), before);
}

TYPED_TEST(AdamWTest, RejectsBadOptionsAndShapes) {
  using Scalar = TypeParam;
  auto blocks = make_blocks<Scalar>(1);
  auto bad = [&](auto mutate, const std::string& why) {
    gmap::nn::AdamWOptions o;
    mutate(o);
    gmap::test::expect_error([&] { gmap::nn::AdamW<Scalar>(views(blocks), o); }, "AdamW", why);
  };
  bad([](auto& o) { o.lr = -1; }, "lr = -1 must be finite and >= 0");
  bad([](auto& o) { o.lr = NAN; }, "must be finite and >= 0");
  bad([](auto& o) { o.beta1 = 1.0; }, "betas (1, 0.999) must lie in [0, 1)");
  bad([](auto& o) { o.beta2 = -0.1; }, "betas (0.9, -0.1) must lie in [0, 1)");
  bad([](auto& o) { o.eps = -1e-8; }, "eps = -1e-08 must be finite and >= 0");
  bad([](auto& o) { o.weight_decay = -0.1; }, "weight_decay = -0.1 must be finite and >= 0");
  blocks[1].grad.resize(2, 2);
  try {
    gmap::nn::AdamW<Scalar> opt(views(blocks), {});
    FAIL();
  } catch (const gmap::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[gmap] AdamW: parameter 'p1'"), std::string::npos)
        << e.what();
  }
  blocks = make_blocks<Scalar>(1);
  gmap::nn::AdamW<Scalar> opt(views(blocks), {});
  gmap::test::expect_error([&] { opt.set_lr(-1); }, "AdamW::set_lr",
                           "lr = -1 must be finite and >= 0");
  gmap::test::expect_error([&] { opt.set_lr(INFINITY); }, "AdamW::set_lr",
                           "lr = inf must be finite and >= 0");
  gmap::test::expect_error([&] { opt.set_steps(-1); }, "AdamW::set_steps", "steps = -1 < 0");
  opt.set_lr(0.5);
  EXPECT_EQ(opt.lr(), 0.5);
  opt.set_steps(7);
  EXPECT_EQ(opt.steps(), 7);
  EXPECT_EQ(opt.parameters().size(), 4u);
}

}  // namespace
