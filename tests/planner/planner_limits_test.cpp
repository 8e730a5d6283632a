// Limits beyond the seed's eqs. (30)-(32) (issue 13 item 3, issue 14 item 5): zero boundary currents,
// a current-rate limit, the RMS (i²t over a duty cycle) and peak-current limits. Each is checked at the
// solution on an independent evaluation (the interpolant, sampled densely), against the unconstrained
// optimum (the loss must rise when the limit is active, and an inactive limit leaves the plan
// bit-identical), with Ipopt's derivative checker on the new rows, and for the Newton-KKT fast path's
// refusal when a limit row is active.
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/planner/planner.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace ddscara;           // NOLINT: test file
using namespace ddscara::planner;  // NOLINT

namespace {
JointVec<> ik(const ScaraModel& m, double x, double y) { return inverse_kinematics(m, PlanarVec<>(x, y), 1).q; }

struct Table2 {
  ScaraModel model{paper_ddscara()};
  JointVec<> a{ik(model, 0.18, 0.10)}, b{ik(model, 0.275, 0.27)};
  double tm{0.4};
};

PlanOptions base(int n = 30) {
  PlanOptions o;
  o.segments = n;
  return o;
}

// Largest |di/dt| [A/s] of the plan's torque interpolant, by central differences at `per_seg`
// points strictly inside every segment (the quadratic is smooth there).
JointVec<> max_current_rate_of(const ScaraModel& m, const PlanResult& r, int per_seg = 16) {
  const CollocationTrajectory t = r.trajectory(m);
  const double h = r.tm / r.segments, d = 1e-7 * h;
  JointVec<> worst = JointVec<>::Zero();
  for (int k = 0; k < r.segments; ++k)
    for (int j = 0; j <= per_seg; ++j) {
      const double tt = (k + (0.001 + 0.998 * j / per_seg)) * h;
      const JointVec<> s = (t.torque(tt + d) - t.torque(tt - d)) / (2 * d);
      for (int i = 0; i < 2; ++i) worst(i) = std::max(worst(i), std::abs(s(i)) / m.torque_constant()(i));
    }
  return worst;
}

// ∫ i_i² dt [A²·s] of the interpolant's torque by a fine midpoint rule (independent of Simpson's sum).
JointVec<> current_sq_integral(const ScaraModel& m, const PlanResult& r) {
  const CollocationTrajectory t = r.trajectory(m);
  const int n = 4000;
  const double dt = r.tm / n;
  JointVec<> s = JointVec<>::Zero();
  for (int k = 0; k < n; ++k) {
    const JointVec<> i = t.torque((k + 0.5) * dt).cwiseProduct(m.inverse_torque_constant());
    s += dt * i.cwiseProduct(i);
  }
  return s;
}
}  // namespace

TEST(PlannerLimits, ZeroBoundaryCurrentHoldsAndCostsLoss) {
  const Table2 T;
  const PlanResult free = plan_ptp(T.model, T.a, T.b, T.tm, base());
  PlanOptions o = base();
  o.zero_boundary_current = true;
  const PlanResult r = plan_ptp(T.model, T.a, T.b, T.tm, o);
  ASSERT_TRUE(free.ok() && r.ok()) << r.message;
  EXPECT_EQ(r.points.u_knot.row(0).norm(), 0.0);
  EXPECT_EQ(r.points.u_knot.row(o.segments).norm(), 0.0);
  const CollocationTrajectory t = r.trajectory(T.model);
  EXPECT_EQ(t.torque(0.0).norm(), 0.0);
  EXPECT_LT(t.torque(T.tm).norm(), 1e-12);  // the quadratic evaluated at the last knot: round-off
  EXPECT_GT(r.objective, free.objective * (1 + 1e-4));
  EXPECT_LE(r.max_defect, 1e-9);
  EXPECT_TRUE(r.inertia_certified);
  EXPECT_LT(r.kkt_residual, 1e-6);
  // The fast path (fixed torques are fixed variables) and Ipopt alone reach the same optimum.
  PlanOptions ip = o;
  ip.cold_newton = false;
  ip.second_start = false;
  const PlanResult ri = plan_ptp(T.model, T.a, T.b, T.tm, ip);
  ASSERT_TRUE(ri.ok());
  EXPECT_EQ(ri.path, "ipopt");
  EXPECT_NEAR(r.objective, ri.objective, 1e-8 * ri.objective) << r.path;
}

