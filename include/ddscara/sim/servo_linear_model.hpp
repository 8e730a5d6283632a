#pragma once
//! The one linear model of the servo (Servo::step of servo.hpp, small-signal, at rest at a posture θ2),
//! block by block, from which the analysis derives both the z-domain frequency response
//! (frequency_response, tune_filters' margins) and the sampled state-space (closed_loop_stability).
//!
//! Each block is a discrete single-input single-output state-space x+ = A x + B u, y = C x + D u at its own
//! rate, written as Servo::step computes it (state updated first, the output read from the updated
//! integrator), so that response(z) = D + C (zI - A)^-1 B is its transfer function and step() its difference
//! equation — the two views cannot disagree. Per axis a (T = 1 / f_cur, outer period T_o = k T):
//!   encoder velocity  θ -> v      (1 - z^-k) / T_o, then the optional 1st-order low-pass   (outer rate)
//!   position P        v_cmd = Kpp (q_ref - θ)                                                (outer rate)
//!   velocity PI       e_v -> i    g (Kvp + Kvi T_o / (1 - z^-k)), g = velocity_gain_scale()    (outer rate)
//!   filter bank       i -> i_ref  the enabled slots' Bi-Quads at θ2 in direct form II (eq. 24) (outer rate)
//!   hold              i_ref held over the k ticks of the outer period                         (outer -> current)
//!   current PI        e_i -> u    Kcp + Kci T / (1 - z^-1)                                     (current rate)
//!   back-EMF          u += Ke N v (back_emf_decoupling; v held like i_ref)                    (current rate)
//! With state_feedback_enabled (both axes together, state_feedback.hpp at θ2; current rate, divider 1): i_ref
//! += Δi = −K x̂ after the filter bank, then x̂+ = A x̂ + B i + L (θ − C x̂) on the measured angles and
//! currents (x̂: kStateFeedbackStates, the ten mechanical states and the two link-torque estimates). It is multivariable: the state-space view (step, closed_loop_stability) has it; the z-domain
//! view (response, hence frequency_response, bode and tune_filters) does not and refuses it (ConfigError).
//! The plant side (inverter delay, ZOH, the linearized plant) is PlantConfig's and stays in the analysis.
//!
//! What does not enter: limits, clamps and protections (inactive in the small-signal loop), encoder
//! quantization, the feedforwards (DFF, velocity FF: outside the feedback loop), the phase-current
//! measurement and dq decoupling (at rest ωe = 0: the Park transform gives the same i_q and ωe L i is a
//! product of two signals that are zero at rest), and filter_update (at a fixed posture every mode holds
//! the scheduled sections). tests/sim/servo_config_analysis_test.cpp walks every ServoConfig field against
//! this list and checks the model tick by tick and frequency by frequency against the real Servo::step.

#include <ddscara/core/scara_model.hpp>
#include <ddscara/servo/servo.hpp>
#include <ddscara/servo/state_feedback.hpp>

#include <Eigen/Dense>

#include <array>
#include <complex>
#include <utility>

namespace ddscara::sim {

//! Most states of one LinearBlock (the velocity estimator: differentiator + low-pass).
constexpr int kMaxBlockStates = 2;

//! A discrete SISO block x+ = A x + B u, y = C x + D u with at most kMaxBlockStates states.
struct LinearBlock {
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxBlockStates, kMaxBlockStates>;
  using Column = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxBlockStates, 1>;
  using Row = Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, kMaxBlockStates>;
  Matrix A{};
  Column B{};
  Row C{};
  double D{1.0};

