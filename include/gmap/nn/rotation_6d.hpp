/// @file
/// gmap::nn::Rotation6d: the continuous 6D rotation representation (Zhou et al. 2019) mapped to
/// a rotation matrix by Gram–Schmidt.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// 6D → SO(3) by Gram–Schmidt (Zhou, Barnes, Lu, Yang and Li, "On the Continuity of Rotation
/// Representations in Neural Networks", CVPR 2019, eq. 15–16): the orientation output R_z of the
/// action-proposal network (eq. 14 of the GMAP paper). For each row x = [a1 | a2] (a1, a2 ∈ ℝ³):
///   b1 = a1/‖a1‖,  u = a2 − (b1·a2) b1,  b2 = u/‖u‖,  b3 = b1 × b2,  R = [b1 b2 b3],
/// the b's being the COLUMNS of R, so det R = +1. The output row is R row-major: column 3·r + c
/// holds R(r, c), the layout of gmap::loss::min_of_n_rotation_loss.
///
/// Degenerate inputs: both norms are clamped below at ε = tol<Scalar>::eps_12() (√ε_mach), as
/// torch.nn.functional.normalize clamps at its eps. For ‖a1‖ < ε (a1 ≈ 0) or ‖u‖ < ε (a2 ∥ a1)
/// the division is by ε instead: the output and the gradient stay finite (never NaN), but R is
/// then not orthonormal; the gradient pushes the input out of the degenerate set.
/// No parameters; load/zero_grad/parameters exist for the common layer interface.
template <class Scalar, class Backend = backend::Cpu>
class Rotation6d {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The input, the output (b1, b2, b3 are its columns) and the two norms before the clamp.
  struct Cache {
    Matrix x;      ///< N × 6, the input
    Matrix y;      ///< N × 9, R row-major
    Matrix dx;     ///< N × 6, the input gradient of the last backward
    Matrix norms;  ///< N × 2, ‖a1‖ and ‖u‖ (u = a2 − (b1·a2) b1)
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}

  /// R = [b1 b2 b3] from [a1 | a2] by Gram–Schmidt.
  /// @param[in]  x     N × 6, row i = [a1ᵀ a2ᵀ]
  /// @param[out] cache keeps x, the output and the norms for backward
  /// @return N × 9, column 3·r + c = R(r, c) (reference to cache.y)
  /// @throws gmap::invalid_argument when x does not have 6 columns
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) const {
    // x: (N, 6) -> y: (N, 9); norms: (N, 2)
    if (x.cols() != 6)
      detail::raise<invalid_argument>("Rotation6d::forward", "x has ", x.cols(),
                                      " columns; pass N × 6 rows [a1 | a2]");
    cache.x = x.template cast<Scalar>();
    const Eigen::Index n = cache.x.rows();
    detail::ensure_shape(cache.y, n, 9);
    detail::ensure_shape(cache.norms, n, 2);
    const Scalar eps = epsilon();
    Backend::parallel_for(n, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      for (std::ptrdiff_t i = b; i < e; ++i) row_forward(cache, Eigen::Index(i), eps);
    });
    return cache.y;
  }

  /// Backward pass through Gram–Schmidt; a fresh gradient (nothing accumulates).
  /// @param[in] dy N × 9, gradient w.r.t. R in the output layout
  /// @param[in,out] cache from the matching forward
  /// @return N × 6 (reference to cache.dx)
  /// @throws gmap::invalid_argument when dy is not N × 9 for the forward's N (or forward was not
  ///         called with this cache)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.y.rows() || dy.cols() != 9 || cache.y.cols() != 9)
      detail::raise<invalid_argument>("Rotation6d::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.y.rows(),
                                      "x9; call forward with this cache first");
    const Eigen::Index n = dy.rows();
    detail::ensure_shape(cache.dx, n, 6);
    const Scalar eps = epsilon();
    Backend::parallel_for(n, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      for (std::ptrdiff_t i = b; i < e; ++i) row_backward(dy, cache, Eigen::Index(i), eps);
    });
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
  /// The clamp ε on ‖a1‖ and ‖u‖: tol<Scalar>::eps_12().
  static Scalar epsilon() { return Scalar(tol<Scalar>::eps_12()); }

 private:
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;

  /// a × b, spelled out so this header needs only <Eigen/Core>.
  static Vec3 cross(const Vec3& a, const Vec3& b) {
    return Vec3(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]);
  }

  static void row_forward(Cache& c, Eigen::Index i, Scalar eps) {
    using std::sqrt;
    const Vec3 a1(c.x(i, 0), c.x(i, 1), c.x(i, 2));
    const Vec3 a2(c.x(i, 3), c.x(i, 4), c.x(i, 5));
    const Scalar n1 = sqrt(a1.squaredNorm());
    const Vec3 b1 = a1 / (n1 > eps ? n1 : eps);
    const Vec3 u = a2 - b1.dot(a2) * b1;
    const Scalar n2 = sqrt(u.squaredNorm());
    const Vec3 b2 = u / (n2 > eps ? n2 : eps);
    const Vec3 b3 = cross(b1, b2);
    c.norms(i, 0) = n1;
    c.norms(i, 1) = n2;
    for (int r = 0; r < 3; ++r) {
      c.y(i, 3 * r + 0) = b1[r];
      c.y(i, 3 * r + 1) = b2[r];
      c.y(i, 3 * r + 2) = b3[r];
    }
  }

  template <class Derived>
  static void row_backward(const Eigen::MatrixBase<Derived>& dy, Cache& c, Eigen::Index i,
                           Scalar eps) {
    Vec3 b1, b2, db1, db2, db3;
    for (int r = 0; r < 3; ++r) {
      b1[r] = c.y(i, 3 * r + 0);
      b2[r] = c.y(i, 3 * r + 1);
      db1[r] = Scalar(dy(i, 3 * r + 0));
      db2[r] = Scalar(dy(i, 3 * r + 1));
      db3[r] = Scalar(dy(i, 3 * r + 2));
    }
    const Vec3 a2(c.x(i, 3), c.x(i, 4), c.x(i, 5));
    const Scalar n1 = c.norms(i, 0), n2 = c.norms(i, 1);
    // forward was: b3 = b1 × b2   =>   db1 += b2 × db3, db2 += db3 × b1
    db1 += cross(b2, db3);
    db2 += cross(db3, b1);
    // forward was: b2 = u / max(‖u‖, ε)   =>   du = (I − b2 b2ᵀ) db2 / ‖u‖  (db2/ε when clamped)
    const Vec3 du = n2 > eps ? Vec3((db2 - b2 * b2.dot(db2)) / n2) : Vec3(db2 / eps);
    // forward was: u = a2 − (b1·a2) b1   =>   da2 = du − b1 (b1·du), db1 −= (b1·a2) du + (b1·du) a2
    const Scalar s = b1.dot(a2), t = b1.dot(du);
    const Vec3 da2 = du - b1 * t;
    db1 -= s * du + t * a2;
    // forward was: b1 = a1 / max(‖a1‖, ε)   =>   da1 = (I − b1 b1ᵀ) db1 / ‖a1‖  (db1/ε clamped)
    const Vec3 da1 = n1 > eps ? Vec3((db1 - b1 * b1.dot(db1)) / n1) : Vec3(db1 / eps);
    for (int r = 0; r < 3; ++r) {
      c.dx(i, r) = da1[r];
      c.dx(i, 3 + r) = da2[r];
    }
  }
};

}  // namespace gmap::nn