TEST(PlannerLimits, CurrentRateLimitHoldsOnTheWholeInterpolant) {
  const Table2 T;
  PlanOptions o = base();
  o.zero_boundary_current = true;
  const PlanResult free = plan_ptp(T.model, T.a, T.b, T.tm, o);
  ASSERT_TRUE(free.ok());
  const JointVec<> rate_free = max_current_rate_of(T.model, free);
  const double limit = 0.6 * rate_free.maxCoeff();
  o.max_current_rate = limit;
  const PlanResult r = plan_ptp(T.model, T.a, T.b, T.tm, o);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_FALSE(r.newton_kkt) << "an active rate row must send the plan to Ipopt";
  const JointVec<> rate = max_current_rate_of(T.model, r);
  // Ipopt relaxes bounds by bound_relax_factor = 1e-8 relative: the row holds to that.
  EXPECT_LE(rate.maxCoeff(), limit * (1 + 1e-6)) << "limit " << limit;
  EXPECT_GE(rate.maxCoeff(), limit * (1 - 1e-3)) << "the limit is active";
  EXPECT_LE(r.max_limit_violation, 2e-8 * limit);
  EXPECT_GT(r.objective, free.objective * (1 + 1e-4));
  EXPECT_TRUE(r.inertia_certified) << r.message;
  EXPECT_LT(r.kkt_residual, 1e-6);
  EXPECT_EQ(r.points.u_knot.row(0).norm(), 0.0);
}

TEST(PlannerLimits, InactiveLimitsLeaveThePlanBitIdentical) {
  const Table2 T;
  const PlanResult free = plan_ptp(T.model, T.a, T.b, T.tm, base());
  ASSERT_TRUE(free.ok());
  ASSERT_EQ(free.path, "newton_cold");
  PlanOptions o = base();
  o.max_current_rate = 10.0 * max_current_rate_of(T.model, free).maxCoeff();
  o.rms_current_limit = true;  // Ic = 15 A: ∫ i² of this move is far below 15² tm
  o.peak_current_limit = true;  // Kt · peak = torque_limit on this preset
  const PlanResult r = plan_ptp(T.model, T.a, T.b, T.tm, o);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.path, "newton_cold") << "inactive limit rows keep the fast path";
  EXPECT_EQ(r.z, free.z);
  EXPECT_EQ(r.objective, free.objective);
  EXPECT_TRUE(r.inertia_certified);
  for (std::size_t i = r.lambda.size() - 2; i < r.lambda.size(); ++i) EXPECT_EQ(r.lambda[i], 0.0);
}

