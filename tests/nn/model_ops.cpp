// The parameter-free operations the GMAP networks are assembled from: Sigmoid, L2Normalize,
// Rotation6d, SegmentMean (eq. 9), BroadcastRows (eq. 6), DropPath and FeaturePropagation
// (eq. 5). Each is checked against an independent naive computation, by central finite
// differences (Reference and Cpu), float against double, for fresh (non-accumulating) input
// gradients, and for every bad input throwing gmap::invalid_argument with its message.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>
#include <span>
#include <vector>

#include "error_check.hpp"
#include "gmap/geometry/feature_propagation.hpp"
#include "gmap/geometry/knn.hpp"
#include "gmap/nn/broadcast_rows.hpp"
#include "gmap/nn/drop_path.hpp"
#include "gmap/nn/l2_normalize.hpp"
#include "gmap/nn/propagation.hpp"
#include "gmap/nn/rotation_6d.hpp"
#include "gmap/nn/segment_mean.hpp"
#include "gmap/nn/sigmoid.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;
using Mf = gmap::RowMatrix<float>;

template class gmap::nn::Sigmoid<float, Cpu>;
template class gmap::nn::Sigmoid<double, Reference>;
template class gmap::nn::L2Normalize<float, Cpu>;
template class gmap::nn::L2Normalize<double, Reference>;
template class gmap::nn::Rotation6d<float, Cpu>;
template class gmap::nn::Rotation6d<double, Reference>;
template class gmap::nn::SegmentMean<float, Cpu>;
template class gmap::nn::SegmentMean<double, Reference>;
template class gmap::nn::BroadcastRows<float, Cpu>;
template class gmap::nn::BroadcastRows<double, Reference>;
template class gmap::nn::DropPath<float, Cpu>;
template class gmap::nn::DropPath<double, Reference>;
template class gmap::nn::FeaturePropagation<float, Cpu>;
template class gmap::nn::FeaturePropagation<double, Reference>;

namespace {

auto fwd = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c); };

// float against double: a handful of float roundings per output (|values| ≲ 10), hence
// 100·eps_float absolute and relative.
const double kFloatTol = 100 * gmap::tol<float>::eps();

// A parameter-free op returns a fresh dx: a second backward gives the same values (nothing
// accumulates) and there are no parameters.
template <class Layer, class Fwd>
void expect_fresh_dx(Layer& layer, const Md& x, Fwd&& f, std::uint64_t seed) {
  typename Layer::Cache c;
  const Md y = f(layer, x, c);
  const Md r = random_matrix(y.rows(), y.cols(), seed);
  const Md dx1 = layer.backward(r, c);
  const Md dx2 = layer.backward(r, c);
  EXPECT_EQ(dx1, dx2);
  EXPECT_TRUE(layer.parameters().empty());
  layer.zero_grad();
}

// Random points in [-1, 1]³ with a fixed seed.
template <class Scalar = double>
gmap::RowMatrix<Scalar> cloud(Eigen::Index n, std::uint64_t seed) {
  return random_matrix<Scalar>(n, 3, seed);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
TEST(Sigmoid, ForwardMatchesTanhIdentityAndIsOverflowSafe) {
  nn::Sigmoid<double> sig;
  nn::Sigmoid<double>::Cache c;
  const Md x = random_matrix(7, 5, 1, -8, 8);
  const Md y = sig.forward(x, c);
  // σ(x) = (1 + tanh(x/2))/2, an independent formula.
  for (Eigen::Index i = 0; i < x.size(); ++i)
    EXPECT_NEAR(y.data()[i], 0.5 * (1 + std::tanh(0.5 * x.data()[i])),
                4 * gmap::tol<double>::eps());
  Md big(1, 6);
  big << -1000, -100, -40, 40, 100, 1000;
  const Md yb = sig.forward(big, c);
  EXPECT_TRUE(yb.allFinite());
  EXPECT_EQ(yb(0, 0), 0.0);
  EXPECT_EQ(yb(0, 5), 1.0);
  EXPECT_GT(yb(0, 2), 0.0);  // e^{-40} ≈ 4e-18 is representable
  nn::Sigmoid<float> sf;
  nn::Sigmoid<float>::Cache cf;
  const Mf yf = sf.forward(big.cast<float>(), cf);
  EXPECT_TRUE(yf.allFinite());
  EXPECT_EQ(yf(0, 0), 0.0f);
  EXPECT_EQ(yf(0, 5), 1.0f);
  const Md dxb = sig.backward(Md::Ones(1, 6), c);
  EXPECT_TRUE(dxb.allFinite());
}

TEST(Sigmoid, GradientCheckFloatDoubleAndErrors) {
  nn::Sigmoid<double, Reference> ref;
  nn::Sigmoid<double, Cpu> cpu;
  const Md x = random_matrix(6, 4, 2, -4, 4);
  gmap::test_nn::expect_gradients_match(ref, x, fwd, 3);
  gmap::test_nn::expect_gradients_match(cpu, x, fwd, 3);
  expect_fresh_dx(cpu, x, fwd, 4);
  nn::Sigmoid<float, Cpu> f32;
  gmap::test_nn::expect_same_results(f32, cpu, x, fwd, fwd, kFloatTol, kFloatTol, 5);
  nn::Sigmoid<double>::Cache fresh;
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(6, 4), fresh); }, "Sigmoid::backward",
                           "dy is 6x4, expected 0x0; call forward with this cache first");
  nn::Sigmoid<double>::Cache c;
  cpu.forward(x, c);
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(6, 3), c); }, "Sigmoid::backward",
                           "dy is 6x3, expected 6x4");
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(5, 4), c); }, "Sigmoid::backward",
                           "dy is 5x4, expected 6x4");
}

