// Two-axis servo: configuration errors, current-loop bandwidth against an exactly discretized R-L
// plant, closed-loop tracking on a rigid coupled arm integrated in the test (DFF on/off),
// encoder velocity, outer-loop divider, back-EMF decoupling, voltage limit, phase-current input and
// dq cross-coupling decoupling against a dq machine model integrated in the test, every protection
// (latched, safe output, never NaN), random-garbage robustness and "never allocates".
#include <support/alloc_counter.hpp>  // the one TU of servo_tests with the counting allocator
#include <support/full_filter_bank.hpp>
#include <support/random_states.hpp>

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/core/servo.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace ddscara {
namespace {

constexpr double kPi = 3.14159265358979323846;

ScaraModel paper_model() { return ScaraModel(paper_ddscara()); }

std::string config_error(const ScaraModel& m, const ServoConfig& c) {
  try {
    Servo s(m, c);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

// Encoder counts of link angle q on axis i, computed independently of the servo.
std::int64_t counts(const ScaraModel& m, const ServoConfig& c, int i, double q) {
  const double cpr = static_cast<double>(c.axes[static_cast<std::size_t>(i)].encoder_counts_per_rev);
  return static_cast<std::int64_t>(std::floor(q * m.ratio()(i) * cpr / (2 * kPi)));
}

// Rigid coupled arm (eqs. 21-22 via forward_dynamics) + per-axis R-L motor with back-EMF Ke = Kt,
// voltage held over each tick: the electrical ODE L di/dt = u - R i - Ke N v is integrated exactly
// for v frozen over the tick, the mechanics by 4 semi-implicit Euler substeps.
struct RigidPlant {
  const ScaraModel& m;
  JointVec<> q{JointVec<>::Zero()}, v{JointVec<>::Zero()}, i{JointVec<>::Zero()};
  void advance(const JointVec<>& u, double T) {
    for (int k = 0; k < kNumJoints; ++k) {
      const JointParams& jp = m.params().joints[static_cast<std::size_t>(k)];
      const double a = std::exp(-jp.resistance * T / jp.inductance);
      const double emf = jp.torque_constant * jp.ratio * v(k);
      i(k) = a * i(k) + (1 - a) * (u(k) - emf) / jp.resistance;
    }
    const int sub = 4;
    for (int s = 0; s < sub; ++s) {
      const JointVec<> tau = m.torque_constant().cwiseProduct(i);
      v += forward_dynamics<double>(m, q, v, tau, 1e-3) * (T / sub);
      q += v * (T / sub);
    }
  }
};

struct Tracking {
  JointVec<> mae{JointVec<>::Zero()}, max_err{JointVec<>::Zero()}, peak_current{JointVec<>::Zero()};
  std::uint32_t faults{0};
};

Tracking run_move(const ScaraModel& m, const ServoConfig& cfg, const ScurveTrajectory& tr, double t_end) {
  Servo servo(m, cfg);
  RigidPlant plant{m};
  plant.q = tr.sample(0.0).q;
  servo.reset(plant.q);
  ServoInput in;
  Tracking r;
  const int n = static_cast<int>(t_end / servo.dt());
  for (int k = 0; k < n; ++k) {
    in.setpoint = tr.sample(k * servo.dt());
    for (int a = 0; a < kNumJoints; ++a) in.encoder_counts[static_cast<std::size_t>(a)] = counts(m, cfg, a, plant.q(a));
    in.current_q = plant.i;
    const ServoOutput out = servo.step(in);
    r.faults |= out.faults;
    const JointVec<> e = (in.setpoint.q - plant.q).cwiseAbs();
    r.mae += e;
    r.max_err = r.max_err.cwiseMax(e);
    r.peak_current = r.peak_current.cwiseMax(plant.i.cwiseAbs());
    plant.advance(out.voltage_q, servo.dt());
  }
  r.mae /= n;
  return r;
}

TEST(Servo, ConfigurationErrorsNameFieldValueAndLimit) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  EXPECT_EQ(config_error(m, c), "");
  ServoConfig b = c;
  b.current_loop_rate = 0.0;
  EXPECT_NE(config_error(m, b).find("current_loop_rate = 0"), std::string::npos) << config_error(m, b);
  b = c;
  b.outer_loop_divider = 0;
  EXPECT_NE(config_error(m, b).find("outer_loop_divider = 0"), std::string::npos);
  b = c;
  b.axes[1].continuous_current = 40.0;
  EXPECT_NE(config_error(m, b).find("axes[1].continuous_current = 40"), std::string::npos) << config_error(m, b);
  b = c;
  b.axes[0].following_error_limit = -1.0;
  EXPECT_NE(config_error(m, b).find("axes[0].following_error_limit = -1"), std::string::npos);
  b = c;
  b.axes[0].filters.slots[1].schedule = PostureSchedule::constant(BiquadParams{2 * kPi * 272.0, 0.0, 2 * kPi * 272.0, 0.0});
  const std::string msg = config_error(m, b);
  EXPECT_NE(msg.find("axes[0].filters.slots[1]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("xp = 0"), std::string::npos) << msg;
  // Filter frequencies are checked against the OUTER loop rate, where the bank runs.
  b = c;
  b.outer_loop_divider = 40;  // 500 Hz: the 272 Hz notch is above 0.45 x 500 Hz
  // The Elastic default's 400 Hz reference filter is refused first at that rate (< 0.05 x 500 Hz) ...
  EXPECT_NE(config_error(m, b).find("dff_elastic.reference_filter_cutoff = 400"), std::string::npos)
      << config_error(m, b);
  b.dff_model = DffModel::Rigid;  // ... with eq. (25) the filter bank's own limit shows
  EXPECT_NE(config_error(m, b).find("0.45 fs"), std::string::npos) << config_error(m, b);
  // A huge finite velocity_limit: the derived jump limit would not fit an int64 (the old cast was UB).
  b = c;
  b.axes[0].velocity_limit = 1e300;
  EXPECT_NE(config_error(m, b).find("axes[0].velocity_limit = 1e+300"), std::string::npos) << config_error(m, b);
  EXPECT_NE(config_error(m, b).find("< 2^62"), std::string::npos) << config_error(m, b);
  b.axes[0].encoder_max_jump = 100000;  // an explicit jump limit needs no derived term
  EXPECT_EQ(config_error(m, b), "");
  b = c;
  b.axes[1].encoder_max_jump = std::numeric_limits<std::int64_t>::max();
  EXPECT_NE(config_error(m, b).find("axes[1].encoder_max_jump"), std::string::npos) << config_error(m, b);
  b = c;
  b.axes[0].encoder_count_modulus = 3;
  EXPECT_NE(config_error(m, b).find("axes[0].encoder_count_modulus = 3"), std::string::npos) << config_error(m, b);
  b.axes[0].encoder_count_modulus = 8000;  // < 2 x the derived 5343-count jump limit
  EXPECT_NE(config_error(m, b).find("> 2 x the per-tick jump limit"), std::string::npos) << config_error(m, b);
  b = c;
  b.axes[1].i2t_reset_level = 0.0;
  EXPECT_NE(config_error(m, b).find("axes[1].i2t_reset_level = 0"), std::string::npos) << config_error(m, b);
}

TEST(Servo, CurrentLoopBandwidthAgainstExactRLPlant) {
  // Rotor held (v = 0): the q-axis circuit is R-L; with Kcp = L wc, Kci = R wc the closed loop is
  // ~ wc / (s + wc): the step response reaches 63 % after ~ 1/wc (159 µs for 1 kHz).
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_enabled = false;
  c.velocity_ff_enabled = false;
  c.filters_enabled = false;  // i_ref must be a clean step
  // Drive a current reference through the velocity loop: a small position error with Kpp, Kvp
  // gives i_ref; integrators off so it stays constant.
  for (auto& a : c.axes) a.velocity_integral_gain = 0.0;
  Servo s2(m, c);
  s2.reset(JointVec<>::Zero());
  ServoInput in;
  in.setpoint.q = JointVec<>(0.002, 0.002);
  JointVec<> i = JointVec<>::Zero();
  double t63[2] = {-1, -1};
  JointVec<> i_ref = JointVec<>::Zero();
  for (int k = 0; k < 400; ++k) {
    in.current_q = i;
    const ServoOutput out = s2.step(in);
    ASSERT_EQ(out.faults, 0u);
    i_ref = out.current_ref;
    for (int a = 0; a < 2; ++a) {
      const JointParams& jp = m.params().joints[static_cast<std::size_t>(a)];
      const double e = std::exp(-jp.resistance * s2.dt() / jp.inductance);
      i(a) = e * i(a) + (1 - e) * out.voltage_q(a) / jp.resistance;
      if (t63[a] < 0 && i(a) >= 0.632 * i_ref(a)) t63[a] = (k + 1) * s2.dt();
    }
  }
  for (int a = 0; a < 2; ++a) {
    std::printf("axis %d: i_ref %.3f A, 63 %% rise after %.0f us (1/wc = 159 us), i(20 ms) = %.4f A\n", a,
                i_ref(a), t63[a] * 1e6, i(a));
    EXPECT_GT(t63[a], 100e-6);
    EXPECT_LT(t63[a], 260e-6);
    EXPECT_NEAR(i(a), i_ref(a), 1e-3 * std::abs(i_ref(a)));  // integral action: no steady error
  }
}

TEST(Servo, TracksSCurveOnRigidArmAndDffReducesError) {
  // A rigid arm has no resonance; the default bank's 20 Hz Bi-Quad (placed for the seed's 20 Hz
  // mode) then only costs loop gain near 20 Hz, so the bank is measured both on and off.
  const ScaraModel m = paper_model();
  const ScurveTrajectory tr(JointVec<>(0.0, 0.5), JointVec<>(1.2, 1.6), 0.6);
  for (bool filters : {true, false}) {
    ServoConfig on = ServoConfig::paper_default(m);
    on.dff_model = DffModel::Rigid;  // a rigid arm: eq. (25), not the Elastic default (compliant plant)
    on.filters_enabled = filters;
    ServoConfig off = on;
    off.dff_enabled = false;
    const Tracking a = run_move(m, on, tr, 0.8);
    const Tracking b = run_move(m, off, tr, 0.8);
    EXPECT_EQ(a.faults, 0u);
    EXPECT_EQ(b.faults, 0u);
    const double r0 = b.mae(0) / a.mae(0), r1 = b.mae(1) / a.mae(1);
    std::printf("rigid arm, S-curve (0,0.5)->(1.2,1.6) rad in 0.6 s, filters %s: MAE with DFF %.4f / %.4f deg, "
                "without %.4f / %.4f deg, ratio %.1f / %.1f; max err with DFF %.4f / %.4f deg; peak current "
                "%.2f / %.2f A\n",
                filters ? "on" : "off", a.mae(0) * 180 / kPi, a.mae(1) * 180 / kPi, b.mae(0) * 180 / kPi,
                b.mae(1) * 180 / kPi, r0, r1, a.max_err(0) * 180 / kPi, a.max_err(1) * 180 / kPi,
                a.peak_current(0), a.peak_current(1));
    const std::string tag = filters ? "filters_on" : "filters_off";
    RecordProperty("dff_mae_ratio_axis0_" + tag, std::to_string(r0));
    RecordProperty("dff_mae_ratio_axis1_" + tag, std::to_string(r1));
    EXPECT_LT(a.max_err.maxCoeff(), (filters ? 0.05 : 0.01) * kPi / 180) << tag;
    EXPECT_GT(r0, 3.0) << tag;
    EXPECT_GT(r1, 3.0) << tag;
  }
}

TEST(Servo, IncrementalFilterUpdateStaysWithinToleranceOfEveryTickUpdate) {
  // Two servos with the full banks (low-pass, notch, 2 Bi-Quads per axis, scheduled) on identical inputs:
  // the default FilterUpdate::Incremental (one scheduled slot of the two banks per tick) and the per-tick
  // reference EveryTick. The elbow sweeps its whole range in 0.6 s (peak ≈ 14 rad/s, just below the
  // 15 rad/s velocity-command clamp); the measured angles carry a 150 Hz + 700 Hz ripple so the banks' notches and peaks see signal.
  // Stated tolerance: |Δ current_ref| < 1e-3 of the peak filtered current (measured in the printout);
  // the filter sections of both banks are stable at every tick.
  const ScaraModel m = paper_model();
  ServoConfig inc = test::full_bank_servo_config(m);
  for (auto& a : inc.axes) {
    a.following_error_limit = 10.0;
    a.velocity_limit = 100.0;
  }
  inc.dff_enabled = false;  // current_ref is the bank's output (the DFF is added after it, unfiltered)
  ServoConfig ref = inc;
  inc.filter_update = FilterUpdate::Incremental;
  ref.filter_update = FilterUpdate::EveryTick;
  Servo a(m, inc), b(m, ref);
  const double lo = m.params().joints[1].position_min + 0.05, hi = m.params().joints[1].position_max - 0.05;
  const ScurveTrajectory tr(JointVec<>(0.2, lo), JointVec<>(1.0, hi), 0.6);
  a.reset(tr.sample(0.0).q);
  b.reset(tr.sample(0.0).q);
  const double T = a.dt();
  double max_diff = 0.0, peak_fb = 0.0, max_speed = 0.0;
  JointVec<> i_meas = JointVec<>::Zero();  // an ideal current loop: the current follows the reference
  for (int k = 0; k < static_cast<int>(0.7 / T); ++k) {
    const double t = k * T;
    ServoInput in;
    in.setpoint = tr.sample(t);
    in.current_q = i_meas;
    max_speed = std::max(max_speed, std::abs(in.setpoint.v(1)));
    for (int i = 0; i < kNumJoints; ++i) {
      const double ripple = 1e-4 * std::sin(2 * kPi * 150.0 * t + i) + 2e-5 * std::sin(2 * kPi * 700.0 * t);
      in.encoder_counts[static_cast<std::size_t>(i)] = a.link_to_counts(i, in.setpoint.q(i) + ripple);
    }
    const ServoOutput oa = a.step(in), ob = b.step(in);
    ASSERT_EQ(oa.faults | ob.faults, 0u) << k;
    ASSERT_FALSE(oa.saturated || ob.saturated) << k;  // no clamp hides a difference
    i_meas = ob.current_ref;
    max_diff = std::max(max_diff, (oa.current_ref - ob.current_ref).cwiseAbs().maxCoeff());
    peak_fb = std::max(peak_fb, ob.current_ref.cwiseAbs().maxCoeff());
    for (int ax = 0; ax < kNumJoints; ++ax)
      for (int i = 0; i < kMaxFilters; ++i) {
        if (!inc.axes[static_cast<std::size_t>(ax)].filters.slots[static_cast<std::size_t>(i)].enabled) continue;
        const DigitalBiquad d = a.filter_bank(ax).filter(i).coefficients();
        ASSERT_TRUE(std::abs(d.a2) < 1.0 && std::abs(d.a1) < 1.0 + d.a2) << "axis " << ax << " slot " << i;
      }
  }
  std::printf("incremental vs every-tick filter update, full banks, elbow sweep at up to %.1f rad/s: "
              "max |delta current_ref| = %.3g A (%.3g of the peak filtered current %.3g A)\n",
              max_speed, max_diff, max_diff / peak_fb, peak_fb);
  RecordProperty("incremental_vs_every_tick_current_ref", std::to_string(max_diff / peak_fb));
  ASSERT_GT(max_speed, 12.0);
  ASSERT_GT(peak_fb, 1.0);  // the banks filter a real signal [A]
  EXPECT_GT(max_diff, 0.0);  // the update differs (it is not the per-tick one in disguise) ...
  EXPECT_LT(max_diff, 1e-3 * peak_fb);  // ... and stays within the stated tolerance
}

TEST(Servo, VelocityEstimateFromQuantizedCounts) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.axes[0].encoder_counts_per_rev = 4096;  // coarse on purpose
  Servo s(m, c);
  ServoInput in;
  const double w = 2.0;  // rad/s, link
  double q_prev = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const double q = w * k * s.dt();
    in.encoder_counts[0] = counts(m, c, 0, q);
    in.setpoint.q(0) = q;
    const ServoOutput out = s.step(in);
    const double step = 2 * kPi / 4096.0;
    EXPECT_NEAR(out.position(0), static_cast<double>(in.encoder_counts[0]) * step, 1e-12);
    if (k > 0) {
      const double expect = static_cast<double>(in.encoder_counts[0] - counts(m, c, 0, q_prev)) * step / s.dt();
      EXPECT_NEAR(out.velocity_estimate(0), expect, 1e-9);
    }
    q_prev = q;
  }
}

TEST(Servo, OuterLoopDividerHoldsCurrentReference) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_model = DffModel::Rigid;  // the Elastic default's 400 Hz filter needs an outer rate > 8 kHz
  c.outer_loop_divider = 4;
  // Filters run at 5 kHz now; the 2 kHz low-pass stays below 0.45 x 5 kHz (it does).
  Servo s(m, c);
  EXPECT_DOUBLE_EQ(s.outer_dt(), 4.0 / 20000.0);
  ServoInput in;
  JointVec<> prev = JointVec<>::Constant(std::nan(""));
  int changes = 0;
  for (int k = 0; k < 40; ++k) {
    in.setpoint.q = JointVec<>(1e-4 * k, -1e-4 * k);
    const ServoOutput out = s.step(in);
    if (k % 4 != 0) {
      EXPECT_EQ(out.current_ref, prev) << k;
    } else if (k > 0 && out.current_ref != prev) {
      ++changes;
    }
    prev = out.current_ref;
  }
  EXPECT_GE(changes, 8);
}

TEST(Servo, OuterLoopsAtQuarterRateStillTrack) {
  // k = 4: position/velocity loops, filters and DFF at 5 kHz, current loop at 20 kHz.
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_model = DffModel::Rigid;  // rigid arm; the Elastic default's 400 Hz filter needs an outer rate > 8 kHz
  c.outer_loop_divider = 4;
  const ScurveTrajectory tr(JointVec<>(0.0, 0.5), JointVec<>(1.2, 1.6), 0.6);
  const Tracking r = run_move(m, c, tr, 0.8);
  std::printf("k = 4: MAE %.4f / %.4f deg, max %.4f / %.4f deg\n", r.mae(0) * 180 / kPi, r.mae(1) * 180 / kPi,
              r.max_err(0) * 180 / kPi, r.max_err(1) * 180 / kPi);
  EXPECT_EQ(r.faults, 0u);
  EXPECT_LT(r.max_err.maxCoeff(), 0.05 * kPi / 180);
}

TEST(Servo, BackEmfDecouplingAddsKeOmega) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_enabled = false;
  // Small loop gains keep both voltages inside the clamp, so the difference is the decoupling term.
  for (auto& ax : c.axes) ax.velocity_gain = 0.01;
  ServoConfig nd = c;
  nd.back_emf_decoupling = false;
  Servo a(m, c), b(m, nd);
  ServoInput in;
  const double w = 1.5;
  for (int k = 0; k < 3; ++k) {
    for (int i = 0; i < 2; ++i) in.encoder_counts[static_cast<std::size_t>(i)] = counts(m, c, i, w * k * a.dt());
    in.setpoint.q = JointVec<>(w * k * a.dt(), w * k * a.dt());
    in.setpoint.v = JointVec<>(w, w);
    const ServoOutput oa = a.step(in), ob = b.step(in);
    for (int i = 0; i < 2; ++i) {
      const double Ke = m.torque_constant()(i);
      EXPECT_NEAR(oa.voltage_q(i) - ob.voltage_q(i), Ke * oa.velocity_estimate(i), 1e-9);
    }
  }
}

TEST(Servo, VoltageStaysWithinSvpwmLimit) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.axes[0].following_error_limit = c.axes[1].following_error_limit = 10.0;
  Servo s(m, c);
  ServoInput in;
  in.setpoint.q = JointVec<>(0.5, -0.5);  // large error: everything saturates
  bool saw_sat = false;
  for (double vdc : {310.0, 100.0, 60.0}) {
    in.bus_voltage = vdc;
    for (int k = 0; k < 200; ++k) {
      const ServoOutput out = s.step(in);
      ASSERT_EQ(out.faults, 0u);
      EXPECT_LE(out.voltage_q.cwiseAbs().maxCoeff(), vdc / std::sqrt(3.0) + 1e-9);
      EXPECT_LE(out.current_ref.cwiseAbs().maxCoeff(), 30.0 + 1e-12);
      saw_sat = saw_sat || out.saturated;
    }
  }
  EXPECT_TRUE(saw_sat);
}

