// Counts every heap allocation of the process at the malloc level (malloc, calloc, realloc and
// the aligned variants, so Eigen, std::vector and the thread pool are all seen) by replacing
// them with counting versions that call glibc's __libc_* originals. Include it in exactly one
// translation unit of a test binary; not usable under a sanitizer's allocator (such tests are
// left out of the GMAP_SANITIZED builds).
#pragma once

#include <atomic>
#include <cstddef>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
}

namespace gmap::test {
inline std::atomic<long> malloc_calls{0};

/// Heap allocations made while f() ran.
template <class F>
long allocations_of(F&& f) {
  const long before = malloc_calls.load();
  f();
  return malloc_calls.load() - before;
}
}  // namespace gmap::test

extern "C" {
void* malloc(std::size_t n) {
  gmap::test::malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t s) {
  gmap::test::malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, s);
}
void* realloc(void* p, std::size_t n) {
  gmap::test::malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  gmap::test::malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_memalign(a, n);
}
void* memalign(std::size_t a, std::size_t n) {
  gmap::test::malloc_calls.fetch_add(1, std::memory_order_relaxed);
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  gmap::test::malloc_calls.fetch_add(1, std::memory_order_relaxed);
  *out = __libc_memalign(a, n);
  return *out ? 0 : 12;  // ENOMEM
}
}
