// Tests of the frequency response, margins, sampled-data stability and filter placement
// (include/ddscara/sim/frequency_response.hpp).
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/sim/closed_loop.hpp>
#include <ddscara/sim/frequency_response.hpp>

#include "../../src/sim/analysis_detail.hpp"  // balanced_eigenvalues (internal to the analysis)

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdio>
#include <numbers>
#include <string>
#include <vector>

namespace {

using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::ServoConfig;
using ddscara::sim::FrequencyResponseOptions;
using ddscara::sim::Plant;
using ddscara::sim::PlantConfig;

constexpr double kPi = std::numbers::pi;
constexpr double kTheta47 = 47.0 * kPi / 180.0;

ScaraModel paper() { return ScaraModel(ddscara::paper_ddscara()); }

TEST(FrequencyResponse, RigidPlantResponseIsTheCoupledInertia) {
  // Velocity per current reference on a rigid arm: Kt / (J_eff jω). Below the other axis's loop
  // bandwidth that axis holds still (J_eff = M11 + J0 N0²); far above it the other axis is free
  // (J_eff = the Schur complement M11 - M12² / M22 + J0 N0²), eqs. (11)-(14), (21).
  const ScaraModel m = paper();
  const ServoConfig servo = ServoConfig::paper_default(m);
  FrequencyResponseOptions opt;
  opt.frequencies = {2.0, 3.0, 1500.0, 2500.0};
  PlantConfig rigid = PlantConfig::rigid();
  rigid.voltage_delay_ticks = 0;  // the reference below has no inverter delay
  const auto fr = ddscara::sim::frequency_response(m, servo, rigid, kTheta47, 0, opt);
  const auto M = ddscara::mass_matrix<double>(m, JointVec<>(0.0, kTheta47));
  // J_locked / J_free differ by ~2x here, so the bounds below do tell them apart.
  const double J0 = m.rotor_inertia()(0), J1 = m.rotor_inertia()(1);
  const double J_locked = M(0, 0) + J0;
  const double J_free = M(0, 0) - M(0, 1) * M(0, 1) / (M(1, 1) + J1) + J0;
  const double Kt = m.torque_constant()(0);
  // The current loop (PI with pole-zero cancellation, Kcp = L ωc) closes as ωc / (s + ωc), and the
  // encoder differentiator is (1 - z^-1) / T instead of s.
  const double wc = servo.axes[0].current_gain / m.params().joints[0].inductance, T = 1.0 / servo.current_loop_rate;
  for (std::size_t k = 0; k < 4; ++k) {
    const double w = 2.0 * kPi * fr.frequency[k];
    const std::complex<double> s(0.0, w);
    const double J = k < 2 ? J_locked : J_free;
    const std::complex<double> ref = Kt / (s * J) * (wc / (s + wc)) * ((1.0 - std::exp(-s * T)) / (s * T));
    // Above 1 kHz the sampled current loop departs from its first-order approximation (ZOH and
    // sampling of a loop closed at 1/20 of f_cur): looser bounds there.
    EXPECT_NEAR(std::abs(fr.plant[k]) / std::abs(ref), 1.0, k < 2 ? 0.03 : 0.2) << fr.frequency[k] << " Hz";
    EXPECT_NEAR(std::arg(fr.plant[k] / ref) * 180.0 / kPi, 0.0, k < 2 ? 3.0 : 30.0) << fr.frequency[k] << " Hz";
  }
  // Closed loop: unity at low frequency.
  EXPECT_NEAR(std::abs(fr.closed_loop[0]), 1.0, 0.05);
}

TEST(FrequencyResponse, PeaksSitAtTheEigenModesAndMoveWithPosture) {
  const ScaraModel m = paper();
  const ServoConfig servo = ServoConfig::paper_default(m);
  const PlantConfig plant = PlantConfig::paper_default(m);
  const auto find = [](const ddscara::sim::FrequencyResponse& fr, double f) {
    double best = 1e9;
    for (const auto& p : fr.peaks) best = std::min(best, std::abs(p.frequency / f - 1.0));
    return best;
  };
  const auto a0 = ddscara::sim::frequency_response(m, servo, plant, kTheta47, 0);
  const auto a1 = ddscara::sim::frequency_response(m, servo, plant, kTheta47, 1);
  ASSERT_EQ(a0.mode_frequencies.size(), 3u);
  // FRF peaks (search on |P| ω) against the undamped eigenvalues (Plant::linearize): 20, 74, 272 Hz.
  EXPECT_LT(find(a0, a0.mode_frequencies[0]), 0.05);
  EXPECT_LT(find(a1, a1.mode_frequencies[2]), 0.05);
  // The shoulder mode is an eigenvalue of the uncontrolled arm; axis 0's response has the elbow
  // loop closed, whose stiffness (light elbow rotor, high gain) shifts and splits that peak.
  EXPECT_LT(find(a0, a0.mode_frequencies[1]), 0.20);
  // The elbow mode moves with θ2 (M(θ2) enters the eigenproblem) and the FRF peak follows it.
  const auto b1 = ddscara::sim::frequency_response(m, servo, plant, 0.0, 1);
  EXPECT_GT(b1.mode_frequencies[2], a1.mode_frequencies[2] + 5.0);
  EXPECT_LT(find(b1, b1.mode_frequencies[2]), 0.05);
  std::printf("[ modes ] theta2 = 47 deg: %.1f %.1f %.1f Hz; theta2 = 0: elbow %.1f Hz\n", a0.mode_frequencies[0],
              a0.mode_frequencies[1], a0.mode_frequencies[2], b1.mode_frequencies[2]);
}

//! Max |current| of axis `a` in [t0, t1) of a log [A].
double max_current(const ddscara::sim::SimLog& log, double t0, double t1) {
  double v = 0.0;
  for (std::size_t k = 0; k < log.t.size(); ++k)
    if (log.t[k] >= t0 && log.t[k] < t1) v = std::max(v, log.current[k].cwiseAbs().maxCoeff());
  return v;
}

//! Max |current| of axis `axis` in [t0, t1) of a log [A].
double axis_current(const ddscara::sim::SimLog& log, int axis, double t0, double t1) {
  double v = 0.0;
  for (std::size_t k = 0; k < log.t.size(); ++k)
    if (log.t[k] >= t0 && log.t[k] < t1) v = std::max(v, std::abs(log.current[k](axis)));
  return v;
}

TEST(ClosedLoopStability, PredictionMatchesNonlinearSimulation) {
  // Friction-free rigid arm (friction would damp small oscillations): the default servo is stable;
  // velocity gains x6 push the crossover into the lag of the low-pass, delay and current loop: unstable.
  const ScaraModel m = paper();
  PlantConfig plant = PlantConfig::rigid();
  plant.friction_scale = 0.0;
  ServoConfig good = ServoConfig::paper_default(m);
  good.dff_model = ddscara::DffModel::Rigid;  // a rigid plant: eq. (25), not the Elastic default's compliance
  for (int a = 0; a < 2; ++a) {  // 30-bit encoders: quantization far below the test signal
    good.axes[static_cast<std::size_t>(a)].encoder_counts_per_rev = std::int64_t{1} << 30;
    plant.encoder_counts_per_rev[static_cast<std::size_t>(a)] = std::int64_t{1} << 30;
  }
  ServoConfig bad = good;
  for (auto& a : bad.axes) {
    a.velocity_gain *= 6.0;
    a.velocity_integral_gain *= 6.0;
  }
  const auto sg = ddscara::sim::closed_loop_stability(m, good, plant, kTheta47);
  const auto sb = ddscara::sim::closed_loop_stability(m, bad, plant, kTheta47);
  EXPECT_TRUE(sg.stable);
  EXPECT_FALSE(sb.stable);
  std::printf("[ stability ] default: radius %.6f; gains x6: radius %.6f at %.0f Hz\n", sg.spectral_radius,
              sb.spectral_radius, sb.dominant_frequency);
  // Simulation: a 10 µrad step on both axes, then hold.
  const JointVec<> q0(0.0, kTheta47);
  const ddscara::ScurveTrajectory step(q0, q0 + JointVec<>(1e-5, 1e-5), 0.002);
  ddscara::sim::SimOptions opt;
  opt.settle_time = 0.15;
  const auto lg = ddscara::sim::simulate(m, step, good, plant, opt);
  const auto lb = ddscara::sim::simulate(m, step, bad, plant, opt);
  // Unstable: the oscillation grows (until a clamp or a protection stops it); stable: it decays.
  const double grow_b = max_current(lb, 0.12, 0.15) / std::max(max_current(lb, 0.03, 0.06), 1e-12);
  const double grow_g = max_current(lg, 0.12, 0.15) / std::max(max_current(lg, 0.0, 0.03), 1e-12);
  std::printf("[ stability ] envelope growth over ~90 ms: %.3g (stable), %.3g (unstable)\n", grow_g, grow_b);
  EXPECT_GT(grow_b, 3.0);
  EXPECT_LT(grow_g, 0.5);
  // Oscillation frequency of the unstable run from the zero crossings of the current reference,
  // against the predicted eigenvalue frequency.
  int crossings = 0;
  double t_first = -1.0, t_last = 0.0;
  for (std::size_t k = 1; k < lb.t.size(); ++k) {
    if (lb.t[k] < 0.03 || lb.t[k] > 0.15 || lb.faults[k] != 0u) continue;
    if ((lb.current_ref[k - 1](0) < 0.0) != (lb.current_ref[k](0) < 0.0)) {
      if (t_first < 0.0) t_first = lb.t[k];
      t_last = lb.t[k];
      ++crossings;
    }
  }
  if (crossings > 4) {
    const double f_sim = 0.5 * (crossings - 1) / (t_last - t_first);
    EXPECT_NEAR(f_sim / sb.dominant_frequency, 1.0, 0.2);
    std::printf("[ stability ] simulated oscillation %.0f Hz vs predicted %.0f Hz\n", f_sim, sb.dominant_frequency);
  }
}

//! Holds q0 for `length` seconds.
struct Hold {
  JointVec<> q0;
  double length;
  double duration() const { return length; }
  ddscara::TrajectorySample sample(double) const noexcept {
    ddscara::TrajectorySample s;
    s.q = q0;
    return s;
  }
};

//! Continuous poles s [1/s] of the free response y (sampled every dt) by Prony's method: least-squares
//! linear prediction y[n] = Σ a_k y[n-k] of the given order (minimum-norm solution, the order may exceed
//! the modes present), roots of the predictor polynomial mapped by s = ln(z) / dt.
std::vector<std::complex<double>> prony_poles(const std::vector<double>& y, int order, double dt) {
  const int rows = static_cast<int>(y.size()) - order;
  Eigen::MatrixXd H(rows, order);
  Eigen::VectorXd rhs(rows);
  for (int n = 0; n < rows; ++n) {
    for (int k = 0; k < order; ++k) H(n, k) = y[static_cast<std::size_t>(n + order - 1 - k)];
    rhs(n) = y[static_cast<std::size_t>(n + order)];
  }
  const Eigen::VectorXd a = H.completeOrthogonalDecomposition().solve(rhs);
  Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(order, order);
  companion.row(0) = a.transpose();
  for (int k = 1; k < order; ++k) companion(k, k - 1) = 1.0;
  const Eigen::VectorXcd z = companion.eigenvalues();
  std::vector<std::complex<double>> s;
  for (Eigen::Index k = 0; k < z.size(); ++k)
    if (std::abs(z(k)) > 1e-12) s.push_back(std::log(z(k)) / dt);
  return s;
}

TEST(ClosedLoopStability, SlowestModeIsTheRingingOfTheSimulatedArm) {
  // Issue 13 item 4: the slowest closed-loop mode (frequency, ζ = -Re s / |s|, s = ln z / T) of the
  // sampled-data analysis against the real Servo::step on the simulated compliant arm: a small torque
  // step on the shoulder link, then the free ringing of q_link fitted by Prony's method (independent of
  // the linear model: CVODE on the plant, the real servo, a least-squares fit). The identified pole
  // nearest the predicted one must match it in frequency and damping ratio.
  const ScaraModel m = paper();
  PlantConfig plant = PlantConfig::paper_default(m);
  plant.friction_scale = 0.0;  // Coulomb friction is not linear (and not in the linearization)
  ServoConfig servo = ServoConfig::paper_default(m);
  servo.dff_enabled = false;
  servo.velocity_ff_enabled = false;
  for (int a = 0; a < 2; ++a) {  // 30-bit encoders: quantization far below the test signal
    servo.axes[static_cast<std::size_t>(a)].encoder_counts_per_rev = std::int64_t{1} << 30;
    plant.encoder_counts_per_rev[static_cast<std::size_t>(a)] = std::int64_t{1} << 30;
  }
  const auto st = ddscara::sim::closed_loop_stability(m, servo, plant, kTheta47);
  ASSERT_TRUE(st.stable);
  ASSERT_FALSE(st.modes.empty());
  ASSERT_TRUE(std::isfinite(st.slowest_mode_frequency));
  // The summaries are the modes they name.
  EXPECT_EQ(st.slowest_mode_frequency, st.modes.front().frequency);
  double least = 1e9;
  for (const auto& md : st.modes) {
    EXPECT_GE(md.damped_frequency, st.modes.front().damped_frequency);
    least = std::min(least, md.damping_ratio);
    // s = ln z / T: |z| = exp(-ζ ω T), ω = 2π f.
    EXPECT_NEAR(std::abs(md.eigenvalue), std::exp(-md.damping_ratio * 2.0 * kPi * md.frequency / servo.current_loop_rate),
                1e-12);
  }
  EXPECT_EQ(st.least_damped_mode_damping_ratio, least);
  const double wn = 2.0 * kPi * st.slowest_mode_frequency, zeta = st.slowest_mode_damping_ratio;
  const std::complex<double> s_pred(-zeta * wn, wn * std::sqrt(1.0 - zeta * zeta));

  const double t_torque = 0.02, length = 1.0;
  ddscara::sim::SimOptions so;
  so.settle_time = 0.0;
  so.faults.external_torque_time = t_torque;
  so.faults.external_torque = JointVec<>(0.5, 0.0);  // [N·m]
  const auto log = ddscara::sim::simulate(m, Hold{JointVec<>(0.0, kTheta47), length}, servo, plant, so);
  ASSERT_EQ(log.final_faults, 0u);
  // Free response from 60 ms after the step (the fast modes have died out), decimated to 2 kHz.
  std::vector<double> y;
  const int every = 10;
  const double dt = every / servo.current_loop_rate;
  for (std::size_t j = 0; j < log.t.size(); j += every)
    if (log.t[j] >= t_torque + 0.06) y.push_back(log.q_link[j](0) - log.q_link.back()(0));
  // Order 48: enough for every mode left in the tail (order 24 underfits: 13.19 Hz, ζ 0.091).
  const auto poles = prony_poles(y, 48, dt);
  std::complex<double> best{};
  double bd = 1e300;
  for (const auto& sp : poles)
    if (std::abs(sp - s_pred) < bd) {
      bd = std::abs(sp - s_pred);
      best = sp;
    }
  const double f_id = std::abs(best) / (2.0 * kPi), zeta_id = -best.real() / std::abs(best);
  std::printf("[ modes ] slowest mode: analysis %.3f Hz, zeta %.4f; simulated ringing %.3f Hz, zeta %.4f; "
              "least damped %.1f Hz, zeta %.4f\n",
              st.slowest_mode_frequency, zeta, f_id, zeta_id, st.least_damped_mode_frequency,
              st.least_damped_mode_damping_ratio);
  EXPECT_NEAR(f_id / st.slowest_mode_frequency, 1.0, 0.005);
  EXPECT_NEAR(zeta_id, zeta, 0.05 * zeta + 0.002);
}

TEST(ClosedLoopStability, BalancedEigenvaluesKeepSlowModesOfABadlyScaledMatrix) {
  // The modes' accuracy does not depend on the units of the states: a one-tick matrix with known modes
  // (a 13 Hz pair at ζ = 0.078, a 270 Hz pair at ζ = 0.03, real and dead-beat eigenvalues), mixed by an
  // orthogonal matrix and then scaled by states spanning 1e-5 ... 1e5 (radians beside volts), gives its
  // slow mode's ζ back to 1e-6 from balanced_eigenvalues, where the unbalanced solver is far off.
  const double T = 5e-5;
  const auto pair = [T](double f, double zeta) {
    const double w = 2.0 * kPi * f;
    const std::complex<double> z = std::exp(std::complex<double>(-zeta * w, w * std::sqrt(1.0 - zeta * zeta)) * T);
    Eigen::Matrix2d b;
    b << z.real(), -z.imag(), z.imag(), z.real();
    return b;
  };
  const int n = 8;
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(n, n);
  Q.block<2, 2>(0, 0) = pair(13.0, 0.078);
  Q.block<2, 2>(2, 2) = pair(270.0, 0.03);
  Q(4, 4) = 0.9995;
  Q(5, 5) = 0.3;
  Q(6, 6) = 0.0;
  Q(7, 7) = -0.5;
  Eigen::MatrixXd R(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) R(i, j) = std::sin(1.0 + 3.0 * i + 7.0 * j * j);  // deterministic
  const Eigen::MatrixXd M = Eigen::HouseholderQR<Eigen::MatrixXd>(R).householderQ();
  Eigen::VectorXd scale(n);
  for (int i = 0; i < n; ++i) scale(i) = std::pow(10.0, -5.0 + 10.0 * i / (n - 1));
  const Eigen::MatrixXd P = scale.asDiagonal() * (M * Q * M.transpose()) * scale.cwiseInverse().asDiagonal();
  const auto slow_zeta = [T](const Eigen::VectorXcd& ev) {
    double best = 1e9, zeta = 0.0;
    for (Eigen::Index k = 0; k < ev.size(); ++k) {
      const std::complex<double> sp = std::log(ev(k)) / T;
      if (ev(k).imag() > 0.0 && std::abs(std::abs(sp) / (2.0 * kPi) - 13.0) < best) {
        best = std::abs(std::abs(sp) / (2.0 * kPi) - 13.0);
        zeta = -sp.real() / std::abs(sp);
      }
    }
    return zeta;
  };
  const double balanced = slow_zeta(ddscara::sim::detail::balanced_eigenvalues(P));
  const double plain = slow_zeta(P.eigenvalues());
  std::printf("[ balance ] 13 Hz mode, zeta 0.078: balanced %.9f, unbalanced %.9f\n", balanced, plain);
  EXPECT_NEAR(balanced, 0.078, 1e-6);
  EXPECT_GT(std::abs(plain - 0.078), 1e-3) << "the case no longer needs the balancing";
}

TEST(ClosedLoopStability, ModesAreSymmetricInTheta2LikeThePlant) {
  // The paper plant is symmetric in θ2 (the mass matrix depends on cos θ2), so the sampled-data loop's
  // eigenvalues are the same at ±θ2. Without the balancing the computed spectral radius differed by up
  // to 6e-5 between ±θ2 and a rounding-split real pair read as the slowest mode at -75° only.
  const ScaraModel m = paper();
  const ServoConfig servo = ServoConfig::paper_default(m);
  const PlantConfig plant = PlantConfig::paper_default(m);
  for (double deg : {25.0, 75.0, 100.0, 150.0}) {
    SCOPED_TRACE(deg);
    const auto p = ddscara::sim::closed_loop_stability(m, servo, plant, deg * kPi / 180.0);
    const auto n = ddscara::sim::closed_loop_stability(m, servo, plant, -deg * kPi / 180.0);
    EXPECT_NEAR(p.spectral_radius, n.spectral_radius, 1e-9);
    EXPECT_NEAR(p.slowest_mode_frequency, n.slowest_mode_frequency, 1e-6 * p.slowest_mode_frequency);
    EXPECT_NEAR(p.slowest_mode_damping_ratio, n.slowest_mode_damping_ratio, 1e-6);
    EXPECT_LT(p.slowest_mode_damping_ratio, 0.5);  // the cascade's lightly damped mode, not a split real pair
  }
}

TEST(ClosedLoopStability, SampledLoopMatricesAreTheAnalysedLoop) {
  // sampled_loop_matrices (the loop as matrices, for offline design: tools/slow_mode_design) is the loop whose
  // eigenvalues closed_loop_stability reports, and its current-reference injection enters through the current
  // PI's feedthrough Kcp + Kci T into the inverter's delay line of its own axis (delay 1: not yet the plant).
  const ScaraModel m = paper();
  const ServoConfig servo = ServoConfig::paper_default(m);
  const PlantConfig plant = PlantConfig::paper_default(m);
  for (double deg : {0.0, 150.0}) {
    SCOPED_TRACE(deg);
    const double th = deg * kPi / 180.0;
    const auto l = ddscara::sim::sampled_loop_matrices(m, servo, plant, th);
    const auto st = ddscara::sim::closed_loop_stability(m, servo, plant, th);
    const Eigen::Index n = l.phi.rows();
    ASSERT_EQ(n, ddscara::sim::kPlantStates + l.controller_states + 2 * plant.voltage_delay_ticks);
    EXPECT_NEAR(ddscara::sim::detail::balanced_eigenvalues(l.phi).cwiseAbs().maxCoeff(), st.spectral_radius, 1e-12);
    EXPECT_EQ(l.current_injection.topRows(ddscara::sim::kPlantStates).cwiseAbs().maxCoeff(), 0.0);
    for (int a = 0; a < 2; ++a) {
      const auto& c = servo.axes[static_cast<std::size_t>(a)];
      const Eigen::Index d = ddscara::sim::kPlantStates + l.controller_states;
      EXPECT_NEAR(l.current_injection(d + a, a), c.current_gain + c.current_integral_gain * l.period,
                  1e-12 * c.current_gain);
      EXPECT_EQ(l.current_injection(d + 1 - a, a), 0.0);
    }
    EXPECT_EQ(l.plant_a, Plant(m, plant).linearize(JointVec<>(0.0, th)).A);
  }
  ServoConfig slow = servo;
  slow.outer_loop_divider = 2;
  EXPECT_THROW(ddscara::sim::sampled_loop_matrices(m, slow, plant, 0.0), ddscara::ConfigError);
}

//! The paper servo with the filter banks of both axes reduced to slot 0 (the low-pass).
ServoConfig low_pass_only(const ServoConfig& s) {
  ServoConfig b = s;
  for (auto& ax : b.axes)
    for (std::size_t k = 1; k < ax.filters.slots.size(); ++k) ax.filters.slots[k].enabled = false;
  return b;
}

TEST(FrequencyResponse, PhaseMarginSignAgreesWithExactStability) {
  // The margin is read on the unwrapped phase: a loop that lags past -180° with |L| > 1 must read
  // negative, not the positive principal value. Reference: the exact sampled-data spectral radius,
  // on the compliant preset plant, for elbow banks that are stable and unstable (low-passes whose
  // lag is too much above the resonance, with and without the preset Bi-Quad).
  const ScaraModel m = paper();
  const PlantConfig plant = PlantConfig::paper_default(m);
  const ServoConfig preset = ServoConfig::paper_default(m);
  std::vector<ServoConfig> variants{preset, low_pass_only(preset)};
  ServoConfig off = preset;
  off.filters_enabled = false;
  variants.push_back(off);
  for (double fc : {150.0, 250.0, 700.0}) {
    for (bool with_biquad : {false, true}) {
      ServoConfig v = with_biquad ? preset : low_pass_only(preset);
      v.axes[1].filters.slots[0].schedule =
          ddscara::PostureSchedule::constant(ddscara::BiquadParams{2 * kPi * fc, 0.0, 2 * kPi * fc, 0.7});
      variants.push_back(v);
    }
  }
  int stable = 0, unstable = 0;
  for (const ServoConfig& v : variants) {
    const auto fr = ddscara::sim::frequency_response(m, v, plant, kTheta47, 1);
    const auto st = ddscara::sim::closed_loop_stability(m, v, plant, kTheta47);
    EXPECT_EQ(fr.phase_margin_deg > 0.0, st.stable)
        << "PM " << fr.phase_margin_deg << " deg, spectral radius " << st.spectral_radius;
    (st.stable ? stable : unstable) += 1;
  }
  EXPECT_GE(stable, 2);
  EXPECT_GE(unstable, 2);
}

TEST(PaperPreset, UnfilteredElbowLoopIsUnstableAndTheScheduledFiltersStabilizeIt) {
  // Issue 3's proof on the seed's platform. The elbow's motor side is 1/40 of its inertia
  // (PlantConfig::paper_default): above the 272 Hz resonance the velocity loop's gain is 40x the
  // rigid one, it crosses 0 dB near 1.4 kHz where the sampling, the inverter's one-tick delay and
  // the current loop lag by more than 90°, and the unfiltered loop is unstable at every posture.
  // The preset's scheduled Bi-Quads (eq. 24, tuned by tune_filters) lower that gain and give the
  // loop its phase margin back.
  const ScaraModel m = paper();
  const PlantConfig plant = PlantConfig::paper_default(m);
  const ServoConfig preset = ServoConfig::paper_default(m);
  ServoConfig off = preset;
  off.filters_enabled = false;
  double min_pm = 1e9, max_radius = 0.0, pm47[2] = {0, 0};
  for (int deg = -150; deg <= 150; deg += 25) {
    const double th = deg * kPi / 180.0;
    const auto su = ddscara::sim::closed_loop_stability(m, off, plant, th);
    const auto ss = ddscara::sim::closed_loop_stability(m, preset, plant, th);
    EXPECT_FALSE(su.stable) << deg << " deg";
    EXPECT_TRUE(ss.stable) << deg << " deg";
    EXPECT_LT(ddscara::sim::frequency_response(m, off, plant, th, 1).phase_margin_deg, 0.0) << deg << " deg";
    max_radius = std::max(max_radius, ss.spectral_radius);
    for (int a = 0; a < 2; ++a) min_pm = std::min(min_pm, ddscara::sim::frequency_response(m, preset, plant, th, a).phase_margin_deg);
  }
  const auto u47 = ddscara::sim::frequency_response(m, off, plant, kTheta47, 1);
  const auto su47 = ddscara::sim::closed_loop_stability(m, off, plant, kTheta47);
  for (int a = 0; a < 2; ++a) pm47[a] = ddscara::sim::frequency_response(m, preset, plant, kTheta47, a).phase_margin_deg;
  std::printf("[ proof ] theta2 = 47 deg, elbow: unfiltered PM %.1f deg at %.0f Hz, spectral radius %.5f (%.0f Hz); "
              "scheduled filters PM %.1f deg (shoulder %.1f deg); worst PM over -150..150 deg %.1f deg, "
              "largest spectral radius %.6f\n",
              u47.phase_margin_deg, u47.crossover_frequency, su47.spectral_radius, su47.dominant_frequency, pm47[1],
              pm47[0], min_pm, max_radius);
  EXPECT_GT(min_pm, 30.0);
  // Time domain. (a) Friction-free plant, 30-bit encoders (what the linear analysis assumes), a
  // 0.1 µrad step at 47°: unfiltered, the elbow current oscillates at the predicted frequency with
  // an envelope growing at the predicted rate ln(radius) · f_cur until the voltage clamp holds it;
  // with the preset it decays.
  const JointVec<> q0(0.0, kTheta47);
  ddscara::sim::SimOptions opt;
  opt.settle_time = 0.04;
  PlantConfig ideal = plant;
  ideal.friction_scale = 0.0;
  ServoConfig off_fine = off, preset_fine = preset;
  for (std::size_t a = 0; a < 2; ++a) {
    ideal.encoder_counts_per_rev[a] = std::int64_t{1} << 30;
    off_fine.axes[a].encoder_counts_per_rev = preset_fine.axes[a].encoder_counts_per_rev = std::int64_t{1} << 30;
  }
  const ddscara::ScurveTrajectory tiny(q0, q0 + JointVec<>(1e-7, 1e-7), 0.002);
  const auto lu = ddscara::sim::simulate(m, tiny, off_fine, ideal, opt);
  const auto lf = ddscara::sim::simulate(m, tiny, preset_fine, ideal, opt);
  const double a1 = axis_current(lu, 1, 0.004, 0.006), a2 = axis_current(lu, 1, 0.012, 0.014);
  const double rate_sim = std::log(a2 / a1) / 0.008;
  const double rate_pred = std::log(su47.spectral_radius) * preset.current_loop_rate;
  EXPECT_NEAR(rate_sim / rate_pred, 1.0, 0.2);
  EXPECT_LT(axis_current(lf, 1, 0.03, 0.04), 0.1 * axis_current(lf, 1, 0.0, 0.002));
  int crossings = 0;
  double t_first = -1.0, t_last = 0.0;
  for (std::size_t k = 1; k < lu.t.size(); ++k) {
    if (lu.t[k] < 0.002 || lu.t[k] > 0.014) continue;
    if ((lu.current_ref[k - 1](1) < 0.0) != (lu.current_ref[k](1) < 0.0)) {
      if (t_first < 0.0) t_first = lu.t[k];
      t_last = lu.t[k];
      ++crossings;
    }
  }
  ASSERT_GT(crossings, 10);
  const double f_sim = 0.5 * (crossings - 1) / (t_last - t_first);
  EXPECT_NEAR(f_sim / su47.dominant_frequency, 1.0, 0.05);
  // (b) The full preset plant (Coulomb friction, 23-bit encoders), a 10 µrad step: friction's steep
  // slope at small speeds damps the smallest oscillations, so the unfiltered elbow settles into a
  // sustained ringing at the encoder-count level instead of growing; with the preset it dies out.
  const ddscara::ScurveTrajectory step(q0, q0 + JointVec<>(1e-5, 1e-5), 0.002);
  opt.settle_time = 0.06;
  const auto nu = ddscara::sim::simulate(m, step, off, plant, opt);
  const auto nf = ddscara::sim::simulate(m, step, preset, plant, opt);
  const double ring_u = axis_current(nu, 1, 0.04, 0.06), ring_f = axis_current(nf, 1, 0.04, 0.06);
  EXPECT_GT(ring_u, 3.0 * ring_f);
  std::printf("[ proof ] time domain, ideal plant: unfiltered grows at %.0f 1/s (predicted %.0f 1/s) at %.0f Hz "
              "(predicted %.0f Hz); full plant: elbow ringing after 40 ms %.3f A unfiltered vs %.3f A preset\n",
              rate_sim, rate_pred, f_sim, su47.dominant_frequency, ring_u, ring_f);
}

TEST(PaperPreset, FilterScheduleIsTheTunersOutput) {
  // ServoConfig::paper_default's Bi-Quads are tune_filters' output (include/ddscara/core/
  // paper_filter_schedule.hpp, written by tools/gen_paper_filters): rerun the tuner on the same
  // base and compare knot by knot.
  const ScaraModel m = paper();
  const PlantConfig plant = PlantConfig::paper_default(m);
  const ServoConfig preset = ServoConfig::paper_default(m);
  const auto tuned = ddscara::sim::tune_filters(m, low_pass_only(preset), plant);
  EXPECT_TRUE(tuned.stable);
  std::printf("[ tuner ] worst PM %.1f / %.1f deg, worst peak sensitivity %.2f / %.2f dB, radius %.6f\n",
              tuned.worst_phase_margin_deg[0], tuned.worst_phase_margin_deg[1], tuned.worst_peak_sensitivity_db[0],
              tuned.worst_peak_sensitivity_db[1], tuned.max_spectral_radius);
  for (int a = 0; a < 2; ++a)
    for (std::size_t k = 0; k < preset.axes[0].filters.slots.size(); ++k) {
      const auto& want = preset.axes[static_cast<std::size_t>(a)].filters.slots[k];
      const auto& got = tuned.servo.axes[static_cast<std::size_t>(a)].filters.slots[k];
      ASSERT_EQ(want.enabled, got.enabled) << "axis " << a << " slot " << k << ": run tools/gen_paper_filters";
      if (!want.enabled) continue;
      EXPECT_EQ(want.type, got.type);
      const auto kw = want.schedule.knots(), kg = got.schedule.knots();
      ASSERT_EQ(kw.size(), kg.size());
      for (std::size_t j = 0; j < kw.size(); ++j) {
        EXPECT_NEAR(kw[j].theta2, kg[j].theta2, 1e-12);
        EXPECT_NEAR(kw[j].params.wz / kg[j].params.wz, 1.0, 1e-6) << "axis " << a << " slot " << k;
        EXPECT_NEAR(kw[j].params.wp / kg[j].params.wp, 1.0, 1e-6);
        EXPECT_NEAR(kw[j].params.xz, kg[j].params.xz, 1e-9);
        EXPECT_NEAR(kw[j].params.xp, kg[j].params.xp, 1e-9);
      }
    }
}

//! Knots of `slot` mirror at θ2 -> -θ2 (same parameters), within relative tolerance `tol`.
void expect_mirrored(const ddscara::FilterSlotConfig& slot, const char* what, double tol) {
  const auto k = slot.schedule.knots();
  for (std::size_t j = 0; j < k.size(); ++j) {
    const auto& a = k[j];
    const auto& b = k[k.size() - 1 - j];
    SCOPED_TRACE(std::string(what) + " knot " + std::to_string(j));
    EXPECT_NEAR(a.theta2, -b.theta2, 1e-12);
    EXPECT_NEAR(a.params.wz / b.params.wz, 1.0, tol);
    EXPECT_NEAR(a.params.wp / b.params.wp, 1.0, tol);
    EXPECT_NEAR(a.params.xz / b.params.xz, 1.0, tol);
    EXPECT_NEAR(a.params.xp / b.params.xp, 1.0, tol);
  }
}

TEST(TuneFilters, SchedulesAreSymmetricInTheta2LikeThePlant) {
  // The plant depends on θ2 through cos θ2 only (eqs. 11-14, at rest), so its modes are even in θ2; the
  // tuner's tracks and schedules on the symmetric default grid must be too. (They were not: at -150° and
  // -112.5° the lone elbow peak was ranked into the low track, and the elbow knots copied -75°'s.)
  const ScaraModel m = paper();
  const PlantConfig plant = PlantConfig::paper_default(m);
  Plant p(m, plant);
  for (double th : {0.3, 1.3, 2.6}) {
    const auto a = p.linearize(JointVec<>(0.0, th)).mode_frequencies;
    const auto b = p.linearize(JointVec<>(0.0, -th)).mode_frequencies;
    for (Eigen::Index k = 0; k < a.size(); ++k) EXPECT_NEAR(a(k) / b(k), 1.0, 1e-9) << th;
  }
  const ServoConfig base = low_pass_only(ServoConfig::paper_default(m));
  for (bool optimize : {false, true}) {
    ddscara::sim::TuneFiltersOptions opt;
    opt.optimize_shape = optimize;
    const auto tuned = ddscara::sim::tune_filters(m, base, plant, opt);
    const std::size_t n = tuned.theta2_grid.size();
    for (std::size_t g = 0; g < n; ++g) ASSERT_NEAR(tuned.theta2_grid[g], -tuned.theta2_grid[n - 1 - g], 1e-12);
    for (int a = 0; a < 2; ++a)
      for (std::size_t g = 0; g < n; ++g)
        for (std::size_t r = 0; r < tuned.peak_frequencies[0][0].size(); ++r) {
          const double x = tuned.peak_frequencies[static_cast<std::size_t>(a)][g][r];
          const double y = tuned.peak_frequencies[static_cast<std::size_t>(a)][n - 1 - g][r];
          EXPECT_EQ(std::isnan(x), std::isnan(y)) << "axis " << a << " posture " << g << " track " << r;
          if (!std::isnan(x) && !std::isnan(y)) {
            EXPECT_NEAR(x / y, 1.0, 1e-6) << "axis " << a << " posture " << g << " track " << r;
          }
        }
    for (int a = 0; a < 2; ++a)
      for (const auto& slot : tuned.servo.axes[static_cast<std::size_t>(a)].filters.slots)
        if (slot.enabled && slot.type == ddscara::FilterType::Biquad) {
          expect_mirrored(slot, optimize ? "optimized" : "heuristic", 1e-6);
        }
  }
  // The generated preset table (the tuner's output, PaperPreset.FilterScheduleIsTheTunersOutput).
  for (const auto& ax : ServoConfig::paper_default(m).axes)
    for (const auto& slot : ax.filters.slots)
      if (slot.enabled && slot.type == ddscara::FilterType::Biquad) {
        expect_mirrored(slot, "paper_default", 1e-6);
      }
}

TEST(TuneFilters, HeuristicNotchesFollowTheElbowMode) {
  // optimize_shape = false: notch-shaped Bi-Quads at the peaks, widths from the peaks; the elbow
  // slot's zero frequency tracks the plant's elbow mode over θ2.
  const ScaraModel m = paper();
  const PlantConfig plant = PlantConfig::paper_default(m);
  ddscara::sim::TuneFiltersOptions opt;
  opt.optimize_shape = false;
  opt.min_frequency = 150.0;
  const auto tuned = ddscara::sim::tune_filters(m, low_pass_only(ServoConfig::paper_default(m)), plant, opt);
  const auto& slot = tuned.servo.axes[1].filters.slots[1];
  ASSERT_TRUE(slot.enabled);
  const auto p47 = slot.schedule.evaluate(kTheta47);
  EXPECT_DOUBLE_EQ(p47.wz, p47.wp);
  Plant p0(m, plant);
  for (double th : {0.0, kTheta47, 2.5}) {
    const double f = slot.schedule.evaluate(th).wz / (2.0 * kPi);
    EXPECT_NEAR(f, p0.linearize(JointVec<>(0.0, th)).mode_frequencies(2), 0.03 * f) << th;
  }
}

TEST(FrequencyResponse, MarginsAreReadWhereTheyOccur) {
  // The elbow at 47° crosses 0 dB several times. The phase margin is read at the crossing where it
  // is smallest (crossover_frequency), which for the scheduled filters is not the highest crossing;
  // checked against the phase of L evaluated at that frequency (a second call, on a two-point grid).
  // Unstable loops: a negative gain margin, |L| > 1 where the phase crosses -180°, and no peak
  // sensitivity.
  const ScaraModel m = paper();
  const PlantConfig plant = PlantConfig::paper_default(m);
  const ServoConfig preset = ServoConfig::paper_default(m);
  ServoConfig off = preset;
  off.filters_enabled = false;
  FrequencyResponseOptions opt;
  opt.f_max = 3000.0;
  opt.points = 1500;
  const auto on = ddscara::sim::frequency_response(m, preset, plant, kTheta47, 1, opt);
  ASSERT_GE(on.crossings.size(), 2u);
  ASSERT_EQ(on.crossings.size(), on.crossing_phase_margins_deg.size());
  std::size_t imin = 0;
  for (std::size_t c = 0; c < on.crossings.size(); ++c)
    if (on.crossing_phase_margins_deg[c] < on.crossing_phase_margins_deg[imin]) imin = c;
  EXPECT_EQ(on.crossover_frequency, on.crossings[imin]);
  EXPECT_EQ(on.phase_margin_deg, on.crossing_phase_margins_deg[imin]);
  EXPECT_LT(on.crossover_frequency, on.crossings.back()) << "the smallest margin is not at the highest crossing here";
  FrequencyResponseOptions one;
  one.frequencies = {on.crossover_frequency, 1.0001 * on.crossover_frequency};  // >= 2 points; [0] is read
  const auto at = ddscara::sim::frequency_response(m, preset, plant, kTheta47, 1, one);
  EXPECT_NEAR(std::abs(at.open_loop[0]), 1.0, 0.01);
  const double phi = std::arg(at.open_loop[0]) * 180.0 / kPi;  // principal value; lagging here
  EXPECT_NEAR(on.phase_margin_deg, 180.0 + phi, 0.5);
  EXPECT_GT(on.gain_margin_db, 0.0);
  EXPECT_TRUE(std::isfinite(on.peak_sensitivity_db));

  {
    const auto u = ddscara::sim::frequency_response(m, off, plant, kTheta47, 1, opt);
    EXPECT_LT(u.phase_margin_deg, 0.0);
    EXPECT_LT(u.gain_margin_db, 0.0) << "unstable: the gain must fall by |GM| to reach -1";
    EXPECT_TRUE(std::isnan(u.peak_sensitivity_db));
    // |L| at the -180° crossing nearest in magnitude is 10^(-GM/20) > 1: find it on the grid.
    double best = 1e9;
    for (std::size_t k = 0; k + 1 < u.frequency.size(); ++k) {
      const double a0 = std::arg(u.open_loop[k]), a1 = std::arg(u.open_loop[k + 1]);
      // -180° crossing of the principal value: the sign of the imaginary part flips with Re < 0.
      if (u.open_loop[k].real() < 0.0 && (u.open_loop[k].imag() > 0.0) != (u.open_loop[k + 1].imag() > 0.0) &&
          std::abs(a0 - a1) > kPi) {
        const double db = 20.0 * std::log10(0.5 * (std::abs(u.open_loop[k]) + std::abs(u.open_loop[k + 1])));
        if (db > 0.0) best = std::min(best, db);
      }
    }
    EXPECT_NEAR(u.gain_margin_db, -best, 0.2);
  }
}

TEST(FrequencyResponse, RejectsBadArguments) {
  const ScaraModel m = paper();
  const ServoConfig s = ServoConfig::paper_default(m);
  EXPECT_THROW(ddscara::sim::frequency_response(m, s, PlantConfig::paper_default(m), 0.8, 2), ddscara::ConfigError);
  EXPECT_THROW(ddscara::sim::frequency_response(m, s, PlantConfig::paper_default(m), std::nan(""), 0), ddscara::ConfigError);
  ddscara::sim::TuneFiltersOptions bad;
  bad.max_filters = 0;
  EXPECT_THROW(ddscara::sim::tune_filters(m, s, PlantConfig::paper_default(m), bad), ddscara::ConfigError);
  const auto tune_error = [&](const ddscara::sim::TuneFiltersOptions& o) {
    try {
      ddscara::sim::tune_filters(m, s, PlantConfig::paper_default(m), o);
    } catch (const ddscara::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  ddscara::sim::TuneFiltersOptions o;
  o.min_frequency = -1.0;
  EXPECT_NE(tune_error(o).find("min_frequency = -1"), std::string::npos) << tune_error(o);
  o = {};
  o.theta2_grid = {0.1, 0.5, 0.1};
  EXPECT_NE(tune_error(o).find("twice"), std::string::npos) << tune_error(o);
  o = {};
  o.evaluation_points = 100000;
  EXPECT_NE(tune_error(o).find("evaluation_points = 100000"), std::string::npos) << tune_error(o);
  o = {};
  o.candidate_pole_ratio = {1.5};
  EXPECT_NE(tune_error(o).find("candidate_pole_ratio contains 1.5"), std::string::npos) << tune_error(o);
  o = {};
  o.candidate_pole_damping = {0.1};  // all below min_width = 0.15
  EXPECT_NE(tune_error(o).find("min_width"), std::string::npos) << tune_error(o);
  ServoConfig k2 = s;
  k2.outer_loop_divider = 2;
  EXPECT_THROW(ddscara::sim::closed_loop_stability(m, k2, PlantConfig::paper_default(m), 0.8), ddscara::ConfigError);
}

}  // namespace
