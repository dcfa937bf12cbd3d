// The vectorized exp of backend/detail/vector_math_avx512.hpp and the softmax and fused
// attention core of backend/detail/attention_avx512.hpp (built with -march=native), against
// double-precision std::exp and a naive double softmax(Q·Kᵀ/√D)·V and its backward.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "gmap/backend/detail/attention_avx512.hpp"
#include "gmap/core/tolerance.hpp"

#if defined(GMAP_HAS_SGEMM_AVX512)
namespace {
namespace sg = gmap::detail::avx512;
bool cpu_has_avx512() { return __builtin_cpu_supports("avx512f"); }

// Applies a 16-wide kernel to every element of xs.
template <class F>
std::vector<float> map16(const std::vector<float>& xs, F f) {
  std::vector<float> out(xs.size());
  for (std::size_t i = 0; i < xs.size(); i += 16) {
    const __mmask16 k = sg::mask_first(std::ptrdiff_t(xs.size() - i));
    _mm512_mask_storeu_ps(out.data() + i, k, f(_mm512_maskz_loadu_ps(k, xs.data() + i)));
  }
  return out;
}
}  // namespace

TEST(AttentionAvx512, ExpRelativeErrorWithinFourUlp) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  std::vector<float> xs;
  for (double x = -87.0; x <= 88.0; x += 0.00731) xs.push_back(float(x));
  xs.push_back(0.0f);
  const auto e = map16(xs, sg::exp_ps);
  double worst = 0;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    const double ref = std::exp(double(xs[i]));
    worst = std::max(worst, std::abs(double(e[i]) - ref) / ref);
  }
  EXPECT_LE(worst, 4 * gmap::tol<float>::eps()) << "worst relative error " << worst;
  // Beyond the range: 0 below, +inf above, no NaN.
  const auto tails = map16({-1000.0f, -200.0f, 100.0f, 1000.0f}, sg::exp_ps);
  EXPECT_EQ(tails[0], 0.0f);
  EXPECT_EQ(tails[1], 0.0f);
  EXPECT_TRUE(std::isinf(tails[2]) && std::isinf(tails[3]));
}

TEST(AttentionAvx512, SoftmaxRowSumsToOneAndReturnsLogSumExp) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-30, 30);
  for (std::ptrdiff_t t : {1, 7, 16, 33, 500}) {
    std::vector<float> s(std::size_t(t) + 3, 123.0f);  // guard elements after the row
    for (std::ptrdiff_t j = 0; j < t; ++j) s[std::size_t(j)] = u(rng);
    const std::vector<float> x = s;
    const float lse = sg::softmax_row(s.data(), t);
    double mx = -1e300, z = 0;
    for (std::ptrdiff_t j = 0; j < t; ++j) mx = std::max(mx, double(x[std::size_t(j)]));
    for (std::ptrdiff_t j = 0; j < t; ++j) z += std::exp(double(x[std::size_t(j)]) - mx);
    EXPECT_NEAR(lse, mx + std::log(z), 8 * gmap::tol<float>::eps() * (1 + std::abs(mx)));
    for (std::ptrdiff_t j = 0; j < t; ++j) {
      // exp amplifies the float rounding of x − max by |x − max| (the conditioning of exp).
      const double y = double(x[std::size_t(j)]) - mx, p = std::exp(y) / z;
      const double tol = (8 + 2 * std::abs(y)) * gmap::tol<float>::eps() * p;
      EXPECT_NEAR(s[std::size_t(j)], p, tol) << t << "," << j;
    }
    for (std::size_t j = std::size_t(t); j < s.size(); ++j) EXPECT_EQ(s[j], 123.0f);
  }
}

