// The planner end to end: Ipopt's derivative checker, optimality sanity (below the S-curve,
// constraints met, convergence in N), warm start, infeasibility, bad input, sequences.
#include <ddscara/core/copper_loss.hpp>
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/planner/planner.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <thread>
#include <vector>

using namespace ddscara;           // NOLINT: test file
using namespace ddscara::planner;  // NOLINT

namespace {
JointVec<> ik(const ScaraModel& m, double x, double y) { return inverse_kinematics(m, PlanarVec<>(x, y), 1).q; }
PlanOptions with_segments(int n) {
  PlanOptions o;
  o.segments = n;
  return o;
}
}  // namespace

TEST(PlannerStatus, NamesAreStable) {
  EXPECT_EQ(to_string(PlanStatus::Solved), "solved");
  EXPECT_EQ(to_string(PlanStatus::Infeasible), "infeasible");
  EXPECT_EQ(to_string(PlanStatus::MaxIterations), "max_iterations");
  EXPECT_EQ(to_string(PlanStatus::NumericalFailure), "numerical_failure");
  EXPECT_TRUE(succeeded(PlanStatus::SolvedAcceptable));
  EXPECT_FALSE(succeeded(PlanStatus::Infeasible));
}

TEST(Planner, IpoptDerivativeCheckerFindsNoErrors) {
  // Second-order check at a random (non-trivial) starting point: all rates away from zero, so the
  // Coulomb tanh, Coriolis and friction terms are all exercised. max_iter = 0: check only.
  for (int robot = 0; robot < 2; ++robot) {
    const ScaraModel m(robot == 0 ? paper_ddscara() : paper_reducer(100.0));
    PlanOptions o = with_segments(6);
    o.derivative_test = "second-order";
    o.max_iter = 0;
    // Same smoothing in link terms for both arms (N / width = 2 s/rad): Ipopt's checker uses forward
    // differences, whose truncation error ~ δ/2 · Fc (N/width)³ at θ̇ = 0 (the fixed boundary rates)
    // would otherwise swamp the comparison for N = 100, not the derivatives.
    o.coulomb_width = 0.5 * m.ratio()(0);
    Planner p(m, o);
    CollocationPoints g;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> U(-1.0, 1.0);
    const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
    g.x_knot.resize(7, 4);
    g.u_knot.resize(7, 2);
    g.x_mid.resize(6, 4);
    g.u_mid.resize(6, 2);
    for (int k = 0; k < 7; ++k) {
      const double s = k / 6.0;
      g.x_knot.row(k) << a(0) + s * (b(0) - a(0)), a(1) + s * (b(1) - a(1)), 2 + U(rng), -1 + U(rng);
      g.u_knot.row(k) << 3 * U(rng), U(rng);
      if (k < 6) {
        g.x_mid.row(k) << a(0) + (s + 1 / 12.0) * (b(0) - a(0)), a(1) + (s + 1 / 12.0) * (b(1) - a(1)), 2 + U(rng),
            -1 + U(rng);
        g.u_mid.row(k) << 3 * U(rng), U(rng);
      }
    }
    const PlanResult r = p.solve(a, b, 0.4, g);
    EXPECT_EQ(r.derivative_check_errors, 0) << "robot " << robot << ": " << r.message;
    EXPECT_EQ(r.status, PlanStatus::MaxIterations);
  }
}

TEST(Planner, Table2TaskBeatsTheScurveAndMeetsTheConstraints) {
  for (int robot = 0; robot < 2; ++robot) {
    const ScaraModel m(robot == 0 ? paper_ddscara() : paper_reducer(100.0));
    const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
    const PlanOptions o = with_segments(40);
    const PlanResult r = plan_ptp(m, a, b, 0.4, o);
    ASSERT_EQ(r.status, PlanStatus::Solved) << r.message;
    EXPECT_GT(r.iterations, 0);
    EXPECT_GT(r.solve_time, 0.0);
    EXPECT_LT(r.max_defect, 1e-8);
    EXPECT_LE(r.max_bound_violation, 1e-9);
    EXPECT_NEAR(r.objective, r.loss_per_axis.sum(), 1e-15);
    // Rest to rest (eq. 30), torque limits (eq. 32).
    EXPECT_NEAR(r.points.x_knot(0, 0), a(0), 1e-12);
    EXPECT_NEAR(r.points.x_knot(40, 1), b(1), 1e-12);
    EXPECT_NEAR(r.points.x_knot(40, 2), 0.0, 1e-12);
    EXPECT_LE(r.points.u_knot.cwiseAbs().col(0).maxCoeff(), m.torque_limit()(0) + 1e-9);
    // Below the S-curve of the same move (α = β = 0.2, Table 5), same loss model.
    CopperLossOptions co;
    co.coulomb_width = o.coulomb_width;
    const double scurve = copper_loss(m, ScurveTrajectory(a, b, 0.4, 0.2, 0.2), co).total;
    EXPECT_LT(r.objective, 0.95 * scurve) << "robot " << robot;
  }
}

