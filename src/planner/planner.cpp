// The solve driver: Planner::Impl owns the transcription, the bounds, the Ipopt solver and the
// Newton-KKT path, and decides which runs (Newton first, Ipopt, the second start, continuation in tm).
// The pieces: hermite_simpson.cpp (transcription), ipopt_solver.cpp (Ipopt TNLP and options),
// newton_kkt.cpp + kkt_linear_algebra.cpp (fast path, banded LU, MUMPS inertia), plan_result.cpp
// (assembly and certificate), plan_options.cpp, plan_functions.cpp (plan_ptp, min_motion_time, ...).
#include <ddscara/planner/planner.hpp>

#include "interior_point.hpp"
#include "ipopt_solver.hpp"
#include "newton_kkt.hpp"
#include "plan_result.hpp"
#include "planner_detail.hpp"

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/scurve.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

namespace ddscara::planner {

using detail::fail;
using detail::fmt;
using detail::kV;
using detail::stretched;
using detail::z_from_points;

struct Planner::Impl {
  ScaraModel model;
  PlanOptions opt;
  detail::IpoptSolver ipopt;
  std::optional<HermiteSimpson> tr;
  detail::Bounds bounds;
  detail::KktBuffers buf;  // shared by the Newton-KKT path and the certificate
  detail::NewtonKkt newton_kkt;
  detail::InteriorPointKkt interior_point_kkt;
  detail::NewtonOutcome last_newton;  // the last refused Newton attempt (why, and where it ended)
  static constexpr int kDampedIter = 12;  // steps of the damped (line-search) Newton attempt
  static constexpr int kInteriorIter = 100;  // iterations of the interior-point attempt
  static constexpr int kInteriorCheckIter = 300;  // and of its check from eq. (33)

  static PlanOptions validated(PlanOptions o) {
    o.validate();
    return o;
  }
  Impl(const ScaraModel& m, PlanOptions o) : model(m), opt(validated(std::move(o))), ipopt(opt) {}

  void check_endpoints(const JointVec<>& q0, const JointVec<>& q1, double tm) const {
    if (!(std::isfinite(tm) && tm > 0.0)) fail("tm", tm, "> 0 s and finite");
    for (int i = 0; i < 2; ++i) {
      const JointParams& j = model.params().joints[static_cast<std::size_t>(i)];
      const std::string lim = "in the joint limits [" + fmt(j.position_min) + ", " + fmt(j.position_max) + "] rad";
      if (!std::isfinite(q0(i))) fail("q_start[" + std::to_string(i) + "]", q0(i), "finite");
      if (!std::isfinite(q1(i))) fail("q_end[" + std::to_string(i) + "]", q1(i), "finite");
      if (opt.joint_limits && (q0(i) < j.position_min || q0(i) > j.position_max))
        fail("q_start[" + std::to_string(i) + "]", q0(i), lim);
      if (opt.joint_limits && (q1(i) < j.position_min || q1(i) > j.position_max))
        fail("q_end[" + std::to_string(i) + "]", q1(i), lim);
    }
  }

