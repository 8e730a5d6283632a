// The Newton-KKT iteration of the fast path (see newton_kkt.hpp and docs/planner.md).
#include "newton_kkt.hpp"

#include "kkt_linear_algebra.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>

namespace ddscara::planner::detail {

const char* to_string(NewtonStop s) noexcept {
  switch (s) {
    case NewtonStop::Converged: return "converged";
    case NewtonStop::BadMultipliers: return "multipliers of the wrong size";
    case NewtonStop::StartOnBound: return "start not strictly inside the bounds";
    case NewtonStop::Singular: return "singular KKT matrix";
    case NewtonStop::NonFinite: return "non-finite step";
    case NewtonStop::LeftBounds: return "an iterate reached a bound";
    case NewtonStop::NotConverged: return "not converged";
    case NewtonStop::ResultOnBound: return "a bound is active at the result";
    case NewtonStop::LimitRowActive: return "a limit row (current rate, RMS) is active at the result";
    case NewtonStop::NotMinimum: return "KKT inertia not that of a strict minimum";
    case NewtonStop::BadInput: return "a start or bound of the wrong size, a NaN bound or x_l > x_u";
  }
  return "unknown";
}

NewtonOutcome NewtonKkt::solve(HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf, std::vector<double> z,
                               std::vector<double> lam, int max_iter, bool certify, bool iterates_inside,
                               double tol, double constr_viol_tol, bool damped) {
  NewtonOutcome out;
  auto stop = [&](NewtonStop s, int it) {
    out.stop = s;
    out.iterations = it;
    return std::move(out);
  };
  const std::vector<double>& x_l = bounds.x_l;
  const std::vector<double>& x_u = bounds.x_u;
  const int n = tr.num_vars(), m = tr.num_constraints();
  const auto un = static_cast<std::size_t>(n);
  if (lam.size() != static_cast<std::size_t>(m)) return stop(NewtonStop::BadMultipliers, 0);
  // Time-interleaved positions of the free variables and rows: the KKT matrix is then banded.
  std::vector<int> pos_var, pos_con;
  const int dim = place_banded(tr, bounds, z, pos_var, pos_con);
  for (std::size_t j = 0; j < un && iterates_inside; ++j)
    if (pos_var[j] >= 0 && !(z[j] > x_l[j] && z[j] < x_u[j])) return stop(NewtonStop::StartOnBound, 0);
  const int nnzj = tr.jacobian_nnz(), nnzh = tr.hessian_nnz();
  // Limit rows (current rate, RMS; after the 8N defects) are not in the Newton system: their
  // multipliers stay 0, and the result is accepted only if each lies strictly inside its bounds.
  const int md = tr.num_defects();
  for (std::size_t i = static_cast<std::size_t>(md); i < lam.size(); ++i) lam[i] = 0.0;
  buf.load(tr);
  const std::vector<int>&jr = buf.jr, &jc = buf.jc, &hr = buf.hr, &hc = buf.hc;
  std::vector<double>&jv = buf.jv, &hv = buf.hv;
  grad_.resize(un);
  g_val_.resize(static_cast<std::size_t>(m));
  res_.resize(static_cast<std::size_t>(dim));
  // Bandwidth from the actual pattern.
  const int kl = kkt_bandwidth(buf, nnzj, nnzh, pos_var, pos_con);
  const int ku = kl, ldab = 2 * kl + ku + 1;
  ab_.resize(static_cast<std::size_t>(ldab) * static_cast<std::size_t>(dim));
  ipiv_.resize(static_cast<std::size_t>(dim));
  auto add = [&](int i, int j, double v) {
    ab_[static_cast<std::size_t>(kl + ku + i - j) + static_cast<std::size_t>(ldab) * static_cast<std::size_t>(j)] += v;
  };
  // Residuals at (zz, ll) into rr: stationarity ∇f + Jᵀλ over the free variables, feasibility g.
  struct Norms {
    double primal, dual, lam_sum, squares;
  };
  auto residual = [&](const std::vector<double>& zz, const std::vector<double>& ll, std::vector<double>& rr) {
    tr.constraints(zz.data(), g_val_.data());
    tr.objective_gradient(zz.data(), grad_.data());
    tr.jacobian_values(zz.data(), jv.data());
    std::fill(rr.begin(), rr.end(), 0.0);
    for (std::size_t j = 0; j < un; ++j)
      if (pos_var[j] >= 0) rr[static_cast<std::size_t>(pos_var[j])] = grad_[j];
    for (int k = 0; k < nnzj; ++k) {
      const auto sk = static_cast<std::size_t>(k);
      const int c = pos_var[static_cast<std::size_t>(jc[sk])];
      if (c >= 0) rr[static_cast<std::size_t>(c)] += jv[sk] * ll[static_cast<std::size_t>(jr[sk])];
    }
    Norms r{0.0, 0.0, 0.0, 0.0};
    for (std::size_t j = 0; j < un; ++j)
      if (pos_var[j] >= 0) r.dual = std::max(r.dual, std::abs(rr[static_cast<std::size_t>(pos_var[j])]));
    for (int i = 0; i < md; ++i) {
      const auto si = static_cast<std::size_t>(i);
      rr[static_cast<std::size_t>(pos_con[si])] = g_val_[si];
      r.primal = std::max(r.primal, std::abs(g_val_[si]));
      r.lam_sum += std::abs(ll[si]);
    }
    if (damped)
      for (double v : rr) r.squares += v * v;
    return r;
  };
  int it = 0;
  bool converged = false, have_factor = false;
  for (; it <= max_iter; ++it) {
    const Norms nr = residual(z, lam, res_);
    const double dual = nr.dual, primal = nr.primal, lam_sum = nr.lam_sum;
    // Ipopt's dual-infeasibility scaling s_d = max(100, mean |λ|) / 100; same tolerances.
    const double s_d = std::max(100.0, lam_sum / std::max(1, md)) / 100.0;
    if (primal <= constr_viol_tol && dual / s_d <= tol) {
      converged = true;
      break;
    }
    if (it == max_iter) break;
    // Near convergence a chord step (the previous factorization) suffices: the error then
    // contracts like the step size, and the Hessian and factorization are skipped.
    const bool chord = !damped && have_factor && primal < 1e-7 && dual / s_d < 1e-6;
    if (!chord) {
      tr.hessian_values(z.data(), 1.0, lam.data(), hv.data());
      std::fill(ab_.begin(), ab_.end(), 0.0);
      for (int k = 0; k < nnzh; ++k) {
        const auto sk = static_cast<std::size_t>(k);
        const int a = pos_var[static_cast<std::size_t>(hr[sk])];
        const int b = pos_var[static_cast<std::size_t>(hc[sk])];
        if (a < 0 || b < 0) continue;
        add(a, b, hv[sk]);
        if (a != b) add(b, a, hv[sk]);
      }
      for (int k = 0; k < nnzj; ++k) {
        const auto sk = static_cast<std::size_t>(k);
        const int c = pos_var[static_cast<std::size_t>(jc[sk])];
        const int row = pos_con[static_cast<std::size_t>(jr[sk])];
        if (c < 0 || row < 0) continue;
        add(row, c, jv[sk]);
        add(c, row, jv[sk]);
      }
      // A singular KKT matrix is Ipopt's job.
      if (!band_lu(dim, kl, ku, ab_.data(), ldab, ipiv_.data())) return stop(NewtonStop::Singular, it);
      have_factor = true;
    }
    for (double& v : res_) v = -v;
    band_solve(dim, kl, ku, ab_.data(), ldab, ipiv_.data(), res_.data());
    if (damped) {
      // Backtracking on the squared KKT residual ‖F‖² (the Newton step is a descent direction of it:
      // its slope at α = 0 is -2‖F‖²), Armijo factor 1e-4.
      for (double d : res_)
        if (!std::isfinite(d)) return stop(NewtonStop::NonFinite, it);
      trial_res_.resize(res_.size());
      double alpha = 1.0;
      bool accepted = false;
      for (int ls = 0; ls < 8 && !accepted; ++ls, alpha *= 0.5) {  // α >= 1/128, else a stall
        trial_z_ = z;
        trial_lam_ = lam;
        for (std::size_t j = 0; j < un; ++j)
          if (pos_var[j] >= 0) trial_z_[j] += alpha * res_[static_cast<std::size_t>(pos_var[j])];
        for (int i = 0; i < md; ++i)
          trial_lam_[static_cast<std::size_t>(i)] +=
              alpha * res_[static_cast<std::size_t>(pos_con[static_cast<std::size_t>(i)])];
        const double phi = residual(trial_z_, trial_lam_, trial_res_).squares;
        accepted = std::isfinite(phi) && phi <= (1.0 - 2e-4 * alpha) * nr.squares;
      }
      if (!accepted) return stop(NewtonStop::NotConverged, it);
      z.swap(trial_z_);
      lam.swap(trial_lam_);
      continue;
    }
    for (std::size_t j = 0; j < un; ++j) {
      if (pos_var[j] < 0) continue;
      const double d = res_[static_cast<std::size_t>(pos_var[j])];
      if (!std::isfinite(d)) return stop(NewtonStop::NonFinite, it);
      z[j] += d;
      // A bound would become active.
      if (iterates_inside && !(z[j] > x_l[j] && z[j] < x_u[j])) return stop(NewtonStop::LeftBounds, it);
    }
    for (int i = 0; i < md; ++i)
      lam[static_cast<std::size_t>(i)] += res_[static_cast<std::size_t>(pos_con[static_cast<std::size_t>(i)])];
  }
  if (!converged) return stop(NewtonStop::NotConverged, it);
  // The KKT point of the equality-constrained problem is one of the bounded NLP only if no bound is
  // active or violated there (inactive bounds then carry zero multipliers).
  // The converged point is returned in every case below (the active-set iteration continues from it).
  bool inside = true;
  for (std::size_t j = 0; j < un && inside; ++j)
    if (pos_var[j] >= 0 && !(z[j] > x_l[j] && z[j] < x_u[j])) inside = false;
  bool limits_inactive = true;
  if (inside && tr.num_constraints() > md) {  // limit rows: strictly inactive, or Ipopt's job
    tr.constraints(z.data(), g_val_.data());
    std::vector<double> gl(g_val_.size()), gu(g_val_.size());
    tr.constraint_bounds(gl.data(), gu.data());
    for (std::size_t i = static_cast<std::size_t>(md); i < g_val_.size() && limits_inactive; ++i)
      if (!(g_val_[i] > gl[i] && g_val_[i] < gu[i])) limits_inactive = false;
  }
  const bool minimum =
      inside && limits_inactive && (!certify || inertia_is_minimum(tr, buf, z, lam, pos_var, pos_con, dim));
  out.z = std::move(z);
  out.lambda = std::move(lam);
  return stop(!inside              ? NewtonStop::ResultOnBound
              : !limits_inactive   ? NewtonStop::LimitRowActive
              : !minimum           ? NewtonStop::NotMinimum
                                   : NewtonStop::Converged,
              it);
}

NewtonOutcome NewtonKkt::solve_active_set(HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf,
                                          NewtonOutcome start, int max_iter, int max_rounds, double tol,
                                          double constr_viol_tol, bool damped) {
  const std::size_t un = bounds.x_l.size();
  const auto um = static_cast<std::size_t>(tr.num_defects());  // the Newton rows (limit rows carry λ = 0)
  Bounds work = bounds;                  // the bounds with the active ones pinned (x_l = x_u)
  std::vector<signed char> act(un, 0);  // -1: pinned at the lower bound, +1: at the upper
  NewtonOutcome cur = std::move(start);
  int steps = cur.iterations;
  std::vector<double> s(un);
  for (int round = 0; round < max_rounds; ++round) {
    if (cur.stop == NewtonStop::ResultOnBound) {
      // Pin every free variable on or beyond a bound there (a primal active-set step).
      for (std::size_t j = 0; j < un; ++j) {
        if (work.fixed(j)) continue;
        if (cur.z[j] <= bounds.x_l[j]) {
          act[j] = -1;
          work.x_l[j] = work.x_u[j] = bounds.x_l[j];
        } else if (cur.z[j] >= bounds.x_u[j]) {
          act[j] = 1;
          work.x_l[j] = work.x_u[j] = bounds.x_u[j];
        }
      }
    } else if (cur.stop == NewtonStop::Converged) {
      // Bound multipliers of the pinned variables from stationarity: s = ∂J/∂z + Jᵀλ = z_L - z_U.
      buf.load(tr);
      tr.objective_gradient(cur.z.data(), s.data());
      tr.jacobian_values(cur.z.data(), buf.jv.data());
      for (std::size_t k = 0; k < buf.jv.size(); ++k)
        s[static_cast<std::size_t>(buf.jc[k])] += buf.jv[k] * cur.lambda[static_cast<std::size_t>(buf.jr[k])];
      double lam_sum = 0.0;
      for (double l : cur.lambda) lam_sum += std::abs(l);
      const double s_d = std::max(100.0, lam_sum / static_cast<double>(std::max<std::size_t>(1, um))) / 100.0;
      bool released = false;
      for (std::size_t j = 0; j < un; ++j) {
        // A multiplier of the wrong sign (beyond the dual tolerance): the bound is not active, release it.
        if (act[j] != 0 && act[j] * s[j] > tol * s_d) {
          act[j] = 0;
          work.x_l[j] = bounds.x_l[j];
          work.x_u[j] = bounds.x_u[j];
          released = true;
        }
      }
      if (!released) {
        cur.z_lower.assign(un, 0.0);
        cur.z_upper.assign(un, 0.0);
        for (std::size_t j = 0; j < un; ++j) {
          if (act[j] < 0) cur.z_lower[j] = std::max(0.0, s[j]);
          if (act[j] > 0) cur.z_upper[j] = std::max(0.0, -s[j]);
          if (act[j] != 0) ++cur.active;
        }
        cur.iterations = steps;
        return cur;
      }
    } else {
      cur.iterations = steps;
      return cur;  // not converged, singular, non-finite: Ipopt's job
    }
    std::vector<double> z = std::move(cur.z);
    for (std::size_t j = 0; j < un; ++j) z[j] = std::clamp(z[j], work.x_l[j], work.x_u[j]);
    cur = solve(tr, work, buf, std::move(z), std::move(cur.lambda), max_iter, false, false, tol, constr_viol_tol,
                damped);
    steps += cur.iterations;
  }
  cur.stop = NewtonStop::NotConverged;  // the active set did not settle
  cur.iterations = steps;
  return cur;
}

}  // namespace ddscara::planner::detail
