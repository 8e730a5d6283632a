#pragma once
//! Planar kinematics of the SCARA (Liu et al. 2024, eqs. 5-10): forward, inverse with both elbow
//! branches, Jacobian and reachability. Tool point = end of link 1; z is constant (eq. 8).

#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/types.hpp>

#include <algorithm>
#include <cmath>

namespace ddscara {

//! Tool point (x, y) [m] of joint angles θ [rad], eqs. (6)-(7).
template <typename T>
PlanarVec<T> forward_kinematics(const ScaraModel& m, const JointVec<T>& q) noexcept {
  using std::cos;
  using std::sin;
  const T L1 = T(m.link_length()(0)), L2 = T(m.link_length()(1));
  PlanarVec<T> p;
  p(0) = L1 * cos(q(0)) + L2 * cos(q(0) + q(1));
  p(1) = L1 * sin(q(0)) + L2 * sin(q(0) + q(1));
  return p;
}

//! Jacobian d(x, y)/dθ [m/rad] of eqs. (6)-(7).
template <typename T>
JointMat<T> jacobian(const ScaraModel& m, const JointVec<T>& q) noexcept {
  using std::cos;
  using std::sin;
  const T L1 = T(m.link_length()(0)), L2 = T(m.link_length()(1));
  const T s1 = sin(q(0)), c1 = cos(q(0)), s12 = sin(q(0) + q(1)), c12 = cos(q(0) + q(1));
  JointMat<T> Jac;
  Jac << -L1 * s1 - L2 * s12, -L2 * s12, L1 * c1 + L2 * c12, L2 * c12;
  return Jac;
}

//! Where a target lies relative to the annulus |L1 - L2| <= r <= L1 + L2 that the tool point can reach.
struct Reachability {
  bool reachable{false};        ///< True when r_min <= r <= r_max.
  double radius{0.0};           ///< Distance of the target from the shoulder axis [m].
  double radius_min{0.0};       ///< |L1 - L2| [m].
  double radius_max{0.0};       ///< L1 + L2 [m].
  double distance_outside{0.0}; ///< How far outside the annulus the target is (0 when reachable) [m].
};

//! Reachability of target p [m].
inline Reachability reachability(const ScaraModel& m, const PlanarVec<>& p) noexcept {
  Reachability r;
  const double L1 = m.link_length()(0), L2 = m.link_length()(1);
  r.radius = p.norm();
  r.radius_min = std::abs(L1 - L2);
  r.radius_max = L1 + L2;
  r.distance_outside = std::max({0.0, r.radius - r.radius_max, r.radius_min - r.radius});
  r.reachable = std::isfinite(r.radius) && r.distance_outside == 0.0;
  return r;
}

//! Result of inverse_kinematics.
struct IkSolution {
  bool ok{false};                   ///< False when the target is unreachable or not finite.
  JointVec<> q{JointVec<>::Zero()}; ///< Joint angles [rad], θ1 in (-π, π], θ2 in [-π, π].
  Reachability reach{};             ///< Where the target lies with respect to the workspace.
};

//! Inverse kinematics of eqs. (9)-(10). elbow = +1 picks θ2 >= 0 (eq. 9 as written), elbow = -1
//! the mirrored branch θ2' = -θ2. Joint limits are not applied here (see within_joint_limits).
inline IkSolution inverse_kinematics(const ScaraModel& m, const PlanarVec<>& p, int elbow = +1) noexcept {
  IkSolution s;
  s.reach = reachability(m, p);
  if (!p.allFinite() || !s.reach.reachable) return s;
  const double L1 = m.link_length()(0), L2 = m.link_length()(1);
  double c2 = (p.squaredNorm() - L1 * L1 - L2 * L2) / (2.0 * L1 * L2);  // eq. (9)
  c2 = std::clamp(c2, -1.0, 1.0);  // round-off at the workspace boundary
  const double q2 = (elbow >= 0 ? 1.0 : -1.0) * std::acos(c2);
  const double k1 = L1 + L2 * std::cos(q2), k2 = L2 * std::sin(q2);
  s.q << std::atan2(p(1), p(0)) - std::atan2(k2, k1), q2;  // eq. (10)
  if (s.q(0) <= -M_PI) s.q(0) += 2.0 * M_PI;
  if (s.q(0) > M_PI) s.q(0) -= 2.0 * M_PI;
  s.ok = true;
  return s;
}

//! True when every joint of q lies within [position_min, position_max].
inline bool within_joint_limits(const ScaraModel& m, const JointVec<>& q) noexcept {
  for (int i = 0; i < kNumJoints; ++i) {
    const JointParams& j = m.params().joints[static_cast<std::size_t>(i)];
    if (!(q(i) >= j.position_min && q(i) <= j.position_max)) return false;
  }
  return true;
}

}  // namespace ddscara
