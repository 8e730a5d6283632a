#pragma once
//! Current loop of one servo axis, run every tick at f_cur, with its dq parts.
//!
//!   current PI (q)  u_q = Kcp (i_ref − i_q) + ∫ Kci (i_ref − i_q) dt + [back_emf_decoupling] Ke ω_motor
//!                         + [dq decoupling] ωe L i_d,              clamped to |u_q| <= sqrt(u_max² − u_d²)
//!   current PI (d)  u_d = Kcp (0 − i_d) + ∫ Kci (0 − i_d) dt − [dq decoupling] ωe L i_q,   clamped to ±u_max
//! with u_max = voltage_limit_factor · Vdc (SVPWM: Vdc/√3). The d-axis PI runs only with phase-current input
//! (same gains, surface PM: L_d = L_q) and has priority on the voltage vector.
//!
//! Current measurement: the q-axis current directly (CurrentInput::QAxis), or the phase currents (ia, ib)
//! through the amplitude-invariant Clarke transform iα = ia, iβ = (ia + 2 ib)/√3 and the Park transform with
//! θe = p θ_motor + offset: i_d = iα cos θe + iβ sin θe, i_q = −iα sin θe + iβ cos θe (clarke_park()).
//!
//! dq cross-coupling decoupling (phase currents, dq_decoupling): with that Park transform the rotor-frame
//! voltage equations of a surface PM machine (the synchronous-frame model of Harnefors & Nee, "Model-based
//! current control of AC machines using the internal model control method", IEEE Trans. Ind. Appl. 34(1), 1998,
//! complex form written out per axis) are
//!   v_d = R i_d + L di_d/dt − ωe L i_q,   v_q = R i_q + L di_q/dt + ωe L i_d + ωe ψm,   ωe = p ω_motor,
//! where p ψm = Ke (so ωe ψm is the back-EMF term Ke ω_motor above). The loop adds the feedforward
//! u_d,ff = −ωe L i_q and u_q,ff = +ωe L i_d with the measured currents of this tick, ωe = p N v from the
//! velocity estimate, so each PI sees an R-L circuit. Both terms sit inside the voltage clamps and the
//! anti-windup tests.
//!
//! Anti-windup (both PIs): the integrator is clamped to ±u_max and does not integrate while the output is
//! saturated in the direction of the error (conditional integration).
//!
//! Real-time: noexcept, allocation-free.

#include <ddscara/core/biquad.hpp>
#include <ddscara/servo/servo_config.hpp>

#include <algorithm>
#include <array>
#include <cmath>

namespace ddscara {

//! Rotor-frame currents [A].
struct DqCurrents {
  double d{0.0};  ///< i_d [A]
  double q{0.0};  ///< i_q [A]
};

//! Electrical angle θe = p θ_motor + offset, reduced by fmod to (−2π, 2π) [rad].
inline double electrical_angle(double motor_angle, int pole_pairs, double electrical_offset) noexcept {
  return std::fmod(pole_pairs * motor_angle + electrical_offset, detail::kTwoPi);
}

//! Phase currents (ia, ib) [A] (ic = −ia − ib) → (i_d, i_q) at electrical angle θe [rad]: amplitude-invariant
//! Clarke iα = ia, iβ = (ia + 2 ib)/√3, then Park. A non-finite phase current is taken as 0 (the caller
//! trips NonFiniteInput on it).
inline DqCurrents clarke_park(const std::array<double, 2>& phase_currents, double theta_e) noexcept {
  const double ia = std::isfinite(phase_currents[0]) ? phase_currents[0] : 0.0;
  const double ib = std::isfinite(phase_currents[1]) ? phase_currents[1] : 0.0;
  const double i_alpha = ia, i_beta = (ia + 2.0 * ib) * 0.57735026918962576451;
  const double ce = std::cos(theta_e), se = std::sin(theta_e);
  return {i_alpha * ce + i_beta * se, -i_alpha * se + i_beta * ce};
}

//! Voltage commands of one current-loop tick.
struct CurrentLoopVoltages {
  double q{0.0};           ///< u_q [V]
  double d{0.0};           ///< u_d [V] (0 with q-axis input)
  bool saturated{false};   ///< a voltage clamp is active
};

//! q-axis (and, with phase-current input, d-axis) current PI of one axis with back-EMF and dq decoupling.
class CurrentLoop {
 public:
  //! Axis config `a`; current_input and the decoupling switches of the ServoConfig; dt = 1 / f_cur [s].
  CurrentLoop(const AxisServoConfig& a, const ServoConfig& c, double dt) noexcept
      : current_gain_(a.current_gain),
        current_integral_gain_(a.current_integral_gain),
        back_emf_constant_(a.back_emf_constant),
        inductance_(a.inductance),
        pole_pairs_(a.pole_pairs),
        dt_(dt),
        d_axis_(c.current_input == CurrentInput::PhaseCurrents),
        dq_decoupling_(c.current_input == CurrentInput::PhaseCurrents && c.dq_decoupling),
        back_emf_decoupling_(c.back_emf_decoupling) {}