// ---------------------------------------------------------------------------------------------
TEST(L2Normalize, ForwardGivesUnitRowsAlongX) {
  nn::L2Normalize<double> norm;
  nn::L2Normalize<double>::Cache c;
  const Md x = random_matrix(8, 3, 6);
  const Md y = norm.forward(x, c);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    const Eigen::RowVector3d expect = x.row(i).normalized();
    EXPECT_NEAR((y.row(i) - expect).norm(), 0.0, 4 * gmap::tol<double>::eps());
    EXPECT_NEAR(c.norm(i, 0), x.row(i).norm(), 4 * gmap::tol<double>::eps());
  }
  EXPECT_EQ(norm.epsilon(), gmap::tol<double>::eps_12());
}

TEST(L2Normalize, ClampedBranchIsLinearAndFinite) {
  nn::L2Normalize<double> norm;
  nn::L2Normalize<double>::Cache c;
  const double eps = norm.epsilon();
  Md x(3, 3);
  x << 0, 0, 0,              // zero row
      1e-10, -2e-10, 3e-10,  // below ε: y = x/ε
      0.3, 0.4, 0.0;         // ordinary row
  const Md y = norm.forward(x, c);
  EXPECT_TRUE(y.allFinite());
  EXPECT_EQ(y.row(0), Md::Zero(1, 3));
  EXPECT_NEAR((y.row(1) - x.row(1) / eps).norm(), 0.0, 4 * gmap::tol<double>::eps());
  EXPECT_NEAR(y.row(2).norm(), 1.0, 4 * gmap::tol<double>::eps());
  const Md dy = random_matrix(3, 3, 7);
  const Md dx = norm.backward(dy, c);
  EXPECT_TRUE(dx.allFinite());
  EXPECT_NEAR((dx.row(0) - dy.row(0) / eps).norm(), 0.0, 4 * gmap::tol<double>::eps() / eps);
  EXPECT_NEAR((dx.row(1) - dy.row(1) / eps).norm(), 0.0, 4 * gmap::tol<double>::eps() / eps);
  // The ordinary row: dx ⟂ y (the norm does not change along its own direction).
  EXPECT_NEAR(dx.row(2).dot(y.row(2)), 0.0, 8 * gmap::tol<double>::eps());
}

TEST(L2Normalize, GradientCheckFloatDoubleAndErrors) {
  nn::L2Normalize<double, Reference> ref;
  nn::L2Normalize<double, Cpu> cpu;
  const Md x = random_matrix(6, 3, 8, 0.2, 1.5);  // norms well above ε
  gmap::test_nn::expect_gradients_match(ref, x, fwd, 9);
  gmap::test_nn::expect_gradients_match(cpu, x, fwd, 9);
  expect_fresh_dx(cpu, x, fwd, 10);
  nn::L2Normalize<float, Cpu> f32;
  gmap::test_nn::expect_same_results(f32, cpu, x, fwd, fwd, kFloatTol, kFloatTol, 11);
  nn::L2Normalize<double>::Cache c;
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(6, 3), c); }, "L2Normalize::backward",
                           "dy is 6x3, expected 0x0; call forward with this cache first");
  gmap::test::expect_error([&] { cpu.forward(Md(4, 0), c); }, "L2Normalize::forward",
                           "x has no columns; pass N × C rows with C ≥ 1");
  cpu.forward(x, c);
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(6, 2), c); }, "L2Normalize::backward",
                           "dy is 6x2, expected 6x3");
  gmap::test::expect_error([&] { nn::L2Normalize<double>(0.0); }, "L2Normalize",
                           "epsilon must be > 0, got 0");
  gmap::test::expect_error([&] { nn::L2Normalize<double>(-1.0); }, "L2Normalize",
                           "epsilon must be > 0, got -1");
}

// ---------------------------------------------------------------------------------------------
namespace {
Eigen::Matrix3d rotation_of(const Md& y, Eigen::Index i) {
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = y(i, 3 * r + c);  // column 3r + c holds R(r, c)
  return R;
}
}  // namespace

TEST(Rotation6d, ForwardIsGramSchmidtWithBsAsColumns) {
  nn::Rotation6d<double> rot;
  nn::Rotation6d<double>::Cache c;
  const Md x = random_matrix(20, 6, 12, -2, 2);
  const Md y = rot.forward(x, c);
  ASSERT_EQ(y.rows(), 20);
  ASSERT_EQ(y.cols(), 9);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    const Eigen::Matrix3d R = rotation_of(y, i);
    const Eigen::Vector3d a1 = x.row(i).head<3>().transpose(), a2 = x.row(i).tail<3>().transpose();
    // Gram–Schmidt loses orthogonality like eps·‖a2‖/‖u‖ (u = a2 − (b1·a2) b1): scale by it.
    const double cond = 1 + a2.norm() / (a2 - a2.dot(a1.normalized()) * a1.normalized()).norm();
    const double tol = 16 * gmap::tol<double>::eps() * cond;
    EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0.0, tol);
    EXPECT_NEAR(R.determinant(), 1.0, tol);
    EXPECT_NEAR((R.col(0) - a1.normalized()).norm(), 0.0, tol);
    EXPECT_NEAR((R.col(2) - R.col(0).cross(R.col(1))).norm(), 0.0, tol);
    // b2 lies in span(a1, a2) on a2's side of a1.
    EXPECT_NEAR(R.col(2).dot(a2), 0.0, tol * (1 + a2.norm()));
    EXPECT_GT(R.col(1).dot(a2), 0.0);
  }
}

