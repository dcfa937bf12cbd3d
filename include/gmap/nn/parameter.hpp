/// @file
/// gmap::nn::Parameter: a view of one trainable tensor and its gradient, as returned by every
/// layer's `parameters()`; what optimizers and state_dict I/O iterate over.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "gmap/backend/backend.hpp"

namespace gmap::nn {

/// One parameter: its full dotted PyTorch-style name ("blocks.0.attn.qkv.weight"), a view of its
/// value and of its gradient (same shape; layers' backward accumulate into it), and the PyTorch
/// shape used when saving (e.g. {C} for a bias held as a 1×C matrix, {O, I, 1} for a Conv1d).
/// The views stay valid while the owning layer is alive and not moved.
/// Buffers (BatchNorm running statistics) appear with `trainable = false`; their grad is empty.
template <class Scalar>
struct Parameter {
  std::string name;
  Eigen::Map<RowMatrix<Scalar>> value;
  Eigen::Map<RowMatrix<Scalar>> grad;
  std::vector<std::int64_t> shape;
  bool trainable = true;
};

}  // namespace gmap::nn
