/// @file
/// gmap::nn::TransformerEncoder: depth pre-norm blocks and a final LayerNorm.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/layer_norm.hpp"
#include "gmap/nn/transformer_block.hpp"

namespace gmap::nn {

/// y = norm(block_{L−1}(… block_0(x + pos) + pos …)): `depth` TransformerBlocks then a final
/// LayerNorm. When a positional embedding `pos` is given it is added before every block, as in
/// Point-MAE's TransformerEncoder; its gradient is accumulated in cache.dpos.
/// Parameters: `blocks.{i}.*` and `norm.*`.
template <class Scalar, class Backend = backend::Cpu>
class TransformerEncoder {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  using Block = TransformerBlock<Scalar, Backend>;
  /// Per-block caches, the final norm's cache, and the positional-embedding gradient.
  struct Cache {
    std::vector<typename Block::Cache> blocks;
    typename LayerNorm<Scalar, Backend>::Cache norm;
    Matrix in, dx, dpos;
    bool has_pos = false;
  };

  /// @param depth number of blocks ≥ 1; the rest as TransformerBlock's constructor
  TransformerEncoder(Eigen::Index depth, Eigen::Index dim, Eigen::Index heads,
                     double mlp_ratio = 4.0, bool qkv_bias = true, double eps = 1e-5)
      : norm_(dim, eps) {
    if (depth < 1)
      detail::raise<invalid_argument>("TransformerEncoder", "depth must be >= 1, got ", depth);
    blocks_.reserve(std::size_t(depth));
    for (Eigen::Index i = 0; i < depth; ++i)
      blocks_.emplace_back(dim, heads, mlp_ratio, qkv_bias, eps);
    set_prefix("");
  }

  /// Loads prefix + "blocks.{i}." for every block and prefix + "norm.".
  /// @throws gmap::runtime_error naming a missing or mis-shaped tensor
  void load(const io::TensorMap& weights, const std::string& prefix = "") {
    for (std::size_t i = 0; i < blocks_.size(); ++i)
      blocks_[i].load(weights, prefix + "blocks." + std::to_string(i) + ".");
    norm_.load(weights, prefix + "norm.");
  }
  /// Sets the name prefix used by parameters().
  void set_prefix(const std::string& prefix) {
    for (std::size_t i = 0; i < blocks_.size(); ++i)
      blocks_[i].set_prefix(prefix + "blocks." + std::to_string(i) + ".");
    norm_.set_prefix(prefix + "norm.");
  }

  /// Training or evaluation mode (the initial one) for every block; see TransformerBlock::train.
  void train(bool on = true) {
    for (auto& b : blocks_) b.train(on);
  }
  bool training() const { return blocks_.front().training(); }

  /// @param[in] x (B·T) × C  @param[in] batch B  @return (B·T) × C (reference into the cache)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache,
                        Eigen::Index batch = 1) const {
    cache.has_pos = false;
    cache.blocks.resize(blocks_.size());
    const Matrix* h = &blocks_[0].forward(x, cache.blocks[0], batch);
    for (std::size_t i = 1; i < blocks_.size(); ++i)
      h = &blocks_[i].forward(*h, cache.blocks[i], batch);
    return norm_.forward(*h, cache.norm);
  }
  /// Point-MAE form: the embedding `pos` ((B·T) × C) is added before every block.
  template <class Derived, class DerivedP>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, const Eigen::MatrixBase<DerivedP>& pos,
                        Cache& cache, Eigen::Index batch = 1) const {
    if (pos.rows() != x.rows() || pos.cols() != x.cols())
      detail::raise<invalid_argument>("TransformerEncoder::forward", "pos is ", pos.rows(), "x",
                                      pos.cols(), ", expected the shape of x ", x.rows(), "x",
                                      x.cols());
    cache.has_pos = true;
    cache.blocks.resize(blocks_.size());
    cache.in = x + pos;
    const Matrix* h = &blocks_[0].forward(cache.in, cache.blocks[0], batch);
    for (std::size_t i = 1; i < blocks_.size(); ++i) {
      cache.in = *h + pos;
      h = &blocks_[i].forward(cache.in, cache.blocks[i], batch);
    }
    return norm_.forward(*h, cache.norm);
  }

  /// Backward; ACCUMULATES into every parameter gradient (and, with pos, sets cache.dpos).
  /// @param[in] dy (B·T) × C  @return dx (reference into the cache)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) {
    if (cache.blocks.size() != blocks_.size())
      detail::raise<invalid_argument>("TransformerEncoder::backward",
                                      "call forward with this cache first");
    const Matrix* g = &norm_.backward(dy, cache.norm);
    if (cache.has_pos) cache.dpos.setZero(g->rows(), g->cols());
    for (std::size_t i = blocks_.size(); i-- > 0;) {
      g = &blocks_[i].backward(*g, cache.blocks[i]);
      // forward was: in_i = h_{i−1} + pos
      if (cache.has_pos) cache.dpos += *g;
    }
    cache.dx = *g;
    return cache.dx;
  }

  /// Resets the accumulated gradients to zero.
  void zero_grad() {
    for (auto& b : blocks_) b.zero_grad();
    norm_.zero_grad();
  }
  /// blocks.0.* … blocks.{depth−1}.*, norm.*.
  std::vector<Parameter<Scalar>> parameters() {
    std::vector<Parameter<Scalar>> p;
    for (auto& b : blocks_) detail::append(p, b.parameters());
    detail::append(p, norm_.parameters());
    return p;
  }
  Block& block(std::size_t i) { return blocks_.at(i); }
  LayerNorm<Scalar, Backend>& norm() { return norm_; }
  std::size_t depth() const { return blocks_.size(); }

 private:
  std::vector<Block> blocks_;
  LayerNorm<Scalar, Backend> norm_;
};

}  // namespace gmap::nn