void expect_safe(const ServoOutput& o);

// Phase currents (ia, ib) of a (id, iq) pair at electrical angle th (inverse Park + Clarke, written
// out independently of the servo).
std::array<double, 2> phase_currents(double id, double iq, double th) {
  const double ia = id * std::cos(th) - iq * std::sin(th);           // iα
  const double ibeta = id * std::sin(th) + iq * std::cos(th);        // iβ
  return {ia, 0.5 * (-ia + std::sqrt(3.0) * ibeta)};                  // ib = −iα/2 + √3/2 iβ
}

TEST(Servo, PhaseCurrentInputThroughParkTransform) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.current_input = CurrentInput::PhaseCurrents;
  c.axes[0].pole_pairs = 16;
  c.axes[1].pole_pairs = 12;
  c.axes[0].electrical_offset = 0.3;
  c.axes[1].electrical_offset = -1.1;
  Servo s(m, c);
  test::Randomizer rnd;
  for (int k = 0; k < 200; ++k) {
    ServoInput in;
    in.encoder_counts = {static_cast<std::int64_t>(rnd.uniform(-2e7, 2e7)), static_cast<std::int64_t>(rnd.uniform(-2e7, 2e7))};
    in.setpoint.q = JointVec<>(s.counts_to_link(0, in.encoder_counts[0]), s.counts_to_link(1, in.encoder_counts[1]));
    s.reset(in.setpoint.q);
    JointVec<> id, iq;
    for (int a = 0; a < 2; ++a) {
      const auto& ax = c.axes[static_cast<std::size_t>(a)];
      const double th_m = 2 * kPi * static_cast<double>(in.encoder_counts[static_cast<std::size_t>(a)]) /
                          static_cast<double>(ax.encoder_counts_per_rev);
      const double th_e = ax.pole_pairs * th_m + ax.electrical_offset;
      id(a) = rnd.uniform(-5, 5);
      iq(a) = rnd.uniform(-20, 20);
      in.phase_currents[static_cast<std::size_t>(a)] = phase_currents(id(a), iq(a), th_e);
    }
    const ServoOutput out = s.step(in);
    ASSERT_EQ(out.faults, 0u);
    EXPECT_NEAR(out.current_q_measured(0), iq(0), 1e-6);
    EXPECT_NEAR(out.current_q_measured(1), iq(1), 1e-6);
    EXPECT_NEAR(out.current_d_measured(0), id(0), 1e-6);
    EXPECT_NEAR(out.current_d_measured(1), id(1), 1e-6);
    // Voltage vector within the SVPWM circle.
    for (int a = 0; a < 2; ++a)
      EXPECT_LE(std::hypot(out.voltage_d(a), out.voltage_q(a)), 310.0 / std::sqrt(3.0) + 1e-9);
  }
  // Non-finite phase current: latched fault, safe output.
  ServoInput bad;
  bad.phase_currents[1][0] = std::nan("");
  s.reset(JointVec<>::Zero());
  const ServoOutput out = s.step(bad);
  EXPECT_TRUE(has_fault(out.faults, ServoFault::NonFiniteInput));
  expect_safe(out);
  EXPECT_EQ(out.voltage_d, JointVec<>::Zero());
}