  //! One tick: held reference i_ref [A], measured currents [A], motor speed ω_motor = N v [rad/s], voltage
  //! limit u_max [V] (>= 0).
  CurrentLoopVoltages step(double current_reference, const DqCurrents& i, double omega_motor,
                           double voltage_limit) noexcept {
    CurrentLoopVoltages u;
    const double v_max = voltage_limit;
    // dq cross-coupling feedforward (header comment): u_d,ff = −ωe L i_q, u_q,ff = +ωe L i_d. Measured
    // currents rather than the references (i_d,ref = 0, i_ref): the coupling voltage the machine produces is
    // ωe L times the current that actually flows, so the measured form cancels it also while i_q lags a step
    // of i_ref (the reference form would inject −ωe L i_ref at once, an i_d pulse of the opposite sign) and
    // while the voltage clamp keeps i_q off i_ref. What is left is the one-tick hold, ≈ ωe L Δi_q / 2 per
    // tick. Measured on a 3 A q step at ωe = 300 rad/s (Servo.DqDecouplingCutsTheIdExcursionOfAQCurrentStepAtSpeed):
    // peak i_d 0.010 A with this form, 0.053 A with the reference form, 0.132 A without decoupling. Noise
    // gain ωe L (1.8 Ω at ωe = 300 rad/s, 6 mH) stays small beside Kcp (37.7 V/A).
    double u_dff = 0.0, u_qff = 0.0;
    if (dq_decoupling_) {
      const double wL = pole_pairs_ * omega_motor * inductance_;  // ωe L [Ω]
      u_dff = -wL * i.q;
      u_qff = wL * i.d;
    }
    // d-axis PI to i_d = 0 (phase-current input only); it has priority on the voltage vector. The
    // feedforward is inside the clamp and the conditional-integration test.
    if (d_axis_) {
      const double e_d = -i.d;
      const double pd = current_gain_ * e_d;
      const double ud_un = pd + integral_d_ + u_dff;
      if (!((ud_un >= v_max && e_d > 0.0) || (ud_un <= -v_max && e_d < 0.0))) {
        integral_d_ = std::clamp(integral_d_ + current_integral_gain_ * e_d * dt_, -v_max, v_max);
      }
      const double ud = pd + integral_d_ + u_dff;
      u.d = std::clamp(ud, -v_max, v_max);
      if (u.d != ud) u.saturated = true;
    }
    const double vq_max = std::sqrt(std::max(0.0, v_max * v_max - u.d * u.d));
    const double e_i = current_reference - i.q;
    const double u_dec = (back_emf_decoupling_ ? back_emf_constant_ * omega_motor : 0.0) + u_qff;
    const double p_term = current_gain_ * e_i;
    const double u_unclamped = p_term + integral_q_ + u_dec;
    const bool sat_hi = u_unclamped >= vq_max, sat_lo = u_unclamped <= -vq_max;
    if (!((sat_hi && e_i > 0.0) || (sat_lo && e_i < 0.0))) {
      integral_q_ += current_integral_gain_ * e_i * dt_;
      integral_q_ = std::clamp(integral_q_, -v_max, v_max);
    }
    const double uq = p_term + integral_q_ + u_dec;
    u.q = std::clamp(uq, -vq_max, vq_max);
    if (u.q != uq) u.saturated = true;
    return u;
  }

  void reset() noexcept { integral_q_ = integral_d_ = 0.0; }  ///< integrators to zero (reset, safe state)
  double integral_q() const noexcept { return integral_q_; }   ///< q integrator [V]
  double integral_d() const noexcept { return integral_d_; }   ///< d integrator [V]

 private:
  double current_gain_{0.0};           // Kcp [V/A]
  double current_integral_gain_{0.0};  // Kci [V/(A·s)]
  double back_emf_constant_{0.0};      // Ke [V·s/rad]
  double inductance_{0.0};             // L [H]
  int pole_pairs_{1};                  // p
  double dt_{1.0};                     // [s]
  bool d_axis_{false};                 // phase-current input: d-axis PI and the Park transform
  bool dq_decoupling_{false};          // ωe L feedforward (phase-current input only)
  bool back_emf_decoupling_{true};     // Ke ω_motor feedforward
  double integral_q_{0.0};             // [V]
  double integral_d_{0.0};             // [V]
};

}  // namespace ddscara
