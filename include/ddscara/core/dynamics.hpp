#pragma once
//! Euler-Lagrange dynamics of the planar SCARA with reducers, rotor inertia and friction
//! (Liu et al. 2024, eqs. 11-22 and 26-27). Templated on the scalar (double, float, AD types);
//! all functions are noexcept and allocate nothing.
//!
//! Link side: T = M(θ) θ̈ + c(θ, θ̇)   (M of eqs. 11-14, c from the Christoffel terms 15-16).
//! Motor side, eqs. (21)-(22):  τ_i = J_i N_i θ̈_i + Bv_i N_i θ̇_i + Fc_i sign(N_i θ̇_i) + T_i / N_i.
//! The rotor inertia J_i enters only through the motor's own coordinate q_i (the paper's reduced
//! model, eqs. 17, 21-22). Neglected: the coupling of rotor 2, which is carried by link 0, with joint 0
//! (for N = 1 rotor 2 turns with link 1, so J2 would also appear in M11 and M12; about 1 % of M12 for
//! the paper platform), and for N > 1 the terms J2 N2 θ̈1 of a rotor turning at θ̇1 + N2 θ̇2.

#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/types.hpp>

#include <cmath>
#include <type_traits>

namespace ddscara {

namespace detail {
//! A model parameter in the arithmetic of T: T itself for a built-in floating type (float stays
//! float), a double otherwise, so that a derivative scalar (the planner's Jet, Eigen's AutoDiffScalar)
//! is scaled by it instead of promoting it to a derivative-carrying constant.
template <typename T>
constexpr auto param(double x) noexcept {
  if constexpr (std::is_floating_point_v<T>) {
    return static_cast<T>(x);
  } else {
    return x;
  }
}
}  // namespace detail

//! Sign used for Coulomb friction. width <= 0: the exact sign of eq. (18) (0 at v = 0);
//! width > 0: the smooth tanh(v / width), which the planner needs for derivatives.
template <typename T>
T coulomb_sign(const T& v, double width) noexcept {
  using std::tanh;
  if (width > 0.0) return tanh(v / detail::param<T>(width));
  if (v > T(0)) return T(1);
  if (v < T(0)) return T(-1);
  return T(0);
}
//! The same for double, with the exact sign branch-free (the real-time feedforward evaluates it on
//! setpoints whose sign changes unpredictably; NaN gives 0 as above).
inline double coulomb_sign(const double& v, double width) noexcept {
  if (width > 0.0) return std::tanh(v / width);
  return static_cast<double>(static_cast<int>(v > 0.0) - static_cast<int>(v < 0.0));
}

//! Inertia matrix M(θ) of eqs. (11)-(14), link side [kg·m²]. Depends on θ2 only.
template <typename T>
JointMat<T> mass_matrix(const ScaraModel& m, const JointVec<T>& q) noexcept {
  using std::cos;
  const T cq2 = cos(q(1));
  JointMat<T> M;
  using detail::param;
  M(0, 0) = param<T>(m.a()) + param<T>(2.0 * m.b()) * cq2;  // eq. (12), corrected
  M(0, 1) = param<T>(m.c()) + param<T>(m.b()) * cq2;        // eq. (13)
  M(1, 0) = M(0, 1);
  M(1, 1) = T(m.c());  // eq. (14)
  return M;
}

//! Christoffel coefficient h = -m2 L1 Lc2 sin θ2 of eq. (16) [kg·m²]; C121 = C211 = C221 = -C112 = h.
template <typename T>
T christoffel_h(const ScaraModel& m, const JointVec<T>& q) noexcept {
  using std::sin;
  return -detail::param<T>(m.b()) * sin(q(1));
}

//! Centripetal and Coriolis torques c(θ, θ̇), link side [N·m], from eqs. (15)-(16):
//!   c1 = (C121 + C211) θ̇1 θ̇2 + C221 θ̇2² = h (2 θ̇1 θ̇2 + θ̇2²),  c2 = C112 θ̇1² = -h θ̇1².
template <typename T>
JointVec<T> coriolis_torque(const ScaraModel& m, const JointVec<T>& q, const JointVec<T>& v) noexcept {
  const T h = christoffel_h(m, q);
  JointVec<T> c;
  c(0) = h * (detail::param<T>(2.0) * v(0) * v(1) + v(1) * v(1));
  c(1) = -h * v(0) * v(0);
  return c;
}

//! Link-side joint torque T = M(θ) θ̈ + c(θ, θ̇) [N·m] (rigid arm, no friction, no rotors).
template <typename T>
JointVec<T> link_torque(const ScaraModel& m, const JointVec<T>& q, const JointVec<T>& v,
                        const JointVec<T>& a) noexcept {
  return mass_matrix(m, q) * a + coriolis_torque(m, q, v);
}

//! Coupling disturbance torques of eqs. (19)-(20), link side [N·m]: what joint j's motion
//! imposes on joint i. τd1 = M12 θ̈2 + h (2 θ̇1 θ̇2 + θ̇2²),  τd2 = M21 θ̈1 - h θ̇1².
template <typename T>
JointVec<T> coupling_torque(const ScaraModel& m, const JointVec<T>& q, const JointVec<T>& v,
                            const JointVec<T>& a) noexcept {
  const JointMat<T> M = mass_matrix(m, q);
  const JointVec<T> c = coriolis_torque(m, q, v);
  JointVec<T> d;
  d(0) = M(0, 1) * a(1) + c(0);  // eq. (19)
  d(1) = M(1, 0) * a(0) + c(1);  // eq. (20)
  return d;
}

//! Motor-side friction of eq. (18) at link rates v: Bv N θ̇ + Fc sign(N θ̇) [N·m].
template <typename T>
JointVec<T> friction_torque(const ScaraModel& m, const JointVec<T>& v, double coulomb_width = 0.0) noexcept {
  JointVec<T> f;
  for (int i = 0; i < kNumJoints; ++i) {
    const T qd = detail::param<T>(m.ratio()(i)) * v(i);
    f(i) = detail::param<T>(m.viscous()(i)) * qd +
           detail::param<T>(m.coulomb()(i)) * coulomb_sign(qd, coulomb_width);
  }
  return f;
}

//! Motor torques τ of eqs. (21)-(22) [N·m] for link state (θ, θ̇, θ̈).
//! coulomb_width: 0 for the exact sign, > 0 for the smoothed tanh (see coulomb_sign).
template <typename T>
JointVec<T> motor_torque(const ScaraModel& m, const JointVec<T>& q, const JointVec<T>& v, const JointVec<T>& a,
                         double coulomb_width = 0.0) noexcept {
  const JointVec<T> link = link_torque(m, q, v, a);
  const JointVec<T> fr = friction_torque(m, v, coulomb_width);
  JointVec<T> tau;
  for (int i = 0; i < kNumJoints; ++i) {
    const auto N = detail::param<T>(m.ratio()(i));
    tau(i) = detail::param<T>(m.rotor_inertia()(i)) * N * a(i) + fr(i) +
             link(i) * detail::param<T>(m.inverse_ratio()(i));  // eqs. (21)-(22)
  }
  return tau;
}

//! Effective inertia seen at the link side, M(θ) + diag(J N²) [kg·m²]: eqs. (21)-(22) multiplied
//! row-wise by N_i. Symmetric positive definite for a valid model.
template <typename T>
JointMat<T> reflected_mass_matrix(const ScaraModel& m, const JointVec<T>& q) noexcept {
  JointMat<T> M = mass_matrix(m, q);
  for (int i = 0; i < kNumJoints; ++i) {
    const double N = m.ratio()(i);
    M(i, i) += detail::param<T>(m.rotor_inertia()(i) * N * N);
  }
  return M;
}

//! Forward dynamics θ̈ = f(θ, θ̇, τ) [rad/s²] for motor torques τ [N·m]: eqs. (21)-(22) solved for θ̈,
//!   (M + diag(J N²)) θ̈ = N ∘ (τ - friction) - c.
//! Equivalent to eqs. (26)-(27) for any N, with the friction terms that those equations drop.
template <typename T>
JointVec<T> forward_dynamics(const ScaraModel& m, const JointVec<T>& q, const JointVec<T>& v,
                             const JointVec<T>& tau, double coulomb_width = 0.0) noexcept {
  const JointMat<T> A = reflected_mass_matrix(m, q);
  const JointVec<T> c = coriolis_torque(m, q, v);
  const JointVec<T> fr = friction_torque(m, v, coulomb_width);
  JointVec<T> rhs;
  for (int i = 0; i < kNumJoints; ++i) rhs(i) = detail::param<T>(m.ratio()(i)) * (tau(i) - fr(i)) - c(i);
  // Closed-form 2x2 solve (no pivoting needed: A is symmetric positive definite).
  const T det = A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0);
  JointVec<T> acc;
  acc(0) = (A(1, 1) * rhs(0) - A(0, 1) * rhs(1)) / det;
  acc(1) = (A(0, 0) * rhs(1) - A(1, 0) * rhs(0)) / det;
  return acc;
}

}  // namespace ddscara