TEST(Planner, ObjectiveConvergesAsSegmentsGrow) {
  // With a Coulomb width that the grid resolves (1 rad/s) the objective converges fast and
  // monotonically (measured differences 1.4e-5, 2.9e-6). With the default 0.1 rad/s the tanh
  // transitions at the rest-to-rest ends are sharper than h until N ~ 100 (see docs/planner.md).
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  double J[3];
  int idx = 0;
  for (int N : {20, 40, 80}) {
    PlanOptions o = with_segments(N);
    o.coulomb_width = 1.0;
    const PlanResult r = plan_ptp(m, a, b, 0.4, o);
    ASSERT_TRUE(r.ok()) << r.message;
    J[idx++] = r.objective;
  }
  const double d1 = std::abs(J[1] - J[0]), d2 = std::abs(J[2] - J[1]);
  EXPECT_LT(d2, 0.5 * d1) << J[0] << " " << J[1] << " " << J[2];
  EXPECT_LT(d2 / J[2], 1e-5);
}

TEST(Planner, WarmStartReachesTheColdOptimumInFewerIterations) {
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27), b2 = ik(m, 0.278, 0.266);
  PlanOptions ipopt_cold = with_segments(30);
  ipopt_cold.cold_newton = false;  // the cold reference is Ipopt's
  Planner p(m, ipopt_cold);
  const PlanResult first = p.solve(a, b, 0.4);
  ASSERT_TRUE(first.ok());
  const PlanResult warm = p.solve_warm(a, b2, 0.4, first);
  const PlanResult cold = p.solve(a, b2, 0.4);
  ASSERT_TRUE(warm.ok()) << warm.message;
  ASSERT_TRUE(cold.ok()) << cold.message;
  EXPECT_NEAR(warm.objective, cold.objective, 1e-9 * cold.objective);
  EXPECT_LT(warm.iterations, cold.iterations);
  EXPECT_TRUE(warm.newton_kkt);  // no active bound on this task: the Newton-KKT path is taken
  EXPECT_FALSE(cold.newton_kkt);
  EXPECT_LT(warm.max_defect, 1e-8);
  // The Ipopt warm start (Newton path off) reaches the same optimum.
  PlanOptions no_newton = ipopt_cold;
  no_newton.warm_newton = false;
  Planner p2(m, no_newton);
  const PlanResult warm_ipopt = p2.solve_warm(a, b2, 0.4, first);
  ASSERT_TRUE(warm_ipopt.ok()) << warm_ipopt.message;
  EXPECT_FALSE(warm_ipopt.newton_kkt);
  EXPECT_NEAR(warm_ipopt.objective, cold.objective, 1e-9 * cold.objective);
  // plan_ptp with warm_start gives the same.
  const PlanResult warm2 = plan_ptp(m, a, b2, 0.4, with_segments(30), &first);
  EXPECT_NEAR(warm2.objective, cold.objective, 1e-9 * cold.objective);
  // A warm start of the wrong size is a configuration error.
  EXPECT_THROW(plan_ptp(m, a, b2, 0.4, with_segments(20), &first), ConfigError);
}

TEST(Planner, ColdNewtonPathAgreesWithIpopt) {
  // The certified Newton-KKT cold path (default) and Ipopt from eq. (33) reach the same optimum; on
  // the DDSCARA Table-2 task the Newton path is taken (measured: 6 steps).
  for (int robot = 0; robot < 2; ++robot) {
    const ScaraModel m(robot == 0 ? paper_ddscara() : paper_reducer(100.0));
    const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
    for (int N : {25, 50}) {
      PlanOptions on = with_segments(N), off = with_segments(N);
      off.cold_newton = false;
      const PlanResult rn = plan_ptp(m, a, b, 0.4, on), ri = plan_ptp(m, a, b, 0.4, off);
      ASSERT_TRUE(rn.ok()) << rn.message;
      ASSERT_TRUE(ri.ok()) << ri.message;
      EXPECT_FALSE(ri.newton_kkt);
      if (robot == 0) {
        EXPECT_TRUE(rn.newton_kkt) << rn.message;
      }
      EXPECT_NEAR(rn.objective, ri.objective, 1e-9 * ri.objective) << "robot " << robot << " N " << N;
      EXPECT_LT(rn.max_defect, 1e-8);
    }
  }
}

TEST(Planner, WarmStartWithAnActiveTorqueLimitFallsBackToIpopt) {
  // At 1.5x the estimated minimum time the shoulder torque limit is active (measured |τ1| = 60 N·m):
  // the warm Newton-KKT path must refuse (it has no inequality handling) and Ipopt must agree with cold.
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27), b2 = ik(m, 0.277, 0.268);
  const double tm = 1.5 * estimate_min_motion_time(m, a, b);
  PlanOptions o = with_segments(30);
  o.infeasible_precheck_factor = 0.0;
  Planner p(m, o);
  const PlanResult first = p.solve(a, b, tm);
  ASSERT_TRUE(first.ok()) << first.message;
  ASSERT_NEAR(first.points.u_knot.col(0).cwiseAbs().maxCoeff(), m.torque_limit()(0), 1e-6);
  const PlanResult warm = p.solve_warm(a, b2, tm, first);
  const PlanResult cold = p.solve(a, b2, tm);
  ASSERT_TRUE(warm.ok()) << warm.message;
  ASSERT_TRUE(cold.ok()) << cold.message;
  EXPECT_FALSE(warm.newton_kkt);
  EXPECT_NEAR(warm.objective, cold.objective, 1e-7 * cold.objective);
}

