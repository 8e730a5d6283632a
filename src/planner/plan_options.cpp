// PlanOptions::validate: every option checked before a planner is built (field, value, limit).
#include <ddscara/planner/planner.hpp>

#include "planner_detail.hpp"

#include <cmath>

namespace ddscara::planner {

using detail::fail;
using detail::lower;

void PlanOptions::validate() const {
  if (segments < 2) fail("segments", segments, ">= 2");
  if (segments > 100000) fail("segments", segments, "<= 100000");
  if (!(std::isfinite(coulomb_width) && coulomb_width > 0.0))
    fail("coulomb_width", coulomb_width, "> 0 rad/s (motor side)");
  if (!(std::isfinite(state_box_factor) && state_box_factor >= 1.0))
    fail("state_box_factor", state_box_factor, ">= 1 (eq. 31 uses 2)");
  if (!(std::isfinite(tol) && tol > 0.0)) fail("tol", tol, "> 0");
  if (!(std::isfinite(constr_viol_tol) && constr_viol_tol > 0.0)) fail("constr_viol_tol", constr_viol_tol, "> 0");
  if (max_iter < 0) fail("max_iter", max_iter, ">= 0");
  if (!(max_cpu_time > 0.0)) fail("max_cpu_time", max_cpu_time, "> 0 s");
  if (print_level < 0 || print_level > 12) fail("print_level", print_level, "in [0, 12]");
  // Ipopt compares option values case-insensitively ("MA97" selects ma97, which aborts the process):
  // compare the same way, against the solvers this build has: MUMPS and our banded LDLᵀ ("band", behind
  // Ipopt's MA27 hook; "ma27" itself is rejected: it needs linear_system_scaling none, which "band" sets).
  if (lower(linear_solver) != "mumps" && lower(linear_solver) != "band")
    throw ConfigError("planner: linear_solver = \"" + linear_solver +
                      "\" is invalid: must be \"mumps\" or \"band\" (the linear solvers of this Ipopt build)");
  if (hessian_approximation != "exact" && hessian_approximation != "limited-memory")
    throw ConfigError("planner: hessian_approximation = \"" + hessian_approximation +
                      "\" is invalid: must be \"exact\" or \"limited-memory\"");
  if (derivative_test != "none" && derivative_test != "first-order" && derivative_test != "second-order" &&
      derivative_test != "only-second-order")
    throw ConfigError("planner: derivative_test = \"" + derivative_test +
                      "\" is invalid: must be none, first-order, second-order or only-second-order");
  if (cold_newton_max_iter < 1 || cold_newton_max_iter > 50)
    fail("cold_newton_max_iter", cold_newton_max_iter, "in [1, 50]");
  if (warm_newton_max_iter < 1 || warm_newton_max_iter > 50)
    fail("warm_newton_max_iter", warm_newton_max_iter, "in [1, 50]");
  if (!(std::isfinite(infeasible_precheck_factor) && infeasible_precheck_factor >= 0.0 &&
        infeasible_precheck_factor <= 1.0))
    fail("infeasible_precheck_factor", infeasible_precheck_factor, "in [0, 1] (0 disables the pre-check)");
  if (std::isnan(max_current_rate) || max_current_rate < 0.0)
    fail("max_current_rate", max_current_rate, ">= 0 A/s (0 or inf: off)");
  if (!(std::isfinite(duty_cycle_rest) && duty_cycle_rest >= 0.0 && duty_cycle_rest <= 3600.0))
    fail("duty_cycle_rest", duty_cycle_rest, "in [0, 3600] s");
  for (const auto& [k, v] : ipopt_string_options) {
    if (lower(k) == "linear_solver" && lower(v) != "mumps")
      throw ConfigError("planner: ipopt_string_options[linear_solver] = \"" + v +
                        "\" is invalid: must be \"mumps\" (select the banded LDLᵀ with PlanOptions::linear_solver = "
                        "\"band\")");
    // Any other scaling makes Ipopt load an HSL library (MC19), whose MA27 would then replace ours
    // process-wide.
    if (lower(k) == "linear_system_scaling" && lower(v) != "none" && lower(v) != "slack-based")
      throw ConfigError("planner: ipopt_string_options[linear_system_scaling] = \"" + v +
                        "\" is invalid: must be \"none\" or \"slack-based\" (mc19 is an HSL routine this Ipopt build "
                        "does not have; an HSL library loaded for it would replace the band solver's MA27 interface)");
  }
  for (const auto& [k, v] : ipopt_num_options)
    if (!std::isfinite(v)) fail("ipopt_num_options[" + k + "]", v, "finite");
}

}  // namespace ddscara::planner
