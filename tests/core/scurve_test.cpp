// S-curve of Fig. 8 / Table 5: the definition (phase durations), boundary conditions, continuity,
// jerk bound, derivative consistency, symmetry and invalid input.
#include <ddscara/core/scurve.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace ddscara {
namespace {

TEST(Scurve, RejectsInvalidParameters) {
  EXPECT_THROW(ScurveProfile(0.0, 0.2, 0.2), ConfigError);
  EXPECT_THROW(ScurveProfile(-1.0, 0.2, 0.2), ConfigError);
  EXPECT_THROW(ScurveProfile(std::nan(""), 0.2, 0.2), ConfigError);
  EXPECT_THROW(ScurveProfile(0.4, -0.1, 0.2), ConfigError);
  EXPECT_THROW(ScurveProfile(0.4, 0.9, 0.2), ConfigError);  // α > 1 - β
  EXPECT_THROW(ScurveProfile(0.4, 0.2, 1.0), ConfigError);
  EXPECT_THROW(ScurveTrajectory(JointVec<>(0, std::nan("")), JointVec<>(1, 1), 0.4), ConfigError);
  try {
    ScurveProfile(0.4, 0.9, 0.2);
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("alpha = 0.9"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(ScurveProfile(0.4, 0.8, 0.2));  // α = 1 - β: no constant-acceleration phase
  EXPECT_NO_THROW(ScurveProfile(0.4, 0.0, 0.0));  // trapezoid without cruise
}

TEST(Scurve, BoundaryConditions) {
  const ScurveProfile p(0.4, 0.2, 0.2);
  EXPECT_EQ(p.at(0.0).s, 0.0);
  EXPECT_NEAR(p.at(0.4 - 1e-12).s, 1.0, 1e-10);
  EXPECT_NEAR(p.at(0.4 - 1e-12).v, 0.0, 1e-8);
  EXPECT_NEAR(p.at(0.4 - 1e-12).a, 0.0, 1e-6);
  EXPECT_EQ(p.at(0.5).s, 1.0);
  EXPECT_EQ(p.at(-0.1).v, 0.0);
}

TEST(Scurve, PhaseDurationsFollowTheDefinition) {
  // Time with |jerk| > 0 is α tm; time at v = peak (cruise) is β tm; constant acceleration lasts
  // (1 - β) tm / 2 - α tm / 2 in each of the two periods.
  for (double alpha : {0.1, 0.2, 0.5}) {
    for (double beta : {0.0, 0.2, 0.4}) {
      if (alpha > 1 - beta) continue;
      const double tm = 0.4;
      const ScurveProfile p(tm, alpha, beta);
      const int n = 400000;
      double t_jerk = 0, t_cruise = 0, t_const_acc = 0;
      for (int k = 0; k < n; ++k) {
        const ScurveState x = p.at((k + 0.5) * tm / n);
        if (std::abs(x.j) > 0) t_jerk += tm / n;
        else if (std::abs(x.a) > 1e-9) t_const_acc += tm / n;
        else t_cruise += tm / n;
      }
      EXPECT_NEAR(t_jerk, alpha * tm, 2e-6);
      EXPECT_NEAR(t_cruise, beta * tm, 2e-6);
      EXPECT_NEAR(t_const_acc, 2 * ((1 - beta) * tm / 2 - alpha * tm / 2), 2e-6);
    }
  }
}

TEST(Scurve, ContinuityAndJerkBound) {
  const ScurveProfile p(0.3, 0.2, 0.2);
  for (double tb : p.breakpoints()) {
    // One-sided limits 1e-12 s either side of each phase boundary.
    const ScurveState l = p.at(tb - 1e-12), r = p.at(tb + 1e-12);
    EXPECT_NEAR(l.s, r.s, 1e-10);
    EXPECT_NEAR(l.v, r.v, 1e-8 * p.peak_velocity());
    EXPECT_NEAR(l.a, r.a, 1e-6 * p.peak_acceleration());
  }
  for (int k = 0; k <= 3000; ++k) {
    const ScurveState x = p.at(0.3 * k / 3000);
    EXPECT_LE(std::abs(x.j), p.peak_jerk() * (1 + 1e-12));
    EXPECT_LE(std::abs(x.a), p.peak_acceleration() * (1 + 1e-12));
    EXPECT_LE(x.v, p.peak_velocity() * (1 + 1e-12));
    EXPECT_GE(x.v, 0.0);
  }
}

TEST(Scurve, DerivativesConsistentWithFiniteDifferences) {
  const ScurveProfile p(0.4, 0.2, 0.2);
  const double h = 1e-7;
  for (int k = 1; k < 400; ++k) {
    const double t = 0.4 * k / 400 + 1.234e-5;  // avoid sitting on a breakpoint
    EXPECT_NEAR((p.at(t + h).s - p.at(t - h).s) / (2 * h), p.at(t).v, 1e-6 * p.peak_velocity());
    EXPECT_NEAR((p.at(t + h).v - p.at(t - h).v) / (2 * h), p.at(t).a, 1e-5 * p.peak_acceleration());
  }
}

TEST(Scurve, PeakValuesAndSymmetry) {
  const double tm = 0.4, alpha = 0.2, beta = 0.2;
  const ScurveProfile p(tm, alpha, beta);
  const double Tj = alpha * tm / 4, Ta = (1 - beta) * tm / 2, Tc = beta * tm;
  EXPECT_NEAR(p.peak_velocity(), 1.0 / (Ta + Tc), 1e-12);
  EXPECT_NEAR(p.peak_acceleration(), p.peak_velocity() / (Ta - Tj), 1e-9);
  EXPECT_NEAR(p.at(tm / 2).v, p.peak_velocity(), 1e-12);
  for (int k = 0; k <= 100; ++k) {
    const double t = tm * k / 100;
    EXPECT_NEAR(p.at(t).s + p.at(tm - t).s, 1.0, 1e-12);  // point symmetry about (tm/2, 1/2)
  }
}

TEST(Scurve, TrapezoidWhenAlphaZero) {
  const ScurveProfile p(0.4, 0.0, 0.25);
  EXPECT_EQ(p.peak_jerk(), 0.0);
  EXPECT_NEAR(p.at(0.4 - 1e-12).s, 1.0, 1e-10);
  EXPECT_NEAR(p.at(0.05).a, p.peak_acceleration(), 1e-9);
  EXPECT_NEAR(p.at(0.2).a, 0.0, 1e-12);
}

TEST(Scurve, JointSpaceSynchronized) {
  const JointVec<> q0(0.1, -0.4), q1(1.0, 0.6);
  const ScurveTrajectory tr(q0, q1, 0.35);
  for (double t : {0.0, 0.05, 0.17, 0.3, 0.35}) {
    const TrajectorySample x = tr.sample(t);
    const double s = tr.profile().at(t).s;
    EXPECT_NEAR(x.q(0), q0(0) + (q1(0) - q0(0)) * s, 1e-14);
    EXPECT_NEAR(x.q(1), q0(1) + (q1(1) - q0(1)) * s, 1e-14);
    EXPECT_NEAR(x.v(0) * (q1(1) - q0(1)), x.v(1) * (q1(0) - q0(0)), 1e-12);  // same s for both axes
  }
}

TEST(TrajectorySequence, MovesAndRests) {
  TrajectorySequence seq;
  EXPECT_THROW(seq.add_rest(0.1), ConfigError);
  const JointVec<> a(0, 0), b(1, 0.5), c(0.2, -0.3);
  seq.add_move(ScurveTrajectory(a, b, 0.3)).add_rest(0.1).add_move(ScurveTrajectory(b, c, 0.4)).add_rest(0.1);
  EXPECT_NEAR(seq.duration(), 0.9, 1e-15);
  EXPECT_EQ(seq.size(), 4u);
  EXPECT_TRUE(seq.is_rest(1));
  EXPECT_NEAR((seq.sample(0.35).q - b).norm(), 0.0, 1e-12);
  EXPECT_EQ(seq.sample(0.35).v.norm(), 0.0);
  EXPECT_NEAR((seq.sample(0.85).q - c).norm(), 0.0, 1e-12);
  EXPECT_NEAR((seq.sample(0.6).q - ScurveTrajectory(b, c, 0.4).sample(0.2).q).norm(), 0.0, 1e-12);
  EXPECT_THROW(seq.add_rest(-1.0), ConfigError);
}

}  // namespace
}  // namespace ddscara
