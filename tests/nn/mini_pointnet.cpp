#include "gmap/nn/mini_pointnet.hpp"

#include <gtest/gtest.h>

#include "error_check.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;

template class gmap::nn::MiniPointNet<float, Cpu>;
template class gmap::nn::MiniPointNet<double, Reference>;

namespace {
// Point-MAE's Encoder written plainly for one group (evaluation-mode BatchNorm).
Md naive_group(nn::MiniPointNet<double>& m, const Md& p) {
  auto lin = [](nn::Linear<double>& l, const Md& x) -> Md {
    return (x * l.weight().transpose()).rowwise() + l.bias().row(0);
  };
  auto bn = [](nn::BatchNorm1d<double>& b, Md x) {
    for (int j = 0; j < x.cols(); ++j)
      for (int i = 0; i < x.rows(); ++i)
        x(i, j) = (x(i, j) - b.running_mean()(0, j)) / std::sqrt(b.running_var()(0, j) + 1e-5) *
                      b.weight()(0, j) +
                  b.bias()(0, j);
    return x;
  };
  Md f = lin(m.conv2(), bn(m.bn1(), lin(m.conv1(), p)).cwiseMax(0.0));
  Md cat(f.rows(), 2 * f.cols());
  cat << f.colwise().maxCoeff().replicate(f.rows(), 1), f;
  Md z = lin(m.conv4(), bn(m.bn2(), lin(m.conv3(), cat)).cwiseMax(0.0));
  return z.colwise().maxCoeff();
}
}  // namespace

TEST(MiniPointNet, ForwardMatchesPointMaeEncoderPerGroup) {
  nn::MiniPointNet<double> m(6, 4, 5, 7);
  gmap::test_nn::randomize(m, 1);
  const Md x = random_matrix(3 * 8, 3, 2);
  nn::MiniPointNet<double>::Cache c;
  const Md y = m.forward(x, c, 3);
  ASSERT_EQ(y.rows(), 3);
  ASSERT_EQ(y.cols(), 6);
  for (int g = 0; g < 3; ++g) {
    auto r = gmap::testing::allclose(Md(y.row(g)), naive_group(m, x.middleRows(8 * g, 8)),
                                     256 * gmap::tol<double>::eps(), 0);
    EXPECT_TRUE(r.ok) << r.report;
  }
}

TEST(MiniPointNet, GradientCheckTrainAndEval) {
  for (bool train : {false, true}) {
    nn::MiniPointNet<double, Reference> ref(4, 3, 4, 5);
    nn::MiniPointNet<double, Cpu> cpu(4, 3, 4, 5);
    gmap::test_nn::randomize(ref, 3);
    gmap::test_nn::copy_parameters(cpu, ref);
    ref.train(train);
    cpu.train(train);
    auto f = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c, 2); };
    gmap::test_nn::expect_gradients_match(ref, random_matrix(10, 3, 4), f, 5);
    gmap::test_nn::expect_gradients_match(cpu, random_matrix(10, 3, 4), f, 5);
  }
}

TEST(MiniPointNet, CpuMatchesReferenceAndFloatMatchesDouble) {
  nn::MiniPointNet<float, Reference> ref(32, 16, 32, 64);
  nn::MiniPointNet<float, Cpu> cpu(32, 16, 32, 64);
  nn::MiniPointNet<double, Cpu> dbl(32, 16, 32, 64);
  gmap::test_nn::randomize(dbl, 6);
  gmap::test_nn::copy_parameters(ref, dbl);
  gmap::test_nn::copy_parameters(cpu, dbl);
  auto f = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c, 8); };
  const double tol = gmap::tol<float>::eps_12();
  const Md x = random_matrix(8 * 16, 3, 7);
  gmap::test_nn::expect_same_results(cpu, ref, x, f, f, tol, tol, 8);
  gmap::test_nn::expect_same_results(cpu, dbl, x, f, f, tol, tol, 8);
}

TEST(MiniPointNet, PointMaeNamesLoadAndErrors) {
  nn::MiniPointNet<float> m(8, 4, 6, 10);
  m.set_prefix("encoder.");
  auto p = m.parameters();
  ASSERT_EQ(p.size(), 4u * 2 + 2u * 5);
  EXPECT_EQ(p[0].name, "encoder.first_conv.0.weight");
  EXPECT_EQ(p[2].name, "encoder.first_conv.1.weight");
  EXPECT_EQ(p[7].name, "encoder.first_conv.3.weight");
  EXPECT_EQ(p[9].name, "encoder.second_conv.0.weight");
  EXPECT_EQ(p[9].value.cols(), 12);  // 2b
  EXPECT_EQ(p.back().name, "encoder.second_conv.3.bias");
  gmap::io::TensorMap w;
  for (auto& q : p) {
    std::vector<std::int64_t> s = q.shape;
    if (s.size() == 2) s.push_back(1);  // Conv1d kernels as PyTorch saves them
    w[q.name] = gmap::io::Tensor::from_matrix(q.value, s);
  }
  m.load(w, "encoder.");
  EXPECT_EQ(m.parameters()[0].shape, (std::vector<std::int64_t>{4, 3, 1}));
  w.erase("encoder.second_conv.1.running_mean");
  try {
    m.load(w, "encoder.");
    FAIL();
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("encoder.second_conv.1.running_mean"), std::string::npos);
  }
  nn::MiniPointNet<float>::Cache c;
  using gmap::test::expect_error;
  using Mf = gmap::RowMatrix<float>;
  expect_error([&] { m.forward(Mf::Zero(10, 3), c, 3); }, "MiniPointNet::forward",
               "cannot split 10 rows into 3 equal groups; pass (G·K) rows with groups = G >= 1");
  expect_error([&] { m.forward(Mf::Zero(9, 3), c, 0); }, "MiniPointNet::forward",
               "cannot split 9 rows into 0 equal groups");
  // Points that are not 3-D: the first conv (a Linear) names the width.
  expect_error([&] { m.forward(Mf::Zero(9, 2), c, 3); }, "Linear::forward",
               "input has 2 columns, expected 3");
  expect_error([&] { m.backward(Mf::Zero(3, 8), c); }, "MiniPointNet::backward",
               "call forward with this cache first");  // the failed forwards left no state
}
