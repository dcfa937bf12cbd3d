/// @file
/// gmap::nn::Mlp: the transformer feed-forward block fc1 → GELU → fc2 (timm's Mlp).
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/gelu.hpp"
#include "gmap/nn/linear.hpp"

namespace gmap::nn {

/// y = fc2(GELU(fc1(x))). Parameters: `fc1.weight` (hidden × in), `fc1.bias`, `fc2.weight`
/// (out × hidden), `fc2.bias`.
template <class Scalar, class Backend = backend::Cpu>
class Mlp {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The three sub-layers' caches.
  struct Cache {
    typename Linear<Scalar, Backend>::Cache fc1, fc2;
    typename GELU<Scalar, Backend>::Cache act;
  };
  /// @param in_features in ≥ 1  @param hidden_features hidden ≥ 1
  /// @param out_features out (0: same as in)
  Mlp(Eigen::Index in_features, Eigen::Index hidden_features, Eigen::Index out_features = 0)
      : fc1_(in_features, hidden_features),
        fc2_(hidden_features, out_features > 0 ? out_features : in_features) {
    set_prefix("");
  }

  /// Loads prefix + "fc1.*" and prefix + "fc2.*".
  /// @throws gmap::runtime_error naming a missing or mis-shaped tensor
  void load(const io::TensorMap& weights, const std::string& prefix = "") {
    fc1_.load(weights, prefix + "fc1.");
    fc2_.load(weights, prefix + "fc2.");
  }
  /// Sets the name prefix used by parameters().
  void set_prefix(const std::string& prefix) {
    fc1_.set_prefix(prefix + "fc1.");
    fc2_.set_prefix(prefix + "fc2.");
  }
  /// @param[in] x N × in  @return N × out (reference into the cache)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) const {
    // Each layer's input is the previous layer's output: swapped into its cache, not copied
    // (fc1's y and GELU's y are not needed by any backward; 2·N·hidden floats saved).
    cache.fc1.x = x;
    return forward_cached(cache);
  }
  /// forward() on the input already stored in `cache.fc1.x` (N × in), e.g. swapped in by the
  /// caller instead of copied (TransformerBlock does so with norm2's output).
  const Matrix& forward_cached(Cache& cache) const {
    hidden_forward(cache);
    return fc2_.forward_cached(cache.fc2);
  }
  /// out = residual + forward_cached(cache), the residual sum fused into fc2's store where the
  /// backend can (TransformerBlock's x₁ + mlp(norm2(x₁))); cache.fc2.y is then not written.
  /// residual: N × out_features, another matrix than `out`.
  /// @throws gmap::invalid_argument for a residual of another shape
  const Matrix& forward_cached_residual(Cache& cache, const Matrix& residual, Matrix& out) const {
    hidden_forward(cache);
    if (residual.rows() != cache.fc2.x.rows() || residual.cols() != fc2_.out_features() ||
        &residual == &out)
      detail::raise<invalid_argument>("Mlp::forward_cached_residual", "residual is ",
                                      residual.rows(), "x", residual.cols(), ", expected ",
                                      cache.fc2.x.rows(), "x", fc2_.out_features(),
                                      " and another matrix than out");
    if constexpr (detail::fused_epilogue<Backend, Scalar>) {
      Backend::linear_epilogue(cache.fc2.x, fc2_.weight(), fc2_.has_bias() ? &fc2_.bias() : nullptr,
                               &residual, out, nullptr);
    } else {
      const Matrix& y = fc2_.forward_cached(cache.fc2);
      detail::ensure_shape(out, y.rows(), y.cols());
      out = residual + y;
    }
    return out;
  }
  /// Backward; ACCUMULATES into fc1/fc2 gradients.  @param[in] dy N × out  @return dx, N × in
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) {
    return fc1_.backward(act_.backward(fc2_.backward(dy, cache.fc2), cache.act), cache.fc1);
  }
  /// Resets the accumulated gradients to zero.
  void zero_grad() {
    fc1_.zero_grad();
    fc2_.zero_grad();
  }
  /// fc1.weight, fc1.bias, fc2.weight, fc2.bias.
  std::vector<Parameter<Scalar>> parameters() {
    auto p = fc1_.parameters();
    detail::append(p, fc2_.parameters());
    return p;
  }
  Linear<Scalar, Backend>& fc1() { return fc1_; }
  Linear<Scalar, Backend>& fc2() { return fc2_; }

 private:
  // fc1 and GELU: the pre-activation lands in cache.act.x and GELU's output in cache.fc2.x, by
  // one fused store where the backend can, else by swapping each output into the next cache.
  void hidden_forward(Cache& cache) const {
    if constexpr (detail::fused_epilogue<Backend, Scalar>) {
      if (cache.fc1.x.cols() != fc1_.in_features())
        detail::raise<invalid_argument>("Mlp::forward", "input has ", cache.fc1.x.cols(),
                                        " columns, expected ", fc1_.in_features());
      Backend::linear_epilogue(cache.fc1.x, fc1_.weight(), fc1_.has_bias() ? &fc1_.bias() : nullptr,
                               nullptr, cache.act.x, &cache.fc2.x);
    } else {
      fc1_.forward_cached(cache.fc1);
      cache.act.x.swap(cache.fc1.y);
      act_.forward_cached(cache.act);
      cache.fc2.x.swap(cache.act.y);
    }
  }

  Linear<Scalar, Backend> fc1_, fc2_;
  GELU<Scalar, Backend> act_;
};

}  // namespace gmap::nn
