// The interior-point iteration of the cold fast path (src/planner/interior_point.hpp) on its own, outside
// the planner's accept logic: against Ipopt (the independent reference: ddscara's Ipopt-only path, tight,
// without bound relaxation, so that both solve the same bounded NLP of eqs. (26)-(32)), its refusal when a
// limit row would be active at its result (and Ipopt then solves within the limit), and its refusal (not a
// wrong result) for non-finite input, bad bounds and an infeasible move.
#include "planner/interior_point.hpp"
#include "planner/default_problem.hpp"

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/planner/planner.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

using namespace ddscara;           // NOLINT: test file
using namespace ddscara::planner;  // NOLINT
namespace pd = ddscara::planner::detail;
namespace pt = ddscara::planner::testing;

namespace {
constexpr int kN = 50;
constexpr int kV = HermiteSimpson::kVarsPerPoint;

using pt::Move;
const Move kMove6{JointVec<>(2.277253848771251, 1.1912215174355358), JointVec<>(2.5498178774715297, 1.223896727347213),
                  0.5729829315610656};
const Move kMove12{JointVec<>(-0.1820323127449135, 0.38146797259554255),
                   JointVec<>(2.659534324785271, 1.8702422596201185), 0.30051045802083665};

// The bounds of PlanOptions' defaults (pt::default_bounds) and the S-curve start (pt::scurve_start: Table 5,
// α = β = 0.2, inverse-dynamics torques, not clipped: the iteration must push it into the bounds itself) come
// from tests/planner/default_problem.hpp.

PlanOptions ipopt_reference_options() {
  PlanOptions o;
  o.segments = kN;
  o.cold_newton = false;
  o.second_start = false;
  o.tol = 1e-11;
  o.constr_viol_tol = 1e-11;
  o.ipopt_num_options["bound_relax_factor"] = 0.0;
  return o;
}

struct IpRun {
  pd::NewtonOutcome out;
  double objective{std::numeric_limits<double>::quiet_NaN()};
};

IpRun interior_point(const ScaraModel& m, const Move& mv, const TranscriptionLimits& lim = {}, double tol = 1e-10,
                   int max_iter = 300) {
  HermiteSimpson tr(m, kN, mv.tm, PlanOptions{}.coulomb_width, lim);
  const pd::Bounds b = pt::default_bounds(m, tr, mv);
  pd::KktBuffers buf;
  pd::InteriorPointKkt ip;
  IpRun r;
  r.out = ip.solve(tr, b, buf, pt::scurve_start(m, tr, mv), max_iter, tol, tol);
  if (r.out.ok()) r.objective = tr.objective(r.out.z.data());
  return r;
}

double max_abs_diff(const std::vector<double>& a, const std::vector<double>& b) {
  double d = 0.0;
  for (std::size_t j = 0; j < a.size(); ++j) d = std::max(d, std::abs(a[j] - b[j]));
  return d;
}

class PlannerInteriorPoint : public ::testing::TestWithParam<int> {};

TEST_P(PlannerInteriorPoint, ConvergesToIpoptsSolution) {
  const ScaraModel m(paper_ddscara());
  const Move& mv = GetParam() == 6 ? kMove6 : kMove12;
  const IpRun r = interior_point(m, mv);
  ASSERT_TRUE(r.out.ok()) << pd::to_string(r.out.stop) << " after " << r.out.iterations << " iterations";
  const PlanResult ref = plan_ptp(m, mv.a, mv.b, mv.tm, ipopt_reference_options());
  ASSERT_TRUE(ref.ok() && ref.path == "ipopt") << ref.message;
  EXPECT_NEAR(r.objective, ref.objective, 1e-7 * std::abs(ref.objective));
  ASSERT_EQ(r.out.z.size(), ref.z.size());
  EXPECT_LE(max_abs_diff(r.out.z, ref.z), 1e-7);
  if (GetParam() == 12) {
    EXPECT_GT(r.out.active, 0);  // the joint-2 limit
  }
}

INSTANTIATE_TEST_SUITE_P(Moves, PlannerInteriorPoint, ::testing::Values(6, 12),
                         [](const ::testing::TestParamInfo<int>& tp) { return "move" + std::to_string(tp.param); });

TEST(PlannerInteriorPointBounds, StartOnAndBeyondTheBoundsIsPushedInside) {
  // Every free torque exactly on its upper bound (Σ = z_U / (x_u - z) would divide by zero without the
  // bound push), every free position beyond its box: the iteration still reaches the S-curve start's optimum.
  const ScaraModel m(paper_ddscara());
  const IpRun ref = interior_point(m, kMove6);
  ASSERT_TRUE(ref.out.ok()) << pd::to_string(ref.out.stop);
  HermiteSimpson tr(m, kN, kMove6.tm, PlanOptions{}.coulomb_width);
  const pd::Bounds b = pt::default_bounds(m, tr, kMove6);
  std::vector<double> z = pt::scurve_start(m, tr, kMove6);
  for (int p = 1; p + 1 < tr.num_points(); ++p)
    for (int i = 0; i < 2; ++i) {
      z[static_cast<std::size_t>(kV * p + 4 + i)] = b.x_u[static_cast<std::size_t>(kV * p + 4 + i)];
      if (p % 7 == 0) z[static_cast<std::size_t>(kV * p + i)] = b.x_u[static_cast<std::size_t>(kV * p + i)] + 1.0;
    }
  pd::KktBuffers buf;
  pd::InteriorPointKkt ip;
  const pd::NewtonOutcome o = ip.solve(tr, b, buf, z, 300, 1e-10, 1e-10);
  ASSERT_TRUE(o.ok()) << pd::to_string(o.stop) << " after " << o.iterations << " iterations";
  for (std::size_t j = 0; j < o.z.size(); ++j) {
    EXPECT_GE(o.z[j], b.x_l[j]) << j;
    EXPECT_LE(o.z[j], b.x_u[j]) << j;
  }
  EXPECT_NEAR(tr.objective(o.z.data()), ref.objective, 1e-7 * std::abs(ref.objective));
  EXPECT_LE(max_abs_diff(o.z, ref.out.z), 1e-7);
}

TEST(PlannerInteriorPointLimits, RefusesAnActiveCurrentRateRowAndIpoptSolvesWithinIt) {
  const ScaraModel m(paper_ddscara());
  const IpRun free = interior_point(m, kMove6);
  ASSERT_TRUE(free.out.ok()) << pd::to_string(free.out.stop);
  // The largest |di/dt| of the free optimum, by differences of knot/midpoint currents (independent of
  // the rate rows: the quadratic interpolant's endpoint slopes are bounded below by these chord slopes).
  const double h = kMove6.tm / kN;
  double worst = 0.0;
  for (int p = 0; p + 1 < 2 * kN + 1; ++p)
    for (int i = 0; i < 2; ++i) {
      const double d = free.out.z[static_cast<std::size_t>(kV * (p + 1) + 4 + i)] -
                       free.out.z[static_cast<std::size_t>(kV * p + 4 + i)];
      worst = std::max(worst, std::abs(d) / (0.5 * h) / m.torque_constant()(i));
    }
  ASSERT_GT(worst, 0.0);
  TranscriptionLimits lim;
  lim.max_current_rate = 0.5 * worst;
  const IpRun r = interior_point(m, kMove6, lim);
  EXPECT_EQ(r.out.stop, pd::NewtonStop::LimitRowActive) << pd::to_string(r.out.stop);
  EXPECT_TRUE(r.out.z.empty());  // no result handed out
  PlanOptions o = ipopt_reference_options();
  o.max_current_rate = lim.max_current_rate;
  const PlanResult ref = plan_ptp(m, kMove6.a, kMove6.b, kMove6.tm, o);
  ASSERT_TRUE(ref.ok()) << ref.message;
  EXPECT_LE(ref.max_limit_violation, 1e-6 * lim.max_current_rate);
  EXPECT_GT(ref.objective, free.objective * (1.0 + 1e-6));  // the limit costs loss: it is active
}

TEST(PlannerInteriorPointLimits, RefusesAnActiveRmsRowAndIpoptSolvesWithinIt) {
  const ScaraModel m0(paper_ddscara());
  const IpRun free = interior_point(m0, kMove6);
  ASSERT_TRUE(free.out.ok()) << pd::to_string(free.out.stop);
  // ∫ i_1² dt of the free optimum by Simpson's rule on the knot/midpoint currents.
  const double h = kMove6.tm / kN;
  double isq = 0.0;
  for (int k = 0; k < kN; ++k)
    for (int q = 0; q < 3; ++q) {
      const double i1 = free.out.z[static_cast<std::size_t>(kV * (2 * k + q) + 4)] / m0.torque_constant()(0);
      isq += h / 6.0 * (q == 1 ? 4.0 : 1.0) * i1 * i1;
    }
  const double rest = 0.1;
  RobotParams p = paper_ddscara();
  p.joints[0].continuous_current = std::sqrt(0.8 * isq / (kMove6.tm + rest));
  const ScaraModel m(p);
  TranscriptionLimits lim;
  lim.rms_rows = true;
  lim.rms_current = JointVec<>(p.joints[0].continuous_current, p.joints[1].continuous_current);
  lim.rms_rest = rest;
  const IpRun r = interior_point(m, kMove6, lim);
  EXPECT_EQ(r.out.stop, pd::NewtonStop::LimitRowActive) << pd::to_string(r.out.stop);
  PlanOptions o = ipopt_reference_options();
  o.rms_current_limit = true;
  o.duty_cycle_rest = rest;
  const PlanResult ref = plan_ptp(m, kMove6.a, kMove6.b, kMove6.tm, o);
  ASSERT_TRUE(ref.ok()) << ref.message;
  const double budget = p.joints[0].continuous_current * p.joints[0].continuous_current * (kMove6.tm + rest);
  EXPECT_LE(ref.max_limit_violation, 1e-6 * budget);
  EXPECT_GT(ref.objective, free.objective * (1.0 + 1e-6));
}

TEST(PlannerInteriorPointRefusal, NonFiniteStartIsRefused) {
  const ScaraModel m(paper_ddscara());
  HermiteSimpson tr(m, kN, kMove6.tm, PlanOptions{}.coulomb_width);
  const pd::Bounds b = pt::default_bounds(m, tr, kMove6);
  pd::KktBuffers buf;
  pd::InteriorPointKkt ip;
  // 1e300 is finite, but the dynamics overflow on it (θ̇² = inf, inf - inf = NaN in the defects).
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(), 1e300,
                           -1e300}) {
    std::vector<double> z = pt::scurve_start(m, tr, kMove6);
    z[static_cast<std::size_t>(kV * kN + 3)] = bad;  // θ̇2 at the middle knot: a free, unbounded variable
    const pd::NewtonOutcome o = ip.solve(tr, b, buf, z, 100, 1e-8, 1e-8);
    EXPECT_EQ(o.stop, pd::NewtonStop::NonFinite) << pd::to_string(o.stop);
    EXPECT_TRUE(o.z.empty());
  }
  // The same object solves the clean start afterwards (no state left from the refusals).
  const pd::NewtonOutcome o = ip.solve(tr, b, buf, pt::scurve_start(m, tr, kMove6), 300, 1e-8, 1e-8);
  EXPECT_TRUE(o.ok()) << pd::to_string(o.stop);
}