TEST(Servo, PhaseCurrentModeEqualsQAxisModeWhenIdIsZero) {
  // Same closed loop run twice: once fed i_q, once fed the phase currents of (0, i_q) at the
  // encoder's electrical angle. The q voltages must agree and the d voltage stay ~0.
  const ScaraModel m = paper_model();
  ServoConfig cq = ServoConfig::paper_default(m);
  ServoConfig cp = cq;
  cp.current_input = CurrentInput::PhaseCurrents;
  cp.axes[0].pole_pairs = cp.axes[1].pole_pairs = 20;
  // The q-axis plant has no d axis (no ωe L coupling to cancel); dq decoupling is tested on the dq
  // machine model below (Servo.DqDecoupling*).
  cp.dq_decoupling = false;
  Servo sq(m, cq), sp(m, cp);
  RigidPlant plant{m};
  const ScurveTrajectory tr(JointVec<>(0.0, 0.5), JointVec<>(0.5, 1.0), 0.4);
  plant.q = tr.sample(0.0).q;
  sq.reset(plant.q);
  sp.reset(plant.q);
  double max_dq = 0.0, max_d = 0.0;
  for (int k = 0; k < 10000; ++k) {
    ServoInput in;
    in.setpoint = tr.sample(k * sq.dt());
    for (int a = 0; a < 2; ++a) in.encoder_counts[static_cast<std::size_t>(a)] = counts(m, cq, a, plant.q(a));
    in.current_q = plant.i;
    for (int a = 0; a < 2; ++a) {
      const double th_m = 2 * kPi * static_cast<double>(in.encoder_counts[static_cast<std::size_t>(a)]) /
                          static_cast<double>(cq.axes[static_cast<std::size_t>(a)].encoder_counts_per_rev);
      in.phase_currents[static_cast<std::size_t>(a)] = phase_currents(0.0, plant.i(a), 20 * th_m);
    }
    const ServoOutput oq = sq.step(in), op = sp.step(in);
    ASSERT_EQ(oq.faults | op.faults, 0u);
    max_dq = std::max(max_dq, (oq.voltage_q - op.voltage_q).cwiseAbs().maxCoeff());
    max_d = std::max(max_d, op.voltage_d.cwiseAbs().maxCoeff());
    plant.advance(oq.voltage_q, sq.dt());
  }
  EXPECT_LT(max_dq, 1e-6);
  EXPECT_LT(max_d, 1e-6);
}

// Surface-PM machine in the rotor (dq) frame, from its voltage equations (written here, not taken from
// the servo; Harnefors & Nee 1998, the model the servo's class comment quotes):
//   L di_d/dt = v_d − R i_d + ωe L i_q,   L di_q/dt = v_q − R i_q − ωe L i_d − ωe ψm,   ψm = Ke / p.
// The servo's (u_d, u_q) is held over the tick in the rotor frame (a modulator that follows the rotor
// angle over the tick), ωe frozen over the tick; classical RK4 with `sub` substeps. peak_id is the
// largest |i_d − id_origin| seen at any substep since it was last cleared.
struct DqMotor {
  double R{1.0}, L{1e-3}, psi{1.0};
  double id{0.0}, iq{0.0}, peak_id{0.0}, id_origin{0.0};
  void advance(double ud, double uq, double we, double T, int sub = 20) {
    const double h = T / sub;
    const auto f = [&](double d, double q, double* dd, double* dq) {
      *dd = (ud - R * d + we * L * q) / L;
      *dq = (uq - R * q - we * L * d - we * psi) / L;
    };
    for (int k = 0; k < sub; ++k) {
      double k1d, k1q, k2d, k2q, k3d, k3q, k4d, k4q;
      f(id, iq, &k1d, &k1q);
      f(id + 0.5 * h * k1d, iq + 0.5 * h * k1q, &k2d, &k2q);
      f(id + 0.5 * h * k2d, iq + 0.5 * h * k2q, &k3d, &k3q);
      f(id + h * k3d, iq + h * k3q, &k4d, &k4q);
      id += h / 6 * (k1d + 2 * k2d + 2 * k3d + k4d);
      iq += h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q);
      peak_id = std::max(peak_id, std::abs(id - id_origin));
    }
  }
};

DqMotor dq_motor(const ScaraModel& m, int axis, int pole_pairs) {
  const JointParams& jp = m.params().joints[static_cast<std::size_t>(axis)];
  DqMotor mot;
  mot.R = jp.resistance;
  mot.L = jp.inductance;
  mot.psi = jp.torque_constant / pole_pairs;  // Ke = Kt (SI), ωe ψm = Ke ω_motor
  return mot;
}

// A DFF current step on a spinning rotor: axis 0 turns at the constant link speed w (imposed, the
// mechanics are not simulated), axis 1 stands at θ2 = 47°. Velocity and position loops off
// (Kvp = Kvi = 0, filters off), so i_ref is the DFF alone: a step of a_ref at tick k_step is a clean
// step of i_q,ref. The phase currents come from the dq model by inverse Park (true θe = p N q + offset)
// and inverse Clarke (phase_currents() above).
struct SpinStep {
  double id_before{0.0};   // axis 0 i_d just before the step [A]
  double id_peak{0.0};     // max |i_d − id_before| over the 30 ms after the step, every substep [A]
  double iq_step{0.0};     // i_q,ref after − before [A]
  double iq_end{0.0};      // axis 0 i_q 30 ms after the step [A]
  double iref_end{0.0};    // axis 0 i_q,ref then [A]
  double we{0.0};          // electrical speed of axis 0 [rad/s]
  std::uint32_t faults{0};
  bool saturated{false};
  std::vector<ServoOutput> outputs;
};

ServoConfig spin_step_config(const ScaraModel& m, bool dq_decoupling) {
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_model = DffModel::Rigid;  // the DFF acceleration step drives eq. (25)'s current step on this rigid rotor
  c.current_input = CurrentInput::PhaseCurrents;
  c.dq_decoupling = dq_decoupling;
  c.filters_enabled = false;
  c.axes[0].pole_pairs = 20;
  c.axes[1].pole_pairs = 16;
  c.axes[0].electrical_offset = 0.4;
  for (auto& a : c.axes) a.velocity_gain = a.velocity_integral_gain = 0.0;
  return c;
}

