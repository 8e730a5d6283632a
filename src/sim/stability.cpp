// Sampled-data stability and closed-loop modes (include/ddscara/sim/frequency_response.hpp): the plant
// discretized exactly under the zero-order hold, the servo as ServoLinearModel's difference equations,
// the inverter's delay line; the spectral radius and the modes of the transition matrix over one tick.
#include "analysis_detail.hpp"

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <complex>
#include <vector>

namespace ddscara::sim {

namespace {

using cd = std::complex<double>;
using detail::kTwoPi;

//! StabilityResult::modes and the slowest / least-damped summaries from the eigenvalues z of the
//! transition matrix over one tick T: s = ln(z) / T (principal branch), f = |s| / 2π, ζ = -Re(s) / |s|.
void fill_modes(const Eigen::VectorXcd& ev, double T, StabilityResult* res) {
  for (Eigen::Index i = 0; i < ev.size(); ++i) {
    const cd z = ev(i);
    if (!(std::abs(z) > 0.0)) continue;  // the delay line's dead-beat eigenvalues
    const bool negative_real = z.imag() == 0.0 && z.real() < 0.0;
    if (!(z.imag() > 0.0) && !negative_real) continue;  // one of each conjugate pair; real z > 0 does not ring
    const cd sp = std::log(z) / T;
    // A pair split off the real axis by rounding (|Im s| << |s|, ζ = 1.0000 to four digits: seen at
    // θ2 = -75° before the balancing) does not ring either: ζ > 0.99995 counts as real.
    if (!negative_real && std::abs(sp.imag()) <= 1e-2 * std::abs(sp)) continue;
    res->modes.push_back(ClosedLoopMode{z, std::abs(sp) / kTwoPi, -sp.real() / std::abs(sp), std::abs(sp.imag()) / kTwoPi});
  }
  std::sort(res->modes.begin(), res->modes.end(),
            [](const ClosedLoopMode& a, const ClosedLoopMode& b) { return a.damped_frequency < b.damped_frequency; });
  if (res->modes.empty()) return;
  res->slowest_mode_frequency = res->modes.front().frequency;
  res->slowest_mode_damping_ratio = res->modes.front().damping_ratio;
  const auto least = std::min_element(res->modes.begin(), res->modes.end(), [](const ClosedLoopMode& a, const ClosedLoopMode& b) {
    return a.damping_ratio < b.damping_ratio;
  });
  res->least_damped_mode_frequency = least->frequency;
  res->least_damped_mode_damping_ratio = least->damping_ratio;
}

}  // namespace

Eigen::VectorXcd detail::balanced_eigenvalues(Eigen::MatrixXd P) {
  // Parlett & Reinsch's balancing with powers of 2 (exact in floating point), as LAPACK's dgebal without
  // the permutation step: scale row i by 1/f and column i by f until each row and column have similar
  // 1-norms off the diagonal. The loop's states mix radians, amperes, volts and 1/T-scaled differences;
  // unbalanced, the eigenvalues near z = 1 (the slow modes) come out with errors of ~1e-3 in their
  // damping ratio and change with the order of the states.
  const Eigen::Index n = P.rows();
  for (int sweep = 0; sweep < 100; ++sweep) {
    bool done = true;
    for (Eigen::Index i = 0; i < n; ++i) {
      double c = 0.0, r = 0.0;
      for (Eigen::Index j = 0; j < n; ++j)
        if (j != i) {
          c += std::abs(P(j, i));
          r += std::abs(P(i, j));
        }
      if (c == 0.0 || r == 0.0) continue;
      const double sum = c + r;
      double f = 1.0;
      while (c < 0.5 * r) {
        f *= 2.0;
        c *= 4.0;
      }
      while (c > 2.0 * r) {
        f *= 0.5;
        c *= 0.25;
      }
      if ((c + r) / f < 0.95 * sum) {
        done = false;
        P.col(i) *= f;
        P.row(i) /= f;
      }
    }
    if (done) break;
  }
  return P.eigenvalues();
}

detail::LoopMatrices detail::loop_matrices(const ServoLinearModel& model, const PlantConfig& plant_cfg,
                                           const PlantLinearization& lin) {
  const double T = model.period();
  // Exact ZOH discretization: exp([[A, B], [0, 0]] T).
  Eigen::Matrix<double, kPlantStates + 2, kPlantStates + 2> Mc = Eigen::Matrix<double, kPlantStates + 2, kPlantStates + 2>::Zero();
  Mc.topLeftCorner<kPlantStates, kPlantStates>() = lin.A * T;
  Mc.topRightCorner<kPlantStates, 2>() = lin.B * T;
  const Eigen::Matrix<double, kPlantStates + 2, kPlantStates + 2> Md = Mc.exp();
  LoopMatrices out;
  out.Ad = Md.topLeftCorner<kPlantStates, kPlantStates>();
  out.Bd = Md.topRightCorner<kPlantStates, 2>();
  out.C = output_matrix(plant_cfg);

  // State: [plant, the servo's controller states (ServoLinearModel's layout), per axis the inverter's
  // delay line u(k-1), ..., u(k-d)].
  const int delay = plant_cfg.voltage_delay_ticks;
  const int nc = model.states();
  const int delay_base = kPlantStates + nc;
  const int n = delay_base + kNumJoints * delay;
  // di: a current-reference correction added after the filter bank (the current PI sees i_ref + di - i,
  // i.e. the measured current lowered by di).
  const auto step = [&](const Eigen::VectorXd& z, const Eigen::Vector2d& di) {
    Eigen::VectorXd zn = z;
    const PlantState x = z.head<kPlantStates>();
    const Eigen::Matrix<double, 4, 1> y = out.C * x;
    const JointVec<> u = model.step(zn.data() + kPlantStates, y.tail<2>(), JointVec<>(y.head<2>() - di), 0);
    Eigen::Vector2d applied = u;
    if (delay > 0) {
      for (int a = 0; a < kNumJoints; ++a) {
        const int dl = delay_base + a * delay;
        applied(a) = z(dl + delay - 1);
        for (int j = delay - 1; j > 0; --j) zn(dl + j) = z(dl + j - 1);
        zn(dl) = u(a);
      }
    }
    zn.head<kPlantStates>() = out.Ad * x + out.Bd * applied;
    return zn;
  };
  out.Phi.resize(n, n);
  for (int j = 0; j < n; ++j) out.Phi.col(j) = step(Eigen::VectorXd::Unit(n, j), Eigen::Vector2d::Zero());
  out.G.resize(n, 2);
  for (int a = 0; a < kNumJoints; ++a) out.G.col(a) = step(Eigen::VectorXd::Zero(n), Eigen::Vector2d::Unit(a));
  return out;
}

StabilityResult detail::stability_on(const ScaraModel& robot, const ServoConfig& s, const PlantConfig& plant_cfg,
                                     const PlantLinearization& lin, double theta2, const CancelHook& cancel) {
  using I = PlantIndex;
  poll_cancel(cancel, "closed_loop_stability");
  const ServoLinearModel model(robot, s, theta2);
  const double T = model.period();
  const LoopMatrices lm = loop_matrices(model, plant_cfg, lin);
  const Eigen::MatrixXd& Phi = lm.Phi;
  const int n = static_cast<int>(Phi.rows());
  // Keep the plant states that take part (slaved / disabled ones only carry eigenvalues at 1 or 0).
  std::vector<int> keep;
  for (int i = 0; i < kPlantStates; ++i) {
    if (!plant_cfg.base.enabled && (i == I::kBase || i == I::kVel + I::kBase)) continue;
    if (!plant_cfg.joints[0].compliant && (i == I::kRotor0 || i == I::kVel + I::kRotor0)) continue;
    if (!plant_cfg.joints[1].compliant && (i == I::kRotor1 || i == I::kVel + I::kRotor1)) continue;
    keep.push_back(i);
  }
  for (int i = kPlantStates; i < n; ++i) keep.push_back(i);
  Eigen::MatrixXd P(keep.size(), keep.size());
  for (std::size_t r = 0; r < keep.size(); ++r)
    for (std::size_t c = 0; c < keep.size(); ++c) P(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = Phi(keep[r], keep[c]);
  poll_cancel(cancel, "closed_loop_stability");
  const Eigen::VectorXcd ev = balanced_eigenvalues(P);
  StabilityResult res;
  Eigen::Index imax = 0;
  res.spectral_radius = ev.cwiseAbs().maxCoeff(&imax);
  res.stable = res.spectral_radius < 1.0;
  res.dominant_frequency = std::abs(std::arg(ev(imax))) / (kTwoPi * T);
  fill_modes(ev, T, &res);
  return res;
}

StabilityResult closed_loop_stability(const ScaraModel& robot, const ServoConfig& s, const PlantConfig& plant_cfg,
                                      double theta2, const CancelHook& cancel) {
  detail::check_args(s, theta2, 0);
  if (s.outer_loop_divider != 1)
    throw ConfigError("closed_loop_stability: ServoConfig.outer_loop_divider = " + std::to_string(s.outer_loop_divider) +
                      " is invalid: must be 1 for this analysis");
  Plant plant(robot, plant_cfg);
  return detail::stability_on(robot, s, plant_cfg, plant.linearize(JointVec<>(0.0, theta2)), theta2, cancel);
}

}  // namespace ddscara::sim

namespace ddscara::sim {

SampledLoopMatrices sampled_loop_matrices(const ScaraModel& robot, const ServoConfig& s, const PlantConfig& plant_cfg,
                                          double theta2) {
  detail::check_args(s, theta2, 0);
  if (s.outer_loop_divider != 1)
    throw ConfigError("sampled_loop_matrices: ServoConfig.outer_loop_divider = " + std::to_string(s.outer_loop_divider) +
                      " is invalid: must be 1 for this analysis");
  Plant plant(robot, plant_cfg);
  const PlantLinearization lin = plant.linearize(JointVec<>(0.0, theta2));
  const ServoLinearModel model(robot, s, theta2);
  const detail::LoopMatrices lm = detail::loop_matrices(model, plant_cfg, lin);
  SampledLoopMatrices r;
  r.period = model.period();
  r.phi = lm.Phi;
  r.current_injection = lm.G;
  r.plant_a = lin.A;
  r.plant_b = lin.B;
  r.plant_ad = lm.Ad;
  r.plant_bd = lm.Bd;
  r.plant_c = lm.C;
  r.controller_states = model.states();
  return r;
}

}  // namespace ddscara::sim
