/// @file
/// gmap::nn::GELU: the exact (erf) Gaussian error linear unit, y = x·Φ(x).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>
#include <type_traits>
#include <unsupported/Eigen/SpecialFunctions>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// y = x·Φ(x) = ½·x·(1 + erf(x/√2)) (Hendrycks & Gimpel 2016; torch.nn.GELU(approximate='none')).
/// dy/dx = Φ(x) + x·φ(x), φ(x) = exp(−x²/2)/√(2π). float and double use Eigen's vectorized
/// erf/exp; other scalars call erf/exp through ADL.
template <class Scalar, class Backend = backend::Cpu>
class GELU {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The input (backward needs Φ(x) and φ(x)).
  struct Cache {
    Matrix x, y, dx;
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}

  /// @param[in] x N × C  @return N × C (reference to cache.y)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) const {
    cache.x = x;
    return forward_cached(cache);
  }
  /// forward() on an input the caller already placed in cache.x (e.g. swapped in, not copied).
  const Matrix& forward_cached(Cache& cache) const {
    const Matrix& x = cache.x;
    detail::ensure_shape(cache.y, x.rows(), x.cols());
    Backend::parallel_for(x.rows(), [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      auto xi = cache.x.middleRows(b, e - b).array();
      auto yi = cache.y.middleRows(b, e - b).array();
      if constexpr (std::is_same_v<Scalar, float> || std::is_same_v<Scalar, double>) {
        yi = Scalar(0.5) * xi * (Scalar(1) + (xi * Scalar(M_SQRT1_2)).erf());
      } else {
        using std::erf;
        for (Eigen::Index i = 0; i < xi.rows(); ++i)
          for (Eigen::Index j = 0; j < xi.cols(); ++j)
            yi(i, j) = Scalar(0.5) * xi(i, j) * (Scalar(1) + erf(xi(i, j) * Scalar(M_SQRT1_2)));
      }
    });
    return cache.y;
  }

  /// dx = dy ⊙ (Φ(x) + x·φ(x)).  @param[in] dy N × C  @return dx (reference to cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.x.rows() || dy.cols() != cache.x.cols())
      detail::raise<invalid_argument>("GELU::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.x.rows(), "x", cache.x.cols());
    detail::ensure_shape(cache.dx, dy.rows(), dy.cols());
    // forward was: y = ½·x·(1 + erf(x/√2))
    const Scalar inv_sqrt_2pi(0.3989422804014326779399460599343818684759L);
    Backend::parallel_for(dy.rows(), [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      auto xi = cache.x.middleRows(b, e - b).array();
      auto dxi = cache.dx.middleRows(b, e - b).array();
      auto dyi = dy.middleRows(b, e - b).array();
      if constexpr (std::is_same_v<Scalar, float> || std::is_same_v<Scalar, double>) {
        dxi = dyi * (Scalar(0.5) * (Scalar(1) + (xi * Scalar(M_SQRT1_2)).erf()) +
                     xi * inv_sqrt_2pi * (Scalar(-0.5) * xi.square()).exp());
      } else {
        using std::erf;
        using std::exp;
        for (Eigen::Index i = 0; i < xi.rows(); ++i)
          for (Eigen::Index j = 0; j < xi.cols(); ++j) {
            const Scalar x = xi(i, j);
            dxi(i, j) = dyi(i, j) * (Scalar(0.5) * (Scalar(1) + erf(x * Scalar(M_SQRT1_2))) +
                                     x * inv_sqrt_2pi * exp(Scalar(-0.5) * x * x));
          }
      }
    });
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
};

}  // namespace gmap::nn
