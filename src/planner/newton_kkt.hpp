#pragma once
// Private to src/planner: the Newton-KKT fast path. When no inequality is active at the optimum, the
// optimum is a KKT point of the equality-constrained problem; Newton's method on ∇J + Jᵀλ = 0, g = 0
// over the free variables (time-ordered, banded: kkt_linear_algebra.hpp) converges to it in a few steps.

#include "planner_detail.hpp"

#include <vector>

namespace ddscara::planner::detail {

//! Why a Newton-KKT attempt stopped.
enum class NewtonStop {
  Converged,       ///< Converged strictly inside every bound (and certified, when asked).
  BadMultipliers,  ///< λ of the wrong size.
  StartOnBound,    ///< iterates_inside and the start is not strictly inside.
  Singular,        ///< Exactly singular KKT matrix.
  NonFinite,       ///< A non-finite step.
  LeftBounds,      ///< iterates_inside and an iterate reached a bound.
  NotConverged,    ///< max_iter steps without reaching the tolerances.
  ResultOnBound,   ///< Converged, but a bound is active or violated there.
  LimitRowActive,  ///< Converged, but a limit row (current rate, RMS) is not strictly inside its bounds.
  NotMinimum,      ///< Converged inside, but the KKT inertia is not that of a strict minimum.
  BadInput,        ///< A start or bound of the wrong size, a NaN bound or x_l > x_u (interior point).
};
const char* to_string(NewtonStop s) noexcept;

struct NewtonOutcome {
  NewtonStop stop{NewtonStop::NotConverged};
  int iterations{0};
  std::vector<double> z, lambda;  ///< The last iterate (Converged, ResultOnBound, LimitRowActive, NotMinimum: the KKT point).
  std::vector<double> z_lower, z_upper;  ///< Bound multipliers (solve_active_set only).
  int active{0};                   ///< Bounds active at the result (solve_active_set only).
  bool ok() const noexcept { return stop == NewtonStop::Converged; }
};

//! The Newton-KKT iteration with its own buffers (one per Planner: re-used between solves).
class NewtonKkt {
 public:
  //! Newton on the KKT system of `tr` within `bounds` from (z, λ): at most max_iter steps, converged
  //! when the primal residual <= constr_viol_tol and the scaled dual residual <= tol (Ipopt's
  //! s_d = max(100, mean|λ|)/100). Fixed variables take their bound. iterates_inside: every iterate
  //! must stay strictly inside the bounds (else only the result). certify: the result must pass
  //! inertia_is_minimum. `buf` is (re)loaded with tr's sparsity. damped: each step is shortened by
  //! backtracking until the squared KKT residual decreases (Armijo), no chord steps (a globalized
  //! Newton for starts where the full steps diverge); otherwise full steps.
  NewtonOutcome solve(HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf, std::vector<double> z,
                      std::vector<double> lam, int max_iter, bool certify, bool iterates_inside, double tol,
                      double constr_viol_tol, bool damped = false);

  //! Active-set continuation of a Newton attempt that converged onto or beyond bounds
  //! (start.stop == ResultOnBound): the free variables on or beyond a bound are pinned there (as
  //! fixed variables of the KKT system) and Newton is run again; a pinned bound whose multiplier,
  //! from stationarity ∂J/∂z + Jᵀλ = z_L - z_U, has the wrong sign is released; at most max_rounds
  //! re-solves. Converged: a KKT point of the bounded NLP with its multipliers (z_lower, z_upper,
  //! complementarity exact); the inertia is left to the certificate (plan_result.cpp).
  NewtonOutcome solve_active_set(HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf, NewtonOutcome start,
                                 int max_iter, int max_rounds, double tol, double constr_viol_tol,
                                 bool damped = false);

 private:
  std::vector<int> ipiv_;
  std::vector<double> grad_, g_val_, res_, ab_, trial_z_, trial_lam_, trial_res_;
};

}  // namespace ddscara::planner::detail
