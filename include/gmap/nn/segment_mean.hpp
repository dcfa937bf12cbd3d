/// @file
/// gmap::nn::SegmentMean: the feature separator of eq. 9, the means of the rows inside and
/// outside one part.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// Feature separator of Para-Net (eq. 9 of the GMAP paper):
///   F_κ = A(F | γ = κ) ⊕ A(F | γ ≠ κ),
/// the channel-wise mean of the rows of F whose part label γ equals κ, concatenated with the
/// mean of all other rows. A side with no rows (κ absent, or every row labelled κ) gives a zero
/// half and receives no gradient: the mean over an empty set is taken as 0 rather than NaN.
/// The batched form does the same for B equal groups of N consecutive rows, one κ per group.
/// No parameters; load/zero_grad/parameters exist for the common layer interface.
template <class Scalar, class Backend = backend::Cpu>
class SegmentMean {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The membership of every row and the two counts of every group.
  struct Cache {
    std::vector<unsigned char> inside;  ///< B·N, 1 where γ = κ of the row's group
    std::vector<Eigen::Index> count;    ///< 2·B: rows with γ = κ, rows with γ ≠ κ, per group
    Eigen::Index rows = 0;              ///< B·N
    Eigen::Index batch = 0;             ///< B (0 before the first forward)
    Matrix y;                           ///< B × 2D, the output
    Matrix dx;                          ///< (B·N) × D, the input gradient of the last backward
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}

  /// F_κ = mean(F | γ = κ) ⊕ mean(F | γ ≠ κ)  (eq. 9).
  /// @param[in]  F      N × D point features, N ≥ 1
  /// @param[in]  labels N part labels γ
  /// @param[in]  kappa  the part κ to separate
  /// @param[out] cache  keeps the membership for backward
  /// @return 1 × 2D (reference to cache.y)
  /// @throws gmap::invalid_argument when labels.size() ≠ N or F is empty
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& F, std::span<const int> labels, int kappa,
                        Cache& cache) const {
    return forward_impl("SegmentMean::forward", F, labels, std::span<const int>(&kappa, 1), cache,
                        1);
  }

  /// Batched eq. 9: group b (rows b·N … b·N + N − 1) is separated with κ_b.
  /// @param[in]  F      (B·N) × D point features
  /// @param[in]  labels B·N part labels, in the order of F's rows
  /// @param[in]  kappas B parts, one per group
  /// @param[out] cache  keeps the membership for backward
  /// @param[in]  batch  B ≥ 1 dividing F.rows()
  /// @return B × 2D, row b = F_{κ_b} of group b (reference to cache.y)
  /// @throws gmap::invalid_argument when B does not divide the rows, kappas.size() ≠ B or
  ///         labels.size() ≠ F.rows()
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& F, std::span<const int> labels,
                        std::span<const int> kappas, Cache& cache, Eigen::Index batch) const {
    return forward_impl("SegmentMean::forward", F, labels, kappas, cache, batch);
  }

  /// dF(b·N + n) = dy(b, :D)/|γ = κ_b| for rows inside the part, dy(b, D:)/|γ ≠ κ_b| otherwise;
  /// a fresh gradient (nothing accumulates).
  /// @param[in] dy B × 2D (1 × 2D for the single form)
  /// @param[in,out] cache from the matching forward
  /// @return (B·N) × D (reference to cache.dx)
  /// @throws gmap::invalid_argument when dy's shape differs from the forward output
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (cache.batch < 1 || dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("SegmentMean::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.y.rows(), "x", cache.y.cols(),
                                      "; call forward with this cache first");
    const Eigen::Index d = cache.y.cols() / 2, n = cache.rows / cache.batch;
    detail::ensure_shape(cache.dx, cache.rows, d);
    for (Eigen::Index b = 0; b < cache.batch; ++b) {
      const Eigen::Index in = cache.count[std::size_t(2 * b)];
      const Eigen::Index out = cache.count[std::size_t(2 * b + 1)];
      // Empty sides never occur below (their rows do not exist): the guards only avoid 1/0.
      const Scalar w_in = in > 0 ? Scalar(1) / Scalar(in) : Scalar(0);
      const Scalar w_out = out > 0 ? Scalar(1) / Scalar(out) : Scalar(0);
      for (Eigen::Index r = b * n; r < (b + 1) * n; ++r) {
        // forward was: y(b, :D) = Σ_{γ=κ} F(r)/|γ=κ|,  y(b, D:) = Σ_{γ≠κ} F(r)/|γ≠κ|
        if (cache.inside[std::size_t(r)])
          cache.dx.row(r) = dy.row(b).leftCols(d).template cast<Scalar>() * w_in;
        else
          cache.dx.row(r) = dy.row(b).rightCols(d).template cast<Scalar>() * w_out;
      }
    }
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }

 private:
  template <class Derived>
  static const Matrix& forward_impl(const char* fn, const Eigen::MatrixBase<Derived>& F,
                                    std::span<const int> labels, std::span<const int> kappas,
                                    Cache& cache, Eigen::Index batch) {
    // F: (B·N, D), labels: (B·N), kappas: (B) -> y: (B, 2D)
    if (F.rows() < 1 || F.cols() < 1)
      detail::raise<invalid_argument>(fn, "F is ", F.rows(), "x", F.cols(),
                                      "; pass N × D features with N, D ≥ 1");
    if (Eigen::Index(labels.size()) != F.rows())
      detail::raise<invalid_argument>(fn, "got ", labels.size(), " labels for ", F.rows(),
                                      " rows of F; pass one part label per point");
    if (batch < 1 || F.rows() % batch != 0)
      detail::raise<invalid_argument>(fn, "cannot split ", F.rows(), " rows into ", batch,
                                      " equal groups; pass (B·N) rows with batch = B >= 1");
    if (Eigen::Index(kappas.size()) != batch)
      detail::raise<invalid_argument>(fn, "got ", kappas.size(), " parts kappa for batch ", batch,
                                      "; pass one kappa per group");
    const Eigen::Index n = F.rows() / batch, d = F.cols();
    cache.rows = F.rows();
    cache.batch = batch;
    cache.inside.resize(std::size_t(F.rows()));
    cache.count.resize(std::size_t(2 * batch));
    detail::ensure_shape(cache.y, batch, 2 * d);
    cache.y.setZero();
    for (Eigen::Index b = 0; b < batch; ++b) {
      Eigen::Index in = 0;
      for (Eigen::Index r = b * n; r < (b + 1) * n; ++r) {
        const bool is_in = labels[std::size_t(r)] == kappas[std::size_t(b)];
        cache.inside[std::size_t(r)] = is_in ? 1 : 0;
        in += is_in;
        if (is_in)
          cache.y.row(b).leftCols(d) += F.row(r).template cast<Scalar>();
        else
          cache.y.row(b).rightCols(d) += F.row(r).template cast<Scalar>();
      }
      cache.count[std::size_t(2 * b)] = in;
      cache.count[std::size_t(2 * b + 1)] = n - in;
      if (in > 0) cache.y.row(b).leftCols(d) /= Scalar(in);
      if (n - in > 0) cache.y.row(b).rightCols(d) /= Scalar(n - in);
    }
    return cache.y;
  }
};

}  // namespace gmap::nn
