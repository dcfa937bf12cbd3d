/// @file
/// A persistent thread pool and `gmap::parallel_for`, used by the Cpu backend and the geometry
/// kernels. Threads are created once (first use) and reused, so a steady-state call allocates
/// nothing and pays no thread start-up.
#pragma once

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

namespace gmap {

/// A fixed set of worker threads that run one parallel loop at a time.
///
/// `run(n, f)` calls `f(chunk_begin, chunk_end, worker)` over [0, n) split into at most
/// `threads()` contiguous chunks, the calling thread taking chunk 0, and returns when all are
/// done. The first exception thrown by any chunk is rethrown in the caller. Calls from
/// different threads are serialized; a nested call from inside a chunk runs serially.
class ThreadPool {
 public:
  /// @param threads total threads including the caller; 0 means std::thread::hardware_concurrency.
  explicit ThreadPool(unsigned threads = 0) {
    unsigned n = threads ? threads : std::max(1u, std::thread::hardware_concurrency());
    for (unsigned i = 1; i < n; ++i) workers_.emplace_back([this, i] { loop(i); });
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
  }

  /// Number of threads a loop may use (workers + the caller).
  unsigned threads() const { return unsigned(workers_.size()) + 1; }

  /// The process-wide pool; sized by the GMAP_NUM_THREADS environment variable if set,
  /// otherwise by the hardware.
  static ThreadPool& global() {
    static ThreadPool pool(env_threads());
    return pool;
  }

  /// Runs f(begin, end, chunk) over [0, n) in `min(max_threads, threads(), n)` chunks.
  template <class F>
  void run(std::ptrdiff_t n, F&& f, unsigned max_threads = 0) {
    if (n <= 0) return;
    unsigned want = std::min<unsigned>(max_threads ? max_threads : threads(), threads());
    want = unsigned(std::min<std::ptrdiff_t>(want, n));
    bool& inside = inside_loop();
    if (want <= 1 || inside) {
      f(std::ptrdiff_t(0), n, 0u);
      return;
    }
    std::unique_lock<std::mutex> serial(run_mutex_);
    // Type-erased by pointer, not std::function, so that a call never allocates.
    using Fn = std::remove_reference_t<F>;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ctx_ = const_cast<void*>(static_cast<const void*>(&f));
      job_fn_ = [](void* ctx, std::ptrdiff_t b, std::ptrdiff_t e, unsigned c) {
        (*static_cast<Fn*>(ctx))(b, e, c);
      };
      n_ = n;
      chunks_ = want;
      pending_ = want - 1;
      error_ = nullptr;
      ++generation_;
    }
    wake_.notify_all();
    inside = true;
    try {
      auto [b, e] = chunk(0);
      f(b, e, 0u);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = std::current_exception();
    }
    inside = false;
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return pending_ == 0; });
    job_ctx_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

 private:
  static bool& inside_loop() {
    thread_local bool inside = false;
    return inside;
  }
  static unsigned env_threads() {
    if (const char* s = std::getenv("GMAP_NUM_THREADS")) {
      int v = std::atoi(s);
      if (v > 0) return unsigned(v);
    }
    return 0;
  }
  std::pair<std::ptrdiff_t, std::ptrdiff_t> chunk(unsigned c) const {
    std::ptrdiff_t b = n_ * std::ptrdiff_t(c) / std::ptrdiff_t(chunks_);
    std::ptrdiff_t e = n_ * std::ptrdiff_t(c + 1) / std::ptrdiff_t(chunks_);
    return {b, e};
  }
  void loop(unsigned index) {
    std::size_t seen = 0;
    for (;;) {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      if (index >= chunks_) continue;
      void* ctx = job_ctx_;
      auto fn = job_fn_;
      auto [b, e] = chunk(index);
      lock.unlock();
      try {
        inside_loop() = true;  // a nested run from this chunk must not wait for the pool
        fn(ctx, b, e, index);
        inside_loop() = false;
      } catch (...) {
        inside_loop() = false;
        std::lock_guard<std::mutex> g(mutex_);
        if (!error_) error_ = std::current_exception();
      }
      lock.lock();
      if (--pending_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> workers_;
  std::mutex run_mutex_, mutex_;
  std::condition_variable wake_, done_;
  void* job_ctx_ = nullptr;
  void (*job_fn_)(void*, std::ptrdiff_t, std::ptrdiff_t, unsigned) = nullptr;
  std::ptrdiff_t n_ = 0;
  unsigned chunks_ = 0, pending_ = 0;
  std::size_t generation_ = 0;
  std::exception_ptr error_;
  bool stop_ = false;
};

/// Runs f(begin, end, chunk) over [0, n) on the global pool with at most `max_threads`
/// threads (0: all). Use for loops whose iterations are independent.
template <class F>
void parallel_for(std::ptrdiff_t n, F&& f, unsigned max_threads = 0) {
  ThreadPool::global().run(n, std::forward<F>(f), max_threads);
}

}  // namespace gmap
