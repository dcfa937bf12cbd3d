/// @file
/// gmap-train's run folder, shared by every verb that trains (`seg`, `para`, `afford`,
/// `pretrain`): RUN/checkpoint.safetensors (a whole training state, written atomically),
/// RUN/log.csv (one row per step) and the rules around them — a fresh run refuses a folder that
/// already holds a checkpoint, `--resume` checks the checkpoint's run identity before loading,
/// the log keeps exactly the rows of the steps the checkpoint has seen, and until the first
/// checkpoint a failure removes what the run created. SIGINT/SIGTERM set g_stop, so the loop
/// ends after its step and saves.
#pragma once

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/io/safetensors.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/optim/cosine_schedule.hpp"
#include "gmap/nn/parameter.hpp"
#include "gmap/nn/training_state.hpp"

namespace gmap_train {

inline std::atomic<bool> g_stop{false};
inline void on_signal(int) { g_stop = true; }

inline std::string fmt(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}

/// Every verb's optimizer: AdamW with decoupled weight decay over `params`.
inline gmap::nn::AdamW<float> make_adamw(const std::vector<gmap::nn::Parameter<float>>& params,
                                         double lr, double weight_decay) {
  gmap::nn::AdamWOptions ao;
  ao.lr = lr;
  ao.weight_decay = weight_decay;
  return gmap::nn::AdamW<float>(params, ao);
}

/// Every verb's schedule: linear warm-up to `lr` (capped at `steps`), cosine down to `min_lr`.
inline gmap::nn::CosineSchedule make_schedule(double lr, double min_lr, std::int64_t steps,
                                              std::int64_t warmup) {
  gmap::nn::CosineScheduleOptions so;
  so.base_lr = lr;
  so.min_lr = min_lr;
  so.total_steps = steps;
  so.warmup_steps = std::min(warmup, steps);
  return gmap::nn::CosineSchedule(so);
}

/// One training run's folder (see the file comment).
class RunFolder {
 public:
  /// Checks, without writing anything, that the run can start: on `resume` with a checkpoint,
  /// that its train.run metadata is `run_id`; without `resume`, that the folder holds none.
  /// @param[in] fn     the verb, for messages ("gmap-train", "gmap-train pretrain")
  /// @param[in] same   what must match to resume, for the message ("config, seed and batch")
  /// @throws gmap::runtime_error for a checkpoint of another run or an existing one
  RunFolder(std::filesystem::path out, std::string run_id, bool resume, std::string fn,
            const std::string& same)
      : out_(std::move(out)), run_id_(std::move(run_id)), fn_(std::move(fn)) {
    namespace fs = std::filesystem;
    ckpt_ = out_ / "checkpoint.safetensors";
    log_path_ = out_ / "log.csv";
    resuming_ = resume && fs::exists(ckpt_);
    if (resuming_) {
      // The run's identity before the tensors: a checkpoint of another config would otherwise
      // fail on its shapes, with a message that does not say why.
      gmap::io::Metadata meta;
      gmap::io::read_safetensors(ckpt_, &meta);
      const auto it = meta.find("train.run");
      if (it == meta.end())
        gmap::detail::raise<gmap::runtime_error>(
            fn_.c_str(), ckpt_.string(),
            " has no train.run metadata (not a gmap-train checkpoint); use another --out");
      if (it->second != run_id_)
        gmap::detail::raise<gmap::runtime_error>(
            fn_.c_str(), ckpt_.string(), " belongs to another run (", it->second,
            ") but this one is (", run_id_, "); resume with the same ", same,
            ", or use another --out");
    } else if (resume) {
      std::fprintf(stderr, "no %s: starting at step 0\n", ckpt_.c_str());
    } else if (fs::exists(ckpt_)) {
      gmap::detail::raise<gmap::runtime_error>(
          fn_.c_str(), out_.string(),
          " already holds a run (checkpoint.safetensors); pass --resume to continue it, or "
          "another --out (or delete the folder) to start again");
    }
  }
  RunFolder(const RunFolder&) = delete;
  RunFolder& operator=(const RunFolder&) = delete;
  /// Until the first save(): removes the run folder if this run made it, else the log it made.
  ~RunFolder() {
    if (saved_ || !opened_) return;
    std::error_code ignored;
    if (made_folder_)
      std::filesystem::remove_all(out_, ignored);
    else if (made_log_)
      std::filesystem::remove(log_path_, ignored);
  }

  bool resuming() const { return resuming_; }
  const std::filesystem::path& checkpoint() const { return ckpt_; }
  const std::string& run_id() const { return run_id_; }

