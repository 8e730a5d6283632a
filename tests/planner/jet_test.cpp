// Second-order jet (detail/jet.hpp) against closed-form derivatives.
#include <ddscara/planner/detail/jet.hpp>

#include <gtest/gtest.h>

#include <cmath>

using J2 = ddscara::planner::detail::Jet<2>;

TEST(PlannerJet, ProductQuotientAndTranscendentalsMatchClosedForm) {
  // f(x, y) = sin(x) * y / (1 + x^2) + tanh(x y) + cos(y)
  const double x = 0.7, y = -1.3;
  const J2 X = J2::variable(x, 0), Y = J2::variable(y, 1);
  const J2 f = sin(X) * Y / (J2(1.0) + X * X) + tanh(X * Y) + cos(Y);
  const double d = 1 + x * x, t = std::tanh(x * y), s = 1 - t * t;
  const double fx = (std::cos(x) * d - std::sin(x) * 2 * x) / (d * d) * y + s * y;
  const double fy = std::sin(x) / d + s * x - std::sin(y);
  // Second derivatives of g(x) = sin(x)/(1+x^2): g'' by the quotient rule twice.
  const double g1 = (std::cos(x) * d - 2 * x * std::sin(x)) / (d * d);
  const double num2 = (-std::sin(x) * d + 2 * x * std::cos(x) - 2 * std::sin(x) - 2 * x * std::cos(x)) * d * d -
                      (std::cos(x) * d - 2 * x * std::sin(x)) * 2 * d * 2 * x;
  const double g2 = num2 / (d * d * d * d);
  const double fxx = g2 * y + (-2 * t * s) * y * y;
  const double fxy = g1 + s + (-2 * t * s) * x * y;
  const double fyy = (-2 * t * s) * x * x - std::cos(y);
  EXPECT_NEAR(f.v, std::sin(x) * y / d + t + std::cos(y), 1e-14);
  EXPECT_NEAR(f.g[0], fx, 1e-13);
  EXPECT_NEAR(f.g[1], fy, 1e-13);
  EXPECT_NEAR(f.h[J2::hidx(0, 0)], fxx, 1e-12);
  EXPECT_NEAR(f.h[J2::hidx(0, 1)], fxy, 1e-12);
  EXPECT_NEAR(f.h[J2::hidx(1, 1)], fyy, 1e-12);
}

TEST(PlannerJet, PackedIndexCoversUpperTriangle) {
  using J5 = ddscara::planner::detail::Jet<5>;
  int k = 0;
  for (int i = 0; i < 5; ++i)
    for (int j = i; j < 5; ++j) EXPECT_EQ(J5::hidx(i, j), k++);
  EXPECT_EQ(k, J5::kNumHess);
}
