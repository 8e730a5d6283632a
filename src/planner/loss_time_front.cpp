// Free final time and the loss–time front (see loss_time_front.hpp).
#include <ddscara/planner/loss_time_front.hpp>

#include "planner_detail.hpp"

#include <ddscara/core/copper_loss.hpp>
#include <ddscara/core/scurve.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

namespace ddscara::planner {
namespace {

using detail::fail;
using detail::fmt;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The plan at tm from `previous` (a plan of the same move at another tm) stretched in time: the warm
// Newton-KKT path (or Ipopt's warm start) from it, a cold solve when that fails.
PlanResult solve_from(Planner& planner, const PlanResult& previous, const JointVec<>& q0, const JointVec<>& q1,
                      double tm) {
  PlanResult guess = previous;
  guess.points = stretch_in_time(planner.model(), previous, tm);
  guess.tm = tm;
  PlanResult r = planner.solve_warm(q0, q1, tm, guess);
  if (!r.ok()) r = planner.solve(q0, q1, tm);
  return r;
}

// Warm plans are certified like cold ones (the inertia check of warm_newton_certify).
PlanOptions certified(PlanOptions o) {
  o.warm_newton_certify = true;
  return o;
}

}  // namespace

CollocationPoints stretch_in_time(const ScaraModel& model, const PlanResult& plan, double tm_new) {
  if (!(std::isfinite(tm_new) && tm_new > 0.0)) fail("tm_new", tm_new, "> 0 s and finite");
  return detail::points_from_z(detail::stretched(model, plan, tm_new, plan.coulomb_width), plan.points.segments());
}

LossTimeFront loss_time_front(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end,
                              double tm_min, double tm_max, int points, const PlanOptions& options,
                              double scurve_alpha, double scurve_beta, const CancelHook& cancel) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!(std::isfinite(tm_min) && tm_min > 0.0)) fail("tm_range[0]", tm_min, "> 0 s and finite");
  if (!(std::isfinite(tm_max) && tm_max >= tm_min))
    fail("tm_range[1]", tm_max, ">= tm_range[0] = " + fmt(tm_min) + " s and finite");
  if (points < 1 || points > kMaxFrontPoints)
    fail("points", points, "in [1, " + std::to_string(kMaxFrontPoints) + "]");
  (void)ScurveTrajectory(q_start, q_end, tm_min, scurve_alpha, scurve_beta);  // checks α, β and the end points
  Planner planner(model, certified(options));
  CopperLossOptions co;
  co.coulomb_width = options.coulomb_width;
  co.rtol = 1e-9;
  LossTimeFront out;
  out.points.resize(static_cast<std::size_t>(points));
  PlanResult prev;
  // From the longest tm down: the easy end first, each plan the start of the next.
  for (int k = points - 1; k >= 0; --k) {
    poll_cancel(cancel, "loss_time_front");
    const double tm = points == 1 ? tm_min : tm_min + (tm_max - tm_min) * k / (points - 1);
    PlanResult r = prev.ok() ? solve_from(planner, prev, q_start, q_end, tm) : planner.solve(q_start, q_end, tm);
    LossTimePoint& pt = out.points[static_cast<std::size_t>(k)];
    pt.tm = tm;
    pt.status = r.status;
    pt.path = r.path;
    pt.solve_time = r.solve_time;
    pt.loss = r.ok() ? r.objective : std::numeric_limits<double>::quiet_NaN();
    pt.loss_per_axis = r.ok() ? r.loss_per_axis : JointVec<>::Constant(std::numeric_limits<double>::quiet_NaN());
    const CopperLoss sl = copper_loss(model, ScurveTrajectory(q_start, q_end, tm, scurve_alpha, scurve_beta), co);
    pt.scurve_loss = sl.total;
    pt.scurve_loss_per_axis = sl.per_axis;
    if (r.ok()) prev = std::move(r);
  }
  out.solve_time = seconds_since(t0);
  return out;
}