  /// Loads the checkpoint into `params` and `adamw` when resuming; returns its step (else 0).
  /// @throws gmap::runtime_error for a damaged checkpoint (nothing is assigned then)
  std::int64_t restore(std::vector<gmap::nn::Parameter<float>>& params,
                       gmap::nn::AdamW<float>& adamw) {
    if (!resuming_) return 0;
    gmap::io::Metadata extra;
    gmap::nn::load_training_state(ckpt_, params, adamw, &extra);
    const std::string& s = extra["train.step"];
    std::int64_t start = -1;
    std::size_t used = 0;
    try {
      start = std::stoll(s, &used);
    } catch (const std::exception&) {
      used = std::string::npos;
    }
    if (used != s.size() || start < 0)
      gmap::detail::raise<gmap::runtime_error>(fn_.c_str(), ckpt_.string(), ": train.step '", s,
                                               "' is not a step; the checkpoint is damaged");
    std::fprintf(stderr, "resumed at step %lld\n", static_cast<long long>(start));
    return start;
  }

  /// The first writes: creates the folder and rewrites the log with `header` and the rows of
  /// steps 1..start it already had (a torn last line and rows of other widths are dropped);
  /// installs the SIGINT/SIGTERM handlers. Returns the log, open for appending.
  /// @throws gmap::runtime_error when the folder or the log cannot be written
  std::ofstream& open_log(std::int64_t start, const std::string& header) {
    namespace fs = std::filesystem;
    made_folder_ = !fs::exists(out_);
    made_log_ = !fs::exists(log_path_) && !resuming_;
    opened_ = true;
    std::error_code ec;
    fs::create_directories(out_, ec);
    if (ec)
      gmap::detail::raise<gmap::runtime_error>(fn_.c_str(), "cannot create the run folder ",
                                               out_.string(), " (", ec.message(),
                                               "); pass a writable --out");
    const auto commas = std::count(header.begin(), header.end(), ',');
    std::vector<std::string> rows;
    {
      std::ifstream in(log_path_);
      std::string line;
      while (start > 0 && std::getline(in, line)) {
        long long row_step = -1;
        const auto comma = line.find(',');
        auto [ptr, err] =
            std::from_chars(line.data(), line.data() + std::min(comma, line.size()), row_step);
        if (err == std::errc() && comma != std::string::npos && ptr == line.data() + comma &&
            row_step >= 1 && row_step <= start &&
            std::count(line.begin(), line.end(), ',') == commas)
          rows.push_back(line);
      }
    }
    {
      // Rewritten through a temporary and a rename: a run killed here keeps the old log.
      const fs::path tmp = log_path_.string() + ".tmp";
      {
        std::ofstream out(tmp, std::ios::trunc);
        out << header << "\n";
        for (auto& r : rows) out << r << "\n";
        out.close();
        if (!out) {
          std::error_code ignored;  // a partial temporary is of no use; the old log stays
          fs::remove(tmp, ignored);
          gmap::detail::raise<gmap::runtime_error>(fn_.c_str(), "cannot write ", tmp.string(),
                                                   "; pass a writable --out");
        }
      }
      fs::rename(tmp, log_path_, ec);
      if (ec) {
        std::error_code ignored;
        fs::remove(tmp, ignored);
        gmap::detail::raise<gmap::runtime_error>(fn_.c_str(), "cannot rename ", tmp.string(),
                                                 " onto ", log_path_.string(), " (", ec.message(),
                                                 ")");
      }
    }
    log_.open(log_path_, std::ios::app);
    if (!log_)
      gmap::detail::raise<gmap::runtime_error>(fn_.c_str(), "cannot write ", log_path_.string(),
                                               "; pass a writable --out");
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    t0_ = std::chrono::steady_clock::now();
    start_ = start;
    return log_;
  }

  /// Writes the checkpoint (atomically: the previous one stays if the write fails), with
  /// train.run, train.step and the `metadata` given to set_metadata.
  void save(std::int64_t step, const std::vector<gmap::nn::Parameter<float>>& params,
            const gmap::nn::AdamW<float>& adamw) {
    gmap::io::Metadata extra = metadata_;
    extra["train.run"] = run_id_;
    extra["train.step"] = std::to_string(step);
    gmap::nn::save_training_state(ckpt_, params, adamw, extra);
    saved_ = true;
  }

  /// More metadata for every checkpoint (keys not starting with "gmap.").
  void set_metadata(gmap::io::Metadata m) { metadata_ = std::move(m); }

  /// The progress line: step, loss, rate and ETA since open_log.
  void progress(std::int64_t step, std::int64_t steps, double loss, double batch) const {
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    const double rate = double(step - start_) / std::max(el, 1e-9);
    std::fprintf(stderr, "\rstep %lld/%lld  loss %.5g  %.2f samples/s  ETA %.0f min   ",
                 static_cast<long long>(step), static_cast<long long>(steps), loss, rate * batch,
                 double(steps - step) / std::max(rate, 1e-9) / 60.0);
  }

 private:
  std::filesystem::path out_, ckpt_, log_path_;
  std::string run_id_, fn_;
  bool resuming_ = false, opened_ = false, made_folder_ = false, made_log_ = false, saved_ = false;
  std::ofstream log_;
  gmap::io::Metadata metadata_;
  std::chrono::steady_clock::time_point t0_;
  std::int64_t start_ = 0;
};

}  // namespace gmap_train
