// Servo protections (include/ddscara/servo/protection.hpp) through the servo: following error, over-current,
// i²t (trip time, the estimate surviving reset, the cap against absurd samples), non-finite inputs, bus voltage,
// over-velocity, the latch and reset, the safe state (gates off, open windings), random-garbage robustness, and a
// phase-current servo stepped without phase currents.
#include "servo_test_support.hpp"

#include <support/random_states.hpp>

#include <ddscara/core/presets.hpp>
#include <ddscara/servo/servo.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

namespace ddscara {
namespace {

using namespace servo_test;  // NOLINT: test TU

//! Every floating-point field of a ServoOutput is finite.
void expect_all_finite(const ServoOutput& o) {
  for (const JointVec<>* v : {&o.voltage_q, &o.current_ref, &o.current_ff, &o.position, &o.velocity_estimate,
                              &o.following_error, &o.velocity_command, &o.i2t_level, &o.voltage_d,
                              &o.current_q_measured, &o.current_d_measured, &o.electrical_angle,
                              &o.velocity_gain_scale, &o.velocity_integral})
    EXPECT_TRUE(v->allFinite()) << v->transpose();
  EXPECT_TRUE(std::isfinite(o.posture));
}

TEST(ServoProtection, PhaseCurrentServoWithoutPhaseCurrentsLatchesAFault) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.current_input = CurrentInput::PhaseCurrents;
  Servo s(m, c);
  s.reset(JointVec<>::Zero());
  ServoInput in;  // phase_currents not set: NaN = not measured
  in.setpoint.q = JointVec<>(0.01, 0.0);
  const ServoOutput out = s.step(in);
  EXPECT_TRUE(has_fault(out.faults, ServoFault::NonFiniteInput)) << out.faults;
  EXPECT_FALSE(out.pwm_enabled);
  EXPECT_EQ(out.voltage_q, JointVec<>::Zero());
  // Latched: a later tick with valid phase currents stays in the safe state until reset().
  in.phase_currents = {{{0.0, 0.0}, {0.0, 0.0}}};
  EXPECT_TRUE(has_fault(s.step(in).faults, ServoFault::NonFiniteInput));
  s.reset(JointVec<>::Zero());
  const ServoOutput ok = s.step(in);
  EXPECT_EQ(ok.faults, 0u);
  EXPECT_TRUE(ok.pwm_enabled);
  // The q-axis input ignores phase_currents (NaN default): no fault.
  ServoConfig q = ServoConfig::paper_default(m);
  Servo sq(m, q);
  sq.reset(JointVec<>::Zero());
  ServoInput iq;
  EXPECT_EQ(sq.step(iq).faults, 0u);
}

TEST(ServoProtection, AbsurdCurrentSampleSaturatesI2tAndResetWorksAfterCooling) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_enabled = false;
  Servo s(m, c);
  s.reset(JointVec<>::Zero());
  ServoInput in;
  in.current_q = JointVec<>(1e200, 0.0);  // one finite but absurd sample: i² = +inf
  const ServoOutput hit = s.step(in);
  EXPECT_TRUE(has_fault(hit.faults, ServoFault::OverCurrent));
  EXPECT_TRUE(has_fault(hit.faults, ServoFault::I2t));
  expect_all_finite(hit);
  EXPECT_DOUBLE_EQ(s.i2t_level()(0), kI2tStateCap);
  // Cooling at zero current: E falls at Ic² per second from the cap, so the level passes the reset
  // level after (cap − reset_level) · E_max / Ic² seconds (the law, computed here from the config).
  const AxisServoConfig& a = c.axes[0];
  const double E_max = (a.current_limit * a.current_limit - a.continuous_current * a.continuous_current) * a.i2t_time;
  const double t_cool = (kI2tStateCap - a.i2t_reset_level) * E_max / (a.continuous_current * a.continuous_current);
  in.current_q.setZero();
  const long ticks = static_cast<long>(std::ceil(t_cool / s.dt())) + 2;
  ServoOutput out;
  for (long k = 0; k < ticks; ++k) {
    out = s.step(in);
    if (k == ticks / 2) {  // half way: still too hot, reset refused
      expect_all_finite(out);
      s.reset(JointVec<>::Zero());
      EXPECT_TRUE(has_fault(s.faults(), ServoFault::I2t));
    }
  }
  expect_all_finite(out);
  EXPECT_LT(s.i2t_level()(0), a.i2t_reset_level);
  EXPECT_GT(s.i2t_level()(0), a.i2t_reset_level - 5.0 * s.dt() * a.continuous_current * a.continuous_current / E_max);
  s.reset(JointVec<>::Zero());
  EXPECT_EQ(s.faults(), 0u);
  const ServoOutput after = s.step(in);
  EXPECT_EQ(after.faults, 0u);
  EXPECT_TRUE(after.pwm_enabled);
  expect_all_finite(after);
}