SpinStep run_spin_step(const ScaraModel& m, const ServoConfig& c, double w, double a_step, bool record = false,
                       double id0 = 0.0) {
  Servo servo(m, c);
  const double T = servo.dt();
  std::array<DqMotor, 2> mot{dq_motor(m, 0, c.axes[0].pole_pairs), dq_motor(m, 1, c.axes[1].pole_pairs)};
  mot[0].id = mot[1].id = id0;
  const double q1 = 0.82030474843733492;
  const int k_step = 3000, n = k_step + 600;  // 150 ms to settle, 30 ms after the step
  servo.reset(JointVec<>(0.0, q1));
  SpinStep r;
  r.we = c.axes[0].pole_pairs * m.ratio()(0) * w;
  double iref_before = 0.0;
  for (int k = 0; k < n; ++k) {
    const JointVec<> q(w * k * T, q1);
    ServoInput in;
    in.setpoint.q = q;
    in.setpoint.v = JointVec<>(w, 0.0);
    in.setpoint.a = JointVec<>(k >= k_step ? a_step : 0.0, 0.0);
    for (int a = 0; a < 2; ++a) {
      const auto u = static_cast<std::size_t>(a);
      in.encoder_counts[u] = counts(m, c, a, q(a));
      const double th_e = c.axes[u].pole_pairs * m.ratio()(a) * q(a) + c.axes[u].electrical_offset;
      in.phase_currents[u] = phase_currents(mot[u].id, mot[u].iq, th_e);
    }
    if (k == k_step) {
      r.id_before = mot[0].id_origin = mot[0].id;
      mot[0].peak_id = 0.0;
    }
    const ServoOutput out = servo.step(in);
    if (k == k_step - 1) iref_before = out.current_ref(0);
    if (k == n - 1) {
      r.iref_end = out.current_ref(0);
      r.iq_step = r.iref_end - iref_before;
    }
    r.faults |= out.faults;
    if (k >= k_step) r.saturated = r.saturated || out.saturated;
    if (record) r.outputs.push_back(out);
    for (int a = 0; a < 2; ++a) {
      const auto u = static_cast<std::size_t>(a);
      mot[u].advance(out.voltage_d(a), out.voltage_q(a), a == 0 ? r.we : 0.0, T);
    }
  }
  r.id_peak = mot[0].peak_id;
  r.iq_end = mot[0].iq;
  return r;
}

TEST(Servo, DqDecouplingCutsTheIdExcursionOfAQCurrentStepAtSpeed) {
  // Without decoupling the step of i_q drives the d circuit with −ωe L Δi_q; the d PI (zero on the
  // R/L pole) rejects it only with the slow L/R time constant: peak ≈ Δi_q ωe / ωc. With it the
  // measured-current feedforward leaves only the one-tick hold of the coupling.
  const ScaraModel m = paper_model();
  const double w = 15.0, a_step = 16.0;  // link speed [rad/s], DFF acceleration step [rad/s²]
  const SpinStep off = run_spin_step(m, spin_step_config(m, false), w, a_step);
  const SpinStep on = run_spin_step(m, spin_step_config(m, true), w, a_step);
  const double wc = spin_step_config(m, true).axes[0].current_gain / m.params().joints[0].inductance;
  const double ratio = off.id_peak / on.id_peak;
  std::printf("dq decoupling, axis 0 at %.0f rad/s link (we = %.0f rad/s, we L = %.2f Ohm), i_q step %.3f A: "
              "peak |i_d| excursion without %.4f A, with %.4f A (ratio %.1f; Δi_q we/wc = %.4f A); i_d before "
              "the step %.1e / %.1e A; i_q 30 ms later %.4f / %.4f A (ref %.4f A)\n",
              w, off.we, off.we * m.params().joints[0].inductance, off.iq_step, off.id_peak, on.id_peak, ratio,
              off.iq_step * off.we / wc, off.id_before, on.id_before, off.iq_end, on.iq_end, on.iref_end);
  RecordProperty("id_peak_without_dq_decoupling", std::to_string(off.id_peak));
  RecordProperty("id_peak_with_dq_decoupling", std::to_string(on.id_peak));
  EXPECT_EQ(off.faults | on.faults, 0u);
  EXPECT_FALSE(off.saturated || on.saturated);  // linear range: no clamp shapes either response
  EXPECT_GT(off.iq_step, 2.0);
  EXPECT_EQ(on.iq_step, off.iq_step);  // the same reference step
  EXPECT_NEAR(on.iq_end, on.iref_end, 0.01 * on.iq_step);
  EXPECT_NEAR(off.iq_end, off.iref_end, 0.01 * off.iq_step);
  EXPECT_LT(std::abs(off.id_before), 1e-3);
  EXPECT_LT(std::abs(on.id_before), 1e-3);
  EXPECT_GT(off.id_peak, 0.5 * off.iq_step * off.we / wc);  // the coupling is there to cancel
  EXPECT_GT(ratio, 4.0);
}

TEST(Servo, DqDecouplingChangesNothingAtStandstill) {
  // ωe = 0: both feedforward terms vanish, so with and without decoupling every output of every tick
  // is the same, also with a d current flowing (initial i_d = 2 A on both axes) and a q step.
  const ScaraModel m = paper_model();
  const SpinStep off = run_spin_step(m, spin_step_config(m, false), 0.0, 16.0, true, 2.0);
  const SpinStep on = run_spin_step(m, spin_step_config(m, true), 0.0, 16.0, true, 2.0);
  ASSERT_EQ(off.outputs.size(), on.outputs.size());
  EXPECT_EQ(off.faults | on.faults, 0u);
  EXPECT_GT(off.iq_step, 2.0);
  EXPECT_GT(std::abs(off.outputs.front().voltage_d(0)), 10.0);  // the d PI is working on the 2 A
  for (std::size_t k = 0; k < on.outputs.size(); ++k) {
    const ServoOutput &a = off.outputs[k], &b = on.outputs[k];
    ASSERT_TRUE(a.voltage_q == b.voltage_q) << "tick " << k;
    ASSERT_TRUE(a.voltage_d == b.voltage_d) << "tick " << k;
    ASSERT_TRUE(a.current_ref == b.current_ref) << "tick " << k;
    ASSERT_TRUE(a.current_q_measured == b.current_q_measured) << "tick " << k;
    ASSERT_TRUE(a.current_d_measured == b.current_d_measured) << "tick " << k;
    ASSERT_EQ(a.saturated, b.saturated) << "tick " << k;
  }
}

// The rigid arm of RigidPlant driven by two dq machines: torque Kt i_q (the servo's DFF model, eq. 25),
// ωe = p N v frozen over the tick, mechanics by 4 semi-implicit Euler substeps.
struct DqArmPlant {
  const ScaraModel& m;
  std::array<int, 2> p;
  std::array<DqMotor, 2> mot{dq_motor(m, 0, p[0]), dq_motor(m, 1, p[1])};
  JointVec<> q{JointVec<>::Zero()}, v{JointVec<>::Zero()};
  void advance(const JointVec<>& ud, const JointVec<>& uq, double T) {
    for (int a = 0; a < 2; ++a)
      mot[static_cast<std::size_t>(a)].advance(ud(a), uq(a), p[static_cast<std::size_t>(a)] * m.ratio()(a) * v(a), T);
    const JointVec<> tau = m.torque_constant().cwiseProduct(JointVec<>(mot[0].iq, mot[1].iq));
    const int sub = 4;
    for (int s = 0; s < sub; ++s) {
      v += forward_dynamics<double>(m, q, v, tau, 1e-3) * (T / sub);
      q += v * (T / sub);
    }
  }
};

TEST(Servo, DqDecouplingStepNeverAllocatesInClosedLoop) {
  // 1e5 ticks (5 s) of the full servo (DFF, filters, posture updates) in PhaseCurrents mode with dq
  // decoupling on, on the arm driven by dq machines: four fast moves there and back, under the counting
  // allocator. Decoupling off is run too (outside the guard) for the i_d figure.
  const ScaraModel m = paper_model();
  const ScurveTrajectory fwd(JointVec<>(0.0, 0.5), JointVec<>(2.0, 2.0), 0.8), back(JointVec<>(2.0, 2.0), JointVec<>(0.0, 0.5), 0.8);
  constexpr int kTicks = 100000, kLeg = 25000;
  struct Run {
    long allocs{0};
    std::uint32_t faults{0};
    double max_id{0.0}, max_err{0.0}, max_speed{0.0};
  };
  const auto run = [&](bool dq, bool guarded) {
    ServoConfig c = ServoConfig::paper_default(m);
    c.current_input = CurrentInput::PhaseCurrents;
    c.dq_decoupling = dq;
    c.axes[0].pole_pairs = 20;
    c.axes[1].pole_pairs = 16;
    Servo servo(m, c);
    DqArmPlant plant{m, {20, 16}};
    plant.q = fwd.sample(0.0).q;
    servo.reset(plant.q);
    ServoInput in;
    Run r;
    std::optional<test::AllocationGuard> guard;
    if (guarded) guard.emplace();
    for (int k = 0; k < kTicks; ++k) {
      const ScurveTrajectory& tr = (k / kLeg) % 2 == 0 ? fwd : back;
      in.setpoint = tr.sample((k % kLeg) * servo.dt());
      for (int a = 0; a < kNumJoints; ++a) {
        const auto u = static_cast<std::size_t>(a);
        in.encoder_counts[u] = counts(m, c, a, plant.q(a));
        const double th_e = c.axes[u].pole_pairs * m.ratio()(a) * plant.q(a) + c.axes[u].electrical_offset;
        in.phase_currents[u] = phase_currents(plant.mot[u].id, plant.mot[u].iq, th_e);
      }
      const ServoOutput out = servo.step(in);
      r.faults |= out.faults;
      r.max_id = std::max({r.max_id, std::abs(plant.mot[0].id), std::abs(plant.mot[1].id)});
      r.max_err = std::max(r.max_err, (in.setpoint.q - plant.q).cwiseAbs().maxCoeff());
      r.max_speed = std::max(r.max_speed, plant.v.cwiseAbs().maxCoeff());
      plant.advance(out.voltage_d, out.voltage_q, servo.dt());
    }
    if (guard) r.allocs = guard->count();
    return r;
  };
  const Run on = run(true, true);
  const Run off = run(false, false);
  std::printf("dq arm, 4 moves of (2.0, 1.5) rad in 0.8 s, peak link speed %.2f rad/s: max |i_d| with dq "
              "decoupling %.2g A, without %.3g A; max following error %.5f / %.5f deg; allocations %ld\n",
              on.max_speed, on.max_id, off.max_id, on.max_err * 180 / kPi, off.max_err * 180 / kPi, on.allocs);
  EXPECT_EQ(on.allocs, 0);
  EXPECT_EQ(on.faults | off.faults, 0u);
  EXPECT_LT(on.max_id, 0.1 * off.max_id);
}

