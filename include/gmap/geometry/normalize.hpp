/// @file
/// Point-cloud normalization, eq. 1 of the GMAP paper: centre on the mean, scale by the largest
/// distance to it, with the maps back to the input frame.
/// Thread safety: no shared state; calls from several threads at once are safe when each passes
/// its own workspace and outputs (their parallel loops share the global pool, which runs one at
/// a time; tests/concurrency/geometry.cpp).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/geometry/detail/check.hpp"

namespace gmap {

/// The normalized cloud X' = (X − c) / s and the similarity that produced it (eq. 1).
///
/// Invariant: `points.row(i) == (X.row(i) − center) / scale` for the input X, `scale > 0`.
/// Points map with `to_input`/`to_normalized`; unit directions (joint axes, normals) are
/// unchanged by a translation and a uniform scale, so `direction_to_input` only re-normalizes;
/// displacement vectors and lengths scale (`vector_to_input`, `length_to_input`).
template <class Scalar>
struct NormalizeResult {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  RowMatrix<Scalar> points;          ///< #P by 3 normalized points X'
  Vector3 center = Vector3::Zero();  ///< c = mean of the input rows
  Scalar scale = Scalar(1);          ///< s = max_i ‖x_i − c‖, or 1 if all points coincide

  /// Maps #N by 3 normalized points back to the input frame: x = x'·s + c.
  template <class Derived>
  RowMatrix<Scalar> to_input(const Eigen::MatrixBase<Derived>& Xn) const {
    return ((Xn.template cast<Scalar>() * scale).rowwise() + center.transpose()).eval();
  }
  /// Maps #N by 3 input-frame points into the normalized frame: x' = (x − c)/s.
  template <class Derived>
  RowMatrix<Scalar> to_normalized(const Eigen::MatrixBase<Derived>& X) const {
    return ((X.template cast<Scalar>().rowwise() - center.transpose()) / scale).eval();
  }
  /// Maps #N by 3 directions to the input frame. A similarity without rotation keeps
  /// directions, so this returns them re-normalized to unit length (zero rows stay zero).
  template <class Derived>
  RowMatrix<Scalar> direction_to_input(const Eigen::MatrixBase<Derived>& D) const {
    RowMatrix<Scalar> out = D.template cast<Scalar>();
    for (Eigen::Index i = 0; i < out.rows(); ++i) {
      Scalar n = out.row(i).norm();
      if (n > Scalar(0)) out.row(i) /= n;
    }
    return out;
  }
  /// Maps #N by 3 input-frame directions to the normalized frame (the same re-normalization).
  template <class Derived>
  RowMatrix<Scalar> direction_to_normalized(const Eigen::MatrixBase<Derived>& D) const {
    return direction_to_input(D);
  }
  /// Maps #N by 3 displacement vectors (e.g. a predicted translation) back: v = v'·s.
  template <class Derived>
  RowMatrix<Scalar> vector_to_input(const Eigen::MatrixBase<Derived>& V) const {
    return (V.template cast<Scalar>() * scale).eval();
  }
  /// Maps #N by 3 input-frame displacement vectors into the normalized frame: v' = v/s.
  template <class Derived>
  RowMatrix<Scalar> vector_to_normalized(const Eigen::MatrixBase<Derived>& V) const {
    return (V.template cast<Scalar>() / scale).eval();
  }
  /// A length (distance, prismatic travel) in the input frame: l = l'·s.
  Scalar length_to_input(Scalar l) const { return l * scale; }
  /// A length in the normalized frame: l' = l/s.
  Scalar length_to_normalized(Scalar l) const { return l / scale; }
};

/// Normalizes a cloud in place of an output (eq. 1):
/// X' = (X − (1/N)Σx_i) / max_i ‖x_i − (1/N)Σx_j‖.
/// The mean and the radius are accumulated in the input's precision (a long cloud in float
/// loses about log2(N) bits in the mean, well below eps_12 for N ≤ 10⁶).
/// An all-identical cloud (radius 0) is valid: scale is then 1 and every normalized point is 0.
/// @param[in]  P    #P by 3 points, finite, #P ≥ 1
/// @param[out] out  receives points (#P by 3, storage reused), center and scale
/// @throws gmap::invalid_argument if P is empty, not #P by 3, or has NaN/inf coordinates
template <class DerivedP, class Scalar>
void normalize(const Eigen::MatrixBase<DerivedP>& P, NormalizeResult<Scalar>& out) {
  using std::sqrt;
  detail::check_cloud("normalize", "P", P);
  const Eigen::Index n = P.rows();
  Eigen::Matrix<Scalar, 3, 1> c = Eigen::Matrix<Scalar, 3, 1>::Zero();
  for (Eigen::Index i = 0; i < n; ++i) c += P.row(i).transpose().template cast<Scalar>();
  c /= Scalar(n);
  Scalar r2 = Scalar(0);
  for (Eigen::Index i = 0; i < n; ++i)
    r2 = std::max(r2, (P.row(i).transpose().template cast<Scalar>() - c).squaredNorm());
  const Scalar r = sqrt(r2);
  out.center = c;
  out.scale = r > Scalar(0) ? r : Scalar(1);
  detail::geo_resize(out.points, n, 3);
  out.points = (P.template cast<Scalar>().rowwise() - c.transpose()) / out.scale;
}

/// Return-by-value form of normalize (eq. 1).
/// @param[in] P  #P by 3 points, finite, #P ≥ 1
/// @return r.points (#P by 3), r.center (3), r.scale
/// @throws gmap::invalid_argument as the out-parameter form
template <class DerivedP>
NormalizeResult<typename DerivedP::Scalar> normalize(const Eigen::MatrixBase<DerivedP>& P) {
  NormalizeResult<typename DerivedP::Scalar> r;
  normalize(P, r);
  return r;
}

}  // namespace gmap
