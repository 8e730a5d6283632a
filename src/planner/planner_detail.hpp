#pragma once
// Private to src/planner: what the pieces of the planner share (the solve driver planner.cpp, the
// Ipopt adapter ipopt_solver.*, the Newton-KKT path newton_kkt.*, result assembly plan_result.*).

#include <ddscara/planner/hermite_simpson.hpp>
#include <ddscara/planner/planner.hpp>

#include <mutex>
#include <string>
#include <vector>

namespace ddscara::planner::detail {

constexpr int kV = HermiteSimpson::kVarsPerPoint;

//! Throws ConfigError "planner: <field> = <value> is invalid: must be <limit>".
[[noreturn]] void fail(const std::string& field, double value, const std::string& limit);
std::string lower(std::string s);
//! 6 significant digits, for messages.
std::string fmt(double v);

// Debian's sequential MUMPS (behind Ipopt 3.11) keeps global Fortran state: two MUMPS calls in two
// threads crash (dmumps_reorder_tree_). Every call that can reach MUMPS - Ipopt's OptimizeTNLP /
// ReOptimizeTNLP (which create, analyse, factor and free MUMPS instances), the release of an
// IpoptApplication (its MUMPS instance is freed then) and the inertia check of the Newton-KKT path -
// runs under this one process-wide lock. Everything else (problem setup, the banded Newton-KKT
// iterations, result assembly) runs in parallel.
std::mutex& mumps_mutex();

//! Variable bounds of the NLP: eq. (30) as fixed variables (x_l == x_u), eq. (31) box, eq. (32)
//! torque box; Ipopt's 1e20 for "unbounded".
struct Bounds {
  std::vector<double> x_l, x_u;
  bool fixed(std::size_t j) const noexcept { return x_l[j] == x_u[j]; }
};

CollocationPoints points_from_z(const std::vector<double>& z, int n);
std::vector<double> z_from_points(const CollocationPoints& P);

//! `plan` stretched to tm_new: the same path at the same fraction of the move, rates x s,
//! accelerations x s² (s = plan.tm / tm_new), torques from the inverse dynamics (eqs. 21-22); the
//! decision vector the continuation and min_motion_time start from.
std::vector<double> stretched(const ScaraModel& model, const PlanResult& plan, double tm_new, double width);

//! Jacobian/Hessian triplet buffers of one transcription (the Newton-KKT path and the certificate
//! share them: sizes and sparsity from load(), values the caller's).
struct KktBuffers {
  std::vector<int> jr, jc, hr, hc;
  std::vector<double> jv, hv;
  void load(const HermiteSimpson& tr);
};

}  // namespace ddscara::planner::detail