// B = 2 sequences of T tokens, 2 heads of D = 8; keep: the forward keeps P for the backward.
static void check_against_naive_double(std::ptrdiff_t t, bool keep) {
  const std::ptrdiff_t c = 16, h = 2, d = c / h, b = 2, lds = sg::attention_score_stride(t);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.5f, 1.5f);
  std::vector<float> qkv(std::size_t(b * t * 3 * c)), dout(std::size_t(b * t * c));
  for (auto& v : qkv) v = u(rng);
  for (auto& v : dout) v = u(rng);
  std::vector<float> o(std::size_t(b * t * c)), lse(std::size_t(b * h * t));
  std::vector<float> dqkv(qkv.size(), std::nanf(""));  // every element must be written
  std::vector<float> kept(keep ? std::size_t(b * h * t * lds) : 0, std::nanf(""));
  float* kp = keep ? kept.data() : nullptr;
  sg::attention_forward(b, t, c, h, qkv.data(), o.data(), lse.data(), kp);
  sg::attention_backward(b, t, c, h, qkv.data(), o.data(), dout.data(), lse.data(), kp,
                         dqkv.data());
  auto Q = [&](std::ptrdiff_t s, std::ptrdiff_t i, std::ptrdiff_t part, std::ptrdiff_t hd,
               std::ptrdiff_t k) -> double {
    return qkv[std::size_t((s * t + i) * 3 * c + part * c + hd * d + k)];
  };
  double err_o = 0, err_d = 0, err_p = 0, scale_o = 0, scale_d = 0;
  for (std::ptrdiff_t s = 0; s < b; ++s)
    for (std::ptrdiff_t hd = 0; hd < h; ++hd) {
      // P (T × T) in double, then O = P·V and the backward formulas.
      std::vector<double> P(std::size_t(t * t)), dP(std::size_t(t * t));
      for (std::ptrdiff_t i = 0; i < t; ++i) {
        double mx = -1e300, z = 0;
        for (std::ptrdiff_t j = 0; j < t; ++j) {
          double dot = 0;
          for (std::ptrdiff_t k = 0; k < d; ++k) dot += Q(s, i, 0, hd, k) * Q(s, j, 1, hd, k);
          P[std::size_t(i * t + j)] = dot / std::sqrt(double(d));
          mx = std::max(mx, P[std::size_t(i * t + j)]);
        }
        for (std::ptrdiff_t j = 0; j < t; ++j)
          z += (P[std::size_t(i * t + j)] = std::exp(P[std::size_t(i * t + j)] - mx));
        for (std::ptrdiff_t j = 0; j < t; ++j) {
          P[std::size_t(i * t + j)] /= z;
          if (keep) {  // the kept probabilities, row (s·H + hd)·T + i
            const float got = kept[std::size_t(((s * h + hd) * t + i) * lds + j)];
            err_p = std::isnan(got) ? 1e300
                                    : std::max(err_p, std::abs(P[std::size_t(i * t + j)] - got));
          }
        }
      }
      auto dO = [&](std::ptrdiff_t i, std::ptrdiff_t k) -> double {
        return dout[std::size_t((s * t + i) * c + hd * d + k)];
      };
      for (std::ptrdiff_t i = 0; i < t; ++i) {
        double rowdot = 0;
        for (std::ptrdiff_t j = 0; j < t; ++j) {
          double v = 0;
          for (std::ptrdiff_t k = 0; k < d; ++k) v += dO(i, k) * Q(s, j, 2, hd, k);
          dP[std::size_t(i * t + j)] = v;
          rowdot += v * P[std::size_t(i * t + j)];
        }
        for (std::ptrdiff_t j = 0; j < t; ++j)  // dS
          dP[std::size_t(i * t + j)] =
              P[std::size_t(i * t + j)] * (dP[std::size_t(i * t + j)] - rowdot);
      }
      const double sc = 1 / std::sqrt(double(d));
      for (std::ptrdiff_t i = 0; i < t; ++i)
        for (std::ptrdiff_t k = 0; k < d; ++k) {
          double ov = 0, dq = 0, dk = 0, dv = 0;
          for (std::ptrdiff_t j = 0; j < t; ++j) {
            ov += P[std::size_t(i * t + j)] * Q(s, j, 2, hd, k);
            dq += dP[std::size_t(i * t + j)] * Q(s, j, 1, hd, k) * sc;
            dk += dP[std::size_t(j * t + i)] * Q(s, j, 0, hd, k) * sc;
            dv += P[std::size_t(j * t + i)] * dO(j, k);
          }
          err_o = std::max(err_o, std::abs(ov - o[std::size_t((s * t + i) * c + hd * d + k)]));
          scale_o = std::max(scale_o, std::abs(ov));
          const std::size_t row = std::size_t((s * t + i) * 3 * c + hd * d + k);
          for (auto [ref, got] : {std::pair{dq, dqkv[row]}, std::pair{dk, dqkv[row + c]},
                                  std::pair{dv, dqkv[row + 2 * c]}}) {
            err_d = std::isnan(got) ? 1e300 : std::max(err_d, std::abs(ref - double(got)));
            scale_d = std::max(scale_d, std::abs(ref));
          }
        }
    }
  // Sums of 130 products of O(1) float values through exp: eps^(3/4) relative to the scale.
  EXPECT_LE(err_o, gmap::tol<float>::eps_34() * scale_o);
  EXPECT_LE(err_d, gmap::tol<float>::eps_34() * scale_d);
  EXPECT_LE(err_p, gmap::tol<float>::eps_34());
}

// T = 130: two row blocks, the second ragged (dK and dV accumulate over the blocks); T = 1100:
// the half-height row blocks of long sequences, twenty-three of them, the last ragged.
TEST(AttentionAvx512, ForwardAndBackwardMatchNaiveDouble) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  check_against_naive_double(130, false);
  check_against_naive_double(1100, false);
}
TEST(AttentionAvx512, KeptProbabilitiesMatchNaiveDoubleAndGiveTheSameBackward) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  check_against_naive_double(130, true);
  check_against_naive_double(1100, true);
}
#endif  // GMAP_HAS_SGEMM_AVX512
