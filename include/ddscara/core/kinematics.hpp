#pragma once
//! Real-time kinematics; not real-time: allocates (describe_ik_failure builds a std::string message).
//! Planar kinematics of the SCARA (Liu et al. 2024, eqs. 5-10): forward, inverse with both elbow
//! branches, Jacobian and reachability. Tool point = end of link 1; z is constant (eq. 8).

#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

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

//! Radii [m] the tool point reaches with θ2 inside the elbow's joint limits: r² = L1² + L2² + 2 L1 L2 cos θ2
//! (eqs. 6-7) over θ2 in [position_min, position_max] of joint 1. Equals [|L1 − L2|, L1 + L2] when the
//! limits include 0 and ±π; a ±150° elbow on L1 = L2 = 0.2 m gives [0.1035, 0.4] m.
struct WorkspaceAnnulus {
  double radius_min{0.0};  ///< [m]
  double radius_max{0.0};  ///< [m]
};

//! The annulus of `m` within its elbow limits (see WorkspaceAnnulus).
inline WorkspaceAnnulus workspace_annulus(const ScaraModel& m) noexcept {
  const double L1 = m.link_length()(0), L2 = m.link_length()(1);
  const JointParams& j = m.params().joints[1];
  const double lo = j.position_min, hi = j.position_max;
  // Extremes of cos θ2 on [lo, hi]: 1 if a multiple of 2π lies inside, -1 if an odd multiple of π does,
  // otherwise at an end.
  const bool has_zero = std::floor(hi / (2.0 * M_PI)) >= std::ceil(lo / (2.0 * M_PI));
  const bool has_pi = std::floor((hi - M_PI) / (2.0 * M_PI)) >= std::ceil((lo - M_PI) / (2.0 * M_PI));
  const double c_max = has_zero ? 1.0 : std::max(std::cos(lo), std::cos(hi));
  const double c_min = has_pi ? -1.0 : std::min(std::cos(lo), std::cos(hi));
  const auto radius = [&](double c) { return std::sqrt(std::max(0.0, L1 * L1 + L2 * L2 + 2.0 * L1 * L2 * c)); };
  WorkspaceAnnulus w;
  w.radius_min = has_pi ? std::abs(L1 - L2) : radius(c_min);
  w.radius_max = has_zero ? L1 + L2 : radius(c_max);
  return w;
}

//! Where a target lies relative to the workspace: the annulus the tool point reaches with the elbow
//! inside its limits, and whether some joint angles inside both joints' limits reach it.
struct Reachability {
  bool reachable{false};        ///< True when some θ within the joint limits (either elbow branch) reaches p.
  double radius{0.0};           ///< Distance of the target from the shoulder axis [m].
  double radius_min{0.0};       ///< Inner radius of the annulus within the elbow limits (workspace_annulus) [m].
  double radius_max{0.0};       ///< Outer radius, likewise [m].
  double distance_outside{0.0}; ///< How far outside that annulus the target is (0 inside) [m].
  //! The joint whose limit excludes the target (-1: none, or the target is beyond the links' reach
  //! |L1 − L2| <= r <= L1 + L2 whatever the limits): 1 when the radius needs an elbow angle outside
  //! joint 1's limits, 0 when it lies in the annulus but every allowed branch needs a shoulder angle
  //! outside joint 0's limits.
  int limiting_joint{-1};
};

//! Why inverse_kinematics() found no solution.
enum class IkStatus : int {
  Ok = 0,                 ///< q reaches the target within the joint limits.
  NonFinite = -1,         ///< The target is NaN or infinite.
  OutsideWorkspace = -2,  ///< The radius is outside the annulus within the elbow limits (Reachability).
  JointLimit = -3,        ///< The requested branch needs an angle outside IkSolution::limit_joint's limits.
  InvalidElbow = -4,      ///< elbow is neither +1 nor -1.
};

//! Result of inverse_kinematics.
struct IkSolution {
  bool ok{false};                   ///< status == Ok.
  //! Joint angles [rad] of the requested branch (θ1 in (-π, π], shifted by 2π if that fits the limits;
  //! θ2 in [-π, π]). Also set for JointLimit, to show the angle that violates the limit.
  JointVec<> q{JointVec<>::Zero()};
  Reachability reach{};             ///< Where the target lies with respect to the workspace.
  IkStatus status{IkStatus::NonFinite};
  int limit_joint{-1};              ///< JointLimit: the joint (0 or 1) whose limit q violates.
};

//! True when every joint of q lies within [position_min, position_max].
inline bool within_joint_limits(const ScaraModel& m, const JointVec<>& q) noexcept {
  for (int i = 0; i < kNumJoints; ++i) {
    const JointParams& j = m.params().joints[static_cast<std::size_t>(i)];
    if (!(q(i) >= j.position_min && q(i) <= j.position_max)) return false;
  }
  return true;
}

