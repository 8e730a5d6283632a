#pragma once
// Private to src/planner: result assembly and the certificate, the same for every solve path
// (Newton-KKT, Ipopt, second start, continuation).

#include "planner_detail.hpp"

#include <vector>

namespace ddscara::planner::detail {

//! Fills r's points, objective, loss per axis, max_defect and max_bound_violation from z (and r.z
//! when empty), then certify(); r.solve_time is the caller's.
void assemble(PlanResult& r, HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf, const std::vector<double>& z);

//! The certificate of PlanResult (kkt_residual, inertia_certified) of a successful r with its
//! multipliers: the KKT residual over the free variables and, if `inertia`, the inertia of the KKT
//! matrix with the fixed variables and the active bounds (multiplier > 1e-6) removed.
void certify(PlanResult& r, HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf, bool inertia);

}  // namespace ddscara::planner::detail
