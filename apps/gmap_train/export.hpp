/// @file
/// gmap-train export: the model weights of a training checkpoint (save_training_state's
/// `model.<name>` tensors) as a Gmap weights file (Gmap::save: F32 or F16, metadata gmap.format,
/// gmap.config, plus the run's train.step and train.run, and train.trunk_step for an afford
/// run), written through a temporary file that
/// is renamed on success. The Config comes from the checkpoint's `train.run` metadata (the text
/// before its first '|'), so the file loads with Gmap::from_file.
#pragma once

#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>

#include "gmap/io/safetensors.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/nn/training_state.hpp"

namespace gmap_train {

/// Settings of `gmap-train export`.
struct ExportOptions {
  std::filesystem::path checkpoint;  ///< RUN/checkpoint.safetensors
  std::filesystem::path out;         ///< the weights file to write
  std::string dtype = "f32";         ///< "f32" (exact) or "f16" (half the size)
};

/// Writes the weights of `o.checkpoint` to `o.out`; returns the checkpoint's step.
/// @throws gmap::runtime_error "[gmap] gmap-train export: ..." for an unreadable file, a file that
///   is not a training state (or is already a weights file), a checkpoint without `train.run`
///   (not written by gmap-train seg/para), tensors that do not fit the run's Config, a bad
///   --dtype or a failed write (no temporary file is left and an existing `out` is kept)
inline std::int64_t export_weights(const ExportOptions& o) {
  namespace fs = std::filesystem;
  constexpr const char* fn = "gmap-train export";
  const std::string file = o.checkpoint.string();
  const char* hint = "; pass --checkpoint RUN/checkpoint.safetensors of a gmap-train seg/para run";
  gmap::io::DType dtype = gmap::io::DType::F32;
  if (o.dtype == "f16")
    dtype = gmap::io::DType::F16;
  else if (o.dtype != "f32")
    gmap::detail::raise<gmap::runtime_error>(fn, "--dtype '", o.dtype, "' is not f16 or f32");
  if (!fs::is_regular_file(o.checkpoint))
    gmap::detail::raise<gmap::runtime_error>(fn, file, " is not a file", hint);
  gmap::io::Metadata meta;
  gmap::io::TensorMap tensors;
  try {
    tensors = gmap::io::read_safetensors(o.checkpoint, &meta);
  } catch (const std::exception& e) {
    gmap::detail::raise<gmap::runtime_error>(fn, file, " is not a readable safetensors file (",
                                             e.what(), ")", hint);
  }
  const auto format = meta.find("gmap.format");
  if (format == meta.end() || format->second != gmap::detail::training_state_format) {
    if (format != meta.end() && format->second == gmap::model::weights_format)
      gmap::detail::raise<gmap::runtime_error>(
          fn, file, " is already a weights file (gmap.format = ", format->second,
          "), not a training state", hint);
    gmap::detail::raise<gmap::runtime_error>(
        fn, file, " is not a training state (gmap.format = '",
        format == meta.end() ? std::string("none") : format->second, "', expected ",
        gmap::detail::training_state_format, ")", hint);
  }
  const auto run = meta.find("train.run");
  if (run == meta.end() || run->second.empty())
    gmap::detail::raise<gmap::runtime_error>(
        fn, file,
        " has no train.run metadata, so its Config is unknown (a training state not written by "
        "gmap-train)",
        hint);
  gmap::model::Config config;
  try {
    config = gmap::model::Config::parse(run->second.substr(0, run->second.find('|')));
    config.validate();
  } catch (const std::exception& e) {
    gmap::detail::raise<gmap::runtime_error>(fn, file,
                                             ": train.run does not start with a valid "
                                             "Config (",
                                             e.what(), ")", hint);
  }
  // The step: gmap-train's train.step, else the optimizer's gmap.step.
  const auto step_it = meta.count("train.step") ? meta.find("train.step") : meta.find("gmap.step");
  std::int64_t step = 0;
  try {
    step = step_it == meta.end() ? 0 : std::stoll(step_it->second);
  } catch (const std::exception&) {
    gmap::detail::raise<gmap::runtime_error>(fn, file, ": step '", step_it->second,
                                             "' is not an integer", hint);
  }
  gmap::io::TensorMap model;
  const std::string prefix = "model.";
  for (auto& [name, t] : tensors)
    if (name.rfind(prefix, 0) == 0) model.emplace(name.substr(prefix.size()), std::move(t));
  gmap::model::Gmap<float> net(config);
  try {
    net.load(model);
  } catch (const std::exception& e) {
    gmap::detail::raise<gmap::runtime_error>(fn, file,
                                             ": its model.* tensors do not fit its "
                                             "train.run Config (",
                                             e.what(), ")", hint);
  }
  if (o.out.empty()) gmap::detail::raise<gmap::runtime_error>(fn, "pass --out W.safetensors");
  if (!o.out.parent_path().empty()) {
    std::error_code ec;
    fs::create_directories(o.out.parent_path(), ec);
    if (ec)
      gmap::detail::raise<gmap::runtime_error>(fn, "cannot create ", o.out.parent_path().string(),
                                               " (", ec.message(), "); pass a writable --out");
  }
  gmap::io::Metadata extra{{"train.step", std::to_string(step)}, {"train.run", run->second}};
  if (const auto t = meta.find("train.trunk_step"); t != meta.end()) extra.insert(*t);
  try {
    net.save(o.out, dtype, extra);
  } catch (const std::exception& e) {
    gmap::detail::raise<gmap::runtime_error>(fn, "cannot write ", o.out.string(), " (", e.what(),
                                             "); pass a writable --out");
  }
  return step;
}

}  // namespace gmap_train
