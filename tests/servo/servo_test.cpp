// Two-axis servo: configuration errors, current-loop bandwidth against an exactly discretized R-L
// plant, closed-loop tracking on a rigid coupled arm integrated in the test (DFF on/off),
// encoder velocity, outer-loop divider, back-EMF decoupling, voltage limit, every protection
// (latched, safe output, never NaN), random-garbage robustness and "never allocates".
#include <support/alloc_counter.hpp>  // the one TU of servo_tests with the counting allocator
#include <support/random_states.hpp>

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/core/servo.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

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
  b.axes[0].filters.slots[1].schedule = PostureSchedule::constant(BiquadParams{2 * kPi * 272.0, 0.0, 0.0, 0.0});
  const std::string msg = config_error(m, b);
  EXPECT_NE(msg.find("axes[0].filters.slots[1]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("xp = 0"), std::string::npos) << msg;
  // Filter frequencies are checked against the OUTER loop rate, where the bank runs.
  b = c;
  b.outer_loop_divider = 40;  // 500 Hz: the 272 Hz notch is above 0.45 x 500 Hz
  EXPECT_NE(config_error(m, b).find("0.45 fs"), std::string::npos) << config_error(m, b);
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
  c.outer_loop_divider = 4;
  // Filters run at 5 kHz now; keep the 1 kHz low-pass below 0.45 x 5 kHz (it is).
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
    // Independent inertias: axis 0 sees M11 + J0, axis 1 sees M22 - M12^2 / (M11 + J0) + J1 (N = 1).
    const auto J = [&](int axis, double t) {
      const JointMat<> M = mass_matrix(m, JointVec<>(0.0, t));
      const double J0 = m.rotor_inertia()(0), J1 = m.rotor_inertia()(1);
      return axis == 0 ? M(0, 0) + J0 : M(1, 1) - M(0, 1) * M(0, 1) / (M(0, 0) + J0) + J1;
    };
    for (int ax = 0; ax < 2; ++ax) {
      const double ratio = J(ax, q1) / J(ax, 0.82030474843733492);
      EXPECT_NEAR(ob.velocity_gain_scale(ax), ratio, 1e-12) << th2;
      EXPECT_NEAR(ob.current_ref(ax), ratio * oa.current_ref(ax), 1e-9 * std::abs(oa.current_ref(ax))) << th2;
      EXPECT_EQ(oa.velocity_gain_scale(ax), 1.0);
    }
  }
}

TEST(Servo, AntiWindupLeavesSaturationPromptly) {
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
