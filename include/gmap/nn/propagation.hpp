/// @file
/// gmap::nn::FeaturePropagation: PointNet++ inverse-squared-distance interpolation (the 𝒫 of
/// eq. 5) as a layer, differentiable in the features.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/geometry/feature_propagation.hpp"
#include "gmap/geometry/knn.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// Feature propagation (Qi et al., PointNet++, NeurIPS 2017, §3.4; the 𝒫(T̂_i) of eq. 5 of the
/// GMAP paper) with a backward pass: for each query q and its K nearest sources s_k,
///   y(q) = Σ_k w_qk Fs(s_k),  w_qk = (1/(d²_qk + ε)) / Σ_j 1/(d²_qj + ε),
/// with PointNet++'s ε = 1e-8 (not a tolerance), and the exact-hit rule of
/// gmap::feature_propagation: a query with d²_q0 = 0 takes the feature of its nearest source
/// only (w_q0 = 1, the other weights 0). The output equals gmap::feature_propagation's.
///
/// Positions are not differentiated: the weights are constants of the layer once prepare()
/// has run, so backward is the transpose of the interpolation, dFs(s) = Σ_{(q,k): s_qk = s}
/// w_qk dy(q). prepare() also builds that transpose (a compressed list of the (q, k) reaching
/// each source), so backward gathers per source row: race-free when threaded over sources,
/// deterministic whatever the thread count, and free of allocation in steady state.
/// No parameters; load/zero_grad/parameters exist for the common layer interface.
template <class Scalar, class Backend = backend::Cpu>
class FeaturePropagation {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// Neighbours, weights and their transpose (from prepare), and the output buffers.
  struct Cache {
    IndexMatrix indices;                  ///< #Q × K nearest sources, nearest first
    RowMatrix<Scalar> weights;            ///< #Q × K normalized weights, 0 where unused
    KnnWorkspace<Scalar> knn;             ///< scratch of the neighbour search
    RowMatrix<Scalar> squared_distances;  ///< #Q × K, ascending
    Matrix y;                             ///< #Q × C, the output
    Matrix dx;                            ///< #S × C, the feature gradient of the last backward
    Eigen::Index sources = 0;             ///< #S (0 before the first prepare)
    /// #S + 1 offsets into source_entries: source s is reached by the entries
    /// [source_start[s], source_start[s + 1]).
    std::vector<Eigen::Index> source_start;
    /// Flat indices q·K + k of the non-zero weights, grouped by source, ascending within one.
    std::vector<Eigen::Index> source_entries;
  };

