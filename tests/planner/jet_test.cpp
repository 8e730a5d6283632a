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

TEST(PlannerJet, ConstantOperandsMatchClosedForm) {
  // f(x, y) = (3 - 2 x y) / 4 + 5 + x y * 0.5 - 1 (the mixed double/Jet operators of the dynamics'
  // parameters): fx = -y/2 + y/2 = 0, fy = 0, fxy = 0; g = 2.5 x² + (x - 7): gx = 5x + 1, gxx = 5.
  const double x = 0.7, y = -1.3;
  const J2 X = J2::variable(x, 0), Y = J2::variable(y, 1);
  const J2 f = (3.0 - 2.0 * (X * Y)) / 4.0 + 5.0 + (X * Y) * 0.5 - 1.0 + (2.0 + X) - X - 2.0;
  EXPECT_NEAR(f.v, (3.0 - 2.0 * x * y) / 4.0 + 4.0 + 0.5 * x * y, 1e-15);
  for (double gi : f.g) EXPECT_NEAR(gi, 0.0, 1e-15);
  for (double hi : f.h) EXPECT_NEAR(hi, 0.0, 1e-15);
  const J2 g = 2.5 * (X * X) + (X - 7.0);
  EXPECT_NEAR(g.v, 2.5 * x * x + x - 7.0, 1e-14);
  EXPECT_NEAR(g.g[0], 5.0 * x + 1.0, 1e-14);
  EXPECT_EQ(g.g[1], 0.0);
  EXPECT_NEAR(g.h[J2::hidx(0, 0)], 5.0, 1e-14);
  EXPECT_EQ(g.h[J2::hidx(0, 1)], 0.0);
  EXPECT_EQ(g.h[J2::hidx(1, 1)], 0.0);
  // The same as promoting the constant to a Jet (the full product rule), to round-off.
  const J2 p = J2(2.5) * (X * Y) - J2(7.0) + (J2(1.5) - Y), q = 2.5 * (X * Y) - 7.0 + (1.5 - Y);
  EXPECT_NEAR(p.v, q.v, 1e-15);
  for (int i = 0; i < 2; ++i) EXPECT_NEAR(p.g[static_cast<std::size_t>(i)], q.g[static_cast<std::size_t>(i)], 1e-15);
  for (int k = 0; k < J2::kNumHess; ++k)
    EXPECT_NEAR(p.h[static_cast<std::size_t>(k)], q.h[static_cast<std::size_t>(k)], 1e-15);
}
