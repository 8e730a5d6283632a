// The interpolant of a plan: the collocation defect rebuilt from it, and the independent copper-loss
// evaluator (core copper_loss, Gauss-Legendre on inverse dynamics) against the Simpson objective.
#include <ddscara/core/copper_loss.hpp>
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/planner/planner.hpp>

#include <gtest/gtest.h>

#include "support/alloc_counter.hpp"  // the one TU of planner_planner_test that counts allocations

#include <cmath>

using namespace ddscara;           // NOLINT: test file
using namespace ddscara::planner;  // NOLINT

namespace {
struct Task {
  JointVec<> a, b;
};
Task table2(const ScaraModel& m) {
  return {inverse_kinematics(m, PlanarVec<>(0.18, 0.10), 1).q, inverse_kinematics(m, PlanarVec<>(0.275, 0.27), 1).q};
}
}  // namespace

TEST(PlannerCollocationTrajectory, PassesThroughTheMidpointStatesWithTheirDynamics) {
  const ScaraModel m(paper_ddscara());
  const Task task = table2(m);
  PlanOptions o;
  o.segments = 30;
  const PlanResult r = plan_ptp(m, task.a, task.b, 0.4, o);
  ASSERT_TRUE(r.ok()) << r.message;
  const CollocationTrajectory tr = r.trajectory(m);
  const double h = r.tm / r.segments;
  for (int k = 0; k < r.segments; ++k) {
    const TrajectorySample s = tr.sample((k + 0.5) * h);
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(s.q(i), r.points.x_mid(k, i), 1e-8) << "segment " << k;
      EXPECT_NEAR(s.v(i), r.points.x_mid(k, 2 + i), 1e-8) << "segment " << k;
    }
    // The acceleration of the interpolant at the midpoint is f(x_m, τ_m): the collocation condition.
    const JointVec<> am =
        forward_dynamics<double>(m, JointVec<>(r.points.x_mid.row(k).head<2>().transpose()),
                                 JointVec<>(r.points.x_mid.row(k).tail<2>().transpose()),
                                 JointVec<>(r.points.u_mid.row(k).transpose()), r.coulomb_width);
    EXPECT_NEAR(s.a(0), am(0), 1e-6 * (1 + std::abs(am(0))));
    EXPECT_NEAR(s.a(1), am(1), 1e-6 * (1 + std::abs(am(1))));
    // Planned torque at the midpoint is the midpoint control.
    EXPECT_NEAR(tr.torque((k + 0.5) * h)(0), r.points.u_mid(k, 0), 1e-12);
  }
  // Knots, rest-to-rest ends, held outside [0, tm].
  EXPECT_NEAR(tr.sample(0.0).q(0), task.a(0), 1e-12);
  EXPECT_NEAR(tr.sample(r.tm).q(1), task.b(1), 1e-12);
  EXPECT_EQ(tr.sample(r.tm + 1.0).v.norm(), 0.0);
  EXPECT_EQ(tr.sample(-1.0).a.norm(), 0.0);
  EXPECT_EQ(tr.breakpoints().size(), static_cast<std::size_t>(r.segments - 1));
}

TEST(PlannerCollocationTrajectory, CopperLossOfTheInterpolantAgreesWithTheObjective) {
  // Stated tolerance: relative 2e-3 at N = 25, 1e-3 at N = 50 (the difference is the
  // Hermite-Simpson discretization error; measured 3.3e-4 / 1.9e-4 (DDSCARA), 8.5e-4 / 4.2e-4 (reducer)).
  for (int robot = 0; robot < 2; ++robot) {
    const ScaraModel m(robot == 0 ? paper_ddscara() : paper_reducer(100.0));
    const Task task = table2(m);
    double prev_err = 1.0;
    for (int N : {25, 50}) {
      PlanOptions o;
      o.segments = N;
      const PlanResult r = plan_ptp(m, task.a, task.b, 0.4, o);
      ASSERT_TRUE(r.ok()) << r.message;
      CopperLossOptions co;
      co.coulomb_width = o.coulomb_width;
      co.rtol = 1e-10;
      const CopperLoss cl = copper_loss(m, r.trajectory(m), co);
      const double rel = std::abs(cl.total - r.objective) / r.objective;
      EXPECT_LT(rel, N == 25 ? 2e-3 : 1e-3) << "robot " << robot << " N " << N;
      for (int i = 0; i < 2; ++i)
        EXPECT_NEAR(cl.per_axis(i), r.loss_per_axis(i), 2e-3 * r.objective) << "axis " << i;
      EXPECT_LT(rel, prev_err * 1.01);
      prev_err = rel;
    }
  }
}

TEST(PlannerCollocationTrajectory, SampleAndTorqueAreAllocationFree) {
  const ScaraModel m(paper_ddscara());
  const Task task = table2(m);
  PlanOptions o;
  o.segments = 20;
  const CollocationTrajectory tr = plan_ptp(m, task.a, task.b, 0.4, o).trajectory(m);
  double acc = 0.0;
  {
    ddscara::test::AllocationGuard g;
    for (int k = -10; k <= 1010; ++k) {
      const double t = 0.4 * k / 1000.0;
      acc += tr.sample(t).a(0) + tr.torque(t)(1);
    }
    EXPECT_EQ(g.count(), 0);
  }
  EXPECT_TRUE(std::isfinite(acc));
}