TEST(Rotation6d, OutputLayoutIsRowMajor) {
  nn::Rotation6d<double> rot;
  nn::Rotation6d<double>::Cache c;
  Md x(2, 6);
  x << 2, 0, 0, 1, 3, 0,  // a1 ∥ e_x, a2 in the x–y plane: R = I
      0, 1, 0, 0, 0, 5;   // b1 = e_y, b2 = e_z, b3 = e_x
  const Md y = rot.forward(x, c);
  Md expect(2, 9);
  expect << 1, 0, 0, 0, 1, 0, 0, 0, 1,  //
      0, 0, 1, 1, 0, 0, 0, 1, 0;        // R = [e_y e_z e_x] written row by row
  EXPECT_NEAR((y - expect).norm(), 0.0, 4 * gmap::tol<double>::eps());
}

TEST(Rotation6d, EquivariantUnderRotationOfTheInput) {
  // R(Q a1, Q a2) = Q R(a1, a2) for a rotation Q: Gram–Schmidt commutes with rotations.
  nn::Rotation6d<double> rot;
  nn::Rotation6d<double>::Cache c1, c2;
  const Md x = random_matrix(5, 6, 13);
  const Eigen::Matrix3d Q =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  Md xq(5, 6);
  for (Eigen::Index i = 0; i < 5; ++i) {
    xq.row(i).head<3>() = (Q * x.row(i).head<3>().transpose()).transpose();
    xq.row(i).tail<3>() = (Q * x.row(i).tail<3>().transpose()).transpose();
  }
  const Md y = rot.forward(x, c1);
  const Md yq = rot.forward(xq, c2);
  for (Eigen::Index i = 0; i < 5; ++i)
    EXPECT_NEAR((rotation_of(yq, i) - Q * rotation_of(y, i)).norm(), 0.0,
                32 * gmap::tol<double>::eps());
}

TEST(Rotation6d, GradientCheckFloatDouble) {
  nn::Rotation6d<double, Reference> ref;
  nn::Rotation6d<double, Cpu> cpu;
  const Md x = random_matrix(7, 6, 14, -2, 2);
  gmap::test_nn::expect_gradients_match(ref, x, fwd, 15);
  gmap::test_nn::expect_gradients_match(cpu, x, fwd, 15);
  expect_fresh_dx(cpu, x, fwd, 16);
  nn::Rotation6d<float, Cpu> f32;
  // Gram–Schmidt of well-conditioned pairs: the float roundings stay at a few eps·|dy|/‖a‖.
  gmap::test_nn::expect_same_results(f32, cpu, random_matrix(7, 6, 14, 0.5, 2), fwd, fwd, kFloatTol,
                                     kFloatTol, 17);
}

TEST(Rotation6d, DegenerateInputsStayFinite) {
  nn::Rotation6d<double> rot;
  nn::Rotation6d<double>::Cache c;
  Md x(3, 6);
  x << 0, 0, 0, 1, 2, 3,  // a1 = 0
      1, 2, 3, 2, 4, 6,   // a2 ∥ a1
      0, 0, 0, 0, 0, 0;   // both zero
  const Md y = rot.forward(x, c);
  EXPECT_TRUE(y.allFinite());
  // a2 ∥ a1: b1 is still a1/‖a1‖.
  EXPECT_NEAR((rotation_of(y, 1).col(0) - Eigen::Vector3d(1, 2, 3).normalized()).norm(), 0.0,
              8 * gmap::tol<double>::eps());
  const Md dx = rot.backward(random_matrix(3, 9, 18), c);
  EXPECT_TRUE(dx.allFinite());
}

TEST(Rotation6d, Errors) {
  nn::Rotation6d<double> rot;
  nn::Rotation6d<double>::Cache c;
  gmap::test::expect_error([&] { rot.backward(Md::Ones(2, 9), c); }, "Rotation6d::backward",
                           "dy is 2x9, expected 0x9; call forward with this cache first");
  gmap::test::expect_error([&] { rot.forward(Md::Ones(2, 5), c); }, "Rotation6d::forward",
                           "x has 5 columns; pass N × 6 rows [a1 | a2]");
  gmap::test::expect_error([&] { rot.forward(Md::Ones(2, 9), c); }, "Rotation6d::forward",
                           "x has 9 columns");
  rot.forward(random_matrix(2, 6, 19), c);
  gmap::test::expect_error([&] { rot.backward(Md::Ones(2, 6), c); }, "Rotation6d::backward",
                           "dy is 2x6, expected 2x9");
  gmap::test::expect_error([&] { rot.backward(Md::Ones(3, 9), c); }, "Rotation6d::backward",
                           "dy is 3x9, expected 2x9");
}

