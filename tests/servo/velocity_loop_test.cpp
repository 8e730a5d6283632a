// Position and velocity loops (include/ddscara/servo/velocity_loop.hpp, velocity_gain_schedule.hpp) through the
// servo: velocity-gain scheduling on the axis inertia, and the anti-windup of the velocity PI (deep
// saturation, conditional integration, back-off when the DFF alone saturates the current reference).
#include "servo_test_support.hpp"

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

namespace ddscara {
namespace {

using namespace servo_test;  // NOLINT: test TU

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

// ---- the block alone (PositionVelocityLoop)

AxisServoConfig loop_axis() {
  AxisServoConfig a;
  a.position_gain = 10.0;
  a.velocity_command_limit = 2.0;
  a.velocity_gain = 2.0;
  a.velocity_integral_gain = 50.0;
  a.current_limit = 30.0;
  return a;
}

TEST(PositionVelocityLoop, TermsFollowTheirDefinitions) {
  // v_cmd = Kpp e_q + v_ff; e_v = v_cmd − v; after n unsaturated steps I = n g Kvi e_v T and i_pi = g Kvp e_v + I.
  const double T = 2e-4;
  for (double g : {1.0, 0.5, 3.0}) {
    PositionVelocityLoop loop(loop_axis(), T);
    const double e_q = 0.01, v_ff = 0.5, v = 0.2;
    const double v_cmd = 10.0 * e_q + v_ff, e_v = v_cmd - v;
    double i_pi = 0.0;
    for (int n = 1; n <= 50; ++n) {
      i_pi = loop.step(e_q, v_ff, v, g);
      EXPECT_NEAR(loop.integral(), n * g * 50.0 * e_v * T, 1e-12) << n;
      EXPECT_NEAR(i_pi, g * 2.0 * e_v + n * g * 50.0 * e_v * T, 1e-12) << n;
      EXPECT_DOUBLE_EQ(loop.velocity_command(), v_cmd);
    }
    EXPECT_FALSE(loop.saturated());
    EXPECT_EQ(loop.limit_current_reference(i_pi + 1.5), i_pi + 1.5);
    EXPECT_EQ(loop.current_reference(), i_pi + 1.5);
  }
}

TEST(PositionVelocityLoop, ClampsAndIntegratesConditionally) {
  const double T = 2e-4;
  PositionVelocityLoop loop(loop_axis(), T);
  // Velocity command clamp: Kpp e_q = 10 rad/s > 2 rad/s.
  loop.step(1.0, 0.0, 0.0, 1.0);
  EXPECT_EQ(loop.velocity_command(), 2.0);
  loop.reset();
  // P alone beyond the current limit (v_cmd = 2 rad/s, v = −20 rad/s: e_v = 22 rad/s, P = 44 A > 30 A): clamped
  // output, integrator frozen (error in the saturated direction).
  double i_pi = loop.step(1.0, 0.0, -20.0, 1.0);
  EXPECT_EQ(i_pi, 30.0);
  EXPECT_TRUE(loop.saturated());
  EXPECT_EQ(loop.integral(), 0.0);
  // Error reversed (v = +20 rad/s: e_v = −18, P = −36 A): saturated low with a negative error, frozen again.
  i_pi = loop.step(1.0, 0.0, 20.0, 1.0);
  EXPECT_EQ(i_pi, -30.0);
  EXPECT_EQ(loop.integral(), 0.0);
  // The final reference clamped high on the last cycle: a positive error must not integrate, a negative one must.
  loop.reset();
  EXPECT_EQ(loop.limit_current_reference(45.0), 30.0);
  EXPECT_TRUE(loop.saturated());
  loop.step(0.01, 0.0, 0.0, 1.0);  // e_v = +0.1 rad/s
  EXPECT_EQ(loop.integral(), 0.0);
  loop.step(-0.01, 0.0, 0.0, 1.0);  // e_v = −0.1 rad/s: backs off
  EXPECT_NEAR(loop.integral(), -50.0 * 0.1 * T, 1e-15);
  // Safe state: integrator and held reference cleared, the rest kept.
  loop.limit_current_reference(3.0);
  loop.clear_integrator_and_reference();
  EXPECT_EQ(loop.integral(), 0.0);
  EXPECT_EQ(loop.current_reference(), 0.0);
}

}  // namespace
}  // namespace ddscara
