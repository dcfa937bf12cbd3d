/// @file
/// gmap::nn::Linear: y = x·Wᵀ + b; also PyTorch's Conv1d with kernel size 1 over points.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <type_traits>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// Fully connected layer y = x·Wᵀ + b (torch.nn.Linear; equally torch.nn.Conv1d(in, out, 1)
/// applied to N points stacked as rows).
///
/// Parameters (state_dict names after the prefix): `weight` (out × in; PyTorch shape (out, in),
/// or (out, in, 1) when loaded from a Conv1d), `bias` (1 × out; shape (out,)) unless bias = false.
/// @tparam Scalar   float, double or an autodiff type (with backend::Reference)
/// @tparam Backend  gmap::Backend owning the products
template <class Scalar, class Backend = backend::Cpu>
class Linear {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// What forward saves for backward, plus the output buffers it reuses.
  struct Cache {
    Matrix x;   ///< N × in, the input
    Matrix y;   ///< N × out, the output
    Matrix dx;  ///< N × in, the input gradient of the last backward
  };

  /// A layer with zero weights (load or assign them).
  /// @param in_features  input channels I ≥ 1
  /// @param out_features output channels O ≥ 1
  /// @param bias         whether the layer has a bias
  /// @throws gmap::invalid_argument for a size < 1
  Linear(Eigen::Index in_features, Eigen::Index out_features, bool bias = true)
      : in_(in_features), out_(out_features), has_bias_(bias) {
    if (in_ < 1 || out_ < 1)
      detail::raise<invalid_argument>("Linear", "sizes must be >= 1, got in=", in_, " out=", out_);
    weight_ = Matrix::Zero(out_, in_);
    dweight_ = Matrix::Zero(out_, in_);
    bias_ = Matrix::Zero(1, has_bias_ ? out_ : 0);
    dbias_ = Matrix::Zero(1, has_bias_ ? out_ : 0);
    weight_shape_ = {out_, in_};
  }

  /// Loads `prefix + "weight"` ((out, in) or (out, in, 1)) and `prefix + "bias"` ((out,)).
  /// @throws gmap::runtime_error naming a missing or mis-shaped tensor
  void load(const io::TensorMap& weights, const std::string& prefix = "") {
    prefix_ = prefix;
    weight_shape_ =
        detail::load_tensor(weights, prefix + "weight", weight_, out_, in_, "Linear::load", true);
    if (has_bias_) detail::load_tensor(weights, prefix + "bias", bias_, 1, out_, "Linear::load");
  }

  /// Sets the name prefix used by parameters() without loading.
  void set_prefix(const std::string& prefix) { prefix_ = prefix; }

  /// y = x·Wᵀ + b.
  /// @param[in]  x     N × in
  /// @param[out] cache keeps x for backward; holds the output
  /// @return N × out (a reference to cache.y, valid until the next forward with this cache)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) const {
    // x: (N, I) -> y: (N, O)
    if (x.cols() != in_)
      detail::raise<invalid_argument>("Linear::forward", "input has ", x.cols(),
                                      " columns, expected ", in_);
    cache.x = x;
    return forward_cached(cache);
  }
  /// forward() on an input the caller already placed in cache.x (N × I), e.g. by swapping in
  /// the previous layer's output instead of copying it.
  /// @throws gmap::invalid_argument when cache.x has the wrong number of columns
  const Matrix& forward_cached(Cache& cache) const {
    if (cache.x.cols() != in_)
      detail::raise<invalid_argument>("Linear::forward_cached", "cache.x has ", cache.x.cols(),
                                      " columns, expected ", in_);
    detail::ensure_shape(cache.y, cache.x.rows(), out_);
    if (has_bias_) {
      detail::gemm_bias<Backend>(cache.x, weight_, bias_, cache.y);
    } else {
      Backend::gemm(cache.x, false, weight_, true, Scalar(1), Scalar(0), cache.y);
    }
    return cache.y;
  }

  /// Backward pass; ACCUMULATES dW += dyᵀ·x and db += Σ_rows dy.
  /// @param[in] dy    N × out, gradient of the loss w.r.t. the output
  /// @param[in,out] cache from the matching forward
  /// @return dx = dy·W, N × in (a reference to cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) {
    // dy: (N, O) -> dx: (N, I)
    if (dy.rows() != cache.x.rows() || dy.cols() != out_)
      detail::raise<invalid_argument>("Linear::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.x.rows(), "x", out_,
                                      "; call forward with this cache first");
    // A plain matrix is used as is; an expression is evaluated once (Eigen's GEMM needs storage).
    const auto& g = dy.eval();
    // forward was: y = x·Wᵀ + b
    if constexpr (std::is_same_v<std::remove_cvref_t<decltype(g)>, Matrix>) {
      detail::linear_backward<Backend>(g, cache.x, weight_, cache.dx, dweight_,
                                       has_bias_ ? &dbias_ : nullptr);
    } else {
      detail::ensure_shape(cache.dx, dy.rows(), in_);
      Backend::gemm(g, false, weight_, false, Scalar(1), Scalar(0), cache.dx);
      Backend::gemm(g, true, cache.x, false, Scalar(1), Scalar(1), dweight_);
      if (has_bias_) dbias_ += g.colwise().sum();
    }
    return cache.dx;
  }

  /// Resets the accumulated gradients to zero.
  void zero_grad() {
    dweight_.setZero();
    dbias_.setZero();
  }

  /// `weight` and (if present) `bias`, named prefix + "weight" / "bias".
  std::vector<Parameter<Scalar>> parameters() {
    std::vector<Parameter<Scalar>> p;
    p.push_back(detail::make_parameter(prefix_ + "weight", weight_, dweight_, weight_shape_));
    if (has_bias_) p.push_back(detail::make_parameter(prefix_ + "bias", bias_, dbias_, {out_}));
    return p;
  }

  /// out × in weight (PyTorch layout).
  Matrix& weight() { return weight_; }
  const Matrix& weight() const { return weight_; }
  /// 1 × out bias (0 columns without bias).
  Matrix& bias() { return bias_; }
  const Matrix& bias() const { return bias_; }
  /// Accumulated gradients, same shapes as weight() and bias().
  const Matrix& weight_grad() const { return dweight_; }
  const Matrix& bias_grad() const { return dbias_; }
  /// The same, writable: for an owner that computes this layer's product in another form
  /// (model::Pfe's factored first conv) and ACCUMULATES the gradients itself.
  Matrix& weight_grad() { return dweight_; }
  Matrix& bias_grad() { return dbias_; }
  Eigen::Index in_features() const { return in_; }
  Eigen::Index out_features() const { return out_; }
  bool has_bias() const { return has_bias_; }

 private:
  Eigen::Index in_, out_;
  bool has_bias_;
  Matrix weight_, dweight_, bias_, dbias_;
  std::vector<std::int64_t> weight_shape_;
  std::string prefix_;
};

}  // namespace gmap::nn