TEST(Planner, ActiveTorqueLimitIsHandledOnTheNewtonPathByAnActiveSet) {
  // Issue 14 item 1: with the shoulder torque limit active (tm = 1.5x the estimate) the cold Newton-KKT
  // path pins the bounds its KKT point violates and releases those whose multiplier has the wrong sign
  // (active set); the result must be the optimum Ipopt finds from eq. (33), with the same certificate
  // (KKT residual with the bound multipliers, inertia with the active bounds removed).
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  for (const double f : {1.4, 1.5}) {
    const double tm = f * estimate_min_motion_time(m, a, b);
    PlanOptions o = with_segments(30);
    o.infeasible_precheck_factor = 0.0;
    PlanOptions oi = o;
    oi.cold_newton = false;
    oi.second_start = false;
    const PlanResult rn = plan_ptp(m, a, b, tm, o), ri = plan_ptp(m, a, b, tm, oi);
    ASSERT_TRUE(ri.ok()) << ri.message;
    ASSERT_TRUE(rn.ok()) << rn.message;
    EXPECT_EQ(rn.path, "newton_active_set") << rn.message;
    EXPECT_TRUE(rn.newton_kkt);
    EXPECT_TRUE(rn.inertia_certified);
    EXPECT_LT(rn.kkt_residual, 1e-6);
    EXPECT_LT(rn.max_defect, 1e-9);
    EXPECT_LE(rn.max_bound_violation, 0.0);
    // Same optimum; Ipopt's point meets the constraints to constr_viol_tol only (λ·g ~ 1e-8 relative here).
    EXPECT_NEAR(rn.objective, ri.objective, 1e-7 * ri.objective) << f;
    // Active bounds carry positive multipliers, and they sit on the torque limit.
    int active = 0;
    for (std::size_t j = 0; j < rn.z.size(); ++j) {
      EXPECT_GE(rn.z_lower[j], 0.0);
      EXPECT_GE(rn.z_upper[j], 0.0);
      if (rn.z_lower[j] > 1e-6 || rn.z_upper[j] > 1e-6) {
        ++active;
        EXPECT_EQ(j % 6, 4u) << j;  // τ1
        EXPECT_NEAR(std::abs(rn.z[j]), m.torque_limit()(0), 1e-12) << j;
      }
    }
    EXPECT_GT(active, 0);
  }
}

TEST(Planner, DampedNewtonAndActiveSetSolveMovesThatWentToIpopt) {
  // Three random moves (seed 14 of random_moves_bench.py, N = 50, tol 1e-9) that the plain cold
  // Newton-KKT path refused (full steps diverged from both starts; a bound active at the KKT point):
  // now solved by the damped Newton and by the active-set iteration, certified, and never above the
  // objective Ipopt finds from eq. (33) (move 8: a lower local optimum than Ipopt's and CasADi's).
  struct Case {
    JointVec<> a, b;
    double tm;
    const char* path;
  };
  const Case cases[] = {
      {JointVec<>(2.277253848771251, 1.1912215174355358), JointVec<>(2.5498178774715297, 1.223896727347213),
       0.5729829315610656, "newton_damped"},
      {JointVec<>(-1.6485056768756998, -1.4892694597297835), JointVec<>(-1.7693560177420553, 1.5026554135350572),
       0.4825138794229123, "newton_active_set"},
      {JointVec<>(1.5191680547507018, 1.3822944471683218), JointVec<>(-1.5260150555961522, 2.113370295644927),
       0.36308189118229606, "newton_active_set"},
      // Seed 15, move 1: the damped Newton ends 0.35 % above Ipopt from eq. (33) (another local minimum);
      // the damped path's second start (Ipopt from eq. 33) must win.
      {JointVec<>(-1.8892997065841952, 1.0309358256115564), JointVec<>(-0.8259056802253346, -0.20258713092391822),
       0.5915782605865614, "ipopt"},
  };
  const ScaraModel m(paper_ddscara());
  PlanOptions o = with_segments(50);
  o.tol = o.constr_viol_tol = 1e-9;
  o.cold_interior_point = false;  // it runs before the damped Newton (it takes moves 1 and 4 then: below)
  PlanOptions oi = o;
  oi.cold_newton = false;
  oi.second_start = false;
  PlanOptions op = o;
  op.cold_interior_point = true;
  for (const Case& c : cases) {
    const PlanResult rn = plan_ptp(m, c.a, c.b, c.tm, o), ri = plan_ptp(m, c.a, c.b, c.tm, oi);
    ASSERT_TRUE(rn.ok()) << rn.message;
    ASSERT_TRUE(ri.ok()) << ri.message;
    EXPECT_EQ(rn.path, c.path) << rn.message;
    EXPECT_TRUE(rn.inertia_certified) << rn.path;
    EXPECT_LT(rn.kkt_residual, 1e-6) << rn.path;
    EXPECT_LT(rn.max_defect, 1e-8) << rn.path;
    EXPECT_LE(rn.max_bound_violation, 0.0) << rn.path;
    EXPECT_LE(rn.objective, ri.objective * (1.0 + 1e-8)) << rn.path;
    // With the interior-point path (the default): certified and never above Ipopt's objective either.
    const PlanResult rp = plan_ptp(m, c.a, c.b, c.tm, op);
    ASSERT_TRUE(rp.ok()) << rp.message;
    EXPECT_TRUE(rp.inertia_certified) << rp.path;
    EXPECT_LT(rp.kkt_residual, 1e-6) << rp.path;
    EXPECT_LE(rp.objective, ri.objective * (1.0 + 1e-8)) << rp.path << ": " << rp.message;
  }
}