TEST(Servo, DqDecouplingInductanceIsValidatedWhenUsed) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  EXPECT_EQ(c.axes[0].inductance, m.params().joints[0].inductance);  // from JointParams
  EXPECT_EQ(c.axes[1].inductance, m.params().joints[1].inductance);
  c.current_input = CurrentInput::PhaseCurrents;
  EXPECT_TRUE(c.dq_decoupling);
  EXPECT_EQ(config_error(m, c), "");
  c.axes[1].inductance = 0.0;
  std::string msg = config_error(m, c);
  EXPECT_NE(msg.find("ServoConfig.axes[1].inductance = 0 is invalid: must be > 0 H"), std::string::npos) << msg;
  EXPECT_NE(msg.find("dq_decoupling"), std::string::npos) << msg;
  c.axes[1].inductance = std::nan("");
  EXPECT_NE(config_error(m, c).find("axes[1].inductance = nan"), std::string::npos) << config_error(m, c);
  // Not used: 0 is accepted (decoupling off, or the q-axis input), a negative or NaN value is not.
  c.axes[1].inductance = 0.0;
  c.dq_decoupling = false;
  EXPECT_EQ(config_error(m, c), "");
  c.dq_decoupling = true;
  c.current_input = CurrentInput::QAxis;
  EXPECT_EQ(config_error(m, c), "");
  c.axes[0].inductance = -1e-3;
  msg = config_error(m, c);
  EXPECT_NE(msg.find("ServoConfig.axes[0].inductance = -0.001 is invalid: must be >= 0 H"), std::string::npos) << msg;
}

TEST(Servo, VelocityGainSchedulingScalesWithAxisInertia) {
  const ScaraModel m = paper_model();
  ServoConfig off = ServoConfig::paper_default(m);
  off.dff_enabled = false;
  off.velocity_ff_enabled = false;
  ServoConfig on = off;
  on.velocity_gain_scheduling = true;
  for (double th2 : {0.82030474843733492, 2.5, -1.2, 0.0}) {
    Servo a(m, off), b(m, on);
    ServoInput in;
    in.encoder_counts = {0, counts(m, off, 1, th2)};
    const double q1 = a.counts_to_link(1, in.encoder_counts[1]);
    in.setpoint.q = JointVec<>(1e-3, q1 + 1e-3);
    a.reset(JointVec<>(0.0, q1));
    b.reset(JointVec<>(0.0, q1));
    const ServoOutput oa = a.step(in), ob = b.step(in);
    // The documented convention: other axis locked, J_i = A_ii of the reflected mass matrix
    // (M_ii + J_i N_i²); for the paper's arm axis 1's is M22 + J1, constant, so its scale is 1.
    const auto J = [&](int axis, double t) { return reflected_mass_matrix<double>(m, JointVec<>(0.0, t))(axis, axis); };
    for (int ax = 0; ax < 2; ++ax) {
      const double ratio = J(ax, q1) / J(ax, 0.82030474843733492);
      EXPECT_NEAR(ob.velocity_gain_scale(ax), ratio, 1e-12) << th2;
      EXPECT_NEAR(ob.current_ref(ax), ratio * oa.current_ref(ax), 1e-9 * std::abs(oa.current_ref(ax))) << th2;
      EXPECT_EQ(oa.velocity_gain_scale(ax), 1.0);
    }
  }
}

TEST(Servo, PaperDefaultVelocityGainsUseLockedAxisInertia) {
  // Design rule Kvp = A_ii(47°) ωv / (N Kt), Kvi = Kvp ωv / 8, ωv = 2π·40 Hz, A = reflected_mass_matrix.
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  const JointMat<> A = reflected_mass_matrix<double>(m, JointVec<>(0.0, 47.0 * kPi / 180.0));
  const double wv = 2 * kPi * 40.0;
  for (int i = 0; i < 2; ++i) {
    const auto& a = c.axes[static_cast<std::size_t>(i)];
    const double kvp = A(i, i) * wv / (m.ratio()(i) * m.torque_constant()(i));
    EXPECT_NEAR(a.velocity_gain, kvp, 1e-12 * kvp) << i;
    EXPECT_NEAR(a.velocity_integral_gain, kvp * wv / 8.0, 1e-9 * kvp * wv) << i;
  }
}

TEST(Servo, AntiWindupLeavesSaturationPromptly) {
  // Recovery from a deep saturation. (The P term alone, ~150 A, saturates here, so this test does not
  // guard the conditional integration; VelocityIntegratorHoldsWhileSaturatedBySmallError does.)
  // Blocked rotor, +0.05 rad error for 0.5 s: the velocity PI saturates at +30 A. A wound-up
  // integrator would hold ~ Kvi · Kpp · 0.05 · 0.5 s ≈ 2300 A; with clamping and conditional
  // integration, reversing the error to −0.05 rad brings i_ref below zero within ~1 ms (the
  // remaining delay is the filter bank's).
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_enabled = false;
  c.axes[0].i2t_time = 10.0;  // keep i²t out of the way
  c.axes[1].i2t_time = 10.0;
  Servo s(m, c);
  ServoInput in;
  in.setpoint.q = JointVec<>(0.05, 0.0);
  ServoOutput out;
  for (int k = 0; k < 10000; ++k) {
    out = s.step(in);
    in.current_q = out.current_ref;
  }
  ASSERT_EQ(out.faults, 0u);
  EXPECT_NEAR(out.current_ref(0), 30.0, 1e-9);
  EXPECT_TRUE(out.saturated);
  in.setpoint.q = JointVec<>(-0.05, 0.0);
  int ticks_to_negative = -1;
  for (int k = 0; k < 2000; ++k) {
    out = s.step(in);
    in.current_q = out.current_ref;
    if (out.current_ref(0) < 0.0) {
      ticks_to_negative = k + 1;
      break;
    }
  }
  std::printf("anti-windup: i_ref leaves +30 A and crosses 0 %d ticks after the error reverses\n", ticks_to_negative);
  EXPECT_GT(ticks_to_negative, 0);
  EXPECT_LE(ticks_to_negative, 20);  // 1 ms
}

TEST(Servo, VelocityIntegratorHoldsWhileSaturatedBySmallError) {
  // Blocked rotor; the position error is chosen so that the velocity P term is only 10 A, a third of
  // the 30 A limit, so only the integrator can take i_pi to the limit. Conditional integration must
  // freeze it at ~30 − 10 = 20 A (within one increment) for as long as the output stays saturated;
  // without it the integrator would run on to its own clamp, 30 A. Reversing the error (P = −10 A)
  // then gives i_pi ≈ 20 − 10 = 10 A at once (a wound-up 30 A integrator: 20 A).
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_enabled = false;
  c.velocity_ff_enabled = false;
  c.filters_enabled = false;  // i_ref = clamp(i_pi): no filter transient in the recovery figure
  for (auto& a : c.axes) a.i2t_time = 100.0;  // keep i²t out of the way
  Servo s(m, c);
  const double P = 10.0, lim = 30.0;
  JointVec<> e_q, inc;
  for (int i = 0; i < 2; ++i) {
    const auto& a = c.axes[static_cast<std::size_t>(i)];
    ASSERT_NEAR(a.current_limit, lim, 1e-12);
    e_q(i) = P / (a.velocity_gain * a.position_gain);                       // v_cmd = Kpp e_q, P = Kvp v_cmd
    inc(i) = a.velocity_integral_gain * a.position_gain * e_q(i) * s.outer_dt();  // one integration step [A]
  }
  ServoInput in;
  in.setpoint.q = e_q;
  ServoOutput out;
  // k_sat: first tick with P + I >= 30 A (rounding aside); the held value is taken one tick later
  // (allowing for a last increment at the boundary) and must not move afterwards.
  int k_sat[2] = {-1, -1};
  JointVec<> I_sat = JointVec<>::Zero(), max_dev = JointVec<>::Zero();
  const int n = static_cast<int>(0.4 / s.dt());
  for (int k = 0; k < n; ++k) {
    out = s.step(in);
    in.current_q = out.current_ref;  // ideal current loop, rotor blocked (counts stay 0)
    ASSERT_EQ(out.faults, 0u);
    for (int i = 0; i < 2; ++i) {
      if (k_sat[i] < 0) {
        if (out.velocity_integral(i) + P >= lim - 1e-9) k_sat[i] = k;
      } else if (k == k_sat[i] + 1) {
        I_sat(i) = out.velocity_integral(i);
      } else if (k > k_sat[i] + 1) {
        max_dev(i) = std::max(max_dev(i), std::abs(out.velocity_integral(i) - I_sat(i)));
      }
    }
  }
  for (int i = 0; i < 2; ++i) {
    std::printf("anti-windup, axis %d: P = 10 A, i_pi reaches 30 A after %.1f ms, integrator frozen at %.4f A "
                "(max drift %.2e A over the next %.0f ms)\n",
                i, k_sat[i] * s.dt() * 1e3, I_sat(i), max_dev(i), (n - k_sat[i]) * s.dt() * 1e3);
    ASSERT_GE(k_sat[i], 0) << i;
    EXPECT_LT(k_sat[i] * s.dt(), 0.1) << i;  // 20 A at Kvi Kpp e_q = ωv/8 · 10 A = 314 A/s: ~64 ms
    EXPECT_GE(I_sat(i), lim - P - 1e-9) << i;
    EXPECT_LE(I_sat(i), lim - P + 2 * inc(i) + 1e-9) << i;
    EXPECT_LE(max_dev(i), 1e-12) << i;  // holds while saturated
    EXPECT_NEAR(out.current_ref(i), lim, 1e-9) << i;
  }
  EXPECT_TRUE(out.saturated);
  in.setpoint.q = -e_q;
  for (int k = 0; k < 40; ++k) {  // 2 ms: the integrator moves by 0.6 A
    out = s.step(in);
    in.current_q = out.current_ref;
  }
  for (int i = 0; i < 2; ++i) {
    std::printf("anti-windup, axis %d: 2 ms after the error reverses i_ref = %.2f A (frozen integrator: ~10 A; "
                "wound up to 30 A: ~20 A)\n", i, out.current_ref(i));
    EXPECT_LT(out.current_ref(i), 14.0) << i;
    EXPECT_GT(out.current_ref(i), 6.0) << i;
  }
}

