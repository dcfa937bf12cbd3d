// gmap::ThreadPool (core/parallel.hpp) called from several user threads at once: each caller's
// loop covers its range exactly once and returns its own sum, an exception thrown in one
// caller's loop reaches that caller only, and nested loops run serially. Run under TSan by
// scripts/test_sanitizers.sh.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <stdexcept>
#include <thread>
#include <vector>

#include "gmap/core/parallel.hpp"

namespace {

// Σ_{i<n} (i·k mod 97), computed by a parallel loop over chunks (each chunk its own slot).
std::int64_t parallel_sum(gmap::ThreadPool& pool, std::ptrdiff_t n, std::int64_t k) {
  std::vector<std::int64_t> part(pool.threads(), 0);
  pool.run(n, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned c) {
    std::int64_t s = 0;
    for (std::ptrdiff_t i = b; i < e; ++i) s += (std::int64_t(i) * k) % 97;
    part[c] += s;
  });
  std::int64_t s = 0;
  for (auto v : part) s += v;
  return s;
}

std::int64_t serial_sum(std::ptrdiff_t n, std::int64_t k) {
  std::int64_t s = 0;
  for (std::ptrdiff_t i = 0; i < n; ++i) s += (std::int64_t(i) * k) % 97;
  return s;
}

}  // namespace

TEST(ThreadPoolConcurrency, CallersFromManyThreadsGetTheirOwnResults) {
  for (unsigned pool_threads : {2u, 3u}) {
    gmap::ThreadPool pool(pool_threads, 20);
    constexpr int kCallers = 4, kRounds = 200;
    std::atomic<int> wrong{0};
    std::vector<std::thread> callers;
    for (int t = 0; t < kCallers; ++t)
      callers.emplace_back([&, t] {
        for (int r = 0; r < kRounds; ++r) {
          const std::ptrdiff_t n = 1 + (r * 37 + t * 11) % 5000;
          if (parallel_sum(pool, n, t + 2) != serial_sum(n, t + 2)) ++wrong;
        }
      });
    for (auto& c : callers) c.join();
    EXPECT_EQ(wrong.load(), 0) << pool_threads << " pool threads";
  }
}

TEST(ThreadPoolConcurrency, AnExceptionReachesOnlyItsCaller) {
  gmap::ThreadPool pool(2, 0);
  std::atomic<int> thrown{0}, wrong{0};
  std::vector<std::thread> callers;
  for (int t = 0; t < 3; ++t)
    callers.emplace_back([&, t] {
      for (int r = 0; r < 100; ++r) {
        const bool fail = (r + t) % 3 == 0;
        try {
          pool.run(64, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
            if (fail && b <= 40 && 40 < e) throw std::runtime_error("chunk");
          });
          if (fail) ++wrong;  // the exception was lost
        } catch (const std::runtime_error&) {
          if (!fail) ++wrong;  // another caller's exception arrived here
          ++thrown;
        }
        if (parallel_sum(pool, 1000, 3) != serial_sum(1000, 3)) ++wrong;  // the pool still works
      }
    });
  for (auto& c : callers) c.join();
  EXPECT_EQ(wrong.load(), 0);
  EXPECT_EQ(thrown.load(), 100);  // r + t ≡ 0 (mod 3): 34 + 33 + 33 of the 300 calls
}

TEST(ThreadPoolConcurrency, NestedLoopsFromConcurrentCallersRunSerially) {
  gmap::ThreadPool pool(2, 20);
  std::atomic<int> wrong{0};
  std::vector<std::thread> callers;
  for (int t = 0; t < 3; ++t)
    callers.emplace_back([&] {
      for (int r = 0; r < 50; ++r) {
        std::vector<std::int64_t> outer(8, 0);
        pool.run(8, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
          for (std::ptrdiff_t i = b; i < e; ++i) outer[std::size_t(i)] = parallel_sum(pool, 100, i);
        });
        for (std::int64_t i = 0; i < 8; ++i)
          if (outer[std::size_t(i)] != serial_sum(100, i)) ++wrong;
      }
    });
  for (auto& c : callers) c.join();
  EXPECT_EQ(wrong.load(), 0);
}
