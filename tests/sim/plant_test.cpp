// Tests of the plant model and its CVODE integration (include/ddscara/sim/plant.hpp).
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/sim/plant.hpp>

#include <support/random_states.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace {

using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::sim::Plant;
using ddscara::sim::PlantConfig;
using ddscara::sim::PlantIndex;
using ddscara::sim::PlantState;
using ddscara::sim::SimStatus;

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kTick = 1.0 / 20000.0;

ScaraModel paper() { return ScaraModel(ddscara::paper_ddscara()); }

//! A deterministic, rich voltage excitation [V] at time t.
JointVec<> excitation(double t) {
  return JointVec<>(20.0 * std::sin(2.0 * std::numbers::pi * 7.0 * t) + 8.0 * std::sin(2.0 * std::numbers::pi * 75.0 * t),
                    10.0 * std::cos(2.0 * std::numbers::pi * 5.0 * t) + 4.0 * std::sin(2.0 * std::numbers::pi * 270.0 * t));
}

//! Classical RK4 over one tick with `sub` substeps, voltage held (an independent integrator).
PlantState rk4_tick(const Plant& p, PlantState x, const JointVec<>& v, double dt, int sub) {
  const double h = dt / sub;
  for (int s = 0; s < sub; ++s) {
    const PlantState k1 = p.derivative(x, v);
    const PlantState k2 = p.derivative(x + 0.5 * h * k1, v);
    const PlantState k3 = p.derivative(x + 0.5 * h * k2, v);
    const PlantState k4 = p.derivative(x + h * k3, v);
    x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return x;
}

TEST(Plant, PaperDefaultModesMatchFig13) {
  const ScaraModel m = paper();
  Plant plant(m, PlantConfig::paper_default(m));
  const auto lin = plant.linearize(JointVec<>(0.3, 47.0 * kDeg));
  ASSERT_EQ(lin.mode_frequencies.size(), 3);
  // Fig. 13 (θ2 = 47°): 20 Hz, 73.7 Hz and 271.7 Hz dominate.
  EXPECT_NEAR(lin.mode_frequencies(0), 20.0, 0.5);
  EXPECT_NEAR(lin.mode_frequencies(1), 73.7, 1.0);
  EXPECT_NEAR(lin.mode_frequencies(2), 271.7, 2.0);
  // The modes move with posture (M(θ2) enters the eigenproblem); θ1 does not matter.
  const auto lin0 = plant.linearize(JointVec<>(0.3, 0.0));
  const auto lin150 = plant.linearize(JointVec<>(-1.0, 150.0 * kDeg));
  EXPECT_GT(std::abs(lin0.mode_frequencies(2) - lin150.mode_frequencies(2)), 1.0);
  const auto lin_other_q1 = plant.linearize(JointVec<>(-2.0, 47.0 * kDeg));
  EXPECT_NEAR((lin_other_q1.mode_frequencies - lin.mode_frequencies).norm(), 0.0, 1e-9);
}

TEST(Plant, RigidPlantMatchesCoreForwardDynamics) {
  const ScaraModel m = paper();
  PlantConfig cfg = PlantConfig::rigid();
  Plant plant(m, cfg);
  ddscara::test::Randomizer rnd;
  for (int k = 0; k < ddscara::test::sample_count(100); ++k) {
    PlantState x = PlantState::Zero();
    const JointVec<> q = rnd.joint(-2.0, 2.0), v = rnd.joint(-3.0, 3.0), i = rnd.joint(-10.0, 10.0);
    x(PlantIndex::kLink0) = x(PlantIndex::kRotor0) = q(0);
    x(PlantIndex::kLink1) = x(PlantIndex::kRotor1) = q(1);
    x(PlantIndex::kVel + PlantIndex::kLink0) = x(PlantIndex::kVel + PlantIndex::kRotor0) = v(0);
    x(PlantIndex::kVel + PlantIndex::kLink1) = x(PlantIndex::kVel + PlantIndex::kRotor1) = v(1);
    x(PlantIndex::kCurrent) = i(0);
    x(PlantIndex::kCurrent + 1) = i(1);
    const JointVec<> volt = rnd.joint(-100.0, 100.0);
    const PlantState dx = plant.derivative(x, volt);
    // Independent path: the core's forward dynamics (eqs. 21-22 solved for the acceleration).
    const JointVec<> tau = i.cwiseProduct(m.torque_constant());
    const JointVec<> acc = ddscara::forward_dynamics<double>(m, q, v, tau, cfg.coulomb_width);
    EXPECT_NEAR(dx(PlantIndex::kVel + PlantIndex::kLink0), acc(0), 1e-9 * (1.0 + std::abs(acc(0))));
    EXPECT_NEAR(dx(PlantIndex::kVel + PlantIndex::kLink1), acc(1), 1e-9 * (1.0 + std::abs(acc(1))));
    // Electrics: L di/dt = v - R i - Kt N ω.
    for (int j = 0; j < 2; ++j) {
      const auto& jp = m.params().joints[static_cast<std::size_t>(j)];
      EXPECT_NEAR(dx(PlantIndex::kCurrent + j), (volt(j) - jp.resistance * i(j) - jp.torque_constant * v(j)) / jp.inductance,
                  1e-9);
    }
  }
}

TEST(Plant, JacobianMatchesFiniteDifferences) {
  const ScaraModel m = paper();
  Plant plant(m, PlantConfig::paper_default(m));
  ddscara::test::Randomizer rnd;
  for (int k = 0; k < 20; ++k) {
    PlantState x;
    for (int i = 0; i < ddscara::sim::kPlantStates; ++i) x(i) = rnd.uniform(-1.0, 1.0);
    const JointVec<> v = rnd.joint(-50.0, 50.0);
    const auto J = plant.jacobian(x, v);
    for (int c = 0; c < ddscara::sim::kPlantStates; ++c) {
      const double h = 1e-7;
      PlantState xp = x, xm = x;
      xp(c) += h;
      xm(c) -= h;
      const PlantState fd = (plant.derivative(xp, v) - plant.derivative(xm, v)) / (2.0 * h);
      for (int r = 0; r < ddscara::sim::kPlantStates; ++r)
        EXPECT_NEAR(J(r, c), fd(r), 1e-4 * (1.0 + std::abs(fd(r)))) << "J(" << r << "," << c << ")";
    }
  }
}

TEST(Plant, EnergyBalanceUnderZeroOrderHold) {
  // dE/dt = v·i - dissipation: integrated over 0.1 s of excitation the balance closes.
  const ScaraModel m = paper();
  PlantConfig cfg = PlantConfig::paper_default(m);
  cfg.rtol = 1e-10;
  cfg.atol_position = 1e-12;
  cfg.atol_velocity = 1e-10;
  cfg.atol_current = 1e-10;
  Plant plant(m, cfg);
  plant.reset(JointVec<>(0.2, 0.8));
  const double E0 = plant.energy(plant.state());
  double in = 0.0, lost = 0.0;
  const double dt = kTick / 4.0;
  for (int k = 0; k < static_cast<int>(0.1 / dt); ++k) {
    const JointVec<> v = excitation(k * dt);
    const PlantState x0 = plant.state();
    ASSERT_EQ(plant.advance(v, dt), SimStatus::Ok);
    const PlantState x1 = plant.state();
    // Trapezoid rule over the tick (v constant over it).
    const JointVec<> i0(x0(PlantIndex::kCurrent), x0(PlantIndex::kCurrent + 1));
    const JointVec<> i1(x1(PlantIndex::kCurrent), x1(PlantIndex::kCurrent + 1));
    in += 0.5 * dt * (v.dot(i0) + v.dot(i1));
    lost += 0.5 * dt * (plant.dissipation(x0) + plant.dissipation(x1));
  }
  const double dE = plant.energy(plant.state()) - E0;
  ASSERT_GT(in, 1.0);  // the test moved real energy through the plant [J]
  EXPECT_NEAR(dE, in - lost, 2e-4 * in);
}

TEST(Plant, AccuracyAgainstFineReference) {
  // ARKODE ESDIRK at the default tolerances against (a) the same integrator at rtol 1e-10 and (b) RK4
  // with 40 substeps per tick; (c) the default FixedRk4 (one step per tick) against both.
  const ScaraModel m = paper();
  PlantConfig cfg = PlantConfig::paper_default(m);
  cfg.integrator = ddscara::sim::Integrator::ArkodeDirk;
  PlantConfig rk4_cfg = cfg;
  rk4_cfg.integrator = ddscara::sim::Integrator::FixedRk4;
  Plant f(m, rk4_cfg);
  f.reset(JointVec<>(0.1, 0.82));
  double err_fixed = 0.0;
  PlantConfig fine = cfg;
  fine.rtol = 1e-10;
  fine.atol_position = 1e-12;
  fine.atol_velocity = 1e-10;
  fine.atol_current = 1e-10;
  Plant a(m, cfg), b(m, fine), r(m, cfg);
  const JointVec<> q0(0.1, 0.82);
  a.reset(q0);
  b.reset(q0);
  PlantState xr = a.state();
  double err_fine = 0.0, err_rk4 = 0.0, ref_rk4_vs_fine = 0.0;
  for (int k = 0; k < 2000; ++k) {  // 0.1 s at 20 kHz
    const JointVec<> v = excitation(k * kTick);
    ASSERT_EQ(a.advance(v, kTick), SimStatus::Ok);
    ASSERT_EQ(b.advance(v, kTick), SimStatus::Ok);
    xr = rk4_tick(r, xr, v, kTick, 40);
    err_fine = std::max(err_fine, (a.motor_position() - b.motor_position()).cwiseAbs().maxCoeff());
    const JointVec<> qr(xr(PlantIndex::kRotor0) - xr(PlantIndex::kBase), xr(PlantIndex::kRotor1));
    err_rk4 = std::max(err_rk4, (a.motor_position() - qr).cwiseAbs().maxCoeff());
    ref_rk4_vs_fine = std::max(ref_rk4_vs_fine, (b.motor_position() - qr).cwiseAbs().maxCoeff());
    ASSERT_EQ(f.advance(v, kTick), SimStatus::Ok);
    err_fixed = std::max(err_fixed, std::max((f.motor_position() - qr).cwiseAbs().maxCoeff(),
                                             (f.motor_position() - b.motor_position()).cwiseAbs().maxCoeff()));
  }
  const double travel = (a.motor_position() - q0).cwiseAbs().maxCoeff();
  ASSERT_GT(travel, 0.01);  // the arm really moved [rad]
  // The two references agree with each other far below the tolerance under test ...
  EXPECT_LT(ref_rk4_vs_fine, 5e-8);
  // ... and the default integration is within 1 µrad (≈ 0.2 arcsec) of them.
  EXPECT_LT(err_fine, 1e-6);
  EXPECT_LT(err_rk4, 1e-6);
  // FixedRk4 (one step per tick, the default through Auto) drifts further in open loop: 4.7e-6 rad over
  // these 0.1 s, mostly where a rotor speed crosses the tanh friction band (its slope Fc / w sets the
  // plant's spectral radius, h rho = 0.26; RK4's decay factor there is off by 1e-5 per step). In closed
  // loop the servo corrects it (tests/sim/fixed_step_test.cpp: below one encoder count).
  EXPECT_LT(err_fixed, 1e-5);
  std::printf("[ accuracy ] max |q_motor - ref| = %.3g rad (ARKODE rtol 1e-10), %.3g rad (RK4); refs agree to %.3g rad; "
              "FixedRk4 one step per tick: %.3g rad\n",
              err_fine, err_rk4, ref_rk4_vs_fine, err_fixed);
}

TEST(Plant, ReinitEveryTickAgreesWithContinuation) {
  const ScaraModel m = paper();
  PlantConfig c1 = PlantConfig::paper_default(m);
  c1.integrator = ddscara::sim::Integrator::ArkodeDirk;  // re-initialization is a SUNDIALS matter
  PlantConfig c2 = c1;
  c2.reinit_every_tick = true;
  Plant a(m, c1), b(m, c2);
  a.reset(JointVec<>(0.0, 1.0));
  b.reset(JointVec<>(0.0, 1.0));
  for (int k = 0; k < 1000; ++k) {
    const JointVec<> v = excitation(k * kTick);
    ASSERT_EQ(a.advance(v, kTick), SimStatus::Ok);
    ASSERT_EQ(b.advance(v, kTick), SimStatus::Ok);
  }
  EXPECT_LT((a.motor_position() - b.motor_position()).cwiseAbs().maxCoeff(), 2e-6);
  EXPECT_LT((a.current() - b.current()).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Plant, StiffCompliantJointsApproachRigidPlant) {
  const ScaraModel m = paper();
  PlantConfig stiff = PlantConfig::paper_default(m);
  stiff.base.enabled = false;
  for (auto& j : stiff.joints) {
    j.stiffness = 1e7;
    j.damping = 2.0 * 0.5 * std::sqrt(1e7 * 0.004);  // well damped hub
  }
  PlantConfig rigid = PlantConfig::rigid();
  Plant a(m, stiff), b(m, rigid);
  a.reset(JointVec<>(0.0, 0.5));
  b.reset(JointVec<>(0.0, 0.5));
  for (int k = 0; k < 2000; ++k) {
    const JointVec<> v = excitation(k * kTick);
    ASSERT_EQ(a.advance(v, kTick), SimStatus::Ok);
    ASSERT_EQ(b.advance(v, kTick), SimStatus::Ok);
  }
  const double travel = (b.link_position() - JointVec<>(0.0, 0.5)).cwiseAbs().maxCoeff();
  ASSERT_GT(travel, 0.01);
  EXPECT_LT((a.link_position() - b.link_position()).cwiseAbs().maxCoeff(), 1e-3 * travel);
}

TEST(Plant, EncoderQuantizationAndCurrentSensor) {
  const ScaraModel m = paper();
  PlantConfig cfg = PlantConfig::rigid();
  cfg.encoder_counts_per_rev = {{1000, 4096}};
  cfg.current_offset = JointVec<>(0.25, -0.5);
  Plant plant(m, cfg);
  plant.reset(JointVec<>(0.01, -0.7));
  const auto meas = plant.measure();
  EXPECT_EQ(meas.encoder_counts[0], static_cast<std::int64_t>(std::floor(0.01 / (2 * std::numbers::pi) * 1000)));
  EXPECT_EQ(meas.encoder_counts[1], static_cast<std::int64_t>(std::floor(-0.7 / (2 * std::numbers::pi) * 4096)));
  EXPECT_DOUBLE_EQ(meas.current(0), 0.25);
  EXPECT_DOUBLE_EQ(meas.current(1), -0.5);

  cfg.current_noise_std = 0.1;
  cfg.current_offset.setZero();
  Plant n1(m, cfg), n2(m, cfg);
  double s = 0.0, s2 = 0.0;
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    const auto a = n1.measure(), b = n2.measure();
    EXPECT_EQ(a.current(0), b.current(0));  // seeded: reproducible
    s += a.current(0);
    s2 += a.current(0) * a.current(0);
  }
  EXPECT_NEAR(s / n, 0.0, 0.005);
  EXPECT_NEAR(std::sqrt(s2 / n), 0.1, 0.005);
}

TEST(Plant, PayloadMismatchScalesThePlantModel) {
  const ScaraModel m = paper();
  PlantConfig cfg = PlantConfig::paper_default(m);
  cfg.payload_mass_scale = 1.5;
  Plant plant(m, cfg);
  EXPECT_NEAR(plant.model().params().payload.mass, 1.5 * m.params().payload.mass, 1e-12);
  EXPECT_GT(plant.model().c(), m.c());
  // Heavier payload lowers the elbow mode.
  Plant nominal(m, PlantConfig::paper_default(m));
  EXPECT_LT(plant.linearize(JointVec<>(0, 0.82)).mode_frequencies(1),
            nominal.linearize(JointVec<>(0, 0.82)).mode_frequencies(1) + 1e-9);
}

TEST(Plant, RejectsBadConfigurationAndInputs) {
  const ScaraModel m = paper();
  PlantConfig cfg = PlantConfig::paper_default(m);
  cfg.joints[1].stiffness = -1.0;
  EXPECT_THROW(Plant(m, cfg), ddscara::ConfigError);
  cfg = PlantConfig::paper_default(m);
  cfg.coulomb_width = 0.0;
  EXPECT_THROW(Plant(m, cfg), ddscara::ConfigError);
  cfg = PlantConfig::paper_default(m);
  cfg.base.inertia = 0.0;
  try {
    Plant p(m, cfg);
    ADD_FAILURE() << "expected ConfigError";
  } catch (const ddscara::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("base.inertia"), std::string::npos) << e.what();
  }
  Plant plant(m, PlantConfig::paper_default(m));
  plant.reset(JointVec<>(0.0, 0.5));
  const PlantState before = plant.state();
  EXPECT_EQ(plant.advance(JointVec<>(std::nan(""), 0.0), kTick), SimStatus::NonFiniteInput);
  EXPECT_EQ(plant.state(), before);
  EXPECT_STREQ(ddscara::sim::to_string(SimStatus::NonFiniteInput), "NonFiniteInput");
}

}  // namespace
