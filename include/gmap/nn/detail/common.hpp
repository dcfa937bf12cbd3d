/// @file
/// Internals shared by the nn/ layers: loading a named tensor with a shape check, building
/// Parameter views, the Backend check message.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/io/tensor.hpp"
#include "gmap/nn/parameter.hpp"

namespace gmap::detail {

/// y = x·Wᵀ + 1·b (b: 1 × O added to every row): through Backend::gemm_bias when the backend has
/// one (backend::Cpu fuses the bias into its GEMM), else rows set to b and then gemm with beta = 1.
template <class Backend, class X, class W, class B, class Y>
void gemm_bias(const X& x, const W& w, const B& b, Y& y) {
  using Scalar = typename Y::Scalar;
  if constexpr (requires { Backend::template gemm_bias<Scalar>(x, false, w, true, b, y); }) {
    Backend::template gemm_bias<Scalar>(x, false, w, true, b, y);
  } else {
    for (Eigen::Index i = 0; i < y.rows(); ++i) y.row(i) = b;
    Backend::gemm(x, false, w, true, Scalar(1), Scalar(1), y);
  }
}

/// Whether Backend fuses a residual sum and a GELU into the store of its GEMM for Scalar
/// (backend::Cpu::linear_epilogue: float on AVX-512).
template <class Backend, class Scalar>
inline constexpr bool fused_epilogue =
    std::is_same_v<Scalar, float>&& requires(const RowMatrix<float>& m, RowMatrix<float>& y) {
  Backend::linear_epilogue(m, m, &m, &m, y, &y);
};

/// acc(0, j) += Σᵢ a(i, j)·b(i, j) (or Σᵢ a(i, j) when b is null) for N × C matrices, and, when
/// both b and acc_a are given, acc_a(0, j) += Σᵢ a(i, j) from the same pass: the parameter
/// gradients of a bias or a LayerNorm. Split by columns over the backend's threads, so no thread
/// needs a partial sum of its own, and summed row by row along contiguous memory.
template <class Backend, class Scalar>
void add_column_sums(const RowMatrix<Scalar>& a, const RowMatrix<Scalar>* b, RowMatrix<Scalar>& acc,
                     RowMatrix<Scalar>* acc_a = nullptr) {
  constexpr Eigen::Index kCols = 64;
  const Eigen::Index n = a.rows(), c = a.cols();
  Backend::parallel_for((c + kCols - 1) / kCols, [&](std::ptrdiff_t q0, std::ptrdiff_t q1,
                                                     unsigned) {
    for (Eigen::Index c0 = q0 * kCols; c0 < std::min<Eigen::Index>(c, q1 * kCols); c0 += kCols) {
      const Eigen::Index w = std::min<Eigen::Index>(kCols, c - c0);
      Scalar s[kCols], sa[kCols];
      std::fill_n(s, kCols, Scalar(0));  // Scalar(0), not {}: autodiff scalars
      std::fill_n(sa, kCols, Scalar(0));
      for (Eigen::Index i = 0; i < n; ++i) {
        const Scalar* ai = a.data() + i * c + c0;
        if (b) {
          const Scalar* bi = b->data() + i * c + c0;
          for (Eigen::Index j = 0; j < w; ++j) s[j] += ai[j] * bi[j];
          if (acc_a)
            for (Eigen::Index j = 0; j < w; ++j) sa[j] += ai[j];
        } else {
          for (Eigen::Index j = 0; j < w; ++j) s[j] += ai[j];
        }
      }
      for (Eigen::Index j = 0; j < w; ++j) acc(0, c0 + j) += s[j];
      if (acc_a && b)
        for (Eigen::Index j = 0; j < w; ++j) (*acc_a)(0, c0 + j) += sa[j];
    }
  });
}

/// dW += dyᵀ·x and, when db is not null, db += Σ_rows dy (a Linear's parameter gradients):
/// through Backend::linear_weight_grad where the backend has one for Scalar (backend::Cpu on
/// AVX-512 takes the bias sums while it packs dyᵀ), else a GEMM and add_column_sums.
template <class Backend, class Scalar>
void linear_weight_grad(const RowMatrix<Scalar>& dy, const RowMatrix<Scalar>& x,
                        RowMatrix<Scalar>& dW, RowMatrix<Scalar>* db) {
  if constexpr (requires { Backend::linear_weight_grad(dy, x, dW, db); }) {
    Backend::linear_weight_grad(dy, x, dW, db);
  } else {
    Backend::gemm(dy, true, x, false, Scalar(1), Scalar(1), dW);
    if (db) add_column_sums<Backend>(dy, static_cast<const RowMatrix<Scalar>*>(nullptr), *db);
  }
}

/// Readable failure for a layer instantiated with something that is not a Backend.
#define GMAP_NN_CHECK_BACKEND(B)                                                                \
  static_assert(::gmap::Backend<B>,                                                             \
                "gmap::nn: the Backend template argument must provide `static constexpr const " \
                "char* name`, `gemm<Scalar>(A, transpose_a, B, transpose_b, alpha, beta, C)` "  \
                "and `parallel_for(n, f(begin, end, chunk))`; see gmap/backend/backend.hpp")

inline std::string shape_string(const std::vector<std::int64_t>& s) {
  std::ostringstream os;
  os << "(";
  for (std::size_t i = 0; i < s.size(); ++i) os << (i ? ", " : "") << s[i];
  os << (s.size() == 1 ? ",)" : ")");
  return os.str();
}

/// Copies weights[name] into `dst` (rows×cols). Accepted shapes: {cols} when rows == 1 (a bias
/// or norm weight), {rows, cols}, and {rows, cols, 1} when `allow_conv` (a Conv1d kernel of size
/// 1). Returns the shape found. @throws gmap::runtime_error naming the tensor when it is missing or
/// has another shape.
template <class Scalar>
std::vector<std::int64_t> load_tensor(const io::TensorMap& weights, const std::string& name,
                                      RowMatrix<Scalar>& dst, Eigen::Index rows, Eigen::Index cols,
                                      const char* layer, bool allow_conv = false) {
  auto it = weights.find(name);
  const std::vector<std::int64_t> expect =
      rows == 1 ? std::vector<std::int64_t>{cols} : std::vector<std::int64_t>{rows, cols};
  if (it == weights.end())
    raise<runtime_error>(layer, "missing tensor '", name, "' (expected shape ",
                         shape_string(expect), "); check the prefix and the state_dict keys");
  const auto& s = it->second.shape;
  const bool ok = (rows == 1 && s.size() == 1 && s[0] == cols) ||
                  (s.size() == 2 && s[0] == rows && s[1] == cols) ||
                  (allow_conv && s.size() == 3 && s[0] == rows && s[1] == cols && s[2] == 1);
  if (!ok)
    raise<runtime_error>(layer, "tensor '", name, "' has shape ", shape_string(s), ", expected ",
                         shape_string(expect), allow_conv ? " or (O, I, 1)" : "",
                         "; check the layer sizes against the checkpoint");
  if (std::int64_t(it->second.values.size()) != rows * cols)
    raise<runtime_error>(layer, "tensor '", name, "' holds ", it->second.values.size(),
                         " values but its shape needs ", rows * cols);
  dst.resize(rows, cols);
  for (Eigen::Index i = 0; i < rows * cols; ++i)
    dst.data()[i] = Scalar(it->second.values[std::size_t(i)]);
  return s;
}

/// A Parameter view over value/grad with the given full name and PyTorch shape.
template <class Scalar>
nn::Parameter<Scalar> make_parameter(std::string name, RowMatrix<Scalar>& value,
                                     RowMatrix<Scalar>& grad, std::vector<std::int64_t> shape,
                                     bool trainable = true) {
  if (trainable)
    return nn::Parameter<Scalar>{
        std::move(name), Eigen::Map<RowMatrix<Scalar>>(value.data(), value.rows(), value.cols()),
        Eigen::Map<RowMatrix<Scalar>>(grad.data(), grad.rows(), grad.cols()), std::move(shape),
        true};
  return nn::Parameter<Scalar>{
      std::move(name), Eigen::Map<RowMatrix<Scalar>>(value.data(), value.rows(), value.cols()),
      Eigen::Map<RowMatrix<Scalar>>(nullptr, 0, 0), std::move(shape), false};
}

/// Appends `src` to `dst`.
template <class Scalar>
void append(std::vector<nn::Parameter<Scalar>>& dst, std::vector<nn::Parameter<Scalar>>&& src) {
  for (auto& p : src) dst.push_back(std::move(p));
}

/// Sets `m` to rows×cols only when its shape differs (Eigen's resize is already a no-op then;
/// spelled out so steady-state reuse is explicit).
template <class M>
void ensure_shape(M& m, Eigen::Index rows, Eigen::Index cols) {
  if (m.rows() != rows || m.cols() != cols) m.resize(rows, cols);
}

/// A Linear's backward: dx = dy·W (dx resized), dW += dyᵀ·x and, when db is not null,
/// db += Σ_rows dy; through Backend::linear_backward where the backend has one for Scalar
/// (backend::Cpu on AVX-512 runs the two products side by side), else a GEMM and
/// linear_weight_grad.
template <class Backend, class Scalar>
void linear_backward(const RowMatrix<Scalar>& dy, const RowMatrix<Scalar>& x,
                     const RowMatrix<Scalar>& W, RowMatrix<Scalar>& dx, RowMatrix<Scalar>& dW,
                     RowMatrix<Scalar>* db) {
  if constexpr (requires { Backend::linear_backward(dy, x, W, dx, dW, db); }) {
    Backend::linear_backward(dy, x, W, dx, dW, db);
  } else {
    ensure_shape(dx, dy.rows(), W.cols());
    Backend::gemm(dy, false, W, false, Scalar(1), Scalar(0), dx);
    linear_weight_grad<Backend>(dy, x, dW, db);
  }
}

}  // namespace gmap::detail
