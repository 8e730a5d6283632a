#pragma once
//! Not real-time: allocates (std::vector of the trajectory's breakpoints, ConfigError messages); offline.
//! Copper loss of a trajectory (Liu et al. 2024, eq. 29): J = ∫ k (i1² R1 + i2² R2) dt with
//! i = τ / Kt from the motor-side inverse dynamics (eqs. 21-22) and k the documented
//! RobotParams::copper_loss_phase_factor (1 = eq. 29 as printed).
//!
//! Integration: the trajectory is split at its breakpoints (phase boundaries, segment joins); each
//! smooth piece is integrated by composite 5-point Gauss-Legendre quadrature (exact for polynomials
//! of degree 9 per panel). The panel count is doubled until two successive results agree to the
//! requested relative tolerance; the last difference is reported as the error estimate.

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/trajectory.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

namespace ddscara {

//! Options of copper_loss().
struct CopperLossOptions {
  double rtol{1e-10};                ///< Relative tolerance on the total [-].
  int initial_panels_per_piece{4};   ///< Panels per smooth piece at the first pass.
  int max_panels_per_piece{1 << 14}; ///< Upper bound on doubling.
  double coulomb_width{0.0};         ///< 0: exact Coulomb sign; > 0: tanh smoothing [rad/s, motor side].
};

//! Result of copper_loss().
struct CopperLoss {
  JointVec<> per_axis{JointVec<>::Zero()};  ///< [J].
  double total{0.0};                        ///< [J].
  double error_estimate{0.0};               ///< |J(2n) - J(n)| of the last doubling [J].
  int panels_per_piece{0};                  ///< Panels used per piece at the end.
};

namespace detail {

//! Instantaneous copper loss power per axis [W] at the trajectory's state at t.
template <typename Tr>
JointVec<> copper_power(const ScaraModel& m, const Tr& tr, double t, double coulomb_width) noexcept {
  const TrajectorySample x = tr.sample(t);
  const JointVec<> tau = motor_torque<double>(m, x.q, x.v, x.a, coulomb_width);
  const JointVec<> i = tau.cwiseQuotient(m.torque_constant());
  return m.params().copper_loss_phase_factor * i.cwiseAbs2().cwiseProduct(m.resistance());
}

template <typename Tr>
JointVec<> gauss_legendre(const ScaraModel& m, const Tr& tr, const std::vector<double>& knots, int panels,
                          double coulomb_width) {
  // 5-point Gauss-Legendre nodes and weights on [-1, 1].
  static constexpr std::array<double, 5> x{0.0, -0.5384693101056831, 0.5384693101056831, -0.9061798459386640,
                                           0.9061798459386640};
  static constexpr std::array<double, 5> w{0.5688888888888889, 0.4786286704993665, 0.4786286704993665,
                                           0.2369268850561891, 0.2369268850561891};
  JointVec<> sum = JointVec<>::Zero();
  for (std::size_t k = 0; k + 1 < knots.size(); ++k) {
    const double h = (knots[k + 1] - knots[k]) / panels;
    for (int p = 0; p < panels; ++p) {
      const double mid = knots[k] + (p + 0.5) * h;
      for (std::size_t g = 0; g < 5; ++g) sum += (w[g] * h / 2.0) * copper_power(m, tr, mid + x[g] * h / 2.0, coulomb_width);
    }
  }
  return sum;
}

}  // namespace detail

//! Largest max_panels_per_piece accepted (2^20 panels per piece, 5 power evaluations each).
constexpr int kMaxCopperLossPanels = 1 << 20;

//! Throws ConfigError naming the option when `opt` is out of range: rtol finite and >= 0,
//! coulomb_width finite and >= 0, 1 <= initial_panels_per_piece <= max_panels_per_piece <= kMaxCopperLossPanels.
inline void validate(const CopperLossOptions& opt) {
  const auto fail = [](const char* field, double v, const std::string& limit) {
    std::ostringstream m;
    m.precision(12);
    m << "CopperLossOptions." << field << " = " << v << " is invalid: must be " << limit;
    throw ConfigError(m.str());
  };
  if (!(std::isfinite(opt.rtol) && opt.rtol >= 0.0)) fail("rtol", opt.rtol, ">= 0 and finite");
  if (!(std::isfinite(opt.coulomb_width) && opt.coulomb_width >= 0.0))
    fail("coulomb_width", opt.coulomb_width, ">= 0 rad/s (0 = exact sign) and finite");
  if (opt.initial_panels_per_piece < 1) fail("initial_panels_per_piece", opt.initial_panels_per_piece, ">= 1");
  if (opt.max_panels_per_piece < opt.initial_panels_per_piece || opt.max_panels_per_piece > kMaxCopperLossPanels)
    fail("max_panels_per_piece", opt.max_panels_per_piece,
         "in [initial_panels_per_piece, kMaxCopperLossPanels = " + std::to_string(kMaxCopperLossPanels) + "]");
}

//! Copper loss of `tr` over [0, duration] on model `m`, eq. (29) [J]. Configuration-time code
//! (allocates the knot list); throws ConfigError for invalid options (validate()), nothing else for a
//! valid model.
template <Trajectory Tr>
CopperLoss copper_loss(const ScaraModel& m, const Tr& tr, const CopperLossOptions& opt = {}) {
  validate(opt);
  std::vector<double> knots{0.0};
  if constexpr (PiecewiseSmoothTrajectory<Tr>) {
    std::vector<double> b = tr.breakpoints();
    std::sort(b.begin(), b.end());
    for (double t : b)
      if (t > knots.back() && t < tr.duration()) knots.push_back(t);
  }
  knots.push_back(tr.duration());
  CopperLoss r;
  int n = std::max(1, opt.initial_panels_per_piece);
  JointVec<> prev = detail::gauss_legendre(m, tr, knots, n, opt.coulomb_width);
  for (;;) {
    const int n2 = 2 * n;
    const JointVec<> next = detail::gauss_legendre(m, tr, knots, n2, opt.coulomb_width);
    r.error_estimate = std::abs(next.sum() - prev.sum());
    prev = next;
    n = n2;
    if (r.error_estimate <= opt.rtol * std::abs(next.sum()) || n >= opt.max_panels_per_piece) break;
  }
  r.per_axis = prev;
  r.total = prev.sum();
  r.panels_per_piece = n;
  return r;
}

}  // namespace ddscara
