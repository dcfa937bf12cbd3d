// Tests of gmap/loss/min_of_n.hpp (eq. 15): the angle distance against arccos of the relative
// rotation's trace for random rotations (long double), the minimum against a brute-force scan,
// gradients against central differences in double for both distances, float against double,
// and the errors.
#include "gmap/loss/min_of_n.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <limits>

#include "loss_check.hpp"

namespace {

using namespace gmap::test_loss;  // uniform, Md, expect_gradient, expect_error
namespace loss = gmap::loss;
using loss::RotationDistance;

template <class T>
class MinOfN : public ::testing::Test {};
TYPED_TEST_SUITE(MinOfN, gmap::test_loss::Scalars);

Eigen::Matrix3d random_rotation(std::mt19937& rng, double max_angle = M_PI) {
  std::normal_distribution<double> n(0, 1);
  std::uniform_real_distribution<double> a(0, max_angle);
  return Eigen::AngleAxisd(a(rng), Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized())
      .toRotationMatrix();
}
void set_row(Md& m, Eigen::Index r, const Eigen::Matrix3d& R) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(r, 3 * i + j) = R(i, j);
}
// arccos((tr(Rᵀ Rz) − 1)/2) in long double.
long double geodesic(const Eigen::Matrix3d& Rz, const Eigen::Matrix3d& R) {
  const long double tr = (R.transpose() * Rz).cast<long double>().trace();
  return std::acos(std::max(-1.0L, std::min(1.0L, (tr - 1) / 2)));
}

struct Batch {
  Md P, R, r;
  std::vector<Eigen::Matrix3d> Pm, Rm;
};
// B samples of n proposals each; every matrix a rotation; r alternates 1, 0, 1, ...
Batch rotations(int B, int n, unsigned seed) {
  std::mt19937 rng(seed);
  Batch b{Md(B * n, 9), Md(B, 9), Md(B, 1), {}, {}};
  for (int s = 0; s < B; ++s) {
    b.Rm.push_back(random_rotation(rng));
    set_row(b.R, s, b.Rm.back());
    b.r(s, 0) = s % 2 == 0 ? 1.0 : 0.0;
    for (int j = 0; j < n; ++j) {
      b.Pm.push_back(random_rotation(rng));
      set_row(b.P, s * n + j, b.Pm.back());
    }
  }
  return b;
}

TYPED_TEST(MinOfN, AngleIsTheGeodesicDistanceAndTheMinimumIsTheBruteForceOne) {
  using S = TypeParam;
  const int B = 6, n = 25;
  const Batch b = rotations(B, n, 1);
  long double ref = 0;
  std::vector<Eigen::Index> ref_best(B);
  for (int s = 0; s < B; ++s) {
    long double m = std::numeric_limits<long double>::infinity();
    for (int j = 0; j < n; ++j) {
      const long double d = geodesic(b.Pm[s * n + j], b.Rm[s]);
      if (d < m) m = d, ref_best[s] = j;
    }
    ref += b.r(s, 0) * m;
  }
  ref /= B;
  std::vector<Eigen::Index> best;
  const S got =
      loss::min_of_n_rotation_loss(b.P.cast<S>().eval(), b.R.cast<S>().eval(), b.r.cast<S>().eval(),
                                   n, RotationDistance::angle, &best);
  // Rotation entries rounded to S; the chordal form is well conditioned: 64·eps of S.
  EXPECT_NEAR(double(got), double(ref), 64 * gmap::tol<S>::eps());
  EXPECT_EQ(best, ref_best);
  // Chordal: 8 sin²(θ/2) of the same minimiser (monotone in θ).
  const S chord =
      loss::min_of_n_rotation_loss(b.P.cast<S>().eval(), b.R.cast<S>().eval(), b.r.cast<S>().eval(),
                                   n, RotationDistance::chordal_squared);
  long double ref_chord = 0;
  for (int s = 0; s < B; ++s) {
    const long double th = geodesic(b.Pm[s * n + ref_best[s]], b.Rm[s]);
    ref_chord += b.r(s, 0) * 8 * std::pow(std::sin(th / 2), 2);
  }
  EXPECT_NEAR(double(chord), double(ref_chord / B), 64 * gmap::tol<S>::eps());
}

