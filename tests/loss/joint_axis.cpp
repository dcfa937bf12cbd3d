// Tests of gmap/loss/joint_axis.hpp (eq. 11–13): the position loss against a point-to-line
// distance found by ternary search in long double, the orientation loss against angles built
// with Eigen::AngleAxis, every gradient against central differences in double, the degenerate
// points, the composite eq. 13 against its terms, float against double and the errors.
#include "gmap/loss/joint_axis.hpp"
#include "gmap/loss/instance_offset.hpp"

#include <Eigen/Geometry>
#include <cmath>

#include "loss_check.hpp"

namespace {

using namespace gmap::test_loss;  // uniform, Md, expect_gradient, expect_error
namespace loss = gmap::loss;

template <class T>
class JointAxis : public ::testing::Test {};
TYPED_TEST_SUITE(JointAxis, gmap::test_loss::Scalars);

// min over λ of ‖u − (û + λ ô)‖ by ternary search on the convex function of λ, in long double.
long double line_distance_search(const Eigen::Vector3d& u, const Eigen::Vector3d& uh,
                                 const Eigen::Vector3d& oh) {
  using V = Eigen::Matrix<long double, 3, 1>;
  const V a = u.cast<long double>(), p = uh.cast<long double>(), d = oh.cast<long double>();
  auto f = [&](long double l) { return (a - p - l * d).norm(); };
  long double lo = -100, hi = 100;
  for (int it = 0; it < 400; ++it) {
    const long double m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
    (f(m1) < f(m2) ? hi : lo) = f(m1) < f(m2) ? m2 : m1;
  }
  return f((lo + hi) / 2);
}

TYPED_TEST(JointAxis, PositionLossIsTheDistanceToTheTrueAxisLine) {
  using S = TypeParam;
  const Md u = uniform(20, 3, 1), uh = uniform(20, 3, 2), oh = uniform(20, 3, 3, -2, 2);
  long double ref = 0;
  for (int b = 0; b < 20; ++b)
    ref += line_distance_search(u.row(b).transpose(), uh.row(b).transpose(), oh.row(b).transpose());
  ref /= 20;
  const S got =
      loss::axis_position_loss(u.cast<S>().eval(), uh.cast<S>().eval(), oh.cast<S>().eval());
  EXPECT_NEAR(double(got), double(ref), 16 * gmap::tol<S>::eps_12() * double(ref));
  // Sliding u along the true axis changes nothing.
  Md slid = u;
  for (int b = 0; b < 20; ++b) slid.row(b) += 3.0 * (b - 10) * oh.row(b);
  EXPECT_NEAR(loss::axis_position_loss(slid, uh, oh), double(ref), 1e-12);
}

TEST(JointAxis, PositionGradientMatchesCentralDifferences) {
  Md u = uniform(9, 3, 4);
  const Md uh = uniform(9, 3, 5), oh = uniform(9, 3, 6);
  Md du;
  loss::axis_position_loss_backward(u, uh, oh, 2.0, du);
  expect_gradient([&] { return 2.0 * loss::axis_position_loss(u, uh, oh); }, u, du, "du");
  // The gradient is perpendicular to the true axis: moving along it does not help.
  for (int b = 0; b < 9; ++b) EXPECT_NEAR(du.row(b).dot(oh.row(b)), 0.0, 1e-14);
}

TEST(JointAxis, PositionGradientIsZeroOnTheAxis) {
  const Md uh = uniform(2, 3, 7), oh = uniform(2, 3, 8);
  const Md u = uh + 0.7 * oh;  // on the true axis
  EXPECT_NEAR(loss::axis_position_loss(u, uh, oh), 0.0, 1e-15);
  Md du;
  loss::axis_position_loss_backward(u, uh, oh, 1.0, du);
  EXPECT_TRUE(du.allFinite());
  EXPECT_EQ(du.norm(), 0.0);
}

TYPED_TEST(JointAxis, OrientationLossIsTheAngleInRadians) {
  using S = TypeParam;
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> ang(0.0, M_PI), len(0.2, 5.0);
  Md o(30, 3), oh(30, 3);
  double ref = 0;
  for (int b = 0; b < 30; ++b) {
    // ô random; o = ô rotated by a known angle about an axis perpendicular to ô, scaled.
    const Eigen::Vector3d e = uniform(1, 3, 100 + b).row(0).transpose().normalized();
    const Eigen::Vector3d perp = e.cross(Eigen::Vector3d(0.3, -0.5, 0.8)).normalized();
    const double theta = b == 0 ? 0.0 : (b == 1 ? M_PI : ang(rng));
    o.row(b) = len(rng) * (Eigen::AngleAxisd(theta, perp) * e).transpose();
    oh.row(b) = len(rng) * e.transpose();
    ref += theta;
  }
  ref /= 30;
  const S got = loss::axis_orientation_loss(o.cast<S>().eval(), oh.cast<S>().eval());
  // atan2 keeps full relative accuracy at 0 and π, where arccos would lose half the digits.
  EXPECT_NEAR(double(got), ref, 32 * gmap::tol<S>::eps() * ref);
}

TEST(JointAxis, OrientationGradientMatchesCentralDifferences) {
  Md o = uniform(11, 3, 10, -2, 2);
  const Md oh = uniform(11, 3, 11);
  Md dout;
  loss::axis_orientation_loss_backward(o, oh, 1.3, dout);
  expect_gradient([&] { return 1.3 * loss::axis_orientation_loss(o, oh); }, o, dout, "do");
  // A small angle (1e-4 rad) keeps an accurate gradient of length 1/‖o‖ (arccos would not).
  Md small(1, 3), e(1, 3);
  e << 0, 0, 2;
  small << 1e-4 * 3, 0, 3;  // ‖o‖ ≈ 3
  Md ds;
  loss::axis_orientation_loss_backward(small, e, 1.0, ds);
  expect_gradient([&] { return loss::axis_orientation_loss(small, e); }, small, ds, "do, small");
  EXPECT_NEAR(ds.norm(), 1.0 / small.norm(), 1e-9);
}

TEST(JointAxis, OrientationAtZeroAndPiHasUsableSubgradients) {
  Md o(2, 3), oh(2, 3);
  o << 0, 0, 2, 1, 1, 0;
  oh << 0, 0, 1, -2, -2, 0;  // row 0 aligned, row 1 opposite
  Md g;
  loss::axis_orientation_loss_backward(o, oh, 1.0, g);
  EXPECT_EQ(g.row(0).norm(), 0.0);
  // Opposite: a unit-rate descent direction perpendicular to o (times dloss/B = 1/2); stepping
  // along −g lowers θ.
  EXPECT_NEAR(g.row(1).norm(), 0.5 / o.row(1).norm(), 1e-12);
  EXPECT_NEAR(g.row(1).dot(o.row(1)), 0.0, 1e-12);
  const double before = loss::axis_orientation_loss(o.row(1), oh.row(1));
  const Md stepped = o.row(1) - 0.1 * g.row(1);
  EXPECT_LT(loss::axis_orientation_loss(stepped, oh.row(1)), before);
}

TEST(JointAxis, StateLossIsL1WithSignGradient) {
  Md s = uniform(8, 1, 12, 0, 1);
  const Md sh = uniform(8, 1, 13, 0, 1);
  long double ref = 0;
  for (int b = 0; b < 8; ++b) ref += std::fabs((long double)s(b, 0) - sh(b, 0));
  EXPECT_NEAR(loss::state_loss(s, sh), double(ref / 8), 1e-15);
  Md ds;
  loss::state_loss_backward(s, sh, 1.0, ds);
  expect_gradient([&] { return loss::state_loss(s, sh); }, s, ds, "ds");
  Md tie;
  loss::state_loss_backward(sh, sh, 1.0, tie);
  EXPECT_EQ(tie.norm(), 0.0);
}

// A batch of 6: types 0 1 0 0 1 0 (four revolute).
template <class S>
std::pair<loss::JointParameters<S>, loss::JointTargets<S>> batch() {
  loss::JointParameters<S> p{uniform<S>(6, 1, 20, -2, 2), uniform<S>(6, 3, 21),
                             uniform<S>(6, 3, 22), uniform<S>(6, 1, 23, 0, 1)};
  loss::JointTargets<S> t{gmap::RowMatrix<S>(6, 1), uniform<S>(6, 3, 24), uniform<S>(6, 3, 25),
                          uniform<S>(6, 1, 26, 0, 1)};
  t.type << 0, 1, 0, 0, 1, 0;
  return {p, t};
}

TYPED_TEST(JointAxis, Equation13IsTheSumOfItsTermsWithPositionOnRevoluteRowsOnly) {
  using S = TypeParam;
  auto [p, t] = batch<S>();
  const auto l = loss::joint_parameter_loss(p, t);
  // Position: sum of eq. 11 over rows 0, 2, 3, 5 divided by the whole batch (6).
  S pos(0);
  for (int b : {0, 2, 3, 5})
    pos += loss::axis_position_loss(p.position.row(b), t.position.row(b), t.direction.row(b));
  const S tol = 8 * gmap::tol<S>::eps();
  EXPECT_NEAR(double(l.position), double(pos / S(6)), double(tol));
  EXPECT_NEAR(double(l.type), double(loss::binary_cross_entropy_with_logits(p.type_logit, t.type)),
              double(tol));
  EXPECT_NEAR(double(l.orientation), double(loss::axis_orientation_loss(p.direction, t.direction)),
              double(tol));
  EXPECT_NEAR(double(l.state), double(loss::state_loss(p.state, t.state)), double(tol));
  EXPECT_NEAR(double(l.total), double(l.type + l.position + l.orientation + l.state), double(tol));
  // Moving a prismatic row's predicted position changes nothing.
  p.position.row(1).array() += S(5);
  EXPECT_NEAR(double(loss::joint_parameter_loss(p, t).total), double(l.total), double(tol));
}

TEST(JointAxis, Equation13GradientMatchesCentralDifferencesForEveryOutput) {
  auto [p, t] = batch<double>();
  loss::JointParameters<double> g;
  loss::joint_parameter_loss_backward(p, t, 0.9, g);
  auto f = [&] { return 0.9 * loss::joint_parameter_loss(p, t).total; };
  expect_gradient(f, p.type_logit, g.type_logit, "d type_logit");
  expect_gradient(f, p.direction, g.direction, "d direction");
  expect_gradient(f, p.position, g.position, "d position");
  expect_gradient(f, p.state, g.state, "d state");
  EXPECT_EQ(g.position.row(1).norm(), 0.0);  // prismatic
  EXPECT_EQ(g.position.row(4).norm(), 0.0);
}

TYPED_TEST(JointAxis, FloatGradientsMatchDouble) {
  using S = TypeParam;
  auto [pd, td] = batch<double>();
  auto [ps, ts] = batch<S>();
  loss::JointParameters<double> gd;
  loss::JointParameters<S> gs;
  loss::joint_parameter_loss_backward(pd, td, 1.0, gd);
  loss::joint_parameter_loss_backward(ps, ts, S(1), gs);
  // Inputs generated in double then rounded: gradients agree to a few hundred float ulps
  // (1/sin θ and 1/‖p‖ amplify the input rounding), 4·eps_12 of S.
  const double tol = 4 * gmap::tol<S>::eps_12();
  EXPECT_TRUE(
      gmap::testing::allclose(gs.direction.template cast<double>().eval(), gd.direction, tol, tol)
          .ok);
  EXPECT_TRUE(
      gmap::testing::allclose(gs.position.template cast<double>().eval(), gd.position, tol, tol)
          .ok);
  EXPECT_TRUE(
      gmap::testing::allclose(gs.type_logit.template cast<double>().eval(), gd.type_logit, tol, tol)
          .ok);
}

TEST(JointAxis, BadInputGetsClearErrors) {
  const Md u = uniform(3, 3, 30), oh = uniform(3, 3, 31);
  Md zero = oh;
  zero.row(2).setZero();
  expect_error([&] { loss::axis_position_loss(u, u, zero); }, "axis_position_loss",
               "o_hat row 2 has zero length");
  expect_error([&] { loss::axis_orientation_loss(zero, oh); }, "axis_orientation_loss",
               "o row 2 has zero length");
  expect_error([&] { loss::axis_position_loss(u, Md(2, 3), oh); }, "axis_position_loss",
               "u_hat is 2x3, expected 3x3");
  Md inf = u;
  inf(0, 1) = INFINITY;
  expect_error([&] { loss::axis_orientation_loss(inf, oh); }, "axis_orientation_loss", "finite");
  auto [p, t] = batch<double>();
  t.type(3, 0) = 0.5;
  expect_error([&] { loss::joint_parameter_loss(p, t); }, "joint_parameter_loss",
               "0 for revolute and 1 for prismatic");
  loss::JointParameters<double> g;
  g.direction = Md::Zero(2, 3);
  t.type(3, 0) = 0;
  expect_error([&] { loss::joint_parameter_loss_backward(p, t, 1.0, g); },
               "axis_orientation_loss_backward", "dout is 2x3");
}

// Empty batches, and the checks of the backwards and of the state loss that
// BadInputGetsClearErrors does not reach.
TEST(JointAxis, EmptyBatchAndBackwardErrors) {
  const Md none(0, 3), none1(0, 1);
  Md g;
  const std::string empty = "empty batch; pass at least one row";
  expect_error([&] { loss::axis_position_loss(none, none, none); }, "axis_position_loss", empty);
  expect_error([&] { loss::axis_position_loss_backward(none, none, none, 1.0, g); },
               "axis_position_loss_backward", empty);
  expect_error([&] { loss::axis_orientation_loss(none, none); }, "axis_orientation_loss", empty);
  expect_error([&] { loss::axis_orientation_loss_backward(none, none, 1.0, g); },
               "axis_orientation_loss_backward", empty);
  expect_error([&] { loss::state_loss(none1, none1); }, "state_loss", empty);
  expect_error([&] { loss::state_loss_backward(none1, none1, 1.0, g); }, "state_loss_backward",
               empty);

  const Md u = uniform(3, 3, 32), oh = uniform(3, 3, 33);
  expect_error([&] { loss::axis_position_loss_backward(u, Md(2, 3), oh, 1.0, g); },
               "axis_position_loss_backward", "u_hat is 2x3, expected 3x3");
  expect_error([&] { loss::axis_position_loss_backward(u, u, Md(3, 2), 1.0, g); },
               "axis_position_loss_backward", "o_hat is 3x2, expected 3x3");
  Md inf = u;
  inf(0, 1) = INFINITY;
  expect_error([&] { loss::axis_position_loss_backward(inf, u, oh, 1.0, g); },
               "axis_position_loss_backward", "u(0, 1) is inf; losses need finite inputs");
  Md zero = oh;
  zero.row(1).setZero();
  // A zero direction in a later row is refused before any earlier row is accumulated.
  Md g_zero = Md::Constant(3, 3, 0.5);
  expect_error([&] { loss::axis_position_loss_backward(u, oh, zero, 1.0, g_zero); },
               "axis_position_loss_backward", "o_hat row 1 has zero length");
  expect_error([&] { loss::axis_orientation_loss_backward(oh, zero, 1.0, g_zero); },
               "axis_orientation_loss_backward", "o_hat row 1 has zero length");
  expect_error([&] { loss::axis_orientation_loss_backward(zero, oh, 1.0, g_zero); },
               "axis_orientation_loss_backward", "o row 1 has zero length");
  EXPECT_EQ(g_zero, Md::Constant(3, 3, 0.5));
  Md du(2, 3);
  expect_error([&] { loss::axis_position_loss_backward(u, oh, oh, 1.0, du); },
               "axis_position_loss_backward", "du is 2x3, expected 3x3; pass an empty matrix");

  const Md s = uniform(3, 1, 34, 0, 1);
  expect_error([&] { loss::state_loss(Md(3, 2), s); }, "state_loss", "s is 3x2, expected 3x1");
  expect_error([&] { loss::state_loss(s, Md(2, 1)); }, "state_loss", "s_hat is 2x1, expected 3x1");
  Md nan = s;
  nan(1, 0) = std::nan("");
  expect_error([&] { loss::state_loss(nan, s); }, "state_loss",
               "s(1, 0) is nan; losses need finite inputs");
  expect_error([&] { loss::state_loss(s, nan); }, "state_loss", "s_hat(1, 0) is nan");
  expect_error([&] { loss::state_loss_backward(Md(3, 2), s, 1.0, g); }, "state_loss_backward",
               "s is 3x2, expected 3x1");
  expect_error([&] { loss::state_loss_backward(s, Md(4, 1), 1.0, g); }, "state_loss_backward",
               "s_hat is 4x1, expected 3x1");
  expect_error([&] { loss::state_loss_backward(nan, s, 1.0, g); }, "state_loss_backward",
               "s(1, 0) is nan; losses need finite inputs");
  expect_error([&] { loss::state_loss_backward(s, nan, 1.0, g); }, "state_loss_backward",
               "s_hat(1, 0) is nan");
  Md ds(2, 1);
  expect_error([&] { loss::state_loss_backward(s, s, 1.0, ds); }, "state_loss_backward",
               "ds is 2x1, expected 3x1; pass an empty matrix");
  EXPECT_EQ(g.size(), 0);  // every refusal came before the accumulator was touched
}

// instance_offset.hpp has no test file of its own; its L1 form and checks mirror state_loss's,
// so its bad-input checks live here.
TEST(JointAxis, InstanceOffsetLossBadInput) {
  const Md off = uniform(4, 3, 35), mask = Md::Ones(4, 1);
  Md g;
  for (const bool backward : {false, true}) {
    const std::string fn = backward ? "instance_offset_loss_backward" : "instance_offset_loss";
    auto call = [&](const Md& o, const Md& t, const Md& m) {
      if (backward)
        loss::instance_offset_loss_backward(o, t, m, 1.0, g);
      else
        loss::instance_offset_loss(o, t, m);
    };
    expect_error([&] { call(Md(4, 2), off, mask); }, fn, "offset is 4x2, expected 4x3");
    expect_error([&] { call(off, Md(3, 3), mask); }, fn, "target is 3x3, expected 4x3");
    expect_error([&] { call(off, off, Md(4, 2)); }, fn, "mask is 4x2, expected 4x1");
  }
  Md d(2, 3);
  expect_error([&] { loss::instance_offset_loss_backward(off, off, mask, 1.0, d); },
               "instance_offset_loss_backward",
               "doffset is 2x3, expected 4x3; pass an empty matrix or one of the input's shape");
  EXPECT_EQ(g.size(), 0);
}

}  // namespace
