// Copper loss of eq. (29): an analytic case, the quadrature's convergence and error estimate,
// the phase factor, and sequences.
#include <ddscara/core/copper_loss.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace ddscara {
namespace {

// ∫ s̈² dt of the normalized S-curve in closed form: four jerk phases with a = A t / Tj give
// A² Tj / 3 each, two constant-acceleration phases give A² (Ta - 2 Tj) each.
double integral_acc_squared(double tm, double alpha, double beta) {
  const double Tj = alpha * tm / 4, Ta = (1 - beta) * tm / 2, Tc = beta * tm;
  const double V = 1 / (Ta + Tc), A = V / (Ta - Tj);
  return 4 * A * A * Tj / 3 + 2 * A * A * (Ta - 2 * Tj);
}

TEST(CopperLoss, AnalyticSingleInertiaCase) {
  // Elbow held, Lc2 = 0 and no payload: M11, M12 = M22 are constant and h = 0, so
  // τ0 = (J0 + M11) θ̈0 + Fc0 sign(θ̇0) and τ1 = M21 θ̈0 exactly.
  RobotParams p = paper_ddscara();
  p.joints[1].com_distance = 0.0;
  p.payload = {};
  for (auto& j : p.joints) j.viscous = 0.0;
  const ScaraModel m(p);
  const double delta = 1.3, tm = 0.4, alpha = 0.2, beta = 0.2, th2 = 0.9;
  const ScurveTrajectory tr(JointVec<>(0.0, th2), JointVec<>(delta, th2), tm, alpha, beta);
  const CopperLoss loss = copper_loss(m, tr);
  const JointMat<> M = mass_matrix(m, JointVec<>(0.0, th2));
  const double I0 = m.rotor_inertia()(0) + M(0, 0);
  const double Sa = integral_acc_squared(tm, alpha, beta);
  const double Fc = m.coulomb()(0);
  const double ref0 = m.resistance()(0) / std::pow(m.torque_constant()(0), 2) * (I0 * I0 * delta * delta * Sa + Fc * Fc * tm);
  const double ref1 = m.resistance()(1) / std::pow(m.torque_constant()(1), 2) * M(1, 0) * M(1, 0) * delta * delta * Sa;
  EXPECT_NEAR(loss.per_axis(0), ref0, 1e-10 * ref0);
  EXPECT_NEAR(loss.per_axis(1), ref1, 1e-10 * ref1);
  EXPECT_NEAR(loss.total, ref0 + ref1, 1e-10 * (ref0 + ref1));
}

TEST(CopperLoss, ConvergesAndEstimatesItsError) {
  // The paper's Table 2 move on the DDSCARA: compare with a very fine composite midpoint rule.
  const ScaraModel m(paper_ddscara());
  const ScurveTrajectory tr(JointVec<>(-0.5229, 2.0601), JointVec<>(0.5051, 0.5422), 0.4);
  const CopperLoss loss = copper_loss(m, tr);
  const int n = 2000000;
  JointVec<> ref = JointVec<>::Zero();
  for (int k = 0; k < n; ++k) ref += detail::copper_power(m, tr, (k + 0.5) * 0.4 / n, 0.0) * (0.4 / n);
  // Midpoint error on a piecewise-smooth integrand is O(h²) ~ 1e-12 relative here.
  EXPECT_NEAR(loss.total, ref.sum(), 1e-9 * ref.sum());
  EXPECT_LT(loss.error_estimate, 1e-9 * loss.total);
  CopperLossOptions coarse;
  coarse.rtol = 1e-3;
  coarse.initial_panels_per_piece = 1;
  const CopperLoss rough = copper_loss(m, tr, coarse);
  EXPECT_LE(rough.panels_per_piece, loss.panels_per_piece);
  EXPECT_NEAR(rough.total, loss.total, std::max(10 * rough.error_estimate, 1e-12));
}

TEST(CopperLoss, PhaseFactorScalesLinearly) {
  RobotParams p = paper_ddscara();
  const ScurveTrajectory tr(JointVec<>(0.0, 0.0), JointVec<>(0.0, M_PI / 2), 0.4);
  const double base = copper_loss(ScaraModel(p), tr).total;
  p.copper_loss_phase_factor = 3.0;
  EXPECT_NEAR(copper_loss(ScaraModel(p), tr).total, 3.0 * base, 1e-12 * base);
}

TEST(CopperLoss, SequenceIsSumOfMovesPlusRests) {
  const ScaraModel m(paper_ddscara());
  const JointVec<> a(0.1, 1.0), b(0.6, 0.4);
  const ScurveTrajectory m1(a, b, 0.3), m2(b, a, 0.3);
  TrajectorySequence seq;
  seq.add_move(m1).add_rest(0.1).add_move(m2).add_rest(0.1);
  // At rest the torque is zero (sign(0) = 0: no Coulomb term at standstill).
  const double sum = copper_loss(m, m1).total + copper_loss(m, m2).total;
  EXPECT_NEAR(copper_loss(m, seq).total, sum, 1e-9 * sum);
  EXPECT_NEAR(copper_loss(m, AnyTrajectory(seq)).total, sum, 1e-9 * sum);
}

}  // namespace
}  // namespace ddscara
