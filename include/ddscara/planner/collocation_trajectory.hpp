#pragma once
//! Not real-time: allocates (dynamic Eigen knot matrices, breakpoints()); offline (sample() itself does not allocate).
//! The interpolant of a Hermite-Simpson solution (Kelly 2017, Sec. 4.4): on each segment the
//! position is the cubic Hermite through (θ_k, θ̇_k), (θ_{k+1}, θ̇_{k+1}); the rate is the cubic
//! Hermite through (θ̇_k, θ̈_k), (θ̇_{k+1}, θ̈_{k+1}) and the acceleration its derivative (a quadratic).
//! At a feasible solution both cubics pass through the midpoint state x_m with slope f_m (the
//! interpolation and collocation constraints say exactly that), so this is Kelly's HS state
//! interpolant. The controls are the quadratic through τ_k, τ_m, τ_{k+1}.
//! Implements the core's PiecewiseSmoothTrajectory concept (breakpoints = interior knots).

#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <vector>

namespace ddscara::planner {

class CollocationTrajectory {
 public:
  using StateMatrix = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;    ///< rows (θ1, θ2, θ̇1, θ̇2)
  using ControlMatrix = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;  ///< rows (τ1, τ2)

  CollocationTrajectory() = default;
  //! tm [s]; knot states (N+1 rows), knot accelerations θ̈ (N+1 rows) [rad/s²], knot and midpoint
  //! torques (N+1 / N rows) [N·m]. Throws ConfigError on inconsistent sizes.
  CollocationTrajectory(double tm, StateMatrix x_knot, ControlMatrix a_knot, ControlMatrix u_knot,
                        ControlMatrix u_mid)
      : tm_(tm), x_(std::move(x_knot)), a_(std::move(a_knot)), u_(std::move(u_knot)), um_(std::move(u_mid)) {
    const auto n = u_mid_rows();
    if (!(tm > 0.0) || n < 1 || x_.rows() != n + 1 || a_.rows() != n + 1 || u_.rows() != n + 1)
      throw ConfigError("CollocationTrajectory: inconsistent sizes (need tm > 0, N >= 1 midpoints, N+1 knots)");
    h_ = tm_ / static_cast<double>(n);
  }

  double duration() const noexcept { return tm_; }  ///< tm [s].
  //! The data it was built from (what the constructor took), e.g. to serialize it.
  const StateMatrix& x_knot() const noexcept { return x_; }    ///< (N+1) x 4 [rad, rad/s]
  const ControlMatrix& a_knot() const noexcept { return a_; }  ///< (N+1) x 2 [rad/s²]
  const ControlMatrix& u_knot() const noexcept { return u_; }  ///< (N+1) x 2 [N·m]
  const ControlMatrix& u_mid() const noexcept { return um_; }  ///< N x 2 [N·m]
  int segments() const noexcept { return static_cast<int>(um_.rows()); }

  //! Link-side setpoint at t [s]; held at the end states outside [0, tm].
  TrajectorySample sample(double t) const noexcept {
    TrajectorySample s;
    if (x_.rows() == 0) return s;
    double tau = 0.0;
    const Eigen::Index k = locate(t, &tau);
    const double h = h_;
    // Cubic Hermite basis on [0, 1] and its derivatives (d/dt = (1/h) d/dτ).
    const double t2 = tau * tau, t3 = t2 * tau;
    const double h00 = 2 * t3 - 3 * t2 + 1, h10 = t3 - 2 * t2 + tau, h01 = -2 * t3 + 3 * t2, h11 = t3 - t2;
    const double d00 = (6 * t2 - 6 * tau) / h, d10 = 3 * t2 - 4 * tau + 1, d01 = (-6 * t2 + 6 * tau) / h,
                 d11 = 3 * t2 - 2 * tau;
    for (int i = 0; i < 2; ++i) {
      const double q0 = x_(k, i), q1 = x_(k + 1, i), v0 = x_(k, 2 + i), v1 = x_(k + 1, 2 + i);
      const double a0 = a_(k, i), a1 = a_(k + 1, i);
      s.q(i) = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1;
      s.v(i) = h00 * v0 + h10 * h * a0 + h01 * v1 + h11 * h * a1;
      s.a(i) = d00 * v0 + d10 * a0 + d01 * v1 + d11 * a1;
    }
    if (t < 0.0 || t > tm_) {  // held at the rest-to-rest end states
      s.v.setZero();
      s.a.setZero();
    }
    return s;
  }

  //! Planned motor torques [N·m] at t [s]: the quadratic through τ_k, τ_m, τ_{k+1}.
  JointVec<> torque(double t) const noexcept {
    if (u_.rows() == 0) return JointVec<>::Zero();
    double tau = 0.0;
    const Eigen::Index k = locate(t, &tau);
    // Lagrange basis at 0, 1/2, 1.
    const double l0 = 2 * (tau - 0.5) * (tau - 1.0), lm = -4 * tau * (tau - 1.0), l1 = 2 * tau * (tau - 0.5);
    return (l0 * u_.row(k) + lm * um_.row(k) + l1 * u_.row(k + 1)).transpose();
  }

  //! Continuity over [0, tm] and the holds outside it: the sampled (q, v, a) are continuous inside
  //! (C2: the jerk, the slope of the quadratic a, jumps at every knot); the holds have a = 0, so the whole is
  //! C2 only when the planned end accelerations are (numerically) zero, |θ̈| <= kRestAccelerationTolerance,
  //! and C1 otherwise (the seed's formulation leaves the boundary acceleration free, eqs. 26-33).
  Continuity continuity() const noexcept {
    if (a_.rows() == 0) return Continuity::C4;
    const bool rest = a_.row(0).cwiseAbs().maxCoeff() <= kRestAccelerationTolerance &&
                      a_.row(a_.rows() - 1).cwiseAbs().maxCoeff() <= kRestAccelerationTolerance;
    return rest ? Continuity::C2 : Continuity::C1;
  }
  //! End accelerations at most this large count as zero for continuity() [rad/s²].
  static constexpr double kRestAccelerationTolerance = 1e-9;

  //! Interior knot times [s].
  std::vector<double> breakpoints() const {
    std::vector<double> b;
    for (int k = 1; k < segments(); ++k) b.push_back(k * h_);
    return b;
  }

 private:
  Eigen::Index u_mid_rows() const noexcept { return um_.rows(); }
  Eigen::Index locate(double t, double* tau) const noexcept {
    const Eigen::Index n = um_.rows();
    const double tt = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, tm_);
    auto k = static_cast<Eigen::Index>(std::floor(tt / h_));
    k = std::clamp<Eigen::Index>(k, 0, n - 1);
    *tau = std::clamp((tt - static_cast<double>(k) * h_) / h_, 0.0, 1.0);
    return k;
  }
  double tm_{0.0}, h_{0.0};
  StateMatrix x_;
  ControlMatrix a_, u_, um_;
};

static_assert(PiecewiseSmoothTrajectory<CollocationTrajectory>);

}  // namespace ddscara::planner
