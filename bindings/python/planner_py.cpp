// Bindings of ddscara::planner: plan_ptp, plan_sequence, PlanOptions, PlanResult, PlanStatus.
#include "pickle_py.hpp"
#include "py_cancel.hpp"
#include "py_common.hpp"

#include <ddscara/core/trajectory.hpp>
#include <ddscara/planner/loss_time_front.hpp>
#include <ddscara/planner/planner.hpp>

#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <array>
#include <mutex>
#include <optional>
#include <string>

namespace ddscara::python {
namespace {

using namespace ddscara::planner;  // NOLINT: binding source only
using Pair = std::array<double, 2>;

JointVec<> jv(const Pair& p) { return JointVec<>(p[0], p[1]); }

//! A plan plus its interpolant (built once with the robot's model).
struct PyPlan {
  PlanResult result;
  CollocationTrajectory trajectory;
};

PyPlan make_plan(const ScaraModel& m, PlanResult res) {
  CollocationTrajectory tr = res.trajectory(m);
  return PyPlan{std::move(res), std::move(tr)};
}
PyPlan make_plan(const Robot& r, PlanResult res) { return make_plan(r.model(), std::move(res)); }

//! A reusable planner (one Ipopt application, one transcription) for Python. A Planner is one
//! object with state: calls on the same object from several threads take turns (this mutex);
//! different objects run in parallel (with linear_solver "mumps" or rms_current_limit, up to the planner's
//! process-wide MUMPS lock).
struct PyPlanner {
  PyPlanner(const Robot& r, const PlanOptions& o) : planner(r.model(), o) {}
  Planner planner;
  std::mutex mutex;
};

PlanOptions resolve_options(const std::optional<PlanOptions>& options, std::optional<int> segments) {
  PlanOptions o = options.value_or(PlanOptions{});
  if (segments) o.segments = *segments;
  return o;
}

Eigen::MatrixXd stack_states(const PlanResult& r, int first, int count) {
  // All 2N+1 points in time order, columns [first, first + count) of (θ1, θ2, θ̇1, θ̇2, τ1, τ2).
  const int n = r.points.segments();
  Eigen::MatrixXd out(2 * n + 1, count);
  for (int p = 0; p < 2 * n + 1; ++p) {
    const int k = p / 2;
    for (int c = 0; c < count; ++c) {
      const int j = first + c;
      double v = 0.0;
      if (j < 4) {
        v = p % 2 == 0 ? r.points.x_knot(k, j) : r.points.x_mid(k, j);
      } else {
        v = p % 2 == 0 ? r.points.u_knot(k, j - 4) : r.points.u_mid(k, j - 4);
      }
      out(p, c) = v;
    }
  }
  return out;
}

constexpr auto kPlanOptionFields = std::make_tuple(
    &PlanOptions::segments, &PlanOptions::coulomb_width, &PlanOptions::state_box_factor, &PlanOptions::joint_limits,
    &PlanOptions::tol, &PlanOptions::constr_viol_tol, &PlanOptions::max_iter, &PlanOptions::max_cpu_time,
    &PlanOptions::linear_solver, &PlanOptions::print_level, &PlanOptions::hessian_approximation,
    &PlanOptions::derivative_test, &PlanOptions::infeasible_precheck_factor, &PlanOptions::warm_newton,
    &PlanOptions::warm_newton_max_iter, &PlanOptions::warm_newton_certify, &PlanOptions::cold_newton,
    &PlanOptions::cold_newton_max_iter, &PlanOptions::cold_interior_point, &PlanOptions::second_start, &PlanOptions::best_of_two_starts,
    &PlanOptions::zero_boundary_current, &PlanOptions::max_current_rate, &PlanOptions::rms_current_limit,
    &PlanOptions::duty_cycle_rest, &PlanOptions::peak_current_limit, &PlanOptions::ipopt_string_options, &PlanOptions::ipopt_int_options,
    &PlanOptions::ipopt_num_options);

// Every PlanResult field but `points` (its four matrices follow it in the state tuple).
constexpr auto kPlanResultFields = std::make_tuple(
    &PlanResult::status, &PlanResult::message, &PlanResult::iterations, &PlanResult::solve_time,
    &PlanResult::ipopt_time, &PlanResult::objective, &PlanResult::loss_per_axis, &PlanResult::tm,
    &PlanResult::segments, &PlanResult::q_start, &PlanResult::q_end, &PlanResult::max_defect,
    &PlanResult::max_bound_violation, &PlanResult::estimated_min_tm, &PlanResult::derivative_check_errors,
    &PlanResult::newton_kkt, &PlanResult::path, &PlanResult::kkt_residual,
    &PlanResult::inertia_certified, &PlanResult::z, &PlanResult::z_lower, &PlanResult::z_upper, &PlanResult::lambda,
    &PlanResult::coulomb_width, &PlanResult::max_limit_violation);

py::tuple trajectory_state(const CollocationTrajectory& t) {
  return py::make_tuple(kPickleVersion, t.duration(), t.x_knot(), t.a_knot(), t.u_knot(), t.u_mid());
}

CollocationTrajectory trajectory_from_state(const py::tuple& t) {
  check_state(t, 5, "CollocationTrajectory");
  const auto u_mid = t[5].cast<CollocationTrajectory::ControlMatrix>();
  if (u_mid.rows() == 0) return CollocationTrajectory{};  // a default (empty) interpolant
  return CollocationTrajectory(t[1].cast<double>(), t[2].cast<CollocationTrajectory::StateMatrix>(),
                               t[3].cast<CollocationTrajectory::ControlMatrix>(),
                               t[4].cast<CollocationTrajectory::ControlMatrix>(), u_mid);
}

// (result fields..., points x_knot, u_knot, x_mid, u_mid, interpolant state): the interpolant is
// stored, not rebuilt, so unpickling needs no robot and gives back the same numbers.
py::tuple plan_state(const PyPlan& p) {
  const py::tuple fields = state_of(p.result, kPlanResultFields);
  const CollocationPoints& c = p.result.points;
  return py::make_tuple(fields, c.x_knot, c.u_knot, c.x_mid, c.u_mid, trajectory_state(p.trajectory));
}

PyPlan plan_from_state(const py::tuple& t) {
  if (t.size() != 6) throw py::value_error("cannot unpickle Plan: state has " + std::to_string(t.size()) +
                                           " entries, expected 6; it was pickled by another ddscara version");
  PyPlan p;
  p.result = from_state<PlanResult>(t[0].cast<py::tuple>(), kPlanResultFields, "Plan");
  p.result.points.x_knot = t[1].cast<CollocationTrajectory::StateMatrix>();
  p.result.points.u_knot = t[2].cast<CollocationTrajectory::ControlMatrix>();
  p.result.points.x_mid = t[3].cast<CollocationTrajectory::StateMatrix>();
  p.result.points.u_mid = t[4].cast<CollocationTrajectory::ControlMatrix>();
  p.trajectory = trajectory_from_state(t[5].cast<py::tuple>());
  return p;
}

}  // namespace

void define_planner(py::module_& m) {
  py::enum_<PlanStatus>(m, "PlanStatus", "Outcome of a plan (Ipopt return codes mapped; negative = failure).")
      .value("Solved", PlanStatus::Solved)
      .value("SolvedAcceptable", PlanStatus::SolvedAcceptable)
      .value("Infeasible", PlanStatus::Infeasible)
      .value("MaxIterations", PlanStatus::MaxIterations)
      .value("Timeout", PlanStatus::Timeout)
      .value("NumericalFailure", PlanStatus::NumericalFailure)
      .value("NanDetected", PlanStatus::NanDetected)
      .value("InvalidOption", PlanStatus::InvalidOption)
      .value("InternalError", PlanStatus::InternalError)
      .def("__str__", [](PlanStatus s) { return std::string(to_string(s)); });

  py::class_<PlanOptions>(m, "PlanOptions", "Options of the minimum-copper-loss planner (see docs/planner.md).")
      .def(py::init<>())
      .def_readwrite("segments", &PlanOptions::segments, "N uniform Hermite-Simpson segments (>= 2)")
      .def_readwrite("coulomb_width", &PlanOptions::coulomb_width,
                     "Coulomb smoothing Fc tanh(N θ̇ / width) [rad/s, motor side]")
      .def_readwrite("state_box_factor", &PlanOptions::state_box_factor, "b of eq. (31) (2 in the paper)")
      .def_readwrite("joint_limits", &PlanOptions::joint_limits, "Also apply the robot's joint limits")
      .def_readwrite("tol", &PlanOptions::tol, "Ipopt tol")
      .def_readwrite("constr_viol_tol", &PlanOptions::constr_viol_tol, "Ipopt constr_viol_tol")
      .def_readwrite("max_iter", &PlanOptions::max_iter, "Ipopt max_iter")
      .def_readwrite("max_cpu_time", &PlanOptions::max_cpu_time, "Ipopt max_cpu_time [s]")
      .def_readwrite("linear_solver", &PlanOptions::linear_solver,
                     "Ipopt's linear solver: \"band\" (default: the banded LDLᵀ of src/planner/band_ldlt.hpp "
                     "behind Ipopt's MA27 interface, no lock) or \"mumps\" (MUMPS 5.5, the reference; serialized)")
      .def_readwrite("print_level", &PlanOptions::print_level, "Ipopt print_level")
      .def_readwrite("hessian_approximation", &PlanOptions::hessian_approximation, "exact or limited-memory")
      .def_readwrite("derivative_test", &PlanOptions::derivative_test, "none, first-order, second-order")
      .def_readwrite("warm_newton", &PlanOptions::warm_newton,
                     "Warm re-solves try Newton on the KKT conditions first (no active inequality)")
      .def_readwrite("warm_newton_max_iter", &PlanOptions::warm_newton_max_iter)
      .def_readwrite("warm_newton_certify", &PlanOptions::warm_newton_certify)
      .def_readwrite("cold_newton", &PlanOptions::cold_newton,
                     "Cold solves try Newton-KKT from eq. (33) first, accepted with a KKT-inertia certificate")
      .def_readwrite("cold_newton_max_iter", &PlanOptions::cold_newton_max_iter)
      .def_readwrite("cold_interior_point", &PlanOptions::cold_interior_point,
                     "With cold_newton: a primal-dual interior-point iteration on the banded KKT system when the "
                     "Newton-KKT attempts are refused (path newton_interior_point), before Ipopt; when its start "
                     "from eq. (33) does not confirm the S-curve start's objective, Ipopt from eq. (33) is the "
                     "second start and the lower objective is kept")
      .def_readwrite("best_of_two_starts", &PlanOptions::best_of_two_starts,
                     "With second_start: an Ipopt-produced cold plan is also solved from the S-curve guess, the "
                     "lower objective kept (not after a converged interior-point S-curve start, which is that start)")
      .def_readwrite("second_start", &PlanOptions::second_start,
                     "A failed or poor cold solve (objective above the S-curve guess's) is re-solved from the "
                     "S-curve, then by continuation in tm, before a failure is reported")
      .def_readwrite("infeasible_precheck_factor", &PlanOptions::infeasible_precheck_factor,
                     "Infeasible without Ipopt when tm < factor * estimated minimum tm (0 disables)")
      .def_readwrite("zero_boundary_current", &PlanOptions::zero_boundary_current,
                     "Smooth boundaries: the motor currents are zero at the start and the end of the move")
      .def_readwrite("max_current_rate", &PlanOptions::max_current_rate,
                     "|di/dt| limit on both axes [A/s] on the whole torque interpolant; 0 or inf: off")
      .def_readwrite("rms_current_limit", &PlanOptions::rms_current_limit,
                     "Thermal limit: integral of i^2 over the move <= Ic^2 (tm + duty_cycle_rest) per axis, Ic = "
                     "the robot's continuous_current")
      .def_readwrite("duty_cycle_rest", &PlanOptions::duty_cycle_rest,
                     "Rest after each move in the RMS duty cycle [s] (plan_sequence uses its own rest)")
      .def_readwrite("peak_current_limit", &PlanOptions::peak_current_limit,
                     "|tau_i| <= min(torque_limit_i, Kt_i * peak_current_i)")
      .def_readwrite("ipopt_string_options", &PlanOptions::ipopt_string_options)
      .def_readwrite("ipopt_int_options", &PlanOptions::ipopt_int_options)
      .def_readwrite("ipopt_num_options", &PlanOptions::ipopt_num_options)
      .def("validate", &PlanOptions::validate)
      .def(struct_pickle<PlanOptions>(kPlanOptionFields, "PlanOptions"));

  py::class_<CollocationTrajectory>(m, "CollocationTrajectory",
                                    "Interpolant of a plan: cubic Hermite states, quadratic torques.")
      .def(py::init<double, CollocationTrajectory::StateMatrix, CollocationTrajectory::ControlMatrix,
                    CollocationTrajectory::ControlMatrix, CollocationTrajectory::ControlMatrix>(),
           py::arg("tm"), py::arg("x_knot"), py::arg("a_knot"), py::arg("u_knot"), py::arg("u_mid"),
           "From uniform knots: tm [s]; x_knot (N+1, 4) θ1, θ2 [rad], θ̇1, θ̇2 [rad/s]; a_knot (N+1, 2) θ̈ "
           "[rad/s²]; u_knot (N+1, 2) and u_mid (N, 2) torques [N·m]. Used by `ddscara simulate --trajectory`.")
      .def_property_readonly("continuity", &CollocationTrajectory::continuity,
                             "C2 when the planned end accelerations are zero, else C1")
      .def_property_readonly("duration", &CollocationTrajectory::duration, "tm [s]")
      .def(
          "sample",
          [](const CollocationTrajectory& t, double time) {
            const TrajectorySample s = t.sample(time);
            return py::make_tuple(JointVec<>(s.q), JointVec<>(s.v), JointVec<>(s.a));
          },
          py::arg("t"), "(q [rad], v [rad/s], a [rad/s²]) at t [s]")
      .def(
          "torque", [](const CollocationTrajectory& t, double time) { return t.torque(time); }, py::arg("t"),
          "Planned motor torques [N·m] at t [s] (quadratic per segment)")
      .def("breakpoints", &CollocationTrajectory::breakpoints, "Interior knot times [s]")
      .def(py::pickle(&trajectory_state, &trajectory_from_state));
  auto traj = py::reinterpret_borrow<py::class_<AnyTrajectory>>(py::type::of<AnyTrajectory>());
  traj.def(py::init<CollocationTrajectory>());
  py::implicitly_convertible<CollocationTrajectory, AnyTrajectory>();

  py::class_<PyPlan>(m, "Plan", "Result of plan_ptp (SI units).")
      .def_property_readonly("status", [](const PyPlan& p) { return p.result.status; })
      .def(py::pickle(&plan_state, &plan_from_state))
      .def_property_readonly("ok", [](const PyPlan& p) { return p.result.ok(); })
      .def_property_readonly("message", [](const PyPlan& p) { return p.result.message; })
      .def_property_readonly("loss", [](const PyPlan& p) { return p.result.objective; }, "J of eq. (29) [J]")
      .def_property_readonly("loss_per_axis", [](const PyPlan& p) { return JointVec<>(p.result.loss_per_axis); },
                             "[J]")
      .def_property_readonly("iterations", [](const PyPlan& p) { return p.result.iterations; })
      .def_property_readonly("solve_time", [](const PyPlan& p) { return p.result.solve_time; },
                             "Wall time of the solve incl. setup [s]")
      .def_property_readonly("ipopt_time", [](const PyPlan& p) { return p.result.ipopt_time; }, "[s]")
      .def_property_readonly("tm", [](const PyPlan& p) { return p.result.tm; }, "[s]")
      .def_property_readonly("segments", [](const PyPlan& p) { return p.result.segments; })
      .def_property_readonly("max_defect", [](const PyPlan& p) { return p.result.max_defect; })
      .def_property_readonly("max_bound_violation", [](const PyPlan& p) { return p.result.max_bound_violation; })
      .def_property_readonly("max_limit_violation", [](const PyPlan& p) { return p.result.max_limit_violation; },
                             "Largest violation of a current-rate [A/s] or RMS [A^2 s] limit row (0: none set)")
      .def_property_readonly("estimated_min_tm", [](const PyPlan& p) { return p.result.estimated_min_tm; },
                             "Estimated shortest feasible tm [s] (NaN unless infeasible)")
      .def_property_readonly("newton_kkt", [](const PyPlan& p) { return p.result.newton_kkt; },
                             "True when a Newton-KKT path (warm, or cold with the inertia certificate; no Ipopt call) produced the plan")
      .def_property_readonly("path", [](const PyPlan& p) { return p.result.path; },
                             "Which path produced the plan: newton_cold, newton_active_set, newton_damped, newton_warm, "
                             "ipopt, ipopt_warm, ipopt_scurve_start, ipopt_continuation or precheck")
      .def_property_readonly("kkt_residual", [](const PyPlan& p) { return p.result.kkt_residual; },
                             "max |dJ/dz + J^T lambda - z_L + z_U| over the free variables (NaN on failure)")
      .def_property_readonly("inertia_certified", [](const PyPlan& p) { return p.result.inertia_certified; },
                             "KKT matrix (active bounds removed) has the inertia of a strict local minimum")
      .def_property_readonly("derivative_check_errors", [](const PyPlan& p) { return p.result.derivative_check_errors; })
      .def_property_readonly(
          "t",
          [](const PyPlan& p) {
            const auto t = p.result.times();
            return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(t.data(), static_cast<Eigen::Index>(t.size())));
          },
          "Times of the 2N+1 collocation points (knot, midpoint, ...) [s]")
      .def_property_readonly("q", [](const PyPlan& p) { return stack_states(p.result, 0, 2); }, "(2N+1, 2) [rad]")
      .def_property_readonly("v", [](const PyPlan& p) { return stack_states(p.result, 2, 2); }, "(2N+1, 2) [rad/s]")
      .def_property_readonly("tau", [](const PyPlan& p) { return stack_states(p.result, 4, 2); }, "(2N+1, 2) [N·m]")
      .def_property_readonly("z", [](const PyPlan& p) { return stack_states(p.result, 0, 6); },
                             "(2N+1, 6): θ1, θ2, θ̇1, θ̇2, τ1, τ2 per collocation point")
      .def_property_readonly("trajectory", [](const PyPlan& p) { return p.trajectory; },
                             "The interpolant (a Trajectory: duration, sample(t), torque(t))")
      .def("__repr__", [](const PyPlan& p) {
        return "Plan(status=" + std::string(to_string(p.result.status)) + ", loss=" + std::to_string(p.result.objective) +
               " J, iterations=" + std::to_string(p.result.iterations) + ", segments=" + std::to_string(p.result.segments) +
               ")";
      });

