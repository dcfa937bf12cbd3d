/// @file
/// gmap::model::ParaNet: GMAP's joint-parameter network (paper Fig. 2(d), eq. 9–10): the
/// feature separator for the part κ, then heads for the joint type ρ, axis orientation o, axis
/// position u, state s and (our addition, needed to plan "to 80%") the range L.
#pragma once

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/model/config.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/l2_normalize.hpp"
#include "gmap/nn/mlp.hpp"
#include "gmap/nn/segment_mean.hpp"
#include "gmap/nn/sigmoid.hpp"

namespace gmap::model {

/// Para-Net's outputs for B parts (one row each), in the normalized frame (eq. 10).
template <class Scalar>
struct ParaOutputs {
  const RowMatrix<Scalar>* type_logit = nullptr;  ///< B × 1, logit of ρ (1: prismatic)
  const RowMatrix<Scalar>* direction = nullptr;   ///< B × 3, o (unit)
  const RowMatrix<Scalar>* position = nullptr;    ///< B × 3, u (a point on the axis)
  const RowMatrix<Scalar>* state = nullptr;       ///< B × 1, s ∈ (0, 1)
  const RowMatrix<Scalar>* range = nullptr;       ///< B × 1, L / L_max ∈ (0, 1)
};

/// Gradients of the same outputs (empty: zero).
template <class Scalar>
struct ParaGrads {
  RowMatrix<Scalar> type_logit, direction, position, state, range;
};

/// Para-Net (eq. 9–10). For each commanded part κ_b:
///   eq. 9:   F_κ = A(F | γ = κ) ⊕ A(F | γ ≠ κ)                   1 × 2D
///   eq. 10:  ρ = θ_type(F_κ), o = normalize(θ_ori(F_κ)), u = θ_pos(F_κ), s = σ(θ_state(F_κ)),
///            L = L_max·σ(θ_range(F_κ))
/// where each θ is an Mlp (Linear 2D→h, GELU, Linear h→out). The paper's Para-Net has no range
/// head: its L is the joint's limit, taken as known; a robot that is told "open to 80%" of a part
/// it has never seen must estimate it, so gmap adds one (revolute L_max =
/// Config::max_revolute_range radians, prismatic Config::max_prismatic_range normalized units).
/// Parameters: `type.*`, `orientation.*`, `position.*`, `state.*`, `range.*`.
template <class Scalar, class Backend = backend::Cpu>
class ParaNet {
 public:
  using Matrix = RowMatrix<Scalar>;
  using Head = nn::Mlp<Scalar, Backend>;
  struct Cache {
    std::vector<typename nn::SegmentMean<Scalar, Backend>::Cache> separators;  ///< per part
    Matrix Fk;                                                                 ///< B × 2D
    typename Head::Cache type, orientation, position, state, range;
    typename nn::L2Normalize<Scalar, Backend>::Cache unit;
    typename nn::Sigmoid<Scalar, Backend>::Cache state_sigmoid, range_sigmoid;
    Matrix dFk, dF;
    Eigen::Index points = 0;
  };

  explicit ParaNet(const Config& c)
      : type_(2 * c.feature_dim(), c.head_hidden, 1),
        orientation_(2 * c.feature_dim(), c.head_hidden, 3),
        position_(2 * c.feature_dim(), c.head_hidden, 3),
        state_(2 * c.feature_dim(), c.head_hidden, 1),
        range_(2 * c.feature_dim(), c.head_hidden, 1) {
    set_prefix("");
  }
  void set_prefix(const std::string& prefix) {
    type_.set_prefix(prefix + "type.");
    orientation_.set_prefix(prefix + "orientation.");
    position_.set_prefix(prefix + "position.");
    state_.set_prefix(prefix + "state.");
    range_.set_prefix(prefix + "range.");
  }