TEST(Planner, TooShortMotionTimeIsInfeasibleFastWithAnEstimate) {
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  const double est = estimate_min_motion_time(m, a, b);
  ASSERT_GT(est, 0.0);
  ASSERT_LT(est, 0.4);  // the Table-2 task is feasible
  const PlanResult r = plan_ptp(m, a, b, 0.3 * est, with_segments(30));
  EXPECT_EQ(r.status, PlanStatus::Infeasible);
  EXPECT_EQ(r.iterations, 0);  // pre-check: Ipopt not run
  EXPECT_NEAR(r.estimated_min_tm, est, 1e-12);
  EXPECT_NE(r.message.find("estimated shortest"), std::string::npos);
  // Without the pre-check Ipopt itself must say infeasible (never a silent half-answer).
  PlanOptions o = with_segments(20);
  o.infeasible_precheck_factor = 0.0;
  o.max_iter = 500;
  const PlanResult r2 = plan_ptp(m, a, b, 0.3 * est, o);
  EXPECT_FALSE(r2.ok()) << to_string(r2.status);
  EXPECT_GT(r2.max_defect, 1e-6);
}

TEST(Planner, EstimateIsBelowAFeasibleTimeAndAboveAnInfeasibleOne) {
  // The estimate brackets the true minimum on the Table-2 task: at 1.5x the estimate the move is
  // feasible; at 0.7x the estimate Ipopt finds no feasible trajectory.
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  const double est = estimate_min_motion_time(m, a, b);
  PlanOptions o = with_segments(20);
  o.infeasible_precheck_factor = 0.0;
  EXPECT_TRUE(plan_ptp(m, a, b, 1.5 * est, o).ok());
  EXPECT_FALSE(plan_ptp(m, a, b, 0.7 * est, o).ok());
}

TEST(Planner, BadInputIsAConfigError) {
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  EXPECT_THROW(plan_ptp(m, a, b, 0.0, with_segments(20)), ConfigError);
  EXPECT_THROW(plan_ptp(m, a, b, -0.1, with_segments(20)), ConfigError);
  EXPECT_THROW(plan_ptp(m, a, b, std::nan(""), with_segments(20)), ConfigError);
  EXPECT_THROW(plan_ptp(m, JointVec<>(std::nan(""), 0.0), b, 0.4, with_segments(20)), ConfigError);
  EXPECT_THROW(plan_ptp(m, a, b, 0.4, with_segments(1)), ConfigError);
  EXPECT_THROW(plan_ptp(m, a, JointVec<>(0.0, 3.0), 0.4, with_segments(20)), ConfigError);  // > 150° elbow limit
  PlanOptions o = with_segments(20);
  o.linear_solver = "ma97";
  EXPECT_THROW(plan_ptp(m, a, b, 0.4, o), ConfigError);
  o = with_segments(20);
  o.coulomb_width = 0.0;
  EXPECT_THROW(plan_ptp(m, a, b, 0.4, o), ConfigError);
  try {
    plan_ptp_xy(m, PlanarVec<>(0.18, 0.10), PlanarVec<>(0.5, 0.0), 0.4);
    ADD_FAILURE() << "unreachable point accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("p_end"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("unreachable"), std::string::npos) << e.what();
  }
  // An unavailable linear solver is reported as a status, not a crash (when Ipopt runs: the Newton
  // cold path is switched off here).
  o = with_segments(20);
  o.cold_newton = false;
  o.linear_solver = "ma27";
  EXPECT_THROW(
      {
        const PlanResult r = plan_ptp(m, a, b, 0.4, o);
        if (r.status == PlanStatus::InvalidOption) throw ConfigError("reported");
      },
      ConfigError);
}

TEST(Planner, CartesianEntryPointMatchesJointSpace) {
  const ScaraModel m(paper_ddscara());
  const PlanResult r1 = plan_ptp_xy(m, PlanarVec<>(0.18, 0.10), PlanarVec<>(0.275, 0.27), 0.4, 1, with_segments(20));
  const PlanResult r2 = plan_ptp(m, ik(m, 0.18, 0.10), ik(m, 0.275, 0.27), 0.4, with_segments(20));
  EXPECT_NEAR(r1.objective, r2.objective, 1e-12);
}