  m.def(
      "plan_ptp",
      [](const Robot& r, Pair q_start, Pair q_end, std::optional<double> tm_opt, std::optional<int> segments,
         std::optional<PlanOptions> options, const PyPlan* warm_start, std::optional<Eigen::MatrixXd> guess,
         std::optional<double> loss_budget, double budget_rel_tol) {
        const PlanOptions o = resolve_options(options, segments);
        if (tm_opt.has_value() == loss_budget.has_value())
          throw ConfigError(std::string("plan_ptp: tm = ") + (tm_opt ? std::to_string(*tm_opt) : "None") +
                            " with loss_budget = " + (loss_budget ? std::to_string(*loss_budget) : "None") +
                            " is invalid: give exactly one of them (tm = None with a loss budget: free final time)");
        if (loss_budget) {
          if (warm_start || guess)
            throw ConfigError("plan_ptp: warm_start/guess is invalid with loss_budget: the search warm-starts itself");
          PlanResult res = run_cancellable([&](const CancelHook& hook) {
            return plan_within_loss_budget(r.model(), jv(q_start), jv(q_end), *loss_budget, o, budget_rel_tol, hook);
          });
          return make_plan(r, std::move(res));
        }
        const double tm = *tm_opt;
        PlanResult res;
        {
          py::gil_scoped_release release;
          Planner p(r.model(), o);
          if (warm_start) {
            res = p.solve_warm(jv(q_start), jv(q_end), tm, warm_start->result);
          } else if (guess) {
            const int n = o.segments;
            if (guess->rows() != 2 * n + 1 || guess->cols() != 6)
              throw ConfigError("plan_ptp: guess has shape (" + std::to_string(guess->rows()) + ", " +
                                std::to_string(guess->cols()) + "): expected (2N+1, 6) = (" +
                                std::to_string(2 * n + 1) + ", 6)");
            CollocationPoints g;
            g.x_knot.resize(n + 1, 4);
            g.u_knot.resize(n + 1, 2);
            g.x_mid.resize(n, 4);
            g.u_mid.resize(n, 2);
            for (int pt = 0; pt < 2 * n + 1; ++pt) {
              const int k = pt / 2;
              for (int j = 0; j < 4; ++j) (pt % 2 == 0 ? g.x_knot(k, j) : g.x_mid(k, j)) = (*guess)(pt, j);
              for (int j = 0; j < 2; ++j) (pt % 2 == 0 ? g.u_knot(k, j) : g.u_mid(k, j)) = (*guess)(pt, 4 + j);
            }
            res = p.solve(jv(q_start), jv(q_end), tm, g);
          } else {
            res = p.solve(jv(q_start), jv(q_end), tm);
          }
        }
        return make_plan(r, std::move(res));
      },
      py::arg("robot"), py::arg("q_start"), py::arg("q_end"), py::arg("tm") = py::none(), py::arg("segments") = py::none(),
      py::arg("options") = py::none(), py::arg("warm_start") = py::none(), py::arg("guess") = py::none(),
      py::arg("loss_budget") = py::none(), py::arg("budget_rel_tol") = 1e-3,
      R"doc(Minimum-copper-loss rest-to-rest move q_start -> q_end [rad] in tm [s] (Section IV, eqs. 26-33).

segments overrides options.segments (default 50). warm_start: a previous Plan with the same segment
count. guess: (2N+1, 6) array of (θ1, θ2, θ̇1, θ̇2, τ1, τ2) per collocation point (default eq. 33).
Free final time: tm=None with loss_budget [J] returns the plan with the shortest tm whose minimum loss is
within the budget (bracketing + bisection on tm to budget_rel_tol, warm-started along tm; a tm shorter
by the factor 1 + budget_rel_tol exceeds the budget); status Infeasible when no tm meets it.
Raises ConfigError on bad input; an impossible move returns status Infeasible.)doc");

