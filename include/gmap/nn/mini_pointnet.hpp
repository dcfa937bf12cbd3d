/// @file
/// gmap::nn::MiniPointNet: the Point-MAE patch encoder (Pang et al. 2022, `Encoder`), which
/// embeds each group of K points into one token.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/batch_norm.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/linear.hpp"
#include "gmap/nn/max_pool.hpp"
#include "gmap/nn/relu.hpp"

namespace gmap::nn {

/// Per group of K points (rows):
///   f = conv(a→b)(ReLU(BN(conv(3→a)(p))))       K × b
///   g = max_k f                                  1 × b
///   h = [g repeated K times | f]                 K × 2b   (global first, as Point-MAE)
///   z = conv(c→C)(ReLU(BN(conv(2b→c)(h))))       K × C
///   y = max_k z                                  1 × C
/// with kernel-size-1 convolutions as Linear and BatchNorm statistics over all G·K rows.
/// conv(2b→c) is computed in factored form, the same function up to rounding: with its weight
/// split as W = [W_g | W_f], h·Wᵀ + b = (g·W_gᵀ + b) repeated K times + f·W_fᵀ, so the global
/// half is multiplied once per group instead of once per point (a quarter of the FLOPs of
/// Point-MAE's sizes) and h is never formed. The backward is the transpose of the same form.
/// Parameters (Point-MAE names): `first_conv.0.*` (a × 3), `first_conv.1.*` (BN a),
/// `first_conv.3.*` (b × a), `second_conv.0.*` (c × 2b), `second_conv.1.*` (BN c),
/// `second_conv.3.*` (C × c). Point-MAE: a = 128, b = 256, c = 512, C = 384.
template <class Scalar, class Backend = backend::Cpu>
class MiniPointNet {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  using Lin = Linear<Scalar, Backend>;
  using BN = BatchNorm1d<Scalar, Backend>;
  /// Every sub-layer's cache.
  struct Cache {
    typename Lin::Cache conv1, conv2, conv3, conv4;
    typename BN::Cache bn1, bn2;
    typename ReLU<Scalar, Backend>::Cache relu1, relu2;
    typename MaxPool<Scalar, Backend>::Cache pool1, pool2;
    Matrix gw;   ///< G × c, g·W_gᵀ + b (the global half of conv(2b→c))
    Matrix z;    ///< (G·K) × c, conv(2b→c)'s output
    Matrix dgw;  ///< G × c, its gradient summed over each group
    Matrix df, dg;
    Eigen::Index groups = 0, k = 0;
  };

  /// @param out_channels C  @param a, b, c the hidden widths (Point-MAE: 128, 256, 512)
  /// @throws gmap::invalid_argument for a width < 1
  explicit MiniPointNet(Eigen::Index out_channels, Eigen::Index a = 128, Eigen::Index b = 256,
                        Eigen::Index c = 512)
      : b_(b),
        conv1_(3, a),
        bn1_(a),
        conv2_(a, b),
        conv3_(2 * b, c),
        bn2_(c),
        conv4_(c, out_channels) {
    set_prefix("");
  }

  /// Loads prefix + "first_conv.{0,1,3}." and prefix + "second_conv.{0,1,3}.".
  /// @throws gmap::runtime_error naming a missing or mis-shaped tensor
  void load(const io::TensorMap& weights, const std::string& prefix = "") {
    conv1_.load(weights, prefix + "first_conv.0.");
    bn1_.load(weights, prefix + "first_conv.1.");
    conv2_.load(weights, prefix + "first_conv.3.");
    conv3_.load(weights, prefix + "second_conv.0.");
    bn2_.load(weights, prefix + "second_conv.1.");
    conv4_.load(weights, prefix + "second_conv.3.");
  }
  /// Sets the name prefix used by parameters().
  void set_prefix(const std::string& prefix) {
    conv1_.set_prefix(prefix + "first_conv.0.");
    bn1_.set_prefix(prefix + "first_conv.1.");
    conv2_.set_prefix(prefix + "first_conv.3.");
    conv3_.set_prefix(prefix + "second_conv.0.");
    bn2_.set_prefix(prefix + "second_conv.1.");
    conv4_.set_prefix(prefix + "second_conv.3.");
  }
  /// Training mode for both BatchNorms (batch statistics); evaluation mode by default.
  void train(bool on = true) {
    bn1_.train(on);
    bn2_.train(on);
  }

