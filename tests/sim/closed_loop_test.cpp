// Closed-loop tests: servo (include/ddscara/core/servo.hpp) + plant (include/ddscara/sim/plant.hpp)
// through ddscara::sim::simulate (include/ddscara/sim/closed_loop.hpp). Total simulated motion in
// this file is kept near 1.5 s at the 20 kHz servo rate (short moves, short settles).
#include <ddscara/core/copper_loss.hpp>
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/sim/closed_loop.hpp>
#include <ddscara/sim/frequency_response.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

namespace {

using ddscara::has_fault;
using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::ScurveTrajectory;
using ddscara::ServoConfig;
using ddscara::ServoFault;
using ddscara::sim::PlantConfig;
using ddscara::sim::SimLog;
using ddscara::sim::SimOptions;
using ddscara::sim::SimStatus;

ScaraModel paper() { return ScaraModel(ddscara::paper_ddscara()); }

//! A gentle move (0.05 rad on both axes in 0.1 s) for the fault tests.
ScurveTrajectory gentle(double tm = 0.1) {
  return ScurveTrajectory(JointVec<>(0.2, 0.8), JointVec<>(0.25, 0.85), tm);
}

//! Square-task move A -> B (Fig. 15) in tm [s].
ScurveTrajectory move_ab(const ScaraModel& m, double tm) {
  const auto q = ddscara::sim::square_task_joint_targets(m);
  return ScurveTrajectory(q[0], q[1], tm);
}

bool all_finite(const SimLog& log) {
  for (std::size_t k = 0; k < log.t.size(); ++k)
    if (!log.voltage[k].allFinite() || !log.current[k].allFinite() || !log.q[k].allFinite() ||
        !log.current_ref[k].allFinite())
      return false;
  return true;
}

//! After the first fault: the servo output is the safe state (zero voltage and current reference).
void expect_safe_after_fault(const SimLog& log) {
  ASSERT_FALSE(std::isnan(log.first_fault_time));
  int after = 0;
  for (std::size_t k = 0; k < log.t.size(); ++k) {
    if (log.t[k] < log.first_fault_time) continue;
    ++after;
    EXPECT_EQ(log.voltage[k], JointVec<>::Zero()) << "t = " << log.t[k];
    EXPECT_EQ(log.current_ref[k], JointVec<>::Zero()) << "t = " << log.t[k];
    EXPECT_NE(log.faults[k], 0u);
  }
  EXPECT_GT(after, 10);
  EXPECT_TRUE(all_finite(log));
}

TEST(SquareTask, CornersInsideWorkspaceAndSequence) {
  const ScaraModel m = paper();
  const auto c = ddscara::sim::square_task_corners();
  // 200 mm x 200 mm square.
  EXPECT_NEAR((c[1] - c[0]).norm(), 0.2, 1e-12);
  EXPECT_NEAR((c[2] - c[1]).norm(), 0.2, 1e-12);
  EXPECT_NEAR((c[3] - c[2]).norm(), 0.2, 1e-12);
  EXPECT_NEAR((c[0] - c[3]).norm(), 0.2, 1e-12);
  EXPECT_NEAR((c[1] - c[0]).dot(c[2] - c[1]), 0.0, 1e-12);
  const auto q = ddscara::sim::square_task_joint_targets(m);
  for (int k = 0; k < 4; ++k) {
    EXPECT_TRUE(ddscara::reachability(m, c[static_cast<std::size_t>(k)]).reachable);
    EXPECT_LT((ddscara::forward_kinematics(m, q[static_cast<std::size_t>(k)]) - c[static_cast<std::size_t>(k)]).norm(), 1e-12);
    EXPECT_TRUE(ddscara::within_joint_limits(m, q[static_cast<std::size_t>(k)]));
  }
  const auto task = ddscara::sim::square_task(m, 0.3);
  EXPECT_NEAR(task.duration(), 4 * (0.3 + 0.1), 1e-12);
  EXPECT_LT((task.sample(0.0).q - q[0]).norm(), 1e-12);
  EXPECT_LT((task.sample(0.35).q - q[1]).norm(), 1e-12);  // resting at B
  EXPECT_EQ(task.sample(0.35).v, JointVec<>::Zero());
  EXPECT_LT((task.sample(task.duration()).q - q[0]).norm(), 1e-12);  // back at A
  EXPECT_THROW(ddscara::sim::square_task(std::vector<ddscara::AnyTrajectory>{}, 0.1), ddscara::ConfigError);
}

TEST(ClosedLoop, DffReducesTrackingErrorOnPaperPlatform) {
  // Fig. 14: with DFF the position error falls by a large factor (seed: about ten).
  const ScaraModel m = paper();
  const ScurveTrajectory tr = move_ab(m, 0.25);
  const PlantConfig plant = PlantConfig::paper_default(m);
  SimOptions opt;
  opt.settle_time = 0.08;
  opt.settle_band_deg = 0.05;
  ServoConfig on = ServoConfig::paper_default(m), off = on;
  off.dff_enabled = false;
  const SimLog a = ddscara::sim::simulate(m, tr, on, plant, opt);
  const SimLog b = ddscara::sim::simulate(m, tr, off, plant, opt);
  ASSERT_EQ(a.status, SimStatus::Ok);
  ASSERT_EQ(b.status, SimStatus::Ok);
  EXPECT_EQ(a.final_faults, 0u);
  EXPECT_EQ(b.final_faults, 0u);
  const JointVec<> factor = b.metrics.mae_deg.cwiseQuotient(a.metrics.mae_deg);
  std::printf("[ DFF ] MAE without %.4f / %.4f deg, with %.4f / %.4f deg: factor %.2f / %.2f (axis 0 / 1)\n",
              b.metrics.mae_deg(0), b.metrics.mae_deg(1), a.metrics.mae_deg(0), a.metrics.mae_deg(1), factor(0),
              factor(1));
  // Measured 23.7 / 33.4 with the Elastic paper_default (encoder side, against its motor-side reference), 2.93 /
  // 2.90 with dff_model = Rigid (the factor depends on the servo's tuning; on a rigid arm eq. 25 gives ~20 / ~60,
  // see docs/sim.md). Bound: at least halved.
  EXPECT_GT(factor(0), 2.0);
  EXPECT_GT(factor(1), 2.0);
  EXPECT_GT(b.metrics.max_error_deg(0), a.metrics.max_error_deg(0));
  // DFF also lowers the current peak overshoot (Fig. 14) on axis 1.
  EXPECT_LT(a.metrics.peak_current(1), b.metrics.peak_current(1));
  std::printf("[ DFF ] settling (0.05 deg band) %.4f / %.4f s, final error %.2e / %.2e deg\n", a.metrics.settling_time(0),
              a.metrics.settling_time(1), a.metrics.final_error_deg(0), a.metrics.final_error_deg(1));
  // Both settle inside 0.05° within the 80 ms after the move.
  EXPECT_TRUE(std::isfinite(a.metrics.settling_time(0)));
  EXPECT_TRUE(std::isfinite(a.metrics.settling_time(1)));

  // Copper loss from the simulated currents against eq. (29) on the reference (independent path:
  // Gauss-Legendre quadrature of the inverse dynamics). DFF supplies most of the current; the
  // feedback part (compliance, ringing of the slow ~11 Hz loop mode) adds 7-32 % depending on the
  // servo tuning.
  const auto ref = ddscara::copper_loss(m, tr);
  std::printf("[ DFF ] copper loss simulated %.3f / %.3f J, eq. (29) on the reference %.3f / %.3f J\n",
              a.metrics.copper_loss(0), a.metrics.copper_loss(1), ref.per_axis(0), ref.per_axis(1));
  for (int j = 0; j < 2; ++j) {
    EXPECT_GT(a.metrics.copper_loss(j), 0.95 * ref.per_axis(j)) << j;
    EXPECT_LT(a.metrics.copper_loss(j), 1.5 * ref.per_axis(j)) << j;
  }
}

TEST(ClosedLoop, LogIsConsistent) {
  const ScaraModel m = paper();
  const ScurveTrajectory tr = move_ab(m, 0.1);
  SimOptions opt;
  opt.settle_time = 0.02;
  opt.log_every = 4;
  const SimLog log = ddscara::sim::simulate(m, tr, ServoConfig::paper_default(m), PlantConfig::paper_default(m), opt);
  ASSERT_EQ(log.status, SimStatus::Ok);
  const double dt = 1.0 / 20000.0;
  EXPECT_EQ(log.ticks, std::lround(0.12 / dt));
  ASSERT_EQ(log.t.size(), static_cast<std::size_t>(log.ticks / 4 + 1));
  for (std::size_t k = 0; k < log.t.size(); ++k) {
    EXPECT_NEAR(log.t[k], 4.0 * dt * static_cast<double>(k), 1e-12);
    EXPECT_LT((log.q_ref[k] - tr.sample(log.t[k]).q).norm(), 1e-12);
    // paper_default's Elastic feedforward: the position loop tracks the motor-side reference θL + δ, which
    // leads the link reference by the joint deflection δ ≈ τs/K_S the feedforward asks for (measured peak 10 / 7
    // mrad on this 0.1 s move, which drives both currents to their 30 A limit): bounded, a fraction of a degree.
    EXPECT_LT((log.following_error[k] - (log.position_reference[k] - log.q[k])).norm(), 1e-15);
    EXPECT_LT((log.position_reference[k] - log.q_ref[k]).cwiseAbs().maxCoeff(), 0.02);
    EXPECT_LE(log.voltage[k].cwiseAbs().maxCoeff(), 310.0 / std::sqrt(3.0) + 1e-9);  // SVPWM limit
  }
  // Peak current bounds every logged sample; the metrics use every tick.
  for (const auto& i : log.current) EXPECT_LE(i.cwiseAbs().maxCoeff(), log.metrics.peak_current.maxCoeff() + 1e-12);
  EXPECT_GT(log.metrics.real_time_factor, 0.0);
  EXPECT_GT(log.plant_stats.steps, 0);
  double lead = 0.0;
  for (std::size_t k = 0; k < log.t.size(); ++k)
    lead = std::max(lead, (log.position_reference[k] - log.q_ref[k]).cwiseAbs().maxCoeff());
  EXPECT_GT(lead, 1e-6);  // the deflection is there: the motor leads the link
  // Rigid (eq. 25): the position loop tracks the link reference itself.
  ServoConfig rigid = ServoConfig::paper_default(m);
  rigid.dff_model = ddscara::DffModel::Rigid;
  const SimLog rl = ddscara::sim::simulate(m, tr, rigid, PlantConfig::paper_default(m), opt);
  ASSERT_EQ(rl.status, SimStatus::Ok);
  for (std::size_t k = 0; k < rl.t.size(); ++k) {
    EXPECT_EQ(rl.position_reference[k], rl.q_ref[k]);
    EXPECT_LT((rl.following_error[k] - (rl.q_ref[k] - rl.q[k])).norm(), 1e-15);
  }
}

TEST(ClosedLoop, PayloadMismatchPlusMinus50PercentStaysStable) {
  const ScaraModel m = paper();
  // 0.3 rad on both axes in 0.25 s (inside the current limits also with +50 % payload).
  const ScurveTrajectory tr(JointVec<>(0.0, 0.6), JointVec<>(0.3, 0.9), 0.25);
  SimOptions opt;
  opt.settle_time = 0.05;
  // Servo: paper_default, whose filter schedules tune_filters placed on the NOMINAL plant; the
  // plant's payload is off by ±50 %.
  const ServoConfig servo = ServoConfig::paper_default(m);
  for (double scale : {0.5, 1.5}) {
    PlantConfig plant = PlantConfig::paper_default(m);
    plant.payload_mass_scale = scale;
    const SimLog log = ddscara::sim::simulate(m, tr, servo, plant, opt);
    ASSERT_EQ(log.status, SimStatus::Ok) << scale;
    EXPECT_EQ(log.final_faults, 0u) << scale;
    // Stable: linearly (sampled-data eigenvalues inside the unit circle at every posture) and in
    // the nonlinear simulation (no fault, no saturation, bounded error).
    for (double th2 : {0.0, 0.8, 1.6, 2.4}) {
      const auto st = ddscara::sim::closed_loop_stability(m, servo, plant, th2);
      EXPECT_LT(st.spectral_radius, 1.0) << scale << " " << th2;
      const double zeta = -std::log(st.spectral_radius) * 20000.0 / (2.0 * std::numbers::pi * std::max(st.dominant_frequency, 1e-3));
      std::printf("[ payload x%.1f ] theta2 %.1f: spectral radius %.6f, slowest mode %.1f Hz, zeta %.3f\n", scale, th2,
                  st.spectral_radius, st.dominant_frequency, zeta);
    }
    EXPECT_LT(log.metrics.peak_current.maxCoeff(), 30.0) << scale;
    EXPECT_LT(log.metrics.final_error_deg.cwiseAbs().maxCoeff(), 0.2) << scale;
    EXPECT_LT(log.metrics.max_error_deg.maxCoeff(), 1.0) << scale;
    std::printf("[ payload x%.1f ] MAE %.4f / %.4f deg, max %.4f / %.4f deg\n", scale, log.metrics.mae_deg(0),
                log.metrics.mae_deg(1), log.metrics.max_error_deg(0), log.metrics.max_error_deg(1));
  }
}

TEST(ClosedLoopFaults, FollowingErrorTripLatchesSafeState) {
  const ScaraModel m = paper();
  ServoConfig servo = ServoConfig::paper_default(m);
  servo.dff_enabled = false;                   // let the error grow
  servo.axes[0].following_error_limit = 1e-3;  // [rad]
  SimOptions opt;
  opt.settle_time = 0.05;
  const SimLog log = ddscara::sim::simulate(m, move_ab(m, 0.1), servo, PlantConfig::paper_default(m), opt);
  ASSERT_EQ(log.status, SimStatus::Ok);
  EXPECT_TRUE(has_fault(log.final_faults, ServoFault::FollowingError));
  expect_safe_after_fault(log);
}

TEST(ClosedLoopFaults, CurrentSaturationUnderBlockedJointTrips) {
  // A collision: 100 N·m against axis 0 (> Kt · I_peak = 60 N·m) from 20 ms on.
  const ScaraModel m = paper();
  SimOptions opt;
  opt.settle_time = 0.15;
  opt.faults.external_torque_time = 0.02;
  opt.faults.external_torque = JointVec<>(-100.0, 0.0);
  const JointVec<> q0(0.0, 0.8);
  const ScurveTrajectory hold(q0, q0, 0.05);
  const SimLog log = ddscara::sim::simulate(m, hold, ServoConfig::paper_default(m), PlantConfig::paper_default(m), opt);
  ASSERT_EQ(log.status, SimStatus::Ok);
  // The current reaches its clamp before the trip ...
  double max_ref = 0.0;
  for (std::size_t k = 0; k < log.t.size() && log.t[k] < log.first_fault_time; ++k)
    max_ref = std::max(max_ref, std::abs(log.current_ref[k](0)));
  EXPECT_NEAR(max_ref, ServoConfig::paper_default(m).axes[0].current_limit, 1e-9);
  // ... and the arm is pushed away until a protection trips (following error or i²t).
  EXPECT_TRUE(has_fault(log.final_faults, ServoFault::FollowingError) || has_fault(log.final_faults, ServoFault::I2t));
  expect_safe_after_fault(log);
}

TEST(ClosedLoopFaults, EncoderDropoutTrips) {
  const ScaraModel m = paper();
  for (auto mode : {ddscara::sim::EncoderDropout::Zero, ddscara::sim::EncoderDropout::Flagged}) {
    SimOptions opt;
    opt.settle_time = 0.03;
    opt.faults.encoder_dropout_time = 0.03;
    opt.faults.encoder_dropout_axis = 1;
    opt.faults.encoder_dropout_mode = mode;
    const SimLog log = ddscara::sim::simulate(m, gentle(0.06), ServoConfig::paper_default(m),
                                              PlantConfig::paper_default(m), opt);
    ASSERT_EQ(log.status, SimStatus::Ok);
    EXPECT_TRUE(has_fault(log.final_faults, ServoFault::EncoderFault)) << static_cast<int>(mode);
    EXPECT_NEAR(log.first_fault_time, 0.03, 1e-4);
    expect_safe_after_fault(log);
  }
}

TEST(ClosedLoopFaults, NonFiniteCurrentReadingTrips) {
  const ScaraModel m = paper();
  SimOptions opt;
  opt.settle_time = 0.02;
  opt.faults.nonfinite_current_time = 0.02;
  opt.faults.nonfinite_current_axis = 0;
  const SimLog log = ddscara::sim::simulate(m, gentle(0.05), ServoConfig::paper_default(m),
                                            PlantConfig::paper_default(m), opt);
  ASSERT_EQ(log.status, SimStatus::Ok);
  EXPECT_TRUE(has_fault(log.final_faults, ServoFault::NonFiniteInput));
  expect_safe_after_fault(log);
}

TEST(ClosedLoopFaults, GatesOffSafeStateDoesNotShortCircuitBrake) {
  // A fault mid-move at speed: the servo switches the gates off (pwm_enabled = false), so the
  // windings are open and the current dies out within a few ms. With the gates on and zero voltage
  // the windings would be shorted instead and carry about -Ke ω / R (tens of amperes here).
  const ScaraModel m = paper();
  SimOptions opt;
  opt.settle_time = 0.03;
  opt.faults.encoder_dropout_time = 0.125;  // the middle of the move, near peak speed
  opt.faults.encoder_dropout_axis = 1;
  opt.faults.encoder_dropout_mode = ddscara::sim::EncoderDropout::Flagged;
  const SimLog log = ddscara::sim::simulate(m, move_ab(m, 0.25), ServoConfig::paper_default(m),
                                            PlantConfig::paper_default(m), opt);
  ASSERT_EQ(log.status, SimStatus::Ok);
  ASSERT_TRUE(has_fault(log.final_faults, ServoFault::EncoderFault));
  double short_circuit_current = 0.0;  // |Ke ω / R| at the trip, largest axis
  double max_after = 0.0;              // |i| from 3 ms after the trip on
  for (std::size_t k = 0; k < log.t.size(); ++k) {
    if (std::abs(log.t[k] - log.first_fault_time) < 0.5 / 20000.0) {
      for (int a = 0; a < 2; ++a) {
        const auto& j = m.params().joints[static_cast<std::size_t>(a)];
        short_circuit_current =
            std::max(short_circuit_current, std::abs(j.torque_constant * log.velocity[k](a) / j.resistance));
      }
    }
    if (log.t[k] > log.first_fault_time + 3e-3) max_after = std::max(max_after, log.current[k].cwiseAbs().maxCoeff());
  }
  std::printf("[ gates off ] short-circuit current would be %.1f A; max |i| 3 ms after the trip %.3f A\n",
              short_circuit_current, max_after);
  EXPECT_GT(short_circuit_current, 5.0);  // the test is only meaningful at speed
  EXPECT_LT(max_after, 0.05 * short_circuit_current);
  expect_safe_after_fault(log);
}

TEST(ClosedLoop, RejectsInconsistentConfiguration) {
  const ScaraModel m = paper();
  PlantConfig plant = PlantConfig::paper_default(m);
  plant.encoder_counts_per_rev[1] = 1000;
  EXPECT_THROW(ddscara::sim::simulate(m, move_ab(m, 0.1), ServoConfig::paper_default(m), plant), ddscara::ConfigError);
  EXPECT_THROW(ddscara::sim::simulate(m, ddscara::AnyTrajectory{}, ServoConfig::paper_default(m),
                                      PlantConfig::paper_default(m)),
               ddscara::ConfigError);
  SimOptions bad;
  bad.log_every = 0;
  EXPECT_THROW(ddscara::sim::simulate(m, move_ab(m, 0.1), ServoConfig::paper_default(m), PlantConfig::paper_default(m), bad),
               ddscara::ConfigError);
}

}  // namespace
