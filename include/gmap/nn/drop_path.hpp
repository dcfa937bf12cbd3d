/// @file
/// gmap::nn::DropPath: seeded stochastic depth, one keep/drop decision per sample.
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
#include "gmap/nn/max_pool.hpp"

namespace gmap::nn {

/// Stochastic depth (Huang, Sun, Liu, Sedra and Weinberger, "Deep Networks with Stochastic
/// Depth", ECCV 2016), as timm's drop_path applies it to a residual branch: in training mode
/// each of the B samples (a group of T consecutive rows) is kept with probability 1 − p and
/// then scaled by 1/(1 − p), or zeroed whole, y(b·T + t) = x(b·T + t) · m_b/(1 − p) with
/// m_b ~ Bernoulli(1 − p) from a std::mt19937_64 seeded explicitly; in evaluation mode (the
/// default) y = x. The same seed and call sequence give the same decisions (one draw per sample).
template <class Scalar, class Backend = backend::Cpu>
class DropPath {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The per-sample scale (0 or 1/(1 − p)) used by forward.
  struct Cache {
    Matrix scale;            ///< B × 1 (training mode only)
    Eigen::Index batch = 0;  ///< B (0 before the first forward)
    bool training = false;   ///< whether the forward drew decisions
    Matrix y;                ///< (B·T) × C, the output
    Matrix dx;               ///< (B·T) × C, the input gradient of the last backward
  };

  /// @param p    drop probability in [0, 1) (timm's drop_prob)
  /// @param seed generator seed
  /// @throws gmap::invalid_argument when p is outside [0, 1)
  explicit DropPath(double p = 0.0, std::uint64_t seed = 0) : p_(p), rng_(seed) {
    if (!(p >= 0 && p < 1))
      detail::raise<invalid_argument>("DropPath", "p must be in [0, 1), got ", p);
  }
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}
  /// Training mode draws decisions; evaluation mode is the identity.
  void train(bool on = true) { training_ = on; }
  /// Restarts the decision sequence.
  void seed(std::uint64_t s) { rng_.seed(s); }
  /// The drop probability p.
  double p() const { return p_; }

  /// @param[in]  x     (B·T) × C, B samples of T consecutive rows
  /// @param[out] cache keeps the per-sample scale
  /// @param[in]  batch B ≥ 1 dividing x.rows()
  /// @return (B·T) × C (reference to cache.y)
  /// @throws gmap::invalid_argument when B does not divide the rows
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache, Eigen::Index batch = 1) {
    // x: (B·T, C) -> y: (B·T, C); scale: (B, 1)
    const Eigen::Index t = detail::group_size("DropPath::forward", x.rows(), batch);
    cache.batch = batch;
    cache.training = training_ && p_ > 0;
    if (!cache.training) {
      cache.y = x.template cast<Scalar>();
      return cache.y;
    }
    detail::ensure_shape(cache.scale, batch, 1);
    std::bernoulli_distribution keep(1 - p_);
    const Scalar s = Scalar(1) / Scalar(1 - p_);
    for (Eigen::Index b = 0; b < batch; ++b) cache.scale(b, 0) = keep(rng_) ? s : Scalar(0);
    detail::ensure_shape(cache.y, x.rows(), x.cols());
    for (Eigen::Index b = 0; b < batch; ++b)
      cache.y.middleRows(b * t, t) =
          x.middleRows(b * t, t).template cast<Scalar>() * cache.scale(b, 0);
    return cache.y;
  }

  /// dx(b·T + t) = dy(b·T + t) · m_b/(1 − p) (dy in evaluation mode); a fresh gradient.
  /// @param[in] dy (B·T) × C  @return (B·T) × C (reference to cache.dx)
  /// @throws gmap::invalid_argument when dy's shape differs from the forward output
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (cache.batch < 1 || dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("DropPath::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.y.rows(), "x", cache.y.cols(),
                                      "; call forward with this cache first");
    if (!cache.training) {
      cache.dx = dy.template cast<Scalar>();
      return cache.dx;
    }
    const Eigen::Index t = dy.rows() / cache.batch;
    detail::ensure_shape(cache.dx, dy.rows(), dy.cols());
    // forward was: y(b·T + t) = x(b·T + t) · scale(b)
    for (Eigen::Index b = 0; b < cache.batch; ++b)
      cache.dx.middleRows(b * t, t) =
          dy.middleRows(b * t, t).template cast<Scalar>() * cache.scale(b, 0);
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
