// Current loop with its dq parts (include/ddscara/servo/current_loop.hpp) through the servo: bandwidth against an
// exactly discretized R-L plant, back-EMF decoupling, the SVPWM voltage limit, phase-current input through
// Clarke/Park, and dq cross-coupling decoupling against a dq machine model integrated in the test.
#include "servo_test_support.hpp"

#include <support/random_states.hpp>

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/servo/servo.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

namespace ddscara {
namespace {

using namespace servo_test;  // NOLINT: test TU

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

// ---- the block alone (clarke_park, CurrentLoop)

TEST(CurrentLoop, ClarkeParkInvertsTheInverseTransforms) {
  test::Randomizer rnd;
  for (int k = 0; k < 1000; ++k) {
    const double id = rnd.uniform(-10, 10), iq = rnd.uniform(-30, 30), th = rnd.uniform(-10, 10);
    const DqCurrents i = clarke_park(phase_currents(id, iq, th), th);
    EXPECT_NEAR(i.d, id, 1e-12 * 40);
    EXPECT_NEAR(i.q, iq, 1e-12 * 40);
  }
  // A non-finite phase current is read as 0 A (the servo trips NonFiniteInput on it).
  const DqCurrents z = clarke_park({std::nan(""), std::numeric_limits<double>::infinity()}, 0.3);
  EXPECT_EQ(z.d, 0.0);
  EXPECT_EQ(z.q, 0.0);
  EXPECT_NEAR(electrical_angle(1.0, 20, 0.5), std::fmod(20.5, 2 * kPi), 1e-15);
}

TEST(CurrentLoop, FirstTickVoltagesFromTheirTerms) {
  // From zero integrators, inside the clamps: u_q = Kcp e + Kci e dt + Ke ω + ωe L i_d, u_d = −Kcp i_d − Kci i_d dt
  // − ωe L i_q, ωe = p ω (dq terms and the d axis only with phase-current input and dq_decoupling).
  AxisServoConfig a;
  a.current_gain = 20.0;
  a.current_integral_gain = 3000.0;
  a.back_emf_constant = 0.8;
  a.inductance = 2e-3;
  a.pole_pairs = 7;
  const double dt = 5e-5, w = 3.0, i_ref = 4.0, vmax = 300.0;
  const DqCurrents i{0.5, 1.5};
  const double e = i_ref - i.q, we = 7 * w;
  for (int mode = 0; mode < 3; ++mode) {
    ServoConfig c;
    c.current_input = mode == 0 ? CurrentInput::QAxis : CurrentInput::PhaseCurrents;
    c.dq_decoupling = mode == 2;
    CurrentLoop loop(a, c, dt);
    const CurrentLoopVoltages u = loop.step(i_ref, mode == 0 ? DqCurrents{0.0, i.q} : i, w, vmax);
    const double uq = 20.0 * e + 3000.0 * e * dt + 0.8 * w + (mode == 2 ? we * 2e-3 * i.d : 0.0);
    const double ud = mode == 0 ? 0.0 : -20.0 * i.d - 3000.0 * i.d * dt - (mode == 2 ? we * 2e-3 * i.q : 0.0);
    EXPECT_NEAR(u.q, uq, 1e-12) << mode;
    EXPECT_NEAR(u.d, ud, 1e-12) << mode;
    EXPECT_FALSE(u.saturated);
    EXPECT_NEAR(loop.integral_q(), 3000.0 * e * dt, 1e-15);
  }
}

TEST(CurrentLoop, DAxisHasPriorityOnTheVoltageVector) {
  // A 3 A d error asks u_d = −60 V; with u_max = 100 V the q axis gets at most sqrt(100² − 60²) = 80 V.
  AxisServoConfig a;
  a.current_gain = 20.0;
  a.current_integral_gain = 0.0;
  a.back_emf_constant = 0.0;
  ServoConfig c;
  c.current_input = CurrentInput::PhaseCurrents;
  c.dq_decoupling = false;
  CurrentLoop loop(a, c, 5e-5);
  const CurrentLoopVoltages u = loop.step(30.0, DqCurrents{3.0, 0.0}, 0.0, 100.0);
  EXPECT_NEAR(u.d, -60.0, 1e-12);
  EXPECT_NEAR(u.q, 80.0, 1e-12);
  EXPECT_TRUE(u.saturated);
  EXPECT_LE(std::hypot(u.d, u.q), 100.0 + 1e-12);
  // The q integrator does not wind up against the clamp (error in the saturated direction).
  EXPECT_EQ(loop.integral_q(), 0.0);
}

}  // namespace
}  // namespace ddscara
