// Servo protections against absurd or missing inputs (issue 10): a phase-current servo stepped
// without phase currents, and one absurd current sample that must not make the i²t state infinite.
#include <ddscara/core/presets.hpp>
#include <ddscara/core/servo.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace ddscara {
namespace {

ScaraModel paper_model() { return ScaraModel(paper_ddscara()); }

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

}  // namespace
}  // namespace ddscara