TEST(Planner, SquareTaskSequenceBeatsTheScurve) {
  // Square task of Fig. 15 (corners documented in docs/planner.md): A (0.10, 0.05) -> B (0.30, 0.05)
  // -> C (0.30, 0.25) -> D (0.10, 0.25) -> A, 100 ms rests.
  const ScaraModel m(paper_ddscara());
  const std::vector<JointVec<>> w{ik(m, 0.10, 0.05), ik(m, 0.30, 0.05), ik(m, 0.30, 0.25), ik(m, 0.10, 0.25),
                                  ik(m, 0.10, 0.05)};
  const SequencePlan s = plan_sequence(m, w, 0.4, 0.1, with_segments(20));
  ASSERT_TRUE(s.ok()) << to_string(s.status);
  ASSERT_EQ(s.moves.size(), 4u);
  EXPECT_NEAR(s.trajectory.duration(), 4 * 0.5, 1e-12);
  EXPECT_NEAR(s.scurve.duration(), 4 * 0.5, 1e-12);
  EXPECT_LT(s.loss_per_axis.sum(), s.scurve_loss_per_axis.sum());
  for (std::size_t k = 0; k < 4; ++k) EXPECT_LT(s.moves[k].objective, s.scurve_loss_per_move[k].sum());
  // The sequence holds each corner during its rest.
  const TrajectorySample hold = s.trajectory.sample(0.45);
  EXPECT_NEAR(hold.q(0), w[1](0), 1e-9);
  EXPECT_EQ(hold.v.norm(), 0.0);
  // And the independent evaluator sees the planned loss on the whole sequence (rests cost nothing).
  CopperLossOptions co;
  co.coulomb_width = 0.1;
  EXPECT_NEAR(copper_loss(m, s.trajectory, co).total, s.loss_per_axis.sum(), 5e-3 * s.loss_per_axis.sum());
  EXPECT_THROW(plan_sequence(m, {w[0]}, 0.4), ConfigError);
}

namespace {
// Random reachable rest-to-rest moves inside the joint limits (seeded), tm in [0.3, 0.6] s.
struct Move {
  JointVec<> a, b;
  double tm;
};
std::vector<Move> random_moves(const ScaraModel& m, int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<Move> out;
  const auto& j = m.params().joints;
  std::uniform_real_distribution<double> q0(0.8 * j[0].position_min, 0.8 * j[0].position_max),
      q1(0.8 * j[1].position_min, 0.8 * j[1].position_max), T(0.3, 0.6);
  for (int k = 0; k < count; ++k) out.push_back({JointVec<>(q0(rng), q1(rng)), JointVec<>(q0(rng), q1(rng)), T(rng)});
  return out;
}
}  // namespace

class PlannerThreads : public ::testing::TestWithParam<const char*> {};

TEST_P(PlannerThreads, ConcurrentPlansEqualSerialPlans) {
  // Debian's sequential MUMPS keeps global state: before the process-wide lock two solves in two
  // threads crashed. Four threads, each planning its own moves on both presets (the DDSCARA moves
  // take the Newton-KKT path with its inertia certificate, the reducer moves Ipopt), plus
  // plan_sequence; every result must equal the serial one. With "mumps" every Ipopt solve takes the
  // lock; with "band" (the default) none does.
  // Without the lock, sequential MUMPS' fake MPI layer also ends the process from a second thread with
  // exit status 0 ("MPI_PACK_SIZE should not be called", a Fortran STOP), which ctest would count as a
  // pass: make any exit while this test runs a failure.
  static bool running = false;
  running = true;
  std::atexit([] {
    if (running) std::_Exit(3);
  });
  const ScaraModel dds(paper_ddscara()), red(paper_reducer(100.0));
  const std::vector<Move> moves = random_moves(dds, 24, 11);
  PlanOptions o = with_segments(20);
  o.linear_solver = GetParam();
  auto plan_one = [&](std::size_t k) {
    const ScaraModel& m = k % 2 == 0 ? dds : red;
    return plan_ptp(m, moves[k].a, moves[k].b, moves[k].tm, o);
  };
  std::vector<PlanResult> serial;
  for (std::size_t k = 0; k < moves.size(); ++k) serial.push_back(plan_one(k));
  const std::vector<JointVec<>> w{moves[0].a, moves[0].b, moves[1].b};
  const SequencePlan seq_serial = plan_sequence(dds, w, 0.4, 0.1, o);
  std::vector<PlanResult> parallel(moves.size());
  std::vector<SequencePlan> seqs(4);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (std::size_t k = t; k < moves.size(); k += 4) parallel[k] = plan_one(k);
      seqs[t] = plan_sequence(dds, w, 0.4, 0.1, o);
    });
  }
  for (auto& th : threads) th.join();
  int newton = 0, ipopt = 0;
  for (std::size_t k = 0; k < moves.size(); ++k) {
    EXPECT_EQ(parallel[k].status, serial[k].status) << k;
    EXPECT_EQ(parallel[k].iterations, serial[k].iterations) << k;
    EXPECT_EQ(parallel[k].objective, serial[k].objective) << k;
    EXPECT_EQ(parallel[k].z, serial[k].z) << k;
    (serial[k].newton_kkt ? newton : ipopt) += 1;
  }
  EXPECT_GT(newton, 0);  // both paths exercised
  EXPECT_GT(ipopt, 0);
  for (const SequencePlan& s : seqs) {
    ASSERT_EQ(s.moves.size(), seq_serial.moves.size());
    for (std::size_t k = 0; k < s.moves.size(); ++k) EXPECT_EQ(s.moves[k].z, seq_serial.moves[k].z);
  }
  running = false;
}
INSTANTIATE_TEST_SUITE_P(LinearSolvers, PlannerThreads, ::testing::Values("band", "mumps"));

