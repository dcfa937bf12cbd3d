#include "gmap/nn/batch_norm.hpp"

#include <gtest/gtest.h>

#include "error_check.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;

template class gmap::nn::BatchNorm1d<float, Cpu>;
template class gmap::nn::BatchNorm1d<double, Reference>;

namespace {
auto fwd = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c); };
}  // namespace

TEST(BatchNorm1d, GradientCheckTrainAndEval) {
  for (bool train : {true, false}) {
    nn::BatchNorm1d<double, Reference> ref(4);
    nn::BatchNorm1d<double, Cpu> cpu(4);
    gmap::test_nn::randomize(ref, 1);
    gmap::test_nn::copy_parameters(cpu, ref);
    ref.train(train);
    cpu.train(train);
    gmap::test_nn::expect_gradients_match(ref, random_matrix(6, 4, 2), fwd, 3);
    gmap::test_nn::expect_gradients_match(cpu, random_matrix(6, 4, 2), fwd, 3);
  }
}

TEST(BatchNorm1d, TrainingForwardAndRunningStatisticsMatchPlainFormulas) {
  nn::BatchNorm1d<double> bn(3, 1e-5, 0.1);
  gmap::test_nn::randomize(bn, 4);
  const Md rm0 = bn.running_mean(), rv0 = bn.running_var();
  bn.train(true);
  const Md x = random_matrix(5, 3, 5, -2, 2);
  nn::BatchNorm1d<double>::Cache c;
  const Md y = bn.forward(x, c);
  for (int j = 0; j < 3; ++j) {
    double mean = 0, var = 0;
    for (int i = 0; i < 5; ++i) mean += x(i, j) / 5;
    for (int i = 0; i < 5; ++i) var += (x(i, j) - mean) * (x(i, j) - mean) / 5;
    for (int i = 0; i < 5; ++i)
      EXPECT_NEAR(y(i, j),
                  (x(i, j) - mean) / std::sqrt(var + 1e-5) * bn.weight()(0, j) + bn.bias()(0, j),
                  16 * gmap::tol<double>::eps());
    EXPECT_NEAR(bn.running_mean()(0, j), 0.9 * rm0(0, j) + 0.1 * mean,
                8 * gmap::tol<double>::eps());
    EXPECT_NEAR(bn.running_var()(0, j), 0.9 * rv0(0, j) + 0.1 * var * 5 / 4,
                8 * gmap::tol<double>::eps());
  }
  EXPECT_EQ(bn.num_batches_tracked(), 1.0);
  bn.train(false);
  bn.forward(x, c);
  EXPECT_EQ(bn.num_batches_tracked(), 1.0);  // evaluation leaves the statistics alone
}

TEST(BatchNorm1d, FoldIntoLinearMatchesEvaluationMode) {
  nn::Linear<double> lin(5, 4);
  nn::BatchNorm1d<double> bn(4);
  gmap::test_nn::randomize(lin, 6);
  gmap::test_nn::randomize(bn, 7);
  const Md x = random_matrix(9, 5, 8);
  nn::Linear<double>::Cache lc, fc;
  nn::BatchNorm1d<double>::Cache bc;
  const Md y = bn.forward(lin.forward(x, lc), bc);
  auto folded = nn::fold_batch_norm(lin, bn);
  const Md yf = folded.forward(x, fc);
  EXPECT_TRUE(gmap::testing::allclose(yf, y, 64 * gmap::tol<double>::eps(), 0).ok);
  nn::BatchNorm1d<double> wrong(3);
  gmap::test::expect_error([&] { nn::fold_batch_norm(lin, wrong); }, "fold_batch_norm",
                           "Linear has 4 outputs but BatchNorm1d has 3 channels");
}

TEST(BatchNorm1d, CpuMatchesReferenceAndFloatMatchesDouble) {
  for (bool train : {true, false}) {
    nn::BatchNorm1d<float, Reference> ref(32);
    nn::BatchNorm1d<float, Cpu> cpu(32);
    nn::BatchNorm1d<double, Cpu> dbl(32);
    gmap::test_nn::randomize(dbl, 9);
    gmap::test_nn::copy_parameters(ref, dbl);
    gmap::test_nn::copy_parameters(cpu, dbl);
    ref.train(train), cpu.train(train), dbl.train(train);
    const Md x = random_matrix(50, 32, 10);
    const double tol = gmap::tol<float>::eps_12();  // 50-row float reductions
    gmap::test_nn::expect_same_results(cpu, ref, x, fwd, fwd, tol, tol, 11);
    gmap::test_nn::expect_same_results(cpu, dbl, x, fwd, fwd, tol, tol, 11);
  }
}

