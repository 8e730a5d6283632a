// The composed two-axis servo (include/ddscara/servo/servo.hpp): closed-loop tracking on a rigid coupled arm
// integrated in the test (DFF on/off), the bounded filter update against the per-tick one, the outer-loop
// divider, and "step() never allocates" (q-axis and dq closed loops) under the counting allocator.
#include "servo_test_support.hpp"

#include <support/alloc_counter.hpp>  // the one TU of servo_tests with the counting allocator
#include <support/full_filter_bank.hpp>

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
#include <optional>
#include <string>

namespace ddscara {
namespace {

using namespace servo_test;  // NOLINT: test TU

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

TEST(StateFeedback, StepNeverAllocates) {
  // The same 1e5 ticks with the observer-based state feedback on (state_feedback.hpp): interpolation of the
  // table at the measured θ2 every outer tick, the observer every tick.
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.state_feedback_enabled = true;
  Servo servo(m, c);
  RigidPlant plant{m};
  const ScurveTrajectory tr(JointVec<>(0.0, 0.5), JointVec<>(1.0, 1.5), 4.0);
  plant.q = tr.sample(0.0).q;
  servo.reset(plant.q);
  ServoInput in;
  long allocs = 0;
  bool finite = true;
  {
    test::AllocationGuard guard;
    for (int k = 0; k < 100000; ++k) {
      in.setpoint = tr.sample(k * servo.dt());
      for (int a = 0; a < kNumJoints; ++a) in.encoder_counts[static_cast<std::size_t>(a)] = counts(m, c, a, plant.q(a));
      in.current_q = plant.i;
      const ServoOutput out = servo.step(in);
      finite = finite && out.voltage_q.allFinite();
      plant.advance(out.voltage_q, servo.dt());
    }
    allocs = guard.count();
  }
  EXPECT_EQ(allocs, 0);
  EXPECT_TRUE(finite);
}

TEST(StateFeedback, ObserverErrorDecaysOnItsOwnModel) {
  // Driven by the outputs of its own model (x+ = A x + B i, y = C x) from a wrong initial estimate, the
  // predictor's error obeys e+ = (A - L C) e: it must decay (the design's slowest error modes: docs/vibration.md).
  const StateFeedbackTable& t = paper_state_feedback_table();
  StateFeedback sf(&t);
  const double th = 1.1;
  sf.set_posture(th);
  sf.reset(JointVec<>(0.3, th));
  StateFeedbackVec x = sf.estimate();
  x(0) += 1e-4;  // base
  x(5) += 1e-2;  // base rate
  x(7) -= 2e-2;  // link 0 rate
  const double e0 = (x - sf.estimate()).norm();
  const StateFeedbackVec rest = sf.estimate();
  x(10) += 0.5;  // link-0 torque [N·m]
  for (int k = 0; k < 8000; ++k) {  // 0.4 s
    const JointVec<> i(std::sin(1e-3 * k), 0.5 * std::cos(2e-3 * k));
    sf.update(state_feedback_output(x), i, state_feedback_output(rest), JointVec<>::Zero());
    x = sf.A() * x + sf.B() * i;
  }
  EXPECT_LT((x - sf.estimate()).norm(), 1e-3 * e0);
  // The reference predictor, fed the rest state's outputs and no current, stays at rest.
  EXPECT_LT((sf.reference_estimate() - rest).norm(), 1e-10 * rest.norm());  // rounding over 8000 ticks
}

TEST(StateFeedback, EstimatesAConstantLinkTorque) {
  // Its own model (x+ = A x + B i, y = C x) with a constant external torque on each link (states 10, 11: the
  // model's random walks held constant): the estimate starts at rest with d̂ = 0 and must find the torques
  // (the slowest disturbance error mode is a few Hz: 0.6 s is many time constants), while the currents keep
  // the arm from running away (the currents that cancel them, i = −d / kt, plus a small wobble).
  const StateFeedbackTable& t = paper_state_feedback_table();
  StateFeedback sf(&t);
  for (const double th : {0.0, 1.3, 2.6}) {
    sf.set_posture(th);
    sf.reset(JointVec<>(0.2, th));
    StateFeedbackVec x = sf.estimate();
    const JointVec<> d(2.0, -0.7);  // [N·m]
    x(10) = d(0);
    x(11) = d(1);
    const StateFeedbackVec rest = sf.estimate();
    for (int k = 0; k < 12000; ++k) {  // 0.6 s
      const JointVec<> i(-d(0) / 2.0 + 0.1 * std::sin(1e-3 * k), -d(1) / 0.7);
      sf.update(state_feedback_output(x), i, state_feedback_output(rest), JointVec<>::Zero());
      x = sf.A() * x + sf.B() * i;
    }
    EXPECT_NEAR(sf.estimate()(10), d(0), 1e-6 * d.norm()) << "θ2 = " << th;
    EXPECT_NEAR(sf.estimate()(11), d(1), 1e-6 * d.norm()) << "θ2 = " << th;
  }
}

TEST(StateFeedback, GainsInterpolateLinearlyInAbsTheta2BetweenKnots) {
  const StateFeedbackTable& t = paper_state_feedback_table();
  ASSERT_GE(t.count, 2);
  StateFeedback sf(&t);
  const StateFeedbackKnot& k0 = t.knots[1];
  const StateFeedbackKnot& k1 = t.knots[2];
  sf.set_posture(-k0.theta2);
  EXPECT_EQ(sf.K(), k0.K);
  sf.set_posture(0.5 * (k0.theta2 + k1.theta2));
  EXPECT_LT((sf.K() - 0.5 * (k0.K + k1.K)).cwiseAbs().maxCoeff(), 1e-12 * k0.K.cwiseAbs().maxCoeff());
  EXPECT_LT((sf.A() - 0.5 * (k0.A + k1.A)).cwiseAbs().maxCoeff(), 1e-15);
  sf.set_posture(10.0);  // beyond the last knot: held
  EXPECT_EQ(sf.L(), t.knots[static_cast<std::size_t>(t.count - 1)].L);
  // Δi = −K (x̂ − x̂_ref): zero at rest on the reference; one tick after a measured offset of encoder 1 that
  // the reference does not have, −K L (y − y_ref) (the predictors start at rest, zero currents).
  sf.reset(JointVec<>(0.1, 0.2));
  EXPECT_EQ(sf.correction(), JointVec<>::Zero());
  sf.update(JointVec<>(0.1, 0.2 + 1e-6), JointVec<>::Zero(), JointVec<>(0.1, 0.2), JointVec<>::Zero());
  const JointVec<> want = -(sf.K() * sf.L().col(1)) * 1e-6;
  EXPECT_LT((sf.correction() - want).norm(), 1e-6 * want.norm());
  // Unknown position: no correction until the first measurement.
  sf.reset(JointVec<>::Constant(std::numeric_limits<double>::quiet_NaN()));
  EXPECT_EQ(sf.correction(), JointVec<>::Zero());
}

TEST(StateFeedback, ConfigurationErrorNamesTheField) {
  ServoConfig c = ServoConfig::paper_default(paper_model());
  c.state_feedback_enabled = true;
  EXPECT_TRUE(c.validate<false>());
  c.current_loop_rate = 16000.0;
  try {
    c.validate<true>();
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("ServoConfig.state_feedback_enabled"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("20000"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ddscara