  py::class_<PyPlanner>(m, "Planner",
                        "A reusable minimum-copper-loss planner for one robot and one set of options: the Ipopt "
                        "application and the transcription are built once (plan_ptp builds them per call).")
      .def(py::init([](const Robot& r, std::optional<PlanOptions> options, std::optional<int> segments) {
             const PlanOptions o = resolve_options(options, segments);
             py::gil_scoped_release release;
             return std::make_unique<PyPlanner>(r, o);
           }),
           py::arg("robot"), py::arg("options") = py::none(), py::arg("segments") = py::none(),
           "Raises ConfigError on bad options; segments overrides options.segments.")
      .def_property_readonly("options", [](const PyPlanner& p) { return p.planner.options(); }, "A copy of the options")
      .def(
          "solve",
          [](PyPlanner& p, Pair q_start, Pair q_end, double tm) {
            PlanResult res;
            {
              py::gil_scoped_release release;
              const std::lock_guard<std::mutex> lock(p.mutex);
              res = p.planner.solve(jv(q_start), jv(q_end), tm);
            }
            return make_plan(p.planner.model(), std::move(res));
          },
          py::arg("q_start"), py::arg("q_end"), py::arg("tm"),
          "Cold plan q_start -> q_end [rad] in tm [s] from eq. (33)'s guess (as plan_ptp).")
      .def(
          "solve_warm",
          [](PyPlanner& p, Pair q_start, Pair q_end, double tm, const PyPlan& previous) {
            PlanResult res;
            {
              py::gil_scoped_release release;
              const std::lock_guard<std::mutex> lock(p.mutex);
              res = p.planner.solve_warm(jv(q_start), jv(q_end), tm, previous.result);
            }
            return make_plan(p.planner.model(), std::move(res));
          },
          py::arg("q_start"), py::arg("q_end"), py::arg("tm"), py::arg("previous"),
          "Warm re-plan from a previous Plan with the same segment count (its points shifted to the new end "
          "points, its multipliers): Newton on the KKT conditions when no inequality was active, else Ipopt's "
          "warm start.");

