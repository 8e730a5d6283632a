// Tests of the frequency response, margins, sampled-data stability and filter placement
// (include/ddscara/sim/frequency_response.hpp).
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/sim/closed_loop.hpp>
#include <ddscara/sim/frequency_response.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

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
  const auto fr = ddscara::sim::frequency_response(m, servo, PlantConfig::rigid(), kTheta47, 0, opt);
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
  EXPECT_LT(find(a0, a0.mode_frequencies[1]), 0.05);
  EXPECT_LT(find(a1, a1.mode_frequencies[2]), 0.05);
  // The elbow mode moves with θ2 (M(θ2) enters the eigenproblem) and the FRF peak follows it.
  const auto b1 = ddscara::sim::frequency_response(m, servo, plant, 0.0, 1);
  EXPECT_GT(b1.mode_frequencies[2], a1.mode_frequencies[2] + 20.0);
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

TEST(ClosedLoopStability, PredictionMatchesNonlinearSimulation) {
  // Friction-free rigid arm (friction would damp small oscillations): the default servo is stable;
  // velocity gains x6 with the 1 kHz low-pass push the crossover into its phase lag: unstable.
  const ScaraModel m = paper();
  PlantConfig plant = PlantConfig::rigid();
  plant.friction_scale = 0.0;
  ServoConfig good = ServoConfig::paper_default(m);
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

TEST(TuneFilters, ScheduledBiquadsRestoreTheDesignCrossover) {
  // The compliance leaves only the motor-side inertia above the 74 Hz shoulder resonance, so the
  // unfiltered velocity loop of axis 0 crosses 0 dB on that plateau (~300 Hz, 7x the 40 Hz design
  // bandwidth). The scheduled two-mass Bi-Quads (eq. 24, ωz at the resonance, ωp at the
  // anti-resonance) cancel the plateau: the crossover returns near the design value with a phase
  // margin, and the sampled-data loop is stable at every posture of the grid.
  const ScaraModel m = paper();
  const PlantConfig plant = PlantConfig::paper_default(m);
  ServoConfig base = ServoConfig::paper_default(m);
  base.filters_enabled = false;
  ddscara::sim::TuneFiltersOptions opt;
  opt.min_frequency = 60.0;
  opt.compensate_antiresonance = true;
  opt.keep_low_pass = false;
  const auto tuned = ddscara::sim::tune_filters(m, base, plant, opt);
  const auto off = ddscara::sim::frequency_response(m, base, plant, kTheta47, 0);
  const auto on = ddscara::sim::frequency_response(m, tuned.servo, plant, kTheta47, 0);
  std::printf("[ filters ] axis 0, theta2 = 47 deg: unfiltered crossover %.0f Hz (PM %.1f deg), scheduled filters "
              "crossover %.1f Hz, PM %.1f deg, GM %.1f dB\n",
              off.crossover_frequency, off.phase_margin_deg, on.crossover_frequency, on.phase_margin_deg,
              on.gain_margin_db);
  EXPECT_GT(off.crossover_frequency, 200.0);
  EXPECT_LT(on.crossover_frequency, 100.0);
  EXPECT_GT(on.phase_margin_deg, 30.0);
  EXPECT_GT(on.gain_margin_db, 10.0);
  for (double th2 : tuned.theta2_grid) {
    const auto st = ddscara::sim::closed_loop_stability(m, tuned.servo, plant, th2);
    EXPECT_TRUE(st.stable) << th2;
  }
  // The schedule follows the posture: the zero frequency of axis 1's filter tracks the elbow mode.
  const auto& slot = tuned.servo.axes[1].filters.slots[0];
  ASSERT_TRUE(slot.enabled);
  const double f0 = slot.schedule.evaluate(0.0).wz / (2.0 * kPi), f47 = slot.schedule.evaluate(kTheta47).wz / (2.0 * kPi);
  Plant p0(m, plant);
  EXPECT_NEAR(f0, p0.linearize(JointVec<>(0.0, 0.0)).mode_frequencies(2), 0.05 * f0);
  EXPECT_NEAR(f47, p0.linearize(JointVec<>(0.0, kTheta47)).mode_frequencies(2), 0.05 * f47);
}

TEST(FrequencyResponse, RejectsBadArguments) {
  const ScaraModel m = paper();
  const ServoConfig s = ServoConfig::paper_default(m);
  EXPECT_THROW(ddscara::sim::frequency_response(m, s, PlantConfig::paper_default(m), 0.8, 2), ddscara::ConfigError);
  EXPECT_THROW(ddscara::sim::frequency_response(m, s, PlantConfig::paper_default(m), std::nan(""), 0), ddscara::ConfigError);
  ddscara::sim::TuneFiltersOptions bad;
  bad.max_filters = 0;
  EXPECT_THROW(ddscara::sim::tune_filters(m, s, PlantConfig::paper_default(m), bad), ddscara::ConfigError);
  ServoConfig k2 = s;
  k2.outer_loop_divider = 2;
  EXPECT_THROW(ddscara::sim::closed_loop_stability(m, k2, PlantConfig::paper_default(m), 0.8), ddscara::ConfigError);
}

}  // namespace