// ---------------------------------------------------------------------------------------------
TEST(SegmentMean, ForwardMatchesNaiveMeansAndEmptySideIsZero) {
  nn::SegmentMean<double> sep;
  nn::SegmentMean<double>::Cache c;
  const Md F = random_matrix(9, 4, 20);
  const std::vector<int> gamma = {0, 2, 2, 1, 0, 2, 1, 1, 2};
  for (int kappa : {0, 1, 2}) {
    const Md y = sep.forward(F, gamma, kappa, c);
    ASSERT_EQ(y.rows(), 1);
    ASSERT_EQ(y.cols(), 8);
    Eigen::RowVectorXd in = Eigen::RowVectorXd::Zero(4), out = Eigen::RowVectorXd::Zero(4);
    int nin = 0, nout = 0;
    for (int r = 0; r < 9; ++r) {
      if (gamma[r] == kappa) {
        in += F.row(r);
        ++nin;
      } else {
        out += F.row(r);
        ++nout;
      }
    }
    EXPECT_NEAR((y.leftCols(4) - in / nin).norm(), 0.0, 8 * gmap::tol<double>::eps());
    EXPECT_NEAR((y.rightCols(4) - out / nout).norm(), 0.0, 8 * gmap::tol<double>::eps());
  }
  // κ absent: zero first half, the mean of everything second; gradient only to the second.
  const Md y = sep.forward(F, gamma, 7, c);
  EXPECT_EQ(y.leftCols(4), Md::Zero(1, 4));
  EXPECT_NEAR((y.rightCols(4) - F.colwise().mean()).norm(), 0.0, 8 * gmap::tol<double>::eps());
  Md dy = Md::Zero(1, 8);
  dy.leftCols(4).setOnes();
  EXPECT_EQ(sep.backward(dy, c), Md::Zero(9, 4));
  // Every row labelled κ: zero second half.
  const std::vector<int> same(9, 3);
  const Md ys = sep.forward(F, same, 3, c);
  EXPECT_EQ(ys.rightCols(4), Md::Zero(1, 4));
  EXPECT_TRUE(sep.backward(random_matrix(1, 8, 21), c).allFinite());
}

TEST(SegmentMean, BatchedEqualsPerGroupSingle) {
  nn::SegmentMean<double> sep;
  nn::SegmentMean<double>::Cache cb, c1;
  const Eigen::Index B = 3, N = 5, D = 2;
  const Md F = random_matrix(B * N, D, 22);
  const std::vector<int> gamma = {0, 1, 1, 0, 2, 2, 2, 1, 0, 0, 1, 1, 1, 1, 1};
  const std::vector<int> kappas = {1, 2, 1};  // group 2: every row inside
  const Md y = sep.forward(F, gamma, kappas, cb, B);
  ASSERT_EQ(y.rows(), B);
  const Md dy = random_matrix(B, 2 * D, 23);
  const Md dF = sep.backward(dy, cb);
  for (Eigen::Index b = 0; b < B; ++b) {
    const Md Fb = F.middleRows(b * N, N);
    const std::span<const int> gb(gamma.data() + b * N, std::size_t(N));
    const Md yb = sep.forward(Fb, gb, kappas[std::size_t(b)], c1);
    EXPECT_EQ(y.row(b), yb.row(0));
    EXPECT_EQ(dF.middleRows(b * N, N), sep.backward(dy.row(b), c1));
  }
}

TEST(SegmentMean, GradientCheckFloatDoubleAndErrors) {
  const Md F = random_matrix(8, 3, 24);
  const std::vector<int> gamma = {1, 0, 1, 1, 2, 0, 1, 2};
  const std::vector<int> kappas = {1, 0};
  auto single = [&](auto& l, const auto& x, auto& c) -> const auto& {
    return l.forward(x, gamma, 1, c);
  };
  auto batched = [&](auto& l, const auto& x, auto& c) -> const auto& {
    return l.forward(x, gamma, kappas, c, 2);
  };
  nn::SegmentMean<double, Reference> ref;
  nn::SegmentMean<double, Cpu> cpu;
  gmap::test_nn::expect_gradients_match(ref, F, single, 25);
  gmap::test_nn::expect_gradients_match(cpu, F, single, 25);
  gmap::test_nn::expect_gradients_match(ref, F, batched, 26);
  gmap::test_nn::expect_gradients_match(cpu, F, batched, 26);
  expect_fresh_dx(cpu, F, batched, 27);
  nn::SegmentMean<float, Cpu> f32;
  gmap::test_nn::expect_same_results(f32, cpu, F, batched, batched, kFloatTol, kFloatTol, 28);

  nn::SegmentMean<double>::Cache c;
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(1, 6), c); }, "SegmentMean::backward",
                           "dy is 1x6, expected 0x0; call forward with this cache first");
  const std::vector<int> short_labels = {1, 0, 1};
  gmap::test::expect_error([&] { cpu.forward(F, short_labels, 1, c); }, "SegmentMean::forward",
                           "got 3 labels for 8 rows of F; pass one part label per point");
  gmap::test::expect_error(
      [&] { cpu.forward(F, gamma, kappas, c, 3); }, "SegmentMean::forward",
      "cannot split 8 rows into 3 equal groups; pass (B·N) rows with batch = B >= 1");
  gmap::test::expect_error([&] { cpu.forward(F, gamma, kappas, c, 4); }, "SegmentMean::forward",
                           "got 2 parts kappa for batch 4; pass one kappa per group");
  gmap::test::expect_error([&] { cpu.forward(F, gamma, kappas, c, 0); }, "SegmentMean::forward",
                           "cannot split 8 rows into 0 equal groups");
  gmap::test::expect_error([&] { cpu.forward(Md(0, 3), std::span<const int>(), 1, c); },
                           "SegmentMean::forward", "F is 0x3; pass N × D features with N, D ≥ 1");
  cpu.forward(F, gamma, 1, c);
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(1, 3), c); }, "SegmentMean::backward",
                           "dy is 1x3, expected 1x6");
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(2, 6), c); }, "SegmentMean::backward",
                           "dy is 2x6, expected 1x6");
}

