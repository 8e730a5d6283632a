#pragma once
//! Servo protections: the fault bits (ServoFault), the latch that holds them until reset(), the i²t thermal
//! estimate of each motor (I2tMonitor), the checks of one tick's inputs and the safe state of the outputs.
//!
//! Faults (latched until Servo::reset): following error |q_ref − q| > limit; measured current
//! |i| > overcurrent_limit; i²t: E += (i² − Ic²) dt (E ≥ 0, so it cools at Ic² − i² per second)
//! exceeding (Ilim² − Ic²) · i2t_time; link speed |v| > velocity_limit; any non-finite input;
//! encoder fault (flagged invalid by the interface or an implausible count jump); bus voltage outside
//! [bus_voltage_min, bus_voltage_max]. E is a thermal state: it runs every tick (also while faulted,
//! on the measured current) and survives reset(); a latched I2t fault is cleared by reset() only once
//! E has cooled below i2t_reset_level (50 %) of the trip level. E is clamped to kI2tStateCap (2) times
//! the trip level: one absurd current sample (a sensor glitch of 1e200 A) trips I2t/OverCurrent but
//! cannot make E infinite, so the fault clears after a bounded cooling time, from the cap
//! (kI2tStateCap − i2t_reset_level) · (Ilim²/Ic² − 1) · i2t_time at zero current.
//!
//! Safe state (any latched fault): pwm_enabled = false — the power stage must switch ALL gates off,
//! so the windings are open-circuit (see ServoOutput::pwm_enabled) — plus zero voltage, zero current
//! reference; the Servo also clears its integrators and filters. voltage_q = 0 with the gates ON is not a
//! safe state on a spinning PM motor: it shorts the back-EMF, i_q → −Ke ω_motor / R (−43.5 A at 15 rad/s on
//! axis 0 of paper_ddscara()), a braking torque above the peak rating.
//!
//! Real-time: everything here is noexcept and allocation-free.

#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>
#include <ddscara/servo/servo_config.hpp>
#include <ddscara/servo/servo_signals.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace ddscara {

//! The i²t state E is clamped to this multiple of its trip level (see the Servo class comment) [-].
constexpr double kI2tStateCap = 2.0;

//! Fault bits (OR-ed into ServoOutput::faults).
enum class ServoFault : std::uint32_t {
  None = 0,
  FollowingError = 1u << 0,
  OverCurrent = 1u << 1,
  I2t = 1u << 2,
  OverVelocity = 1u << 3,
  NonFiniteInput = 1u << 4,
  EncoderFault = 1u << 5,
  BusVoltage = 1u << 6,
};

constexpr std::uint32_t operator|(ServoFault a, ServoFault b) noexcept {
  return static_cast<std::uint32_t>(a) | static_cast<std::uint32_t>(b);
}
constexpr bool has_fault(std::uint32_t faults, ServoFault f) noexcept {
  return (faults & static_cast<std::uint32_t>(f)) != 0u;
}
constexpr const char* to_string(ServoFault f) noexcept {
  switch (f) {
    case ServoFault::None: return "None";
    case ServoFault::FollowingError: return "FollowingError";
    case ServoFault::OverCurrent: return "OverCurrent";
    case ServoFault::I2t: return "I2t";
    case ServoFault::OverVelocity: return "OverVelocity";
    case ServoFault::NonFiniteInput: return "NonFiniteInput";
    case ServoFault::EncoderFault: return "EncoderFault";
    case ServoFault::BusVoltage: return "BusVoltage";
  }
  return "Unknown";
}

//! The fault bits of the two-axis servo, latched: OR of every bit tripped since the last clear(), in total
//! and per axis (servo-wide faults such as BusVoltage are in the total only).
class FaultLatch {
 public:
  //! Latches `bit` for `axis` (0 or 1), or servo-wide for axis < 0.
  void trip(int axis, ServoFault bit) noexcept {
    faults_ |= static_cast<std::uint32_t>(bit);
    if (axis >= 0) axis_faults_[static_cast<std::size_t>(axis)] |= static_cast<std::uint32_t>(bit);
  }
  //! Clears every bit except the I2t bit of the axes with keep_i2t[axis] (and an I2t latched there).
  void clear(const std::array<bool, kNumJoints>& keep_i2t) noexcept {
    constexpr auto kI2t = static_cast<std::uint32_t>(ServoFault::I2t);
    std::uint32_t keep = 0;
    std::array<std::uint32_t, kNumJoints> keep_axis{};
    for (std::size_t u = 0; u < keep_axis.size(); ++u) {
      if (keep_i2t[u] && (axis_faults_[u] & kI2t) != 0u) {
        keep |= kI2t;
        keep_axis[u] = kI2t;
      }
    }
    faults_ = keep;
    axis_faults_ = keep_axis;
  }
  std::uint32_t faults() const noexcept { return faults_; }  ///< OR of ServoFault bits
  const std::array<std::uint32_t, kNumJoints>& axis_faults() const noexcept { return axis_faults_; }

