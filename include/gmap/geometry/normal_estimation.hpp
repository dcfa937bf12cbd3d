/// @file
/// Surface normals by PCA of the K-neighbourhood (the eigenvector of the smallest eigenvalue of
/// the neighbourhood covariance; Hoppe et al. 1992), oriented toward a viewpoint. The planner
/// uses the single-point form for the push/pull direction at a contact point.
/// Thread safety: no shared state; calls from several threads at once are safe when each passes
/// its own workspace and outputs (their parallel loops share the global pool, which runs one at
/// a time; tests/concurrency/geometry.cpp).
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/geometry/detail/check.hpp"
#include "gmap/geometry/knn.hpp"

namespace gmap {

namespace detail {

/// Normal of the neighbourhood rows `idx[0..K)` of P, oriented so that n·(viewpoint − p) ≥ 0.
/// A degenerate neighbourhood (all points equal: zero covariance) has no plane; the normal is
/// then the unit direction from p to the viewpoint, or +z if the viewpoint is p itself.
template <class Scalar, class DerivedP, class IndexRow>
Eigen::Matrix<Scalar, 3, 1> pca_normal(const Eigen::MatrixBase<DerivedP>& P, const IndexRow& idx,
                                       Eigen::Index K, const Eigen::Matrix<Scalar, 3, 1>& p,
                                       const Eigen::Matrix<Scalar, 3, 1>& viewpoint) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  // Plain scalar accumulation (GCC 12 reports false -Warray-bounds on Eigen's packet loads of
  // 3-vectors here).
  Scalar mean[3] = {0, 0, 0};
  for (Eigen::Index k = 0; k < K; ++k)
    for (int c = 0; c < 3; ++c) mean[c] += Scalar(P(idx(k), c));
  for (int c = 0; c < 3; ++c) mean[c] /= Scalar(K);
  Eigen::Matrix<Scalar, 3, 3> cov;
  cov.setZero();
  for (Eigen::Index k = 0; k < K; ++k) {
    Scalar d[3];
    for (int c = 0; c < 3; ++c) d[c] = Scalar(P(idx(k), c)) - mean[c];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) cov(r, c) += d[r] * d[c];
  }
  Vec3 to_view;
  for (int c = 0; c < 3; ++c) to_view(c) = viewpoint(c) - p(c);
  Vec3 n;
  // Zero covariance up to rounding relative to the coordinates' magnitude.
  const Scalar scale2 =
      std::max(Scalar(1), mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]);
  if (cov.trace() <= tol<Scalar>::eps() * scale2 * Scalar(K)) {
    const Scalar len = to_view.norm();
    n = len > Scalar(0) ? Vec3(to_view / len) : Vec3::UnitZ();
    return n;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<Scalar, 3, 3>> eig(cov);
  n = eig.eigenvectors().col(0).normalized();  // eigenvalues ascend
  if (n.dot(to_view) < Scalar(0)) n = -n;
  return n;
}

template <class DerivedV>
void check_viewpoint(const char* fn, const Eigen::MatrixBase<DerivedV>& v) {
  if (v.size() != 3)
    raise<invalid_argument>(fn, "viewpoint has ", v.size(), " entries; pass a 3-vector");
  if (!v.allFinite())
    raise<invalid_argument>(fn, "viewpoint is not finite; pass a finite camera position");
}

}  // namespace detail

/// Reusable scratch of estimate_normals (the KNN workspace and its results).
template <class Scalar>
struct NormalWorkspace {
  KnnWorkspace<Scalar> knn;
  IndexMatrix indices;
  RowMatrix<Scalar> squared_distances;
};

