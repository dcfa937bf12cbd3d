/// @file
/// A portable random source for the scene generator and the depth camera: std::mt19937_64 (whose
/// output sequence the standard fixes) with distributions written out here, because the standard
/// library's distributions may differ between implementations and versions. Same seed, same
/// numbers, on every platform.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace gmap::scene::detail {

/// SplitMix64 finalizer: decorrelates nearby seeds (seed, seed + 1, ...) and mixes in a stream id.
inline std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream = 0) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// Seeded random numbers with portable distributions.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  /// Raw 64 bits.
  std::uint64_t bits() { return engine_(); }
  /// Uniform in [0, 1): the top 53 bits scaled by 2^-53.
  double uniform() { return double(engine_() >> 11) * 0x1.0p-53; }
  /// Uniform in [a, b).
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  /// Uniform integer in [lo, hi] (inclusive), by rejection so that it is unbiased.
  int uniform_int(int lo, int hi) {
    if (hi <= lo) return lo;
    const std::uint64_t span = std::uint64_t(hi - lo) + 1;
    const std::uint64_t limit = ~std::uint64_t(0) - (~std::uint64_t(0) % span);
    std::uint64_t x;
    do x = engine_();
    while (x >= limit);
    return lo + int(x % span);
  }
  /// Uniform index in [0, n).
  std::uint64_t index(std::uint64_t n) {
    if (n <= 1) return 0;
    const std::uint64_t limit = ~std::uint64_t(0) - (~std::uint64_t(0) % n);
    std::uint64_t x;
    do x = engine_();
    while (x >= limit);
    return x % n;
  }
  /// True with probability p.
  bool bernoulli(double p) { return uniform() < p; }
  /// Standard normal by the Box–Muller transform (one of the pair; simple and portable).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace gmap::scene::detail
