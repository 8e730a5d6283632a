#pragma once
//! Not real-time: allocates (Ipopt NLP, sparse Jacobian/Hessian buffers, result vectors); offline.
//! Minimum-copper-loss point-to-point planner (Liu et al. 2024, Section IV): Hermite-Simpson
//! direct collocation (hermite_simpson.hpp) solved by Ipopt with exact sparse derivatives.
//!
//! Problem for a move q_start -> q_end in a fixed motion time tm:
//!   minimize   J = ∫_0^tm k_phase Σ_i R_i (τ_i / Kt_i)² dt                       eq. (29)
//!   subject to ẋ = f(x, τ) (forward dynamics, eqs. 21-22 / 26-28)
//!              x(0) = (q_start, 0), x(tm) = (q_end, 0)                              eq. (30)
//!              q_start,i - b Δ_i <= θ_i <= q_start,i + b Δ_i, b = 2, Δ_i = |q_end,i - q_start,i|  eq. (31),
//!                intersected with the robot's joint limits [position_min, position_max]
//!              -τmax_i <= τ_i <= τmax_i                                             eq. (32)
//! Eq. (31) as printed centres the box on the start point; we keep that (it contains the whole
//! straight-line move because b = 2 >= 1). Initial guess eq. (33) (linear positions, zero rates
//! and torques), a user guess, or a previous solution (warm start).
//!
//! Configuration code: constructors and solve() throw ConfigError on bad input (non-finite or
//! out-of-limit end points, tm <= 0, segments < 2, bad options). A problem without a solution is not
//! an exception: it comes back as PlanStatus::Infeasible with a reason.

#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>
#include <ddscara/planner/collocation_trajectory.hpp>
#include <ddscara/planner/plan_status.hpp>

#include <Eigen/Core>

#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace ddscara::planner {