/// Normals of every point of P: PCA of its K nearest points (itself included), the eigenvector
/// of the smallest covariance eigenvalue, flipped to face `viewpoint` (n·(v − p) ≥ 0). See
/// detail::pca_normal for degenerate neighbourhoods.
/// @param[in]  P          #P by 3 points, finite
/// @param[in]  K          neighbourhood size, 1 ≤ K ≤ #P (3 or more for a meaningful plane)
/// @param[in]  viewpoint  3-vector, e.g. the camera centre
/// @param[out] N          #P by 3 unit normals
/// @param[in,out] ws      scratch memory (steady state allocates nothing)
/// @throws gmap::invalid_argument for a bad cloud, K outside [1, #P] or a bad viewpoint
template <class DerivedP, class DerivedV, class DerivedN, class Scalar>
void estimate_normals(const Eigen::MatrixBase<DerivedP>& P, Eigen::Index K,
                      const Eigen::MatrixBase<DerivedV>& viewpoint,
                      Eigen::PlainObjectBase<DerivedN>& N, NormalWorkspace<Scalar>& ws) {
  constexpr const char* fn = "estimate_normals";
  detail::check_cloud(fn, "P", P);
  detail::check_viewpoint(fn, viewpoint);
  if (K < 1 || K > P.rows())
    detail::raise<invalid_argument>(fn, "K = ", K, " is outside [1, #P] with #P = ", P.rows(),
                                    "; use 3 ≤ K ≤ #P");
  knn(P, P, K, ws.indices, ws.squared_distances, ws.knn);
  const Eigen::Matrix<Scalar, 3, 1> v = viewpoint.template cast<Scalar>();
  detail::geo_resize(N, P.rows(), 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    Eigen::Matrix<Scalar, 3, 1> p;
    for (int c = 0; c < 3; ++c) p(c) = Scalar(P(i, c));
    const Eigen::Matrix<Scalar, 3, 1> n = detail::pca_normal<Scalar>(P, ws.indices.row(i), K, p, v);
    for (int c = 0; c < 3; ++c) N(i, c) = typename DerivedN::Scalar(n(c));
  }
}

/// Return-by-value estimate_normals.
/// @param[in] P          #P by 3 points
/// @param[in] K          neighbourhood size, 1 ≤ K ≤ #P
/// @param[in] viewpoint  3-vector the normals face
/// @return #P by 3 unit normals
/// @throws gmap::invalid_argument as the out-parameter form
template <class DerivedP, class DerivedV>
RowMatrix<typename DerivedP::Scalar> estimate_normals(
    const Eigen::MatrixBase<DerivedP>& P, Eigen::Index K,
    const Eigen::MatrixBase<DerivedV>& viewpoint) {
  NormalWorkspace<typename DerivedP::Scalar> ws;
  RowMatrix<typename DerivedP::Scalar> N;
  estimate_normals(P, K, viewpoint, N, ws);
  return N;
}

/// The normal at one location p (a contact point; need not be a point of P): PCA of the K
/// points of P nearest to p, oriented to face `viewpoint`.
/// @param[in] P          #P by 3 points, finite
/// @param[in] p          3-vector location
/// @param[in] K          neighbourhood size, 1 ≤ K ≤ #P
/// @param[in] viewpoint  3-vector the normal faces
/// @return unit normal
/// @throws gmap::invalid_argument for a bad cloud, a bad p or viewpoint, or K outside [1, #P]
template <class DerivedP, class DerivedQ, class DerivedV>
Eigen::Matrix<typename DerivedP::Scalar, 3, 1> estimate_normal(
    const Eigen::MatrixBase<DerivedP>& P, const Eigen::MatrixBase<DerivedQ>& p, Eigen::Index K,
    const Eigen::MatrixBase<DerivedV>& viewpoint) {
  using Scalar = typename DerivedP::Scalar;
  constexpr const char* fn = "estimate_normal";
  detail::check_cloud(fn, "P", P);
  detail::check_viewpoint(fn, viewpoint);
  if (p.size() != 3 || !p.allFinite())
    detail::raise<invalid_argument>(fn, "p must be a finite 3-vector; got ", p.size(), " entries");
  if (K < 1 || K > P.rows())
    detail::raise<invalid_argument>(fn, "K = ", K, " is outside [1, #P] with #P = ", P.rows(),
                                    "; use 3 ≤ K ≤ #P");
  thread_local KnnWorkspace<Scalar> ws;
  thread_local IndexMatrix I;
  thread_local RowMatrix<Scalar> D;
  const Eigen::Matrix<Scalar, 1, 3> q = p.template cast<Scalar>().reshaped().transpose();
  knn(P, q, K, I, D, ws);
  return detail::pca_normal<Scalar>(
      P, I.row(0), K, q.transpose(),
      Eigen::Matrix<Scalar, 3, 1>(viewpoint.template cast<Scalar>().reshaped()));
}

}  // namespace gmap