TEST(MinOfN, AngleIsAccurateForTinyRotations) {
  // θ = 1e-7: arccos of the trace gives ~1e-8 absolute error; the chordal form full precision.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Rz =
      R * Eigen::AngleAxisd(1e-7, Eigen::Vector3d::UnitY()).toRotationMatrix();
  Md P(1, 9), T(1, 9), r = Md::Ones(1, 1);
  set_row(P, 0, Rz);
  set_row(T, 0, R);
  EXPECT_NEAR(loss::min_of_n_rotation_loss(P, T, r, 1), 1e-7, 1e-15);
}

TEST(MinOfN, GradientsMatchCentralDifferencesForBothDistances) {
  // Proposals: rotations perturbed off SO(3) (the raw output of a network), targets rotations.
  Batch b = rotations(4, 5, 2);
  b.P += 0.05 * uniform(b.P.rows(), 9, 3);
  b.r(1, 0) = 0.5;
  for (auto d : {RotationDistance::angle, RotationDistance::chordal_squared}) {
    Md g;
    loss::min_of_n_rotation_loss_backward(b.P, b.R, b.r, 5, d, 1.5, g);
    expect_gradient([&] { return 1.5 * loss::min_of_n_rotation_loss(b.P, b.R, b.r, 5, d); }, b.P, g,
                    d == RotationDistance::angle ? "angle" : "chordal");
    // Only the chosen proposal of each positive sample receives a gradient.
    std::vector<Eigen::Index> best;
    loss::min_of_n_rotation_loss(b.P, b.R, b.r, 5, d, &best);
    for (Eigen::Index s = 0; s < 4; ++s)
      for (Eigen::Index j = 0; j < 5; ++j) {
        const bool gets = j == best[s] && b.r(s, 0) != 0;
        EXPECT_EQ(g.row(s * 5 + j).norm() > 0, gets) << "sample " << s << " proposal " << j;
      }
  }
}

TYPED_TEST(MinOfN, FloatGradientMatchesDouble) {
  using S = TypeParam;
  Batch b = rotations(3, 4, 4);
  b.P += 0.05 * uniform(b.P.rows(), 9, 5);
  Md gd;
  gmap::RowMatrix<S> gs;
  loss::min_of_n_rotation_loss_backward(b.P, b.R, b.r, 4, RotationDistance::angle, 1.0, gd);
  loss::min_of_n_rotation_loss_backward(b.P.cast<S>().eval(), b.R.cast<S>().eval(),
                                        b.r.cast<S>().eval(), 4, RotationDistance::angle, S(1), gs);
  const double tol = 8 * gmap::tol<S>::eps_12();  // 1/‖D‖ amplifies the input rounding
  EXPECT_TRUE(gmap::testing::allclose(gs.template cast<double>().eval(), gd, tol, tol).ok);
}

TEST(MinOfN, BadInputGetsClearErrors) {
  const Batch b = rotations(2, 3, 6);
  expect_error([&] { loss::min_of_n_rotation_loss(b.P, b.R, b.r, 4); }, "min_of_n_rotation_loss",
               "proposals is 6x9, expected 8x9");
  expect_error([&] { loss::min_of_n_rotation_loss(b.P, b.R, b.r, 0); }, "min_of_n_rotation_loss",
               "n ≥ 1");
  Md neg = b.r;
  neg(1, 0) = -1;
  expect_error([&] { loss::min_of_n_rotation_loss(b.P, b.R, neg, 3); }, "min_of_n_rotation_loss",
               "≥ 0");
  Md nan = b.P;
  nan(4, 4) = std::nan("");
  expect_error([&] { loss::min_of_n_rotation_loss(nan, b.R, b.r, 3); }, "min_of_n_rotation_loss",
               "finite");
  Md g(5, 9);
  expect_error(
      [&] {
        loss::min_of_n_rotation_loss_backward(b.P, b.R, b.r, 3, RotationDistance::angle, 1.0, g);
      },
      "min_of_n_rotation_loss_backward", "dproposals is 5x9");
}

TEST(MinOfN, EmptyBatchIsRefused) {
  const Md P(0, 9), R(0, 9), r(0, 1);
  Md g;
  expect_error([&] { loss::min_of_n_rotation_loss(P, R, r, 3); }, "min_of_n_rotation_loss",
               "empty batch; pass at least one row");
  expect_error(
      [&] { loss::min_of_n_rotation_loss_backward(P, R, r, 3, RotationDistance::angle, 1.0, g); },
      "min_of_n_rotation_loss_backward", "empty batch; pass at least one row");
}

}  // namespace