 private:
  std::uint32_t faults_{0};
  std::array<std::uint32_t, kNumJoints> axis_faults_{};
};

//! i²t thermal estimate of one motor against its continuous rating Ic:
//!   E += (i² − Ic²) dt,  E >= 0,  clamped to kI2tStateCap · E_trip,  E_trip = (Ilim² − Ic²) · i2t_time,
//! so it heats at i² − Ic² and cools at Ic² − i² per second; trips when E > E_trip [A²·s].
class I2tMonitor {
 public:
  explicit I2tMonitor(const AxisServoConfig& a) noexcept
      : continuous_squared_(a.continuous_current * a.continuous_current),
        trip_((a.current_limit * a.current_limit - a.continuous_current * a.continuous_current) * a.i2t_time),
        reset_level_(a.i2t_reset_level) {}
  //! One tick of length dt [s] at the measured current magnitude² i_mag2 = i_q² + i_d² [A²]; returns true
  //! when E is above the trip level. Clamped to kI2tStateCap · E_trip: an infinite i² (a 1e200 A sample
  //! squares to +inf) saturates the estimate instead of latching it at +inf forever.
  bool update(double current_squared, double dt) noexcept {
    const double E_next = energy_ + (current_squared - continuous_squared_) * dt;
    energy_ = E_next <= kI2tStateCap * trip_ ? std::max(0.0, E_next) : kI2tStateCap * trip_;
    return energy_ > trip_;
  }
  double level() const noexcept { return energy_ / trip_; }  ///< E / E_trip [-], trips above 1
  double trip_energy() const noexcept { return trip_; }      ///< E_trip [A²·s]
  //! reset() may clear a latched I2t fault only below i2t_reset_level · E_trip.
  bool cooled_for_reset() const noexcept { return !(energy_ >= reset_level_ * trip_); }

 private:
  double continuous_squared_{1.0};  // Ic² [A²]
  double trip_{1.0};                // E_trip [A²·s]
  double reset_level_{0.5};         // [-]
  double energy_{0.0};              // E [A²·s]
};

//! The input checks of one tick: NonFiniteInput per axis when the set-point (any axis) or the axis's
//! measured current (the phase currents with CurrentInput::PhaseCurrents, else current_q) is not finite;
//! servo-wide NonFiniteInput for a non-finite bus voltage, BusVoltage outside [bus_voltage_min, bus_voltage_max].
inline void check_inputs(const ServoInput& in, const ServoConfig& c, bool setpoint_finite,
                         FaultLatch* faults) noexcept {
  for (int i = 0; i < kNumJoints; ++i) {
    const bool cur_ok = c.current_input == CurrentInput::PhaseCurrents
                            ? std::isfinite(in.phase_currents[static_cast<std::size_t>(i)][0]) &&
                                  std::isfinite(in.phase_currents[static_cast<std::size_t>(i)][1])
                            : std::isfinite(in.current_q(i));
    if (!cur_ok || !setpoint_finite) faults->trip(i, ServoFault::NonFiniteInput);
  }
  if (!std::isfinite(in.bus_voltage)) faults->trip(-1, ServoFault::NonFiniteInput);
  else if (in.bus_voltage < c.bus_voltage_min || in.bus_voltage > c.bus_voltage_max)
    faults->trip(-1, ServoFault::BusVoltage);
}

//! The output part of the safe state: gates off, zero voltages, zero current reference and feedforward,
//! velocity command and integrator shown as 0, not saturated.
inline void enter_safe_state(ServoOutput* out) noexcept {
  out->voltage_q.setZero();
  out->voltage_d.setZero();
  out->current_ref.setZero();
  out->current_ff.setZero();
  out->velocity_command.setZero();
  out->velocity_integral.setZero();
  out->saturated = false;     // nothing is being clamped: the power stage is off
  out->pwm_enabled = false;   // gates off: open-circuit windings (see ServoOutput::pwm_enabled)
}

}  // namespace ddscara