  m.def(
      "plan_ptp_xy",
      [](const Robot& r, Pair p_start, Pair p_end, double tm, int elbow, std::optional<int> segments,
         std::optional<PlanOptions> options) {
        const PlanOptions o = resolve_options(options, segments);
        PlanResult res;
        {
          py::gil_scoped_release release;
          res = plan_ptp_xy(r.model(), PlanarVec<>(p_start[0], p_start[1]), PlanarVec<>(p_end[0], p_end[1]), tm, elbow, o);
        }
        return make_plan(r, std::move(res));
      },
      py::arg("robot"), py::arg("p_start"), py::arg("p_end"), py::arg("tm"), py::arg("elbow") = 1,
      py::arg("segments") = py::none(), py::arg("options") = py::none(),
      "plan_ptp between Cartesian points [m] (inverse kinematics, elbow +1: θ2 >= 0). ConfigError when unreachable.");

  py::class_<SequencePlan>(m, "SequencePlan", "Result of plan_sequence.")
      .def_property_readonly("status", [](const SequencePlan& s) { return s.status; })
      .def_property_readonly("ok", &SequencePlan::ok)
      .def_property_readonly("loss_per_axis", [](const SequencePlan& s) { return JointVec<>(s.loss_per_axis); }, "[J]")
      .def_property_readonly("loss", [](const SequencePlan& s) { return s.loss_per_axis.sum(); }, "[J]")
      .def_property_readonly("scurve_loss_per_axis",
                             [](const SequencePlan& s) { return JointVec<>(s.scurve_loss_per_axis); }, "[J]")
      .def_property_readonly("scurve_loss", [](const SequencePlan& s) { return s.scurve_loss_per_axis.sum(); }, "[J]")
      .def_property_readonly("move_losses",
                             [](const SequencePlan& s) {
                               std::vector<double> v;
                               for (const auto& r : s.moves) v.push_back(r.objective);
                               return v;
                             })
      .def_property_readonly("move_statuses",
                             [](const SequencePlan& s) {
                               std::vector<PlanStatus> v;
                               for (const auto& r : s.moves) v.push_back(r.status);
                               return v;
                             })
      .def_property_readonly("solve_time", [](const SequencePlan& s) { return s.solve_time; }, "[s]")
      .def_property_readonly("trajectory", [](const SequencePlan& s) { return s.trajectory; },
                             "Planned moves and rests (a TrajectorySequence)")
      .def_property_readonly("scurve", [](const SequencePlan& s) { return s.scurve; },
                             "The same task with S-curve moves");