//! Options of the planner. Ipopt options not listed here can be passed through the three maps.
struct PlanOptions {
  int segments{50};                 ///< N, uniform Hermite-Simpson segments (>= 2).
  double coulomb_width{0.1};        ///< Coulomb smoothing: Fc tanh(N θ̇ / width) [rad/s, motor side] (> 0).
  double state_box_factor{2.0};     ///< b of eq. (31): θ_i in q_start,i ± b Δ_i [-] (>= 1).
  bool joint_limits{true};          ///< Also bound θ by the robot's position_min/position_max.
  double tol{1e-9};                 ///< Ipopt `tol` (scaled NLP error) [-].
  double constr_viol_tol{1e-9};     ///< Ipopt `constr_viol_tol`: max absolute defect accepted [rad, rad/s].
  int max_iter{300};                ///< Ipopt `max_iter`.
  double max_cpu_time{60.0};        ///< Ipopt `max_cpu_time` [s].
  //! Ipopt's linear solver: "band" (default: our banded Bunch-Kaufman LDLᵀ with reverse Cuthill-McKee
  //! ordering, src/planner/band_ldlt.hpp, through Ipopt's MA27 interface: Ipopt `linear_solver ma27`,
  //! `linear_system_scaling none`; its solves take no lock) or "mumps" (MUMPS 5.5, the reference; its solves
  //! are serialized by one process-wide lock). With rms_current_limit Ipopt always uses MUMPS (the RMS rows
  //! couple every point: no ordering makes that KKT matrix banded). Case-insensitive; anything else ("ma27", "ma97", ...) is rejected.
  std::string linear_solver{"band"};
  int print_level{0};               ///< Ipopt `print_level` (0 = silent, 5 = Ipopt's default log).
  std::string hessian_approximation{"exact"};  ///< "exact" (default) or "limited-memory".
  //! "none" (default), "first-order" or "second-order": run Ipopt's derivative checker at the
  //! starting point; the result's derivative_check_errors reports what it found.
  std::string derivative_test{"none"};
  //! Pre-check: return Infeasible without calling Ipopt when tm < factor * estimated_min_tm
  //! (see estimate_min_motion_time). 0 disables the pre-check.
  double infeasible_precheck_factor{0.5};
  //! Warm re-solves first try Newton's method on the KKT conditions of the equality-constrained
  //! problem (∇f + Jᵀλ = 0, g = 0, boundary states fixed) from the previous solution, accepted only
  //! when the previous plan had no active inequality (bound multipliers ~ 0), every iterate stays
  //! strictly inside the bounds and the KKT residuals reach tol / constr_viol_tol within
  //! warm_newton_max_iter steps. Otherwise (or when false) Ipopt's warm start runs.
  bool warm_newton{true};
  int warm_newton_max_iter{6};  ///< Newton steps before falling back to Ipopt.
  //! Also certify a warm Newton result by the inertia of its KKT matrix (see cold_newton); off by
  //! default: the previous plan was a certified minimum and the end points moved little.
  bool warm_newton_certify{false};
  //! Cold solves first try the same Newton-KKT iteration (λ = 0, at most cold_newton_max_iter
  //! steps) from eq. (33), then from the S-curve guess (see second_start). The iterates may leave the
  //! bounds; the result is accepted only if it lies strictly inside every bound (so no inequality is
  //! active and it is a KKT point of the bounded problem), the KKT residuals meet tol /
  //! constr_viol_tol, and the KKT matrix has the inertia of a strict local minimum (exactly m
  //! negative eigenvalues: reduced Hessian positive definite), computed by a symmetric indefinite
  //! factorization (see PlanResult::inertia_certified). Otherwise Ipopt solves from eq. (33) as usual.
  bool cold_newton{true};
  int cold_newton_max_iter{10};  ///< Newton steps before falling back to Ipopt.
  //! With cold_newton: when the Newton-KKT attempts (both starts, the active-set continuation) are
  //! refused, a primal-dual interior-point iteration on the same banded KKT system runs from the
  //! S-curve guess and then from eq. (33) (log barrier on the bounds of eqs. 31-32, filter line search,
  //! curvature regularization; docs/planner.md), with the certificate of every path (KKT residual, KKT
  //! inertia with the active bounds removed); path "newton_interior_point". When Ipopt runs the band
  //! linear solver (the default, not with rms_current_limit) and with second_start, Ipopt from eq. (33) is then the second start at once (it costs
  //! about what the interior point's own start from eq. (33) costs): the lowest objective is kept, Ipopt's
  //! on a tie (1e-9 relative; path "ipopt"). With "mumps", when both interior-point starts reach the
  //! same objective (1e-6 relative) the plan is accepted at once; when the S-curve start converges and
  //! the start from eq. (33) does not reach its objective, Ipopt from eq. (33) is the second start as above.
  //! Either way neither the damped Newton nor Ipopt's own S-curve start runs then. When the S-curve start does not
  //! converge, the damped Newton, then Ipopt, run as before.
  bool cold_interior_point{true};
  //! Cold solves whose objective is above that of the S-curve guess (a poor local optimum: the
  //! minimum-loss move should be well below the S-curve) are re-solved from a second guess, the S-curve
  //! of Table 5 (α = β = 0.2) with inverse-dynamics torques; the better result is kept. Cold solves that
  //! fail go to continuation in tm (solve at 1.5^k tm, k <= 3, until a plan is found, then step back down
  //! to tm in 3 geometric steps, each started from the previous solution stretched in time, the steps
  //! above tm at most 60 Ipopt iterations) before a failure such as Infeasible is reported (the S-curve
  //! start is not tried after a failure: the continuation rescued every move it did; docs/planner.md).
  //! False: one start from eq. (33) only.
  bool second_start{true};
  //! With second_start: a cold solve that Ipopt produced (not the certified Newton path) is always
  //! solved again from the S-curve guess and the lower objective kept (Ipopt 3.11 from eq. 33 ends in a
  //! slightly worse local optimum than the reference on some moves, measured 7e-5 and 3e-4 relative;
  //! from the S-curve it reaches the reference's). Costs a second Ipopt solve (about 60 % of the first).
  //! Not after a converged interior-point S-curve start (cold_interior_point), which is that start.
  //! A certified Newton result that only the damped Newton or the S-curve start reached (the start from eq. 33
  //! failed) gets Ipopt from eq. (33) as its second start instead.
  bool best_of_two_starts{true};
  // ---- limits beyond the seed's eqs. (30)-(32) (issues 13 and 14); all off by default ----
  //! Smooth boundaries (issue 13): the motor currents (torques) are zero at the start and the end of
  //! the move, τ(0) = τ(tm) = 0, as fixed variables like the boundary states of eq. (30).
  bool zero_boundary_current{false};
  //! |di_i/dt| limit [A/s] on the planned current i = τ / Kt (eq. 25) of both axes; 0 or +inf: off.
  //! Holds on the whole quadratic torque interpolant, not only at the points (hermite_simpson.hpp).
  double max_current_rate{0.0};
  //! Thermal limit (issue 14): ∫_move i_i² dt <= Ic_i² (tm + duty_cycle_rest) per axis, Ic_i = the
  //! robot's joints[i].continuous_current: the RMS current over the move and the rest that follows it
  //! (zero current) is at most the continuous current. plan_sequence uses its own rest for every move.
  bool rms_current_limit{false};
  double duty_cycle_rest{0.0};  ///< Rest [s] after each move in the RMS duty cycle (0 .. 3600).
  //! Peak-current limit: |τ_i| <= min(torque_limit_i (eq. 32), Kt_i · joints[i].peak_current).
  bool peak_current_limit{false};
  //! Extra Ipopt options (passed as is; refused: a linear_solver other than mumps, a linear_system_scaling
  //! other than none / slack-based).
  std::map<std::string, std::string> ipopt_string_options;
  std::map<std::string, int> ipopt_int_options;
  std::map<std::string, double> ipopt_num_options;

