/// @file
/// A thread-safe progress bar on stderr for gmap-data.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>

namespace gmap_data {

/// Prints "\r<label> [#####.....] done/total  rate/s" to stderr, at most ~10 times a second.
class ProgressBar {
 public:
  ProgressBar(std::string label, long total, bool enabled = true)
      : label_(std::move(label)),
        total_(total),
        enabled_(enabled),
        start_(std::chrono::steady_clock::now()) {
    draw(true);
  }
  /// Records `n` finished items (thread-safe).
  void tick(long n = 1) {
    done_ += n;
    draw(false);
  }
  /// Draws the final state and a newline.
  void finish() {
    draw(true);
    if (enabled_) std::fputc('\n', stderr);
  }
  /// Seconds since construction.
  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  void draw(bool force) {
    if (!enabled_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    const auto now = std::chrono::steady_clock::now();
    if (!force && now - last_ < std::chrono::milliseconds(100) && done_ < total_) return;
    last_ = now;
    const long d = done_;
    const int width = 30;
    const int fill = total_ > 0 ? int(width * d / total_) : width;
    std::string bar(std::size_t(fill), '#');
    bar.append(std::size_t(width - fill), '.');
    const double t = elapsed();
    std::fprintf(stderr, "\r%s [%s] %ld/%ld  %.1f/s ", label_.c_str(), bar.c_str(), d, total_,
                 t > 0 ? double(d) / t : 0.0);
    std::fflush(stderr);
  }
  std::string label_;
  long total_;
  bool enabled_;
  std::atomic<long> done_{0};
  std::mutex mutex_;
  std::chrono::steady_clock::time_point start_, last_{};
};

}  // namespace gmap_data