TEST(PlannerLimits, RmsLimitActiveHoldsWithEqualityAndCostsLoss) {
  // Shrink the shoulder motor's continuous current so the unconstrained optimum violates the limit.
  Table2 T;
  const PlanResult free = plan_ptp(T.model, T.a, T.b, T.tm, base());
  ASSERT_TRUE(free.ok());
  const double rest = 0.1;
  const JointVec<> isq_free = free.loss_per_axis.cwiseQuotient(T.model.resistance()) /
                              T.model.params().copper_loss_phase_factor;
  RobotParams p = paper_ddscara();
  p.joints[0].continuous_current = std::sqrt(0.8 * isq_free(0) / (T.tm + rest));
  const ScaraModel small(p);
  PlanOptions o = base();
  o.rms_current_limit = true;
  o.duty_cycle_rest = rest;
  const PlanResult r = plan_ptp(small, T.a, T.b, T.tm, o);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_FALSE(r.newton_kkt);
  const double budget = p.joints[0].continuous_current * p.joints[0].continuous_current * (T.tm + rest);
  const JointVec<> isq = r.loss_per_axis.cwiseQuotient(small.resistance()) / p.copper_loss_phase_factor;
  EXPECT_NEAR(isq(0), budget, 1e-7 * budget) << "active: holds with equality";
  EXPECT_LT(isq(1), p.joints[1].continuous_current * p.joints[1].continuous_current * (T.tm + rest));
  EXPECT_GT(r.objective, free.objective * (1 + 1e-4));
  // The interpolant's own ∫ i² (fine midpoint rule) agrees with the Simpson row to the transcription's
  // quadrature error (docs/planner.md: 2e-3 relative at N = 25).
  EXPECT_NEAR(current_sq_integral(small, r)(0), budget, 3e-3 * budget);
  EXPECT_TRUE(r.inertia_certified) << r.message;
  EXPECT_LT(r.kkt_residual, 1e-6);
}

TEST(PlannerLimits, PeakCurrentLimitBoundsEveryPoint) {
  Table2 T;
  const PlanResult free = plan_ptp(T.model, T.a, T.b, T.tm, base());
  ASSERT_TRUE(free.ok());
  const double peak_free = free.points.u_knot.col(0).cwiseAbs().maxCoeff() / T.model.torque_constant()(0);
  RobotParams p = paper_ddscara();
  p.joints[0].peak_current = 0.8 * peak_free;
  p.joints[0].continuous_current = 0.5 * p.joints[0].peak_current;  // the robot file requires peak >= continuous
  const ScaraModel small(p);
  PlanOptions o = base();
  o.peak_current_limit = true;
  const PlanResult r = plan_ptp(small, T.a, T.b, T.tm, o);
  ASSERT_TRUE(r.ok()) << r.message;
  const double cap = p.joints[0].peak_current * p.joints[0].torque_constant;
  EXPECT_LE(r.points.u_knot.col(0).cwiseAbs().maxCoeff(), cap * (1 + 1e-8));
  EXPECT_LE(r.points.u_mid.col(0).cwiseAbs().maxCoeff(), cap * (1 + 1e-8));
  EXPECT_GT(r.points.u_knot.col(0).cwiseAbs().maxCoeff(), 0.999 * cap);
  EXPECT_GT(r.objective, free.objective * (1 + 1e-4));
  // Without the option the robot's peak current is not a limit (eq. 32's torque_limit only).
  const PlanResult off = plan_ptp(small, T.a, T.b, T.tm, base());
  EXPECT_EQ(off.z, free.z);
}

TEST(PlannerLimits, IpoptDerivativeCheckerFindsNoErrorsWithTheNewRows) {
  const Table2 T;
  PlanOptions o = base(6);
  o.derivative_test = "second-order";
  o.max_iter = 0;
  o.zero_boundary_current = true;
  o.max_current_rate = 50.0;
  o.rms_current_limit = true;
  o.duty_cycle_rest = 0.2;
  o.coulomb_width = 0.5;
  Planner planner(T.model, o);
  CollocationPoints g;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  g.x_knot.resize(7, 4);
  g.u_knot.resize(7, 2);
  g.x_mid.resize(6, 4);
  g.u_mid.resize(6, 2);
  for (int k = 0; k < 7; ++k) {
    const double s = k / 6.0;
    g.x_knot.row(k) << T.a(0) + s * (T.b(0) - T.a(0)), T.a(1) + s * (T.b(1) - T.a(1)), 2 + U(rng), -1 + U(rng);
    g.u_knot.row(k) << 3 * U(rng), U(rng);
    if (k < 6) {
      g.x_mid.row(k) << T.a(0) + (s + 1 / 12.0) * (T.b(0) - T.a(0)), T.a(1) + (s + 1 / 12.0) * (T.b(1) - T.a(1)),
          2 + U(rng), -1 + U(rng);
      g.u_mid.row(k) << 3 * U(rng), U(rng);
    }
  }
  const PlanResult r = planner.solve(T.a, T.b, T.tm, g);
  EXPECT_EQ(r.derivative_check_errors, 0) << r.message;
  EXPECT_EQ(r.lambda.size(), static_cast<std::size_t>(8 * 6 + 4 * 6 + 2));
}

