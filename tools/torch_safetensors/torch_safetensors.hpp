/// @file
/// A minimal safetensors writer on top of libtorch, independent of gmap's own writer: it takes
/// each tensor's bytes straight from libtorch (`contiguous().data_ptr()`, `nbytes()`), so a file
/// it writes is "written by libtorch" for gmap's reader tests. Python-free: link libtorch only.
///
/// Used by tests/nn/optim_torch.cpp and by tools/torch_safetensors/export_state_dict.cpp.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace gmap_tools {

/// The safetensors dtype name of a libtorch scalar type.
inline std::string safetensors_dtype(torch::ScalarType t) {
  switch (t) {
    case torch::kFloat:
      return "F32";
    case torch::kDouble:
      return "F64";
    case torch::kHalf:
      return "F16";
    case torch::kBFloat16:
      return "BF16";
    case torch::kLong:
      return "I64";
    case torch::kInt:
      return "I32";
    case torch::kByte:
      return "U8";
    case torch::kBool:
      return "BOOL";
    default:
      throw std::invalid_argument("safetensors_dtype: unsupported libtorch dtype");
  }
}

/// Writes `tensors` (in the given order) and `metadata` to `path` in safetensors format.
/// Names must not need JSON escaping beyond '"' and '\\'.
inline void write_safetensors_from_torch(
    const std::string& path, const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
    const std::map<std::string, std::string>& metadata = {}) {
  auto quote = [](const std::string& s) {
    std::string q = "\"";
    for (char c : s) {
      if (c == '"' || c == '\\') q += '\\';
      q += c;
    }
    return q + "\"";
  };
  std::vector<torch::Tensor> data;
  std::string header = "{";
  std::int64_t offset = 0;
  for (const auto& [name, tensor] : tensors) {
    torch::Tensor t = tensor.detach().to(torch::kCPU).contiguous();
    const std::int64_t nbytes = std::int64_t(t.nbytes());
    if (header.size() > 1) header += ",";
    header +=
        quote(name) + ":{\"dtype\":\"" + safetensors_dtype(t.scalar_type()) + "\",\"shape\":[";
    for (std::int64_t d = 0; d < t.dim(); ++d) {
      if (d) header += ",";
      header += std::to_string(t.size(d));
    }
    header += "],\"data_offsets\":[" + std::to_string(offset) + "," +
              std::to_string(offset + nbytes) + "]}";
    offset += nbytes;
    data.push_back(t);
  }
  if (!metadata.empty()) {
    header += header.size() > 1 ? ",\"__metadata__\":{" : "\"__metadata__\":{";
    bool first = true;
    for (const auto& [k, v] : metadata) {
      if (!first) header += ",";
      first = false;
      header += quote(k) + ":" + quote(v);
    }
    header += "}";
  }
  header += "}";
  while ((8 + header.size()) % 8) header += ' ';
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("write_safetensors_from_torch: cannot open " + path);
  const std::uint64_t n = header.size();
  for (int k = 0; k < 8; ++k) out.put(char((n >> (8 * k)) & 0xFF));  // little-endian u64
  out.write(header.data(), std::streamsize(header.size()));
  // libtorch's CPU tensors are in host byte order; safetensors is little-endian like x86/ARM.
  for (const auto& t : data)
    out.write(static_cast<const char*>(t.data_ptr()), std::streamsize(t.nbytes()));
  if (!out) throw std::runtime_error("write_safetensors_from_torch: write failed for " + path);
}

/// A module's state_dict (named parameters, then named buffers) as (name, tensor) pairs.
inline std::vector<std::pair<std::string, torch::Tensor>> torch_state_dict(
    const torch::nn::Module& module, const std::string& prefix = "") {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& p : module.named_parameters()) out.emplace_back(prefix + p.key(), p.value());
  for (const auto& b : module.named_buffers()) out.emplace_back(prefix + b.key(), b.value());
  return out;
}

}  // namespace gmap_tools
