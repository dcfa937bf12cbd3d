/// @file
/// A persistent thread pool and `gmap::parallel_for`, used by the Cpu backend and the geometry
/// kernels. Threads are created once (first use) and reused, so a steady-state call allocates
/// nothing and pays no thread start-up.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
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
  /// @param spin_us how long an idle thread polls for the next loop (or the caller for the
  ///        workers to finish) before it sleeps on a condition variable; a sleeping thread costs
  ///        a futex wake-up (tens of microseconds on a virtual machine) when work arrives.
  explicit ThreadPool(unsigned threads = 0, unsigned spin_us = 100) : spin_us_(spin_us) {
    unsigned n = threads ? threads : std::max(1u, std::thread::hardware_concurrency());
    for (unsigned i = 1; i < n; ++i) workers_.emplace_back([this, i] { loop(i); });
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_.store(true, std::memory_order_release);
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
  }

  /// Number of threads a loop may use (workers + the caller).
  unsigned threads() const { return unsigned(workers_.size()) + 1; }

  /// The process-wide pool; sized by the GMAP_NUM_THREADS environment variable if set,
  /// otherwise by the hardware; GMAP_SPIN_US sets the polling time (default 100 µs, 0: sleep at
  /// once).
  static ThreadPool& global() {
    static ThreadPool pool(env_unsigned("GMAP_NUM_THREADS", 0), env_unsigned("GMAP_SPIN_US", 100));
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
      error_ = nullptr;
      pending_.store(want - 1, std::memory_order_relaxed);
      // Published last: a polling worker that sees the new generation sees the job.
      generation_.store(generation_.load(std::memory_order_relaxed) + 1, std::memory_order_release);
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
    spin_until([this] { return pending_.load(std::memory_order_acquire) == 0; });
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return pending_.load(std::memory_order_acquire) == 0; });
    job_ctx_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

 private:
  static bool& inside_loop() {
    thread_local bool inside = false;
    return inside;
  }
  static unsigned env_unsigned(const char* name, unsigned fallback) {
    if (const char* s = std::getenv(name)) {
      int v = std::atoi(s);
      if (v >= 0 && (v > 0 || s[0] == '0')) return unsigned(v);
    }
    return fallback;
  }
  static void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    asm volatile("yield");
#endif
  }
  /// Polls `ready` for up to spin_us_ microseconds, yielding the core every few microseconds;
  /// true when it became true.
  template <class Ready>
  bool spin_until(Ready ready) const {
    if (ready()) return true;
    if (spin_us_ == 0) return false;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::microseconds(spin_us_);
    for (;;) {
      for (int i = 0; i < 64; ++i) {
        if (ready()) return true;
        cpu_relax();
      }
      if (std::chrono::steady_clock::now() > deadline) return ready();
      // On an oversubscribed machine the thread we wait for may be queued behind us on this
      // core: give it the core instead of spinning it out.
      std::this_thread::yield();
    }
  }
  std::pair<std::ptrdiff_t, std::ptrdiff_t> chunk(unsigned c) const {
    std::ptrdiff_t b = n_ * std::ptrdiff_t(c) / std::ptrdiff_t(chunks_);
    std::ptrdiff_t e = n_ * std::ptrdiff_t(c + 1) / std::ptrdiff_t(chunks_);
    return {b, e};
  }
  void loop(unsigned index) {
    std::size_t seen = 0;
    for (;;) {
      auto fresh = [&] {
        return stop_.load(std::memory_order_acquire) ||
               generation_.load(std::memory_order_acquire) != seen;
      };
      spin_until(fresh);
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, fresh);
      if (stop_.load(std::memory_order_relaxed)) return;
      seen = generation_.load(std::memory_order_relaxed);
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
      if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
        // Taking the mutex orders this notify after a caller's predicate check (no lost wake).
        std::lock_guard<std::mutex> g(mutex_);
        done_.notify_one();
      }
    }
  }

  std::vector<std::thread> workers_;
  std::mutex run_mutex_, mutex_;
  std::condition_variable wake_, done_;
  void* job_ctx_ = nullptr;
  void (*job_fn_)(void*, std::ptrdiff_t, std::ptrdiff_t, unsigned) = nullptr;
  std::ptrdiff_t n_ = 0;
  unsigned chunks_ = 0;
  std::atomic<unsigned> pending_{0};
  std::atomic<std::size_t> generation_{0};
  std::exception_ptr error_;
  std::atomic<bool> stop_{false};
  unsigned spin_us_ = 100;
};

/// Runs f(begin, end, chunk) over [0, n) on the global pool with at most `max_threads`
/// threads (0: all). Use for loops whose iterations are independent.
template <class F>
void parallel_for(std::ptrdiff_t n, F&& f, unsigned max_threads = 0) {
  ThreadPool::global().run(n, std::forward<F>(f), max_threads);
}

}  // namespace gmap
