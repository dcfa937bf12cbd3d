/// @file
/// gmap::io::Tensor and TensorMap: named n-d arrays as read from / written to weight files
/// (safetensors) and state_dicts. Layers' `load(weights, prefix)` take a TensorMap.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"

namespace gmap::io {

/// Element type as stored on disk (safetensors names: F16, BF16, F32, F64, I64, I32, U8, BOOL).
enum class DType { F16, BF16, F32, F64, I64, I32, U8, BOOL };

/// A dense row-major n-d array. Values are held as double whatever the dtype on disk (exact for
/// every supported dtype except I64 beyond 2^53); `dtype` records what the file had / should get.
struct Tensor {
  DType dtype = DType::F32;
  std::vector<std::int64_t> shape;  ///< e.g. {out, in} for a Linear weight, {C} for a bias
  std::vector<double> values;       ///< prod(shape) values, row-major (C order)

  /// Number of elements, prod(shape) (1 for a 0-d tensor).
  std::int64_t numel() const {
    std::int64_t n = 1;
    for (auto d : shape) n *= d;
    return n;
  }

  /// The tensor as a rows×cols matrix, with PyTorch's layouts mapped to 2-D: (C) → 1×C,
  /// (O, I) → O×I, (O, I, 1) (a kernel-size-1 Conv1d weight) → O×I.
  /// @throws gmap::runtime_error if the shape has another form.
  template <class Scalar>
  RowMatrix<Scalar> matrix() const {
    std::int64_t rows = 0, cols = 0;
    if (shape.size() == 1)
      rows = 1, cols = shape[0];
    else if (shape.size() == 2)
      rows = shape[0], cols = shape[1];
    else if (shape.size() == 3 && shape[2] == 1)
      rows = shape[0], cols = shape[1];
    else if (shape.empty())
      rows = 1, cols = 1;
    else
      gmap::detail::raise<runtime_error>(
          "Tensor::matrix", "a tensor of rank ", shape.size(),
          " cannot be viewed as a matrix; expected (C), (O,I) or (O,I,1)");
    if (std::int64_t(values.size()) != rows * cols)
      gmap::detail::raise<runtime_error>("Tensor::matrix", "holds ", values.size(),
                                         " values but its shape needs ", rows * cols);
    RowMatrix<Scalar> m(rows, cols);
    for (std::int64_t i = 0; i < rows * cols; ++i) m.data()[i] = Scalar(values[std::size_t(i)]);
    return m;
  }

  /// A tensor holding matrix M with the given shape (default: M's rows×cols, or (C) for 1×C
  /// when `as_vector`).
  template <class Derived>
  static Tensor from_matrix(const Eigen::MatrixBase<Derived>& M, std::vector<std::int64_t> shape,
                            DType dtype = DType::F32) {
    Tensor t;
    t.dtype = dtype;
    t.shape = std::move(shape);
    t.values.resize(std::size_t(M.size()));
    std::size_t k = 0;
    for (Eigen::Index i = 0; i < M.rows(); ++i)
      for (Eigen::Index j = 0; j < M.cols(); ++j) t.values[k++] = double(M(i, j));
    return t;
  }
};

/// Name → tensor, sorted by name (the order safetensors writes).
using TensorMap = std::map<std::string, Tensor>;

}  // namespace gmap::io