// ---------------------------------------------------------------------------------------------
TEST(BroadcastRows, ForwardBackwardGradientCheckAndErrors) {
  nn::BroadcastRows<double> bc;
  nn::BroadcastRows<double>::Cache c;
  const Md x = random_matrix(3, 4, 29);
  const Md y = bc.forward(x, 5, c);
  ASSERT_EQ(y.rows(), 15);
  for (Eigen::Index r = 0; r < 15; ++r) EXPECT_EQ(y.row(r), x.row(r / 5));
  const Md dy = random_matrix(15, 4, 30);
  const Md dx = bc.backward(dy, c);
  for (Eigen::Index b = 0; b < 3; ++b)
    EXPECT_NEAR((dx.row(b) - dy.middleRows(b * 5, 5).colwise().sum()).norm(), 0.0,
                8 * gmap::tol<double>::eps());
  auto f = [](auto& l, const auto& xx, auto& cc) -> const auto& { return l.forward(xx, 4, cc); };
  nn::BroadcastRows<double, Reference> ref;
  gmap::test_nn::expect_gradients_match(ref, x, f, 31);
  gmap::test_nn::expect_gradients_match(bc, x, f, 31);
  expect_fresh_dx(bc, x, f, 32);
  nn::BroadcastRows<float, Cpu> f32;
  gmap::test_nn::expect_same_results(f32, bc, x, f, f, kFloatTol, kFloatTol, 33);
  nn::BroadcastRows<double>::Cache fresh;
  gmap::test::expect_error([&] { bc.backward(Md::Ones(15, 4), fresh); }, "BroadcastRows::backward",
                           "dy is 15x4, expected 0x0; call forward with this cache first");
  gmap::test::expect_error([&] { bc.forward(x, 0, c); }, "BroadcastRows::forward",
                           "rows_per_group is 0; pass N >= 1 rows per group");
  bc.forward(x, 5, c);
  gmap::test::expect_error([&] { bc.backward(Md::Ones(14, 4), c); }, "BroadcastRows::backward",
                           "dy is 14x4, expected 15x4");
  gmap::test::expect_error([&] { bc.backward(Md::Ones(15, 3), c); }, "BroadcastRows::backward",
                           "dy is 15x3, expected 15x4");
}

// ---------------------------------------------------------------------------------------------
TEST(DropPath, EvaluationIsIdentity) {
  nn::DropPath<double> dp(0.5, 1);
  nn::DropPath<double>::Cache c;
  const Md x = random_matrix(12, 3, 34);
  EXPECT_EQ(dp.forward(x, c, 4), x);
  const Md dy = random_matrix(12, 3, 35);
  EXPECT_EQ(dp.backward(dy, c), dy);
  dp.train(true);
  nn::DropPath<double> zero(0.0, 1);
  zero.train(true);
  EXPECT_EQ(zero.forward(x, c, 4), x);  // p = 0 never drops
}

TEST(DropPath, TrainingDropsWholeSamplesAndRescales) {
  const double p = 0.3;
  nn::DropPath<double> dp(p, 7);
  dp.train(true);
  nn::DropPath<double>::Cache c;
  const Eigen::Index B = 4000, T = 3;
  const Md x = random_matrix(B * T, 2, 36, 0.5, 1.5);  // no zeros in x
  const Md y = dp.forward(x, c, B);
  const Md dy = random_matrix(B * T, 2, 37);
  const Md dx = dp.backward(dy, c);
  Eigen::Index kept = 0;
  for (Eigen::Index b = 0; b < B; ++b) {
    const bool keep = y(b * T, 0) != 0;
    kept += keep;
    const double s = keep ? 1 / (1 - p) : 0.0;
    EXPECT_NEAR((y.middleRows(b * T, T) - s * x.middleRows(b * T, T)).norm(), 0.0, 1e-14 * T);
    EXPECT_NEAR((dx.middleRows(b * T, T) - s * dy.middleRows(b * T, T)).norm(), 0.0, 1e-14 * T);
  }
  // Binomial(B, 1 − p): standard deviation √(B p (1 − p)) ≈ 29; allow 5σ.
  const double sigma = std::sqrt(B * p * (1 - p));
  EXPECT_NEAR(double(kept), B * (1 - p), 5 * sigma);
  // The same seed reproduces the decisions; the next call draws new ones.
  dp.seed(7);
  nn::DropPath<double>::Cache c2;
  EXPECT_EQ(dp.forward(x, c2, B), y);
  EXPECT_NE(dp.forward(x, c2, B), y);
}

