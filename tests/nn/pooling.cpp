// MaxPool, MeanPool, Concat and Gather (grouping and merging layers).
#include <gtest/gtest.h>

#include <random>

#include "error_check.hpp"
#include "gmap/nn/concat.hpp"
#include "gmap/nn/gather.hpp"
#include "gmap/nn/max_pool.hpp"
#include "gmap/nn/mean_pool.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;

template class gmap::nn::MaxPool<float, Cpu>;
template class gmap::nn::MaxPool<double, Reference>;
template class gmap::nn::MeanPool<float, Cpu>;
template class gmap::nn::MeanPool<double, Reference>;
template class gmap::nn::Concat<float, Cpu>;
template class gmap::nn::Concat<double, Reference>;
template class gmap::nn::Gather<float, Cpu>;
template class gmap::nn::Gather<double, Reference>;

TEST(MaxPool, GroupsForwardArgmaxAndGradientCheck) {
  const Md x = random_matrix(12, 5, 1);  // 3 groups of 4
  nn::MaxPool<double> pool;
  nn::MaxPool<double>::Cache c;
  const Md y = pool.forward(x, c, 3);
  ASSERT_EQ(y.rows(), 3);
  for (int g = 0; g < 3; ++g)
    for (int j = 0; j < 5; ++j) {
      EXPECT_EQ(y(g, j), x.block(4 * g, j, 4, 1).maxCoeff());
      EXPECT_EQ(x(c.argmax(g, j), j), y(g, j));
    }
  const Md all = pool.forward(x, c);
  EXPECT_EQ(all, x.colwise().maxCoeff());
  for (Eigen::Index groups : {1, 3, 12}) {
    auto f = [groups](auto& l, const auto& xx, auto& cc) -> const auto& {
      return l.forward(xx, cc, groups);
    };
    nn::MaxPool<double, Reference> ref;
    gmap::test_nn::expect_gradients_match(ref, x, f, 2);
    gmap::test_nn::expect_gradients_match(pool, x, f, 2);
  }
  Md tie = Md::Ones(3, 1);
  pool.forward(tie, c);
  EXPECT_EQ(c.argmax(0, 0), 0);  // ties go to the first row, as torch.max
  using gmap::test::expect_error;
  expect_error([&] { pool.forward(x, c, 5); }, "MaxPool::forward",
               "cannot split 12 rows into 5 equal groups; pass (G·K) rows with groups = G >= 1");
  expect_error([&] { pool.forward(x, c, 0); }, "MaxPool::forward",
               "cannot split 12 rows into 0 equal groups");
  expect_error([&] { pool.forward(x, c, 13); }, "MaxPool::forward",
               "cannot split 12 rows into 13 equal groups");
  expect_error([&] { pool.backward(Md::Zero(2, 2), c); }, "MaxPool::backward",
               "dy is 2x2, expected 1x1");
}

// Plain row-major storage (a matrix, a block of a wider one) takes a vectorised path; an
// expression takes the generic loop. Both give the same maxima and argmax rows, ties included.
TEST(MaxPool, StoragePathEqualsGenericPathWithTies) {
  using Mf = gmap::RowMatrix<float>;
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> level(0, 3);  // few distinct values: many ties
  Mf wide(64, 45);
  for (Eigen::Index i = 0; i < wide.rows(); ++i)
    for (Eigen::Index j = 0; j < wide.cols(); ++j) wide(i, j) = float(level(rng)) - 1.5f;
  nn::MaxPool<float> pool;
  nn::MaxPool<float>::Cache fast, block, generic;
  for (Eigen::Index groups : {1, 4, 16, 64}) {
    const Mf x = wide.leftCols(37);
    pool.forward(x, fast, groups);
    pool.forward(wide.leftCols(37), block, groups);
    pool.forward(x * 1.0f, generic, groups);  // an expression: no direct access
    EXPECT_EQ(fast.y, generic.y) << groups;
    EXPECT_EQ(fast.argmax, generic.argmax) << groups;
    EXPECT_EQ(block.y, generic.y) << groups;
    EXPECT_EQ(block.argmax, generic.argmax) << groups;
    const Eigen::Index k = x.rows() / groups;
    for (Eigen::Index g = 0; g < groups; ++g)
      for (Eigen::Index j = 0; j < x.cols(); ++j) {  // the first row holding the maximum
        Eigen::Index first = g * k;
        while (x(first, j) != fast.y(g, j)) ++first;
        EXPECT_EQ(fast.argmax(g, j), first);
      }
  }
}