TEST(PlannerLimits, SequenceBoundsTheWholeCyclesRms) {
  // Square-task corners (docs/planner.md), shoulder continuous current cut so some moves are limited:
  // each move's ∫ i² <= Ic² (tm + rest), so the cycle's Σ ∫ i² <= Ic² Σ (tm + rest).
  // Ic of the shoulder: 0.9 x the largest per-move RMS of the unconstrained task.
  RobotParams p = paper_ddscara();
  const ScaraModel m0(p);
  const std::vector<JointVec<>> w = {ik(m0, 0.10, 0.05), ik(m0, 0.30, 0.05), ik(m0, 0.30, 0.25),
                                     ik(m0, 0.10, 0.25), ik(m0, 0.10, 0.05)};
  const double tm = 0.4, rest = 0.1;
  const SequencePlan s0 = plan_sequence(m0, w, tm, rest, base(20));
  ASSERT_TRUE(s0.ok());
  double worst = 0.0;
  for (const PlanResult& r : s0.moves)
    worst = std::max(worst, r.loss_per_axis(0) / m0.resistance()(0) / p.copper_loss_phase_factor);
  p.joints[0].continuous_current = std::sqrt(0.9 * worst / (tm + rest));
  const ScaraModel m(p);
  PlanOptions o = base(20);
  o.rms_current_limit = true;
  o.duty_cycle_rest = 5.0;  // ignored: plan_sequence uses its own rest
  const SequencePlan s = plan_sequence(m, w, tm, rest, o);
  ASSERT_TRUE(s.ok());
  JointVec<> total = JointVec<>::Zero();
  int active = 0;
  for (const PlanResult& r : s.moves) {
    const JointVec<> isq = r.loss_per_axis.cwiseQuotient(m.resistance()) / p.copper_loss_phase_factor;
    for (int i = 0; i < 2; ++i) {
      const double budget = std::pow(p.joints[static_cast<std::size_t>(i)].continuous_current, 2) * (tm + rest);
      EXPECT_LE(isq(i), budget * (1 + 1e-7));
      active += isq(i) > budget * (1 - 1e-6) ? 1 : 0;
    }
    total += isq;
  }
  EXPECT_GT(active, 0) << "the test must exercise an active limit";
  const double cycle = 4 * (tm + rest);
  EXPECT_LE(std::sqrt(total(0) / cycle), p.joints[0].continuous_current * (1 + 1e-7));
  EXPECT_LE(std::sqrt(total(1) / cycle), p.joints[1].continuous_current * (1 + 1e-7));
}

TEST(PlannerLimits, BadLimitOptionsNameFieldValueAndLimit) {
  const Table2 T;
  auto message = [&](PlanOptions o) {
    try {
      Planner p(T.model, o);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  PlanOptions o;
  o.max_current_rate = -5.0;
  EXPECT_EQ(message(o), "planner: max_current_rate = -5 is invalid: must be >= 0 A/s (0 or inf: off)");
  o.max_current_rate = std::nan("");
  EXPECT_NE(message(o).find("max_current_rate = nan is invalid"), std::string::npos) << message(o);
  o = PlanOptions{};
  o.duty_cycle_rest = 4000.0;
  EXPECT_EQ(message(o), "planner: duty_cycle_rest = 4000 is invalid: must be in [0, 3600] s");
  o.duty_cycle_rest = -0.1;
  EXPECT_EQ(message(o), "planner: duty_cycle_rest = -0.1 is invalid: must be in [0, 3600] s");
  o = PlanOptions{};
  o.max_current_rate = std::numeric_limits<double>::infinity();  // off
  EXPECT_EQ(message(o), "");
}
