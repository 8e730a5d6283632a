// The compliance-aware feedforward (elastic_feedforward.hpp) and its wiring in the servo:
//  - rigid limit K_S -> inf equals eq. (25);
//  - its references satisfy the plant's own equations (docs/sim.md §1), checked by finite differences:
//    the arm's link_torque of dynamics.hpp, the spring-damper K δ + D δ̇ = τs and the rotor equation;
//  - with the base: the base's equation of motion holds on the integrated base angle;
//  - in the servo: Rigid is unchanged by the elastic parameters, Elastic tracks θL + δ, faults as values,
//    never allocates; configuration errors name the field.
#include <support/alloc_counter.hpp>  // the one TU of elastic_ff_tests with the counting allocator

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/elastic_feedforward.hpp>
#include <ddscara/core/feedforward.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/servo/servo.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace ddscara {
namespace {

const ScaraModel& model() {
  static const ScaraModel m(paper_ddscara());
  return m;
}

ScurveTrajectory smooth_move() {
  return ScurveTrajectory(JointVec<>(0.2, 1.4), JointVec<>(1.1, 0.3), 0.4, 0.2, 0.2, 0.25);
}

ElasticReference<double> at(const ElasticFeedforwardConfig& c, const ScurveTrajectory& tr, double t) {
  const TrajectorySample s = tr.sample(t);
  return elastic_feedforward<double>(model(), c, s.q, s.v, s.a, s.jerk, s.snap, BaseMotion<double>{}, 0.01);
}

TEST(ElasticFeedforward, RigidLimitIsEquation25) {
  ElasticFeedforwardConfig c = ElasticFeedforwardConfig::paper_default(model());
  c.base.enabled = false;
  for (auto& j : c.joints) {
    j.stiffness = 1e14;
    j.damping = 0.0;
  }
  const ScurveTrajectory tr = smooth_move();
  double worst = 0.0;
  for (int k = 0; k <= 200; ++k) {
    const double t = 0.4 * k / 200.0;
    const TrajectorySample s = tr.sample(t);
    const ElasticReference<double> r = at(c, tr, t);
    const JointVec<> rigid = feedforward_current<double>(model(), s.q, s.v, s.a, 0.01);
    worst = std::max(worst, (r.current - rigid).cwiseAbs().maxCoeff());
    EXPECT_LT(r.deflection.cwiseAbs().maxCoeff(), 1e-11);
  }
  EXPECT_LT(worst, 1e-9);
}

// The plant's equations (docs/sim.md §1) on the feedforward's own motion, derivatives by central differences:
//   arm:    (M − diag ΔJ) θ̈L + c = τs      (link_torque of dynamics.hpp, an independent implementation)
//   spring: K δ + D δ̇ = τs
//   rotor:  Jm θ̈m = N (Kt i − f(θ̇m)) − τs,  θm = the position reference.
// Without damping the deflection series is exact (δ = τs/K): residuals at round-off / difference level. With the
// preset's damping its truncation (δ̈ misses −r τs⁽³⁾/K, r = D/K) shows at the smoothstep edges of the jerk.
struct PlantResiduals {
  double tau_max{0}, arm{0}, spring{0}, rotor{0}, vel{0};
};
PlantResiduals plant_residuals(const ElasticFeedforwardConfig& c) {
  const ScurveTrajectory tr = smooth_move();
  const double h = 1e-4;
  PlantResiduals p;
  for (int k = 1; k < 100; ++k) {
    const double t = 0.4 * k / 100.0 + 1.3e-4;
    const TrajectorySample s = tr.sample(t);
    const ElasticReference<double> r0 = at(c, tr, t - h), r1 = at(c, tr, t), r2 = at(c, tr, t + h);
    JointVec<> tau_link = link_torque<double>(model(), s.q, s.v, s.a);
    for (int i = 0; i < kNumJoints; ++i)
      tau_link(i) -= c.joints[static_cast<std::size_t>(i)].transferred_inertia * s.a(i);
    p.tau_max = std::max(p.tau_max, tau_link.cwiseAbs().maxCoeff());
    p.arm = std::max(p.arm, (tau_link - r1.spring_torque).cwiseAbs().maxCoeff());
    const JointVec<> ddelta = (r2.deflection - r0.deflection) / (2 * h);
    const JointVec<> acc_m = (r2.position - 2.0 * r1.position + r0.position) / (h * h);
    const JointVec<> v_m = (r2.position - r0.position) / (2 * h);
    p.vel = std::max(p.vel, (v_m - r1.velocity).cwiseAbs().maxCoeff());
    const JointVec<> fr = friction_torque<double>(model(), r1.velocity, 0.01);
    for (int i = 0; i < kNumJoints; ++i) {
      const auto u = static_cast<std::size_t>(i);
      const double K = c.joints[u].stiffness, D = c.joints[u].damping;
      const double tau_s = K * r1.deflection(i) + D * ddelta(i);
      p.spring = std::max(p.spring, std::abs(tau_s - r1.spring_torque(i)));
      const double N = model().ratio()(i), Kt = model().torque_constant()(i);
      const double Jm = model().rotor_inertia()(i) * N * N + c.joints[u].transferred_inertia;
      p.rotor = std::max(p.rotor, std::abs(Jm * acc_m(i) - (N * (Kt * r1.current(i) - fr(i)) - tau_s)));
    }
  }
  return p;
}

TEST(ElasticFeedforward, SatisfiesThePlantEquations) {
  ElasticFeedforwardConfig c = ElasticFeedforwardConfig::paper_default(model());
  c.base.enabled = false;
  ElasticFeedforwardConfig undamped = c;
  for (auto& j : undamped.joints) j.damping = 0.0;
  const PlantResiduals e = plant_residuals(undamped);
  EXPECT_GT(e.tau_max, 2.0);  // the move is not trivial [N·m]
  EXPECT_LT(e.arm, 1e-9 * e.tau_max);
  EXPECT_LT(e.spring, 1e-6 * e.tau_max);
  EXPECT_LT(e.rotor, 1e-4 * e.tau_max);
  EXPECT_LT(e.vel, 1e-4);  // [rad/s]: the difference's own error h² q⁽³⁾ / 6 (peak velocity 4 rad/s)
  const PlantResiduals d = plant_residuals(c);
  EXPECT_LT(d.arm, 1e-9 * d.tau_max);
  EXPECT_LT(d.spring, 1e-3 * d.tau_max) << d.spring;
  EXPECT_LT(d.rotor, 0.05 * d.tau_max) << d.rotor;
  EXPECT_LT(d.vel, 1e-3) << d.vel;
}

// With the base: its equation J_B φ̈ + D_B φ̇ + K_B φ = −N0 (Kt0 i0 − f0) on the integrated base angle, and
// the rotor-0 equation in absolute coordinates, Jm0 (θ̈enc0 + φ̈) = N0 (Kt0 i0 − f0) − τs0. Residuals are
// against the largest motor torque; the model takes Jm0 δ̈0 one tick late and neglects the base rate's Coriolis
// share. Ticks next to the profile's breakpoints are skipped: there the snap has a kink and the second difference
// of the deflection's r² τ̈s/K term an impulse (a property of the difference, not of the feedforward).
TEST(ElasticFeedforward, BaseEquationHoldsOnTheIntegratedBaseAngle) {
  const ElasticFeedforwardConfig c = ElasticFeedforwardConfig::paper_default(model());
  const double dt = 5e-5;
  ElasticFeedforward ff(c, dt);
  ff.reset();
  const ScurveTrajectory tr = smooth_move();
  std::vector<double> phi, u0, pos0, ts0;
  for (int k = 0; k * dt <= 0.5; ++k) {
    phi.push_back(ff.base_angle());
    const ElasticReference<double> r = ff.step(model(), tr.sample(k * dt), 0.01);
    const JointVec<> fr = friction_torque<double>(model(), r.velocity, 0.01);
    u0.push_back(model().ratio()(0) * (model().torque_constant()(0) * r.current(0) - fr(0)));
    pos0.push_back(r.position(0));
    ts0.push_back(r.spring_torque(0));
  }
  double u_max = 0, base_res = 0, rotor_res = 0, phi_max = 0;
  const double N0 = model().ratio()(0);
  const double Jm0 = model().rotor_inertia()(0) * N0 * N0 + c.joints[0].transferred_inertia;
  std::vector<double> kinks = tr.breakpoints();
  kinks.push_back(tr.duration());  // the end of the move, where the held rest begins
  for (std::size_t k = 3; k + 1 < phi.size(); ++k) {
    const double tk = static_cast<double>(k) * dt;
    if (std::any_of(kinks.begin(), kinks.end(), [&](double b) { return std::abs(b - tk) < 2.5 * dt; })) continue;
    const double phi_d = (phi[k + 1] - phi[k - 1]) / (2 * dt);
    const double phi_dd = (phi[k + 1] - 2 * phi[k] + phi[k - 1]) / (dt * dt);
    const double pos_dd = (pos0[k + 1] - 2 * pos0[k] + pos0[k - 1]) / (dt * dt);
    u_max = std::max(u_max, std::abs(u0[k]));
    phi_max = std::max(phi_max, std::abs(phi[k]));
    base_res = std::max(base_res, std::abs(c.base.inertia * phi_dd + c.base.damping * phi_d + c.base.stiffness * phi[k] + u0[k]));
    rotor_res = std::max(rotor_res, std::abs(Jm0 * (pos_dd + phi_dd) - (u0[k] - ts0[k])));
  }
  EXPECT_GT(phi_max, 1e-4);  // the base does move [rad]
  EXPECT_LT(base_res, 0.01 * u_max) << base_res << " of " << u_max;
  // The rotor residual is the deflection series' truncation (δ̈ misses −r τs⁽³⁾/K, r = D/K = 0.16 ms):
  // Jm0 r τs⁽³⁾ / K ≈ 0.3 N·m at the smoothstep edges of the jerk (measured 0.31 N·m, 3.9 % of the peak).
  EXPECT_LT(rotor_res, 0.05 * u_max) << rotor_res << " of " << u_max;
}

TEST(ElasticFeedforward, ReferenceFilterDerivesJerkAndSnap) {
  // On the smooth S-curve with jerk and snap removed from the samples, the filter's jerk lags the true
  // one by ≈ 2/ωf; at 1 kHz over 20 kHz the current stays within 3 % of the exact-derivative current.
  ElasticFeedforwardConfig c = ElasticFeedforwardConfig::paper_default(model());
  c.base.enabled = false;
  ElasticFeedforwardConfig cf = c;
  cf.reference_filter_cutoff = 900.0;
  ElasticFeedforward exact(c, 5e-5), filt(cf, 5e-5);
  const ScurveTrajectory tr = smooth_move();
  double worst = 0, i_max = 0, worst_nofilter = 0;
  for (int k = 0; k * 5e-5 <= 0.45; ++k) {
    const TrajectorySample s = tr.sample(k * 5e-5);
    TrajectorySample bare = s;
    bare.jerk.setZero();
    bare.snap.setZero();
    const ElasticReference<double> a = exact.step(model(), s, 0.01), b = filt.step(model(), bare, 0.01);
    const ElasticReference<double> n = elastic_feedforward<double>(model(), c, bare.q, bare.v, bare.a, bare.jerk,
                                                                   bare.snap, BaseMotion<double>{}, 0.01);
    i_max = std::max(i_max, a.current.cwiseAbs().maxCoeff());
    worst = std::max(worst, (a.current - b.current).cwiseAbs().maxCoeff());
    worst_nofilter = std::max(worst_nofilter, (a.current - n.current).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 0.03 * i_max) << worst << " of " << i_max;
  EXPECT_GT(worst_nofilter, 3.0 * worst);  // the snap term matters and the filter recovers most of it
  EXPECT_EQ(required_reference_continuity(c), Continuity::C4);
  EXPECT_EQ(required_reference_continuity(cf), Continuity::C0);
}

ServoInput input_at(const ScurveTrajectory& tr, double t) {
  ServoInput in;
  in.setpoint = tr.sample(t);
  in.encoder_counts = {0, 0};
  return in;
}

TEST(ElasticServo, RigidIsUnchangedByTheElasticParameters) {
  ServoConfig a = ServoConfig::paper_default(model());
  a.dff_model = DffModel::Rigid;  // paper_default is Elastic; this test is about Rigid
  ServoConfig b = a;
  b.dff_elastic.joints[0].stiffness = 1.0;
  b.dff_elastic.base.enabled = false;
  b.dff_elastic.reference_filter_cutoff = 10.0;
  Servo sa(model(), a), sb(model(), b);
  sa.reset(JointVec<>(0.2, 1.4));
  sb.reset(JointVec<>(0.2, 1.4));
  const ScurveTrajectory tr = smooth_move();
  for (int k = 0; k < 400; ++k) {
    ServoInput in = input_at(tr, k * 5e-5);
    in.encoder_counts = {sa.link_to_counts(0, 0.2), sa.link_to_counts(1, 1.4)};
    const ServoOutput oa = sa.step(in), ob = sb.step(in);
    ASSERT_EQ(oa.voltage_q, ob.voltage_q);
    ASSERT_EQ(oa.current_ff, ob.current_ff);
    ASSERT_EQ(oa.position_reference, in.setpoint.q);
  }
}

TEST(ElasticServo, TracksTheMotorSideReference) {
  ServoConfig c = ServoConfig::paper_default(model());
  c.dff_model = DffModel::Elastic;
  Servo servo(model(), c);
  servo.reset(JointVec<>(0.2, 1.4));
  ElasticFeedforward ref(c.dff_elastic, servo.outer_dt());
  ref.reset();
  const ScurveTrajectory tr = smooth_move();
  double max_delta = 0.0;
  for (int k = 0; k < 2000; ++k) {
    ServoInput in = input_at(tr, k * 5e-5);
    in.encoder_counts = {servo.link_to_counts(0, 0.2), servo.link_to_counts(1, 1.4)};
    const ServoOutput o = servo.step(in);
    const ElasticReference<double> r = ref.step(model(), in.setpoint, c.dff_coulomb_width);
    ASSERT_EQ(o.position_reference, JointVec<>(in.setpoint.q + r.deflection));
    ASSERT_EQ(o.following_error, JointVec<>(o.position_reference - o.position));
    ASSERT_EQ(o.current_ff, r.current);
    max_delta = std::max(max_delta, r.deflection.cwiseAbs().maxCoeff());
    if (o.faults != 0u) break;
  }
  EXPECT_GT(max_delta, 1e-4);  // the motor leads the link by a visible deflection [rad]
}

TEST(ElasticServo, NonFiniteSnapIsAFaultOnlyForElastic) {
  const ScurveTrajectory tr = smooth_move();
  ServoInput in = input_at(tr, 0.05);
  in.setpoint.snap(1) = std::numeric_limits<double>::quiet_NaN();
  ServoConfig c = ServoConfig::paper_default(model());
  c.dff_model = DffModel::Rigid;  // first Rigid (paper_default is Elastic)
  {
    Servo s(model(), c);
    s.reset(JointVec<>::Constant(std::numeric_limits<double>::quiet_NaN()));
    EXPECT_FALSE(has_fault(s.step(in).faults, ServoFault::NonFiniteInput));
  }
  c.dff_model = DffModel::Elastic;
  Servo s(model(), c);
  s.reset(JointVec<>::Constant(std::numeric_limits<double>::quiet_NaN()));
  const ServoOutput o = s.step(in);
  EXPECT_TRUE(has_fault(o.faults, ServoFault::NonFiniteInput));
  EXPECT_TRUE(o.voltage_q.allFinite());
  EXPECT_TRUE(o.position_reference.allFinite());
}

TEST(ElasticServo, StepNeverAllocates) {
  ServoConfig c = ServoConfig::paper_default(model());
  c.dff_model = DffModel::Elastic;
  c.dff_elastic.reference_filter_cutoff = 200.0;
  Servo servo(model(), c);
  ElasticFeedforward ff(c.dff_elastic, servo.outer_dt());
  const ScurveTrajectory tr = smooth_move();
  std::vector<ServoInput> ins;
  for (int k = 0; k < 1000; ++k) ins.push_back(input_at(tr, k * 5e-5));
  servo.reset(JointVec<>(0.2, 1.4));
  ff.reset();
  double sink = 0.0;
  {
    test::AllocationGuard guard;
    for (const ServoInput& in : ins) {
      sink += servo.step(in).voltage_q(0);
      sink += ff.step(model(), in.setpoint, 0.01).current(1);
      sink += elastic_feedforward<double>(model(), c.dff_elastic, in.setpoint.q, in.setpoint.v, in.setpoint.a,
                                          in.setpoint.jerk, in.setpoint.snap, BaseMotion<double>{}, 0.01)
                  .current(0);
    }
    EXPECT_EQ(guard.count(), 0);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

TEST(ElasticServo, ConfigurationErrorsNameTheField) {
  const auto message = [](const ServoConfig& c) {
    try {
      c.validate<true>();
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  ServoConfig c = ServoConfig::paper_default(model());
  c.dff_model = DffModel::Elastic;
  EXPECT_EQ(message(c), "no error");
  ServoConfig bad = c;
  bad.dff_elastic.joints[1].stiffness = -2.0;
  EXPECT_EQ(message(bad), "ServoConfig.dff_elastic.joints[1].stiffness = -2 is invalid: must be > 0 N·m/rad");
  bad = c;
  bad.dff_elastic.base.inertia = 0.0;
  EXPECT_EQ(message(bad), "ServoConfig.dff_elastic.base.inertia = 0 is invalid: must be > 0 kg·m²");
  bad = c;
  bad.dff_elastic.reference_filter_cutoff = 5000.0;
  EXPECT_EQ(message(bad),
            "ServoConfig.dff_elastic.reference_filter_cutoff = 5000 is invalid: must be >= 0 Hz and < 0.05 x outer "
            "loop rate (1000.000000 Hz)");
  bad = c;
  bad.dff_model = static_cast<DffModel>(7);
  EXPECT_EQ(message(bad), "ServoConfig.dff_model = 7 is invalid: must be 0 (Rigid) or 1 (Elastic)");
  // Rigid does not look at the elastic parameters.
  bad = c;
  bad.dff_model = DffModel::Rigid;
  bad.dff_elastic.joints[0].stiffness = -1.0;
  EXPECT_EQ(message(bad), "no error");
}

}  // namespace
}  // namespace ddscara
