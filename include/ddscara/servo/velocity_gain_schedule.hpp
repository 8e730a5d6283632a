#pragma once
//! Velocity-gain scheduling (ServoConfig::velocity_gain_scheduling): the factor J(θ2) / J(θ2_ref) that
//! Servo::step applies to Kvp and Kvi, from the link-side inertia each axis sees with the other axis
//! locked. Real-time: noexcept, allocation-free (Servo::step evaluates it once per outer tick when the
//! option is on); the linear analysis of ddscara::sim uses the same functions.

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/types.hpp>
#include <ddscara/servo/servo_config.hpp>

#include <algorithm>
#include <cmath>

namespace ddscara {

namespace detail {
//! Link-side inertia seen by axis i at elbow angle θ2 with the other axis locked [kg·m²]:
//! A_ii = M_ii(θ2) + J_i N_i², the diagonal of reflected_mass_matrix (eqs. 11-14 plus the rotors).
//! (With the paper's M, axis 1's is M22 + J1 N1², independent of θ2.)
inline double axis_inertia(const ScaraModel& m, int axis, double theta2) noexcept {
  return reflected_mass_matrix(m, JointVec<>(0.0, theta2))(axis, axis);
}

//! The factor velocity_gain_scheduling applies to Kvp and Kvi from the axis inertia J at the measured
//! posture and J_ref at velocity_gain_reference_theta2 [kg·m²]: J / J_ref, clamped to [0.05, 20] (a
//! model glitch cannot zero or explode the gains), 1 when not finite [-]. The one implementation: Servo::step
//! and the linear analysis (ddscara::sim::frequency_response, closed_loop_stability, tune_filters) both use it.
inline double velocity_gain_scale_from_inertia(double inertia, double reference_inertia) noexcept {
  const double r = inertia / reference_inertia;
  return std::isfinite(r) ? std::clamp(r, 0.05, 20.0) : 1.0;
}
}  // namespace detail

//! The factor Servo::step applies to Kvp and Kvi of `axis` (0 or 1) when the measured elbow angle is θ2
//! [rad]: 1 when config.velocity_gain_scheduling is off, else J(θ2) / J(velocity_gain_reference_theta2)
//! of detail::axis_inertia through detail::velocity_gain_scale_from_inertia [-]. At rest the linearized
//! servo is the unscheduled one with these scaled gains (the scale's θ2-derivative multiplies the
//! velocity error, zero at rest), which is how the linear analysis of ddscara::sim models the option.
inline double velocity_gain_scale(const ScaraModel& model, const ServoConfig& config, int axis, double theta2) noexcept {
  if (!config.velocity_gain_scheduling) return 1.0;
  return detail::velocity_gain_scale_from_inertia(detail::axis_inertia(model, axis, theta2),
                                                  detail::axis_inertia(model, axis, config.velocity_gain_reference_theta2));
}

}  // namespace ddscara
