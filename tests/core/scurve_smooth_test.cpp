// The jerk-smoothed S-curve (scurve.hpp, jerk_smoothing > 0) and the continuity every trajectory states:
// derivatives against central finite differences, no snap jump beyond the discretization, the seed's
// tm / V / A / end point kept, the seed's profile unchanged at ε = 0, and invalid input.
#include <ddscara/core/scurve.hpp>
#include <ddscara/core/trajectory.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace ddscara {
namespace {

// Central difference of a scalar function of t [per s].
template <typename F>
double central(const F& f, double t, double h) {
  return (f(t + h) - f(t - h)) / (2.0 * h);
}

TEST(SmoothScurve, DerivativesMatchFiniteDifferences) {
  const ScurveProfile p(0.4, 0.2, 0.2, 0.25);
  const double h = 1e-7;
  double worst_v = 0, worst_a = 0, worst_j = 0, worst_snap = 0;
  for (int k = 1; k < 400; ++k) {
    const double t = 0.4 * k / 400.0 + 3.1e-5;  // off the segment boundaries
    if (t >= 0.4 - 2 * h) break;
    const ScurveState x = p.at(t);
    worst_v = std::max(worst_v, std::abs(central([&](double u) { return p.at(u).s; }, t, h) - x.v) / p.peak_velocity());
    worst_a = std::max(worst_a, std::abs(central([&](double u) { return p.at(u).v; }, t, h) - x.a) / p.peak_acceleration());
    worst_j = std::max(worst_j, std::abs(central([&](double u) { return p.at(u).a; }, t, h) - x.j) / p.peak_jerk());
    worst_snap = std::max(worst_snap, std::abs(central([&](double u) { return p.at(u).j; }, t, h) - x.snap) / p.peak_snap());
  }
  EXPECT_LT(worst_v, 1e-6);
  EXPECT_LT(worst_a, 1e-6);
  EXPECT_LT(worst_j, 1e-6);
  EXPECT_LT(worst_snap, 1e-5);
}

// On a fine grid the snap may change by at most (peak crackle) · step, peak crackle = 6 H / (ε Tj)² (the
// smoothstep's 2nd derivative); the seed's profile (ε = 0) jumps in jerk by the whole peak jerk.
TEST(SmoothScurve, SnapHasNoJumps) {
  const double tm = 0.4, alpha = 0.2, eps = 0.25;
  const ScurveProfile p(tm, alpha, 0.2, eps);
  const double Te = eps * alpha * tm / 4.0;
  const double crackle = 6.0 * p.peak_jerk() / (Te * Te);
  const double h = 1e-6;
  double max_dsnap = 0.0, max_dj = 0.0, max_da = 0.0;
  ScurveState prev = p.at(-h);
  for (double t = 0.0; t <= tm + 2 * h; t += h) {
    const ScurveState x = p.at(t);
    max_dsnap = std::max(max_dsnap, std::abs(x.snap - prev.snap));
    max_dj = std::max(max_dj, std::abs(x.j - prev.j));
    max_da = std::max(max_da, std::abs(x.a - prev.a));
    prev = x;
  }
  EXPECT_LE(max_dsnap, 1.01 * crackle * h);
  EXPECT_LE(max_dj, 1.01 * p.peak_snap() * h);
  EXPECT_LE(max_da, 1.01 * p.peak_jerk() * h);
  // The same grid finds the seed's jerk steps (the test can fail).
  const ScurveProfile seed(tm, alpha, 0.2);
  double seed_dj = 0.0;
  ScurveState sp = seed.at(-h);
  for (double t = 0.0; t <= tm + 2 * h; t += h) {
    const ScurveState x = seed.at(t);
    seed_dj = std::max(seed_dj, std::abs(x.j - sp.j));
    sp = x;
  }
  EXPECT_GT(seed_dj, 0.99 * seed.peak_jerk());
}

TEST(SmoothScurve, KeepsTheSeedsTimingPeaksAndEndPoint) {
  for (double eps : {0.05, 0.25, 0.5}) {
    for (double beta : {0.0, 0.2, 0.5}) {
      const double alpha = beta == 0.5 ? 0.5 : 0.2;
      const ScurveProfile seed(0.4, alpha, beta), p(0.4, alpha, beta, eps);
      EXPECT_EQ(p.peak_velocity(), seed.peak_velocity());
      EXPECT_EQ(p.peak_acceleration(), seed.peak_acceleration());
      EXPECT_NEAR(p.peak_jerk(), seed.peak_jerk() / (1.0 - eps), 1e-9 * p.peak_jerk());
      const ScurveState end = p.at(0.4 - 1e-12);
      EXPECT_NEAR(end.s, 1.0, 1e-10) << eps << " " << beta;
      EXPECT_NEAR(end.v, 0.0, 1e-8);
      EXPECT_NEAR(end.a, 0.0, 1e-6);
      EXPECT_NEAR(end.j, 0.0, 1e-3 * p.peak_jerk());
      EXPECT_NEAR(end.snap, 0.0, 1e-3 * p.peak_snap());
      // The sampled maxima are the stated peaks.
      double vmax = 0, amax = 0, jmax = 0;
      for (int k = 0; k <= 4000; ++k) {
        const ScurveState x = p.at(0.4 * k / 4000.0);
        vmax = std::max(vmax, std::abs(x.v));
        amax = std::max(amax, std::abs(x.a));
        jmax = std::max(jmax, std::abs(x.j));
      }
      EXPECT_NEAR(vmax, p.peak_velocity(), 1e-9 * vmax);
      EXPECT_NEAR(amax, p.peak_acceleration(), 1e-6 * amax);
      EXPECT_NEAR(jmax, p.peak_jerk(), 1e-3 * jmax);
      // Halfway through the cruise (or at tm/2) the position is 1/2 by symmetry.
      EXPECT_NEAR(p.at(0.2).s, 0.5, 1e-12);
    }
  }
}

TEST(SmoothScurve, SmallSmoothingApproachesTheSeedsProfile) {
  const ScurveProfile seed(0.4, 0.2, 0.2), p(0.4, 0.2, 0.2, 1e-4);
  double ds = 0, dv = 0;
  for (int k = 0; k <= 1000; ++k) {
    const double t = 0.4 * k / 1000.0;
    ds = std::max(ds, std::abs(p.at(t).s - seed.at(t).s));
    dv = std::max(dv, std::abs(p.at(t).v - seed.at(t).v) / seed.peak_velocity());
  }
  EXPECT_LT(ds, 1e-6);
  EXPECT_LT(dv, 1e-5);
}

TEST(SmoothScurve, RejectsInvalidSmoothing) {
  const auto message = [](double tm, double alpha, double beta, double eps) {
    try {
      ScurveProfile(tm, alpha, beta, eps);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message(0.4, 0.2, 0.2, 0.6), "scurve: jerk_smoothing = 0.6 is invalid: must be in [0, 0.5]");
  EXPECT_EQ(message(0.4, 0.2, 0.2, -0.1), "scurve: jerk_smoothing = -0.1 is invalid: must be in [0, 0.5]");
  EXPECT_EQ(message(0.4, 0.2, 0.2, std::nan("")), "scurve: jerk_smoothing = nan is invalid: must be in [0, 0.5]");
  EXPECT_EQ(message(0.4, 0.0, 0.2, 0.25),
            "scurve: jerk_smoothing = 0.25 is invalid: must be 0 when alpha = 0 (a trapezoid has no jerk phase to "
            "smooth)");
}

TEST(Continuity, EveryTrajectoryStatesIt) {
  const JointVec<> a(0.0, 0.0), b(1.0, -0.5);
  EXPECT_EQ(ScurveTrajectory(a, b, 0.4, 0.0, 0.2).continuity(), Continuity::C1);  // trapezoid: a jumps
  EXPECT_EQ(ScurveTrajectory(a, b, 0.4).continuity(), Continuity::C2);
  EXPECT_EQ(ScurveTrajectory(a, b, 0.4, 0.2, 0.2, 0.25).continuity(), Continuity::C4);
  const AnyTrajectory any = ScurveTrajectory(a, b, 0.4, 0.2, 0.2, 0.25);
  EXPECT_EQ(any.continuity(), Continuity::C4);
  TrajectorySequence seq;
  seq.add_move(ScurveTrajectory(a, b, 0.4, 0.2, 0.2, 0.25)).add_rest(0.1);
  EXPECT_EQ(seq.continuity(), Continuity::C4);
  seq.add_move(ScurveTrajectory(b, a, 0.4));
  EXPECT_EQ(seq.continuity(), Continuity::C2);  // the lowest move
  // A type that states nothing is taken as C0.
  struct Bare {
    double duration() const noexcept { return 1.0; }
    TrajectorySample sample(double) const noexcept { return {}; }
  };
  EXPECT_EQ(AnyTrajectory(Bare{}).continuity(), Continuity::C0);
  EXPECT_STREQ(to_string(Continuity::C4), "C4");
}

TEST(SmoothScurve, TrajectorySampleCarriesJerkAndSnap) {
  const JointVec<> a(0.1, 0.2), b(1.0, -0.5);
  const ScurveTrajectory tr(a, b, 0.4, 0.2, 0.2, 0.25);
  const double t = 0.002;  // inside the first smoothstep edge [0, ε Tj = 5 ms]
  const TrajectorySample s = tr.sample(t);
  const ScurveState x = tr.profile().at(t);
  EXPECT_EQ(s.jerk, JointVec<>((b - a) * x.j));
  EXPECT_EQ(s.snap, JointVec<>((b - a) * x.snap));
  EXPECT_NE(s.snap(0), 0.0);
  // Outside the move everything is at rest.
  EXPECT_EQ(tr.sample(0.5).jerk, JointVec<>::Zero());
  EXPECT_EQ(tr.sample(0.5).snap, JointVec<>::Zero());
  // The seed's profile reports its (piecewise constant) jerk and no snap.
  const ScurveTrajectory seed(a, b, 0.4);
  EXPECT_EQ(seed.sample(0.01).jerk, seed.jerk(0.01));
  EXPECT_EQ(seed.sample(0.01).snap, JointVec<>::Zero());
}

}  // namespace
}  // namespace ddscara
