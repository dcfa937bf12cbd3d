/// @file
/// gmap::nn::BatchNorm1d: per-channel normalization over the rows of a batch
/// (torch.nn.BatchNorm1d), training and evaluation modes, and folding into the preceding Linear.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/linear.hpp"

namespace gmap::nn {

/// Which statistics BatchNorm1d uses in evaluation mode.
enum class NormStatistics {
  running,  ///< the running averages (PyTorch's eval())
  batch     ///< the batch's own, as in training, without updating the running averages (for
            ///< models normalising over the points of one cloud: see model::Config::cloud_norm)
};

/// Batch normalization over rows (Ioffe & Szegedy 2015), channels in columns: for a PyTorch
/// (B, C, L) tensor stack the B·L positions as rows.
///
/// Training mode: y = (x − μ_B)/√(σ²_B + eps)·γ + β with the batch's mean and biased variance,
/// and running_mean ← (1−m)·running_mean + m·μ_B, running_var ← (1−m)·running_var +
/// m·σ²_B·N/(N−1) (unbiased), num_batches_tracked += 1. Evaluation mode uses the running
/// statistics. The layer starts in evaluation mode (unlike PyTorch); call train(true) to train.
///
/// Parameters: `weight` γ, `bias` β (1 × C, shape (C,)); buffers (trainable = false):
/// `running_mean`, `running_var` (shape (C,)) and `num_batches_tracked` (shape ()).
template <class Scalar, class Backend = backend::Cpu>
class BatchNorm1d {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// Saved by forward.
  struct Cache {
    Matrix xhat;                             ///< N × C normalized input
    Matrix rstd;                             ///< 1 × C, 1/√(var + eps) of the statistics used
    Matrix y, dx;                            ///< N × C
    Matrix mean, sum_dy, sum_dy_xhat, gain;  ///< 1 × C scratch
    bool training = false;                   ///< the mode forward ran in
  };

  /// @param channels C ≥ 1
  /// @param eps      variance offset (PyTorch default 1e-5)
  /// @param momentum running-average factor m (PyTorch default 0.1)
  /// @throws gmap::invalid_argument for C < 1, eps ≤ 0 or m outside [0, 1]
  explicit BatchNorm1d(Eigen::Index channels, double eps = 1e-5, double momentum = 0.1)
      : c_(channels), eps_(eps), momentum_(momentum) {
    if (c_ < 1 || !(eps > 0) || !(momentum >= 0 && momentum <= 1))
      detail::raise<invalid_argument>("BatchNorm1d", "need channels >= 1, eps > 0 and momentum ",
                                      "in [0, 1]; got ", c_, ", ", eps, ", ", momentum);
    weight_ = Matrix::Ones(1, c_);
    bias_ = Matrix::Zero(1, c_);
    dweight_ = Matrix::Zero(1, c_);
    dbias_ = Matrix::Zero(1, c_);
    running_mean_ = Matrix::Zero(1, c_);
    running_var_ = Matrix::Ones(1, c_);
    num_batches_ = Matrix::Zero(1, 1);
  }

  /// Loads weight, bias, running_mean, running_var (all (C,)) and, when present,
  /// num_batches_tracked (PyTorch also accepts checkpoints without it).
  /// @throws gmap::runtime_error naming a missing or mis-shaped tensor
  void load(const io::TensorMap& weights, const std::string& prefix = "") {
    prefix_ = prefix;
    const char* f = "BatchNorm1d::load";
    detail::load_tensor(weights, prefix + "weight", weight_, 1, c_, f);
    detail::load_tensor(weights, prefix + "bias", bias_, 1, c_, f);
    detail::load_tensor(weights, prefix + "running_mean", running_mean_, 1, c_, f);
    detail::load_tensor(weights, prefix + "running_var", running_var_, 1, c_, f);
    auto it = weights.find(prefix + "num_batches_tracked");
    if (it != weights.end()) {
      if (it->second.values.size() != 1)
        detail::raise<runtime_error>(f, "tensor '", prefix, "num_batches_tracked' has shape ",
                                     detail::shape_string(it->second.shape),
                                     ", expected () (one value)");
      num_batches_(0, 0) = Scalar(it->second.values[0]);
    }
  }
  /// Sets the name prefix used by parameters().
  void set_prefix(const std::string& prefix) { prefix_ = prefix; }
  /// Switches between training (batch statistics, running averages updated) and evaluation.
  void train(bool on = true) { training_ = on; }
  bool training() const { return training_; }
  /// Statistics of evaluation mode (running averages by default).
  void eval_statistics(NormStatistics s) { eval_statistics_ = s; }
  NormStatistics eval_statistics() const { return eval_statistics_; }