  // Bounds: eq. (30) by fixing the end states, (31) box (∩ joint limits), (32) torque box.
  void set_bounds(const JointVec<>& q0, const JointVec<>& q1) {
    const int n = tr->num_vars();
    const int np = tr->num_points();
    bounds.x_l.assign(static_cast<std::size_t>(n), 0.0);
    bounds.x_u.assign(static_cast<std::size_t>(n), 0.0);
    const double inf = 1e20;  // Ipopt's nlp_upper_bound_inf default
    for (int p = 0; p < np; ++p) {
      double* lo = bounds.x_l.data() + kV * p;
      double* hi = bounds.x_u.data() + kV * p;
      for (int i = 0; i < 2; ++i) {
        const double D = std::abs(q1(i) - q0(i));
        double l = q0(i) - opt.state_box_factor * D, u = q0(i) + opt.state_box_factor * D;  // eq. (31)
        if (opt.joint_limits) {
          const JointParams& j = model.params().joints[static_cast<std::size_t>(i)];
          l = std::max(l, j.position_min);
          u = std::min(u, j.position_max);
        }
        // The box must contain both end points (eq. 31 centred on the start does, for b >= 1).
        lo[i] = std::min({l, q0(i), q1(i)});
        hi[i] = std::max({u, q0(i), q1(i)});
        lo[2 + i] = -inf;
        hi[2 + i] = inf;
        double tmax = model.torque_limit()(i);  // eq. (32)
        if (opt.peak_current_limit)  // and |i| <= peak_current
          tmax = std::min(tmax, model.torque_constant()(i) *
                                    model.params().joints[static_cast<std::size_t>(i)].peak_current);
        lo[4 + i] = -tmax;
        hi[4 + i] = tmax;
      }
    }
    // eq. (30): rest to rest.
    for (int i = 0; i < 2; ++i) {
      const auto si = static_cast<std::size_t>(i);
      bounds.x_l[si] = bounds.x_u[si] = q0(i);
      bounds.x_l[2 + si] = bounds.x_u[2 + si] = 0.0;
      const auto e = static_cast<std::size_t>(kV * (np - 1));
      bounds.x_l[e + si] = bounds.x_u[e + si] = q1(i);
      bounds.x_l[e + 2 + si] = bounds.x_u[e + 2 + si] = 0.0;
      if (opt.zero_boundary_current) {  // smooth boundaries (issue 13): τ(0) = τ(tm) = 0
        bounds.x_l[4 + si] = bounds.x_u[4 + si] = 0.0;
        bounds.x_l[e + 4 + si] = bounds.x_u[e + 4 + si] = 0.0;
      }
    }
  }

  //! A result carrying the problem's description (filled by every solve path).
  PlanResult new_result(const JointVec<>& q0, const JointVec<>& q1, double tm) const {
    PlanResult r;
    r.tm = tm;
    r.segments = opt.segments;
    r.q_start = q0;
    r.q_end = q1;
    r.coulomb_width = opt.coulomb_width;
    return r;
  }

  //! Clips z into the variable bounds (Ipopt would push it there anyway).
  void clip_to_bounds(std::vector<double>* z) const {
    for (std::size_t i = 0; i < z->size(); ++i) (*z)[i] = std::clamp((*z)[i], bounds.x_l[i], bounds.x_u[i]);
  }

  // eq. (33): linear positions, zero rates and torques.
  std::vector<double> default_guess(const JointVec<>& q0, const JointVec<>& q1) const {
    std::vector<double> z(static_cast<std::size_t>(tr->num_vars()), 0.0);
    for (int p = 0; p < tr->num_points(); ++p) {
      const double s = tr->time(p) / tr->tm();
      for (int i = 0; i < 2; ++i) z[static_cast<std::size_t>(kV * p + i)] = q0(i) + s * (q1(i) - q0(i));
    }
    return z;
  }

  // Second guess: the S-curve move (Table 5, α = β = 0.2) at the collocation points, its motor
  // torques from the inverse dynamics (eqs. 21-22), clipped into eq. (32) by run().
  std::vector<double> scurve_guess(const JointVec<>& q0, const JointVec<>& q1) const {
    const ScurveTrajectory s(q0, q1, tr->tm(), 0.2, 0.2);
    std::vector<double> z(static_cast<std::size_t>(tr->num_vars()), 0.0);
    for (int p = 0; p < tr->num_points(); ++p) {
      const TrajectorySample x = s.sample(tr->time(p));
      const JointVec<> tau = motor_torque<double>(model, x.q, x.v, x.a, opt.coulomb_width);
      double* zp = z.data() + kV * p;
      for (int i = 0; i < 2; ++i) {
        zp[i] = x.q(i);
        zp[2 + i] = x.v(i);
        zp[4 + i] = tau(i);
      }
    }
    return z;
  }