  int states() const noexcept { return static_cast<int>(A.rows()); }
  //! D + C (zI - A)^-1 B at z (the block's own rate) [-].
  std::complex<double> response(std::complex<double> z) const;
  //! y for input u in state x; x becomes x+.
  double step(double* x, double u) const noexcept;
  static LinearBlock series(const LinearBlock& first, const LinearBlock& second);  ///< second(first(u))
};

//! The linear controller of one axis at the analysed posture.
struct AxisLinearModel {
  double position_gain{0.0};       ///< Kpp [1/s]
  LinearBlock velocity_estimator;  ///< θ [rad] -> v [rad/s] (outer rate)
  LinearBlock velocity_pi;         ///< e_v [rad/s] -> i [A], scheduled gains (outer rate)
  //! The enabled slots at θ2 (empty when filters_enabled is off), applied in slot order (outer rate).
  std::array<LinearBlock, kMaxFilters> filters{};
  int filter_count{0};
  LinearBlock current_pi;          ///< e_i [A] -> u [V] (current rate)
  double back_emf_gain{0.0};       ///< u += this · v: Ke N with back_emf_decoupling, else 0 [V·s/rad]
  //! Filter bank response at z_o = exp(jωT_o) (1 without filters) [-].
  std::complex<double> filter_response(std::complex<double> z_outer) const;
};

//! Per axis, at one frequency: the blocks' transfer functions (what frequency_response composes).
struct AxisResponse {
  std::complex<double> current_pi;  ///< Ci(z) [V/A]
  std::complex<double> velocity;    ///< D(z): θ -> v [1/s]
  std::complex<double> velocity_pi; ///< Cv(z) [A·s/rad]
  std::complex<double> filters;     ///< F(z) [-]
  std::complex<double> back_emf;    ///< E(z) = Ke N D(z) Ho(z) [V/rad]
  std::complex<double> hold;        ///< Ho(z): outer-rate sample held k ticks (fundamental), 1 for k = 1 [-]
  double position_gain{0.0};        ///< Kpp [1/s]
};

//! The servo's linear model at a posture. Build once; both views read it.
class ServoLinearModel {
 public:
  //! Validates `servo` (ConfigError). theta2 [rad] selects the filter sections and the gain scale.
  ServoLinearModel(const ScaraModel& robot, const ServoConfig& servo, double theta2);

  double period() const noexcept { return period_; }        ///< T [s]
  int outer_divider() const noexcept { return divider_; }   ///< k [-]
  const AxisLinearModel& axis(int a) const noexcept { return axes_[static_cast<std::size_t>(a)]; }

  //! Block responses of axis a at ω [rad/s].
  AxisResponse response(int a, double omega) const;
  //! u(z) per measured θ (own axis, q_ref fixed) and per measured current, everything else fixed:
  //! -Ci Ho F Cv (Kpp + D) + E and -Ci [V/rad], [V/A].
  std::pair<std::complex<double>, std::complex<double>> voltage_response(int a, double omega) const;

  //! Controller states of both axes (layout private to the model), the state feedback's last.
  int states() const noexcept { return states_; }
  bool state_feedback() const noexcept { return state_feedback_; }
  //! One current-loop tick of both axes' controllers: measured θ and i (deviation from rest) in, voltage
  //! command out; `tick` counts ticks, the outer loops run when tick % k == 0 (as Servo::step: the first
  //! tick after reset is an outer one). x has states() entries and is advanced.
  JointVec<> step(double* x, const JointVec<>& theta, const JointVec<>& current, long tick) const noexcept;

 private:
  std::array<AxisLinearModel, kNumJoints> axes_{};
  double period_{0.0};
  int divider_{1};
  // State layout of axis a from offset_[a]: velocity estimator, velocity PI, filters, (k > 1: held v,
  // held i_ref), current PI.
  std::array<int, kNumJoints> offset_{};
  int states_{0};
  bool state_feedback_{false};
  int feedback_offset_{0};  // x̂ (kStateFeedbackStates) from here
  Eigen::Matrix<double, kStateFeedbackStates, kStateFeedbackStates> sf_A_{};
  Eigen::Matrix<double, kStateFeedbackStates, kNumJoints> sf_B_{}, sf_L_{};
  Eigen::Matrix<double, kNumJoints, kStateFeedbackStates> sf_K_{};
};

}  // namespace ddscara::sim
