#pragma once
//! Typed outcome of a planner call (Ipopt return codes mapped onto one enum; never a bare int).

#include <string_view>

namespace ddscara::planner {

enum class PlanStatus : int {
  Solved = 0,              ///< Ipopt converged to the requested tolerance (a local optimum).
  SolvedAcceptable = 1,    ///< Converged only to Ipopt's "acceptable" tolerances.
  Infeasible = -1,         ///< No trajectory satisfies the constraints (Ipopt local infeasibility, or the
                           ///< torque-limit pre-check: tm far below the estimated minimum motion time).
  MaxIterations = -2,      ///< Iteration limit reached; the last iterate is returned but is not optimal.
  Timeout = -3,            ///< CPU-time limit reached.
  NumericalFailure = -4,   ///< Restoration failure, step computation failure, search direction too small,
                           ///< diverging iterates.
  NanDetected = -5,        ///< NaN/Inf in a function or derivative evaluation.
  InvalidOption = -6,      ///< Ipopt rejected an option (e.g. an unavailable linear solver).
  InternalError = -7,      ///< Any other Ipopt failure (out of memory, internal error, user stop).
};

//! Stable lower-case name, e.g. "solved", "infeasible".
constexpr std::string_view to_string(PlanStatus s) noexcept {
  switch (s) {
    case PlanStatus::Solved: return "solved";
    case PlanStatus::SolvedAcceptable: return "solved_acceptable";
    case PlanStatus::Infeasible: return "infeasible";
    case PlanStatus::MaxIterations: return "max_iterations";
    case PlanStatus::Timeout: return "timeout";
    case PlanStatus::NumericalFailure: return "numerical_failure";
    case PlanStatus::NanDetected: return "nan_detected";
    case PlanStatus::InvalidOption: return "invalid_option";
    case PlanStatus::InternalError: return "internal_error";
  }
  return "unknown";
}

//! True for Solved and SolvedAcceptable.
constexpr bool succeeded(PlanStatus s) noexcept { return s == PlanStatus::Solved || s == PlanStatus::SolvedAcceptable; }

}  // namespace ddscara::planner
