#pragma once
//! Second-order forward-mode automatic differentiation: a truncated Taylor "jet" that carries a
//! value, its gradient and its (symmetric, packed) Hessian with respect to Nv seeded inputs.
//!
//! The planner evaluates the core's templated `ddscara::forward_dynamics` on Jet<5> (inputs θ2,
//! θ̇1, θ̇2, τ1, τ2) to get the exact Jacobian and Hessian of the accelerations at a collocation
//! point in one pass. Every operation is the exact chain rule:
//!   product     (ab)_ij  = a b_ij + b a_ij + a_i b_j + a_j b_i
//!   unary f(a)  f_i = f' a_i,  f_ij = f' a_ij + f'' a_i a_j.
//! Fixed size, no allocation.

#include <Eigen/Core>

#include <array>
#include <cmath>

namespace ddscara::planner::detail {

template <int Nv>
struct Jet {
  static constexpr int kNumHess = Nv * (Nv + 1) / 2;
  double v{0.0};                       ///< Value.
  std::array<double, Nv> g{};          ///< Gradient d v / d x_i.
  std::array<double, kNumHess> h{};    ///< Hessian, upper triangle packed row-wise (i <= j).

  Jet() = default;
  Jet(double value) : v(value) {}  // NOLINT(google-explicit-constructor): constants promote
  Jet(int value) : v(static_cast<double>(value)) {}  // NOLINT(google-explicit-constructor)

  //! The independent variable number i with value x.
  static Jet variable(double x, int i) {
    Jet j(x);
    j.g[static_cast<std::size_t>(i)] = 1.0;
    return j;
  }
  //! Packed index of (i, j), i <= j.
  static constexpr int hidx(int i, int j) { return i * Nv - i * (i - 1) / 2 + (j - i); }

  Jet& operator+=(const Jet& b) { return *this = *this + b; }
  Jet& operator-=(const Jet& b) { return *this = *this - b; }
  Jet& operator*=(const Jet& b) { return *this = *this * b; }
  Jet& operator/=(const Jet& b) { return *this = *this / b; }

  friend Jet operator+(const Jet& a, const Jet& b) {
    Jet r;
    r.v = a.v + b.v;
    for (int i = 0; i < Nv; ++i) r.g[i] = a.g[i] + b.g[i];
    for (int k = 0; k < kNumHess; ++k) r.h[k] = a.h[k] + b.h[k];
    return r;
  }
  friend Jet operator-(const Jet& a, const Jet& b) {
    Jet r;
    r.v = a.v - b.v;
    for (int i = 0; i < Nv; ++i) r.g[i] = a.g[i] - b.g[i];
    for (int k = 0; k < kNumHess; ++k) r.h[k] = a.h[k] - b.h[k];
    return r;
  }
  friend Jet operator-(const Jet& a) {
    Jet r;
    r.v = -a.v;
    for (int i = 0; i < Nv; ++i) r.g[i] = -a.g[i];
    for (int k = 0; k < kNumHess; ++k) r.h[k] = -a.h[k];
    return r;
  }
  friend Jet operator+(const Jet& a) { return a; }
  friend Jet operator*(const Jet& a, const Jet& b) {
    Jet r;
    r.v = a.v * b.v;
    for (int i = 0; i < Nv; ++i) r.g[i] = a.v * b.g[i] + b.v * a.g[i];
    int k = 0;
    for (int i = 0; i < Nv; ++i)
      for (int j = i; j < Nv; ++j, ++k)
        r.h[k] = a.v * b.h[k] + b.v * a.h[k] + a.g[i] * b.g[j] + a.g[j] * b.g[i];
    return r;
  }
  friend Jet operator/(const Jet& a, const Jet& b) { return a * reciprocal(b); }
  // With a constant: the model's parameters enter the dynamics as doubles, and a constant promoted to
  // a Jet would cost a full product (the 15 Hessian terms of Jet<5>) for a scaling.
  friend Jet operator*(double k, const Jet& a) {
    Jet r;
    r.v = k * a.v;
    for (int i = 0; i < Nv; ++i) r.g[i] = k * a.g[i];
    for (int n = 0; n < kNumHess; ++n) r.h[n] = k * a.h[n];
    return r;
  }
  friend Jet operator*(const Jet& a, double k) { return k * a; }
  friend Jet operator/(const Jet& a, double k) {
    Jet r;
    r.v = a.v / k;
    for (int i = 0; i < Nv; ++i) r.g[i] = a.g[i] / k;
    for (int n = 0; n < kNumHess; ++n) r.h[n] = a.h[n] / k;
    return r;
  }
  friend Jet operator+(const Jet& a, double k) {
    Jet r = a;
    r.v += k;
    return r;
  }
  friend Jet operator+(double k, const Jet& a) { return a + k; }
  friend Jet operator-(const Jet& a, double k) { return a + (-k); }
  friend Jet operator-(double k, const Jet& a) { return -a + k; }

  //! f(a) from f(a.v), f'(a.v), f''(a.v).
  static Jet chain(const Jet& a, double f, double df, double d2f) {
    Jet r;
    r.v = f;
    for (int i = 0; i < Nv; ++i) r.g[i] = df * a.g[i];
    int k = 0;
    for (int i = 0; i < Nv; ++i)
      for (int j = i; j < Nv; ++j, ++k) r.h[k] = df * a.h[k] + d2f * a.g[i] * a.g[j];
    return r;
  }
  friend Jet reciprocal(const Jet& a) {
    const double inv = 1.0 / a.v;
    return chain(a, inv, -inv * inv, 2.0 * inv * inv * inv);
  }
  friend Jet sin(const Jet& a) { return chain(a, std::sin(a.v), std::cos(a.v), -std::sin(a.v)); }
  friend Jet cos(const Jet& a) { return chain(a, std::cos(a.v), -std::sin(a.v), -std::cos(a.v)); }
  friend Jet tanh(const Jet& a) {
    const double t = std::tanh(a.v);
    const double d = 1.0 - t * t;
    return chain(a, t, d, -2.0 * t * d);
  }
  friend Jet sqrt(const Jet& a) {
    const double s = std::sqrt(a.v);
    return chain(a, s, 0.5 / s, -0.25 / (s * a.v));
  }
  friend Jet abs(const Jet& a) { return a.v < 0.0 ? -a : a; }

  friend bool operator<(const Jet& a, const Jet& b) { return a.v < b.v; }
  friend bool operator>(const Jet& a, const Jet& b) { return a.v > b.v; }
  friend bool operator<=(const Jet& a, const Jet& b) { return a.v <= b.v; }
  friend bool operator>=(const Jet& a, const Jet& b) { return a.v >= b.v; }
  friend bool operator==(const Jet& a, const Jet& b) { return a.v == b.v; }
  friend bool operator!=(const Jet& a, const Jet& b) { return a.v != b.v; }
};

}  // namespace ddscara::planner::detail

namespace Eigen {
//! Lets Eigen hold Jet scalars in fixed-size matrices (the core's JointVec<T>, JointMat<T>).
template <int Nv>
struct NumTraits<ddscara::planner::detail::Jet<Nv>> : NumTraits<double> {
  using Real = ddscara::planner::detail::Jet<Nv>;
  using NonInteger = Real;
  using Nested = Real;
  using Literal = Real;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 1,
    AddCost = 1 + Nv + Nv * (Nv + 1) / 2,
    MulCost = 3 * (1 + Nv + Nv * (Nv + 1) / 2)
  };
};
}  // namespace Eigen