TEST(DropPath, GradientCheckFloatDoubleAndErrors) {
  const Md x = random_matrix(10, 3, 38);
  // Re-seeding before every forward fixes the decisions across the finite-difference calls.
  auto f = [](auto& l, const auto& xx, auto& cc) -> const auto& {
    l.seed(11);
    return l.forward(xx, cc, 5);
  };
  nn::DropPath<double, Reference> ref(0.4);
  nn::DropPath<double, Cpu> cpu(0.4);
  ref.train(true);
  cpu.train(true);
  gmap::test_nn::expect_gradients_match(ref, x, f, 39);
  gmap::test_nn::expect_gradients_match(cpu, x, f, 39);
  expect_fresh_dx(cpu, x, f, 40);
  nn::DropPath<float, Cpu> f32(0.4);
  f32.train(true);
  gmap::test_nn::expect_same_results(f32, cpu, x, f, f, kFloatTol, kFloatTol, 41);
  gmap::test::expect_error([&] { nn::DropPath<double>(1.0); }, "DropPath",
                           "p must be in [0, 1), got 1");
  gmap::test::expect_error([&] { nn::DropPath<double>(-0.1); }, "DropPath",
                           "p must be in [0, 1), got -0.1");
  nn::DropPath<double>::Cache c;
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(10, 3), c); }, "DropPath::backward",
                           "dy is 10x3, expected 0x0; call forward with this cache first");
  gmap::test::expect_error([&] { cpu.forward(x, c, 3); }, "DropPath::forward",
                           "cannot split 10 rows into 3 equal groups");
  gmap::test::expect_error([&] { cpu.forward(x, c, 0); }, "DropPath::forward",
                           "cannot split 10 rows into 0 equal groups");
  cpu.forward(x, c, 5);
  gmap::test::expect_error([&] { cpu.backward(Md::Ones(10, 2), c); }, "DropPath::backward",
                           "dy is 10x2, expected 10x3");
}

// ---------------------------------------------------------------------------------------------
namespace {

// Sources with a duplicate pair, queries with two exact hits (one on the duplicate pair).
template <class Scalar>
void fp_clouds(gmap::RowMatrix<Scalar>& Q, gmap::RowMatrix<Scalar>& S, std::uint64_t seed) {
  S = cloud<Scalar>(40, seed);
  S.row(7) = S.row(3);
  Q = cloud<Scalar>(25, seed + 1);
  Q.row(4) = S.row(11);
  Q.row(9) = S.row(3);
}

// The naive weights: 1/(d² + ε) normalized, exact hit → the nearest source only.
Md naive_weights(const Md& d2, double eps) {
  Md w = Md::Zero(d2.rows(), d2.cols());
  for (Eigen::Index q = 0; q < d2.rows(); ++q) {
    if (d2(q, 0) == 0) {
      w(q, 0) = 1;
      continue;
    }
    for (Eigen::Index k = 0; k < d2.cols(); ++k) w(q, k) = 1 / (d2(q, k) + eps);
    w.row(q) /= w.row(q).sum();
  }
  return w;
}

}  // namespace

template <class Scalar>
void expect_fp_matches_geometry() {
  using M = gmap::RowMatrix<Scalar>;
  M Q, S;
  fp_clouds<Scalar>(Q, S, 42);
  const M Fs = random_matrix<Scalar>(S.rows(), 5, 43);
  nn::FeaturePropagation<Scalar> fp;
  typename nn::FeaturePropagation<Scalar>::Cache c;
  for (Eigen::Index K : {1, 3, 8, 40}) {
    const M y = fp.forward(Q, S, Fs, K, c);
    const M expect = gmap::feature_propagation(Q, S, Fs, K);
    // The same operations in the same order; a few ulps allowed for contracted multiply-adds.
    auto r = gmap::testing::allclose(y.template cast<double>(), expect.template cast<double>(),
                                     8 * double(gmap::tol<Scalar>::eps()),
                                     8 * double(gmap::tol<Scalar>::eps()));
    EXPECT_TRUE(r.ok) << "K = " << K << "\n" << r.report;
    EXPECT_EQ(y.row(4), Fs.row(11));  // exact hit
    EXPECT_EQ(y.row(9), Fs.row(3));   // exact hit on the duplicate pair: the lower index
  }
}

TEST(FeaturePropagation, ForwardEqualsGeometryFeaturePropagation) {
  expect_fp_matches_geometry<float>();
  expect_fp_matches_geometry<double>();
}

TEST(FeaturePropagation, BackwardIsTheNaiveScatterAdd) {
  Md Q, S;
  fp_clouds<double>(Q, S, 44);
  const Md Fs = random_matrix(S.rows(), 4, 45);
  nn::FeaturePropagation<double> fp;
  nn::FeaturePropagation<double>::Cache c;
  const Eigen::Index K = 3;
  const Md y = fp.forward(Q, S, Fs, K, c);
  const auto nb = gmap::knn(S, Q, K);
  const Md w = naive_weights(nb.squared_distances, 1e-8);
  Md y_naive = Md::Zero(Q.rows(), 4);
  const Md dy = random_matrix(Q.rows(), 4, 46);
  Md dFs_naive = Md::Zero(S.rows(), 4);
  for (Eigen::Index q = 0; q < Q.rows(); ++q)
    for (Eigen::Index k = 0; k < K; ++k) {
      y_naive.row(q) += w(q, k) * Fs.row(nb.indices(q, k));
      dFs_naive.row(nb.indices(q, k)) += w(q, k) * dy.row(q);
    }
  const double tol = 16 * gmap::tol<double>::eps();
  EXPECT_TRUE(gmap::testing::allclose(y, y_naive, tol, tol).ok);
  const Md dFs = fp.backward(dy, c);
  auto r = gmap::testing::allclose(dFs, dFs_naive, tol, tol);
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_EQ(c.indices, nb.indices);
  EXPECT_TRUE(gmap::testing::allclose(c.weights, w, tol, tol).ok);
}

