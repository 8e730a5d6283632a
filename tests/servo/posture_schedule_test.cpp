// PostureSchedule: PCHIP exact at knots, monotone where the data is, bounded by neighbouring knots,
// C¹ across knots, held outside the range; polynomial schedules; validation messages.
#include <ddscara/core/posture_schedule.hpp>
#include <support/random_states.hpp>

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>
#include <vector>

namespace ddscara {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<ScheduleKnot> knots_from(const std::vector<double>& th, const std::vector<double>& wz) {
  std::vector<ScheduleKnot> k;
  for (std::size_t i = 0; i < th.size(); ++i)
    k.push_back(ScheduleKnot{th[i], BiquadParams{wz[i], 0.01 * (1 + i), wz[i] * 1.1, 0.3 + 0.01 * i}});
  return k;
}

TEST(PostureSchedule, ExactAtKnotsAndHeldOutside) {
  const auto k = knots_from({-2.0, -1.0, 0.0, 0.5, 2.0}, {400, 420, 500, 480, 700});
  const PostureSchedule s = PostureSchedule::pchip(k);
  for (const ScheduleKnot& kn : k) {
    const BiquadParams p = s.evaluate(kn.theta2);
    EXPECT_DOUBLE_EQ(p.wz, kn.params.wz);
    EXPECT_DOUBLE_EQ(p.xz, kn.params.xz);
    EXPECT_DOUBLE_EQ(p.wp, kn.params.wp);
    EXPECT_DOUBLE_EQ(p.xp, kn.params.xp);
  }
  EXPECT_DOUBLE_EQ(s.evaluate(-5.0).wz, 400.0);
  EXPECT_DOUBLE_EQ(s.evaluate(9.0).wz, 700.0);
  EXPECT_DOUBLE_EQ(s.evaluate(std::nan("")).wz, 400.0);
}

TEST(PostureSchedule, MonotoneAndBoundedOnRandomData) {
  test::Randomizer rnd;
  for (int trial = 0; trial < test::sample_count(50); ++trial) {
    const int n = 2 + trial % 10;
    std::vector<double> th, w;
    double t = rnd.uniform(-3, -2), v = rnd.uniform(100, 1000);
    for (int i = 0; i < n; ++i) {
      th.push_back(t);
      w.push_back(v);
      t += rnd.uniform(0.05, 1.0);
      // Mix of monotone runs and extrema, and flat pieces.
      const double r = rnd.uniform(0, 1);
      v = r < 0.15 ? v : v * rnd.uniform(0.6, 1.6);
    }
    const PostureSchedule s = PostureSchedule::pchip(knots_from(th, w));
    for (int i = 0; i + 1 < n; ++i) {
      const double lo = std::min(w[i], w[i + 1]), hi = std::max(w[i], w[i + 1]);
      double prev = s.evaluate(th[i]).wz;
      for (int j = 1; j <= 50; ++j) {
        const double x = th[i] + (th[i + 1] - th[i]) * j / 50.0;
        const double y = s.evaluate(x).wz;
        // Never outside the two neighbouring knots (so a valid table gives valid filters).
        EXPECT_GE(y, lo - 1e-9 * hi);
        EXPECT_LE(y, hi + 1e-9 * hi);
        // Monotone in the direction of the data on this interval.
        if (w[i + 1] > w[i]) {
          EXPECT_GE(y, prev - 1e-9 * hi);
        } else if (w[i + 1] < w[i]) {
          EXPECT_LE(y, prev + 1e-9 * hi);
        } else {
          EXPECT_NEAR(y, w[i], 1e-9 * hi);
        }
        prev = y;
      }
    }
  }
}

TEST(PostureSchedule, ContinuousFirstDerivativeAcrossKnots) {
  const auto k = knots_from({-2.0, -1.0, 0.0, 0.7, 2.0}, {400, 450, 520, 560, 700});  // monotone data
  const PostureSchedule s = PostureSchedule::pchip(k);
  const double h = 1e-6;
  for (std::size_t i = 1; i + 1 < k.size(); ++i) {
    const double t = k[i].theta2;
    const double left = (s.evaluate(t).wz - s.evaluate(t - h).wz) / h;
    const double right = (s.evaluate(t + h).wz - s.evaluate(t).wz) / h;
    EXPECT_NEAR(left, right, 1e-3 * (1 + std::abs(left)));
  }
}

TEST(PostureSchedule, LinearDataIsReproducedExactly) {
  // PCHIP reproduces linear data (all secants equal), an analytic special case.
  const auto k = knots_from({-1.0, -0.2, 0.3, 1.5}, {300, 380, 430, 550});
  const PostureSchedule s = PostureSchedule::pchip(k);
  for (double t = -1.0; t <= 1.5; t += 0.01) EXPECT_NEAR(s.evaluate(t).wz, 400 + 100 * t, 1e-9);
}

TEST(PostureSchedule, PolynomialEvaluatesAndIsHeldOutside) {
  std::array<std::array<double, kMaxScheduleDegree + 1>, 4> c{};
  c[0] = {500.0, 20.0, -3.0};  // wz = 500 + 20 t - 3 t²
  c[1] = {0.02};
  c[2] = {600.0, 10.0};
  c[3] = {0.3, 0.0, 0.01};
  const PostureSchedule s = PostureSchedule::polynomial(c, -2.0, 2.0);
  for (double t = -2.0; t <= 2.0; t += 0.1) {
    const BiquadParams p = s.evaluate(t);
    EXPECT_NEAR(p.wz, 500 + 20 * t - 3 * t * t, 1e-9);
    EXPECT_NEAR(p.xz, 0.02, 1e-15);
    EXPECT_NEAR(p.wp, 600 + 10 * t, 1e-9);
    EXPECT_NEAR(p.xp, 0.3 + 0.01 * t * t, 1e-12);
  }
  EXPECT_NEAR(s.evaluate(3.0).wz, 500 + 40 - 12, 1e-9);
  EXPECT_TRUE(s.validate<false>(FilterType::Biquad, 20000.0, "p"));
  // A polynomial whose ξp crosses zero inside its range is rejected, naming the posture.
  c[3] = {0.1, 0.2};  // ξp = 0.1 + 0.2 t < 0 for t < -0.5
  const PostureSchedule bad = PostureSchedule::polynomial(c, -2.0, 2.0);
  std::string why;
  EXPECT_FALSE(bad.validate<false>(FilterType::Biquad, 20000.0, "slot", &why));
  EXPECT_NE(why.find("theta2="), std::string::npos) << why;
  EXPECT_NE(why.find("xp"), std::string::npos) << why;
}

TEST(PostureSchedule, FittedPolynomialRecoversAPolynomialAndLeastSquares) {
  // Points sampled from a known cubic: the degree-3 fit reproduces it exactly.
  std::vector<ScheduleKnot> pts;
  const auto f = [](double t) { return 1500.0 + 120.0 * t - 35.0 * t * t + 4.0 * t * t * t; };
  for (int i = 0; i < 12; ++i) {
    const double t = -2.5 + 5.0 * i / 11.0;
    pts.push_back(ScheduleKnot{t, BiquadParams{f(t), 0.05, 1.1 * f(t), 0.3 + 0.01 * t}});
  }
  const PostureSchedule s = PostureSchedule::fit_polynomial(pts, 3);
  EXPECT_EQ(s.mode(), ScheduleMode::Polynomial);
  for (double t = -2.5; t <= 2.5; t += 0.05) {
    const BiquadParams p = s.evaluate(t);
    EXPECT_NEAR(p.wz, f(t), 1e-8);
    EXPECT_NEAR(p.wp, 1.1 * f(t), 1e-8);
    EXPECT_NEAR(p.xz, 0.05, 1e-12);
    EXPECT_NEAR(p.xp, 0.3 + 0.01 * t, 1e-12);
  }
  // Degree 1 through noisy-free quadratic data: the residual is orthogonal to 1 and t (normal
  // equations), an independent characterization of the least-squares solution.
  const PostureSchedule lin = PostureSchedule::fit_polynomial(pts, 1);
  double r0 = 0.0, r1 = 0.0;
  for (const ScheduleKnot& k : pts) {
    const double r = k.params.wz - lin.evaluate(k.theta2).wz;
    r0 += r;
    r1 += r * k.theta2;
  }
  EXPECT_NEAR(r0, 0.0, 1e-7);
  EXPECT_NEAR(r1, 0.0, 1e-7);
  EXPECT_THROW(PostureSchedule::fit_polynomial(pts, kMaxScheduleDegree + 1), ConfigError);
  EXPECT_THROW(PostureSchedule::fit_polynomial(std::span<const ScheduleKnot>(pts.data(), 3), 3), ConfigError);
}

TEST(PostureSchedule, RejectsBadTables) {
  EXPECT_THROW(PostureSchedule::pchip(std::vector<ScheduleKnot>{}), ConfigError);
  try {
    PostureSchedule::pchip(knots_from({0.0, 1.0, 1.0}, {100, 200, 300}));
    ADD_FAILURE() << "duplicate theta2 accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("knots[2].theta2"), std::string::npos) << e.what();
  }
  std::vector<ScheduleKnot> many(kMaxScheduleKnots + 1);
  for (std::size_t i = 0; i < many.size(); ++i) many[i].theta2 = static_cast<double>(i);
  EXPECT_THROW(PostureSchedule::pchip(many), ConfigError);
  // Knot parameters are checked by validate() against the sample rate.
  auto k = knots_from({0.0, 1.0}, {100, 2 * kPi * 9500.0});
  std::string why;
  EXPECT_FALSE(PostureSchedule::pchip(k).validate<false>(FilterType::Biquad, 20000.0, "s", &why));
  EXPECT_NE(why.find("s.knots[1].wz"), std::string::npos) << why;
}

}  // namespace
}  // namespace ddscara