TEST(BatchNorm1d, LoadParametersAndErrors) {
  gmap::io::TensorMap w;
  auto vec = [](double v) { return gmap::io::Tensor::from_matrix(Md::Constant(1, 2, v), {2}); };
  w["bn.weight"] = vec(2), w["bn.bias"] = vec(3), w["bn.running_mean"] = vec(4);
  nn::BatchNorm1d<float> bn(2);
  try {
    bn.load(w, "bn.");
    FAIL();
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bn.running_var"), std::string::npos) << e.what();
  }
  w["bn.running_var"] = vec(5);
  bn.load(w, "bn.");  // num_batches_tracked is optional, as in PyTorch
  EXPECT_EQ(bn.num_batches_tracked(), 0.0f);
  gmap::io::Tensor nbt;
  nbt.shape = {};
  nbt.values = {7};
  w["bn.num_batches_tracked"] = nbt;
  bn.load(w, "bn.");
  EXPECT_EQ(bn.num_batches_tracked(), 7.0f);
  EXPECT_EQ(bn.running_var()(0, 1), 5.0f);
  auto p = bn.parameters();
  ASSERT_EQ(p.size(), 5u);
  const char* names[] = {"bn.weight", "bn.bias", "bn.running_mean", "bn.running_var",
                         "bn.num_batches_tracked"};
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(p[i].name, names[i]);
    EXPECT_EQ(p[i].trainable, i < 2);
  }
  EXPECT_TRUE(p[4].shape.empty());
  nbt.shape = {2};
  nbt.values = {1, 2};
  w["bn.num_batches_tracked"] = nbt;
  using gmap::test::expect_error;
  expect_error<gmap::runtime_error>(
      [&] { bn.load(w, "bn."); }, "BatchNorm1d::load",
      "tensor 'bn.num_batches_tracked' has shape (2,), expected () (one value)");
  w["bn.num_batches_tracked"] = gmap::io::Tensor::from_matrix(Md::Zero(1, 1), {});
  w["bn.running_mean"] = gmap::io::Tensor::from_matrix(Md::Zero(1, 3), {2});
  expect_error<gmap::runtime_error>([&] { bn.load(w, "bn."); }, "BatchNorm1d::load",
                                    "tensor 'bn.running_mean' holds 3 values but its shape "
                                    "needs 2");
  const std::string need = "need channels >= 1, eps > 0 and momentum in [0, 1]; got ";
  expect_error([] { nn::BatchNorm1d<float>(0); }, "BatchNorm1d", need + "0, ");
  expect_error([] { nn::BatchNorm1d<float>(2, 0.0); }, "BatchNorm1d", need + "2, 0, ");
  expect_error([] { nn::BatchNorm1d<float>(2, 1e-5, 1.5); }, "BatchNorm1d", ", 1.5");
  expect_error([] { nn::BatchNorm1d<float>(2, 1e-5, -0.5); }, "BatchNorm1d", ", -0.5");
  nn::BatchNorm1d<float>::Cache c;
  bn.train(true);
  expect_error([&] { bn.forward(gmap::RowMatrix<float>::Zero(1, 2), c); }, "BatchNorm1d::forward",
               "training needs more than one row per channel, got 1; use eval mode "
               "(train(false))");
  expect_error([&] { bn.forward(gmap::RowMatrix<float>::Zero(3, 3), c); }, "BatchNorm1d::forward",
               "input has 3 columns, expected 2");
  expect_error([&] { bn.backward(gmap::RowMatrix<float>::Zero(3, 2), c); }, "BatchNorm1d::backward",
               "dy is 3x2, expected 0x2; call forward with this cache "
               "first");
}

// Evaluation with the batch's own statistics (model::Config::cloud_norm): the output and the
// gradients are the training ones, and the running statistics stay untouched.
TEST(BatchNorm1d, EvalWithBatchStatisticsIsTrainingWithoutRunningUpdates) {
  nn::BatchNorm1d<double> a(4), b(4);
  gmap::test_nn::randomize(a, 7);
  gmap::test_nn::copy_parameters(b, a);
  a.train(true);
  b.train(false);
  b.eval_statistics(nn::NormStatistics::batch);
  EXPECT_EQ(b.eval_statistics(), nn::NormStatistics::batch);
  const Md x = random_matrix(9, 4, 8), dy = random_matrix(9, 4, 9);
  const Md mean0 = b.running_mean(), var0 = b.running_var();
  nn::BatchNorm1d<double>::Cache ca, cb;
  const Md ya = a.forward(x, ca), yb = b.forward(x, cb);
  EXPECT_LT((ya - yb).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_EQ(Md(b.running_mean()), mean0);
  EXPECT_EQ(Md(b.running_var()), var0);
  EXPECT_EQ(b.num_batches_tracked(), 0.0);
  EXPECT_NE(Md(a.running_mean()), mean0);  // training does update them
  const Md dxa = a.backward(dy, ca), dxb = b.backward(dy, cb);
  EXPECT_LT((dxa - dxb).cwiseAbs().maxCoeff(), 1e-14);
  b.eval_statistics(nn::NormStatistics::batch);
  gmap::test_nn::expect_gradients_match(b, x, fwd, 10);
  // Running statistics again: a different output unless the running averages equal the batch's.
  b.eval_statistics(nn::NormStatistics::running);
  EXPECT_GT((Md(b.forward(x, cb)) - ya).cwiseAbs().maxCoeff(), 1e-3);
  nn::BatchNorm1d<double>::Cache c1;
  b.eval_statistics(nn::NormStatistics::batch);
  gmap::test::expect_error([&] { b.forward(Md::Zero(1, 4), c1); }, "BatchNorm1d::forward",
                           "training needs more than one row per channel, got 1");  // eval too
}