  static double elapsed(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  // Result assembly and certificate (plan_result.cpp) plus the time of the whole call.
  void finish(PlanResult& r, const std::vector<double>& z, std::chrono::steady_clock::time_point t_start) {
    detail::assemble(r, *tr, bounds, buf, z);
    r.solve_time = elapsed(t_start);
  }

  // The Ipopt path from z0 (after the pre-check).
  PlanResult run(const JointVec<>& q0, const JointVec<>& q1, double tm, std::vector<double> z0, bool warm,
                 const PlanResult* prev, std::chrono::steady_clock::time_point t_start, int max_iter = -1) {
    PlanResult r = new_result(q0, q1, tm);
    clip_to_bounds(&z0);
    const double est = estimate_min_motion_time(model, q0, q1);
    if (opt.infeasible_precheck_factor > 0.0 && tm < opt.infeasible_precheck_factor * est) {
      r.status = PlanStatus::Infeasible;
      r.estimated_min_tm = est;
      r.path = "precheck";
      r.message = "tm = " + fmt(tm) + " s is far below the estimated shortest motion time " + fmt(est) +
                  " s for the torque limits (bang-bang estimate); Ipopt not run";
      finish(r, z0, t_start);
      return r;
    }
    detail::IpoptOutcome o = ipopt.solve(*tr, bounds, z0, warm, prev, max_iter);
    r.ipopt_time = o.ipopt_time;
    r.status = o.status;
    r.message = "Ipopt: " + o.return_name;
    r.path = warm ? "ipopt_warm" : "ipopt";
    r.iterations = o.iterations;
    r.derivative_check_errors = o.derivative_check_errors;
    if (o.finalized) {
      r.z = std::move(o.z);
      r.z_lower = std::move(o.z_lower);
      r.z_upper = std::move(o.z_upper);
      r.lambda = std::move(o.lambda);
    }
    if (r.status == PlanStatus::Infeasible) {
      r.estimated_min_tm = est;
      r.message += ": no trajectory meets the dynamics, boundary states and torque limits in tm = " + fmt(tm) +
                   " s (estimated shortest tm " + fmt(est) + " s, bang-bang estimate)";
    }
    finish(r, o.finalized ? r.z : z0, t_start);
    return r;
  }

  // The Newton-KKT path from (z, λ) (newton_kkt.cpp). Returns true (and fills r) when it converged
  // strictly inside the bounds and, if certify, the KKT matrix has the inertia of a strict local minimum.
  bool newton(std::vector<double> z, std::vector<double> lam, int max_iter, bool certify, bool iterates_inside,
              const char* what, PlanResult& r, std::chrono::steady_clock::time_point t_start, bool damped = false) {
    detail::NewtonOutcome o = newton_kkt.solve(*tr, bounds, buf, std::move(z), std::move(lam), max_iter, certify,
                                               iterates_inside, opt.tol, opt.constr_viol_tol, damped);
    if (!o.ok()) {
      last_newton = std::move(o);
      return false;
    }
    r.status = PlanStatus::Solved;
    r.iterations = o.iterations;
    r.newton_kkt = true;
    r.inertia_certified = certify;  // checked by the path
    r.path = std::string("newton_") + what;
    r.message = std::string(what) + " Newton-KKT solve (no active inequality" +
                (certify ? ", KKT inertia certified" : "") + "), " + std::to_string(o.iterations) + " steps";
    r.z = std::move(o.z);
    r.z_lower.assign(r.z.size(), 0.0);
    r.z_upper.assign(r.z.size(), 0.0);
    r.lambda = std::move(o.lambda);
    finish(r, r.z, t_start);
    return true;
  }

  // The active-set continuation (NewtonKkt::solve_active_set) of a cold Newton attempt that converged
  // onto or beyond bounds. Accepted only with the certificate of every path (computed by finish():
  // KKT residual, inertia with the active bounds removed). Fills r on success.
  bool newton_active_set(detail::NewtonOutcome attempt, const char* start, PlanResult& r,
                         std::chrono::steady_clock::time_point t_start, bool damped = false) {
    constexpr int kRounds = 8;
    if (attempt.stop != detail::NewtonStop::ResultOnBound) return false;
    detail::NewtonOutcome o =
        newton_kkt.solve_active_set(*tr, bounds, buf, std::move(attempt), damped ? kDampedIter : opt.cold_newton_max_iter,
                                    kRounds, opt.tol, opt.constr_viol_tol, damped);
    if (!o.ok()) {
      last_newton = std::move(o);
      return false;
    }
    std::string message = "cold Newton-KKT solve with " + std::to_string(o.active) + " active bounds (active set from " +
                          start + "), " + std::to_string(o.iterations) + " steps";
    return accept_certified(std::move(o), "newton_active_set", std::move(message), r, t_start);
  }

  // A converged Newton-path outcome as the plan (path, message), with the certificate of every path
  // (finish(): KKT residual, inertia with the active bounds removed). Fills r when the inertia is
  // certified; otherwise last_newton says NotMinimum (with this attempt's iteration count).
  bool accept_certified(detail::NewtonOutcome o, const char* path, std::string message, PlanResult& r,
                        std::chrono::steady_clock::time_point t_start) {
    PlanResult a = new_result(r.q_start, r.q_end, r.tm);
    a.status = PlanStatus::Solved;
    a.iterations = o.iterations;
    a.newton_kkt = true;
    a.path = path;
    a.message = std::move(message);
    a.z = std::move(o.z);
    a.z_lower = std::move(o.z_lower);
    a.z_upper = std::move(o.z_upper);
    a.lambda = std::move(o.lambda);
    finish(a, a.z, t_start);  // certifies, inertia included (a.inertia_certified is false before)
    if (!a.inertia_certified) {
      // Not only the stop: solve() reports "... after <iterations> iterations" from last_newton, which
      // otherwise still held an earlier attempt's count.
      last_newton = detail::NewtonOutcome{};
      last_newton.stop = detail::NewtonStop::NotMinimum;
      last_newton.iterations = a.iterations;
      return false;
    }
    a.message += ", KKT inertia certified";
    r = std::move(a);
    return true;
  }

  // The interior-point attempt (InteriorPointKkt) from z0. Accepted only with the certificate of
  // every path (computed by finish(): KKT residual, inertia with the active bounds removed). Fills r on success.
  bool interior_point(std::vector<double> z0, const char* start, int max_iter, PlanResult& r,
                      std::chrono::steady_clock::time_point t_start) {
    detail::NewtonOutcome o =
        interior_point_kkt.solve(*tr, bounds, buf, std::move(z0), max_iter, opt.tol, opt.constr_viol_tol);
    if (!o.ok()) {
      last_newton = std::move(o);
      return false;
    }
    // Polish: the bounds active at the interior-point result (multiplier > 1e-6) pinned, Newton on
    // the KKT system (NewtonKkt::solve_active_set) - exact complementarity, no barrier offset.
    if (o.active > 0) {
      detail::NewtonOutcome p;
      p.stop = detail::NewtonStop::ResultOnBound;
      p.z = o.z;
      p.lambda = o.lambda;
      for (std::size_t j = 0; j < p.z.size(); ++j) {
        if (o.z_lower[j] > 1e-6) p.z[j] = bounds.x_l[j];
        if (o.z_upper[j] > 1e-6) p.z[j] = bounds.x_u[j];
      }
      detail::NewtonOutcome q = newton_kkt.solve_active_set(*tr, bounds, buf, std::move(p), opt.cold_newton_max_iter, 2,
                                                            opt.tol, opt.constr_viol_tol);
      if (q.ok()) {
        q.iterations += o.iterations;
        o = std::move(q);
      }
    }
    std::string message = std::string("cold interior-point solve on the banded KKT system from ") + start + ", " +
                          std::to_string(o.active) + " active bounds, " + std::to_string(o.iterations) + " iterations";
    return accept_certified(std::move(o), "newton_interior_point", std::move(message), r, t_start);
  }

  // The second start and the continuation of PlanOptions::second_start, after a cold first result.
  // only_from_scurve: a cold-Newton result that only its S-curve start reached (the start from eq. (33) failed):
  // Ipopt from eq. (33) is its second start, as for the damped Newton (measured, session 8: over 180 random moves
  // of seeds 14-19, 31 such results; on one, seed 16 move 10, Ipopt from eq. (33) is 1.7 % lower, at CasADi's
  // optimum; the 31 Ipopt solves cost 9 % of the set's time).
  PlanResult second_start(const JointVec<>& q0, const JointVec<>& q1, double tm, PlanResult first,
                          std::chrono::steady_clock::time_point t0, bool only_from_scurve = false) {
    if (!opt.second_start || opt.derivative_test != "none" || first.path == "precheck" ||
        first.status == PlanStatus::InvalidOption || first.status == PlanStatus::Timeout)
      return first;
    std::vector<double> zs = scurve_guess(q0, q1);
    clip_to_bounds(&zs);
    const double j_scurve = tr->objective(zs.data());
    const bool poor = first.ok() && first.objective > j_scurve;
    const bool always = first.ok() && opt.best_of_two_starts && !first.newton_kkt;
    // The damped Newton can end in another local minimum than Ipopt from eq. (33) (measured on one
    // random move of seed 15: 0.35 % above the reference's): its second start is Ipopt from eq. (33).
    const bool damped = first.ok() && opt.best_of_two_starts && (first.path == "newton_damped" || only_from_scurve);
    if (first.ok() && !poor && !always && !damped) return first;
    // After a failed first start the S-curve start is not tried; the continuation below runs at once.
    // Measured (session 7): on 45 failing moves (tm 1-1.8x the bang-bang estimate, N = 50) it rescued none
    // and cost a third of their time; at the feasibility edge (tm = min_motion_time, N = 20, 120 random
    // moves) it rescued 4 of 11 failing first starts, and the continuation rescues the same 4 without it.
    PlanResult second = first.ok() ? run(q0, q1, tm, damped ? default_guess(q0, q1) : zs, false, nullptr, t0)
                                   : PlanResult{};
    // Kept only if clearly better (the same optimum reached from both starts differs by round-off).
    if (second.ok() && (!first.ok() || second.objective < first.objective - 1e-9 * std::abs(first.objective))) {
      second.path = damped ? "ipopt" : "ipopt_scurve_start";
      second.message += std::string(damped ? " (second start from eq. (33)" : " (second start from the S-curve") +
                        ": the first start " +
                        (first.ok() ? "reached J = " + fmt(first.objective) + " J" +
                                          (poor ? ", above the S-curve guess's " + fmt(j_scurve) + " J" : "")
                                    : "ended " + std::string(to_string(first.status))) +
                        ")";
      return second;
    }
    if (first.ok()) {
      first.message += std::string(damped ? "; a second start from eq. (33) " : "; a second start from the S-curve ") +
                       (second.ok() ? "reached J = " + fmt(second.objective) + " J" : std::string("failed")) +
                       ", the first result is kept";
      first.solve_time = elapsed(t0);
      return first;
    }
    // Continuation: a longer tm first, then back down to tm in steps.
    // 1.5^k (k <= 3) reaches 3.4 tm in fewer failing solves than 1.3^k (k <= 4; a failing Ipopt solve
    // costs 2-4 times a successful one).
    constexpr double kStretch = 1.5;
    constexpr int kUp = 3, kDown = 3;
    // A step down from the previous plan stretched in time took 11-18 Ipopt iterations where it
    // succeeded (random moves of seed 14 and the test case, N = 20 and 50); where it fails, Ipopt runs
    // 170-300 iterations to its infeasibility verdict. 60 iterations end such a step above tm 3-5x
    // sooner (the search then stops there, as after any failed step).
    constexpr int kDownMaxIter = 60;
    double tm_hi = tm;
    PlanResult cur;
    for (int k = 0; k < kUp && !cur.ok(); ++k) {
      tm_hi *= kStretch;
      prepare(q0, q1, tm_hi);
      cur = run(q0, q1, tm_hi, default_guess(q0, q1), false, nullptr, t0);
    }
    std::string stopped;
    for (int j = 1; j <= kDown && cur.ok() && cur.tm != tm; ++j) {
      const double tj = j == kDown ? tm : tm_hi * std::pow(tm / tm_hi, static_cast<double>(j) / kDown);
      prepare(q0, q1, tj);
      // The last step, to tm itself, is not capped: its failure is the verdict.
      const int cap = j == kDown ? -1 : kDownMaxIter;
      PlanResult next = run(q0, q1, tj, stretched(model, cur, tj, opt.coulomb_width), false, nullptr, t0, cap);
      if (!next.ok()) {
        stopped = "; its step to tm = " + fmt(tj) + " s ended " + std::string(to_string(next.status)) + " after " +
                  std::to_string(next.iterations) + " iterations" +
                  (cap > 0 && next.status == PlanStatus::MaxIterations
                       ? " (the cap of a step above tm: " + std::to_string(cap) + ")"
                       : std::string());
        break;
      }
      cur = std::move(next);
    }
    if (cur.ok() && cur.tm == tm) {
      cur.path = "ipopt_continuation";
      cur.message += " (continuation in tm from " + fmt(tm_hi) + " s; the first start ended " +
                     std::string(to_string(first.status)) + ")";
      return cur;
    }
    prepare(q0, q1, tm);
    first.message += "; also by continuation from tm = " + fmt(tm_hi) + " s" + stopped;
    first.solve_time = elapsed(t0);
    return first;
  }

  // PlanOptions' limit rows for the transcription (issues 13 / 14).
  TranscriptionLimits limits() const {
    TranscriptionLimits l;
    l.max_current_rate = opt.max_current_rate;
    l.rms_rows = opt.rms_current_limit;
    for (int i = 0; i < 2; ++i) l.rms_current(i) = model.params().joints[static_cast<std::size_t>(i)].continuous_current;
    l.rms_rest = opt.duty_cycle_rest;
    return l;
  }

  void prepare(const JointVec<>& q0, const JointVec<>& q1, double tm) {
    check_endpoints(q0, q1, tm);
    if (!tr || tr->tm() != tm) tr.emplace(model, opt.segments, tm, opt.coulomb_width, limits());
    set_bounds(q0, q1);
  }
};

Planner::Planner(const ScaraModel& model, PlanOptions options)
    : impl_(std::make_unique<Impl>(model, std::move(options))) {}
Planner::~Planner() = default;
Planner::Planner(Planner&&) noexcept = default;
Planner& Planner::operator=(Planner&&) noexcept = default;
const ScaraModel& Planner::model() const noexcept { return impl_->model; }
const PlanOptions& Planner::options() const noexcept { return impl_->opt; }

PlanResult Planner::solve(const JointVec<>& q_start, const JointVec<>& q_end, double tm) {
  const auto t0 = std::chrono::steady_clock::now();
  impl_->prepare(q_start, q_end, tm);
  std::vector<double> z = impl_->default_guess(q_start, q_end);
  const PlanOptions& o = impl_->opt;
  if (o.cold_newton && o.derivative_test == "none" &&
      !(o.infeasible_precheck_factor > 0.0 &&
        tm < o.infeasible_precheck_factor * estimate_min_motion_time(impl_->model, q_start, q_end))) {
    PlanResult r = impl_->new_result(q_start, q_end, tm);
    std::vector<double> zc = z;
    impl_->clip_to_bounds(&zc);
    if (impl_->newton(zc, std::vector<double>(static_cast<std::size_t>(impl_->tr->num_constraints()), 0.0),
                      o.cold_newton_max_iter, true, false, "cold", r, t0))
      return impl_->second_start(q_start, q_end, tm, std::move(r), t0);
    detail::NewtonOutcome from_eq33 = std::move(impl_->last_newton);
    // From eq. (33)'s zero torques the linearization of the tanh Coulomb term is poor and Newton
    // often diverges; the S-curve guess (inverse-dynamics torques) is nearly feasible: try it too.
    std::vector<double> zs = impl_->scurve_guess(q_start, q_end);
    impl_->clip_to_bounds(&zs);
    if (impl_->newton(zs, std::vector<double>(static_cast<std::size_t>(impl_->tr->num_constraints()), 0.0),
                      o.cold_newton_max_iter, true, false, "cold", r, t0)) {
      r.message += " from the S-curve guess";
      return impl_->second_start(q_start, q_end, tm, std::move(r), t0, true);
    }
    detail::NewtonOutcome from_scurve = std::move(impl_->last_newton);
    std::string why = std::string("; Newton-KKT refused (from eq. (33): ") + detail::to_string(from_eq33.stop) +
                      ", from the S-curve: " + detail::to_string(from_scurve.stop);
    // A KKT point with bounds active: continue by an active-set iteration (eq. 33's end point first).
    const bool on_bound = from_eq33.stop == detail::NewtonStop::ResultOnBound ||
                          from_scurve.stop == detail::NewtonStop::ResultOnBound;
    if (impl_->newton_active_set(std::move(from_eq33), "eq. (33)", r, t0) ||
        impl_->newton_active_set(std::move(from_scurve), "the S-curve", r, t0))
      return impl_->second_start(q_start, q_end, tm, std::move(r), t0);
    if (on_bound) why += std::string("; active set: ") + detail::to_string(impl_->last_newton.stop);
    // A globalized iteration on the same banded KKT system: the interior-point method from the S-curve.
    // Not accepted from that one start alone while a second start can run: it ended in a worse local
    // minimum than Ipopt's on 4 of 60 random moves (up to +26 %). With MUMPS it is accepted when its start
    // from eq. (33) reaches the same objective (to 1e-6 relative; the lower kept); otherwise, and always
    // with the band solver, Ipopt from eq. (33) is the second start (below); only if that one fails is the
    // (certified) S-curve result returned alone.
    if (o.cold_interior_point) {
      PlanResult ri = impl_->new_result(q_start, q_end, tm);
      if (impl_->interior_point(impl_->scurve_guess(q_start, q_end), "the S-curve guess", Impl::kInteriorIter, r, t0)) {
        // With the band solver Ipopt from eq. (33) costs about what this check does when it converges, and
        // far less than its failures (23-122 iterations on 71 of 126 such moves, seeds 16-23): Ipopt is the
        // second start at once (below), which also keeps the lower of the two optima where the check
        // would have accepted the interior point's (measured over 240 random moves: 19 % less time, no
        // objective higher, 30 lower by 3e-8 to 5e-8 relative).
        const bool check = !(impl_->ipopt.uses_band() && o.second_start);
        if (check &&
            impl_->interior_point(impl_->default_guess(q_start, q_end), "eq. (33)", Impl::kInteriorCheckIter, ri, t0) &&
            std::abs(ri.objective - r.objective) <= 1e-6 * std::abs(r.objective)) {
          if (ri.objective < r.objective) r = std::move(ri);
          r.message += "; both starts (S-curve, eq. (33)) reached this objective";
          r.solve_time = Impl::elapsed(t0);
          return impl_->second_start(q_start, q_end, tm, std::move(r), t0);
        }
        why += std::string("; interior point: from eq. (33) ") +
               (!check ? std::string("not run (with the band solver Ipopt from eq. (33) is the second start)")
                : ri.ok() ? "J = " + fmt(ri.objective) + " J against " + fmt(r.objective) + " J from the S-curve"
                          : std::string(detail::to_string(impl_->last_newton.stop)) + " after " +
                                std::to_string(impl_->last_newton.iterations) + " iterations");
        if (o.second_start) {
          // The S-curve start is solved and certified, but the start from eq. (33) did not confirm it (or,
          // with the band solver, did not run).
          // Ipopt from eq. (33) is the second start (the damped Newton and Ipopt's own S-curve start
          // would repeat the S-curve's); the lowest objective is kept, Ipopt's on a tie (1e-9 relative),
          // each result with the certificate of its path (Ipopt's as on the Ipopt path).
          if (ri.ok() && ri.objective < r.objective) std::swap(r, ri);
          PlanResult ip = impl_->run(q_start, q_end, tm, std::move(z), false, nullptr, t0);
          if (ip.ok() && ip.objective <= r.objective + 1e-9 * std::abs(r.objective)) {
            ip.message += "; the interior point reached J = " + fmt(r.objective) + " J" + why + ")";
            ip.solve_time = Impl::elapsed(t0);
            return ip;
          }
          r.message += "; Ipopt from eq. (33) " +
                       (ip.ok() ? "reached J = " + fmt(ip.objective) + " J, the interior-point result is kept"
                                : "ended " + std::string(to_string(ip.status))) +
                       why + ")";
          r.solve_time = Impl::elapsed(t0);
          return r;
        }
        r = impl_->new_result(q_start, q_end, tm);
      } else {
        why += std::string("; interior point: ") + detail::to_string(impl_->last_newton.stop);
      }
    }
    // Full Newton steps diverged: a damped Newton (backtracking on the KKT residual) from the S-curve,
    // then its active-set continuation.
    std::vector<double> zd = impl_->scurve_guess(q_start, q_end);
    impl_->clip_to_bounds(&zd);
    if (impl_->newton(std::move(zd), std::vector<double>(static_cast<std::size_t>(impl_->tr->num_constraints()), 0.0),
                      Impl::kDampedIter, true, false, "damped", r, t0, true) ||
        impl_->newton_active_set(std::move(impl_->last_newton), "a damped Newton from the S-curve", r, t0, true))
      return impl_->second_start(q_start, q_end, tm, std::move(r), t0);
    why += std::string("; damped: ") + detail::to_string(impl_->last_newton.stop);
    why += ")";
    PlanResult res =
        impl_->second_start(q_start, q_end, tm, impl_->run(q_start, q_end, tm, std::move(z), false, nullptr, t0), t0);
    res.message += why;
    return res;
  }
  return impl_->second_start(q_start, q_end, tm, impl_->run(q_start, q_end, tm, std::move(z), false, nullptr, t0),
                             t0);
}

PlanResult Planner::solve(const JointVec<>& q_start, const JointVec<>& q_end, double tm,
                          const CollocationPoints& guess) {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = impl_->opt.segments;
  if (guess.segments() != n || guess.x_knot.rows() != n + 1 || guess.u_knot.rows() != n + 1 ||
      guess.u_mid.rows() != n)
    fail("guess.segments", guess.segments(), "= options.segments (" + std::to_string(n) + ") with N+1 knots");
  impl_->prepare(q_start, q_end, tm);
  std::vector<double> z = z_from_points(guess);
  for (double v : z)
    if (!std::isfinite(v)) fail("guess (an entry)", v, "finite");
  return impl_->run(q_start, q_end, tm, std::move(z), false, nullptr, t0);
}

PlanResult Planner::solve_warm(const JointVec<>& q_start, const JointVec<>& q_end, double tm,
                               const PlanResult& previous) {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = impl_->opt.segments;
  if (previous.segments != n || previous.points.segments() != n)
    fail("warm_start.segments", previous.segments, "= options.segments (" + std::to_string(n) + ")");
  impl_->prepare(q_start, q_end, tm);
  std::vector<double> z = z_from_points(previous.points);
  const HermiteSimpson& tr = *impl_->tr;
  const JointVec<> d0 = q_start - previous.q_start, d1 = q_end - previous.q_end;
  for (int p = 0; p < tr.num_points(); ++p) {
    const double s = tr.time(p) / tr.tm();
    for (int i = 0; i < 2; ++i) z[static_cast<std::size_t>(kV * p + i)] += (1.0 - s) * d0(i) + s * d1(i);
  }
  const bool have_mult = previous.lambda.size() == static_cast<std::size_t>(tr.num_constraints()) &&
                         previous.z_lower.size() == z.size() && previous.z_upper.size() == z.size();
  if (impl_->opt.warm_newton && have_mult && previous.ok() && previous.tm == tm) {
    PlanResult r = impl_->new_result(q_start, q_end, tm);
    // Only when the previous plan had no active inequality (free variables; fixed ones are parameters).
    bool inactive = true;
    for (std::size_t j = 0; j < z.size() && inactive; ++j)
      if (!impl_->bounds.fixed(j) &&
          (std::abs(previous.z_lower[j]) > 1e-6 || std::abs(previous.z_upper[j]) > 1e-6))
        inactive = false;
    for (std::size_t i = static_cast<std::size_t>(tr.num_defects()); i < previous.lambda.size() && inactive; ++i)
      if (std::abs(previous.lambda[i]) > 1e-6) inactive = false;  // an active limit row (rate, RMS)
    if (inactive && impl_->newton(z, previous.lambda, impl_->opt.warm_newton_max_iter, impl_->opt.warm_newton_certify, true,
                                  "warm", r, t0))
      return r;
  }
  return impl_->run(q_start, q_end, tm, std::move(z), have_mult, &previous, t0);
}


}  // namespace ddscara::planner