TEST(Servo, VelocityIntegratorBacksOffWhenDffAloneSaturatesCurrentReference) {
  // The DFF alone asks for ~60 A (a large reference acceleration on axis 0, which also loads
  // axis 1 through M12), so i_ref = i_fb + I_FF is clamped at +30 A while i_pi itself (P = ±5 A)
  // is not. Direction-aware back-off: with a positive velocity error the integrator must hold
  // (one increment at most, on the first cycle); with a negative one it must integrate down at
  // Kvi · Kpp · |e_q| as if unsaturated.
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_model = DffModel::Rigid;  // the I_FF of eq. (25) this test sizes
  c.velocity_ff_enabled = false;
  for (auto& a : c.axes) a.i2t_time = 100.0;
  Servo s(m, c);
  const double P = 5.0;
  JointVec<> e_q, rate;
  for (int i = 0; i < 2; ++i) {
    const auto& a = c.axes[static_cast<std::size_t>(i)];
    e_q(i) = P / (a.velocity_gain * a.position_gain);
    rate(i) = a.velocity_integral_gain * a.position_gain * e_q(i);  // [A/s] when integrating
  }
  ServoInput in;
  in.setpoint.q = e_q;
  const JointMat<> A = reflected_mass_matrix<double>(m, e_q);
  in.setpoint.a = JointVec<>(60.0 * m.torque_constant()(0) / A(0, 0), 0.0);  // I_FF(0) ≈ 60 A (+ friction 0 at v = 0)
  ServoOutput out;
  JointVec<> I_max = JointVec<>::Constant(-1e9);
  for (int k = 0; k < static_cast<int>(0.2 / s.dt()); ++k) {
    out = s.step(in);
    in.current_q = out.current_ref;
    ASSERT_EQ(out.faults, 0u);
    I_max = I_max.cwiseMax(out.velocity_integral);
  }
  for (int i = 0; i < 2; ++i) {
    ASSERT_GT(out.current_ff(i), 30.0 + 2 * P + 10.0) << i;  // the DFF alone saturates
    EXPECT_NEAR(out.current_ref(i), 30.0, 1e-9) << i;
    EXPECT_LE(I_max(i), rate(i) * s.outer_dt() + 1e-12) << i;  // held (without back-off: +31 A after 0.2 s)
  }
  EXPECT_TRUE(out.saturated);
  const JointVec<> I0 = out.velocity_integral;
  in.setpoint.q = -e_q;
  const int n2 = static_cast<int>(0.1 / s.dt());
  bool always_sat = true;
  for (int k = 0; k < n2; ++k) {
    out = s.step(in);
    in.current_q = out.current_ref;
    always_sat = always_sat && out.saturated;
  }
  EXPECT_TRUE(always_sat);  // still clamped at +30 A: I_FF − 5 A + I > 30 A throughout
  for (int i = 0; i < 2; ++i) {
    const double expect = I0(i) - rate(i) * n2 * s.dt();
    std::printf("DFF-saturated back-off, axis %d: integrator %.3f -> %.3f A in 0.1 s (expected %.3f A)\n", i, I0(i),
                out.velocity_integral(i), expect);
    EXPECT_NEAR(out.velocity_integral(i), expect, 2 * rate(i) * s.outer_dt()) << i;
  }
}

// ---- protections

void expect_safe(const ServoOutput& o) {
  EXPECT_TRUE(o.voltage_q.allFinite());
  EXPECT_EQ(o.voltage_q, JointVec<>::Zero());
  EXPECT_EQ(o.current_ref, JointVec<>::Zero());
  EXPECT_TRUE(o.velocity_estimate.allFinite());
  EXPECT_TRUE(o.following_error.allFinite());
  EXPECT_TRUE(o.position.allFinite());
}

TEST(Servo, FollowingErrorTripsLatchesAndResets) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  Servo s(m, c);
  ServoInput in;  // encoder stuck at 0 (motor not following)
  int trip_tick = -1;
  for (int k = 0; k < 20000; ++k) {
    in.setpoint.q = JointVec<>(1.0 * k * s.dt(), 0.0);  // ramp 1 rad/s
    in.setpoint.v = JointVec<>(1.0, 0.0);
    const ServoOutput out = s.step(in);
    if (out.faults != 0u) {
      trip_tick = k;
      EXPECT_TRUE(has_fault(out.faults, ServoFault::FollowingError));
      EXPECT_TRUE(has_fault(out.axis_faults[0], ServoFault::FollowingError));
      EXPECT_FALSE(has_fault(out.axis_faults[1], ServoFault::FollowingError));
      expect_safe(out);
      break;
    }
  }
  // |e| > 0.2 rad first at t = 0.2 s.
  EXPECT_NEAR(trip_tick * s.dt(), 0.2, 2 * s.dt());
  // Latched: a perfectly good input later still gives the safe output.
  in.setpoint = TrajectorySample{};
  for (int k = 0; k < 100; ++k) {
    const ServoOutput out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::FollowingError));
    expect_safe(out);
  }
  s.reset(JointVec<>::Zero());
  EXPECT_EQ(s.step(in).faults, 0u);
}

TEST(Servo, CurrentSaturationEndsInI2tTrip) {
  // Blocked rotor (counts constant) and a 0.05 rad error: the velocity PI saturates at the current
  // limit (30 A), the ideal current loop delivers it; i²t must trip after
  // t = i2t_time (Ilim² - Ic²) / (i² - Ic²) = 1 s from cold.
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_enabled = false;
  Servo s(m, c);
  ServoInput in;
  in.setpoint.q = JointVec<>(0.05, 0.0);
  double t_trip = -1.0, t_sat = -1.0;
  for (int k = 0; k < 60000; ++k) {
    const ServoOutput out = s.step(in);
    if (out.saturated && t_sat < 0 && std::abs(out.current_ref(0)) >= 30.0 - 1e-9) t_sat = k * s.dt();
    if (out.faults != 0u) {
      t_trip = k * s.dt();
      EXPECT_TRUE(has_fault(out.faults, ServoFault::I2t)) << out.faults;
      EXPECT_EQ(out.faults, static_cast<std::uint32_t>(ServoFault::I2t));
      expect_safe(out);
      break;
    }
    in.current_q = out.current_ref;  // ideal current loop
  }
  ASSERT_GT(t_sat, 0.0);
  std::printf("saturated at %.4f s, i2t trip at %.4f s\n", t_sat, t_trip);
  // Before saturation the current is below the limit, so the trip comes a little after t_sat + 1 s
  // at the latest and never before 1 s.
  EXPECT_GT(t_trip, 1.0);
  EXPECT_LT(t_trip, t_sat + 1.0 + 0.01);
}

TEST(Servo, OverCurrentTrips) {
  const ScaraModel m = paper_model();
  Servo s(m, ServoConfig::paper_default(m));
  ServoInput in;
  in.current_q = JointVec<>(0.0, 37.6);  // > 1.25 x 30 A
  const ServoOutput out = s.step(in);
  EXPECT_TRUE(has_fault(out.faults, ServoFault::OverCurrent));
  EXPECT_TRUE(has_fault(out.axis_faults[1], ServoFault::OverCurrent));
  expect_safe(out);
}

TEST(Servo, EncoderDropoutAndJumpTrip) {
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  {
    Servo s(m, c);
    ServoInput in;
    in.encoder_counts = {1000000, 2000000};
    in.setpoint.q = JointVec<>(s.counts_to_link(0, 1000000), s.counts_to_link(1, 2000000));
    for (int k = 0; k < 10; ++k) EXPECT_EQ(s.step(in).faults, 0u) << "no fault before the dropout";
  }
  {  // The interface reports the encoder invalid.
    Servo s(m, c);
    ServoInput in;
    for (int k = 0; k < 10; ++k) s.step(in);
    in.encoder_ok[1] = false;
    const ServoOutput out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::EncoderFault));
    EXPECT_TRUE(has_fault(out.axis_faults[1], ServoFault::EncoderFault));
    expect_safe(out);
  }
  {  // The counts drop to 0 (a dropout the interface does not flag): implausible jump.
    Servo s(m, c);
    ServoInput in;
    in.setpoint.q = JointVec<>(1.0, 0.5);
    for (int i = 0; i < 2; ++i) in.encoder_counts[static_cast<std::size_t>(i)] = counts(m, c, i, in.setpoint.q(i));
    s.reset(in.setpoint.q);
    for (int k = 0; k < 10; ++k) EXPECT_EQ(s.step(in).faults, 0u);
    in.encoder_counts[0] = 0;
    const ServoOutput out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::EncoderFault));
    expect_safe(out);
    EXPECT_TRUE(has_fault(s.step(in).faults, ServoFault::EncoderFault));  // latched
  }
}

TEST(Servo, NonFiniteInputsTripAndNeverNaN) {
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (int which = 0; which < 6; ++which) {
    Servo s(m, c);
    ServoInput in;
    for (int k = 0; k < 5; ++k) s.step(in);
    switch (which) {
      case 0: in.setpoint.q(0) = nan; break;
      case 1: in.setpoint.v(1) = inf; break;
      case 2: in.setpoint.a(0) = -inf; break;
      case 3: in.current_q(1) = nan; break;
      case 4: in.bus_voltage = nan; break;
      default: in.setpoint.q(1) = inf; in.current_q(0) = nan; break;
    }
    const ServoOutput out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::NonFiniteInput)) << which;
    expect_safe(out);
  }
}

TEST(Servo, BusVoltageAndOverVelocityTrip) {
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  {
    Servo s(m, c);
    ServoInput in;
    in.bus_voltage = 30.0;
    const ServoOutput out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::BusVoltage));
    expect_safe(out);
  }
  {
    Servo s(m, c);
    ServoInput in;
    const double w = 21.0;  // > 20 rad/s
    ServoOutput out;
    for (int k = 0; k < 3; ++k) {
      in.setpoint.q(0) = w * k * s.dt();
      in.encoder_counts[0] = counts(m, c, 0, w * k * s.dt());
      out = s.step(in);
    }
    EXPECT_TRUE(has_fault(out.faults, ServoFault::OverVelocity));
    expect_safe(out);
  }
}