TEST(MeanPool, GroupsForwardAndGradientCheck) {
  const Md x = random_matrix(12, 5, 3);
  nn::MeanPool<double> pool;
  nn::MeanPool<double>::Cache c;
  const Md y = pool.forward(x, c, 4);
  for (int g = 0; g < 4; ++g)
    for (int j = 0; j < 5; ++j)
      EXPECT_NEAR(y(g, j), (x(3 * g, j) + x(3 * g + 1, j) + x(3 * g + 2, j)) / 3,
                  4 * gmap::tol<double>::eps());
  auto f = [](auto& l, const auto& xx, auto& cc) -> const auto& { return l.forward(xx, cc, 4); };
  gmap::test_nn::expect_gradients_match(pool, x, f, 4);
  gmap::test::expect_error([&] { pool.forward(x, c, 5); }, "MeanPool::forward",
                           "cannot split 12 rows into 5 equal groups");
  gmap::test::expect_error([&] { pool.backward(Md::Zero(3, 5), c); }, "MeanPool::backward",
                           "dy is 3x5, expected 4x5");
}

TEST(Concat, ForwardAndSplitBackward) {
  const Md a = random_matrix(4, 2, 5), b = random_matrix(4, 3, 6);
  nn::Concat<double> cat;
  nn::Concat<double>::Cache c;
  const Md y = cat.forward(a, b, c);
  EXPECT_EQ(y.leftCols(2), a);
  EXPECT_EQ(y.rightCols(3), b);
  const Md dy = random_matrix(4, 5, 7);
  const Md da = cat.backward(dy, c);
  EXPECT_EQ(da, dy.leftCols(2));
  EXPECT_EQ(c.db, dy.rightCols(3));
  gmap::test::expect_error([&] { cat.forward(a, random_matrix(3, 3, 8), c); }, "Concat::forward",
                           "row counts differ: 4 vs 3");
  gmap::test::expect_error([&] { cat.backward(Md::Zero(4, 4), c); }, "Concat::backward",
                           "dy is 4x4, expected 4x5");
}

TEST(Gather, RepeatedIndicesScatterAddAndGradientCheck) {
  const Md x = random_matrix(5, 3, 9);
  const std::vector<int> idx = {4, 0, 4, 2};
  nn::Gather<double> gather;
  nn::Gather<double>::Cache c;
  const Md y = gather.forward(x, idx, c);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(y.row(i), x.row(idx[i]));
  auto f = [&](auto& l, const auto& xx, auto& cc) -> const auto& { return l.forward(xx, idx, cc); };
  gmap::test_nn::expect_gradients_match(gather, x, f, 10);
  gather.forward(x, idx, c);
  const Md dx = gather.backward(Md::Ones(4, 3), c);
  EXPECT_EQ(dx(4, 0), 2.0);
  EXPECT_EQ(dx(1, 0), 0.0);
  const std::vector<int> bad = {0, 5};
  gmap::test::expect_error([&] { gather.forward(x, bad, c); }, "Gather::forward",
                           "index 5 at position 1 is outside [0, 5)");
  const std::vector<int> neg = {-1};
  gmap::test::expect_error([&] { gather.forward(x, neg, c); }, "Gather::forward",
                           "index -1 at position 0 is outside [0, 5)");
}

TEST(Gather, IndexMatrixIsFlattenedRowMajor) {
  const Md x = random_matrix(6, 3, 11);
  gmap::IndexMatrix idx(3, 2);
  idx << 5, 0, 2, 2, 1, 4;  // m = 3 centres, k = 2 neighbours, a repeat in row 1
  nn::Gather<double> gather;
  nn::Gather<double>::Cache c;
  const Md y = gather.forward(x, idx, c);
  ASSERT_EQ(y.rows(), 6);
  for (int i = 0; i < 3; ++i)
    for (int t = 0; t < 2; ++t) EXPECT_EQ(y.row(i * 2 + t), x.row(idx(i, t)));
  // The same rows as the list form over the row-major flattening.
  const std::vector<Eigen::Index> flat = {5, 0, 2, 2, 1, 4};
  nn::Gather<double>::Cache cl;
  EXPECT_EQ(gather.forward(x, flat, cl), y);
  auto f = [&](auto& l, const auto& xx, auto& cc) -> const auto& { return l.forward(xx, idx, cc); };
  nn::Gather<double, Reference> ref;
  gmap::test_nn::expect_gradients_match(ref, x, f, 12);
  gmap::test_nn::expect_gradients_match(gather, x, f, 12);
  gather.forward(x, idx, c);
  const Md dx = gather.backward(Md::Ones(6, 3), c);
  EXPECT_EQ(dx(2, 0), 2.0);  // index 2 appears twice
  EXPECT_EQ(dx(3, 0), 0.0);
  EXPECT_EQ(dx, gather.backward(Md::Ones(6, 3), c));  // fresh, not accumulated
  gmap::IndexMatrix bad = idx;
  bad(2, 1) = 6;
  gmap::test::expect_error([&] { gather.forward(x, bad, c); }, "Gather::forward",
                           "index 6 at position 5 is outside [0, 6)");
  bad(2, 1) = -1;
  gmap::test::expect_error([&] { gather.forward(x, bad, c); }, "Gather::forward",
                           "index -1 at position 5");
  gather.forward(x, idx, c);
  gmap::test::expect_error([&] { gather.backward(Md::Ones(5, 3), c); }, "Gather::backward",
                           "dy is 5x3, expected 6x3");
}