  //! Checks every field (ConfigError naming the field, the value and the limit).
  void validate() const;
};

//! Knot and midpoint states and controls of a Hermite-Simpson solution (or of a user guess).
struct CollocationPoints {
  CollocationTrajectory::StateMatrix x_knot;    ///< (N+1) x 4: θ1, θ2 [rad], θ̇1, θ̇2 [rad/s].
  CollocationTrajectory::ControlMatrix u_knot;  ///< (N+1) x 2: τ1, τ2 [N·m].
  CollocationTrajectory::StateMatrix x_mid;     ///< N x 4, at t_k + h/2.
  CollocationTrajectory::ControlMatrix u_mid;   ///< N x 2.
  int segments() const noexcept { return static_cast<int>(x_mid.rows()); }
};

//! Result of a plan. Always complete: on failure the status says why and the points hold the
//! last iterate (or the initial guess when Ipopt was not run).
struct PlanResult {
  PlanStatus status{PlanStatus::InternalError};
  std::string message;          ///< Human-readable detail (Ipopt's return code, infeasibility reason).
  int iterations{0};            ///< Ipopt iterations.
  double solve_time{0.0};       ///< Wall time of the whole solve() call, setup included [s].
  double ipopt_time{0.0};       ///< Wall time inside Ipopt's OptimizeTNLP/ReOptimizeTNLP [s].
  double objective{0.0};        ///< J of eq. (29) by the transcription's Simpson rule [J].
  JointVec<> loss_per_axis{JointVec<>::Zero()};  ///< [J].
  double tm{0.0};               ///< Motion time [s].
  int segments{0};              ///< N.
  JointVec<> q_start{JointVec<>::Zero()}, q_end{JointVec<>::Zero()};  ///< [rad].
  CollocationPoints points;     ///< Knot and midpoint states and controls.
  double max_defect{0.0};       ///< Largest |constraint| of the transcription [rad, rad/s].
  double max_bound_violation{0.0};  ///< Largest violation of a variable bound [rad, rad/s, N·m].
  //! Largest violation of a limit row (PlanOptions::max_current_rate [A/s], rms_current_limit [A²·s]);
  //! 0 when none is set.
  double max_limit_violation{0.0};
  double estimated_min_tm{std::numeric_limits<double>::quiet_NaN()};  ///< Estimate of the shortest
                                                    ///< feasible tm [s] (set when status is Infeasible).
  int derivative_check_errors{-1};  ///< Errors found by Ipopt's derivative checker (-1: not run).
  bool newton_kkt{false};       ///< True when a Newton-KKT path (warm or cold) produced this plan (no Ipopt call);
                                ///< iterations then counts Newton steps.
  //! Which path produced the plan: "newton_cold", "newton_active_set" (cold Newton-KKT with active
  //! bounds pinned, an active-set iteration), "newton_damped" (cold Newton-KKT with a line search),
  //! "newton_warm", "ipopt" (from eq. 33 or the user's guess), "ipopt_warm", "ipopt_scurve_start"
  //! (second start), "ipopt_continuation" (continuation in tm), "precheck" (infeasible by the
  //! pre-check, nothing solved). When a cold plan is not a Newton-KKT one, the message says why each
  //! Newton-KKT attempt was refused.
  std::string path;
  //! Certificate of a successful plan, computed the same way whatever path produced it: the KKT
  //! residual max_j |∂J/∂z_j + (Jᵀλ)_j - z_L,j + z_U,j| over the variables that are not fixed (NaN on
  //! failure) [units of the objective gradient], and whether the KKT matrix over the free variables
  //! (fixed ones and bounds with a multiplier > 1e-6 removed) has the inertia of a strict local minimum
  //! (exactly m negative eigenvalues; the banded Bunch-Kaufman LDLᵀ of src/planner/band_ldlt.hpp after a
  //! reverse Cuthill-McKee ordering, MUMPS' LDLᵀ where that one is undecided). The inertia is not computed for a warm Newton-KKT
  //! plan unless warm_newton_certify (false then).
  double kkt_residual{std::numeric_limits<double>::quiet_NaN()};
  bool inertia_certified{false};
  // Multipliers for a warm start (Ipopt's z_L, z_U, λ at the last iterate).
  std::vector<double> z, z_lower, z_upper, lambda;
  double coulomb_width{0.1};    ///< The smoothing width the plan was computed with [rad/s, motor side].

