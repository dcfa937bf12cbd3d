#include "gmap/core/parallel.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <numeric>
#include <stdexcept>
#include <vector>

TEST(ThreadPool, CoversRangeExactlyOnce) {
  gmap::ThreadPool pool(3);
  for (std::ptrdiff_t n : {1, 2, 3, 7, 1000}) {
    std::vector<int> hits(n, 0);
    pool.run(n, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      for (auto i = b; i < e; ++i) ++hits[i];
    });
    for (int h : hits) EXPECT_EQ(h, 1);
  }
}

TEST(ThreadPool, UsesSeveralChunks) {
  gmap::ThreadPool pool(2);
  std::atomic<int> chunks{0};
  pool.run(100, [&](std::ptrdiff_t, std::ptrdiff_t, unsigned) { ++chunks; });
  EXPECT_EQ(chunks.load(), 2);
  chunks = 0;
  pool.run(
      100, [&](std::ptrdiff_t, std::ptrdiff_t, unsigned) { ++chunks; }, 1);
  EXPECT_EQ(chunks.load(), 1);
}

TEST(ThreadPool, RethrowsAndStaysUsable) {
  gmap::ThreadPool pool(2);
  EXPECT_THROW(pool.run(10,
                        [&](std::ptrdiff_t b, std::ptrdiff_t, unsigned) {
                          if (b > 0) throw std::runtime_error("worker");
                        }),
               std::runtime_error);
  long sum = 0;
  std::vector<long> part(2, 0);
  pool.run(100, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned c) {
    for (auto i = b; i < e; ++i) part[c] += i;
  });
  sum = part[0] + part[1];
  EXPECT_EQ(sum, 99 * 100 / 2);
}

TEST(ThreadPool, NestedRunIsSerial) {
  std::atomic<long> total{0};
  gmap::parallel_for(4, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
    for (auto i = b; i < e; ++i)
      gmap::parallel_for(10,
                         [&](std::ptrdiff_t b2, std::ptrdiff_t e2, unsigned) { total += e2 - b2; });
  });
  EXPECT_EQ(total.load(), 40);
}