TEST(FeaturePropagation, PrepareOnceApplyManyTimes) {
  Md Q, S;
  fp_clouds<double>(Q, S, 47);
  nn::FeaturePropagation<double> fp;
  nn::FeaturePropagation<double>::Cache prepared, fresh;
  fp.prepare(Q, S, 3, prepared);
  for (std::uint64_t seed : {48, 49}) {
    const Md Fs = random_matrix(S.rows(), 6, seed);
    const Md a = fp.apply(Fs, prepared);
    EXPECT_EQ(a, fp.forward(Q, S, Fs, 3, fresh));
    const Md dy = random_matrix(Q.rows(), 6, seed + 10);
    EXPECT_EQ(fp.backward(dy, prepared), fp.backward(dy, fresh));
  }
}

TEST(FeaturePropagation, ApplyToAndTransposeToIntoBlocks) {
  // apply_to / transpose_to write into (or add to) column blocks of wider matrices; they equal
  // apply and the naive scatter-add, and interpolation commutes with a right product by Wᵀ
  // (what model::Pfe's factored first conv relies on).
  Md Q, S;
  fp_clouds<double>(Q, S, 61);
  nn::FeaturePropagation<double> fp;
  nn::FeaturePropagation<double>::Cache c;
  fp.prepare(Q, S, 3, c);
  const Md Fs = random_matrix(S.rows(), 4, 62), W = random_matrix(5, 4, 63);
  const Md y = fp.apply(Fs, c);
  Md wide = Md::Constant(Q.rows(), 9, 2.0);
  fp.apply_to(Fs, c, wide.middleCols(3, 4), false);
  EXPECT_EQ(wide.middleCols(3, 4), y);
  EXPECT_EQ(wide.leftCols(3), Md::Constant(Q.rows(), 3, 2.0));
  fp.apply_to(Fs, c, wide.middleCols(3, 4), true);
  const double tol = 16 * gmap::tol<double>::eps();
  EXPECT_TRUE(gmap::testing::allclose(wide.middleCols(3, 4), 2 * y, tol, tol).ok);
  Md yw(Q.rows(), 5);
  const Md FW = Fs * W.transpose();
  fp.apply_to(FW, c, yw, false);
  auto r = gmap::testing::allclose(yw, y * W.transpose(), tol, tol);
  EXPECT_TRUE(r.ok) << r.report;
  // transpose_to of any width: the naive scatter of dy through the same weights
  const Md dy = random_matrix(Q.rows(), 7, 64);
  Md naive = Md::Zero(S.rows(), 7);
  for (Eigen::Index q = 0; q < Q.rows(); ++q)
    for (Eigen::Index k = 0; k < 3; ++k) naive.row(c.indices(q, k)) += c.weights(q, k) * dy.row(q);
  Md dx = Md::Constant(S.rows(), 10, 1.0);
  fp.transpose_to(dy, c, dx.rightCols(7), false);
  EXPECT_TRUE(gmap::testing::allclose(dx.rightCols(7), naive, tol, tol).ok);
  fp.transpose_to(dy, c, dx.rightCols(7), true);
  EXPECT_TRUE(gmap::testing::allclose(dx.rightCols(7), 2 * naive, tol, tol).ok);
  EXPECT_EQ(dx.leftCols(3), Md::Constant(S.rows(), 3, 1.0));
  // errors: mis-shaped destinations, before prepare
  gmap::test::expect_error([&] { fp.apply_to(Fs, c, wide.leftCols(3), false); },
                           "FeaturePropagation::apply_to",
                           "y is 25x3, expected 25x4; pass one row per prepared query");
  gmap::test::expect_error([&] { fp.apply_to(Fs.topRows(5), c, yw, false); },
                           "FeaturePropagation::apply_to",
                           "Fs has 5 rows but 40 sources were prepared; call prepare(Q, S, K, "
                           "cache) with this cache first");
  gmap::test::expect_error([&] { fp.transpose_to(dy, c, dx.leftCols(3), false); },
                           "FeaturePropagation::transpose_to",
                           "dy is 25x7 and dx 40x3 for 25 queries and 40 sources; call prepare "
                           "with this cache first and pass #Q × C and #S × C");
  gmap::test::expect_error([&] { fp.transpose_to(dy.topRows(4), c, dx.rightCols(7), false); },
                           "FeaturePropagation::transpose_to",
                           "dy is 4x7 and dx 40x7 for 25 queries");
  nn::FeaturePropagation<double>::Cache empty;
  gmap::test::expect_error([&] { fp.apply_to(Fs, empty, yw, false); },
                           "FeaturePropagation::apply_to",
                           "Fs has 40 rows but 0 sources were prepared");
  gmap::test::expect_error([&] { fp.transpose_to(dy, empty, dx.rightCols(7), false); },
                           "FeaturePropagation::transpose_to", "for 0 queries and 0 sources");
}

