#pragma once
// The bounds and starts of PlanOptions' defaults, written out from docs/planner.md for the tests and tools
// that drive the planner's private iterations (interior_point_test.cpp, tests/bench/planner/start_study.cpp)
// without the planner's own code (src/planner/planner.cpp keeps them private), so that the test is an
// independent check of them. Only the seed's limits (eqs. 30-32): no current-rate, RMS or peak-current
// rows and no zero boundary current.
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/planner/hermite_simpson.hpp>

#include "planner/planner_detail.hpp"  // detail::Bounds

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace ddscara::planner::testing {

struct Move {
  JointVec<> a, b;  //!< start and end link angles [rad]
  double tm{0.0};   //!< motion time [s]
};

//! Eq. (30) fixed (rest at both ends), eq. (31) box q_start ± 2 |Δ| intersected with the joint limits and
//! widened to contain both end points, rates free, eq. (32) torque box (motor side).
inline detail::Bounds default_bounds(const ScaraModel& m, const HermiteSimpson& tr, const Move& mv) {
  constexpr int kV = HermiteSimpson::kVarsPerPoint;
  detail::Bounds b;
  const auto n = static_cast<std::size_t>(tr.num_vars());
  b.x_l.assign(n, 0.0);
  b.x_u.assign(n, 0.0);
  for (int p = 0; p < tr.num_points(); ++p)
    for (int i = 0; i < 2; ++i) {
      const auto j = static_cast<std::size_t>(kV * p + i);
      const JointParams& jp = m.params().joints[static_cast<std::size_t>(i)];
      const double d = std::abs(mv.b(i) - mv.a(i));
      b.x_l[j] = std::min({std::max(mv.a(i) - 2.0 * d, jp.position_min), mv.a(i), mv.b(i)});
      b.x_u[j] = std::max({std::min(mv.a(i) + 2.0 * d, jp.position_max), mv.a(i), mv.b(i)});
      b.x_l[j + 2] = -1e20;
      b.x_u[j + 2] = 1e20;
      b.x_l[j + 4] = -m.torque_limit()(i);
      b.x_u[j + 4] = m.torque_limit()(i);
    }
  const auto e = static_cast<std::size_t>(kV * (tr.num_points() - 1));
  for (std::size_t i = 0; i < 2; ++i) {
    b.x_l[i] = b.x_u[i] = mv.a(static_cast<int>(i));
    b.x_l[i + 2] = b.x_u[i + 2] = 0.0;
    b.x_l[e + i] = b.x_u[e + i] = mv.b(static_cast<int>(i));
    b.x_l[e + i + 2] = b.x_u[e + i + 2] = 0.0;
  }
  return b;
}

//! A start from a reference motion: (q, q̇, q̈) at each collocation point from sample(t) (any type with
//! TrajectorySample sample(double) const), torques by inverse dynamics (the motor torques of eq. 25's
//! feedforward, same Coulomb width as the transcription). Not clipped into the bounds.
template <class Reference>
std::vector<double> start_from(const ScaraModel& m, const HermiteSimpson& tr, const Reference& ref) {
  constexpr int kV = HermiteSimpson::kVarsPerPoint;
  std::vector<double> z(static_cast<std::size_t>(tr.num_vars()), 0.0);
  for (int p = 0; p < tr.num_points(); ++p) {
    const TrajectorySample x = ref.sample(tr.time(p));
    const JointVec<> tau = motor_torque<double>(m, x.q, x.v, x.a, tr.coulomb_width());
    for (int i = 0; i < 2; ++i) {
      z[static_cast<std::size_t>(kV * p + i)] = x.q(i);
      z[static_cast<std::size_t>(kV * p + 2 + i)] = x.v(i);
      z[static_cast<std::size_t>(kV * p + 4 + i)] = tau(i);
    }
  }
  return z;
}

//! The S-curve start (Table 5, default α = β = 0.2: the planner's second start) with inverse-dynamics torques.
inline std::vector<double> scurve_start(const ScaraModel& m, const HermiteSimpson& tr, const Move& mv,
                                        double alpha = 0.2, double beta = 0.2) {
  return start_from(m, tr, ScurveTrajectory(mv.a, mv.b, mv.tm, alpha, beta));
}

//! Eq. (33): positions linear in time, zero rates and torques.
inline std::vector<double> eq33_start(const HermiteSimpson& tr, const Move& mv) {
  constexpr int kV = HermiteSimpson::kVarsPerPoint;
  std::vector<double> z(static_cast<std::size_t>(tr.num_vars()), 0.0);
  for (int p = 0; p < tr.num_points(); ++p) {
    const double s = static_cast<double>(p) / (tr.num_points() - 1);
    for (int i = 0; i < 2; ++i) z[static_cast<std::size_t>(kV * p + i)] = mv.a(i) + s * (mv.b(i) - mv.a(i));
  }
  return z;
}

}  // namespace ddscara::planner::testing
