// The free functions around Planner: plan_ptp, plan_ptp_xy, plan_sequence, the shortest-tm estimate
// and search, and the time-stretched plan both the continuation and the search start from.
#include <ddscara/planner/planner.hpp>

#include "planner_detail.hpp"

#include <ddscara/core/copper_loss.hpp>
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/scurve.hpp>

#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <limits>

namespace ddscara::planner {

using detail::fail;
using detail::kV;
using detail::points_from_z;
using detail::stretched;
using detail::z_from_points;

namespace detail {

// A plan for a longer (or shorter) time stretched to tm_new: the same path at the same fraction of
// the move, rates x s, accelerations x s² (s = plan.tm / tm_new), torques from the inverse dynamics
// (eqs. 21-22). The continuation of the second start and the min_motion_time search start from it.
std::vector<double> stretched(const ScaraModel& model, const PlanResult& plan, double tm_new, double width) {
  const double s = plan.tm / tm_new;
  std::vector<double> z = z_from_points(plan.points);
  for (std::size_t p = 0; p < z.size() / kV; ++p) {
    double* zp = z.data() + kV * p;
    const JointVec<> q(zp[0], zp[1]), v(zp[2], zp[3]), tau(zp[4], zp[5]);
    const JointVec<> a = forward_dynamics<double>(model, q, v, tau, width);
    const JointVec<> v2 = s * v;
    const JointVec<> tau2 = motor_torque<double>(model, q, v2, JointVec<>(s * s * a), width);
    for (int i = 0; i < 2; ++i) {
      zp[2 + i] = v2(i);
      zp[4 + i] = tau2(i);
    }
  }
  return z;
}

}  // namespace detail

double estimate_min_motion_time(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end) {
  for (int i = 0; i < 2; ++i) {
    if (!std::isfinite(q_start(i))) fail("q_start[" + std::to_string(i) + "]", q_start(i), "finite");
    if (!std::isfinite(q_end(i))) fail("q_end[" + std::to_string(i) + "]", q_end(i), "finite");
  }
  const JointVec<> d = (q_end - q_start).cwiseAbs();
  JointVec<> amax = JointVec<>::Constant(std::numeric_limits<double>::infinity());
  // a_max,i(θ2) = Σ_j |(A^-1)_ij N_j| τmax_j; take the largest over a grid of θ2 between the ends
  // (optimistic: the estimate must not exceed the true minimum by much).
  JointVec<> best = JointVec<>::Zero();
  const int samples = 16;
  for (int s = 0; s <= samples; ++s) {
    const double th2 = q_start(1) + (q_end(1) - q_start(1)) * s / samples;
    const JointMat<> A = reflected_mass_matrix<double>(model, JointVec<>(0.0, th2));
    const JointMat<> Ai = A.inverse();
    for (int i = 0; i < 2; ++i) {
      double a = 0.0;
      for (int j = 0; j < 2; ++j) a += std::abs(Ai(i, j) * model.ratio()(j)) * model.torque_limit()(j);
      best(i) = std::max(best(i), a);
    }
  }
  amax = best;
  double t = 0.0;
  for (int i = 0; i < 2; ++i) t = std::max(t, 2.0 * std::sqrt(d(i) / amax(i)));
  return t;
}

PlanResult plan_ptp(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end, double tm,
                    const PlanOptions& options, const PlanResult* warm_start) {
  Planner p(model, options);
  return warm_start ? p.solve_warm(q_start, q_end, tm, *warm_start) : p.solve(q_start, q_end, tm);
}

PlanResult plan_ptp_xy(const ScaraModel& model, const PlanarVec<>& p_start, const PlanarVec<>& p_end, double tm,
                       int elbow, const PlanOptions& options) {
  auto ik = [&](const PlanarVec<>& p, const char* name) {
    const IkSolution s = inverse_kinematics(model, p, elbow);
    if (!s.ok)  // joint limits included (inverse_kinematics applies them)
      throw ConfigError(std::string("planner: ") + name + ": " + describe_ik_failure(model, p, elbow, s));
    return s.q;
  };
  return plan_ptp(model, ik(p_start, "p_start"), ik(p_end, "p_end"), tm, options);
}

double min_motion_time(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end,
                       const PlanOptions& options, double rel_tol) {
  if (!(rel_tol >= 1e-4 && rel_tol <= 0.5)) fail("rel_tol", rel_tol, "in [1e-4, 0.5]");
  const double est = estimate_min_motion_time(model, q_start, q_end);
  if (est == 0.0) return 0.0;
  PlanOptions o = options;
  o.second_start = false;  // the search is its own continuation
  Planner p(model, o);
  const auto from = [&](const PlanResult& feasible, double tm) {
    return p.solve(q_start, q_end, tm, points_from_z(stretched(model, feasible, tm, o.coulomb_width), o.segments));
  };
  double lo = 0.0, hi = est;
  PlanResult feasible = p.solve(q_start, q_end, hi);
  for (int k = 0; k < 12 && !feasible.ok(); ++k) {
    lo = hi;
    hi *= 1.5;
    feasible = p.solve(q_start, q_end, hi);
  }
  if (!feasible.ok()) return std::numeric_limits<double>::quiet_NaN();
  for (int k = 0; k < 12 && lo == 0.0; ++k) {  // the estimate was feasible: find an infeasible tm below
    const double t = hi / 1.25;
    PlanResult r = from(feasible, t);
    if (!r.ok()) r = p.solve(q_start, q_end, t);
    if (r.ok()) {
      hi = t;
      feasible = std::move(r);
    } else {
      lo = t;
    }
  }
  while (lo > 0.0 && hi / lo - 1.0 > rel_tol) {
    const double mid = std::sqrt(lo * hi);
    PlanResult r = from(feasible, mid);
    if (r.ok()) {
      hi = mid;
      feasible = std::move(r);
    } else {
      lo = mid;
    }
  }
  return hi;
}

SequencePlan plan_sequence(const ScaraModel& model, const std::vector<JointVec<>>& waypoints, double tm, double rest,
                           const PlanOptions& options, double scurve_alpha, double scurve_beta) {
  if (waypoints.size() < 2) fail("waypoints.size()", static_cast<double>(waypoints.size()), ">= 2");
  if (!(std::isfinite(rest) && rest >= 0.0)) fail("rest", rest, ">= 0 s");
  SequencePlan out;
  PlanOptions o = options;
  if (o.rms_current_limit) o.duty_cycle_rest = rest;  // RMS limit: each move's duty cycle is the move and its rest
  Planner planner(model, o);
  CopperLossOptions co;
  co.coulomb_width = options.coulomb_width;
  co.rtol = 1e-9;
  for (std::size_t k = 0; k + 1 < waypoints.size(); ++k) {
    PlanResult r = planner.solve(waypoints[k], waypoints[k + 1], tm);
    out.solve_time += r.solve_time;
    if (!r.ok() && out.ok()) out.status = r.status;
    out.loss_per_axis += r.loss_per_axis;
    out.trajectory.add_move(r.trajectory(model));
    if (rest > 0.0) out.trajectory.add_rest(rest);
    const ScurveTrajectory s(waypoints[k], waypoints[k + 1], tm, scurve_alpha, scurve_beta);
    const JointVec<> sl = copper_loss(model, s, co).per_axis;
    out.scurve_loss_per_move.push_back(sl);
    out.scurve_loss_per_axis += sl;
    out.scurve.add_move(s);
    if (rest > 0.0) out.scurve.add_rest(rest);
    out.moves.push_back(std::move(r));
  }
  return out;
}

}  // namespace ddscara::planner
