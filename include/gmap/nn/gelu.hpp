/// @file
/// gmap::nn::GELU: the exact (erf) Gaussian error linear unit, y = x·Φ(x).
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <algorithm>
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
    for_blocks(x.size(), [&](Eigen::Index s, Eigen::Index len) {
      const ConstArray xi(x.data() + s, len);
      Array yi(cache.y.data() + s, len);
      if constexpr (std::is_same_v<Scalar, float> || std::is_same_v<Scalar, double>) {
        yi = Scalar(0.5) * xi * (Scalar(1) + (xi * Scalar(M_SQRT1_2)).erf());
      } else {
        using std::erf;
        for (Eigen::Index i = 0; i < len; ++i)
          yi(i) = Scalar(0.5) * xi(i) * (Scalar(1) + erf(xi(i) * Scalar(M_SQRT1_2)));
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
    cache.dx = dy;  // then scaled in place, so dy may be any expression
    // forward was: y = ½·x·(1 + erf(x/√2))
    const Scalar inv_sqrt_2pi(0.3989422804014326779399460599343818684759L);
    for_blocks(cache.x.size(), [&](Eigen::Index s, Eigen::Index len) {
      const ConstArray xi(cache.x.data() + s, len);
      Array dxi(cache.dx.data() + s, len);
      if constexpr (std::is_same_v<Scalar, float> || std::is_same_v<Scalar, double>) {
        dxi *= Scalar(0.5) * (Scalar(1) + (xi * Scalar(M_SQRT1_2)).erf()) +
               xi * inv_sqrt_2pi * (Scalar(-0.5) * xi.square()).exp();
      } else {
        using std::erf;
        using std::exp;
        for (Eigen::Index i = 0; i < len; ++i) {
          const Scalar v = xi(i);
          dxi(i) *= Scalar(0.5) * (Scalar(1) + erf(v * Scalar(M_SQRT1_2))) +
                    v * inv_sqrt_2pi * exp(Scalar(-0.5) * v * v);
        }
      }
    });
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }

 private:
  using Array = Eigen::Map<Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  using ConstArray = Eigen::Map<const Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  /// Runs f(start, length) over the flat storage in blocks of kBlock elements (a multiple of
  /// every SIMD width) split over the threads. Which elements take Eigen's packet erf/exp and
  /// which its scalar tail then depends on the size only, never on the number of threads (rows
  /// split per thread made the results differ between GMAP_NUM_THREADS=1 and 2 on AVX-512).
  template <class F>
  static void for_blocks(Eigen::Index size, F&& f) {
    constexpr Eigen::Index kBlock = 1024;
    Backend::parallel_for((size + kBlock - 1) / kBlock,
                          [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
                            const Eigen::Index s = Eigen::Index(b) * kBlock;
                            f(s, std::min<Eigen::Index>(size, Eigen::Index(e) * kBlock) - s);
                          });
  }
};

}  // namespace gmap::nn