  /// @param[in] x N × C (N ≥ 2 in training mode)  @return N × C (reference to cache.y)
  /// @throws gmap::invalid_argument for a column-count mismatch or N < 2 when training
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) {
    // x: (N, C) -> y: (N, C); statistics per column
    using std::sqrt;
    if (x.cols() != c_)
      detail::raise<invalid_argument>("BatchNorm1d::forward", "input has ", x.cols(),
                                      " columns, expected ", c_);
    const Eigen::Index n = x.rows();
    const bool batch_stats = training_ || eval_statistics_ == NormStatistics::batch;
    if (batch_stats && n < 2)
      detail::raise<invalid_argument>("BatchNorm1d::forward", "training needs more than one ",
                                      "row per channel, got ", n, "; use eval mode (train(false))");
    detail::ensure_shape(cache.xhat, n, c_);
    detail::ensure_shape(cache.rstd, 1, c_);
    detail::ensure_shape(cache.y, n, c_);
    cache.training = batch_stats;
    // Row by row (the rows are contiguous): column sums and normalisation vectorise over C.
    auto& rstd = cache.rstd;
    if (batch_stats) {
      const Scalar m(momentum_);
      Matrix& mean = cache.mean;
      detail::ensure_shape(mean, 1, c_);
      mean.setZero();
      for (Eigen::Index i = 0; i < n; ++i) mean += x.row(i);
      mean /= Scalar(n);
      rstd.setZero();  // Σ (x − μ)², then 1/√(var + eps)
      for (Eigen::Index i = 0; i < n; ++i) {
        cache.xhat.row(i) = x.row(i) - mean;
        rstd.array() += cache.xhat.row(i).array().square();
      }
      for (Eigen::Index j = 0; j < c_; ++j) {
        const Scalar var = rstd(0, j) / Scalar(n);
        rstd(0, j) = Scalar(1) / sqrt(var + Scalar(eps_));
        if (!training_) continue;
        running_mean_(0, j) = (Scalar(1) - m) * running_mean_(0, j) + m * mean(0, j);
        running_var_(0, j) =
            (Scalar(1) - m) * running_var_(0, j) + m * var * Scalar(n) / Scalar(n - 1);
      }
      if (training_) num_batches_(0, 0) += Scalar(1);
      for (Eigen::Index i = 0; i < n; ++i) {
        cache.xhat.row(i).array() *= rstd.row(0).array();
        cache.y.row(i) = cache.xhat.row(i).cwiseProduct(weight_) + bias_;
      }
    } else {
      for (Eigen::Index j = 0; j < c_; ++j)
        rstd(0, j) = Scalar(1) / sqrt(running_var_(0, j) + Scalar(eps_));
      for (Eigen::Index i = 0; i < n; ++i) {
        cache.xhat.row(i) = (x.row(i) - running_mean_).cwiseProduct(rstd);
        cache.y.row(i) = cache.xhat.row(i).cwiseProduct(weight_) + bias_;
      }
    }
    return cache.y;
  }