namespace detail {

//! Eqs. (9)-(10) for one branch (sign +1: θ2 >= 0), no limits; θ1 wrapped to (-π, π].
inline JointVec<> ik_branch(const ScaraModel& m, const PlanarVec<>& p, double sign) noexcept {
  const double L1 = m.link_length()(0), L2 = m.link_length()(1);
  double c2 = (p.squaredNorm() - L1 * L1 - L2 * L2) / (2.0 * L1 * L2);  // eq. (9)
  c2 = std::clamp(c2, -1.0, 1.0);  // round-off at the workspace boundary
  const double q2 = sign * std::acos(c2);
  const double k1 = L1 + L2 * std::cos(q2), k2 = L2 * std::sin(q2);
  JointVec<> q;
  q << std::atan2(p(1), p(0)) - std::atan2(k2, k1), q2;  // eq. (10)
  if (q(0) <= -M_PI) q(0) += 2.0 * M_PI;
  if (q(0) > M_PI) q(0) -= 2.0 * M_PI;
  return q;
}

//! Moves θ1 by ±2π into joint 0's limits when that fits; returns whether θ1 is inside them.
inline bool fit_shoulder(const ScaraModel& m, JointVec<>* q) noexcept {
  const JointParams& j = m.params().joints[0];
  for (double shift : {0.0, 2.0 * M_PI, -2.0 * M_PI}) {
    const double t = (*q)(0) + shift;
    if (t >= j.position_min && t <= j.position_max) {
      (*q)(0) = t;
      return true;
    }
  }
  return false;
}

inline bool elbow_in_limits(const ScaraModel& m, double q2) noexcept {
  const JointParams& j = m.params().joints[1];
  return q2 >= j.position_min && q2 <= j.position_max;
}

}  // namespace detail

//! Reachability of target p [m] within the joint limits.
inline Reachability reachability(const ScaraModel& m, const PlanarVec<>& p) noexcept {
  Reachability r;
  const double L1 = m.link_length()(0), L2 = m.link_length()(1);
  const WorkspaceAnnulus w = workspace_annulus(m);
  r.radius = p.norm();
  r.radius_min = w.radius_min;
  r.radius_max = w.radius_max;
  r.distance_outside = std::max({0.0, r.radius - r.radius_max, r.radius_min - r.radius});
  if (!std::isfinite(r.radius)) return r;
  if (r.distance_outside > 0.0) {
    const bool geometric = r.radius >= std::abs(L1 - L2) && r.radius <= L1 + L2;
    r.limiting_joint = geometric ? 1 : -1;
    return r;
  }
  for (double sign : {1.0, -1.0}) {
    JointVec<> q = detail::ik_branch(m, p, sign);
    if (detail::elbow_in_limits(m, q(1)) && detail::fit_shoulder(m, &q)) {
      r.reachable = true;
      return r;
    }
  }
  r.limiting_joint = 0;  // in the annulus, but the shoulder limits exclude every allowed branch
  return r;
}

//! Inverse kinematics of eqs. (9)-(10) within the joint limits. elbow = +1 picks θ2 >= 0 (eq. 9 as
//! written), elbow = -1 the mirrored branch θ2' = -θ2; any other value is IkStatus::InvalidElbow.
//! A solution of the requested branch outside the joint limits is IkStatus::JointLimit (q holds it).
inline IkSolution inverse_kinematics(const ScaraModel& m, const PlanarVec<>& p, int elbow = +1) noexcept {
  IkSolution s;
  s.reach = reachability(m, p);
  if (elbow != 1 && elbow != -1) {
    s.status = IkStatus::InvalidElbow;
    return s;
  }
  if (!p.allFinite()) return s;  // NonFinite
  const double L1 = m.link_length()(0), L2 = m.link_length()(1);
  const double r = s.reach.radius;
  if (r < std::abs(L1 - L2) || r > L1 + L2) {  // beyond the links whatever the limits
    s.status = IkStatus::OutsideWorkspace;
    return s;
  }
  s.q = detail::ik_branch(m, p, elbow);
  if (!detail::elbow_in_limits(m, s.q(1))) {
    s.status = s.reach.distance_outside > 0.0 ? IkStatus::OutsideWorkspace : IkStatus::JointLimit;
    s.limit_joint = 1;
    return s;
  }
  if (!detail::fit_shoulder(m, &s.q)) {
    s.status = IkStatus::JointLimit;
    s.limit_joint = 0;
    return s;
  }
  s.status = IkStatus::Ok;
  s.ok = true;
  return s;
}

//! One-line English reason why `s` (the result of inverse_kinematics(m, p, elbow)) failed, naming
//! the target, the annulus or the joint limit that excludes it. Configuration-time (allocates).
inline std::string describe_ik_failure(const ScaraModel& m, const PlanarVec<>& p, int elbow, const IkSolution& s) {
  std::ostringstream o;
  o.precision(6);
  constexpr double kDeg = 180.0 / M_PI;
  o << "target (" << p(0) << ", " << p(1) << ") m ";
  switch (s.status) {
    case IkStatus::Ok: o << "is reachable"; break;
    case IkStatus::NonFinite: o << "is not finite"; break;
    case IkStatus::InvalidElbow: o << "cannot be solved: elbow = " << elbow << " is invalid: must be +1 or -1"; break;
    case IkStatus::OutsideWorkspace:
      o << "is unreachable: radius " << s.reach.radius << " m lies " << s.reach.distance_outside
        << " m outside the workspace [" << s.reach.radius_min << ", " << s.reach.radius_max << "] m";
      if (s.limit_joint == 1 || s.reach.limiting_joint == 1)
        o << " (the annulus of the elbow limits [" << m.params().joints[1].position_min * kDeg << ", "
          << m.params().joints[1].position_max * kDeg << "] deg)";
      break;
    case IkStatus::JointLimit: {
      const JointParams& j = m.params().joints[static_cast<std::size_t>(s.limit_joint)];
      o << "is outside the joint limits: elbow " << (elbow > 0 ? "+1" : "-1") << " needs theta" << s.limit_joint + 1
        << " = " << s.q(s.limit_joint) * kDeg << " deg, outside joint " << s.limit_joint << "'s limits ["
        << j.position_min * kDeg << ", " << j.position_max * kDeg << "] deg";
      if (s.reach.reachable) o << " (the other elbow branch reaches it)";
      break;
    }
  }
  return o.str();
}

}  // namespace ddscara
