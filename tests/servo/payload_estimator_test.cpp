// The online payload estimate (servo/payload_estimator.hpp, ServoConfig::payload_estimation):
//  - the estimator against the closed-form regularized least squares, its forgetting per excitation (a payload
//    change is followed, nothing moves at rest), its clamp and its handling of non-finite samples;
//  - the model it feeds: ScaraModel::with_payload_mass equals a model built from the changed parameters, and both
//    feedforwards are affine in the payload mass (the regressor y = I_FF(1 kg) − I_FF(0) is exact);
//  - in the servo: before any data the feedforward is the model's; step() never allocates; configuration errors
//    name the field; no sample at rest or with a large following error. The closed-loop figures (the estimate on
//    the compliant plant, the link MAE) are in tests/python/test_elastic_ff.py (the simulator is a separate library).
#include <support/alloc_counter.hpp>  // the one TU of payload_estimator_tests with the counting allocator

#include <ddscara/core/elastic_feedforward.hpp>
#include <ddscara/core/feedforward.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/servo/payload_estimator.hpp>
#include <ddscara/servo/servo.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace ddscara {
namespace {

const ScaraModel& model() {
  static const ScaraModel m(paper_ddscara());
  return m;
}

TEST(PayloadEstimator, EqualsTheRegularizedLeastSquaresWithoutForgetting) {
  // memory far above the data's excitation: the estimate is the closed form (Σ y·z dt + w m0) / (Σ |y|² dt + w).
  const double m0 = 1.55, w = 0.004, dt = 5e-5;
  PayloadEstimator est(m0, w, 1e12, 20.0, 0.0, dt);  // no filter
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  double syy = 0.0, syz = 0.0;
  for (int k = 0; k < 8000; ++k) {
    const JointVec<> y(0.5 * std::sin(k * 1e-3), 1.6 * std::cos(k * 7e-4));
    const JointVec<> z = 0.8 * y + JointVec<>(0.04 * n(rng), 0.04 * n(rng));  // 0.8 kg and 40 mA of noise
    est.update(y, z);
    syy += y.squaredNorm() * dt;
    syz += y.dot(z) * dt;
  }
  const double closed_form = (syz + w * m0) / (syy + w);
  EXPECT_NEAR(est.mass(), closed_form, 1e-9 * closed_form);
  EXPECT_NEAR(est.mass(), 0.8, 0.01);  // the data outweigh the prior
  EXPECT_NEAR(est.excitation(), syy, 1e-6 * syy);
}

TEST(PayloadEstimator, HoldsAtRestAndFollowsAChangeWithinItsMemory) {
  const double dt = 5e-5, memory = 0.2, w = 0.004, m0 = 1.55;
  PayloadEstimator est(m0, w, memory, 20.0, 0.0, dt);
  EXPECT_EQ(est.mass(), m0);  // the prior before any data
  // Under steady excitation S_yy tends to `memory` (S = (1 − |y|² dt / memory) S + |y|² dt), so the prior keeps the
  // weight w / (memory + w): the estimate tends to (memory m + w m0) / (memory + w).
  const auto steady = [&](double m) { return (memory * m + w * m0) / (memory + w); };
  const JointVec<> y(0.3, 1.2);
  for (int k = 0; k < 20000; ++k) est.update(y, 0.8 * y);  // 1.53 A²·s/kg² of excitation at 0.8 kg
  EXPECT_NEAR(est.mass(), steady(0.8), 1e-3);
  EXPECT_NEAR(est.excitation(), memory, 1e-3 * memory);
  const double held = est.mass();
  for (int k = 0; k < 100000; ++k) est.update(JointVec<>::Zero(), JointVec<>(0.1, -0.2));  // at rest: y = 0
  EXPECT_EQ(est.mass(), held);
  // The payload changes to 2.3 kg: after 5 memories of excitation the old data weigh e^-5 (and the prior less).
  const double per_sample = y.squaredNorm() * dt;
  const int n = static_cast<int>(5.0 * memory / per_sample);
  for (int k = 0; k < n; ++k) est.update(y, 2.3 * y);
  EXPECT_NEAR(est.mass(), steady(2.3), 0.012);  // e^-5 of the 1.5 kg step is 0.010 kg
  EXPECT_GT(est.mass(), 2.25);
}

TEST(PayloadEstimator, ClampsAndIgnoresNonFiniteSamples) {
  PayloadEstimator est(1.0, 1e-3, 1.0, 3.0, 0.0, 1e-3);
  const JointVec<> y(1.0, 1.0);
  for (int k = 0; k < 1000; ++k) est.update(y, 10.0 * y);  // data say 10 kg
  EXPECT_EQ(est.mass(), 3.0);
  for (int k = 0; k < 4000; ++k) est.update(y, -5.0 * y);  // then a negative mass
  EXPECT_EQ(est.mass(), 0.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  est.update(JointVec<>(nan, 1.0), y);
  est.update(y, JointVec<>(1.0, std::numeric_limits<double>::infinity()));
  EXPECT_EQ(est.mass(), 0.0);
  est.reset();
  EXPECT_EQ(est.mass(), 1.0);
  EXPECT_EQ(est.excitation(), 0.0);
}

TEST(PayloadEstimator, TheRegressorFilterKeepsTheMassAndAttenuatesFastModelErrors) {
  // y: a 2 Hz part (the moves) and a 150 Hz part; the residual follows the 2 Hz part with 0.8 kg but the 150 Hz part
  // with 0.3 kg (fast dynamics the feedforward does not model). Unfiltered, the least squares mixes the two; the
  // 10 Hz filter on both sides leaves the slow relation.
  const double dt = 5e-5, w = 1e-3, m0 = 1.55;
  PayloadEstimator raw(m0, w, 1e12, 20.0, 0.0, dt), filtered(m0, w, 1e12, 20.0, 10.0, dt),
      exact(m0, w, 1e12, 20.0, 10.0, dt);
  for (int k = 0; k < 40000; ++k) {  // 2 s
    const double t = k * dt;
    const JointVec<> slow(0.4 * std::sin(12.566 * t), 1.2 * std::cos(12.566 * t));
    const JointVec<> fast(0.3 * std::sin(942.5 * t), 0.5 * std::sin(942.5 * t + 0.3));
    raw.update(slow + fast, 0.8 * slow + 0.3 * fast);
    filtered.update(slow + fast, 0.8 * slow + 0.3 * fast);
    exact.update(slow + fast, 0.8 * (slow + fast));
  }
  EXPECT_GT(std::abs(raw.mass() - 0.8), 0.05) << raw.mass();  // the fast part pulls the unfiltered estimate
  EXPECT_LT(std::abs(filtered.mass() - 0.8), 0.2 * std::abs(raw.mass() - 0.8)) << filtered.mass() << " " << raw.mass();
  // The filter is linear: a residual exactly 0.8 y gives (0.8 S + w m0) / (S + w) on the filtered excitation S.
  const double s = exact.excitation();
  EXPECT_NEAR(exact.mass(), (0.8 * s + w * m0) / (s + w), 1e-12);
}

TEST(PayloadModel, WithPayloadMassEqualsTheModelOfTheChangedParameters) {
  for (double m : {0.0, 0.4, 1.55, 2.3, 7.0}) {
    RobotParams p = paper_ddscara();
    p.payload = LumpedBody{m, p.payload.inertia * m / p.payload.mass};
    const ScaraModel built(p);
    const ScaraModel fast = model().with_payload_mass(m);
    EXPECT_NEAR(fast.a(), built.a(), 1e-15 * built.a()) << m;
    EXPECT_NEAR(fast.b(), built.b(), 1e-15 * built.b() + 1e-18) << m;
    EXPECT_NEAR(fast.c(), built.c(), 1e-15 * built.c()) << m;
    EXPECT_EQ(fast.params().payload.mass, m);
  }
  const ScaraModel same = model().with_payload_mass(-1.0);
  EXPECT_EQ(same.a(), model().a());
  // A massless payload with an inertia (valid RobotParams) keeps that inertia: the model itself at its own mass.
  RobotParams p = paper_ddscara();
  p.payload = LumpedBody{0.0, 0.01};
  const ScaraModel inertia_only(p);
  EXPECT_EQ(inertia_only.with_payload_mass(0.0).c(), inertia_only.c());
  p.payload = LumpedBody{0.5, 0.01};
  EXPECT_NEAR(inertia_only.with_payload_mass(0.5).c(), ScaraModel(p).c(), 1e-15);
}

TEST(PayloadModel, BothFeedforwardsAreAffineInThePayloadMass) {
  // I_FF(m) = I_FF(0) + m (I_FF(1) − I_FF(0)), checked at 2.3 kg against the feedforward of a model built with it,
  // on friction-free models (the servo's regressor models: the elastic model's friction acts at θ̇L + δ̇, which
  // moves with m), with the servo's Coulomb smoothing and rates down to 0.
  RobotParams p = paper_ddscara();
  for (JointParams& jp : p.joints) jp.viscous = jp.coulomb = 0.0;
  const ScaraModel free(p);
  const ScaraModel m0 = free.with_payload_mass(0.0), m1 = free.with_payload_mass(1.0);
  p.payload = LumpedBody{2.3, p.payload.inertia * 2.3 / p.payload.mass};
  const ScaraModel m23(p);
  const ElasticFeedforwardConfig ec = ElasticFeedforwardConfig::paper_default(model());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  double worst_rigid = 0.0, worst_elastic = 0.0, scale = 0.0;
  for (int k = 0; k < 50; ++k) {
    const double vs = k % 2 == 0 ? 1.0 : 1e-3;  // half the samples near zero rate, where tanh is steepest
    const JointVec<> q(u(rng), u(rng)), v(vs * u(rng), vs * u(rng)), a(5 * u(rng), 5 * u(rng)),
        j(50 * u(rng), 50 * u(rng)),
        s(500 * u(rng), 500 * u(rng));
    const JointVec<> r0 = feedforward_current<double>(m0, q, v, a, 0.01), r1 = feedforward_current<double>(m1, q, v, a, 0.01);
    const JointVec<> r = feedforward_current<double>(m23, q, v, a, 0.01);
    worst_rigid = std::max(worst_rigid, (r0 + 2.3 * (r1 - r0) - r).cwiseAbs().maxCoeff());
    BaseMotion<double> base;
    base.d = {1e-4 * u(rng), 1e-3 * u(rng), 0.1 * u(rng), u(rng), 10 * u(rng)};
    const auto e = [&](const ScaraModel& mm) { return elastic_feedforward<double>(mm, ec, q, v, a, j, s, base, 0.01); };
    const ElasticReference<double> e0 = e(m0), e1 = e(m1), e23 = e(m23);
    worst_elastic = std::max(worst_elastic, (e0.current + 2.3 * (e1.current - e0.current) - e23.current).cwiseAbs().maxCoeff());
    worst_elastic = std::max(worst_elastic, 1e3 * (e0.deflection + 2.3 * (e1.deflection - e0.deflection) - e23.deflection)
                                                       .cwiseAbs().maxCoeff());
    scale = std::max(scale, r.cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst_rigid, 1e-12 * scale) << worst_rigid;
  EXPECT_LT(worst_elastic, 1e-12 * scale) << worst_elastic;
}

// The setpoint at t, the encoders at the start of the move (or, with at_setpoint, on the setpoint).
ServoInput input_at(const ScurveTrajectory& tr, double t, const Servo& s, bool at_setpoint = false) {
  ServoInput in;
  in.setpoint = tr.sample(t);
  const JointVec<> q = at_setpoint ? in.setpoint.q : tr.sample(0.0).q;
  in.encoder_counts = {s.link_to_counts(0, q(0)), s.link_to_counts(1, q(1))};
  return in;
}

TEST(PayloadServo, BeforeAnyDataTheFeedforwardIsTheModels) {
  const ScurveTrajectory tr(JointVec<>(0.2, 1.4), JointVec<>(1.1, 0.3), 0.4, 0.2, 0.2, 0.25);
  for (DffModel dm : {DffModel::Rigid, DffModel::Elastic}) {
    ServoConfig a = ServoConfig::paper_default(model());
    a.dff_model = dm;
    a.dff_elastic.reference_filter_cutoff = 0.0;
    ServoConfig b = a;
    b.payload_estimation = true;
    b.payload_estimation_filter_cutoff = 0.0;  // the update below is checked without the regressor filter
    Servo sa(model(), a), sb(model(), b);
    const JointVec<> q0 = tr.sample(0.1).q;
    sa.reset(q0);
    sb.reset(q0);
    EXPECT_EQ(sb.payload_mass(), model().params().payload.mass);
    // The first tick (t = 0.1 s, mid-acceleration, the arm on the setpoint): the same model, the same
    // feedforward and references.
    const ServoInput in = input_at(tr, 0.1, sa, true);
    const ServoOutput oa = sa.step(in), ob = sb.step(in);
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(ob.current_ff(i), oa.current_ff(i), 1e-12 * std::abs(oa.current_ff(i))) << static_cast<int>(dm);
      EXPECT_NEAR(ob.position_reference(i), oa.position_reference(i), 1e-14) << static_cast<int>(dm);
    }
    EXPECT_NE(oa.current_ff(1), 0.0);
    // The measured current was 0 A against a reference of several A: the voltage clamp acts, and a saturated
    // tick is no data.
    EXPECT_TRUE(ob.saturated);
    EXPECT_EQ(sb.payload_mass(), model().params().payload.mass);
    // The next tick measures the current it asked for: unsaturated. Its current answers the saturated tick's
    // command, so there is still no data; its own regressor waits for the current of the tick after.
    ServoInput next = input_at(tr, 0.1 + 5e-5, sa, true);
    next.current_q = ob.current_ref;
    const ServoOutput ob2 = sb.step(next);
    EXPECT_FALSE(ob2.saturated);
    EXPECT_EQ(ob2.faults, 0u);
    EXPECT_EQ(sb.payload_mass(), model().params().payload.mass);
    ServoInput third = input_at(tr, 0.1 + 1e-4, sa, true);
    third.current_q = ob2.current_ref + JointVec<>(0.3, -0.2);
    const ServoOutput ob3 = sb.step(third);
    EXPECT_FALSE(ob3.saturated);
    EXPECT_NE(sb.payload_mass(), model().params().payload.mass);
    if (dm == DffModel::Rigid) {
      // One sample, checked against the estimator's formula on the second tick's regressor and residual computed
      // here from eq. (25) with models built from changed parameters: y = I_FF(1 kg) − I_FF(0 kg), residual = the
      // third tick's measured current − I_FF(0 kg), one outer period.
      const TrajectorySample& s = next.setpoint;
      RobotParams p0 = paper_ddscara(), p1 = paper_ddscara();
      p0.payload = LumpedBody{0.0, 0.0};
      p1.payload = LumpedBody{1.0, p1.payload.inertia / p1.payload.mass};
      const JointVec<> i0 = feedforward_current<double>(ScaraModel(p0), s.q, s.v, s.a, b.dff_coulomb_width);
      const JointVec<> y = feedforward_current<double>(ScaraModel(p1), s.q, s.v, s.a, b.dff_coulomb_width) - i0;
      const double dt = sb.outer_dt(), w = b.payload_estimation_prior_weight, m0 = model().params().payload.mass;
      const double expected = (y.dot(third.current_q - i0) * dt + w * m0) / (y.squaredNorm() * dt + w);
      EXPECT_NEAR(sb.payload_mass(), expected, 1e-9 * expected);
    }
    EXPECT_EQ(ob3.payload_mass, model().params().payload.mass);  // the mass that tick's DFF used (before the update)
    EXPECT_EQ(oa.payload_mass, model().params().payload.mass);
    // reset() keeps the estimate; reset_payload_estimate() returns to the model's.
    const double m = sb.payload_mass();
    sb.reset(q0);
    EXPECT_EQ(sb.payload_mass(), m);
    sb.reset_payload_estimate();
    EXPECT_EQ(sb.payload_mass(), model().params().payload.mass);
  }
}

// An open-loop bench for the sample gates: no position gain and no current loop (zero gains, no back-EMF
// decoupling), so nothing saturates whatever current is fed back; the encoders on the setpoint (minus `offset` on
// axis 0); the measured current what the elastic feedforward of a 0.8 kg payload asks for (its own base model
// included), one tick late like a current loop's answer.
struct GateBench {
  explicit GateBench(double offset, int divider = 1) : offset_(offset) {
    ServoConfig c = ServoConfig::paper_default(model());
    c.dff_elastic.reference_filter_cutoff = 0.0;
    c.payload_estimation = true;
    c.outer_loop_divider = divider;
    c.filters_enabled = false;
    c.back_emf_decoupling = false;
    for (AxisServoConfig& ax : c.axes) {
      ax.position_gain = 0.0;
      ax.current_gain = ax.current_integral_gain = 0.0;
      ax.following_error_limit = 0.02;  // the gate: 0.1 x 0.02 rad
    }
    servo_.emplace(model(), c);
    plant_like_.emplace(c.dff_elastic, 5e-5);
    plant_like_->reset();
    coulomb_width_ = c.dff_coulomb_width;
    servo_->reset(tr_.sample(0.0).q - JointVec<>(offset, 0.0));
  }
  //! One tick at time t (the reference rests after 0.4 s); returns the output.
  ServoOutput tick(double t, bool nan_current = false) {
    ServoInput in;
    in.setpoint = tr_.sample(std::min(t, 0.4));
    if (t > 0.4) in.setpoint.v = in.setpoint.a = in.setpoint.jerk = in.setpoint.snap = JointVec<>::Zero();
    in.encoder_counts = {servo_->link_to_counts(0, in.setpoint.q(0) - offset_), servo_->link_to_counts(1, in.setpoint.q(1))};
    in.current_q = nan_current ? JointVec<>::Constant(std::numeric_limits<double>::quiet_NaN()) : i_meas_;
    const ServoOutput o = servo_->step(in);
    i_meas_ = plant_like_->step(light_, in.setpoint, coulomb_width_).current;
    if (!o.saturated && o.faults == 0u && t <= 0.4) ++clean_moving_;
    return o;
  }
  Servo& servo() { return *servo_; }
  int clean_moving() const { return clean_moving_; }

 private:
  ScurveTrajectory tr_{JointVec<>(0.2, 1.4), JointVec<>(1.1, 0.3), 0.4, 0.2, 0.2, 0.25};
  ScaraModel light_ = model().with_payload_mass(0.8);
  std::optional<Servo> servo_;
  std::optional<ElasticFeedforward> plant_like_;
  double offset_{0.0}, coulomb_width_{0.01};
  JointVec<> i_meas_{JointVec<>::Zero()};
  int clean_moving_{0};
};

TEST(PayloadServo, NoSamplesAtRestOrWithALargeFollowingError) {
  // A move, then 0.5 s at rest while both base models still ring with different amplitudes: with the arm on the
  // setpoint the estimate moves towards 0.8 kg during the move and holds at rest; 0.005 rad off (above the
  // 0.002 rad gate) it never moves. Every moving tick is unsaturated, so only the gates decide. Outer-loop
  // dividers 1 and 4 (the current pairs with the previous outer tick's regressor).
  const double m0 = model().params().payload.mass;
  for (int divider : {1, 4}) {
    for (double offset : {0.0, 0.005}) {
      GateBench bench(offset, divider);
      double at_end = 0.0;
      for (int k = 0; k * 5e-5 < 0.9; ++k) {
        const double t = k * 5e-5;
        ASSERT_EQ(bench.tick(t).faults, 0u) << t;
        if (t <= 0.4 && t + 5e-5 > 0.4) at_end = bench.servo().payload_mass();
      }
      EXPECT_GT(bench.clean_moving(), 7900) << "saturated or faulted ticks: the gates would not be what is tested";
      if (offset == 0.0) {
        EXPECT_LT(std::abs(at_end - 0.8), 0.5 * (m0 - 0.8)) << divider << " " << at_end;  // data during the move
      } else {
        EXPECT_EQ(at_end, m0) << divider;  // none: the following error is above the gate
      }
      EXPECT_NEAR(bench.servo().payload_mass(), at_end, 1e-9) << divider << ": the estimate moved at rest";
    }
  }
}

TEST(PayloadServo, AFaultedTickOrAResetIsNoSample) {
  // Mid-move, a tick whose measured current is NaN (read as 0 A, NonFiniteInput): the estimate holds. After
  // reset() the first tick's current pairs with no regressor: the estimate holds again, then data resume.
  GateBench bench(0.0);
  int k = 0;
  for (; k * 5e-5 < 0.1; ++k) bench.tick(k * 5e-5);
  const double before = bench.servo().payload_mass();
  EXPECT_NE(before, model().params().payload.mass);
  const ServoOutput o = bench.tick(k++ * 5e-5, true);
  EXPECT_NE(o.faults, 0u);
  EXPECT_EQ(bench.servo().payload_mass(), before);
  bench.servo().reset(JointVec<>::Constant(std::numeric_limits<double>::quiet_NaN()));
  bench.tick(k++ * 5e-5);
  EXPECT_EQ(bench.servo().payload_mass(), before);
  for (int n = 0; n < 200; ++n) bench.tick(k++ * 5e-5);
  const double resumed = bench.servo().payload_mass();
  EXPECT_NE(resumed, before);  // data resume
  // A reset between two clean ticks: the sample pending from before it is dropped.
  bench.servo().reset(JointVec<>::Constant(std::numeric_limits<double>::quiet_NaN()));
  bench.tick(k++ * 5e-5);
  EXPECT_EQ(bench.servo().payload_mass(), resumed);
}

TEST(PayloadServo, StepNeverAllocates) {
  const ScurveTrajectory tr(JointVec<>(0.2, 1.4), JointVec<>(1.1, 0.3), 0.4, 0.2, 0.2, 0.25);
  for (DffModel dm : {DffModel::Rigid, DffModel::Elastic}) {
    ServoConfig c = ServoConfig::paper_default(model());
    c.dff_model = dm;
    c.payload_estimation = true;
    c.axes[0].following_error_limit = c.axes[1].following_error_limit = 10.0;  // open loop: must not trip
    Servo servo(model(), c);
    std::vector<ServoInput> ins;
    for (int k = 0; k < 2000; ++k) {
      ServoInput in = input_at(tr, k * 2e-4, servo);
      in.current_q = JointVec<>(0.5, -0.3);
      ins.push_back(in);
    }
    servo.reset(tr.sample(0.0).q);
    double sink = 0.0;
    long allocs = -1;
    {
      test::AllocationGuard guard;
      for (const ServoInput& in : ins) sink += servo.step(in).current_ff(1);
      allocs = guard.count();
    }
    EXPECT_EQ(allocs, 0) << static_cast<int>(dm);
    EXPECT_TRUE(std::isfinite(sink));
    EXPECT_NE(servo.payload_mass(), model().params().payload.mass);  // the estimator ran
    EXPECT_EQ(servo.faults(), 0u);
  }
}

TEST(PayloadServo, ConfigurationErrorsNameTheField) {
  const auto message = [](const ServoConfig& c) {
    try {
      Servo s(model(), c);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  ServoConfig c = ServoConfig::paper_default(model());
  c.payload_estimation = true;
  EXPECT_EQ(message(c), "no error");
  ServoConfig bad = c;
  bad.dff_enabled = false;
  EXPECT_EQ(message(bad), "ServoConfig.payload_estimation = 1 is invalid: must be 0 unless dff_enabled (the estimate "
                          "acts through the dynamics feedforward)");
  bad = c;
  bad.payload_estimation_prior_weight = 0.0;
  EXPECT_EQ(message(bad), "ServoConfig.payload_estimation_prior_weight = 0 is invalid: must be > 0 A²·s/kg²");
  bad = c;
  bad.payload_estimation_memory = -1.0;
  EXPECT_EQ(message(bad), "ServoConfig.payload_estimation_memory = -1 is invalid: must be > 0 A²·s/kg²");
  bad = c;
  bad.payload_estimation_max_mass = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(message(bad), "ServoConfig.payload_estimation_max_mass = nan is invalid: must be > 0 kg");
  bad = c;
  bad.payload_estimation_max_mass = 1.0;
  EXPECT_EQ(message(bad), "ServoConfig.payload_estimation_max_mass = 1 is invalid: must be >= the model's payload "
                          "mass (1.55 kg) with payload_estimation");
  bad = c;
  bad.payload_estimation_filter_cutoff = 9500.0;
  EXPECT_EQ(message(bad), "ServoConfig.payload_estimation_filter_cutoff = 9500 is invalid: must be >= 0 Hz and < 0.45 x "
                          "outer loop rate (9000.000000 Hz)");
  bad.payload_estimation = false;  // the cutoff is checked only with the estimate on
  EXPECT_EQ(message(bad), "no error");
  bad = c;
  bad.payload_estimation_max_mass = 1.0;
  // Off, the other estimator fields are still checked (they are the configuration), but not against the model.
  bad.payload_estimation = false;
  EXPECT_EQ(message(bad), "no error");
}

}  // namespace
}  // namespace ddscara