  bool ok() const noexcept { return succeeded(status); }
  //! Times [s] of the 2N+1 collocation points (knot, midpoint, knot, ...).
  std::vector<double> times() const;
  //! The interpolant (cubic Hermite states, quadratic controls); needs the model for the knot
  //! accelerations f(x_k, τ_k).
  CollocationTrajectory trajectory(const ScaraModel& model) const;
};

//! Cheap estimate of the shortest feasible motion time [s] for q_start -> q_end: each joint does a
//! bang-bang rest-to-rest move, 2 sqrt(Δ_i / a_max,i), with a_max,i the largest |θ̈_i| that the torque
//! limits can produce at rest, |(M + diag(J N²))^-1 N τ|_i maximized over the torque box and over θ2
//! between the end points. Ignores friction (which slows) and the velocity terms (which can help),
//! so it is an estimate, not a bound.
double estimate_min_motion_time(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end);

//! Shortest motion time [s] for q_start -> q_end found by a bracketing search on feasibility (issue
//! 14 item 6; the bang-bang estimate above is 1.2-3x optimistic): from the estimate, tm grows by 1.5x
//! until a plan is found, then (or, when the estimate itself is feasible, after stepping down by 1.25x
//! until a plan fails) bisects geometrically, each trial started from the last feasible plan stretched
//! in time, until the bracket [infeasible, feasible] is within rel_tol. Returns the feasible end: a plan
//! with these options at the returned tm succeeds. "Infeasible" is the planner's verdict (a local
//! solver), so the value is an upper bound on the true minimum up to that. NaN when no tm up to 1.5^12
//! x the estimate is feasible; 0 for q_start == q_end. Options as for plan_ptp (segments, limits,
//! tolerances; second_start is not used inside the search). Throws ConfigError on bad input
//! (rel_tol must be in [1e-4, 0.5]).
double min_motion_time(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end,
                       const PlanOptions& options = {}, double rel_tol = 0.01);