TEST(FeaturePropagation, GradientCheckAndFloatDouble) {
  Md Q, S;
  fp_clouds<double>(Q, S, 50);
  const Md Fs = random_matrix(S.rows(), 3, 51);
  for (Eigen::Index K : {1, 3, 6}) {
    auto f = [&](auto& l, const auto& x, auto& c) -> const auto& {
      using Sc = typename std::decay_t<decltype(x)>::Scalar;
      return l.forward(Q.cast<Sc>(), S.cast<Sc>(), x, K, c);
    };
    nn::FeaturePropagation<double, Reference> ref;
    nn::FeaturePropagation<double, Cpu> cpu;
    gmap::test_nn::expect_gradients_match(ref, Fs, f, 52);
    gmap::test_nn::expect_gradients_match(cpu, Fs, f, 52);
    expect_fresh_dx(cpu, Fs, f, 53);
    nn::FeaturePropagation<float, Cpu> f32;
    gmap::test_nn::expect_same_results(f32, cpu, Fs, f, f, kFloatTol, kFloatTol, 54);
  }
}

TEST(FeaturePropagation, ThreadedEqualsReferenceAndReusesMemory) {
  // Large enough that backend::Cpu splits queries and sources over its threads; per-row
  // arithmetic is the same, so the results are identical to the serial Reference.
  const Md S = cloud(3000, 55), Q = cloud(5000, 56);
  const Md Fs = random_matrix(S.rows(), 70, 57);
  const Md dy = random_matrix(Q.rows(), 70, 58);
  nn::FeaturePropagation<double, Cpu> cpu;
  nn::FeaturePropagation<double, Reference> ref;
  nn::FeaturePropagation<double, Cpu>::Cache cc;
  nn::FeaturePropagation<double, Reference>::Cache rc;
  const Md yc = cpu.forward(Q, S, Fs, 3, cc);
  EXPECT_EQ(yc, ref.forward(Q, S, Fs, 3, rc));
  const Md dc = cpu.backward(dy, cc);
  EXPECT_EQ(dc, ref.backward(dy, rc));
  // Steady state: a second call on the same shapes keeps every buffer.
  const double* y0 = cc.y.data();
  const double* dx0 = cc.dx.data();
  const double* w0 = cc.weights.data();
  const Eigen::Index* e0 = cc.source_entries.data();
  cpu.forward(Q, S, Fs, 3, cc);
  cpu.backward(dy, cc);
  EXPECT_EQ(cc.y.data(), y0);
  EXPECT_EQ(cc.dx.data(), dx0);
  EXPECT_EQ(cc.weights.data(), w0);
  EXPECT_EQ(cc.source_entries.data(), e0);
  EXPECT_EQ(cc.dx, dc);
}

TEST(FeaturePropagation, Errors) {
  Md Q, S;
  fp_clouds<double>(Q, S, 59);
  const Md Fs = random_matrix(S.rows(), 3, 60);
  nn::FeaturePropagation<double> fp;
  nn::FeaturePropagation<double>::Cache c;
  gmap::test::expect_error([&] { fp.apply(Fs, c); }, "FeaturePropagation::apply",
                           "Fs has 40 rows but 0 sources were prepared");
  gmap::test::expect_error(
      [&] { fp.backward(Md::Ones(Q.rows(), 3), c); }, "FeaturePropagation::backward",
      "dy is 25x3, expected 0x0; call forward (or prepare and apply) with this cache first");
  gmap::test::expect_error(
      [&] { fp.forward(Q, S, Fs, 0, c); }, "FeaturePropagation::prepare",
      "K = 0 is outside [1, #S] with #S = 40; use 1 ≤ K ≤ #S (PointNet++ uses 3)");
  gmap::test::expect_error([&] { fp.forward(Q, S, Fs, S.rows() + 1, c); },
                           "FeaturePropagation::prepare", "K = 41 is outside [1, #S]");
  gmap::test::expect_error([&] { fp.forward(Q.leftCols(2), S, Fs, 3, c); },
                           "FeaturePropagation::prepare", "Q has 2 columns; pass #Q by 3 points");
  gmap::test::expect_error([&] { fp.forward(Q, S.leftCols(2), Fs, 3, c); },
                           "FeaturePropagation::prepare", "S has 2 columns; pass #S by 3 points");
  gmap::test::expect_error(
      [&] { fp.forward(Q, S, Fs.topRows(10), 3, c); }, "FeaturePropagation::forward",
      "Fs has 10 rows but S has 40 points; pass one feature row per source point");
  Md Qnan = Q;
  Qnan(2, 1) = std::numeric_limits<double>::quiet_NaN();
  gmap::test::expect_error([&] { fp.prepare(Qnan, S, 3, c); }, "FeaturePropagation::prepare",
                           "Q row 2 has a NaN or infinite coordinate");
  gmap::test::expect_error([&] { fp.prepare(Md(0, 3), S, 3, c); }, "FeaturePropagation::prepare",
                           "Q is empty; pass at least one point");
  gmap::test::expect_error([&] { nn::FeaturePropagation<double>(0.0); }, "FeaturePropagation",
                           "epsilon must be > 0, got 0");
  fp.forward(Q, S, Fs, 3, c);
  gmap::test::expect_error([&] { fp.apply(Fs.topRows(10), c); }, "FeaturePropagation::apply",
                           "Fs has 10 rows but 40 sources were prepared");
  gmap::test::expect_error([&] { fp.backward(Md::Ones(Q.rows(), 2), c); },
                           "FeaturePropagation::backward", "dy is 25x2, expected 25x3");
  gmap::test::expect_error([&] { fp.backward(Md::Ones(Q.rows() - 1, 3), c); },
                           "FeaturePropagation::backward", "dy is 24x3, expected 25x3");
  EXPECT_TRUE(fp.parameters().empty());
}
