#pragma once
//! Dynamics feedforward (DFF) currents, I_FF = τ / Kt (Liu et al. 2024, eq. 25).

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/status.hpp>

namespace ddscara {

//! Feedforward currents I_FF = τ / Kt [A] of eq. (25), with τ the motor torques of eqs. (21)-(22)
//! evaluated on the setpoint (θ, θ̇, θ̈) of both axes.
template <typename T>
JointVec<T> feedforward_current(const ScaraModel& m, const JointVec<T>& q, const JointVec<T>& v,
                                const JointVec<T>& a, double coulomb_width = 0.0) noexcept {
  // Eq. (25) with the model's precomputed 1/Kt (motor_torque itself multiplies by 1/N and takes the
  // branch-free sign for double).
  const JointVec<T> tau = motor_torque(m, q, v, a, coulomb_width);
  JointVec<T> i;
  for (int k = 0; k < kNumJoints; ++k) i(k) = tau(k) * T(m.inverse_torque_constant()(k));
  return i;
}

//! Real-time form of feedforward_current for the servo: checks the setpoint, writes *current.
/// @param q Link angles [rad]. @param v Link rates [rad/s]. @param a Link accelerations [rad/s²].
/// @param[out] current Feedforward q-axis currents [A]; left unchanged on error.
/// @return Status::Ok, or Status::ErrorNonFinite if any input is NaN or infinite.
inline Status feedforward_current(const ScaraModel& m, const JointVec<>& q, const JointVec<>& v,
                                  const JointVec<>& a, JointVec<>* current) noexcept {
  if (!q.allFinite() || !v.allFinite() || !a.allFinite()) return Status::ErrorNonFinite;
  *current = feedforward_current<double>(m, q, v, a);
  return Status::Ok;
}

}  // namespace ddscara