  m.def(
      "plan_sequence",
      [](const Robot& r, const std::vector<Pair>& waypoints_q, double tm, double rest, std::optional<int> segments,
         std::optional<PlanOptions> options, double alpha, double beta) {
        const PlanOptions o = resolve_options(options, segments);
        std::vector<JointVec<>> w;
        for (const auto& p : waypoints_q) w.push_back(jv(p));
        py::gil_scoped_release release;
        return plan_sequence(r.model(), w, tm, rest, o, alpha, beta);
      },
      py::arg("robot"), py::arg("waypoints_q"), py::arg("tm"), py::arg("rest") = 0.1, py::arg("segments") = py::none(),
      py::arg("options") = py::none(), py::arg("alpha") = 0.2, py::arg("beta") = 0.2,
      "Plans moves between successive joint waypoints [rad], each in tm [s] followed by a rest [s], and the "
      "S-curve comparison (alpha, beta of Table 5).");

  py::class_<LossTimeFront>(m, "LossTimeFront",
                            "The tm-loss curve of one move (loss_time_front): arrays over the points, increasing tm.")
      .def_property_readonly("tm", [](const LossTimeFront& f) {
        Eigen::VectorXd v(static_cast<Eigen::Index>(f.points.size()));
        for (std::size_t k = 0; k < f.points.size(); ++k) v(static_cast<Eigen::Index>(k)) = f.points[k].tm;
        return v;
      }, "Motion times [s]")
      .def_property_readonly("loss", [](const LossTimeFront& f) {
        Eigen::VectorXd v(static_cast<Eigen::Index>(f.points.size()));
        for (std::size_t k = 0; k < f.points.size(); ++k) v(static_cast<Eigen::Index>(k)) = f.points[k].loss;
        return v;
      }, "Minimum loss J*(tm) of the planned move [J] (NaN where the plan failed)")
      .def_property_readonly("loss_per_axis", [](const LossTimeFront& f) {
        Eigen::MatrixXd v(static_cast<Eigen::Index>(f.points.size()), 2);
        for (std::size_t k = 0; k < f.points.size(); ++k) v.row(static_cast<Eigen::Index>(k)) = f.points[k].loss_per_axis.transpose();
        return v;
      }, "(points, 2) [J]")
      .def_property_readonly("scurve_loss", [](const LossTimeFront& f) {
        Eigen::VectorXd v(static_cast<Eigen::Index>(f.points.size()));
        for (std::size_t k = 0; k < f.points.size(); ++k) v(static_cast<Eigen::Index>(k)) = f.points[k].scurve_loss;
        return v;
      }, "Loss of the S-curve (alpha, beta) at the same tm [J] (copper_loss)")
      .def_property_readonly("scurve_loss_per_axis", [](const LossTimeFront& f) {
        Eigen::MatrixXd v(static_cast<Eigen::Index>(f.points.size()), 2);
        for (std::size_t k = 0; k < f.points.size(); ++k)
          v.row(static_cast<Eigen::Index>(k)) = f.points[k].scurve_loss_per_axis.transpose();
        return v;
      }, "(points, 2) [J]")
      .def_property_readonly("ok", [](const LossTimeFront& f) {
        std::vector<bool> v;
        for (const auto& p : f.points) v.push_back(p.ok());
        return v;
      }, "Per point: the plan succeeded")
      .def_property_readonly("statuses", [](const LossTimeFront& f) {
        std::vector<PlanStatus> v;
        for (const auto& p : f.points) v.push_back(p.status);
        return v;
      })
      .def_property_readonly("paths", [](const LossTimeFront& f) {
        std::vector<std::string> v;
        for (const auto& p : f.points) v.push_back(p.path);
        return v;
      }, "PlanResult.path per point (newton_warm when the warm start along tm was taken)")
      .def_property_readonly("solve_times", [](const LossTimeFront& f) {
        Eigen::VectorXd v(static_cast<Eigen::Index>(f.points.size()));
        for (std::size_t k = 0; k < f.points.size(); ++k) v(static_cast<Eigen::Index>(k)) = f.points[k].solve_time;
        return v;
      }, "[s] per point")
      .def_property_readonly("solve_time", [](const LossTimeFront& f) { return f.solve_time; }, "[s] whole front");

