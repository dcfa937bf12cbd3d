/// @file
/// state_dict I/O for any set of parameters: load a TensorMap (e.g. a safetensors file saved
/// from PyTorch) into `std::vector<Parameter<Scalar>>` by name with a report of every missing,
/// unexpected and mis-shaped tensor, and the inverse (parameters → TensorMap).
#pragma once

#include <algorithm>
#include <cstdint>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/io/tensor.hpp"
#include "gmap/nn/parameter.hpp"

namespace gmap::nn {

/// What load_state_dict found, by name (all lists sorted by name).
struct LoadReport {
  /// A tensor whose shape does not fit its parameter.
  struct Mismatch {
    std::string name;                    ///< full name in the TensorMap
    std::vector<std::int64_t> expected;  ///< the parameter's PyTorch shape
    std::vector<std::int64_t> found;     ///< the tensor's shape
  };
  std::vector<std::string> missing;     ///< parameters with no tensor of their name
  std::vector<std::string> unexpected;  ///< tensors (under the prefix) that no parameter takes
  std::vector<Mismatch> mismatched;     ///< tensors of the wrong shape (left unloaded)
  std::vector<std::string> loaded;      ///< parameters that were assigned

  /// True when every parameter was loaded and nothing was left over.
  bool ok() const { return missing.empty() && unexpected.empty() && mismatched.empty(); }

  /// A readable multi-line summary ("missing: a, b; unexpected: c; mis-shaped: d (3,4) vs (4,3)").
  std::string to_string() const {
    auto shape = [](const std::vector<std::int64_t>& s) {
      std::string r = "(";
      for (std::size_t k = 0; k < s.size(); ++k) {
        if (k) r += ", ";
        r += std::to_string(s[k]);
      }
      return r + (s.size() == 1 ? ",)" : ")");
    };
    std::ostringstream out;
    auto list = [&](const char* what, const std::vector<std::string>& names) {
      if (names.empty()) return;
      out << what << " (" << names.size() << "):";
      for (const auto& n : names) out << ' ' << n;
      out << "; ";
    };
    list("missing", missing);
    list("unexpected", unexpected);
    if (!mismatched.empty()) {
      out << "mis-shaped (" << mismatched.size() << "):";
      for (const auto& m : mismatched)
        out << ' ' << m.name << " expected " << shape(m.expected) << " found " << shape(m.found);
      out << "; ";
    }
    std::string s = out.str();
    if (s.size() >= 2) s.resize(s.size() - 2);
    return s.empty() ? "all parameters loaded" : s;
  }
};

/// How strictly load_state_dict treats a report that is not ok().
enum class LoadMode {
  Strict,  ///< throw if anything is missing, unexpected or mis-shaped; then nothing is assigned
  Lenient  ///< assign what fits, return the report (PyTorch's strict=False, plus mis-shapes)
};

}  // namespace gmap::nn

namespace gmap::detail {

/// Shapes match when equal after dropping trailing 1s, so that PyTorch's (out, in, 1) Conv1d
/// weight fits a parameter declared (out, in) and a 0-d scalar fits (1) (both hold the same
/// values in the same row-major order).
inline bool state_dict_shapes_match(const std::vector<std::int64_t>& a,
                                    const std::vector<std::int64_t>& b) {
  auto squeeze = [](std::vector<std::int64_t> s) {
    while (!s.empty() && s.back() == 1) s.pop_back();
    return s;
  };
  return squeeze(a) == squeeze(b);
}

}  // namespace gmap::detail