  /// @param[in] x      (G·K) × 3, G groups of K points
  /// @param[in] groups G ≥ 1 dividing x.rows()
  /// @return G × C (reference into the cache)
  /// @throws gmap::invalid_argument for a shape mismatch
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache, Eigen::Index groups) {
    // x: (G·K, 3) -> f: (G·K, b) -> g: (G, b) -> z: (G·K, c) -> (G·K, C) -> y: (G, C)
    const Eigen::Index k = detail::group_size("MiniPointNet::forward", x.rows(), groups);
    cache.groups = 0;  // invalid until the end, should a layer throw
    const Matrix& h1 =
        relu_.forward(bn1_.forward(conv1_.forward(x, cache.conv1), cache.bn1), cache.relu1);
    const Matrix& f = conv2_.forward(h1, cache.conv2);
    const Matrix& g = pool_.forward(f, cache.pool1, groups);
    // conv(2b→c) of [g repeated | f], factored: (g·W_gᵀ + b) repeated + f·W_fᵀ
    const Matrix& W = conv3_.weight();  // c × 2b
    const Eigen::Index c = conv3_.out_features();
    detail::ensure_shape(cache.gw, groups, c);
    detail::gemm_bias<Backend>(g, W.leftCols(b_), conv3_.bias(), cache.gw);
    detail::ensure_shape(cache.z, x.rows(), c);
    Backend::gemm(f, false, W.rightCols(b_), true, Scalar(1), Scalar(0), cache.z);
    Backend::parallel_for(groups, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      for (std::ptrdiff_t i = b; i < e; ++i)
        cache.z.middleRows(i * k, k).rowwise() += cache.gw.row(i);
    });
    const Matrix& h2 = relu_.forward(bn2_.forward(cache.z, cache.bn2), cache.relu2);
    const Matrix& y = pool_.forward(conv4_.forward(h2, cache.conv4), cache.pool2, groups);
    cache.groups = groups;
    cache.k = k;
    return y;
  }

  /// Backward; ACCUMULATES into every parameter gradient.
  /// @param[in] dy G × C  @return dx, (G·K) × 3 (reference into the cache)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) {
    if (cache.groups == 0)
      detail::raise<invalid_argument>("MiniPointNet::backward",
                                      "call forward with this cache first");
    const Eigen::Index groups = cache.groups, k = cache.k;
    const Matrix& dz = pool_.backward(dy, cache.pool2);
    const Matrix& dh2 = relu_.backward(conv4_.backward(dz, cache.conv4), cache.relu2);
    const Matrix& dz1 = bn2_.backward(dh2, cache.bn2);  // (G·K) × c
    // forward was: z = (g·W_gᵀ + b) repeated + f·W_fᵀ, g = max_k f
    const Matrix& W = conv3_.weight();
    const Matrix& f = cache.conv2.y;
    const Matrix& g = cache.pool1.y;
    detail::ensure_shape(cache.dgw, groups, dz1.cols());
    for (Eigen::Index i = 0; i < groups; ++i)
      cache.dgw.row(i) = dz1.middleRows(i * k, k).colwise().sum();
    if (conv3_.has_bias()) conv3_.bias_grad() += cache.dgw.colwise().sum();
    Backend::gemm(cache.dgw, true, g, false, Scalar(1), Scalar(1),
                  conv3_.weight_grad().leftCols(b_));
    Backend::gemm(dz1, true, f, false, Scalar(1), Scalar(1), conv3_.weight_grad().rightCols(b_));
    detail::ensure_shape(cache.df, dz1.rows(), b_);
    Backend::gemm(dz1, false, W.rightCols(b_), false, Scalar(1), Scalar(0), cache.df);
    detail::ensure_shape(cache.dg, groups, b_);
    Backend::gemm(cache.dgw, false, W.leftCols(b_), false, Scalar(1), Scalar(0), cache.dg);
    cache.df += pool_.backward(cache.dg, cache.pool1);
    const Matrix& dh1 = conv2_.backward(cache.df, cache.conv2);
    return conv1_.backward(bn1_.backward(relu_.backward(dh1, cache.relu1), cache.bn1), cache.conv1);
  }

  /// Resets the accumulated gradients to zero.
  void zero_grad() {
    conv1_.zero_grad();
    bn1_.zero_grad();
    conv2_.zero_grad();
    conv3_.zero_grad();
    bn2_.zero_grad();
    conv4_.zero_grad();
  }
  /// All six sub-layers' parameters and BatchNorm buffers, in state_dict order.
  std::vector<Parameter<Scalar>> parameters() {
    auto p = conv1_.parameters();
    detail::append(p, bn1_.parameters());
    detail::append(p, conv2_.parameters());
    detail::append(p, conv3_.parameters());
    detail::append(p, bn2_.parameters());
    detail::append(p, conv4_.parameters());
    return p;
  }
  Lin& conv1() { return conv1_; }
  BN& bn1() { return bn1_; }
  Lin& conv2() { return conv2_; }
  Lin& conv3() { return conv3_; }
  BN& bn2() { return bn2_; }
  Lin& conv4() { return conv4_; }

 private:
  Eigen::Index b_;
  Lin conv1_;
  BN bn1_;
  Lin conv2_, conv3_;
  BN bn2_;
  Lin conv4_;
  ReLU<Scalar, Backend> relu_;
  MaxPool<Scalar, Backend> pool_;
};

}  // namespace gmap::nn