  /// @param[in] F       N' × D point features
  /// @param[in] labels  N' instance labels γ (0 static, k ≥ 1 part k)
  /// @param[in] kappas  B ≥ 1 parts to estimate (each a label present in `labels`)
  /// @return the B rows of eq. 10 (references into the cache)
  /// @throws gmap::invalid_argument for a label count ≠ N', no κ, a κ < 1 or a κ without points
  template <class DerivedF>
  ParaOutputs<Scalar> forward(const Eigen::MatrixBase<DerivedF>& F, std::span<const int> labels,
                              std::span<const int> kappas, Cache& cache) const {
    constexpr const char* fn = "ParaNet::forward";
    if (kappas.empty()) detail::raise<invalid_argument>(fn, "no part κ given; pass at least one");
    if (Eigen::Index(labels.size()) != F.rows())
      detail::raise<invalid_argument>(fn, "got ", labels.size(), " labels for ", F.rows(),
                                      " points; pass one label per feature row");
    for (int k : kappas) {
      if (k < 1)
        detail::raise<invalid_argument>(fn, "part κ = ", k,
                                        " is not a part label (0 is static, parts are >= 1); pass "
                                        "the label of a segmented part");
      bool found = false;
      for (int l : labels) found = found || l == k;
      if (!found)
        detail::raise<invalid_argument>(fn, "part κ = ", k,
                                        " has no points; pass the label of a segmented part");
    }
    const Eigen::Index b = Eigen::Index(kappas.size()), d = F.cols();
    cache.points = F.rows();
    cache.separators.resize(kappas.size());
    detail::ensure_shape(cache.Fk, b, 2 * d);
    for (Eigen::Index i = 0; i < b; ++i)  // eq. 9: F_κ = A(F|γ=κ) ⊕ A(F|γ≠κ)
      cache.Fk.row(i) =
          separator_.forward(F, labels, kappas[std::size_t(i)], cache.separators[std::size_t(i)]);
    ParaOutputs<Scalar> o;  // eq. 10
    o.type_logit = &type_.forward(cache.Fk, cache.type);
    o.direction = &unit_.forward(orientation_.forward(cache.Fk, cache.orientation), cache.unit);
    o.position = &position_.forward(cache.Fk, cache.position);
    o.state = &sigmoid_.forward(state_.forward(cache.Fk, cache.state), cache.state_sigmoid);
    o.range = &sigmoid_.forward(range_.forward(cache.Fk, cache.range), cache.range_sigmoid);
    return o;
  }

  /// Backward; ACCUMULATES the heads' gradients.
  /// @return dF, N' × D (reference into the cache)
  const Matrix& backward(const ParaGrads<Scalar>& g, Cache& cache) {
    if (cache.separators.empty())
      detail::raise<invalid_argument>("ParaNet::backward", "call forward with this cache first");
    const Eigen::Index b = cache.Fk.rows();
    detail::ensure_shape(cache.dFk, b, cache.Fk.cols());
    cache.dFk.setZero();
    if (g.type_logit.size()) cache.dFk += type_.backward(g.type_logit, cache.type);
    if (g.direction.size())
      cache.dFk +=
          orientation_.backward(unit_.backward(g.direction, cache.unit), cache.orientation);
    if (g.position.size()) cache.dFk += position_.backward(g.position, cache.position);
    if (g.state.size())
      cache.dFk += state_.backward(sigmoid_.backward(g.state, cache.state_sigmoid), cache.state);
    if (g.range.size())
      cache.dFk += range_.backward(sigmoid_.backward(g.range, cache.range_sigmoid), cache.range);
    detail::ensure_shape(cache.dF, cache.points, cache.Fk.cols() / 2);
    cache.dF.setZero();
    // forward was: F_κ,b = separator(F, γ, κ_b)
    for (Eigen::Index i = 0; i < b; ++i)
      cache.dF += separator_.backward(cache.dFk.row(i), cache.separators[std::size_t(i)]);
    return cache.dF;
  }

  void zero_grad() {
    type_.zero_grad();
    orientation_.zero_grad();
    position_.zero_grad();
    state_.zero_grad();
    range_.zero_grad();
  }
  std::vector<nn::Parameter<Scalar>> parameters() {
    auto p = type_.parameters();
    detail::append(p, orientation_.parameters());
    detail::append(p, position_.parameters());
    detail::append(p, state_.parameters());
    detail::append(p, range_.parameters());
    return p;
  }

 private:
  Head type_, orientation_, position_, state_, range_;
  nn::SegmentMean<Scalar, Backend> separator_;
  nn::L2Normalize<Scalar, Backend> unit_;
  nn::Sigmoid<Scalar, Backend> sigmoid_;
};

}  // namespace gmap::model
