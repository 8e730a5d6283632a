#pragma once
//! Position and velocity loops of one servo axis (Liu et al. 2024, Section III, Fig. 5), run every outer tick:
//!   position P    v_cmd = Kpp (q_ref − q) + v_ff,                     clamped to ±velocity_command_limit
//!   velocity PI   i_pi  = g Kvp (v_cmd − v) + ∫ g Kvi (v_cmd − v) dt,  clamped to ±current_limit
//! with g the velocity-gain-scheduling factor (1 when off; velocity_gain_schedule.hpp). The PI output then
//! goes through the filter bank and gets the dynamics feedforward added; limit_current_reference() clamps that
//! final i_ref = i_fb + I_FF to ±current_limit and holds it for the current loop.
//!
//! Anti-windup: the integrator is clamped to ±current_limit and does not integrate while the output is
//! saturated in the direction of the error (conditional integration). "Saturated" is i_pi at its clamp, or the
//! final i_ref clamped on the last outer cycle (e.g. by the DFF alone): the integrator then holds against
//! the clamp and may still back off.
//!
//! Real-time: noexcept, allocation-free.

#include <ddscara/servo/servo_config.hpp>

#include <algorithm>

namespace ddscara {

//! Position P + velocity PI with anti-windup of one axis, and the held current reference.
class PositionVelocityLoop {
 public:
  //! Gains and limits of axis config `a`; outer_dt = T_outer, the period of step() [s].
  PositionVelocityLoop(const AxisServoConfig& a, double outer_dt) noexcept
      : position_gain_(a.position_gain),
        velocity_command_limit_(a.velocity_command_limit),
        velocity_gain_(a.velocity_gain),
        velocity_integral_gain_(a.velocity_integral_gain),
        current_limit_(a.current_limit),
        outer_dt_(outer_dt) {}

  //! One outer tick: position error q_ref − q [rad], velocity feedforward [rad/s] (0 when off), measured link
  //! velocity [rad/s], gain factor g [-]. Returns the velocity-PI output i_pi [A], clamped.
  double step(double position_error, double velocity_feedforward, double velocity, double gain_scale) noexcept {
    // Position P + velocity feedforward.
    double v_cmd = position_gain_ * position_error + velocity_feedforward;
    v_cmd = std::clamp(v_cmd, -velocity_command_limit_, velocity_command_limit_);
    velocity_command_ = v_cmd;
    // Velocity PI with clamp + conditional integration.
    const double e_v = v_cmd - velocity;
    const double p_term = gain_scale * velocity_gain_ * e_v;
    const double i_pi = p_term + integral_;
    // Saturated upward / downward: the PI output itself, or the final i_ref on the last cycle.
    const bool sat_hi = i_pi >= current_limit_ || reference_saturation_ > 0;
    const bool sat_lo = i_pi <= -current_limit_ || reference_saturation_ < 0;
    if (!((sat_hi && e_v > 0.0) || (sat_lo && e_v < 0.0))) {
      integral_ += gain_scale * velocity_integral_gain_ * e_v * outer_dt_;
      integral_ = std::clamp(integral_, -current_limit_, current_limit_);
    }
    const double i_pi_unclamped = p_term + integral_;
    const double i_pi_clamped = std::clamp(i_pi_unclamped, -current_limit_, current_limit_);
    pi_clamped_ = i_pi_clamped != i_pi_unclamped;
    return i_pi_clamped;
  }

  //! The final current reference i_ref = i_fb + I_FF [A] clamped to ±current_limit and held for the current
  //! loop; the clamp is remembered for the next step()'s anti-windup. Returns the clamped value.
  double limit_current_reference(double current_reference) noexcept {
    current_reference_ = std::clamp(current_reference, -current_limit_, current_limit_);
    reference_saturation_ =
        current_reference > current_limit_ ? 1 : (current_reference < -current_limit_ ? -1 : 0);
    return current_reference_;
  }

  //! Everything to zero (Servo::reset).
  void reset() noexcept {
    integral_ = velocity_command_ = current_reference_ = 0.0;
    reference_saturation_ = 0;
    pi_clamped_ = false;
  }
  //! Safe state: integrator and held current reference to zero.
  void clear_integrator_and_reference() noexcept { integral_ = current_reference_ = 0.0; }

  double velocity_command() const noexcept { return velocity_command_; }    ///< last v_cmd [rad/s]
  double integral() const noexcept { return integral_; }                    ///< integrator state [A]
  double current_reference() const noexcept { return current_reference_; }  ///< held i_ref [A]
  //! i_pi or i_ref was clamped on the last outer tick.
  bool saturated() const noexcept { return reference_saturation_ != 0 || pi_clamped_; }

 private:
  double position_gain_{0.0};           // Kpp [1/s]
  double velocity_command_limit_{0.0};  // [rad/s]
  double velocity_gain_{0.0};           // Kvp [A/(rad/s)]
  double velocity_integral_gain_{0.0};  // Kvi [A/rad]
  double current_limit_{0.0};           // [A]
  double outer_dt_{1.0};                // T_outer [s]
  double integral_{0.0};                // [A]
  double velocity_command_{0.0};        // [rad/s]
  double current_reference_{0.0};       // held i_ref [A]
  int reference_saturation_{0};         // +1 / -1: i_ref clamped at +/- current_limit last outer cycle
  bool pi_clamped_{false};              // i_pi clamped at +/- current_limit last outer cycle
};

}  // namespace ddscara
