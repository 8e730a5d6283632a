// The fixed-step closed-loop mode (Integrator::FixedRk4, the default through Integrator::Auto) against the
// adaptive SUNDIALS integrators kept as references (ARKODE ESDIRK and ERK at their default tolerances):
// the square task, the A -> B move and a fault scenario. Agreement: the position error differs by less
// than one encoder count, the copper loss by less than 1e-4 relative. Plus the stiffness check of Auto.
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/sim/closed_loop.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

namespace {

using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::ServoConfig;
using ddscara::sim::Integrator;
using ddscara::sim::Plant;
using ddscara::sim::PlantConfig;
using ddscara::sim::SimLog;
using ddscara::sim::SimOptions;
using ddscara::sim::SimStatus;

constexpr double kTick = 1.0 / 20000.0;

ScaraModel paper() { return ScaraModel(ddscara::paper_ddscara()); }

PlantConfig with(PlantConfig c, Integrator i) {
  c.integrator = i;
  return c;
}

//! One encoder count of `axis`, link side [rad].
double count(const ScaraModel& m, const ServoConfig& s, int axis) {
  return 2.0 * std::numbers::pi /
         (static_cast<double>(s.axes[static_cast<std::size_t>(axis)].encoder_counts_per_rev) * m.ratio()(axis));
}

struct Agreement {
  JointVec<> max_error_diff{JointVec<>::Zero()};  // max over ticks |e_fixed − e_ref| [rad]
  JointVec<> loss_rel_diff{JointVec<>::Zero()};   // |loss_fixed − loss_ref| / loss_ref [-]
};

Agreement compare(const SimLog& a, const SimLog& b) {
  EXPECT_EQ(a.t.size(), b.t.size());
  Agreement r;
  for (std::size_t k = 0; k < std::min(a.t.size(), b.t.size()); ++k)
    r.max_error_diff = r.max_error_diff.cwiseMax((a.following_error[k] - b.following_error[k]).cwiseAbs());
  r.loss_rel_diff = (a.metrics.copper_loss - b.metrics.copper_loss).cwiseAbs().cwiseQuotient(b.metrics.copper_loss);
  return r;
}

//! Runs `task` with the default plant integrator (Auto) and with the adaptive references: ARKODE ESDIRK
//! and ERK at their default tolerances, and ESDIRK at rtol 1e-10 ("fine"). Checks |Δ error| < 1 count
//! and |Δ loss| < 1e-4 relative against each. `coast`: after a fault the arm coasts uncontrolled and its
//! stopping point amplifies sub-count differences of the state at the trip: there the default ESDIRK is
//! itself 0.9 / 1.6 counts from the fine reference and FixedRk4 0.9 / 1.4 counts (NOT below one count;
//! two RK4 steps per tick would give 1e-4 counts at twice the plant cost). The bound there is 2 counts and
//! no farther from the fine reference than the default ESDIRK is; |Δ loss| < 1e-4 still holds.
void expect_agreement(const char* name, const ddscara::AnyTrajectory& task, const SimOptions& opt,
                      bool coast = false) {
  const ScaraModel m = paper();
  const ServoConfig servo = ServoConfig::paper_default(m);
  const PlantConfig plant = PlantConfig::paper_default(m);
  ASSERT_EQ(plant.integrator, Integrator::Auto);  // the default
  const SimLog fixed = ddscara::sim::simulate(m, task, servo, plant, opt);
  ASSERT_EQ(fixed.status, SimStatus::Ok);
  EXPECT_EQ(fixed.plant_stats.steps, fixed.plant_stats.ticks);  // Auto chose FixedRk4: one step per tick
  EXPECT_EQ(fixed.plant_stats.rhs_evals, 4 * fixed.plant_stats.steps);
  PlantConfig fine = with(plant, Integrator::ArkodeDirk);
  fine.rtol = 1e-10;
  fine.atol_position = 1e-13;
  fine.atol_velocity = 1e-10;
  fine.atol_current = 1e-10;
  const SimLog r_fine = ddscara::sim::simulate(m, task, servo, fine, opt);
  ASSERT_EQ(r_fine.status, SimStatus::Ok);
  const char* names[] = {"ARKODE ESDIRK", "ARKODE ERK", "ESDIRK rtol 1e-10"};
  int n = 0;
  for (const PlantConfig& ref_cfg : {with(plant, Integrator::ArkodeDirk), with(plant, Integrator::ArkodeErk), fine}) {
    const char* ref_name = names[n++];
    const SimLog r = ref_cfg.rtol == fine.rtol ? r_fine : ddscara::sim::simulate(m, task, servo, ref_cfg, opt);
    ASSERT_EQ(r.status, SimStatus::Ok);
    const Agreement a = compare(fixed, r), own = compare(r, r_fine);
    std::printf("[ fixed step ] %s vs %s: max |delta error| %.3g / %.3g counts (the reference vs the fine one: %.3g / "
                "%.3g), copper loss rel. diff %.2e / %.2e; real-time factor %.0f vs %.1f\n",
                name, ref_name, a.max_error_diff(0) / count(m, servo, 0), a.max_error_diff(1) / count(m, servo, 1),
                own.max_error_diff(0) / count(m, servo, 0), own.max_error_diff(1) / count(m, servo, 1),
                a.loss_rel_diff(0), a.loss_rel_diff(1), fixed.metrics.real_time_factor, r.metrics.real_time_factor);
    for (int i = 0; i < 2; ++i) {
      EXPECT_LT(a.max_error_diff(i), (coast ? 2.0 : 1.0) * count(m, servo, i)) << name << " vs " << ref_name << " axis " << i;
      EXPECT_LT(a.loss_rel_diff(i), 1e-4) << name << " vs " << ref_name << " axis " << i;
    }
    EXPECT_EQ(fixed.final_faults, r.final_faults) << name;
    if (coast && ref_cfg.rtol == fine.rtol) {
      const Agreement dirk = compare(ddscara::sim::simulate(m, task, servo, with(plant, Integrator::ArkodeDirk), opt), r_fine);
      for (int i = 0; i < 2; ++i) EXPECT_LE(a.max_error_diff(i), dirk.max_error_diff(i)) << name << " axis " << i;
    }
    if (coast) {
      EXPECT_NE(fixed.final_faults, 0u);
      EXPECT_NEAR(fixed.first_fault_time, r.first_fault_time, 0.5 * kTick) << name;
    }
  }
}

TEST(FixedStep, AgreesWithAdaptiveOnSquareTask) {
  const ScaraModel m = paper();
  expect_agreement("square task tm 0.3 s", ddscara::sim::square_task(m, 0.3), SimOptions{});
}

TEST(FixedStep, AgreesWithAdaptiveOnMoveAB) {
  // The A -> B move of Table 2 / the README: (0.18, 0.10) -> (0.275, 0.27) m in 0.4 s.
  const ScaraModel m = paper();
  const JointVec<> qa = ddscara::inverse_kinematics(m, ddscara::PlanarVec<>(0.18, 0.10), +1).q;
  const JointVec<> qb = ddscara::inverse_kinematics(m, ddscara::PlanarVec<>(0.275, 0.27), +1).q;
  expect_agreement("A->B tm 0.4 s", ddscara::ScurveTrajectory(qa, qb, 0.4), SimOptions{});
}

TEST(FixedStep, AgreesWithAdaptiveUnderEncoderFaultMidMove) {
  // The A -> B move of the square task in 0.3 s; the elbow encoder reports an error at 0.15 s (at speed):
  // the servo latches EncoderFault, the gates switch off (open-circuit windings) and the arm coasts out
  // against friction over the remaining 0.35 s.
  const ScaraModel m = paper();
  const auto q = ddscara::sim::square_task_joint_targets(m);
  SimOptions opt;
  opt.settle_time = 0.2;
  opt.faults.encoder_dropout_time = 0.15;
  opt.faults.encoder_dropout_axis = 1;
  opt.faults.encoder_dropout_mode = ddscara::sim::EncoderDropout::Flagged;
  expect_agreement("encoder fault at 0.15 s", ddscara::ScurveTrajectory(q[0], q[1], 0.3), opt, true);
}

TEST(FixedStep, AgreesWithAdaptiveUnderExternalTorqueStepMidMove) {
  // A fault the servo rides through: a 5 / 2 N·m torque step on the links at 0.15 s of the same move (a
  // collision or a dropped payload), the loops stay closed. Here the one-count bound holds.
  const ScaraModel m = paper();
  const auto q = ddscara::sim::square_task_joint_targets(m);
  SimOptions opt;
  opt.settle_time = 0.2;
  opt.faults.external_torque_time = 0.15;
  opt.faults.external_torque = JointVec<>(5.0, 2.0);
  expect_agreement("external torque step at 0.15 s", ddscara::ScurveTrajectory(q[0], q[1], 0.3), opt);
}

TEST(FixedStep, AutoFallsBackToImplicitForAStifferPlant) {
  const ScaraModel m = paper();
  const PlantConfig nominal = PlantConfig::paper_default(m);
  const Plant p(m, nominal);
  std::printf("[ stiffness ] paper plant: spectral radius %.3g 1/s, h rho = %.3f at the 50 us tick\n",
              p.spectral_radius(), p.spectral_radius() * kTick);
  EXPECT_EQ(p.integrator_for(kTick), Integrator::FixedRk4);
  EXPECT_LT(p.spectral_radius() * kTick, ddscara::sim::kFixedStepStiffnessLimit);
  // The same plant at a 10x coarser tick, or with 100x stiffer friction smoothing (w = 1e-4 rad/s: slope
  // Fc / w on a small rotor inertia), is stiff: Auto takes the implicit integrator.
  EXPECT_EQ(p.integrator_for(10 * kTick), Integrator::ArkodeDirk);
  PlantConfig stiff = nominal;
  stiff.coulomb_width = 1e-4;
  const Plant ps(m, stiff);
  std::printf("[ stiffness ] coulomb_width 1e-4 rad/s: spectral radius %.3g 1/s, h rho = %.1f\n", ps.spectral_radius(),
              ps.spectral_radius() * kTick);
  EXPECT_GT(ps.spectral_radius() * kTick, ddscara::sim::kFixedStepStiffnessLimit);
  EXPECT_EQ(ps.integrator_for(kTick), Integrator::ArkodeDirk);
  // Substeps bring it back under the limit.
  PlantConfig sub = stiff;
  sub.fixed_substeps = static_cast<int>(std::ceil(ps.spectral_radius() * kTick / ddscara::sim::kFixedStepStiffnessLimit));
  EXPECT_EQ(Plant(m, sub).integrator_for(kTick), Integrator::FixedRk4);

  // Stiffer joints (K_S x 1e4: hub modes near 7 / 27 kHz) are a linear stiffness the tick cannot resolve.
  // In closed loop Auto takes ArkodeDirk (an identical run), while forcing FixedRk4 is what the check
  // prevents: outside RK4's stability region the run diverges (fails or lands far off). (The friction
  // case above does not diverge when forced: the tanh saturates, so its stiffness only acts in the
  // ±w band; the check is conservative there.)
  stiff = nominal;
  for (auto& j : stiff.joints) j.stiffness *= 1e4;
  const Plant pk(m, stiff);
  std::printf("[ stiffness ] joints K_S x 1e4: spectral radius %.3g 1/s, h rho = %.1f\n", pk.spectral_radius(),
              pk.spectral_radius() * kTick);
  EXPECT_EQ(pk.integrator_for(kTick), Integrator::ArkodeDirk);
  const ServoConfig servo = ServoConfig::paper_default(m);
  const ddscara::ScurveTrajectory tr(JointVec<>(0.2, 0.8), JointVec<>(0.25, 0.85), 0.1);
  SimOptions opt;
  opt.settle_time = 0.05;
  const SimLog a = ddscara::sim::simulate(m, tr, servo, stiff, opt);
  const SimLog d = ddscara::sim::simulate(m, tr, servo, with(stiff, Integrator::ArkodeDirk), opt);
  const SimLog f = ddscara::sim::simulate(m, tr, servo, with(stiff, Integrator::FixedRk4), opt);
  ASSERT_EQ(a.status, SimStatus::Ok);
  ASSERT_EQ(a.t.size(), d.t.size());
  for (std::size_t k = 0; k < a.t.size(); ++k) ASSERT_EQ(a.following_error[k], d.following_error[k]) << k;
  double worst = 0.0;
  for (std::size_t k = 0; k < std::min(f.t.size(), d.t.size()); ++k)
    worst = std::max(worst, (f.following_error[k] - d.following_error[k]).cwiseAbs().maxCoeff());
  std::printf("[ stiffness ] forced FixedRk4 on the stiff-joint plant: status %s, max |delta error| %.3g rad\n",
              ddscara::sim::to_string(f.status), worst);
  EXPECT_TRUE(f.status != SimStatus::Ok || worst > count(m, servo, 0));
}

TEST(FixedStep, MatchesTheSameMethodThroughSundials) {
  // FixedRk4 (plain Eigen) and ArkodeRk4Fixed (ARKODE ERK with the classical RK4 table at a fixed step,
  // continued across ticks) integrate the same method: they agree to rounding.
  const ScaraModel m = paper();
  const PlantConfig c = PlantConfig::paper_default(m);
  for (int sub : {1, 3}) {
    PlantConfig a_cfg = with(c, Integrator::FixedRk4), b_cfg = with(c, Integrator::ArkodeRk4Fixed);
    a_cfg.fixed_substeps = b_cfg.fixed_substeps = sub;
    Plant a(m, a_cfg), b(m, b_cfg);
    a.reset(JointVec<>(0.1, 0.82));
    b.reset(JointVec<>(0.1, 0.82));
    double worst = 0.0;
    for (int k = 0; k < 2000; ++k) {
      const double t = k * kTick;
      const JointVec<> v(20.0 * std::sin(2 * std::numbers::pi * 7 * t) + 8.0 * std::sin(2 * std::numbers::pi * 75 * t),
                         10.0 * std::cos(2 * std::numbers::pi * 5 * t) + 4.0 * std::sin(2 * std::numbers::pi * 270 * t));
      ASSERT_EQ(a.advance(v, kTick), SimStatus::Ok);
      ASSERT_EQ(b.advance(v, kTick), SimStatus::Ok);
      worst = std::max(worst, (a.state() - b.state()).cwiseAbs().maxCoeff());
    }
    std::printf("[ fixed step ] FixedRk4 vs ARKODE fixed-step RK4, %d substep(s): max |delta x| %.3g; ARKODE steps/tick %.3f\n",
                sub, worst, static_cast<double>(b.stats().steps) / static_cast<double>(b.stats().ticks));
    EXPECT_LT(worst, 1e-9);
    EXPECT_EQ(a.stats().steps, 2000L * sub);
  }
}

TEST(ClosedLoopFilterUpdate, IncrementalStaysWithinToleranceOfEveryTickOnSquareTask) {
  // The square task (tm = 0.3 s) on the compliant plant with the servo's default bounded filter update and
  // with the per-tick reference (FilterUpdate::EveryTick), paper_default's banks. In closed loop the
  // encoder quantization turns any difference into whole-count flips of the measured position, and one
  // count of velocity (one count per tick) is Kvp · count / dt ≈ 0.7 A of current command; so the stated
  // tolerance is: following errors within 1 count, current references within one count's worth of
  // velocity-loop current, copper loss within 1e-5 relative. (The derived "full" banks of the servo tests
  // are not tuned for this plant and saturate the current here, so they are compared open loop only:
  // Servo.IncrementalFilterUpdateStaysWithinToleranceOfEveryTickUpdate.)
  const ScaraModel m = paper();
  const auto task = ddscara::sim::square_task(m, 0.3);
  const PlantConfig plant = PlantConfig::paper_default(m);
  {
    const ServoConfig inc = ServoConfig::paper_default(m);
    ServoConfig ref = inc;
    ASSERT_EQ(inc.filter_update, ddscara::FilterUpdate::Incremental);  // the default
    ref.filter_update = ddscara::FilterUpdate::EveryTick;
    const SimLog a = ddscara::sim::simulate(m, task, inc, plant);
    const SimLog b = ddscara::sim::simulate(m, task, ref, plant);
    ASSERT_EQ(a.status, SimStatus::Ok);
    ASSERT_EQ(b.status, SimStatus::Ok);
    ASSERT_EQ(a.t.size(), b.t.size());
    double de = 0.0, di = 0.0, peak = 0.0;
    for (std::size_t k = 0; k < a.t.size(); ++k) {
      de = std::max(de, (a.following_error[k] - b.following_error[k]).cwiseAbs().maxCoeff());
      di = std::max(di, (a.current_ref[k] - b.current_ref[k]).cwiseAbs().maxCoeff());
      peak = std::max(peak, b.current_ref[k].cwiseAbs().maxCoeff());
    }
    const double dl = ((a.metrics.copper_loss - b.metrics.copper_loss).cwiseAbs().cwiseQuotient(b.metrics.copper_loss)).maxCoeff();
    const double one_count_current = inc.axes[0].velocity_gain * count(m, inc, 0) * inc.current_loop_rate;
    std::printf("[ filter update ] square task, paper_default banks: incremental vs every tick: max |delta error| %.3g "
                "counts, max |delta current_ref| %.3g A (one velocity count: %.2f A; peak %.1f A), copper loss %.2g "
                "relative\n",
                de / count(m, inc, 0), di, one_count_current, peak, dl);
    EXPECT_LT(de, count(m, inc, 0));
    EXPECT_LT(di, one_count_current);
    EXPECT_LT(dl, 1e-5);
  }
}

}  // namespace
