/// @file
/// gmap::nn::Dropout: seeded inverted dropout.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// Inverted dropout (Srivastava et al. 2014): in training mode y = x ⊙ m / (1 − p) with
/// m_ij ~ Bernoulli(1 − p) drawn from a std::mt19937_64 seeded explicitly; in evaluation mode
/// (the default) y = x. The same seed and call sequence give the same masks.
template <class Scalar, class Backend = backend::Cpu>
class Dropout {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The scaled mask (0 or 1/(1 − p)) used by forward.
  struct Cache {
    Matrix mask, y, dx;
    bool training = false;
  };

  /// @param p    drop probability in [0, 1)
  /// @param seed generator seed
  /// @throws gmap::invalid_argument when p is outside [0, 1)
  explicit Dropout(double p = 0.0, std::uint64_t seed = 0) : p_(p), rng_(seed) {
    if (!(p >= 0 && p < 1))
      detail::raise<invalid_argument>("Dropout", "p must be in [0, 1), got ", p);
  }
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}
  /// Training mode draws masks; evaluation mode is the identity.
  void train(bool on = true) { training_ = on; }
  /// Restarts the mask sequence.
  void seed(std::uint64_t s) { rng_.seed(s); }

  /// @param[in] x N × C  @return N × C (reference to cache.y)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) {
    cache.training = training_ && p_ > 0;
    if (!cache.training) {
      cache.y = x;
      return cache.y;
    }
    detail::ensure_shape(cache.mask, x.rows(), x.cols());
    std::bernoulli_distribution keep(1 - p_);
    const Scalar scale = Scalar(1) / Scalar(1 - p_);
    for (Eigen::Index i = 0; i < cache.mask.size(); ++i)
      cache.mask.data()[i] = keep(rng_) ? scale : Scalar(0);
    cache.y = x.cwiseProduct(cache.mask);
    return cache.y;
  }
  /// dx = dy ⊙ mask/(1 − p) (dy in evaluation mode).  @return dx (reference to cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("Dropout::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.y.rows(), "x", cache.y.cols());
    // forward was: y = x ⊙ mask
    if (cache.training)
      cache.dx = dy.cwiseProduct(cache.mask);
    else
      cache.dx = dy;
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }

 private:
  double p_;
  bool training_ = false;
  std::mt19937_64 rng_;
};

}  // namespace gmap::nn