TEST(PlannerInteriorPointRefusal, NanOrCrossedBoundIsRefused) {
  const ScaraModel m(paper_ddscara());
  HermiteSimpson tr(m, kN, kMove6.tm, PlanOptions{}.coulomb_width);
  pd::KktBuffers buf;
  pd::InteriorPointKkt ip;
  const std::size_t j = static_cast<std::size_t>(kV * kN + 4);  // τ1 at the middle knot
  pd::Bounds nan_bound = pt::default_bounds(m, tr, kMove6);
  nan_bound.x_u[j] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(ip.solve(tr, nan_bound, buf, pt::scurve_start(m, tr, kMove6), 100, 1e-8, 1e-8).stop,
            pd::NewtonStop::BadInput);
  pd::Bounds crossed = pt::default_bounds(m, tr, kMove6);
  crossed.x_l[j] = 1.0;
  crossed.x_u[j] = -1.0;
  EXPECT_EQ(ip.solve(tr, crossed, buf, pt::scurve_start(m, tr, kMove6), 100, 1e-8, 1e-8).stop,
            pd::NewtonStop::BadInput);
  std::vector<double> short_z(10, 0.0);
  EXPECT_EQ(ip.solve(tr, pt::default_bounds(m, tr, kMove6), buf, short_z, 100, 1e-8, 1e-8).stop, pd::NewtonStop::BadInput);
}

TEST(PlannerInteriorPointRefusal, InfeasibleMoveIsRefused) {
  // Move 12 in a tenth of its time: the torque box of eq. (32) cannot make it (Ipopt agrees: no plan).
  const ScaraModel m(paper_ddscara());
  const Move fast{kMove12.a, kMove12.b, 0.1 * kMove12.tm};
  const IpRun r = interior_point(m, fast, {}, 1e-8, 100);
  EXPECT_FALSE(r.out.ok()) << "converged to J = " << r.objective;
  EXPECT_TRUE(r.out.z.empty());
  PlanOptions o = ipopt_reference_options();
  o.tol = 1e-8;
  o.constr_viol_tol = 1e-8;
  o.infeasible_precheck_factor = 0.0;
  const PlanResult ref = plan_ptp(m, fast.a, fast.b, fast.tm, o);
  EXPECT_FALSE(ref.ok()) << ref.message;
}

}  // namespace
