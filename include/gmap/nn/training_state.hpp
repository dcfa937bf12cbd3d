/// @file
/// Save and restore a whole training state — parameters (and buffers), AdamW's moments, its
/// step counter and hyper-parameters — in one safetensors file, so that training resumes
/// exactly where it stopped.
///
/// File layout: `model.<name>` for each parameter (its PyTorch shape), `optimizer.exp_avg.<name>`,
/// `optimizer.exp_avg_sq.<name>` (and `optimizer.max_exp_avg_sq.<name>` with amsgrad) for each
/// trainable parameter of the optimizer; metadata `gmap.format` = "gmap.training_state.v1",
/// `gmap.step`, `gmap.adamw.{lr,beta1,beta2,eps,weight_decay,amsgrad}` plus the caller's extra
/// entries. Values are stored as F32 for float and F64 for double, so a round trip is exact.
#pragma once

#include <charconv>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/io/safetensors.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/parameter.hpp"
#include "gmap/nn/state_dict.hpp"

namespace gmap::detail {

inline constexpr const char* training_state_format = "gmap.training_state.v1";

inline std::string training_state_number(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", x);  // round-trips every double
  return buffer;
}

}  // namespace gmap::detail

namespace gmap::nn {

/// Writes parameters, AdamW state, step and hyper-parameters to one safetensors file (through a
/// temporary file renamed on success).
/// @param[in] path        destination
/// @param[in] parameters  the model's parameters and buffers (usually the same views the
///                        optimizer was built from, plus any buffers it was not given)
/// @param[in] optimizer   the optimizer whose moments and step are saved
/// @param[in] extra       additional metadata (e.g. epoch); keys starting with "gmap." are reserved
/// @throws gmap::invalid_argument for a reserved extra key or duplicate parameter names;
///   gmap::runtime_error if the file cannot be written
template <class Scalar>
void save_training_state(const std::filesystem::path& path,
                         const std::vector<Parameter<Scalar>>& parameters,
                         const AdamW<Scalar>& optimizer, const io::Metadata& extra = {}) {
  const io::DType dtype = sizeof(Scalar) > sizeof(float) ? io::DType::F64 : io::DType::F32;
  io::TensorMap map = state_dict(parameters, dtype, "model.");
  const auto& params = optimizer.parameters();
  const auto& state = optimizer.state();
  const bool amsgrad = optimizer.options().amsgrad;
  auto put = [&](const std::string& name, const RowMatrix<Scalar>& m,
                 const std::vector<std::int64_t>& shape) {
    io::Tensor t;
    t.dtype = dtype;
    t.shape = shape;
    t.values.assign(m.data(), m.data() + m.size());
    if (!map.emplace(name, std::move(t)).second)
      gmap::detail::raise<invalid_argument>("save_training_state",
                                            "two optimizer parameters map "
                                            "to '",
                                            name, "'; parameter names must be unique");
  };
  for (std::size_t i = 0; i < params.size(); ++i) {
    if (!params[i].trainable) continue;
    put("optimizer.exp_avg." + params[i].name, state[i].exp_avg, params[i].shape);
    put("optimizer.exp_avg_sq." + params[i].name, state[i].exp_avg_sq, params[i].shape);
    if (amsgrad)
      put("optimizer.max_exp_avg_sq." + params[i].name, state[i].max_exp_avg_sq, params[i].shape);
  }
  io::Metadata meta;
  for (const auto& [k, v] : extra) {
    if (k.rfind("gmap.", 0) == 0)
      gmap::detail::raise<invalid_argument>("save_training_state", "metadata key '", k,
                                            "' is reserved (prefix \"gmap.\"); rename it");
    meta[k] = v;
  }
  const AdamWOptions& o = optimizer.options();
  meta["gmap.format"] = gmap::detail::training_state_format;
  meta["gmap.step"] = std::to_string(optimizer.steps());
  meta["gmap.adamw.lr"] = gmap::detail::training_state_number(o.lr);
  meta["gmap.adamw.beta1"] = gmap::detail::training_state_number(o.beta1);
  meta["gmap.adamw.beta2"] = gmap::detail::training_state_number(o.beta2);
  meta["gmap.adamw.eps"] = gmap::detail::training_state_number(o.eps);
  meta["gmap.adamw.weight_decay"] = gmap::detail::training_state_number(o.weight_decay);
  meta["gmap.adamw.amsgrad"] = o.amsgrad ? "1" : "0";
  io::write_safetensors(path, map, meta);
}

/// Restores what save_training_state wrote: parameter values, the optimizer's moments, step and
/// hyper-parameters. Everything is checked before anything is assigned, so on error the model
/// and optimizer are unchanged. Weight-decay exclusions (AdamW::exclude_from_weight_decay) are
/// configuration, not state: the optimizer keeps its own.
/// @param[in]     path        the file
/// @param[in,out] parameters  the model's parameters and buffers (same names as when saved)
/// @param[in,out] optimizer   an AdamW over the same parameters
/// @param[out]    extra       if not null, receives the caller's metadata (without "gmap." keys)
/// @throws gmap::runtime_error "[gmap] load_training_state: <path>: <problem>" if the file is
///   unreadable or malformed, not a training state, or its names/shapes do not match (every
///   missing, unexpected and mis-shaped name is listed)
template <class Scalar>
void load_training_state(const std::filesystem::path& path,
                         std::vector<Parameter<Scalar>>& parameters, AdamW<Scalar>& optimizer,
                         io::Metadata* extra = nullptr) {
  const std::string file = path.string();
  auto fail = [&](auto&&... pieces) -> void {
    gmap::detail::raise<runtime_error>("load_training_state", file, ": ", pieces...);
  };
  io::Metadata meta;
  const io::TensorMap map = io::read_safetensors(path, &meta);
  auto get = [&](const std::string& key) -> const std::string& {
    auto it = meta.find(key);
    if (it == meta.end())
      fail("metadata '", key, "' is missing; is this a file written by save_training_state?");
    return it->second;
  };
  if (get("gmap.format") != gmap::detail::training_state_format)
    fail("format '", get("gmap.format"), "' is not ", gmap::detail::training_state_format);
  auto number = [&](const std::string& key) {
    const std::string& s = get(key);
    double x = 0;
    auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), x);
    if (ec != std::errc() || ptr != s.data() + s.size())
      fail("metadata '", key, "' = '", s, "' is not a number");
    return x;
  };
  std::int64_t step = 0;
  {
    const std::string& s = get("gmap.step");
    auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), step);
    if (ec != std::errc() || ptr != s.data() + s.size() || step < 0)
      fail("metadata 'gmap.step' = '", s, "' is not a non-negative integer");
  }
  AdamWOptions o;
  o.lr = number("gmap.adamw.lr");
  o.beta1 = number("gmap.adamw.beta1");
  o.beta2 = number("gmap.adamw.beta2");
  o.eps = number("gmap.adamw.eps");
  o.weight_decay = number("gmap.adamw.weight_decay");
  const std::string& ams = get("gmap.adamw.amsgrad");
  if (ams != "0" && ams != "1") fail("metadata 'gmap.adamw.amsgrad' = '", ams, "' is not 0 or 1");
  o.amsgrad = ams == "1";
  try {
    AdamW<Scalar>::validate(o, "load_training_state");
  } catch (const invalid_argument& e) {
    fail("stored hyper-parameters are invalid: ", e.what());
  }

  // Optimizer tensors: every expected one present with the right size, nothing else.
  const auto& params = optimizer.parameters();
  std::vector<std::string> missing, unexpected, mismatched;
  std::set<std::string> expected;
  std::vector<const char*> kinds = {"exp_avg", "exp_avg_sq"};
  if (o.amsgrad) kinds.push_back("max_exp_avg_sq");
  for (const auto& p : params) {
    if (!p.trainable) continue;
    for (const char* kind : kinds) {
      const std::string name = std::string("optimizer.") + kind + "." + p.name;
      expected.insert(name);
      auto it = map.find(name);
      if (it == map.end())
        missing.push_back(name);
      else if (it->second.values.size() != std::size_t(p.value.size()) ||
               !gmap::detail::state_dict_shapes_match(it->second.shape, p.shape))
        mismatched.push_back(name);
    }
  }
  for (const auto& [name, t] : map) {
    if (name.rfind("optimizer.", 0) == 0 && !expected.count(name))
      unexpected.push_back(name);
    else if (name.rfind("optimizer.", 0) != 0 && name.rfind("model.", 0) != 0)
      unexpected.push_back(name);
  }
  if (!missing.empty() || !unexpected.empty() || !mismatched.empty()) {
    std::string report;
    auto list = [&](const char* what, const std::vector<std::string>& names) {
      if (names.empty()) return;
      report += report.empty() ? "" : "; ";
      report += std::string(what) + " (" + std::to_string(names.size()) + "):";
      for (const auto& n : names) report += " " + n;
    };
    list("missing", missing);
    list("unexpected", unexpected);
    list("mis-shaped", mismatched);
    fail("optimizer state does not match the optimizer's parameters: ", report);
  }
  // Parameters: strict (throws before assigning anything if a name or shape is off).
  try {
    load_state_dict(parameters, map, LoadMode::Strict, "model.");
  } catch (const runtime_error& e) {
    fail(e.what());
  }
  // Nothing below can fail on the file's content.
  auto& state = optimizer.state();
  for (std::size_t i = 0; i < params.size(); ++i) {
    if (!params[i].trainable) continue;
    const auto rows = params[i].value.rows(), cols = params[i].value.cols();
    auto fill = [&](const char* kind, RowMatrix<Scalar>& m) {
      const auto& t = map.at(std::string("optimizer.") + kind + "." + params[i].name);
      m.resize(rows, cols);
      for (Eigen::Index k = 0; k < m.size(); ++k) m.data()[k] = Scalar(t.values[std::size_t(k)]);
    };
    fill("exp_avg", state[i].exp_avg);
    fill("exp_avg_sq", state[i].exp_avg_sq);
    if (o.amsgrad)
      fill("max_exp_avg_sq", state[i].max_exp_avg_sq);
    else
      state[i].max_exp_avg_sq.resize(0, 0);
  }
  optimizer.options() = o;
  optimizer.set_steps(step);
  if (extra) {
    extra->clear();
    for (const auto& [k, v] : meta)
      if (k.rfind("gmap.", 0) != 0) (*extra)[k] = v;
  }
}

}  // namespace gmap::nn
