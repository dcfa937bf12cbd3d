// Tests for gmap/nn/optim/cosine_schedule.hpp: values at the points where the schedule's
// definition gives them in closed form, monotonicity, and the error paths.
#include "gmap/nn/optim/cosine_schedule.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "error_check.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/nn/optim/adamw.hpp"

namespace {

using gmap::nn::CosineSchedule;
using gmap::nn::CosineScheduleOptions;
const double tol = 4 * gmap::tol<double>::eps();

CosineScheduleOptions options(bool prefix) {
  CosineScheduleOptions o;
  o.base_lr = 1e-3;
  o.min_lr = 1e-5;
  o.total_steps = 110;
  o.warmup_steps = 10;
  o.warmup_start_lr = 1e-6;
  o.warmup_prefix = prefix;
  return o;
}

TEST(CosineSchedule, WarmUpIsLinearFromTheStartRate) {
  for (bool prefix : {true, false}) {
    CosineSchedule s(options(prefix));
    EXPECT_NEAR(s(0), 1e-6, tol);
    EXPECT_NEAR(s(5), (1e-6 + 1e-3) / 2, tol);  // halfway through a linear ramp
    for (int t = 1; t < 10; ++t) EXPECT_NEAR(s(t) - s(t - 1), (1e-3 - 1e-6) / 10, tol);
  }
}

TEST(CosineSchedule, CosineAfterAPrefixWarmUp) {
  CosineSchedule s(options(true));
  EXPECT_NEAR(s(10), 1e-3, tol);               // cos(0) = 1: the peak right after warm-up
  EXPECT_NEAR(s(60), (1e-3 + 1e-5) / 2, tol);  // cos(π/2) = 0 halfway through the cosine
  EXPECT_NEAR(s(35), 1e-5 + (1e-3 - 1e-5) * (1 + std::sqrt(0.5)) / 2, tol);  // cos(π/4)
  EXPECT_NEAR(s(110), 1e-5, tol);
  EXPECT_NEAR(s(1000), 1e-5, tol);
  for (int t = 11; t <= 110; ++t) EXPECT_LT(s(t), s(t - 1)) << t;
}

TEST(CosineSchedule, TimmStyleCosineRunsFromStepZero) {
  CosineSchedule s(options(false));
  EXPECT_NEAR(s(55), (1e-3 + 1e-5) / 2, tol);  // halfway through all 110 steps
  EXPECT_NEAR(s(10), 1e-5 + (1e-3 - 1e-5) * (1 + std::cos(M_PI * 10 / 110)) / 2, tol);
  EXPECT_LT(s(10), 1e-3);
  EXPECT_NEAR(s(110), 1e-5, tol);
}

TEST(CosineSchedule, NoWarmUpAndApply) {
  CosineScheduleOptions o;
  o.base_lr = 0.1;
  o.total_steps = 4;
  CosineSchedule s(o);
  EXPECT_NEAR(s(0), 0.1, tol);
  EXPECT_NEAR(s(2), 0.05, tol);
  EXPECT_NEAR(s(4), 0.0, tol);
  gmap::nn::AdamW<double> opt({}, {});
  s.apply(opt, 2);
  EXPECT_NEAR(opt.lr(), 0.05, tol);
  EXPECT_EQ(s.options().total_steps, 4);
}

TEST(CosineSchedule, RejectsBadSettings) {
  auto bad = [](auto mutate, const std::string& why) {
    CosineScheduleOptions o = options(true);
    mutate(o);
    gmap::test::expect_error([&] { CosineSchedule{o}; }, "CosineSchedule", why);
  };
  const std::string rates = "learning rates must be finite and >= 0";
  bad([](auto& o) { o.base_lr = -1; }, rates);
  bad([](auto& o) { o.min_lr = NAN; }, rates);
  bad([](auto& o) { o.min_lr = 1.0; }, "min_lr = 1 exceeds base_lr = 0.001");
  bad([](auto& o) { o.warmup_start_lr = INFINITY; }, rates);
  bad([](auto& o) { o.total_steps = 0; }, "total_steps = 0 must be >= 1");
  bad([](auto& o) { o.warmup_steps = -1; }, "warmup_steps = -1 must lie in [0, total_steps = 110]");
  bad([](auto& o) { o.warmup_steps = 111; },
      "warmup_steps = 111 must lie in [0, total_steps = 110]");
  CosineSchedule s(options(true));
  try {
    s(-1);
    FAIL();
  } catch (const gmap::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "[gmap] CosineSchedule: step -1 < 0");
  }
}

}  // namespace
