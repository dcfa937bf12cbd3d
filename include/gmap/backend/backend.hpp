/// @file
/// The Backend concept: who performs the dense products and the parallel loops for geometry/
/// and nn/ (ARCHITECTURE.md). Two backends ship: backend::Reference (plain loops, any Scalar,
/// the oracle) and backend::Cpu (Eigen's vectorized products + the thread pool).
///
/// A Backend is a stateless type with static members:
/// \code
/// struct MyBackend {
///   static constexpr const char* name = "my";
///   // C = alpha * op(A) * op(B) + beta * C, op(X) = X or Xᵀ; C is sized by the caller.
///   template <class Scalar>
///   static void gemm(const Eigen::Ref<const RowMatrix<Scalar>>& A, bool transpose_a,
///                    const Eigen::Ref<const RowMatrix<Scalar>>& B, bool transpose_b,
///                    Scalar alpha, Scalar beta, Eigen::Ref<RowMatrix<Scalar>> C);
///   // f(begin, end, chunk) over [0, n); chunks are independent.
///   template <class F> static void parallel_for(std::ptrdiff_t n, F&& f);
/// };
/// \endcode
#pragma once

#include <Eigen/Core>
#include <concepts>
#include <cstddef>

namespace gmap {

/// Row-major dynamic matrix, the activation/point layout used throughout (rows × channels).
template <class Scalar>
using RowMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

namespace detail {
struct backend_probe_fn {
  void operator()(std::ptrdiff_t, std::ptrdiff_t, unsigned) const {}
};
}  // namespace detail

/// C++20 concept for a Backend (see the file documentation for the required members).
template <class B>
concept Backend = requires(const RowMatrix<float>& A, RowMatrix<float>& C) {
  { B::name } -> std::convertible_to<const char*>;
  B::template gemm<float>(A, false, A, false, 1.0f, 0.0f, C);
  B::parallel_for(std::ptrdiff_t(1), detail::backend_probe_fn{});
};

}  // namespace gmap