TEST(ServoProtection, OverflowingPhaseCurrentsAreANonFiniteInput) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.current_input = CurrentInput::PhaseCurrents;
  Servo s(m, c);
  s.reset(JointVec<>::Zero());
  ServoInput in;
  in.phase_currents = {{{1e308, 1e308}, {0.0, 0.0}}};  // finite, but ia + 2 ib overflows in Clarke
  const ServoOutput out = s.step(in);
  EXPECT_TRUE(has_fault(out.faults, ServoFault::NonFiniteInput));
  expect_all_finite(out);
}

// ---- moved from servo_test.cpp (protections of include/ddscara/servo/protection.hpp, through the servo)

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

// ---- the blocks alone (I2tMonitor, FaultLatch, enter_safe_state)

TEST(I2tMonitor, TripTimeCapAndResetLevelFollowTheLaw) {
  // E += (i² − Ic²) dt, E_trip = (Ilim² − Ic²) t_i2t = (900 − 225) · 1 s = 675 A²s: at 30 A it trips after 1 s,
  // at 20 A after 675 / 175 = 3.857 s; one 1e200 A sample caps E at 2 E_trip; cooling at 0 A is Ic² = 225 A²
  // per second, so from the cap to the 50 % reset level takes 1.5 · 675 / 225 = 4.5 s.
  AxisServoConfig a;
  a.current_limit = 30.0;
  a.continuous_current = 15.0;
  a.i2t_time = 1.0;
  a.i2t_reset_level = 0.5;
  const double dt = 1e-3;
  for (double i : {30.0, 20.0}) {
    I2tMonitor m(a);
    EXPECT_DOUBLE_EQ(m.trip_energy(), 675.0);
    int k = 0;
    while (!m.update(i * i, dt) && k < 100000) ++k;
    EXPECT_NEAR((k + 1) * dt, 675.0 / (i * i - 225.0), 1.5 * dt) << i;
  }
  I2tMonitor m(a);
  EXPECT_TRUE(m.cooled_for_reset());
  EXPECT_TRUE(m.update(1e200 * 1e200, dt));  // +inf squared: clamped, not infinite
  EXPECT_EQ(m.level(), kI2tStateCap);
  EXPECT_FALSE(m.cooled_for_reset());
  int k = 0;
  while (!m.cooled_for_reset() && k < 100000) {
    m.update(0.0, dt);
    ++k;
  }
  EXPECT_NEAR(k * dt, 4.5, 1.5 * dt);
  for (int j = 0; j < 10000; ++j) m.update(0.0, dt);
  EXPECT_EQ(m.level(), 0.0);  // E >= 0: it does not cool below zero
}

TEST(FaultLatch, ClearKeepsOnlyTheI2tOfHotAxes) {
  FaultLatch f;
  f.trip(0, ServoFault::I2t);
  f.trip(1, ServoFault::I2t);
  f.trip(1, ServoFault::EncoderFault);
  f.trip(-1, ServoFault::BusVoltage);
  EXPECT_EQ(f.faults(),
            ServoFault::I2t | ServoFault::EncoderFault | static_cast<std::uint32_t>(ServoFault::BusVoltage));
  EXPECT_EQ(f.axis_faults()[1], ServoFault::I2t | ServoFault::EncoderFault);
  EXPECT_EQ(f.axis_faults()[0], static_cast<std::uint32_t>(ServoFault::I2t));
  f.clear({false, true});  // axis 1 still hot
  EXPECT_EQ(f.faults(), static_cast<std::uint32_t>(ServoFault::I2t));
  EXPECT_EQ(f.axis_faults()[0], 0u);
  EXPECT_EQ(f.axis_faults()[1], static_cast<std::uint32_t>(ServoFault::I2t));
  f.clear({true, false});  // axis 0 "hot" but it holds no I2t any more: nothing is kept
  EXPECT_EQ(f.faults(), 0u);
  EXPECT_EQ(to_string(ServoFault::OverVelocity), std::string("OverVelocity"));
}

TEST(ServoProtection, SafeStateZeroesTheCommandsAndSwitchesTheGatesOff) {
  ServoOutput o;
  o.voltage_q = o.voltage_d = o.current_ref = o.current_ff = o.velocity_command = o.velocity_integral =
      JointVec<>(1.0, -2.0);
  o.position = o.velocity_estimate = JointVec<>(3.0, 4.0);
  o.saturated = o.pwm_enabled = true;
  enter_safe_state(&o);
  for (const JointVec<>* v : {&o.voltage_q, &o.voltage_d, &o.current_ref, &o.current_ff, &o.velocity_command,
                              &o.velocity_integral})
    EXPECT_EQ(*v, JointVec<>::Zero());
  EXPECT_FALSE(o.saturated);
  EXPECT_FALSE(o.pwm_enabled);
  EXPECT_EQ(o.position, JointVec<>(3.0, 4.0));  // measurements stay
  EXPECT_EQ(o.velocity_estimate, JointVec<>(3.0, 4.0));
}

}  // namespace
}  // namespace ddscara