TEST(Servo, I2tEstimateSurvivesResetAndLatchesUntilCooled) {
  // i²t law: dE/dt = i² − Ic² (E >= 0), trip at E_max = (Ilim² − Ic²) · i2t_time. With 30 A / 15 A / 1 s:
  // at zero current the level (E / E_max) falls by Ic² / E_max = 1/3 per second, so from the trip
  // (level 1) it is below the 50 % reset level after 1.5 s, and from 50 % a new saturation at 30 A
  // re-trips after 0.5 s. reset() must not give back a fresh 1 s at 30 A.
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_enabled = false;
  const auto& a0 = c.axes[0];
  const double E_max = (a0.current_limit * a0.current_limit - a0.continuous_current * a0.continuous_current) * a0.i2t_time;
  const double cool_rate = a0.continuous_current * a0.continuous_current / E_max;  // level per second at i = 0
  Servo s(m, c);
  ServoInput in;
  in.setpoint.q = JointVec<>(0.05, 0.0);  // blocked rotor: saturates axis 0 at +30 A
  // The drive honours the gate flag: gates off, the current is zero.
  const auto drive = [&](const ServoOutput& o) { in.current_q = o.pwm_enabled ? o.current_ref : JointVec<>::Zero(); };
  ServoOutput out;
  int k = 0;
  for (; k < 60000; ++k) {
    out = s.step(in);
    drive(out);
    if (out.faults != 0u) break;
  }
  ASSERT_EQ(out.faults, static_cast<std::uint32_t>(ServoFault::I2t));
  const double level_trip = s.i2t_level()(0);
  EXPECT_GE(level_trip, 1.0);
  EXPECT_LT(level_trip, 1.0 + 1e-3);
  // Reset right after the trip: refused (still latched), the safe state continues.
  s.reset(JointVec<>::Zero());
  EXPECT_EQ(s.faults(), static_cast<std::uint32_t>(ServoFault::I2t));
  out = s.step(in);
  drive(out);
  EXPECT_TRUE(has_fault(out.faults, ServoFault::I2t));
  EXPECT_TRUE(has_fault(out.axis_faults[0], ServoFault::I2t));
  EXPECT_FALSE(out.pwm_enabled);
  expect_safe(out);
  // Cooling at zero current, 0.6 s: level_trip − 0.2; a reset there is still refused.
  int ticks = 1;
  for (; ticks < static_cast<int>(0.6 / s.dt()); ++ticks) {
    out = s.step(in);
    drive(out);
  }
  EXPECT_NEAR(s.i2t_level()(0), level_trip - cool_rate * ticks * s.dt(), 1e-9);
  s.reset(JointVec<>::Zero());
  EXPECT_TRUE(has_fault(s.step(in).faults, ServoFault::I2t));
  ++ticks;
  // Until below 50 %: the fault clears on reset, at the time the law predicts.
  while (s.i2t_level()(0) >= c.axes[0].i2t_reset_level && ticks < 100000) {
    out = s.step(in);
    drive(out);
    ++ticks;
  }
  const double t_cool = ticks * s.dt();
  std::printf("i2t: trip level %.5f, cooled below 50 %% %.4f s later (law: %.4f s)\n", level_trip, t_cool,
              (level_trip - 0.5) / cool_rate);
  EXPECT_NEAR(t_cool, (level_trip - 0.5) / cool_rate, 2 * s.dt());
  const double level_reset = s.i2t_level()(0);
  s.reset(JointVec<>::Zero());
  EXPECT_EQ(s.faults(), 0u);
  // Saturated again: the trip comes after (1 − level) · 1 s, not a fresh 1 s.
  double t_retrip = -1.0;
  for (int j = 0; j < 40000; ++j) {
    out = s.step(in);
    drive(out);
    if (out.faults != 0u) {
      t_retrip = (j + 1) * s.dt();
      break;
    }
  }
  std::printf("i2t: re-trip %.4f s after the reset at level %.4f (from cold: ~1.01 s)\n", t_retrip, level_reset);
  EXPECT_EQ(out.faults, static_cast<std::uint32_t>(ServoFault::I2t));
  EXPECT_GT(t_retrip, (1.0 - level_reset) * a0.i2t_time);
  EXPECT_LT(t_retrip, (1.0 - level_reset) * a0.i2t_time + 0.03);  // + the filter bank's start-up dip
}

TEST(Servo, ResetClearsOtherFaultsButKeepsAHotI2tLatched) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_enabled = false;
  Servo s(m, c);
  ServoInput in;
  in.setpoint.q = JointVec<>(0.05, 0.0);
  ServoOutput out;
  for (int k = 0; k < 60000 && out.faults == 0u; ++k) {
    out = s.step(in);
    in.current_q = out.pwm_enabled ? out.current_ref : JointVec<>::Zero();
  }
  ASSERT_TRUE(has_fault(out.faults, ServoFault::I2t));
  in.encoder_ok[1] = false;  // a second fault on the other axis
  out = s.step(in);
  EXPECT_TRUE(has_fault(out.faults, ServoFault::EncoderFault));
  in.encoder_ok[1] = true;
  s.reset(JointVec<>::Zero());
  EXPECT_EQ(s.faults(), static_cast<std::uint32_t>(ServoFault::I2t));
  out = s.step(in);
  EXPECT_EQ(out.axis_faults[0], static_cast<std::uint32_t>(ServoFault::I2t));
  EXPECT_EQ(out.axis_faults[1], 0u);
}

TEST(Servo, SafeStateSwitchesGatesOffAndOpenWindingsCarryNoCurrent) {
  // Axis 0 spins at 15 rad/s (a flywheel: speed imposed) under the servo; then the axis-1 encoder
  // reports an error. The servo must request gates off. The plant here models both readings of the
  // output: gates honoured (open circuit: the current decays against the bus through the diodes,
  // then stays 0 since |Ke ω| = 30 V < Vdc/√3 = 179 V), and the gates wrongly left on at u = 0
  // (short circuit: i → −Ke ω / R = −2 · 15 / 0.69 = −43.5 A, above the 37.5 A over-current trip).
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  Servo s(m, c);
  const JointParams& jp = m.params().joints[0];
  const double w = 15.0, vdc = 310.0, u_bus = vdc / std::sqrt(3.0);
  const double a = std::exp(-jp.resistance * s.dt() / jp.inductance);
  const auto rl = [&](double i, double u) {  // exact R-L-EMF step over one tick, ω constant
    return a * i + (1 - a) * (u - jp.torque_constant * w) / jp.resistance;
  };
  ServoInput in;
  in.bus_voltage = vdc;
  double i_open = 0.0, i_short = 0.0;
  s.reset(JointVec<>::Zero());
  ServoOutput out;
  for (int k = 0; k < 2000; ++k) {
    const double q = w * k * s.dt();
    in.setpoint.q = JointVec<>(q, 0.0);
    in.setpoint.v = JointVec<>(w, 0.0);
    in.encoder_counts[0] = counts(m, c, 0, q);
    in.current_q(0) = i_open;
    if (k == 1000) in.encoder_ok[1] = false;
    out = s.step(in);
    if (k < 1000) {
      ASSERT_EQ(out.faults, 0u) << k;
      ASSERT_TRUE(out.pwm_enabled) << k;
      i_open = i_short = rl(i_open, out.voltage_q(0));
      continue;
    }
    ASSERT_TRUE(has_fault(out.faults, ServoFault::EncoderFault));
    ASSERT_FALSE(out.pwm_enabled) << k;
    ASSERT_EQ(out.voltage_q(0), 0.0);
    ASSERT_FALSE(out.saturated);
    // Gates off: free-wheeling diodes clamp the terminal voltage to −sign(i) Vdc/√3 until i = 0.
    if (i_open != 0.0) {
      const double nxt = rl(i_open, i_open > 0 ? -u_bus : u_bus);
      i_open = (nxt > 0) != (i_open > 0) ? 0.0 : nxt;
    }
    i_short = rl(i_short, out.voltage_q(0));  // gates on, zero voltage
  }
  std::printf("safe state at 15 rad/s after 50 ms: open windings %.3g A, shorted windings %.2f A (-Ke w / R = %.2f A)\n",
              i_open, i_short, -jp.torque_constant * w / jp.resistance);
  EXPECT_EQ(i_open, 0.0);
  EXPECT_NEAR(i_short, -jp.torque_constant * w / jp.resistance, 0.01 * 43.5);
  EXPECT_GT(std::abs(i_short), c.axes[0].overcurrent_limit);
}

TEST(Servo, SaturatedIsFalseInTheSafeState) {
  const ScaraModel m = paper_model();
  Servo s(m, ServoConfig::paper_default(m));
  ServoInput in;
  in.setpoint.q = JointVec<>(0.1, -0.1);  // large error: everything clamps
  ServoOutput out;
  for (int k = 0; k < 100; ++k) out = s.step(in);
  ASSERT_EQ(out.faults, 0u);
  ASSERT_TRUE(out.saturated);
  ASSERT_TRUE(out.pwm_enabled);
  in.current_q = JointVec<>(40.0, 0.0);  // over-current
  for (int k = 0; k < 3; ++k) {
    out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::OverCurrent));
    EXPECT_FALSE(out.saturated) << k;
    EXPECT_FALSE(out.pwm_enabled) << k;
    EXPECT_EQ(out.velocity_integral, JointVec<>::Zero());
    expect_safe(out);
  }
}

TEST(Servo, ResetPositionIsCheckedAgainstTheFirstReading) {
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  Servo s(m, c);
  const double jump_rad = s.counts_to_link(1, s.encoder_jump_limit(1));  // ~4 mrad per tick
  ServoInput in;
  const JointVec<> q(1.0, 0.5);
  for (int i = 0; i < 2; ++i) in.encoder_counts[static_cast<std::size_t>(i)] = counts(m, c, i, q(i));
  in.setpoint.q = JointVec<>(s.counts_to_link(0, in.encoder_counts[0]), s.counts_to_link(1, in.encoder_counts[1]));
  // Consistent: no fault; the position is the encoder's, not q_link.
  s.reset(q + JointVec<>(0.0, 0.5 * jump_rad));
  ServoOutput out = s.step(in);
  EXPECT_EQ(out.faults, 0u);
  EXPECT_EQ(out.position(1), s.counts_to_link(1, in.encoder_counts[1]));
  EXPECT_EQ(out.velocity_estimate, JointVec<>::Zero());
  // A first reading further from q_link than the jump limit is an encoder fault, not a silent re-alignment.
  s.reset(q + JointVec<>(0.0, 2.0 * jump_rad));
  out = s.step(in);
  EXPECT_TRUE(has_fault(out.axis_faults[1], ServoFault::EncoderFault));
  EXPECT_FALSE(has_fault(out.axis_faults[0], ServoFault::EncoderFault));
  expect_safe(out);
  // Unknown position (NaN): the first reading is taken unchecked.
  s.reset(JointVec<>::Constant(std::nan("")));
  in.encoder_counts = {123456789, -987654321};
  in.setpoint.q = JointVec<>(s.counts_to_link(0, in.encoder_counts[0]), s.counts_to_link(1, in.encoder_counts[1]));
  EXPECT_EQ(s.step(in).faults, 0u);
  EXPECT_EQ(s.step(in).faults, 0u);
}