  /// @param epsilon ε > 0 of the weights 1/(d² + ε); the default is PointNet++'s 1e-8
  /// @throws gmap::invalid_argument for ε ≤ 0 or NaN
  explicit FeaturePropagation(Scalar epsilon = FeaturePropagationOptions<Scalar>{}.epsilon)
      : eps_(epsilon) {
    if (!(epsilon > Scalar(0)))
      detail::raise<invalid_argument>("FeaturePropagation", "epsilon must be > 0, got ", epsilon);
  }
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}

  /// Finds the K nearest sources of every query and their weights, once for fixed clouds
  /// (apply/backward may then run any number of times on new features).
  /// @param[in]  Q     #Q by 3 query points, finite
  /// @param[in]  S     #S by 3 source points, finite
  /// @param[in]  K     neighbours, 1 ≤ K ≤ #S (PointNet++ uses 3)
  /// @param[out] cache receives indices, weights and their transpose
  /// @throws gmap::invalid_argument for an empty, non-3-column or non-finite cloud, or K
  ///         outside [1, #S]
  template <class DQ, class DS>
  void prepare(const Eigen::MatrixBase<DQ>& Q, const Eigen::MatrixBase<DS>& S, Eigen::Index K,
               Cache& cache) const {
    // Q: (#Q, 3), S: (#S, 3) -> indices, weights: (#Q, K)
    constexpr const char* fn = "FeaturePropagation::prepare";
    detail::check_cloud(fn, "Q", Q);
    detail::check_cloud(fn, "S", S);
    if (K < 1 || K > S.rows())
      detail::raise<invalid_argument>(fn, "K = ", K, " is outside [1, #S] with #S = ", S.rows(),
                                      "; use 1 ≤ K ≤ #S (PointNet++ uses 3)");
    cache.sources = 0;  // invalid until the end, should the search throw
    gmap::knn(S, Q, K, cache.indices, cache.squared_distances, cache.knn);
    const Eigen::Index nq = Q.rows(), ns = S.rows();
    detail::ensure_shape(cache.weights, nq, K);
    // The same arithmetic, in the same order, as gmap::feature_propagation's weights.
    Backend::parallel_for(nq, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      for (std::ptrdiff_t q = b; q < e; ++q) {
        auto w = cache.weights.row(q);
        if (cache.squared_distances(q, 0) == Scalar(0)) {  // exact hit
          w.setZero();
          w(0) = Scalar(1);
          continue;
        }
        Scalar wsum = Scalar(0);
        for (Eigen::Index k = 0; k < K; ++k)
          wsum += (w(k) = Scalar(1) / (cache.squared_distances(q, k) + eps_));
        for (Eigen::Index k = 0; k < K; ++k) w(k) /= wsum;
      }
    });
    // The transpose by counting sort: count per source, prefix sums, place, shift back.
    cache.source_start.assign(std::size_t(ns) + 1, 0);
    Eigen::Index used = 0;
    for (Eigen::Index e = 0; e < nq * K; ++e)
      if (cache.weights.data()[e] != Scalar(0)) {
        ++cache.source_start[std::size_t(cache.indices.data()[e]) + 1];
        ++used;
      }
    for (Eigen::Index s = 0; s < ns; ++s)
      cache.source_start[std::size_t(s) + 1] += cache.source_start[std::size_t(s)];
    cache.source_entries.resize(std::size_t(used));
    for (Eigen::Index e = 0; e < nq * K; ++e)  // afterwards source_start[s] = end of s
      if (cache.weights.data()[e] != Scalar(0))
        cache.source_entries[std::size_t(
            cache.source_start[std::size_t(cache.indices.data()[e])]++)] = e;
    for (Eigen::Index s = ns; s > 0; --s)
      cache.source_start[std::size_t(s)] = cache.source_start[std::size_t(s) - 1];
    cache.source_start[0] = 0;
    cache.sources = ns;
  }

  /// y(q) = Σ_k w_qk Fs(s_qk) with the prepared neighbours and weights, threaded over queries.
  /// @param[in]     Fs    #S by C source features
  /// @param[in,out] cache from prepare (or forward) with the same S
  /// @return #Q × C (reference to cache.y)
  /// @throws gmap::invalid_argument before prepare or when Fs.rows() ≠ #S
  template <class DF>
  const Matrix& apply(const Eigen::MatrixBase<DF>& Fs, Cache& cache) const {
    // Fs: (#S, C) -> y: (#Q, C)
    check_sources("FeaturePropagation::apply", Fs.rows(), cache);
    detail::ensure_shape(cache.y, cache.indices.rows(), Fs.cols());
    apply_to(Fs, cache, cache.y, false);
    return cache.y;
  }

  /// apply() into a caller's #Q × C block (e.g. some columns of a wider matrix), overwriting
  /// it or, with accumulate, adding to it; cache.y is untouched. The interpolation is linear,
  /// so an owner may interpolate Fs·Wᵀ instead of multiplying the interpolated Fs by W (Pfe).
  /// @param[in]     Fs         #S by C source features
  /// @param[in]     cache      from prepare with the same S
  /// @param[in,out] y          #Q × C destination
  /// @param[in]     accumulate add to y instead of overwriting it
  /// @throws gmap::invalid_argument before prepare, when Fs.rows() ≠ #S or y is mis-shaped
  template <class DF, class DY>
  void apply_to(const Eigen::MatrixBase<DF>& Fs, const Cache& cache, DY&& y,
                bool accumulate) const {
    // Fs: (#S, C) -> y: (#Q, C)
    constexpr const char* fn = "FeaturePropagation::apply_to";
    check_sources(fn, Fs.rows(), cache);
    const Eigen::Index nq = cache.indices.rows(), K = cache.indices.cols();
    if (y.rows() != nq || y.cols() != Fs.cols())
      detail::raise<invalid_argument>(fn, "y is ", y.rows(), "x", y.cols(), ", expected ", nq, "x",
                                      Fs.cols(), "; pass one row per prepared query");
    Backend::parallel_for(nq, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      for (std::ptrdiff_t q = b; q < e; ++q) {
        auto yq = y.row(q);
        if (accumulate)
          yq += cache.weights(q, 0) * Fs.row(cache.indices(q, 0)).template cast<Scalar>();
        else
          yq = cache.weights(q, 0) * Fs.row(cache.indices(q, 0)).template cast<Scalar>();
        for (Eigen::Index k = 1; k < K; ++k)
          if (cache.weights(q, k) != Scalar(0))
            yq += cache.weights(q, k) * Fs.row(cache.indices(q, k)).template cast<Scalar>();
      }
    });
  }

  /// prepare(Q, S, K) then apply(Fs): eq. 5's 𝒫, identical to gmap::feature_propagation.
  /// @param[in]  Q     #Q by 3 query points
  /// @param[in]  S     #S by 3 source points
  /// @param[in]  Fs    #S by C source features
  /// @param[in]  K     neighbours, 1 ≤ K ≤ #S
  /// @param[out] cache neighbours, weights and output
  /// @return #Q × C (reference to cache.y)
  /// @throws gmap::invalid_argument as prepare and apply, and when Fs.rows() ≠ #S
  template <class DQ, class DS, class DF>
  const Matrix& forward(const Eigen::MatrixBase<DQ>& Q, const Eigen::MatrixBase<DS>& S,
                        const Eigen::MatrixBase<DF>& Fs, Eigen::Index K, Cache& cache) const {
    if (Fs.rows() != S.rows())
      detail::raise<invalid_argument>("FeaturePropagation::forward", "Fs has ", Fs.rows(),
                                      " rows but S has ", S.rows(),
                                      " points; pass one feature row per source point");
    prepare(Q, S, K, cache);
    return apply(Fs, cache);
  }

  /// dFs(s) = Σ_{(q,k): s_qk = s} w_qk dy(q), threaded over source rows (each thread owns
  /// its rows); a fresh gradient (nothing accumulates). Positions get no gradient.
  /// @param[in]     dy    #Q × C
  /// @param[in,out] cache from the matching apply/forward
  /// @return #S × C (reference to cache.dx)
  /// @throws gmap::invalid_argument when dy's shape differs from the last output
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (cache.sources < 1 || dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols() ||
        dy.rows() != cache.indices.rows())
      detail::raise<invalid_argument>(
          "FeaturePropagation::backward", "dy is ", dy.rows(), "x", dy.cols(), ", expected ",
          cache.y.rows(), "x", cache.y.cols(),
          "; call forward (or prepare and apply) with this cache first");
    detail::ensure_shape(cache.dx, cache.sources, dy.cols());
    transpose_to(dy, cache, cache.dx, false);
    return cache.dx;
  }

  /// The transpose of apply_to, dx(s) (+)= Σ_{(q,k): s_qk = s} w_qk dy(q), into a caller's
  /// #S × C block, for any width C (backward() is this with the last output's width).
  /// @param[in]     dy         #Q × C
  /// @param[in]     cache      from prepare
  /// @param[in,out] dx         #S × C destination
  /// @param[in]     accumulate add to dx instead of overwriting it
  /// @throws gmap::invalid_argument before prepare or for mis-shaped dy or dx
  template <class DD, class DX>
  void transpose_to(const Eigen::MatrixBase<DD>& dy, const Cache& cache, DX&& dx,
                    bool accumulate) const {
    // dy: (#Q, C) -> dx: (#S, C)
    constexpr const char* fn = "FeaturePropagation::transpose_to";
    if (cache.sources < 1 || dy.rows() != cache.indices.rows() || dx.rows() != cache.sources ||
        dx.cols() != dy.cols())
      detail::raise<invalid_argument>(fn, "dy is ", dy.rows(), "x", dy.cols(), " and dx ",
                                      dx.rows(), "x", dx.cols(), " for ", cache.indices.rows(),
                                      " queries and ", cache.sources,
                                      " sources; call prepare with this cache first and pass "
                                      "#Q × C and #S × C");
    const Eigen::Index K = cache.indices.cols();
    Backend::parallel_for(cache.sources, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      for (std::ptrdiff_t s = b; s < e; ++s) {
        auto ds = dx.row(s);
        if (!accumulate) ds.setZero();
        for (Eigen::Index j = cache.source_start[std::size_t(s)];
             j < cache.source_start[std::size_t(s) + 1]; ++j) {
          const Eigen::Index flat = cache.source_entries[std::size_t(j)];
          // forward was: y(q) += w_qk · Fs(s_qk)
          ds += cache.weights.data()[flat] * dy.row(flat / K).template cast<Scalar>();
        }
      }
    });
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
  /// ε of the weights.
  Scalar epsilon() const { return eps_; }

 private:
  static void check_sources(const char* fn, Eigen::Index rows, const Cache& cache) {
    if (cache.sources < 1 || rows != cache.sources)
      detail::raise<invalid_argument>(fn, "Fs has ", rows, " rows but ", cache.sources,
                                      " sources were prepared; call prepare(Q, S, K, cache) with "
                                      "this cache first and pass one feature row per source");
  }
  Scalar eps_;
};

}  // namespace gmap::nn
