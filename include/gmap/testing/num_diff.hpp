/// @file
/// Central finite differences and tolerant comparison, for checking hand-written backward
/// passes and Jacobians (STYLE R11). Usable on users' own layers.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "gmap/backend/backend.hpp"
#include "gmap/core/tolerance.hpp"

namespace gmap::testing {

/// The default central-difference step, eps^(1/3) of double (≈ 6.06e-6): truncation error grows
/// like h², rounding like eps/h, and this balances them.
inline double default_step() { return tol<double>::eps_13(); }

/// Gradient of a scalar function by central differences, perturbing `x` in place (each entry is
/// restored exactly after use, so `x` may be a Map onto a layer's parameter).
///
/// g(i, j) = (f(x + h·e_ij) − f(x − h·e_ij)) / 2h, with h scaled by max(1, |x_ij|).
/// @param[in]     f  callable returning the scalar loss as double; it reads `x` (directly or
///                   through the layer that owns it)
/// @param[in,out] x  rows×cols values to perturb (restored on return)
/// @param[in]     h  base step (default eps^(1/3))
/// @return rows×cols matrix of partial derivatives
template <class F, class Derived>
RowMatrix<double> central_diff_gradient(F&& f, Eigen::MatrixBase<Derived>& x,
                                        double h = default_step()) {
  using Scalar = typename Derived::Scalar;
  RowMatrix<double> g(x.rows(), x.cols());
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    for (Eigen::Index j = 0; j < x.cols(); ++j) {
      const Scalar saved = x(i, j);
      const double step = h * std::max(1.0, std::abs(double(saved)));
      x(i, j) = Scalar(double(saved) + step);
      const double fp = f();
      x(i, j) = Scalar(double(saved) - step);
      const double fm = f();
      x(i, j) = saved;
      g(i, j) = (fp - fm) / (2 * step);
    }
  return g;
}

/// Jacobian of a vector function y = f(x) by central differences: J(r, c) = ∂y_r / ∂x_c with
/// x and y flattened row-major.
/// @param[in] f   callable taking an Eigen::VectorXd of size x0.size(), returning Eigen::VectorXd
/// @param[in] x0  the point of linearization
/// @param[in] h   base step (default eps^(1/3)), scaled by max(1, |x_c|)
template <class F>
Eigen::MatrixXd central_diff(F&& f, const Eigen::VectorXd& x0, double h = default_step()) {
  Eigen::VectorXd x = x0;
  Eigen::MatrixXd J;
  for (Eigen::Index c = 0; c < x.size(); ++c) {
    const double step = h * std::max(1.0, std::abs(x0(c)));
    x(c) = x0(c) + step;
    const Eigen::VectorXd yp = f(x);
    x(c) = x0(c) - step;
    const Eigen::VectorXd ym = f(x);
    x(c) = x0(c);
    if (c == 0) J.resize(yp.size(), x.size());
    J.col(c) = (yp - ym) / (2 * step);
  }
  return J;
}

/// Outcome of allclose: whether |a − b| ≤ atol + rtol·|b| everywhere, the largest violation
/// and a readable description of the first few mismatches.
struct CloseResult {
  bool ok = true;
  double max_abs_diff = 0;
  std::string report;
  explicit operator bool() const { return ok; }
};

/// Elementwise |a − b| ≤ atol + rtol·|b| (llm.c / numpy convention: b is the reference).
/// Shape mismatches and NaNs fail. The report lists up to 5 mismatches and the maximum difference.
template <class DerivedA, class DerivedB>
CloseResult allclose(const Eigen::MatrixBase<DerivedA>& a, const Eigen::MatrixBase<DerivedB>& b,
                     double atol, double rtol) {
  CloseResult r;
  std::ostringstream os;
  if (a.rows() != b.rows() || a.cols() != b.cols()) {
    r.ok = false;
    os << "shape mismatch: " << a.rows() << "x" << a.cols() << " vs " << b.rows() << "x"
       << b.cols();
    r.report = os.str();
    return r;
  }
  int shown = 0;
  for (Eigen::Index i = 0; i < a.rows(); ++i)
    for (Eigen::Index j = 0; j < a.cols(); ++j) {
      const double x = double(a(i, j)), y = double(b(i, j));
      const double d = std::abs(x - y);
      const bool bad = !(d <= atol + rtol * std::abs(y));  // NaN fails
      if (std::isnan(d))
        r.max_abs_diff = d;
      else if (!std::isnan(r.max_abs_diff))
        r.max_abs_diff = std::max(r.max_abs_diff, d);
      if (bad) {
        r.ok = false;
        if (shown++ < 5) os << "  (" << i << "," << j << "): " << x << " vs " << y << "\n";
      }
    }
  if (!r.ok)
    os << "  max |a-b| = " << r.max_abs_diff << " (atol " << atol << ", rtol " << rtol << ")";
  r.report = os.str();
  return r;
}

}  // namespace gmap::testing
