#pragma once
// Private to src/planner: a primal-dual interior-point iteration on the same time-ordered banded KKT
// system as the Newton-KKT path (newton_kkt.hpp) - the globalized fast path for moves where full Newton
// steps diverge or bounds are active at the optimum.

#include "newton_kkt.hpp"
#include "planner_detail.hpp"

#include <utility>
#include <vector>

namespace ddscara::planner::detail {

//! Primal-dual interior-point method for min J(z) s.t. the 8N defects g(z) = 0 (eqs. 26-28) and the
//! variable bounds of eqs. (30)-(32) (fixed variables are parameters): log barrier -μ Σ ln(z - x_l) +
//! ln(x_u - z) over the finite bounds, the primal-dual Newton step on the banded KKT matrix
//! [H + Σ + δ_w I, Jᵀ; J, -δ_c I] (banded LU), δ_w raised until the step has positive curvature
//! dzᵀ(H + Σ + δ_w I)dz >= 1e-8 |dz|² (an inertia-free test, Chiang & Zavala 2014; the result's
//! inertia is certified separately), fraction to the boundary τ = max(0.99, 1 - μ), the filter line
//! search of Wächter & Biegler 2006 (θ = |g|₁, φ = the barrier objective, Ipopt's constants, no
//! second-order correction; instead of a restoration phase at most 5 filter resets, each taking the
//! longest step along dz that reduces θ), Fiacco-McCormick μ update (Ipopt's monotone rule:
//! μ ← max(tol/10, min(0.2 μ, μ^1.5)) once the barrier error is <= 10 μ; the filter is emptied then). Converged when |g|∞ <= constr_viol_tol, the scaled dual residual
//! |∇J + Jᵀλ - z_L + z_U|∞ / s_d <= tol and the complementarity max(z_L (z - x_l), z_U (x_u - z)) <= tol.
//! Limit rows (current rate, RMS) are not in the iteration: the result is refused (LimitRowActive)
//! unless each lies strictly inside its bounds.
class InteriorPointKkt {
 public:
  //! From z0 (moved strictly inside the bounds first, as Ipopt's bound_push / bound_frac = 1e-2),
  //! λ = 0, z_L = z_U = 1, μ = 0.1; at most max_iter iterations. Converged: the KKT point with
  //! z_lower / z_upper (zero for fixed and infinite bounds) and λ (zero on the limit rows); `active`
  //! counts the bounds with a multiplier > 1e-6. Otherwise NotConverged (line search or regularization
  //! failed, max_iter), NonFinite (a NaN/Inf start value, function value or step), Singular,
  //! LimitRowActive or BadInput (sizes, a NaN bound, x_l > x_u).
  NewtonOutcome solve(HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf, std::vector<double> z0,
                      int max_iter, double tol, double constr_viol_tol);

 private:
  std::vector<int> ipiv_, pos_var_, pos_con_;
  std::vector<std::pair<double, double>> filter_;  // (θ, φ) pairs of the filter line search
  std::vector<double> grad_, g_, ab_, rhs_, zl_, zu_, dzl_, dzu_, tz_, lam_, hv_tmp_, gl_, gu_;
};

}  // namespace ddscara::planner::detail
