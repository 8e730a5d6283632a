#pragma once
//! The signals of one servo tick: ServoInput (set-point, encoder counts, measured currents, bus voltage)
//! and ServoOutput (voltage commands, references, estimates, fault bits, gate enable). Fixed-size structs
//! passed by value through Servo::step (no allocation). SI units.

#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>

#include <array>
#include <cstdint>
#include <limits>

namespace ddscara {

//! Servo inputs of one tick.
struct ServoInput {
  TrajectorySample setpoint{};                                ///< link-side q [rad], v [rad/s], a [rad/s²]
  std::array<std::int64_t, kNumJoints> encoder_counts{};      ///< motor-side absolute counts
  JointVec<> current_q{JointVec<>::Zero()};                   ///< measured q-axis currents [A]
  double bus_voltage{310.0};                                  ///< DC bus [V]
  std::array<bool, kNumJoints> encoder_ok{{true, true}};      ///< false = encoder reports an error
  //! Phase currents (ia, ib) per axis [A], ic = −ia − ib; used when current_input = PhaseCurrents.
  //! NaN by default (not measured): a PhaseCurrents servo stepped without them latches NonFiniteInput.
  std::array<std::array<double, 2>, kNumJoints> phase_currents{
      {{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()},
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()}}};
};

//! Servo outputs of one tick.
struct ServoOutput {
  JointVec<> voltage_q{JointVec<>::Zero()};          ///< q-axis voltage command [V] (0 in the safe state)
  JointVec<> current_ref{JointVec<>::Zero()};        ///< q-axis current reference incl. feedforward [A]
  JointVec<> current_ff{JointVec<>::Zero()};         ///< DFF part, eq. (25) [A]
  JointVec<> position{JointVec<>::Zero()};           ///< measured link position from the encoder [rad]
  JointVec<> velocity_estimate{JointVec<>::Zero()};  ///< link side [rad/s]
  JointVec<> following_error{JointVec<>::Zero()};    ///< position_reference − q [rad]
  //! What the position loop tracks [rad]: the link reference, or with DffModel::Elastic the motor-side
  //! reference θL + δ (held between outer ticks).
  JointVec<> position_reference{JointVec<>::Zero()};
  JointVec<> velocity_command{JointVec<>::Zero()};   ///< position-loop output [rad/s]
  JointVec<> i2t_level{JointVec<>::Zero()};          ///< i²t energy / trip level [-], trips at 1
  JointVec<> voltage_d{JointVec<>::Zero()};          ///< d-axis voltage [V] (0 unless PhaseCurrents)
  JointVec<> current_q_measured{JointVec<>::Zero()}; ///< i_q used by the current loop [A]
  JointVec<> current_d_measured{JointVec<>::Zero()}; ///< i_d from the Park transform [A] (0 for QAxis)
  JointVec<> electrical_angle{JointVec<>::Zero()};   ///< θe used by the Park transform [rad] (PhaseCurrents)
  JointVec<> velocity_gain_scale{JointVec<>::Ones()};  ///< J(θ2)/J_ref applied to Kvp, Kvi (1 when off)
  JointVec<> velocity_integral{JointVec<>::Zero()};  ///< velocity-PI integrator state [A] (0 in the safe state)
  std::uint32_t faults{0};                           ///< OR of ServoFault bits; latched
  std::array<std::uint32_t, kNumJoints> axis_faults{};  ///< per-axis fault bits
  bool saturated{false};  ///< a clamp is active this tick: i_pi, i_ref or the voltage (false in the safe state)
  //! Power-stage gate enable. true: the inverter applies voltage_q (and voltage_d). false (any latched
  //! fault): switch ALL six gates of both axes off. The windings are then open-circuit: a current that is
  //! flowing decays through the free-wheeling diodes against the bus (terminal voltage −sign(i)·Vdc/√3 in
  //! the q-axis model, i → 0 within ≈ L·|i| / (Vdc/√3): 1.0 ms from 30 A at 6 mH, 310 V), after which no current flows
  //! while the back-EMF |Ke ω_motor| stays below the rectification threshold Vdc/√3 (line-to-line peak
  //! below Vdc); above it the diodes rectify and a braking current flows into the bus. NOT equivalent to
  //! applying voltage_q = 0 with the gates on, which shorts the windings (i → −Ke ω_motor / R).
  bool pwm_enabled{false};
  double posture{0.0};                               ///< θ2 used for the filter schedule [rad]
  double payload_mass{0.0};  ///< payload mass the DFF uses [kg]: the estimate with payload_estimation, else the model's
};

}  // namespace ddscara