PlanResult plan_within_loss_budget(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end,
                                   double loss_budget, const PlanOptions& options, double rel_tol,
                                   const CancelHook& cancel) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!(std::isfinite(loss_budget) && loss_budget > 0.0)) fail("loss_budget", loss_budget, "> 0 J and finite");
  if (!(rel_tol >= 1e-4 && rel_tol <= 0.1)) fail("rel_tol", rel_tol, "in [1e-4, 0.1]");
  const double est = estimate_min_motion_time(model, q_start, q_end);  // checks the end points
  if (est == 0.0)
    throw ConfigError("planner: q_end = q_start: a move of zero length has no shortest time within a loss budget");
  Planner planner(model, certified(options));
  const auto meets = [&](const PlanResult& r) { return r.ok() && r.objective <= loss_budget; };
  const auto plan_at = [&](const PlanResult* from, double tm) {
    poll_cancel(cancel, "plan_within_loss_budget");
    return from && from->ok() ? solve_from(planner, *from, q_start, q_end, tm) : planner.solve(q_start, q_end, tm);
  };
  // J* ∝ tm^-3 (inertial torques ∝ 1/tm², loss ∝ their square times tm): the tm that would meet the
  // budget from a plan's loss, used to place the first trials.
  const auto predicted = [&](const PlanResult& r) { return r.tm * std::cbrt(r.objective / loss_budget); };

  double lo = 0.0;  // fails or exceeds the budget (0: none found yet)
  PlanResult hi_plan, best_failed;
  PlanResult cur = plan_at(nullptr, 2.0 * est);
  for (int k = 0; k < 16 && !meets(cur); ++k) {  // upwards until the budget is met
    if (cur.ok() && (!best_failed.ok() || cur.objective < best_failed.objective)) best_failed = cur;
    if (cur.ok() && best_failed.ok() && cur.objective > best_failed.objective && cur.tm > best_failed.tm)
      break;  // J* rises again with tm (friction): the budget is below the curve's minimum
    lo = cur.tm;
    const double next = cur.ok() ? std::max(1.05 * cur.tm, 1.02 * predicted(cur)) : 1.5 * cur.tm;
    const PlanResult from = cur;
    cur = plan_at(from.ok() ? &from : nullptr, std::min(next, 4.0 * cur.tm));
  }
  if (!meets(cur)) {
    PlanResult r = best_failed.ok() ? best_failed : cur;
    r.status = PlanStatus::Infeasible;
    r.message = "no motion time up to " + fmt(cur.tm) + " s has a minimum loss within the budget " + fmt(loss_budget) +
                " J" + (best_failed.ok() ? " (lowest found " + fmt(best_failed.objective) + " J at tm = " +
                                               fmt(best_failed.tm) + " s)"
                                         : "");
    r.solve_time = seconds_since(t0);
    return r;
  }
  hi_plan = std::move(cur);
  // Downwards from a first feasible hi: one predicted step, then 0.8x steps, until a trial fails.
  for (int k = 0; k < 16 && lo == 0.0; ++k) {
    const double t = std::min(0.98 * predicted(hi_plan), 0.999 * hi_plan.tm);
    PlanResult r = plan_at(&hi_plan, std::max(t, 0.8 * hi_plan.tm));
    if (meets(r)) {
      hi_plan = std::move(r);
    } else {
      lo = r.tm;
    }
  }
  if (lo == 0.0) lo = 0.5 * hi_plan.tm;  // not reached in practice (J* grows without bound at the minimum time)
  while (hi_plan.tm / lo - 1.0 > rel_tol) {
    const double mid = std::sqrt(lo * hi_plan.tm);
    PlanResult r = plan_at(&hi_plan, mid);
    if (meets(r)) {
      hi_plan = std::move(r);
    } else {
      lo = mid;
    }
  }
  hi_plan.message += "; shortest tm within the loss budget " + fmt(loss_budget) + " J (bracket [" + fmt(lo) + ", " +
                     fmt(hi_plan.tm) + "] s)";
  hi_plan.solve_time = seconds_since(t0);
  return hi_plan;
}

}  // namespace ddscara::planner
