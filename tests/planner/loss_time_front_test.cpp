// Free final time and the loss-time front in C++ (issue 14 item 4): the stretched warm start is a
// feasible point of the transcription at the new tm (Hermite-Simpson defects scale by s), the front's
// size cap and cancel hook, the budget search's bracket.
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/planner/hermite_simpson.hpp>
#include <ddscara/planner/loss_time_front.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

using namespace ddscara;           // NOLINT: test file
using namespace ddscara::planner;  // NOLINT

namespace {
JointVec<> ik(const ScaraModel& m, double x, double y) { return inverse_kinematics(m, PlanarVec<>(x, y), 1).q; }
}  // namespace

TEST(PlannerLossTimeFront, StretchedPlanIsFeasibleAtTheNewTime) {
  // Position rows of the defects are invariant under θ(t) -> θ(s t), velocity rows scale by s: a
  // plan stretched to another tm keeps its defects at the solver's tolerance.
  const ScaraModel m(paper_ddscara());
  PlanOptions o;
  o.segments = 20;
  const PlanResult r = plan_ptp(m, ik(m, 0.18, 0.10), ik(m, 0.275, 0.27), 0.4, o);
  ASSERT_TRUE(r.ok());
  for (double tm : {0.25, 0.6}) {
    const CollocationPoints P = stretch_in_time(m, r, tm);
    HermiteSimpson tr(m, o.segments, tm, o.coulomb_width);
    std::vector<double> z(static_cast<std::size_t>(tr.num_vars()));
    for (int p = 0; p < tr.num_points(); ++p)
      for (int j = 0; j < 6; ++j) {
        const int k = p / 2;
        z[static_cast<std::size_t>(6 * p + j)] = j < 4 ? (p % 2 == 0 ? P.x_knot(k, j) : P.x_mid(k, j))
                                                        : (p % 2 == 0 ? P.u_knot(k, j - 4) : P.u_mid(k, j - 4));
      }
    std::vector<double> g(static_cast<std::size_t>(tr.num_constraints()));
    tr.constraints(z.data(), g.data());
    double worst = 0.0;
    for (double v : g) worst = std::max(worst, std::abs(v));
    EXPECT_LT(worst, 1e-8) << "tm " << tm;
    EXPECT_EQ(P.x_knot(0, 2), 0.0);  // rest to rest stays rest to rest
  }
  EXPECT_THROW(stretch_in_time(m, r, 0.0), ConfigError);
}

TEST(PlannerLossTimeFront, CapAndCancelHook) {
  const ScaraModel m(paper_ddscara());
  const JointVec<> a = ik(m, 0.18, 0.10), b = ik(m, 0.275, 0.27);
  EXPECT_THROW(loss_time_front(m, a, b, 0.3, 0.6, kMaxFrontPoints + 1), ConfigError);
  EXPECT_THROW(loss_time_front(m, a, b, 0.3, 0.6, 0), ConfigError);
  int polls = 0;
  const CancelHook stop_at_second = [&] { return ++polls >= 2; };
  PlanOptions o;
  o.segments = 10;
  EXPECT_THROW(loss_time_front(m, a, b, 0.3, 0.6, 5, o, 0.2, 0.2, stop_at_second), Cancelled);
  EXPECT_EQ(polls, 2);
  polls = 0;
  EXPECT_THROW(plan_within_loss_budget(m, a, b, 1.0, o, 1e-3, stop_at_second), Cancelled);
  const LossTimeFront f = loss_time_front(m, a, b, 0.3, 0.3, 1, o);
  ASSERT_EQ(f.points.size(), 1u);
  EXPECT_TRUE(f.points[0].ok());
  EXPECT_DOUBLE_EQ(f.points[0].tm, 0.3);
}

TEST(PlannerLossTimeFront, BudgetBelowTheWholeCurveIsInfeasible) {
  // Friction makes J*(tm) rise again at long tm; a budget below its minimum cannot be met.
  const ScaraModel m(paper_ddscara());
  PlanOptions o;
  o.segments = 10;
  const PlanResult r = plan_within_loss_budget(m, ik(m, 0.18, 0.10), ik(m, 0.275, 0.27), 1e-6, o);
  EXPECT_EQ(r.status, PlanStatus::Infeasible);
  EXPECT_NE(r.message.find("within the budget"), std::string::npos) << r.message;
}
