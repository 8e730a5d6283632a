// PlanResult: its accessors, its assembly from a decision vector and its certificate.
#include "plan_result.hpp"

#include "kkt_linear_algebra.hpp"

#include <ddscara/core/dynamics.hpp>

#include <algorithm>
#include <cmath>

namespace ddscara::planner {
namespace detail {

CollocationPoints points_from_z(const std::vector<double>& z, int n) {
  CollocationPoints P;
  P.x_knot.resize(n + 1, 4);
  P.u_knot.resize(n + 1, 2);
  P.x_mid.resize(n, 4);
  P.u_mid.resize(n, 2);
  for (int p = 0; p < 2 * n + 1; ++p) {
    const double* x = z.data() + kV * p;
    const int k = p / 2;
    if (p % 2 == 0) {
      for (int j = 0; j < 4; ++j) P.x_knot(k, j) = x[j];
      for (int j = 0; j < 2; ++j) P.u_knot(k, j) = x[4 + j];
    } else {
      for (int j = 0; j < 4; ++j) P.x_mid(k, j) = x[j];
      for (int j = 0; j < 2; ++j) P.u_mid(k, j) = x[4 + j];
    }
  }
  return P;
}

std::vector<double> z_from_points(const CollocationPoints& P) {
  const int n = P.segments();
  std::vector<double> z(static_cast<std::size_t>(kV * (2 * n + 1)));
  for (int p = 0; p < 2 * n + 1; ++p) {
    double* x = z.data() + kV * p;
    const int k = p / 2;
    for (int j = 0; j < 4; ++j) x[j] = p % 2 == 0 ? P.x_knot(k, j) : P.x_mid(k, j);
    for (int j = 0; j < 2; ++j) x[4 + j] = p % 2 == 0 ? P.u_knot(k, j) : P.u_mid(k, j);
  }
  return z;
}

void KktBuffers::load(const HermiteSimpson& tr) {
  const auto nnzj = static_cast<std::size_t>(tr.jacobian_nnz()), nnzh = static_cast<std::size_t>(tr.hessian_nnz());
  jr.resize(nnzj);
  jc.resize(nnzj);
  jv.resize(nnzj);
  hr.resize(nnzh);
  hc.resize(nnzh);
  hv.resize(nnzh);
  tr.jacobian_structure(jr.data(), jc.data());
  tr.hessian_structure(hr.data(), hc.data());
}

void certify(PlanResult& r, HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf, bool inertia) {
  const int n = tr.num_vars(), m = tr.num_constraints();
  const auto un = static_cast<std::size_t>(n);
  if (!r.ok() || r.z.size() != un || r.lambda.size() != static_cast<std::size_t>(m)) return;
  const int nnzj = tr.jacobian_nnz();
  buf.load(tr);
  tr.jacobian_values(r.z.data(), buf.jv.data());
  std::vector<double> g(un);
  tr.objective_gradient(r.z.data(), g.data());
  for (int k = 0; k < nnzj; ++k) {
    const auto sk = static_cast<std::size_t>(k);
    g[static_cast<std::size_t>(buf.jc[sk])] += buf.jv[sk] * r.lambda[static_cast<std::size_t>(buf.jr[sk])];
  }
  const bool have_z = r.z_lower.size() == un && r.z_upper.size() == un;
  std::vector<int> pos_var(un, -1), pos_con(static_cast<std::size_t>(m), -1);
  int dim = 0;
  double residual = 0.0;
  for (std::size_t j = 0; j < un; ++j) {
    if (bounds.fixed(j)) continue;  // fixed (eq. 30): a parameter
    const double zl = have_z ? r.z_lower[j] : 0.0, zu = have_z ? r.z_upper[j] : 0.0;
    residual = std::max(residual, std::abs(g[j] - zl + zu));
    if (!(zl > 1e-6 || zu > 1e-6)) pos_var[j] = dim++;  // active bounds are removed
  }
  // Defect rows always; a limit row (current rate, RMS) only when active (multiplier > 1e-6), like the bounds.
  for (int i = 0; i < m; ++i)
    if (i < tr.num_defects() || std::abs(r.lambda[static_cast<std::size_t>(i)]) > 1e-6)
      pos_con[static_cast<std::size_t>(i)] = dim++;
  r.kkt_residual = residual;
  if (inertia) r.inertia_certified = inertia_is_minimum(tr, buf, r.z, r.lambda, pos_var, pos_con, dim);
}

void assemble(PlanResult& r, HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf, const std::vector<double>& z) {
  r.points = points_from_z(z, tr.segments());
  if (r.z.empty()) r.z = z;
  r.loss_per_axis = tr.loss_per_axis(z.data());
  r.objective = r.loss_per_axis.sum();
  std::vector<double> defects(static_cast<std::size_t>(tr.num_constraints()));
  tr.constraints(z.data(), defects.data());
  r.max_defect = 0.0;
  for (int i = 0; i < tr.num_defects(); ++i)
    r.max_defect = std::max(r.max_defect, std::abs(defects[static_cast<std::size_t>(i)]));
  // The limit rows after the defects (PlanOptions::max_current_rate, rms_current_limit).
  std::vector<double> gl(defects.size()), gu(defects.size());
  tr.constraint_bounds(gl.data(), gu.data());
  r.max_limit_violation = 0.0;
  for (std::size_t i = static_cast<std::size_t>(tr.num_defects()); i < defects.size(); ++i)
    r.max_limit_violation = std::max({r.max_limit_violation, gl[i] - defects[i], defects[i] - gu[i]});
  r.max_bound_violation = 0.0;
  for (std::size_t i = 0; i < z.size(); ++i)
    r.max_bound_violation = std::max({r.max_bound_violation, bounds.x_l[i] - z[i], z[i] - bounds.x_u[i]});
  // A Newton-KKT plan was certified by its own path (or, warm, is not certified by default).
  certify(r, tr, bounds, buf, !(r.newton_kkt && (r.inertia_certified || r.path == "newton_warm")));
}

}  // namespace detail

// ---- PlanResult ------------------------------------------------------------------------------
std::vector<double> PlanResult::times() const {
  std::vector<double> t(static_cast<std::size_t>(2 * segments + 1));
  for (std::size_t p = 0; p < t.size(); ++p) t[p] = 0.5 * tm / segments * static_cast<double>(p);
  return t;
}

CollocationTrajectory PlanResult::trajectory(const ScaraModel& model) const {
  const int n = points.segments();
  CollocationTrajectory::ControlMatrix a(n + 1, 2);
  for (int k = 0; k <= n; ++k) {
    const JointVec<> q = points.x_knot.row(k).head<2>().transpose();
    const JointVec<> v = points.x_knot.row(k).tail<2>().transpose();
    const JointVec<> u = points.u_knot.row(k).transpose();
    a.row(k) = forward_dynamics<double>(model, q, v, u, coulomb_width).transpose();
  }
  return CollocationTrajectory(tm, points.x_knot, a, points.u_knot, points.u_mid);
}

}  // namespace ddscara::planner