namespace gmap::nn {

/// Loads tensors named `prefix + parameter.name` into the parameters' values (converted to
/// Scalar), buffers (trainable = false) included.
/// @param[in,out] parameters  views returned by a layer's parameters() (names are full dotted
///                            PyTorch names, e.g. "blocks.0.attn.qkv.weight")
/// @param[in]     tensors     name → tensor, e.g. from io::read_safetensors
/// @param[in]     mode        Strict (default): throw on any problem and assign nothing;
///                            Lenient: assign what fits and report the rest
/// @param[in]     prefix      prepended to each parameter name; tensors outside it are ignored
///                            (neither loaded nor reported as unexpected)
/// @return the report (always ok() in Strict mode)
/// @throws gmap::runtime_error in Strict mode, listing every missing, unexpected and mis-shaped
///   name: "[gmap] load_state_dict: missing (1): ...; unexpected (2): ...";
///   gmap::invalid_argument if two parameters share a name or a parameter's value does not
///   hold prod(shape) entries
template <class Scalar>
LoadReport load_state_dict(std::vector<Parameter<Scalar>>& parameters, const io::TensorMap& tensors,
                           LoadMode mode = LoadMode::Strict, const std::string& prefix = "") {
  LoadReport report;
  std::set<std::string> names;
  for (const auto& p : parameters) {
    std::int64_t numel = 1;
    for (auto d : p.shape) numel *= d;
    if (numel != std::int64_t(p.value.size()))
      gmap::detail::raise<invalid_argument>("load_state_dict", "parameter '", p.name, "' holds ",
                                            p.value.size(), " values but its shape needs ", numel);
    if (!names.insert(prefix + p.name).second)
      gmap::detail::raise<invalid_argument>("load_state_dict", "two parameters are named '",
                                            prefix + p.name, "'; names must be unique");
  }
  // Pass 1: classify every name without touching any value.
  std::vector<std::pair<Parameter<Scalar>*, const io::Tensor*>> assign;
  for (auto& p : parameters) {
    const std::string name = prefix + p.name;
    auto it = tensors.find(name);
    if (it == tensors.end()) {
      report.missing.push_back(name);
    } else if (!gmap::detail::state_dict_shapes_match(p.shape, it->second.shape) ||
               it->second.values.size() != std::size_t(p.value.size())) {
      report.mismatched.push_back({name, p.shape, it->second.shape});
    } else {
      assign.emplace_back(&p, &it->second);
    }
  }
  for (const auto& [name, t] : tensors)
    if (name.compare(0, prefix.size(), prefix) == 0 && !names.count(name))
      report.unexpected.push_back(name);
  std::sort(report.missing.begin(), report.missing.end());
  std::sort(report.mismatched.begin(), report.mismatched.end(),
            [](const auto& a, const auto& b) { return a.name < b.name; });
  if (mode == LoadMode::Strict && !report.ok())
    gmap::detail::raise<runtime_error>("load_state_dict", report.to_string(),
                                       "; fix the names (prefix \"", prefix,
                                       "\") or load with LoadMode::Lenient");
  // Pass 2: assign (row-major order on both sides).
  for (auto& [p, t] : assign) {
    for (Eigen::Index k = 0; k < p->value.size(); ++k)
      p->value.data()[k] = Scalar(t->values[std::size_t(k)]);
    report.loaded.push_back(prefix + p->name);
  }
  std::sort(report.loaded.begin(), report.loaded.end());
  return report;
}

/// The parameters as a TensorMap (PyTorch's state_dict()): `prefix + name` → the value with the
/// parameter's PyTorch shape. Buffers are included.
/// @param[in] parameters  views returned by a layer's parameters()
/// @param[in] dtype       dtype recorded for floating tensors when written (F32 by default);
///                        a buffer named "*num_batches_tracked" is always I64, as in PyTorch
/// @param[in] prefix      prepended to every name
/// @throws gmap::invalid_argument for duplicate names or a value that does not hold prod(shape)
template <class Scalar>
io::TensorMap state_dict(const std::vector<Parameter<Scalar>>& parameters,
                         io::DType dtype = io::DType::F32, const std::string& prefix = "") {
  io::TensorMap map;
  static const std::string counter = "num_batches_tracked";
  for (const auto& p : parameters) {
    std::int64_t numel = 1;
    for (auto d : p.shape) numel *= d;
    if (numel != std::int64_t(p.value.size()))
      gmap::detail::raise<invalid_argument>("state_dict", "parameter '", p.name, "' holds ",
                                            p.value.size(), " values but its shape needs ", numel);
    io::Tensor t;
    const bool is_counter =
        p.name.size() >= counter.size() &&
        p.name.compare(p.name.size() - counter.size(), counter.size(), counter) == 0;
    t.dtype = is_counter ? io::DType::I64 : dtype;
    t.shape = p.shape;
    t.values.resize(std::size_t(p.value.size()));
    for (Eigen::Index k = 0; k < p.value.size(); ++k)
      t.values[std::size_t(k)] = double(p.value.data()[k]);
    if (!map.emplace(prefix + p.name, std::move(t)).second)
      gmap::detail::raise<invalid_argument>("state_dict", "two parameters are named '",
                                            prefix + p.name, "'; names must be unique");
  }
  return map;
}

}  // namespace gmap::nn