TEST(Planner, LinearSolverIsCheckedCaseInsensitively) {
  // Ipopt reads option values case-insensitively: "MA97" selected ma97, which aborts the process.
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  for (const char* name : {"MA97", "ma97", "Ma97", "ma27", "PARDISO", "nonsense"}) {
    PlanOptions o = with_segments(10);
    o.cold_newton = false;
    o.linear_solver = name;
    try {
      plan_ptp(m, a, b, 0.4, o);
      ADD_FAILURE() << name << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("linear_solver = \"" + std::string(name) + "\""), std::string::npos)
          << e.what();
    }
    PlanOptions o2 = with_segments(10);
    o2.ipopt_string_options["linear_solver"] = name;
    EXPECT_THROW(Planner(m, o2), ConfigError) << name;
  }
  PlanOptions ok = with_segments(10);
  ok.linear_solver = "MUMPS";
  EXPECT_TRUE(plan_ptp(m, a, b, 0.4, ok).ok());
}

TEST(Planner, InvalidIpoptOptionsAreConfigErrorsNamingTheOption) {
  const ScaraModel m(paper_ddscara());
  auto message = [&](const PlanOptions& o) {
    try {
      Planner p(m, o);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  PlanOptions o;
  o.tol = std::nan("");
  EXPECT_NE(message(o).find("tol = nan"), std::string::npos) << message(o);
  o = PlanOptions{};
  o.ipopt_num_options["tol"] = std::nan("");
  EXPECT_NE(message(o).find("ipopt_num_options[tol]"), std::string::npos) << message(o);
  o = PlanOptions{};
  o.ipopt_num_options["bound_push"] = -1.0;  // out of Ipopt's range (> 0)
  EXPECT_NE(message(o).find("ipopt_num_options[bound_push]"), std::string::npos) << message(o);
  o = PlanOptions{};
  o.ipopt_int_options["no_such_option"] = 3;
  EXPECT_NE(message(o).find("ipopt_int_options[no_such_option]"), std::string::npos) << message(o);
  o = PlanOptions{};
  o.ipopt_string_options["mu_strategy"] = "sideways";
  EXPECT_NE(message(o).find("ipopt_string_options[mu_strategy]"), std::string::npos) << message(o);
  o = PlanOptions{};
  o.ipopt_string_options["mu_strategy"] = "ADAPTIVE";  // a valid value, any case
  EXPECT_EQ(message(o), "(accepted)");
}

TEST(Planner, EstimateRejectsNonFiniteEndPoints) {
  const ScaraModel m(paper_ddscara());
  EXPECT_THROW(estimate_min_motion_time(m, JointVec<>(std::nan(""), 0.0), JointVec<>(1.0, 1.0)), ConfigError);
  EXPECT_THROW(estimate_min_motion_time(m, JointVec<>(0.0, 0.0), JointVec<>(1.0, INFINITY)), ConfigError);
}

TEST(Planner, InfeasibleIsClaimedOnlyAfterASecondStartAndContinuation) {
  // A random move (found by a search over 40 moves: the first start from eq. (33) ends
  // Infeasible_Problem_Detected at tm = 0.2 s, and so does the S-curve start) that continuation in tm
  // solves (since session 7 a failed first start goes to the continuation directly). Before the second
  // start the planner reported Infeasible here.
  const ScaraModel m(paper_ddscara());
  const JointVec<> a(-0.8014, -1.3017), b(0.118, 0.6653);
  const double tm = 0.2;
  PlanOptions one = with_segments(20);
  one.second_start = false;
  const PlanResult first = plan_ptp(m, a, b, tm, one);
  ASSERT_EQ(first.status, PlanStatus::Infeasible) << first.message;
  const PlanResult r = plan_ptp(m, a, b, tm, with_segments(20));
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.path, "ipopt_continuation") << r.message;
  EXPECT_EQ(r.tm, tm);
  // A genuine solution of the problem at tm: small defects, inside the torque box, rest to rest, and
  // the independent evaluator (core copper_loss on the interpolant) sees the planned loss.
  EXPECT_LT(r.max_defect, 1e-6);
  EXPECT_LE(r.max_bound_violation, 1e-6);
  EXPECT_NEAR(r.points.x_knot(20, 0), b(0), 1e-12);
  EXPECT_NEAR(r.points.x_knot(20, 3), 0.0, 1e-12);
  CopperLossOptions co;
  co.coulomb_width = 0.1;
  EXPECT_NEAR(copper_loss(m, r.trajectory(m), co).total, r.objective, 2e-2 * r.objective);
  // A move that really is infeasible is still reported so, with the estimate.
  const PlanResult inf = plan_ptp(m, a, b, 0.8 * tm, with_segments(20));
  EXPECT_EQ(inf.status, PlanStatus::Infeasible) << inf.message;
  EXPECT_NE(inf.message.find("continuation"), std::string::npos) << inf.message;
}

TEST(Planner, MinMotionTimeBracketsTheFeasibilityEdge) {
  // Bracketing search on feasibility: a plan at the returned tm succeeds, one 2 % below does not
  // (with the planner's second start and continuation). The bang-bang estimate is optimistic: the
  // search finds 0.102 s on the Table-2 task against the estimate's 0.078 s (measured, N = 20).
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  const PlanOptions o = with_segments(20);
  const double t = min_motion_time(m, a, b, o, 0.01);
  const double est = estimate_min_motion_time(m, a, b);
  ASSERT_TRUE(std::isfinite(t));
  EXPECT_GT(t, 1.1 * est);
  EXPECT_TRUE(plan_ptp(m, a, b, t, o).ok());
  EXPECT_EQ(plan_ptp(m, a, b, t / 1.02, o).status, PlanStatus::Infeasible);
  EXPECT_EQ(min_motion_time(m, a, a, o), 0.0);
  EXPECT_THROW(min_motion_time(m, a, b, o, 0.0), ConfigError);
  EXPECT_THROW(min_motion_time(m, JointVec<>(std::nan(""), 0.0), b, o), ConfigError);
}

TEST(Planner, EveryPathIsCertifiedTheSameWay) {
  // kkt_residual and the inertia certificate are computed from the returned point whatever path
  // produced it (Newton-KKT, Ipopt, Ipopt with an active torque limit).
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  PlanOptions newton = with_segments(30), ipopt = with_segments(30);
  ipopt.cold_newton = false;
  const PlanResult rn = plan_ptp(m, a, b, 0.4, newton), ri = plan_ptp(m, a, b, 0.4, ipopt);
  ASSERT_EQ(rn.path, "newton_cold");
  ASSERT_EQ(ri.path, "ipopt");
  for (const PlanResult* r : {&rn, &ri}) {
    EXPECT_TRUE(r->inertia_certified) << r->path;
    EXPECT_LT(r->kkt_residual, 1e-6) << r->path;
  }
  // Active shoulder torque limit (1.5x the estimate): the bound is removed from the KKT matrix, on the
  // active-set Newton path (default) and on Ipopt's.
  PlanOptions o = with_segments(30);
  o.infeasible_precheck_factor = 0.0;
  PlanOptions oi = o;
  oi.cold_newton = false;
  const double tm = 1.5 * estimate_min_motion_time(m, a, b);
  const PlanResult rt = plan_ptp(m, a, b, tm, o), rti = plan_ptp(m, a, b, tm, oi);
  ASSERT_TRUE(rt.ok()) << rt.message;
  ASSERT_TRUE(rti.ok()) << rti.message;
  EXPECT_EQ(rt.path, "newton_active_set");
  EXPECT_EQ(rti.path, "ipopt");
  for (const PlanResult* r : {&rt, &rti}) {
    EXPECT_TRUE(r->inertia_certified) << r->path;
    EXPECT_LT(r->kkt_residual, 1e-5) << r->path;
  }
  // A failure carries no certificate.
  PlanOptions one = with_segments(20);
  one.second_start = false;
  const PlanResult inf = plan_ptp(m, JointVec<>(-0.8014, -1.3017), JointVec<>(0.118, 0.6653), 0.2, one);
  EXPECT_FALSE(inf.inertia_certified);
  EXPECT_TRUE(std::isnan(inf.kkt_residual));
}

namespace {
PlanOptions ipopt_only(int segments, const char* solver) {
  PlanOptions o = with_segments(segments);
  o.tol = o.constr_viol_tol = 1e-9;
  o.cold_newton = false;
  o.second_start = false;
  o.linear_solver = solver;
  return o;
}
}  // namespace

TEST(PlannerBandSolver, Table2MoveMatchesMumpsOnBothPresets) {
  // linear_solver "band" (our banded LDLᵀ behind Ipopt's MA27 interface) against MUMPS, Ipopt path only:
  // the same KKT systems solved by another factorization, so the same iterates up to rounding.
  for (int robot = 0; robot < 2; ++robot) {
    const ScaraModel m(robot == 0 ? paper_ddscara() : paper_reducer(100.0));
    const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
    const PlanResult rm = plan_ptp(m, a, b, 0.4, ipopt_only(50, "mumps"));
    const PlanResult rb = plan_ptp(m, a, b, 0.4, ipopt_only(50, "BAND"));  // case-insensitive, as Ipopt
    ASSERT_EQ(rm.status, PlanStatus::Solved) << rm.message;
    EXPECT_EQ(rb.status, rm.status) << rb.message;
    EXPECT_EQ(rb.path, "ipopt");
    EXPECT_NEAR(rb.objective, rm.objective, 1e-9 * rm.objective);
    EXPECT_EQ(rb.iterations, rm.iterations);
    EXPECT_TRUE(rb.inertia_certified);  // the certificate of the final KKT matrix (kkt_linear_algebra.hpp)
    std::printf("[ band ] robot %d: iterations band %d, mumps %d; objective rel. diff %.2e\n", robot, rb.iterations,
                rm.iterations, std::abs(rb.objective - rm.objective) / rm.objective);
  }
}

TEST(PlannerBandSolver, RmsRowsAreSolvedByMumps) {
  // The RMS rows couple every point (Ipopt keeps them in its KKT matrix, active or not): no ordering makes
  // that matrix banded, so with rms_current_limit the planner hands Ipopt to MUMPS whatever linear_solver
  // says - the same iterates bit for bit.
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  PlanOptions ob = ipopt_only(30, "band"), om = ipopt_only(30, "mumps");
  for (PlanOptions* o : {&ob, &om}) {
    o->rms_current_limit = true;
    o->duty_cycle_rest = 0.1;
  }
  const PlanResult rb = plan_ptp(m, a, b, 0.4, ob), rm = plan_ptp(m, a, b, 0.4, om);
  ASSERT_TRUE(rm.ok()) << rm.message;
  EXPECT_EQ(rb.iterations, rm.iterations);
  EXPECT_EQ(rb.z, rm.z);
}

TEST(PlannerBandSolver, RandomMovesMatchMumps) {
  // Ten random moves (N = 30, both presets): same status, objective within 1e-9 relative, same iterations.
  // (Ill-conditioned moves that need 150+ iterations can part ways: docs/planner.md, "band".)
  int moves = 0;
  for (int robot = 0; robot < 2; ++robot) {
    const ScaraModel m(robot == 0 ? paper_ddscara() : paper_reducer(100.0));
    for (const Move& mv : random_moves(m, 5, 21 + robot)) {
      const PlanResult rm = plan_ptp(m, mv.a, mv.b, mv.tm, ipopt_only(30, "mumps"));
      const PlanResult rb = plan_ptp(m, mv.a, mv.b, mv.tm, ipopt_only(30, "band"));
      EXPECT_EQ(rb.status, rm.status) << rm.message << " / " << rb.message;
      if (succeeded(rm.status)) EXPECT_NEAR(rb.objective, rm.objective, 1e-9 * rm.objective) << moves;
      std::printf("[ band ] robot %d move %d: %s, iterations band %d, mumps %d\n", robot, moves,
                  std::string(to_string(rm.status)).c_str(), rb.iterations, rm.iterations);
      EXPECT_EQ(rb.iterations, rm.iterations) << moves;  // measured equal on all ten
      ++moves;
    }
  }
}

TEST(PlannerBandSolver, TwoThreadsGiveTheSingleThreadResults) {
  // "band" solves take no MUMPS lock (their Ipopt never reaches MUMPS; all solver state is in Ipopt's
  // arrays): two threads solving at once must reproduce the serial results bit for bit.
  const ScaraModel m(paper_ddscara());
  const std::vector<Move> moves = random_moves(m, 6, 5);
  const PlanOptions o = ipopt_only(30, "band");
  std::vector<PlanResult> serial, parallel(moves.size());
  for (const Move& mv : moves) serial.push_back(plan_ptp(m, mv.a, mv.b, mv.tm, o));
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < 2; ++t)
    threads.emplace_back([&, t] {
      for (std::size_t k = t; k < moves.size(); k += 2)
        parallel[k] = plan_ptp(m, moves[k].a, moves[k].b, moves[k].tm, o);
    });
  for (auto& th : threads) th.join();
  for (std::size_t k = 0; k < moves.size(); ++k) {
    EXPECT_EQ(parallel[k].status, serial[k].status) << k;
    EXPECT_EQ(parallel[k].iterations, serial[k].iterations) << k;
    EXPECT_EQ(parallel[k].z, serial[k].z) << k;
  }
  // "band" overridden by ipopt_string_options["linear_solver"] = "mumps": MUMPS runs, so it must take the
  // lock again (two threads, the same results as MUMPS alone).
  PlanOptions om = ipopt_only(30, "band");
  om.ipopt_string_options["linear_solver"] = "mumps";
  const PlanResult ref = plan_ptp(m, moves[0].a, moves[0].b, moves[0].tm, ipopt_only(30, "mumps"));
  std::vector<PlanResult> both(2);
  std::vector<std::thread> th2;
  for (int t = 0; t < 2; ++t)
    th2.emplace_back([&, t] { both[t] = plan_ptp(m, moves[0].a, moves[0].b, moves[0].tm, om); });
  for (auto& th : th2) th.join();
  for (const PlanResult& r : both) EXPECT_EQ(r.z, ref.z);
}