//! A reusable planner for one arm and one set of options. Keeps its Ipopt application (options
//! parsed once) and re-uses Ipopt's symbolic structures between solves of the same size.
class Planner {
 public:
  //! Throws ConfigError on bad options.
  Planner(const ScaraModel& model, PlanOptions options = {});
  ~Planner();
  Planner(Planner&&) noexcept;
  Planner& operator=(Planner&&) noexcept;
  Planner(const Planner&) = delete;
  Planner& operator=(const Planner&) = delete;

  const ScaraModel& model() const noexcept;
  const PlanOptions& options() const noexcept;

  //! Plans q_start -> q_end [rad] in tm [s] from eq. (33)'s guess.
  PlanResult solve(const JointVec<>& q_start, const JointVec<>& q_end, double tm);
  //! Same, from a user guess (sizes must match options().segments).
  PlanResult solve(const JointVec<>& q_start, const JointVec<>& q_end, double tm, const CollocationPoints& guess);
  //! Warm start from a previous plan with the same segment count: its points, shifted to the new end
  //! points (θ += (1 - t/tm) δq_start + (t/tm) δq_end), and its multipliers.
  PlanResult solve_warm(const JointVec<>& q_start, const JointVec<>& q_end, double tm, const PlanResult& previous);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

//! One-shot convenience: Planner(model, options).solve(...) (or solve_warm when warm_start != nullptr).
PlanResult plan_ptp(const ScaraModel& model, const JointVec<>& q_start, const JointVec<>& q_end, double tm,
                    const PlanOptions& options = {}, const PlanResult* warm_start = nullptr);

//! Cartesian end points [m]: inverse kinematics with the given elbow branch (+1: θ2 >= 0). Throws
//! ConfigError when a point is unreachable (naming the point, its radius and the workspace annulus).
PlanResult plan_ptp_xy(const ScaraModel& model, const PlanarVec<>& p_start, const PlanarVec<>& p_end, double tm,
                       int elbow = +1, const PlanOptions& options = {});

//! A multi-move task: moves between successive waypoints, each followed by a rest (the square of Fig. 15).
struct SequencePlan {
  std::vector<PlanResult> moves;      ///< One plan per move.
  TrajectorySequence trajectory;      ///< move, rest, move, rest, ... (planned interpolants).
  TrajectorySequence scurve;          ///< The same task with S-curve moves (α, β given).
  std::vector<JointVec<>> scurve_loss_per_move;  ///< Per move, per axis [J] (copper_loss, same Coulomb width).
  JointVec<> loss_per_axis{JointVec<>::Zero()};         ///< Σ over planned moves [J] (transcription).
  JointVec<> scurve_loss_per_axis{JointVec<>::Zero()};  ///< Σ over S-curve moves [J].
  PlanStatus status{PlanStatus::Solved};  ///< Solved only if every move succeeded; else the first failure.
  double solve_time{0.0};             ///< Σ of the moves' solve times [s].
  bool ok() const noexcept { return succeeded(status); }
};

//! Plans waypoints[0] -> waypoints[1] -> ... [rad], each move in tm [s], each followed by a rest [s]
//! (rests hold position, zero loss in eq. 29 because no torque is needed at rest on a horizontal
//! arm). Each move is planned from eq. (33)'s guess (moves differ too much for a warm start). The S-curve
//! comparison uses ScurveTrajectory(α, β) (Table 5: α = β = 0.2). Throws ConfigError for fewer than
//! two waypoints or a negative rest.
SequencePlan plan_sequence(const ScaraModel& model, const std::vector<JointVec<>>& waypoints, double tm,
                           double rest = 0.1, const PlanOptions& options = {}, double scurve_alpha = 0.2,
                           double scurve_beta = 0.2);

}  // namespace ddscara::planner