TEST(Servo, EncoderCountExtremesAreDefinedAndTrip) {
  // Built with -fsanitize=undefined -fno-sanitize-recover, any signed overflow in the count arithmetic
  // aborts this test. Readings further apart than the jump limit trip EncoderFault, including
  // INT64_MIN -> INT64_MAX (a 64-bit modular difference would call that a 1-count step). The
  // reference difference is computed exactly in 128 bits.
  __extension__ typedef __int128 i128;
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min();
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  const auto check_pair = [&](std::int64_t a, std::int64_t b) {
    Servo s(m, c);
    ServoInput in;
    in.encoder_counts = {a, 0};
    in.setpoint.q = JointVec<>(s.counts_to_link(0, a), 0.0);
    ServoOutput out = s.step(in);  // unaligned start: the first reading is the position
    EXPECT_EQ(out.faults, 0u) << a;
    in.encoder_counts = {b, 0};
    in.setpoint.q = JointVec<>(s.counts_to_link(0, b), 0.0);
    out = s.step(in);
    const i128 d = static_cast<i128>(b) - static_cast<i128>(a);
    const bool jump = d > s.encoder_jump_limit(0) || d < -static_cast<i128>(s.encoder_jump_limit(0));
    EXPECT_EQ(has_fault(out.axis_faults[0], ServoFault::EncoderFault), jump) << a << " -> " << b;
    EXPECT_TRUE(out.voltage_q.allFinite() && out.position.allFinite() && out.velocity_estimate.allFinite());
    s.step(in);
  };
  const std::int64_t cases[][2] = {{kMin, kMax}, {kMax, kMin}, {0, kMin},          {0, kMax},
                                   {kMin, kMin + 1}, {kMax - 1, kMax}, {kMax, kMax - 5000}, {-1, kMax}};
  for (const auto& p : cases) check_pair(p[0], p[1]);
  std::mt19937_64 gen(test::seed());
  for (int k = 0; k < test::sample_count(300); ++k) {
    const auto a = static_cast<std::int64_t>(gen()), b = static_cast<std::int64_t>(gen());
    const auto near = static_cast<std::int64_t>(static_cast<std::uint64_t>(a) + gen() % 9000 - 4500);  // wraps, no UB
    check_pair(a, k % 3 == 0 ? near : b);
  }
  {  // Huge q_link: saturated expected count, no UB; extremes with a modulus and in phase-current mode.
    Servo s(m, c);
    s.reset(JointVec<>(1e300, -1e300));
    ServoInput in;
    in.encoder_counts = {kMax, kMin};
    const ServoOutput out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::EncoderFault));
    EXPECT_TRUE(out.position.allFinite());
    EXPECT_EQ(s.link_to_counts(0, 1e300), Servo::kMaxCount);
    EXPECT_EQ(s.link_to_counts(0, -std::numeric_limits<double>::infinity()), -Servo::kMaxCount);
    EXPECT_EQ(s.link_to_counts(0, std::nan("")), 0);
  }
  {
    ServoConfig w = c;
    w.current_input = CurrentInput::PhaseCurrents;
    for (auto& a : w.axes) a.encoder_count_modulus = std::int64_t{1} << 32;
    Servo s(m, w);
    ServoInput in;
    in.phase_currents = {{{0.0, 0.0}, {0.0, 0.0}}};  // measured 0 A (the default NaN = not measured trips)
    in.encoder_counts = {kMin, kMax};
    in.setpoint.q = JointVec<>(s.counts_to_link(0, 0), s.counts_to_link(1, (std::int64_t{1} << 32) - 1));
    EXPECT_EQ(s.step(in).faults, 0u);
    in.encoder_counts = {kMax, kMin};  // kMin ≡ 0, kMax ≡ 2^32 − 1 (mod 2^32): a 1-count step on each axis
    const ServoOutput out = s.step(in);
    EXPECT_EQ(out.faults & static_cast<std::uint32_t>(ServoFault::EncoderFault), 0u);
    EXPECT_NEAR(out.position(0), s.counts_to_link(0, -1), 1e-12);
    EXPECT_NEAR(out.position(1), s.counts_to_link(1, std::int64_t{1} << 32), 1e-12);
  }
}

TEST(Servo, WrappingEncoderCounterIsUnwrapped) {
  // Axis 0: a counter modulo 2^24 with 2^23 counts/rev (wraps every 4π rad of link angle), moving at
  // 10 rad/s through several wraps, negative start. Axis 1: a signed 32-bit counter (modulus 2^32, values
  // in [−2^31, 2^31)) crossing +2^31 → −2^31 at 2 rad/s. The servo's position must be the unwrapped angle.
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.axes[0].encoder_count_modulus = std::int64_t{1} << 24;
  c.axes[1].encoder_count_modulus = std::int64_t{1} << 32;
  Servo s(m, c);
  const double step0 = 2 * kPi / 8388608.0;
  const double q1_start = s.counts_to_link(1, (std::int64_t{1} << 31) - 100000);
  const auto q_true = [&](double t) { return JointVec<>(-1.0 + 10.0 * t, q1_start + 2.0 * t); };
  const auto raw = [&](const JointVec<>& q) {
    const std::int64_t n0 = counts(m, c, 0, q(0)), n1 = counts(m, c, 1, q(1));
    std::int64_t r0 = n0 % (std::int64_t{1} << 24);
    if (r0 < 0) r0 += std::int64_t{1} << 24;
    const auto r1 = static_cast<std::int32_t>(static_cast<std::uint32_t>(static_cast<std::uint64_t>(n1)));
    return std::array<std::int64_t, 2>{r0, r1};
  };
  s.reset(q_true(0.0));  // q_link selects the turn
  ServoInput in;
  double max_err = 0.0, max_verr = 0.0;
  bool wrapped1 = false;
  const int n = static_cast<int>(1.5 / s.dt());
  for (int k = 0; k < n; ++k) {
    const double t = k * s.dt();
    in.setpoint.q = q_true(t);
    in.setpoint.v = JointVec<>(10.0, 2.0);
    in.encoder_counts = raw(in.setpoint.q);
    wrapped1 = wrapped1 || in.encoder_counts[1] < 0;
    const ServoOutput out = s.step(in);
    ASSERT_EQ(out.faults, 0u) << k;
    max_err = std::max(max_err, (out.position - in.setpoint.q).cwiseAbs().maxCoeff());
    if (k > 0) max_verr = std::max(max_verr, std::abs(out.velocity_estimate(0) - 10.0));
  }
  std::printf("wrapping counters: max |q - q_true| %.3g rad (1 count = %.3g rad), max velocity error %.3g rad/s\n",
              max_err, step0, max_verr);
  EXPECT_TRUE(wrapped1);
  EXPECT_LE(max_err, 1.01 * step0);
  EXPECT_LE(max_verr, 1.01 * step0 / s.dt());  // one count over one tick
  // A q_link one wrap period away selects that turn (the reading alone cannot tell).
  const JointVec<> q = q_true(0.2);
  in.setpoint.q = q + JointVec<>(4 * kPi, 0.0);
  in.encoder_counts = raw(q);
  s.reset(in.setpoint.q);
  const ServoOutput out = s.step(in);
  EXPECT_EQ(out.faults, 0u);
  EXPECT_NEAR(out.position(0), q(0) + 4 * kPi, 1.01 * step0);
}

TEST(Servo, RandomGarbageNeverGivesNaNOrExceedsLimits) {
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  test::Randomizer rnd;
  const double specials[] = {std::nan(""), std::numeric_limits<double>::infinity(), -1e300, 1e300, 0.0};
  Servo s(m, c);
  for (int k = 0; k < test::sample_count(20000); ++k) {
    if (k % 500 == 0) s.reset(JointVec<>::Zero());
    ServoInput in;
    const auto val = [&](double scale) {
      const double r = rnd.uniform(0, 1);
      return r < 0.02 ? specials[static_cast<int>(rnd.uniform(0, 4.999))] : rnd.uniform(-scale, scale);
    };
    in.setpoint.q = JointVec<>(val(0.05), val(0.05));
    in.setpoint.v = JointVec<>(val(2), val(2));
    in.setpoint.a = JointVec<>(val(50), val(50));
    in.current_q = JointVec<>(val(40), val(40));
    in.bus_voltage = 310.0 + val(50);
    in.encoder_counts = {static_cast<std::int64_t>(rnd.uniform(-300, 300)), static_cast<std::int64_t>(rnd.uniform(-300, 300))};
    const ServoOutput out = s.step(in);
    ASSERT_TRUE(out.voltage_q.allFinite());
    ASSERT_TRUE(out.current_ref.allFinite());
    ASSERT_TRUE(out.current_ff.allFinite());
    ASSERT_TRUE(out.velocity_estimate.allFinite());
    ASSERT_LE(out.voltage_q.cwiseAbs().maxCoeff(), 360.0 / std::sqrt(3.0) + 1e-9);
    if (out.faults != 0u) {
      ASSERT_EQ(out.voltage_q, JointVec<>::Zero());
    }
  }
}

TEST(Servo, StepNeverAllocates) {
  // 1e5 ticks of the full servo (DFF, 4 filters per axis, posture updates every tick) on the rigid
  // plant, under the counting allocator.
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  Servo servo(m, c);
  RigidPlant plant{m};
  const ScurveTrajectory tr(JointVec<>(0.0, 0.5), JointVec<>(1.0, 1.5), 4.0);
  plant.q = tr.sample(0.0).q;
  servo.reset(plant.q);
  ServoInput in;
  std::uint32_t faults = 0;
  long allocs = 0;
  {
    test::AllocationGuard guard;
    for (int k = 0; k < 100000; ++k) {
      in.setpoint = tr.sample(k * servo.dt());
      for (int a = 0; a < kNumJoints; ++a) in.encoder_counts[static_cast<std::size_t>(a)] = counts(m, c, a, plant.q(a));
      in.current_q = plant.i;
      const ServoOutput out = servo.step(in);
      faults |= out.faults;
      plant.advance(out.voltage_q, servo.dt());
    }
    allocs = guard.count();
  }
  EXPECT_EQ(allocs, 0);
  EXPECT_EQ(faults, 0u);
}

}  // namespace
}  // namespace ddscara
