#pragma once
//! Free final time and the loss–time trade-off of one move (issue 14 item 4).
//!
//! J*(tm), the minimum copper loss of eq. (29) at motion time tm, falls steeply with tm (inertial
//! torques scale as 1/tm², the loss as 1/tm³ when friction is small). Two questions follow:
//! - the Pareto front: J*(tm) on a grid of tm, with the S-curve's loss (Table 5, α = β = 0.2) at the
//!   same tm beside it (loss_time_front);
//! - the shortest tm whose minimum loss is within a budget (plan_within_loss_budget).
//! Both solve the fixed-tm problem of planner.hpp repeatedly, warm-started along tm (the previous plan
//! stretched in time: same path at the same fraction of the move, rates x s, torques from the inverse
//! dynamics, eqs. 21-22), and fall back to a cold solve when a warm one fails.

#include <ddscara/core/cancel.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/types.hpp>
#include <ddscara/planner/planner.hpp>

#include <vector>

namespace ddscara::planner {

//! Largest number of points of loss_time_front (checked before anything is allocated).
inline constexpr int kMaxFrontPoints = 200;

//! One tm of the front.
struct LossTimePoint {
  double tm{0.0};                                        ///< [s]
  PlanStatus status{PlanStatus::InternalError};          ///< Of the planned move at this tm.
  std::string path;                                      ///< PlanResult::path of that plan.
  double loss{0.0};                                      ///< J*(tm), transcription objective [J] (NaN on failure).
  JointVec<> loss_per_axis{JointVec<>::Zero()};          ///< [J]
  double scurve_loss{0.0};                               ///< S-curve (α, β) at the same tm, copper_loss [J].
  JointVec<> scurve_loss_per_axis{JointVec<>::Zero()};   ///< [J]
  double solve_time{0.0};                                ///< Wall time of this point's plan [s].
  bool ok() const noexcept { return succeeded(status); }
};

//! The loss–time curve of one move, points in increasing tm.
struct LossTimeFront {
  std::vector<LossTimePoint> points;
  double solve_time{0.0};  ///< Wall time of the whole front [s].
};

//! The tm–loss curve of q_start -> q_end [rad] at `points` motion times spaced evenly in
//! [tm_min, tm_max] [s] (points = 1: tm_min only), planned with `options` from the longest tm down,
//! each plan warm-started from the previous one stretched in time (a cold solve when the warm one
//! fails), with the S-curve (alpha, beta; Table 5: 0.2, 0.2) loss at the same tm by ddscara::copper_loss
//! (same Coulomb width). A tm at which the planner fails is kept with its status (loss NaN). Polls
//! `cancel` between plans (throws Cancelled). Throws ConfigError for 0 < tm_min <= tm_max (finite)
//! violated, points outside [1, kMaxFrontPoints], or the usual bad end points / options.
LossTimeFront loss_time_front(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end,
                              double tm_min, double tm_max, int points, const PlanOptions& options = {},
                              double scurve_alpha = 0.2, double scurve_beta = 0.2, const CancelHook& cancel = {});

//! The plan with the shortest motion time whose minimum loss is within loss_budget [J] (free final
//! time): a bracketing search on tm (tm grows by 1.5x from twice the bang-bang estimate until a plan
//! meets the budget, steps predicted by J ∝ tm⁻³ otherwise), then geometric bisection until the
//! bracket [lo, hi] satisfies hi / lo - 1 <= rel_tol, where at lo the plan fails or exceeds the
//! budget and at hi it meets it; returns the plan at hi (its tm). Because J*(tm) decreases with tm
//! below the loss minimum, any tm shorter than hi / (1 + rel_tol) exceeds the budget too (up to the
//! local solver's verdicts). If no tm up to 1.5^16 times the start meets the budget (friction makes
//! J* rise again at long tm), returns the lowest-loss plan found with status Infeasible and a message.
//! Polls `cancel` between plans. Throws ConfigError for loss_budget <= 0 or not finite, rel_tol
//! outside [1e-4, 0.1], q_start == q_end, or bad end points / options.
PlanResult plan_within_loss_budget(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end,
                                   double loss_budget, const PlanOptions& options = {}, double rel_tol = 1e-3,
                                   const CancelHook& cancel = {});

//! A plan stretched to the motion time tm_new [s] (see the header comment): the guess the searches
//! above warm-start from.
CollocationPoints stretch_in_time(const ScaraModel& model, const PlanResult& plan, double tm_new);

}  // namespace ddscara::planner