  m.attr("MAX_FRONT_POINTS") = kMaxFrontPoints;
  m.def(
      "loss_time_front",
      [](const Robot& r, Pair q_start, Pair q_end, Pair tm_range, int points, std::optional<int> segments,
         std::optional<PlanOptions> options, double alpha, double beta) {
        const PlanOptions o = resolve_options(options, segments);
        return run_cancellable([&](const CancelHook& hook) {
          return loss_time_front(r.model(), jv(q_start), jv(q_end), tm_range[0], tm_range[1], points, o, alpha, beta,
                                 hook);
        });
      },
      py::arg("robot"), py::arg("q_start"), py::arg("q_end"), py::arg("tm_range"), py::arg("points") = 12,
      py::arg("segments") = py::none(), py::arg("options") = py::none(), py::arg("alpha") = 0.2,
      py::arg("beta") = 0.2,
      "The tm-loss (Pareto) curve of the move q_start -> q_end [rad]: minimum loss at `points` motion times "
      "evenly spaced in tm_range = (tm_min, tm_max) [s] (points <= MAX_FRONT_POINTS), warm-started along tm, "
      "with the S-curve's (alpha, beta; Table 5) loss at the same tm beside it. Ctrl-C stops it.");

  m.def(
      "min_motion_time",
      [](const Robot& r, Pair q_start, Pair q_end, std::optional<int> segments, std::optional<PlanOptions> options,
         double rel_tol) {
        const PlanOptions o = resolve_options(options, segments);
        py::gil_scoped_release release;
        return min_motion_time(r.model(), jv(q_start), jv(q_end), o, rel_tol);
      },
      py::arg("robot"), py::arg("q_start"), py::arg("q_end"), py::arg("segments") = py::none(),
      py::arg("options") = py::none(), py::arg("rel_tol") = 0.01,
      "Shortest feasible motion time [s] by a bracketing search on the planner's feasibility (a plan at the "
      "returned tm succeeds; one at tm / (1 + rel_tol) did not). NaN when nothing up to 130x the bang-bang "
      "estimate is feasible.");

  m.def("estimate_min_motion_time",
        [](const Robot& r, Pair q_start, Pair q_end) { return estimate_min_motion_time(r.model(), jv(q_start), jv(q_end)); },
        py::arg("robot"), py::arg("q_start"), py::arg("q_end"),
        "Bang-bang estimate of the shortest feasible motion time [s] for the torque limits.");
}

}  // namespace ddscara::python