  /// Backward; ACCUMULATES dγ += Σ dy⊙x̂ and dβ += Σ dy. Training mode differentiates through
  /// the batch statistics: dx = rstd·(dx̂ − mean_rows(dx̂) − x̂·mean_rows(dx̂⊙x̂)), dx̂ = dy·γ;
  /// evaluation mode: dx = dy·γ·rstd.
  /// @param[in] dy N × C  @return dx (reference to cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) {
    if (dy.rows() != cache.xhat.rows() || dy.cols() != c_)
      detail::raise<invalid_argument>("BatchNorm1d::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.xhat.rows(), "x", c_,
                                      "; call forward with this cache first");
    const Eigen::Index n = dy.rows();
    // forward was: y = x̂·γ + β. Column sums Σ dy and Σ dy⊙x̂ row by row (contiguous rows).
    Matrix& s1 = cache.sum_dy;
    Matrix& s2 = cache.sum_dy_xhat;
    detail::ensure_shape(s1, 1, c_);
    detail::ensure_shape(s2, 1, c_);
    s1.setZero();
    s2.setZero();
    for (Eigen::Index i = 0; i < n; ++i) {
      s1 += dy.row(i);
      s2 += dy.row(i).cwiseProduct(cache.xhat.row(i));
    }
    dweight_ += s2;
    dbias_ += s1;
    detail::ensure_shape(cache.dx, n, c_);
    Matrix& g = cache.gain;  // γ·rstd
    detail::ensure_shape(g, 1, c_);
    g = weight_.cwiseProduct(cache.rstd);
    if (cache.training) {
      // forward was: x̂ = (x − μ_B)·rstd, μ_B and σ²_B functions of every row:
      // dx = γ·rstd·(dy − mean_rows(dy) − x̂·mean_rows(dy⊙x̂))
      s1 /= Scalar(n);
      s2 /= Scalar(n);
      for (Eigen::Index i = 0; i < n; ++i)
        cache.dx.row(i) = (dy.row(i) - s1 - cache.xhat.row(i).cwiseProduct(s2)).cwiseProduct(g);
    } else {
      for (Eigen::Index i = 0; i < n; ++i) cache.dx.row(i) = dy.row(i).cwiseProduct(g);
    }
    return cache.dx;
  }

  /// Resets the accumulated gradients to zero.
  void zero_grad() {
    dweight_.setZero();
    dbias_.setZero();
  }
  /// weight, bias (trainable) and running_mean, running_var, num_batches_tracked (buffers).
  std::vector<Parameter<Scalar>> parameters() {
    std::vector<Parameter<Scalar>> p;
    p.push_back(detail::make_parameter(prefix_ + "weight", weight_, dweight_, {c_}));
    p.push_back(detail::make_parameter(prefix_ + "bias", bias_, dbias_, {c_}));
    p.push_back(detail::make_parameter(prefix_ + "running_mean", running_mean_, running_mean_, {c_},
                                       false));
    p.push_back(
        detail::make_parameter(prefix_ + "running_var", running_var_, running_var_, {c_}, false));
    p.push_back(detail::make_parameter(prefix_ + "num_batches_tracked", num_batches_, num_batches_,
                                       {}, false));
    return p;
  }

  Matrix& weight() { return weight_; }
  Matrix& bias() { return bias_; }
  Matrix& running_mean() { return running_mean_; }
  Matrix& running_var() { return running_var_; }
  const Matrix& weight() const { return weight_; }
  const Matrix& bias() const { return bias_; }
  const Matrix& running_mean() const { return running_mean_; }
  const Matrix& running_var() const { return running_var_; }
  const Matrix& weight_grad() const { return dweight_; }
  const Matrix& bias_grad() const { return dbias_; }
  /// Number of training-mode forwards (as PyTorch's num_batches_tracked).
  Scalar num_batches_tracked() const { return num_batches_(0, 0); }
  Eigen::Index channels() const { return c_; }
  double eps() const { return eps_; }

 private:
  Eigen::Index c_;
  double eps_, momentum_;
  bool training_ = false;
  NormStatistics eval_statistics_ = NormStatistics::running;
  Matrix weight_, bias_, dweight_, dbias_, running_mean_, running_var_, num_batches_;
  std::string prefix_;
};

/// Folds an evaluation-mode BatchNorm1d into the Linear before it, for inference:
/// bn(lin(x)) = x·W'ᵀ + b' with s = γ/√(running_var + eps), W' = diag(s)·W,
/// b' = (b − running_mean)·s + β.
/// @param[in] linear the layer feeding `bn` (out_features == bn.channels())
/// @param[in] bn     the batch norm (its running statistics are used)
/// @return a Linear with bias holding the folded weights
/// @throws gmap::invalid_argument when the channel counts differ
template <class Scalar, class Backend>
Linear<Scalar, Backend> fold_batch_norm(const Linear<Scalar, Backend>& linear,
                                        const BatchNorm1d<Scalar, Backend>& bn) {
  using std::sqrt;
  if (linear.out_features() != bn.channels())
    detail::raise<invalid_argument>("fold_batch_norm", "Linear has ", linear.out_features(),
                                    " outputs but BatchNorm1d has ", bn.channels(), " channels");
  Linear<Scalar, Backend> out(linear.in_features(), linear.out_features(), true);
  for (Eigen::Index o = 0; o < bn.channels(); ++o) {
    const Scalar s = bn.weight()(0, o) / sqrt(bn.running_var()(0, o) + Scalar(bn.eps()));
    out.weight().row(o) = linear.weight().row(o) * s;
    const Scalar b = linear.has_bias() ? linear.bias()(0, o) : Scalar(0);
    out.bias()(0, o) = (b - bn.running_mean()(0, o)) * s + bn.bias()(0, o);
  }
  return out;
}

}  // namespace gmap::nn
