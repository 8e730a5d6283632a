// The primal-dual interior-point fast path on the banded KKT system (see interior_point.hpp and
// docs/planner.md, "Newton-KKT paths").
#include "interior_point.hpp"

#include "kkt_linear_algebra.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <utility>

namespace ddscara::planner::detail {
namespace {

constexpr double kInfBound = 1e19;     // bounds beyond are absent (Ipopt's nlp_*_bound_inf is 1e19..1e20)
constexpr double kPush = 1e-2;         // Ipopt's bound_push = bound_frac
constexpr double kMu0 = 0.1;           // Ipopt's mu_init
constexpr double kKappaMu = 0.2;       // mu_linear_decrease_factor
constexpr double kThetaMu = 1.5;       // mu_superlinear_decrease_power
constexpr double kKappaEps = 10.0;     // barrier_tol_factor
constexpr double kKappaSigma = 1e10;   // bound-multiplier safeguard
constexpr double kCurvature = 1e-8;    // dzᵀ W dz >= kCurvature |dz|²
constexpr double kAlphaMin = 1e-12;    // shorter steps: the line search failed
constexpr int kMaxFilterResets = 5;    // Ipopt's max_filter_resets

}  // namespace

NewtonOutcome InteriorPointKkt::solve(HermiteSimpson& tr, const Bounds& bounds, KktBuffers& buf,
                                      std::vector<double> z, int max_iter, double tol, double constr_viol_tol) {
  NewtonOutcome out;
  auto stop = [&](NewtonStop s, int it) {
    out.stop = s;
    out.iterations = it;
    return std::move(out);
  };
  const std::vector<double>& x_l = bounds.x_l;
  const std::vector<double>& x_u = bounds.x_u;
  const int m = tr.num_constraints(), md = tr.num_defects();
  const auto un = static_cast<std::size_t>(tr.num_vars()), um = static_cast<std::size_t>(m);
  if (z.size() != un || x_l.size() != un || x_u.size() != un) return stop(NewtonStop::BadInput, 0);
  // A NaN bound would read as "no bound" below (NaN > -kInfBound is false): refused, as crossed bounds
  // (no strictly interior start exists).
  for (std::size_t j = 0; j < un; ++j)
    if (std::isnan(x_l[j]) || std::isnan(x_u[j]) || x_l[j] > x_u[j]) return stop(NewtonStop::BadInput, 0);
  const int dim = place_banded(tr, bounds, z, pos_var_, pos_con_);
  std::vector<int>& pos_var = pos_var_;
  std::vector<int>& pos_con = pos_con_;
  auto has_l = [&](std::size_t j) { return pos_var[j] >= 0 && x_l[j] > -kInfBound; };
  auto has_u = [&](std::size_t j) { return pos_var[j] >= 0 && x_u[j] < kInfBound; };
  // A strictly interior start (Ipopt's bound_push / bound_frac).
  for (std::size_t j = 0; j < un; ++j) {
    if (pos_var[j] < 0) continue;
    if (!std::isfinite(z[j])) return stop(NewtonStop::NonFinite, 0);
    const double span = (has_l(j) && has_u(j)) ? x_u[j] - x_l[j] : kInfBound;
    if (has_l(j)) z[j] = std::max(z[j], x_l[j] + std::min(kPush * std::max(1.0, std::abs(x_l[j])), kPush * span));
    if (has_u(j)) z[j] = std::min(z[j], x_u[j] - std::min(kPush * std::max(1.0, std::abs(x_u[j])), kPush * span));
  }
  buf.load(tr);
  const int nnzj = tr.jacobian_nnz(), nnzh = tr.hessian_nnz();
  const std::vector<int>&jr = buf.jr, &jc = buf.jc, &hr = buf.hr, &hc = buf.hc;
  std::vector<double>&jv = buf.jv, &hv = buf.hv;
  const int kl = kkt_bandwidth(buf, nnzj, nnzh, pos_var, pos_con);
  const int ku = kl, ldab = 2 * kl + ku + 1;
  const auto udim = static_cast<std::size_t>(dim);
  ab_.resize(static_cast<std::size_t>(ldab) * udim);
  ipiv_.resize(udim);
  rhs_.resize(udim);
  grad_.resize(un);
  g_.resize(um);
  lam_.assign(um, 0.0);  // the limit rows keep λ = 0
  zl_.assign(un, 0.0);
  zu_.assign(un, 0.0);
  dzl_.assign(un, 0.0);
  dzu_.assign(un, 0.0);
  hv_tmp_.resize(un);  // the dual residual ∇J + Jᵀλ - z_L + z_U
  for (std::size_t j = 0; j < un; ++j) {
    if (has_l(j)) zl_[j] = 1.0;
    if (has_u(j)) zu_[j] = 1.0;
  }
  auto add = [&](int i, int j, double v) {
    ab_[static_cast<std::size_t>(kl + ku + i - j) + static_cast<std::size_t>(ldab) * static_cast<std::size_t>(j)] += v;
  };
  struct Errors {
    double primal{0.0}, dual{0.0}, compl_mu{0.0}, compl0{0.0}, s_d{1.0}, s_c{1.0}, g1{0.0};
    double barrier() const { return std::max({dual / s_d, primal, compl_mu / s_c}); }
  };
  // Functions, Jacobian and residuals at (zz, ll, zzl, zzu) for barrier parameter mu.
  std::vector<double>& rd = hv_tmp_;
  auto evaluate = [&](const std::vector<double>& zz, const std::vector<double>& ll, const std::vector<double>& zzl,
                      const std::vector<double>& zzu, double mu) {
    Errors e;
    tr.constraints(zz.data(), g_.data());
    tr.objective_gradient(zz.data(), grad_.data());
    tr.jacobian_values(zz.data(), jv.data());
    for (std::size_t j = 0; j < un; ++j) rd[j] = grad_[j] - zzl[j] + zzu[j];
    for (int k = 0; k < nnzj; ++k) {
      const auto sk = static_cast<std::size_t>(k);
      rd[static_cast<std::size_t>(jc[sk])] += jv[sk] * ll[static_cast<std::size_t>(jr[sk])];
    }
    double lam_sum = 0.0, z_sum = 0.0, rd_sum = 0.0;
    int nz = 0;
    for (int i = 0; i < md; ++i) {
      const auto si = static_cast<std::size_t>(i);
      e.primal = std::max(e.primal, std::abs(g_[si]));
      e.g1 += std::abs(g_[si]);
      lam_sum += std::abs(ll[si]);
    }
    for (std::size_t j = 0; j < un; ++j) {
      if (pos_var[j] < 0) continue;
      e.dual = std::max(e.dual, std::abs(rd[j]));
      rd_sum += std::abs(rd[j]);
      if (has_l(j)) {
        const double c = zzl[j] * (zz[j] - x_l[j]);
        e.compl0 = std::max(e.compl0, std::abs(c));
        e.compl_mu = std::max(e.compl_mu, std::abs(c - mu));
        z_sum += zzl[j];
        ++nz;
      }
      if (has_u(j)) {
        const double c = zzu[j] * (x_u[j] - zz[j]);
        e.compl0 = std::max(e.compl0, std::abs(c));
        e.compl_mu = std::max(e.compl_mu, std::abs(c - mu));
        z_sum += zzu[j];
        ++nz;
      }
    }
    // std::max(x, NaN) is x: a NaN defect or dual residual would vanish from the max-norms above (and
    // the iteration could report convergence at a NaN point); the sums carry it.
    if (!(std::isfinite(e.g1) && std::isfinite(rd_sum))) e.primal = e.dual = std::numeric_limits<double>::quiet_NaN();
    // Ipopt's scalings (s_max = 100).
    e.s_d = std::max(100.0, (lam_sum + z_sum) / std::max(1, md + nz)) / 100.0;
    e.s_c = std::max(100.0, z_sum / std::max(1, nz)) / 100.0;
    return e;
  };
  // The barrier part of the merit function (finite inside the bounds).
  auto barrier_merit = [&](const std::vector<double>& zz, double mu) {
    double phi = tr.objective(zz.data());
    for (std::size_t j = 0; j < un; ++j) {
      if (has_l(j)) phi -= mu * std::log(zz[j] - x_l[j]);
      if (has_u(j)) phi -= mu * std::log(x_u[j] - zz[j]);
    }
    return phi;
  };

  double mu = kMu0, delta_w_last = 0.0, theta_max = -1.0, theta_min = 0.0;
  int resets = 0;
  filter_.clear();
  const double mu_min = tol / 10.0;
  int it = 0;
  for (; it <= max_iter; ++it) {
    Errors e = evaluate(z, lam_, zl_, zu_, mu);
    if (!(std::isfinite(e.dual) && std::isfinite(e.primal))) return stop(NewtonStop::NonFinite, it);
    if (e.primal <= constr_viol_tol && e.dual / e.s_d <= tol && e.compl0 <= tol) break;
    if (it == max_iter) return stop(NewtonStop::NotConverged, it);
    // Monotone (Fiacco-McCormick) barrier update.
    // Only the complementarity error depends on μ: the functions, Jacobian and dual residual of
    // evaluate() are not recomputed for each μ.
    while (mu > mu_min && e.barrier() <= kKappaEps * mu) {
      mu = std::max(mu_min, std::min(kKappaMu * mu, std::pow(mu, kThetaMu)));
      e.compl_mu = 0.0;
      for (std::size_t j = 0; j < un; ++j) {
        if (has_l(j)) e.compl_mu = std::max(e.compl_mu, std::abs(zl_[j] * (z[j] - x_l[j]) - mu));
        if (has_u(j)) e.compl_mu = std::max(e.compl_mu, std::abs(zu_[j] * (x_u[j] - z[j]) - mu));
      }
      filter_.clear();  // a new barrier problem
    }
    const double tau = std::max(0.99, 1.0 - mu);
    tr.hessian_values(z.data(), 1.0, lam_.data(), hv.data());
    // The step, δ_w raised until it has positive curvature on W = H + Σ + δ_w I.
    double delta_w = 0.0, delta_c = 0.0;
    bool have_step = false;
    for (int attempt = 0; attempt < 30 && !have_step; ++attempt) {
      std::fill(ab_.begin(), ab_.end(), 0.0);
      for (int k = 0; k < nnzh; ++k) {
        const auto sk = static_cast<std::size_t>(k);
        const int a = pos_var[static_cast<std::size_t>(hr[sk])];
        const int b = pos_var[static_cast<std::size_t>(hc[sk])];
        if (a < 0 || b < 0) continue;
        add(a, b, hv[sk]);
        if (a != b) add(b, a, hv[sk]);
      }
      for (std::size_t j = 0; j < un; ++j) {
        const int a = pos_var[j];
        if (a < 0) continue;
        double sigma = delta_w;
        double r = rd[j];  // the barrier gradient form: ∇J + Jᵀλ - μ/s_L + μ/s_U
        if (has_l(j)) {
          const double s = z[j] - x_l[j];
          sigma += zl_[j] / s;
          r += zl_[j] - mu / s;
        }
        if (has_u(j)) {
          const double s = x_u[j] - z[j];
          sigma += zu_[j] / s;
          r += -zu_[j] + mu / s;
        }
        add(a, a, sigma);
        rhs_[static_cast<std::size_t>(a)] = -r;
      }
      for (int k = 0; k < nnzj; ++k) {
        const auto sk = static_cast<std::size_t>(k);
        const int c = pos_var[static_cast<std::size_t>(jc[sk])];
        const int row = pos_con[static_cast<std::size_t>(jr[sk])];
        if (c < 0 || row < 0) continue;
        add(row, c, jv[sk]);
        add(c, row, jv[sk]);
      }
      for (int i = 0; i < md; ++i) {
        const int row = pos_con[static_cast<std::size_t>(i)];
        rhs_[static_cast<std::size_t>(row)] = -g_[static_cast<std::size_t>(i)];
        if (delta_c > 0.0) add(row, row, -delta_c);
      }
      if (!band_lu(dim, kl, ku, ab_.data(), ldab, ipiv_.data())) {
        if (delta_c == 0.0) {
          delta_c = 1e-8 * std::pow(mu, 0.25);  // Ipopt's jacobian_regularization_value / exponent
        } else {
          delta_w = delta_w == 0.0 ? 1e-4 : 8.0 * delta_w;
        }
        continue;
      }
      band_solve(dim, kl, ku, ab_.data(), ldab, ipiv_.data(), rhs_.data());
      // Curvature dzᵀ W dz on the step (W = H + Σ + δ_w I).
      double curv = 0.0, dz2 = 0.0;
      for (int k = 0; k < nnzh; ++k) {
        const auto sk = static_cast<std::size_t>(k);
        const int a = pos_var[static_cast<std::size_t>(hr[sk])];
        const int b = pos_var[static_cast<std::size_t>(hc[sk])];
        if (a < 0 || b < 0) continue;
        const double t = hv[sk] * rhs_[static_cast<std::size_t>(a)] * rhs_[static_cast<std::size_t>(b)];
        curv += a == b ? t : 2.0 * t;
      }
      for (std::size_t j = 0; j < un; ++j) {
        const int a = pos_var[j];
        if (a < 0) continue;
        const double d = rhs_[static_cast<std::size_t>(a)];
        double sigma = delta_w;
        if (has_l(j)) sigma += zl_[j] / (z[j] - x_l[j]);
        if (has_u(j)) sigma += zu_[j] / (x_u[j] - z[j]);
        curv += sigma * d * d;
        dz2 += d * d;
      }
      if (!std::isfinite(curv)) return stop(NewtonStop::NonFinite, it);
      if (curv >= kCurvature * dz2) {
        have_step = true;
        if (delta_w > 0.0) delta_w_last = delta_w;
      } else {
        delta_w = delta_w == 0.0 ? (delta_w_last == 0.0 ? 1e-4 : std::max(1e-20, delta_w_last / 3.0)) : 8.0 * delta_w;
        if (delta_w > 1e40) break;
      }
    }
    if (!have_step) return stop(NewtonStop::Singular, it);
    // Fraction to the boundary for the primal step and for the bound multipliers.
    double alpha_max = 1.0, alpha_z = 1.0, slope = 0.0;
    for (std::size_t j = 0; j < un; ++j) {
      const int a = pos_var[j];
      if (a < 0) continue;
      const double d = rhs_[static_cast<std::size_t>(a)];
      if (!std::isfinite(d)) return stop(NewtonStop::NonFinite, it);
      double bgrad = grad_[j];
      if (has_l(j)) {
        const double s = z[j] - x_l[j];
        if (d < 0.0) alpha_max = std::min(alpha_max, -tau * s / d);
        dzl_[j] = mu / s - zl_[j] - zl_[j] / s * d;
        if (dzl_[j] < 0.0) alpha_z = std::min(alpha_z, -tau * zl_[j] / dzl_[j]);
        bgrad -= mu / s;
      }
      if (has_u(j)) {
        const double s = x_u[j] - z[j];
        if (d > 0.0) alpha_max = std::min(alpha_max, tau * s / d);
        dzu_[j] = mu / s - zu_[j] + zu_[j] / s * d;
        if (dzu_[j] < 0.0) alpha_z = std::min(alpha_z, -tau * zu_[j] / dzu_[j]);
        bgrad += mu / s;
      }
      slope += bgrad * d;
    }
    // Filter line search (Wächter & Biegler 2006, Ipopt's defaults): θ = |g|₁, φ = barrier objective.
    const double theta0 = e.g1, phi0 = barrier_merit(z, mu);
    if (theta_max < 0.0) {
      theta_max = 1e4 * std::max(1.0, theta0);
      theta_min = 1e-4 * std::max(1.0, theta0);
    }
    const bool descent = slope < 0.0;
    double alpha = alpha_max;
    bool accepted = false, f_type = false;
    for (int ls = 0; ls < 60 && !accepted && alpha >= kAlphaMin; ++ls) {
      tz_ = z;
      for (std::size_t j = 0; j < un; ++j)
        if (pos_var[j] >= 0) tz_[j] += alpha * rhs_[static_cast<std::size_t>(pos_var[j])];
      tr.constraints(tz_.data(), g_.data());
      double theta = 0.0;
      for (int i = 0; i < md; ++i) theta += std::abs(g_[static_cast<std::size_t>(i)]);
      const double phi = barrier_merit(tz_, mu);
      if (std::isfinite(phi) && std::isfinite(theta) && theta <= theta_max) {
        bool in_filter = false;
        for (const auto& [ft, fp] : filter_)
          if (!(theta <= ft || phi <= fp)) {
            in_filter = true;
            break;
          }
        if (!in_filter) {
          // Switching condition: the objective decrease dominates, Armijo on φ; else θ or φ must decrease.
          const bool switching = descent && alpha * std::pow(-slope, 2.3) > std::pow(theta0, 1.1);
          if (switching && theta0 <= theta_min) {
            accepted = phi <= phi0 + 1e-8 * alpha * slope;
            f_type = accepted;
          } else {
            accepted = theta <= (1.0 - 1e-5) * theta0 || phi <= phi0 - 1e-8 * theta0;
          }
        }
      }
      if (!accepted) alpha *= 0.5;
    }
    if (!accepted && resets < kMaxFilterResets) {
      // Filter reset (a cheap stand-in for Ipopt's restoration phase): the longest step along dz that
      // reduces θ is taken and the filter is emptied, at most kMaxFilterResets times per solve.
      ++resets;
      for (alpha = alpha_max; alpha >= kAlphaMin && !accepted; alpha *= 0.5) {
        tz_ = z;
        for (std::size_t j = 0; j < un; ++j)
          if (pos_var[j] >= 0) tz_[j] += alpha * rhs_[static_cast<std::size_t>(pos_var[j])];
        tr.constraints(tz_.data(), g_.data());
        double theta = 0.0;
        for (int i = 0; i < md; ++i) theta += std::abs(g_[static_cast<std::size_t>(i)]);
        accepted = std::isfinite(theta) && theta < theta0 && std::isfinite(barrier_merit(tz_, mu));
        if (accepted) break;
      }
      filter_.clear();
      f_type = true;
    }
    if (accepted && !f_type) filter_.emplace_back((1.0 - 1e-5) * theta0, phi0 - 1e-8 * theta0);
    if (!accepted) return stop(NewtonStop::NotConverged, it);
    z.swap(tz_);
    for (int i = 0; i < md; ++i)
      lam_[static_cast<std::size_t>(i)] += alpha * rhs_[static_cast<std::size_t>(pos_con[static_cast<std::size_t>(i)])];
    for (std::size_t j = 0; j < un; ++j) {
      if (has_l(j)) {
        const double s = z[j] - x_l[j];
        zl_[j] = std::clamp(zl_[j] + alpha_z * dzl_[j], mu / (kKappaSigma * s), kKappaSigma * mu / s);
      }
      if (has_u(j)) {
        const double s = x_u[j] - z[j];
        zu_[j] = std::clamp(zu_[j] + alpha_z * dzu_[j], mu / (kKappaSigma * s), kKappaSigma * mu / s);
      }
    }
  }
  // Limit rows (not in the iteration): strictly inside, or Ipopt's job.
  if (m > md) {
    tr.constraints(z.data(), g_.data());
    gl_.resize(um);
    gu_.resize(um);
    tr.constraint_bounds(gl_.data(), gu_.data());
    for (std::size_t i = static_cast<std::size_t>(md); i < um; ++i)
      if (!(g_[i] > gl_[i] && g_[i] < gu_[i])) return stop(NewtonStop::LimitRowActive, it);
  }
  out.z = std::move(z);
  out.lambda = lam_;
  out.z_lower = zl_;
  out.z_upper = zu_;
  for (std::size_t j = 0; j < un; ++j)
    if (out.z_lower[j] > 1e-6 || out.z_upper[j] > 1e-6) ++out.active;
  return stop(NewtonStop::Converged, it);
}

}  // namespace ddscara::planner::detail
