#pragma once
// TEMPORARY (bit-identity check of the servo split): the pre-split include/ddscara/core/servo.hpp verbatim,
// moved into namespace ddscara::legacy. Deleted before the branch is finished.
//! Two-axis real-time servo of the seed's control system (Liu et al. 2024, Section III, Fig. 5).
//!
//! Per axis, three loops in series:
//!   position P       v_cmd = Kpp (q_ref − q) + [velocity FF] v_ref,          clamped to ±velocity_command_limit
//!   velocity PI      i_pi  = Kvp (v_cmd − v) + ∫ Kvi (v_cmd − v) dt,          clamped to ±current_limit
//!   filter bank      i_fb  = F(θ2)[i_pi]  (up to kMaxFilters low-pass / notch / Bi-Quad slots, eq. 24,
//!                                          scheduled on θ2; paper_default: low-pass + 1 tuned Bi-Quad)
//!   + DFF            i_ref = i_fb + [DFF] I_FF,  I_FF = τ(q_ref, v_ref, a_ref) / Kt (eq. 25),
//!                                                                               clamped to ±current_limit
//!   current PI (q)   u     = Kcp (i_ref − i) + ∫ Kci (i_ref − i) dt + [decoupling] Ke ω_motor
//!                            + [dq decoupling, phase currents] ωe L i_d,       clamped to ±Vdc/√3 (SVPWM)
//! The current loop runs every tick at f_cur; the position/velocity loops, the filter bank, its
//! posture update and the DFF every k-th tick (f_cur / k), holding i_ref in between. q and v are
//! the link-side angle and rate measured by the motor encoder: q = counts · 2π / (cpr · N), v the
//! count difference over one outer period. θ2 for the schedules is the measured elbow angle.
//!
//! Current measurement: the q-axis current directly (default), or the phase currents (ia, ib) through the
//! amplitude-invariant Clarke transform iα = ia, iβ = (ia + 2 ib)/√3 and the Park transform with
//! θe = p θ_motor + offset: i_d = iα cos θe + iβ sin θe, i_q = −iα sin θe + iβ cos θe; a d-axis PI (same
//! gains, surface PM: L_d = L_q) then drives i_d to 0 and has priority on the voltage vector,
//! |u_q| <= sqrt((Vdc/√3)² − u_d²).
//!
//! dq cross-coupling decoupling (phase currents, dq_decoupling): with that Park transform the rotor-frame
//! voltage equations of a surface PM machine (the synchronous-frame model of Harnefors & Nee, "Model-based
//! current control of AC machines using the internal model control method", IEEE Trans. Ind. Appl. 34(1), 1998,
//! complex form written out per axis) are
//!   v_d = R i_d + L di_d/dt − ωe L i_q,   v_q = R i_q + L di_q/dt + ωe L i_d + ωe ψm,   ωe = p ω_motor,
//! where p ψm = Ke (so ωe ψm is the back-EMF term Ke ω_motor above). The servo adds the feedforward
//! u_d,ff = −ωe L i_q and u_q,ff = +ωe L i_d with the measured currents of this tick, ωe = p N v from the
//! velocity estimate, so each PI sees an R-L circuit. Both terms sit inside the voltage clamps and the
//! anti-windup tests.
//!
//! Anti-windup (both PIs): the integrator is clamped to the output limit and does not integrate
//! while the output is saturated in the direction of the error (conditional integration). For the
//! velocity PI "saturated" also means the final i_ref = i_fb + I_FF was clamped on the last outer cycle
//! (e.g. by the DFF alone): the integrator then holds against the clamp and may still back off.
//!
//! Protections (latched until reset()): following error |q_ref − q| > limit; measured current
//! |i| > overcurrent_limit; i²t: E += (i² − Ic²) dt (E ≥ 0, so it cools at Ic² − i² per second)
//! exceeding (Ilim² − Ic²) · i2t_time; link speed |v| > velocity_limit; any non-finite input;
//! encoder fault (flagged invalid by the interface or an implausible count jump); bus voltage outside
//! [bus_voltage_min, bus_voltage_max]. E is a thermal state: it runs every tick (also while faulted,
//! on the measured current) and survives reset(); a latched I2t fault is cleared by reset() only once
//! E has cooled below i2t_reset_level (50 %) of the trip level. E is clamped to kI2tStateCap (2) times
//! the trip level: one absurd current sample (a sensor glitch of 1e200 A) trips I2t/OverCurrent but
//! cannot make E infinite, so the fault clears after a bounded cooling time, from the cap
//! (kI2tStateCap − i2t_reset_level) · (Ilim²/Ic² − 1) · i2t_time at zero current.
//! Phase-current input: ServoInput::phase_currents default to NaN (= not measured); a PhaseCurrents
//! servo stepped without them latches NonFiniteInput instead of running on 0 A feedback.
//!
//! Safe state (any latched fault): pwm_enabled = false — the power stage must switch ALL gates off,
//! so the windings are open-circuit (current only through the free-wheeling diodes into the bus, see
//! ServoOutput::pwm_enabled) — plus zero voltage, zero current reference, integrators and filters
//! cleared. voltage_q = 0 with the gates ON is not a safe state on a spinning PM motor: it shorts the
//! back-EMF, i_q → −Ke ω_motor / R (−43.5 A at 15 rad/s on axis 0 of paper_ddscara()), a braking
//! torque above the peak rating. The output is never NaN.
//!
//! Real-time contract: step() is noexcept, allocation-free and takes/returns fixed-size structs.
//! Configuration is validated in the constructor (throws ConfigError naming field, value, limit).

#include <ddscara/core/biquad.hpp>
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/feedforward.hpp>
#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/paper_filter_schedule.hpp>
#include <ddscara/core/posture_schedule.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>

namespace ddscara {
namespace legacy {
namespace detail {
using namespace ::ddscara::detail;
}  // namespace detail

//! Gains, limits, filters and encoder of one axis. Velocities are link side; currents q-axis.
struct AxisServoConfig {
  // --- position loop
  double position_gain{60.0};             ///< Kpp [1/s]
  double velocity_command_limit{15.0};    ///< clamp of v_cmd [rad/s]
  // --- velocity loop
  double velocity_gain{10.0};             ///< Kvp [A/(rad/s)]
  double velocity_integral_gain{600.0};   ///< Kvi [A/rad]
  double velocity_filter_cutoff{0.0};     ///< 1st-order low-pass on the encoder velocity [Hz], 0 = off
  FilterBankConfig filters{};             ///< bank on the velocity-PI output (current command)
  // --- current loop
  double current_limit{30.0};             ///< clamp of i_pi and i_ref, i²t "peak" current [A]
  double current_gain{30.0};              ///< Kcp [V/A]
  double current_integral_gain{4000.0};   ///< Kci [V/(A·s)]
  double back_emf_constant{1.0};          ///< Ke, motor side [V·s/rad] (= Kt in SI)
  //! L = L_d = L_q of the dq cross-coupling feedforward ωe L i [H]; used (and required > 0) only with
  //! current_input = PhaseCurrents and dq_decoupling, otherwise >= 0.
  double inductance{1e-3};
  int pole_pairs{1};                      ///< p: electrical angle θe = p · θ_motor + offset (phase-current input)
  double electrical_offset{0.0};          ///< θe at motor angle 0 [rad] (phase-current input)
  // --- encoder
  std::int64_t encoder_counts_per_rev{8388608};  ///< motor-side counts per revolution (23 bit), <= 2^62
  std::int64_t encoder_max_jump{0};       ///< max |Δcounts| per tick, 0 = 4 × velocity_limit [counts], <= 2^62
  //! The interface's counter wraps modulo this many counts (e.g. 2^32 for a 32-bit counter, or
  //! encoder_counts_per_rev for a single-turn absolute encoder) [counts]; 0 = the counts are absolute and
  //! never wrap. With a modulus the servo differences successive readings modulo it (wrapped to ±modulus/2)
  //! and accumulates its own int64 position; it must exceed 2 × the per-tick jump limit. In [4, 2^62] or 0.
  std::int64_t encoder_count_modulus{0};
  // --- protections
  double following_error_limit{0.2};      ///< [rad]
  double velocity_limit{20.0};            ///< link-side speed trip [rad/s]
  double overcurrent_limit{37.5};         ///< measured-current trip [A]
  double continuous_current{15.0};        ///< i²t continuous rating Ic [A]
  double i2t_time{1.0};                   ///< time allowed at current_limit from cold [s]
  //! reset() clears a latched I2t fault only when E has cooled below this fraction of the trip level [-]
  double i2t_reset_level{0.5};
};

//! Which current measurement step() uses.
enum class CurrentInput : int {
  QAxis = 0,          ///< ServoInput::current_q (the drive's own FOC gives i_q); no d-axis loop
  PhaseCurrents = 1,  ///< ServoInput::phase_currents (ia, ib): Clarke/Park with the encoder's θe, d-axis PI to i_d = 0
};

//! How the filter banks follow θ2 on each outer-loop tick (docs/servo.md, section 4).
enum class FilterUpdate : int {
  //! FilterBank::update_incremental: constant slots loaded once; per outer tick at most one scheduled
  //! slot of the two banks is reloaded — the stalest of both (they follow the same θ2) — when it is more
  //! than filter_update_threshold off the measured θ2.
  Incremental = 0,
  EveryTick = 1,  ///< FilterBank::update: every slot recomputed every tick (the reference).
};

//! Servo configuration (both axes), validated at Servo construction.
struct ServoConfig {
  double current_loop_rate{20000.0};      ///< f_cur [Hz]
  int outer_loop_divider{1};              ///< k: position/velocity loops at f_cur / k
  std::array<AxisServoConfig, kNumJoints> axes{};
  double bus_voltage_nominal{310.0};      ///< Vdc for design and Python defaults [V]
  double bus_voltage_min{50.0};           ///< undervoltage trip [V]
  double bus_voltage_max{420.0};          ///< overvoltage trip [V]
  double voltage_limit_factor{0.57735026918962576451};  ///< |u_q| <= factor · Vdc (SVPWM 1/√3)
  bool dff_enabled{true};                 ///< dynamics feedforward, eq. (25)
  bool velocity_ff_enabled{true};         ///< v_ref added to the velocity command
  bool back_emf_decoupling{true};         ///< Ke ω added to the voltage
  //! dq cross-coupling feedforward u_d += −ωe L i_q, u_q += ωe L i_d (measured currents); acts only with
  //! current_input = PhaseCurrents (the q-axis input has no d axis). On by default, like back_emf_decoupling:
  //! a PMSM current loop without it lets each q-current change push the d current off zero (docs/servo.md).
  bool dq_decoupling{true};
  bool filters_enabled{true};             ///< master switch of the filter banks
  FilterUpdate filter_update{FilterUpdate::Incremental};  ///< how the banks follow θ2 (see FilterUpdate)
  double filter_update_threshold{1e-4};   ///< Incremental: θ2 change that triggers a slot reload [rad], in [0, 0.01]
  double dff_coulomb_width{0.01};         ///< tanh smoothing of sign(v) in the DFF [rad/s], 0 = exact
  CurrentInput current_input{CurrentInput::QAxis};  ///< measurement used by the current loop
  //! Scale Kvp and Kvi of each axis by J(θ2) / J(velocity_gain_reference_theta2), the link-side
  //! inertia the axis sees with the other axis locked, J_i = A_ii of reflected_mass_matrix
  //! (M_ii + J_i N_i², eqs. 11-14), so the velocity-loop bandwidth stays constant over postures (the
  //! seed changes its loop gains with posture, Section III-B). Off by default.
  bool velocity_gain_scheduling{false};
  double velocity_gain_reference_theta2{0.82030474843733492};  ///< θ2 the gains were designed at [rad] (47°)

  //! Checks every field. Throw = true: throws ConfigError naming field, value and limit.
  template <bool Throw>
  bool validate(std::string* why = nullptr) const;

  //! Gains for paper_ddscara() (or any model) by the design rule of docs/servo.md:
  //! current loop ωc = 2π·1 kHz (Kcp = L ωc, Kci = R ωc, pole-zero cancellation);
  //! velocity loop ωv = 2π·40 Hz on the link-side inertia at θ2 = 47°, other axis locked
  //! (J = M_ii + J_i N_i², detail::axis_inertia; Kvp = J ωv / (N Kt),
  //! Kvi = Kvp ωv / 8, PI zero at 5 Hz); position loop Kpp = ωv / 4 (10 Hz). Filters (Section III-B):
  //! slot 0 a 2nd-order low-pass at 2 kHz (ξ = 0.7) against the encoder-quantization noise of the
  //! differentiated velocity; then the θ2-scheduled Bi-Quads of paper_filter_schedule.hpp, which
  //! ddscara::sim::tune_filters placed on the paper arm's compliant plant (PlantConfig::paper_default;
  //! regenerated by tools/gen_paper_filters). They are the paper arm's: another arm keeps valid
  //! filters but should run tune_filters on its own plant.
  static ServoConfig paper_default(const ScaraModel& model);
};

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

//! Servo outputs of one tick.
struct ServoOutput {
  JointVec<> voltage_q{JointVec<>::Zero()};          ///< q-axis voltage command [V] (0 in the safe state)
  JointVec<> current_ref{JointVec<>::Zero()};        ///< q-axis current reference incl. feedforward [A]
  JointVec<> current_ff{JointVec<>::Zero()};         ///< DFF part, eq. (25) [A]
  JointVec<> position{JointVec<>::Zero()};           ///< measured link position from the encoder [rad]
  JointVec<> velocity_estimate{JointVec<>::Zero()};  ///< link side [rad/s]
  JointVec<> following_error{JointVec<>::Zero()};    ///< q_ref − q [rad]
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
};

//! The two-axis servo; one step() per current-loop tick.
class Servo {
 public:
  //! Validates config (throws ConfigError) and builds the filter banks.
  Servo(const ScaraModel& model, const ServoConfig& config);

  //! One current-loop tick (noexcept, allocation-free).
  ServoOutput step(const ServoInput& in) noexcept;
  //! Clears integrators, filters and latched faults, except a latched I2t fault of an axis whose
  //! i²t level is still >= i2t_reset_level (the thermal estimate is never cleared; it keeps cooling).
  //! q_link [rad] is where the caller believes the arm is; the encoder stays the measurement:
  //!  - absolute counts (encoder_count_modulus = 0): the first step() after reset takes its reading as the
  //!    position, and checks it against q_link: a difference above the per-tick jump limit trips
  //!    EncoderFault (a reading that disagrees with the expected position is not silently accepted);
  //!  - wrapping counter (modulus > 0): q_link also selects the turn — the position is the count congruent
  //!    to the reading (mod modulus) nearest q_link, with the same jump check.
  //! A non-finite q_link(i) (e.g. NaN) means "unknown": the first reading of axis i is taken as is, unchecked
  //! (what the constructor does). The first step() after reset takes its counts as the velocity reference
  //! (velocity 0, no spike).
  void reset(const JointVec<>& q_link) noexcept;
  double dt() const noexcept { return dt_; }  ///< 1 / current_loop_rate [s]
  double outer_dt() const noexcept { return dt_ * config_.outer_loop_divider; }  ///< [s]
  const ServoConfig& config() const noexcept { return config_; }
  const ScaraModel& model() const noexcept { return model_; }
  std::uint32_t faults() const noexcept { return faults_; }
  //! i²t energy / trip level per axis [-] (trips at 1; reset() clears I2t below i2t_reset_level).
  JointVec<> i2t_level() const noexcept {
    JointVec<> r;
    for (int i = 0; i < kNumJoints; ++i) r(i) = axes_[static_cast<std::size_t>(i)].i2t / i2t_trip_(i);
    return r;
  }
  //! Per-tick encoder jump limit of `axis` in use (encoder_max_jump or the derived default) [counts].
  std::int64_t encoder_jump_limit(int axis) const noexcept { return max_jump_[static_cast<std::size_t>(axis)]; }
  //! The filter bank of `axis` (its current coefficients, response()).
  const FilterBank<double>& filter_bank(int axis) const noexcept { return axes_[static_cast<std::size_t>(axis)].bank; }
  //! Encoder counts → link angle [rad] of `axis`.
  double counts_to_link(int axis, std::int64_t counts) const noexcept {
    return static_cast<double>(counts) * rad_per_count_(axis);
  }
  //! Link angle [rad] → nearest encoder count of `axis`, saturated to ±2^62 (0 for NaN).
  std::int64_t link_to_counts(int axis, double q_link) const noexcept {
    const double x = q_link / rad_per_count_(axis);
    if (!(std::abs(x) < kMaxCountMagnitude)) return x > 0.0 ? kMaxCount : (x < 0.0 ? -kMaxCount : 0);
    return static_cast<std::int64_t>(std::llround(x));
  }
  static constexpr std::int64_t kMaxCount = std::int64_t{1} << 62;  ///< bound of counts, jump limits, modulus
  static constexpr double kMaxCountMagnitude = 4611686018427387904.0;  ///< 2^62 as a double

 private:
  struct AxisState {
    explicit AxisState(const FilterBankConfig& c, double fs) : bank(c, fs) {}
    FilterBank<double> bank;
    double vel_integral{0.0};       // [A]
    double cur_integral{0.0};       // [V]
    double cur_integral_d{0.0};     // [V]
    double velocity{0.0};           // [rad/s]
    double velocity_cmd{0.0};       // [rad/s]
    double current_ref{0.0};        // [A]
    double current_ff{0.0};         // [A]
    double i2t{0.0};                // [A²·s]
    std::int64_t prev_raw{0};       // raw reading of the last tick [counts]
    std::int64_t position{0};       // measured motor position (accumulated when wrapping) [counts]
    std::int64_t outer_position{0}; // position at the last outer update [counts]
    std::int64_t reset_ref{0};      // expected first reading after reset() [counts]
    bool reset_ref_valid{false};    // reset() got a finite q_link for this axis
    int ref_saturation{0};          // +1 / -1: i_ref clamped at +/- current_limit last outer cycle
    bool pi_clamped{false};         // i_pi clamped at +/- current_limit last outer cycle
  };
  static std::array<AxisState, kNumJoints> make_axes(const ServoConfig& c);
  void safe_state(ServoOutput* out) noexcept;

  ScaraModel model_;
  ServoConfig config_;
  double dt_{5e-5};
  JointVec<> rad_per_count_{JointVec<>::Ones()};
  JointVec<> reference_inertia_{JointVec<>::Ones()};  // J(θ2_ref) per axis [kg·m²]
  JointVec<> gain_scale_{JointVec<>::Ones()};
  JointVec<> i2t_trip_{JointVec<>::Ones()};           // (Ilim² − Ic²) · i2t_time per axis [A²·s]
  std::array<AxisState, kNumJoints> axes_;
  std::array<std::int64_t, kNumJoints> max_jump_{};
  std::uint32_t faults_{0};
  std::array<std::uint32_t, kNumJoints> axis_faults_{};
  int tick_{0};
  bool first_{true};
};

// ---------------------------------------------------------------------------------------------
// Implementation

template <bool Throw>
bool ServoConfig::validate(std::string* why) const {
  detail::FieldChecker<Throw> c(why);
  const auto fin = [](double v) { return std::isfinite(v); };
  c.require(fin(current_loop_rate) && current_loop_rate > 0.0, "ServoConfig.current_loop_rate", current_loop_rate,
            "> 0 Hz");
  c.require(outer_loop_divider >= 1 && outer_loop_divider <= 1000, "ServoConfig.outer_loop_divider",
            outer_loop_divider, "in [1, 1000]");
  c.require(fin(bus_voltage_nominal) && bus_voltage_nominal > 0.0, "ServoConfig.bus_voltage_nominal",
            bus_voltage_nominal, "> 0 V");
  c.require(fin(bus_voltage_min) && bus_voltage_min >= 0.0, "ServoConfig.bus_voltage_min", bus_voltage_min, ">= 0 V");
  c.require(fin(bus_voltage_max) && bus_voltage_max > bus_voltage_min, "ServoConfig.bus_voltage_max",
            bus_voltage_max, "> bus_voltage_min (" + std::to_string(bus_voltage_min) + " V)");
  c.require(fin(voltage_limit_factor) && voltage_limit_factor > 0.0 && voltage_limit_factor <= 1.0,
            "ServoConfig.voltage_limit_factor", voltage_limit_factor, "in (0, 1] (1/sqrt(3) for SVPWM)");
  c.require(fin(dff_coulomb_width) && dff_coulomb_width >= 0.0, "ServoConfig.dff_coulomb_width", dff_coulomb_width,
            ">= 0 rad/s");
  c.require(fin(velocity_gain_reference_theta2), "ServoConfig.velocity_gain_reference_theta2",
            velocity_gain_reference_theta2, "finite [rad]");
  c.require(fin(filter_update_threshold) && filter_update_threshold >= 0.0 && filter_update_threshold <= 0.01,
            "ServoConfig.filter_update_threshold", filter_update_threshold, "in [0, 0.01] rad");
  c.require(filter_update == FilterUpdate::Incremental || filter_update == FilterUpdate::EveryTick,
            "ServoConfig.filter_update", static_cast<int>(filter_update), "0 (Incremental) or 1 (EveryTick)");
  if (!c.ok()) return false;
  const double f_outer = current_loop_rate / outer_loop_divider;
  for (int i = 0; i < kNumJoints; ++i) {
    const AxisServoConfig& a = axes[static_cast<std::size_t>(i)];
    const std::string p = "ServoConfig.axes[" + std::to_string(i) + "].";
    const auto pos = [&](double v, const char* name, const char* unit) {
      c.require(fin(v) && v > 0.0, p + name, v, std::string("> 0 ") + unit);
    };
    const auto nonneg = [&](double v, const char* name, const char* unit) {
      c.require(fin(v) && v >= 0.0, p + name, v, std::string(">= 0 ") + unit);
    };
    nonneg(a.position_gain, "position_gain", "1/s");
    pos(a.velocity_command_limit, "velocity_command_limit", "rad/s");
    nonneg(a.velocity_gain, "velocity_gain", "A/(rad/s)");
    nonneg(a.velocity_integral_gain, "velocity_integral_gain", "A/rad");
    c.require(fin(a.velocity_filter_cutoff) && a.velocity_filter_cutoff >= 0.0 &&
                  a.velocity_filter_cutoff < kMaxFilterFrequencyRatio * f_outer,
              p + "velocity_filter_cutoff", a.velocity_filter_cutoff,
              ">= 0 Hz and < 0.45 x outer loop rate (" + std::to_string(kMaxFilterFrequencyRatio * f_outer) + " Hz)");
    pos(a.current_limit, "current_limit", "A");
    nonneg(a.current_gain, "current_gain", "V/A");
    nonneg(a.current_integral_gain, "current_integral_gain", "V/(A·s)");
    nonneg(a.back_emf_constant, "back_emf_constant", "V·s/rad");
    if (current_input == CurrentInput::PhaseCurrents && dq_decoupling) {
      c.require(fin(a.inductance) && a.inductance > 0.0, p + "inductance", a.inductance,
                "> 0 H (used by dq_decoupling with current_input = PhaseCurrents)");
    } else {
      nonneg(a.inductance, "inductance", "H");
    }
    constexpr std::int64_t kMaxCount = std::int64_t{1} << 62;
    c.require(a.encoder_counts_per_rev >= 4 && a.encoder_counts_per_rev <= kMaxCount, p + "encoder_counts_per_rev",
              static_cast<double>(a.encoder_counts_per_rev), "in [4, 2^62] counts/rev");
    c.require(a.encoder_max_jump >= 0 && a.encoder_max_jump <= kMaxCount, p + "encoder_max_jump",
              static_cast<double>(a.encoder_max_jump), "in [0, 2^62] counts (0 = derived from velocity_limit)");
    c.require(a.encoder_count_modulus == 0 || (a.encoder_count_modulus >= 4 && a.encoder_count_modulus <= kMaxCount),
              p + "encoder_count_modulus", static_cast<double>(a.encoder_count_modulus),
              "0 (absolute counts) or in [4, 2^62] counts");
    c.require(a.encoder_count_modulus == 0 || a.encoder_max_jump == 0 ||
                  (a.encoder_count_modulus >= 4 && (a.encoder_count_modulus - 1) / 2 >= a.encoder_max_jump),
              p + "encoder_count_modulus", static_cast<double>(a.encoder_count_modulus),
              "> 2 x encoder_max_jump (2 x " + std::to_string(a.encoder_max_jump) + " counts)");
    pos(a.following_error_limit, "following_error_limit", "rad");
    pos(a.velocity_limit, "velocity_limit", "rad/s");
    c.require(fin(a.overcurrent_limit) && a.overcurrent_limit >= a.current_limit, p + "overcurrent_limit",
              a.overcurrent_limit, ">= current_limit (" + std::to_string(a.current_limit) + " A)");
    c.require(fin(a.continuous_current) && a.continuous_current > 0.0 && a.continuous_current < a.current_limit,
              p + "continuous_current", a.continuous_current,
              "> 0 A and < current_limit (" + std::to_string(a.current_limit) + " A)");
    pos(a.i2t_time, "i2t_time", "s");
    c.require(fin(a.i2t_reset_level) && a.i2t_reset_level > 0.0 && a.i2t_reset_level <= 1.0, p + "i2t_reset_level",
              a.i2t_reset_level, "in (0, 1]");
    c.require(a.pole_pairs >= 1 && a.pole_pairs <= 1000, p + "pole_pairs", a.pole_pairs, "in [1, 1000]");
    c.require(fin(a.electrical_offset), p + "electrical_offset", a.electrical_offset, "finite [rad]");
    if (!c.ok()) return false;
    if (!a.filters.validate<Throw>(f_outer, p + "filters", why)) return false;
  }
  return c.ok();
}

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

//! a − b, saturated to the int64 range instead of overflowing [counts].
constexpr std::int64_t saturating_count_diff(std::int64_t a, std::int64_t b) noexcept {
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min();
  if (b < 0 && a > kMax + b) return kMax;
  if (b > 0 && a < kMin + b) return kMin;
  return a - b;
}
//! a − b of a counter that wraps modulo `mod` (in [1, 2^62]), wrapped into (−mod/2, mod/2] [counts].
constexpr std::int64_t wrapped_count_diff(std::int64_t a, std::int64_t b, std::int64_t mod) noexcept {
  std::int64_t ra = a % mod, rb = b % mod;  // well defined for every int64 with mod > 0
  if (ra < 0) ra += mod;
  if (rb < 0) rb += mod;
  std::int64_t d = ra - rb;  // in (−mod, mod): no overflow for mod <= 2^62
  if (2 * d > mod) d -= mod;
  else if (2 * d <= -mod) d += mod;
  return d;
}
//! a + b with two's-complement wrap-around (no UB) [counts].
constexpr std::int64_t wrapping_count_add(std::int64_t a, std::int64_t b) noexcept {
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(a) + static_cast<std::uint64_t>(b));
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

inline ServoConfig ServoConfig::paper_default(const ScaraModel& model) {
  ServoConfig cfg;
  constexpr double kTwoPi = detail::kTwoPi;
  const double theta_nom = 47.0 * kTwoPi / 360.0;  // Fig. 13 posture
  const double wc = kTwoPi * 1000.0;               // current-loop bandwidth [rad/s]
  const double wv = kTwoPi * 40.0;                 // velocity-loop bandwidth [rad/s]
  const RobotParams& rp = model.params();
  for (int i = 0; i < kNumJoints; ++i) {
    AxisServoConfig& a = cfg.axes[static_cast<std::size_t>(i)];
    const JointParams& jp = rp.joints[static_cast<std::size_t>(i)];
    const double N = jp.ratio, Kt = jp.torque_constant;
    const double J = detail::axis_inertia(model, i, theta_nom);
    a.current_gain = jp.inductance * wc;
    a.current_integral_gain = jp.resistance * wc;
    a.back_emf_constant = Kt;
    a.inductance = jp.inductance;
    a.velocity_gain = J * wv / (N * Kt);
    a.velocity_integral_gain = a.velocity_gain * wv / 8.0;  // PI zero at ωv/8, an octave below Kpp
    a.position_gain = wv / 4.0;
    a.current_limit = jp.peak_current;
    a.overcurrent_limit = 1.25 * jp.peak_current;
    a.continuous_current = jp.continuous_current;
    a.i2t_time = 1.0;
    a.velocity_limit = 20.0;
    a.velocity_command_limit = 15.0;
    a.following_error_limit = 0.2;
    a.encoder_counts_per_rev = 8388608;
    // Filter bank (Section III-B): the low-pass, then the tuned, posture-scheduled Bi-Quads.
    FilterBankConfig& fb = a.filters;
    fb.slots[0].enabled = true;
    fb.slots[0].type = FilterType::LowPass;
    fb.slots[0].schedule = PostureSchedule::constant(BiquadParams{kTwoPi * 2000.0, 0.0, kTwoPi * 2000.0, 0.7});
    std::size_t slot = 1;
    for (const auto& bq : paper_filters::kBiquads) {
      if (bq.axis != i || slot >= fb.slots.size()) continue;
      std::array<ScheduleKnot, kMaxScheduleKnots> knots{};
      for (int k = 0; k < bq.knot_count; ++k) {
        const auto& r = bq.knots[static_cast<std::size_t>(k)];
        knots[static_cast<std::size_t>(k)] = ScheduleKnot{r[0], BiquadParams{r[1], r[2], r[3], r[4]}};
      }
      fb.slots[slot].enabled = true;
      fb.slots[slot].type = FilterType::Biquad;
      fb.slots[slot].schedule =
          PostureSchedule::pchip(std::span<const ScheduleKnot>(knots.data(), static_cast<std::size_t>(bq.knot_count)));
      ++slot;
    }
  }
  return cfg;
}

inline std::array<Servo::AxisState, kNumJoints> Servo::make_axes(const ServoConfig& c) {
  c.validate<true>();
  const double f_outer = c.current_loop_rate / c.outer_loop_divider;
  return {AxisState(c.axes[0].filters, f_outer), AxisState(c.axes[1].filters, f_outer)};
}

inline Servo::Servo(const ScaraModel& model, const ServoConfig& config)
    : model_(model), config_(config), dt_(1.0 / config.current_loop_rate), axes_(make_axes(config)) {
  for (int i = 0; i < kNumJoints; ++i) {
    const AxisServoConfig& a = config_.axes[static_cast<std::size_t>(i)];
    rad_per_count_(i) = detail::kTwoPi / (static_cast<double>(a.encoder_counts_per_rev) * model_.ratio()(i));
    const std::string p = "ServoConfig.axes[" + std::to_string(i) + "].";
    std::int64_t jump = a.encoder_max_jump;
    if (jump == 0) {
      // 4 × velocity_limit worth of counts per tick; validated before the cast (a huge finite
      // velocity_limit would make the double → int64 conversion undefined).
      const double x = std::ceil(4.0 * a.velocity_limit * dt_ / rad_per_count_(i)) + 2.0;
      if (!(x < kMaxCountMagnitude)) {
        std::ostringstream m;
        m.precision(12);
        m << p << "velocity_limit = " << a.velocity_limit
          << " is invalid: the derived encoder jump limit 4 · velocity_limit · dt · cpr · N / 2π + 2 = " << x
          << " counts must be < 2^62 (lower velocity_limit or set encoder_max_jump)";
        throw ConfigError(m.str());
      }
      jump = static_cast<std::int64_t>(x);
    }
    if (a.encoder_count_modulus != 0 && !((a.encoder_count_modulus - 1) / 2 >= jump)) {
      std::ostringstream m;
      m << p << "encoder_count_modulus = " << a.encoder_count_modulus << " is invalid: must be > 2 x the per-tick jump limit ("
        << 2 * jump << " counts), or wrapped differences are ambiguous";
      throw ConfigError(m.str());
    }
    max_jump_[static_cast<std::size_t>(i)] = jump;
    reference_inertia_(i) = detail::axis_inertia(model_, i, config_.velocity_gain_reference_theta2);
    i2t_trip_(i) = (a.current_limit * a.current_limit - a.continuous_current * a.continuous_current) * a.i2t_time;
  }
  reset(JointVec<>::Constant(std::numeric_limits<double>::quiet_NaN()));  // position unknown until the first reading
}

inline void Servo::reset(const JointVec<>& q_link) noexcept {
  std::uint32_t keep = 0;
  std::array<std::uint32_t, kNumJoints> keep_axis{};
  constexpr auto kI2t = static_cast<std::uint32_t>(ServoFault::I2t);
  for (int i = 0; i < kNumJoints; ++i) {
    const auto u = static_cast<std::size_t>(i);
    AxisState& s = axes_[u];
    s.bank.reset(0.0);
    if (std::isfinite(q_link(1))) s.bank.update(q_link(1));
    s.vel_integral = s.cur_integral = s.cur_integral_d = s.velocity = s.velocity_cmd = 0.0;
    s.current_ref = s.current_ff = 0.0;
    // s.i2t is a thermal estimate of the motor: kept (it cools on the measured current every tick).
    s.reset_ref_valid = std::isfinite(q_link(i));
    s.reset_ref = s.reset_ref_valid ? link_to_counts(i, q_link(i)) : 0;
    s.prev_raw = s.position = s.outer_position = s.reset_ref;
    s.ref_saturation = 0;
    s.pi_clamped = false;
    if ((axis_faults_[u] & kI2t) != 0u && s.i2t >= config_.axes[u].i2t_reset_level * i2t_trip_(i)) {
      keep |= kI2t;
      keep_axis[u] = kI2t;
    }
  }
  faults_ = keep;
  axis_faults_ = keep_axis;
  gain_scale_.setOnes();
  tick_ = 0;
  first_ = true;
}

inline void Servo::safe_state(ServoOutput* out) noexcept {
  for (auto& s : axes_) {
    s.vel_integral = s.cur_integral = s.cur_integral_d = 0.0;
    s.current_ref = s.current_ff = 0.0;
    s.bank.reset(0.0);
  }
  out->voltage_q.setZero();
  out->voltage_d.setZero();
  out->current_ref.setZero();
  out->current_ff.setZero();
  out->velocity_command.setZero();
  out->velocity_integral.setZero();
  out->saturated = false;     // nothing is being clamped: the power stage is off
  out->pwm_enabled = false;   // gates off: open-circuit windings (see ServoOutput::pwm_enabled)
}

inline ServoOutput Servo::step(const ServoInput& in) noexcept {
  ServoOutput out;
  const ServoConfig& c = config_;
  std::uint32_t f = 0;
  std::array<std::uint32_t, kNumJoints> af{};
  const auto trip = [&](int axis, ServoFault bit) {
    f |= static_cast<std::uint32_t>(bit);
    if (axis >= 0) af[static_cast<std::size_t>(axis)] |= static_cast<std::uint32_t>(bit);
  };

  // --- inputs
  const TrajectorySample& sp = in.setpoint;
  const bool sp_finite = sp.q.allFinite() && sp.v.allFinite() && sp.a.allFinite();
  for (int i = 0; i < kNumJoints; ++i) {
    const bool cur_ok = c.current_input == CurrentInput::PhaseCurrents
                            ? std::isfinite(in.phase_currents[static_cast<std::size_t>(i)][0]) &&
                                  std::isfinite(in.phase_currents[static_cast<std::size_t>(i)][1])
                            : std::isfinite(in.current_q(i));
    if (!cur_ok || !sp_finite) trip(i, ServoFault::NonFiniteInput);
  }
  if (!std::isfinite(in.bus_voltage)) trip(-1, ServoFault::NonFiniteInput);
  else if (in.bus_voltage < c.bus_voltage_min || in.bus_voltage > c.bus_voltage_max) trip(-1, ServoFault::BusVoltage);

  // --- encoder: differences without overflow (saturated for absolute counts, modular for a wrapping
  // counter), position accumulated in int64 when wrapping.
  JointVec<> q;
  for (int i = 0; i < kNumJoints; ++i) {
    const auto u = static_cast<std::size_t>(i);
    AxisState& s = axes_[u];
    const std::int64_t raw = in.encoder_counts[u];
    const std::int64_t mod = c.axes[u].encoder_count_modulus;
    const std::int64_t mj = max_jump_[u];
    const auto diff = [mod](std::int64_t a, std::int64_t b) {
      return mod > 0 ? detail::wrapped_count_diff(a, b, mod) : detail::saturating_count_diff(a, b);
    };
    bool bad = !in.encoder_ok[u];
    if (first_) {
      // After reset(): check the reading against the expected position (if any); with a modulus that
      // position also selects the turn.
      std::int64_t pos = raw;
      if (mod > 0) {
        pos = raw % mod;
        if (pos < 0) pos += mod;
      }
      if (s.reset_ref_valid) {
        const std::int64_t d = diff(raw, s.reset_ref);
        if (d > mj || d < -mj) bad = true;
        if (mod > 0) pos = detail::wrapping_count_add(s.reset_ref, d);
      }
      s.position = s.outer_position = pos;
    } else {
      const std::int64_t d = diff(raw, s.prev_raw);
      if (d > mj || d < -mj) bad = true;
      s.position = mod > 0 ? detail::wrapping_count_add(s.position, d) : raw;
    }
    if (bad) trip(i, ServoFault::EncoderFault);
    s.prev_raw = raw;
    q(i) = counts_to_link(i, s.position);
  }
  first_ = false;
  out.position = q;
  out.posture = q(1);

  // --- outer loops (position P, velocity PI, filter bank, DFF) every k-th tick
  const bool outer = tick_ == 0;
  tick_ = (tick_ + 1) % c.outer_loop_divider;
  const double Td = dt_ * c.outer_loop_divider;
  JointVec<> i_ff = JointVec<>::Zero();
  if (outer && c.dff_enabled && sp_finite) {
    i_ff = feedforward_current<double>(model_, sp.q, sp.v, sp.a, c.dff_coulomb_width);  // eq. (25)
    if (!i_ff.allFinite()) i_ff.setZero();
  }
  if (outer && c.velocity_gain_scheduling) {
    for (int i = 0; i < kNumJoints; ++i) {
      gain_scale_(i) =
          detail::velocity_gain_scale_from_inertia(detail::axis_inertia(model_, i, q(1)), reference_inertia_(i));
    }
  }
  out.velocity_gain_scale = gain_scale_;
  // FilterUpdate::Incremental: of the two banks (same θ2), the one holding the stalest slot reloads it.
  int filter_axis = -1;
  if (outer && c.filters_enabled && c.filter_update == FilterUpdate::Incremental)
    filter_axis = axes_[0].bank.staleness(q(1)) >= axes_[1].bank.staleness(q(1)) ? 0 : 1;
  for (int i = 0; i < kNumJoints; ++i) {
    AxisState& s = axes_[static_cast<std::size_t>(i)];
    const AxisServoConfig& a = c.axes[static_cast<std::size_t>(i)];
    const double e_q = sp_finite ? sp.q(i) - q(i) : 0.0;
    out.following_error(i) = e_q;
    if (std::abs(e_q) > a.following_error_limit) trip(i, ServoFault::FollowingError);
    if (outer) {
      const double v_raw =
          static_cast<double>(detail::saturating_count_diff(s.position, s.outer_position)) * rad_per_count_(i) / Td;
      s.outer_position = s.position;
      if (a.velocity_filter_cutoff > 0.0) {
        const double alpha = 1.0 - std::exp(-detail::kTwoPi * a.velocity_filter_cutoff * Td);
        s.velocity += alpha * (v_raw - s.velocity);
      } else {
        s.velocity = v_raw;
      }
      if (std::abs(s.velocity) > a.velocity_limit) trip(i, ServoFault::OverVelocity);
      // Position P + velocity feedforward.
      double v_cmd = a.position_gain * e_q + (c.velocity_ff_enabled && sp_finite ? sp.v(i) : 0.0);
      v_cmd = std::clamp(v_cmd, -a.velocity_command_limit, a.velocity_command_limit);
      s.velocity_cmd = v_cmd;
      // Velocity PI with clamp + conditional integration.
      const double e_v = v_cmd - s.velocity;
      const double p_term = gain_scale_(i) * a.velocity_gain * e_v;
      double i_pi = p_term + s.vel_integral;
      // Saturated upward / downward: the PI output itself, or the final i_ref on the last cycle.
      const bool sat_hi = i_pi >= a.current_limit || s.ref_saturation > 0;
      const bool sat_lo = i_pi <= -a.current_limit || s.ref_saturation < 0;
      if (!((sat_hi && e_v > 0.0) || (sat_lo && e_v < 0.0))) {
        s.vel_integral += gain_scale_(i) * a.velocity_integral_gain * e_v * Td;
        s.vel_integral = std::clamp(s.vel_integral, -a.current_limit, a.current_limit);
      }
      const double i_pi_unclamped = p_term + s.vel_integral;
      i_pi = std::clamp(i_pi_unclamped, -a.current_limit, a.current_limit);
      s.pi_clamped = i_pi != i_pi_unclamped;
      // Filter bank on the current command, scheduled on the measured θ2.
      double i_fb = i_pi;
      if (c.filters_enabled) {
        if (c.filter_update == FilterUpdate::EveryTick) s.bank.update(q(1));
        else if (i == filter_axis) s.bank.update_incremental(q(1), c.filter_update_threshold);
        i_fb = s.bank.step(i_pi);
      }
      s.current_ff = i_ff(i);
      const double i_ref = i_fb + s.current_ff;
      s.current_ref = std::clamp(i_ref, -a.current_limit, a.current_limit);
      s.ref_saturation = i_ref > a.current_limit ? 1 : (i_ref < -a.current_limit ? -1 : 0);
    }
    out.velocity_estimate(i) = s.velocity;
    out.velocity_command(i) = s.velocity_cmd;
    out.velocity_integral(i) = s.vel_integral;
    out.current_ff(i) = s.current_ff;
    out.current_ref(i) = s.current_ref;
    if (s.ref_saturation != 0 || s.pi_clamped) out.saturated = true;
  }

  // --- current loop every tick
  const double v_max = (std::isfinite(in.bus_voltage) ? std::max(in.bus_voltage, 0.0) : 0.0) * c.voltage_limit_factor;
  for (int i = 0; i < kNumJoints; ++i) {
    AxisState& s = axes_[static_cast<std::size_t>(i)];
    const AxisServoConfig& a = c.axes[static_cast<std::size_t>(i)];
    // Measured currents: q axis directly, or phase currents through Clarke (amplitude-invariant)
    // and Park with θe = p · θ_motor + offset from the encoder.
    double i_q = 0.0, i_d = 0.0;
    const bool phase = c.current_input == CurrentInput::PhaseCurrents;
    if (phase) {
      const auto& ph = in.phase_currents[static_cast<std::size_t>(i)];
      const double ia = std::isfinite(ph[0]) ? ph[0] : 0.0, ib = std::isfinite(ph[1]) ? ph[1] : 0.0;
      const std::int64_t cpr = a.encoder_counts_per_rev;
      std::int64_t rem = s.position % cpr;  // motor angle from the (unwrapped) measured position
      if (rem < 0) rem += cpr;
      const double th_m = detail::kTwoPi * static_cast<double>(rem) / static_cast<double>(cpr);
      const double th_e = std::fmod(a.pole_pairs * th_m + a.electrical_offset, detail::kTwoPi);
      const double i_alpha = ia, i_beta = (ia + 2.0 * ib) * 0.57735026918962576451;
      const double ce = std::cos(th_e), se = std::sin(th_e);
      i_d = i_alpha * ce + i_beta * se;
      i_q = -i_alpha * se + i_beta * ce;
      out.electrical_angle(i) = th_e;
    } else {
      i_q = std::isfinite(in.current_q(i)) ? in.current_q(i) : 0.0;
    }
    if (!std::isfinite(i_q) || !std::isfinite(i_d)) {  // finite phase currents near 1e308 overflow Clarke
      trip(i, ServoFault::NonFiniteInput);
      i_q = i_d = 0.0;
    }
    out.current_q_measured(i) = i_q;
    out.current_d_measured(i) = i_d;
    const double i_mag2 = i_q * i_q + i_d * i_d;
    if (i_mag2 > a.overcurrent_limit * a.overcurrent_limit) trip(i, ServoFault::OverCurrent);
    // i²t against the continuous rating: heats at i² − Ic², cools at Ic² − i² (E ≥ 0); runs in every
    // state, faulted or not, on the measured current.
    const double Ic2 = a.continuous_current * a.continuous_current;
    const double E_max = i2t_trip_(i);
    // Clamped to kI2tStateCap · E_max: an infinite i² (a 1e200 A sample squares to +inf) saturates
    // the estimate instead of latching it at +inf forever.
    const double E_next = s.i2t + (i_mag2 - Ic2) * dt_;
    s.i2t = E_next <= kI2tStateCap * E_max ? std::max(0.0, E_next) : kI2tStateCap * E_max;
    out.i2t_level(i) = s.i2t / E_max;
    if (s.i2t > E_max) trip(i, ServoFault::I2t);
    const double omega_motor = s.velocity * model_.ratio()(i);
    // dq cross-coupling feedforward (class comment): u_d,ff = −ωe L i_q, u_q,ff = +ωe L i_d. Measured
    // currents rather than the references (i_d,ref = 0, i_ref): the coupling voltage the machine produces is
    // ωe L times the current that actually flows, so the measured form cancels it also while i_q lags a step
    // of i_ref (the reference form would inject −ωe L i_ref at once, an i_d pulse of the opposite sign) and
    // while the voltage clamp keeps i_q off i_ref. What is left is the one-tick hold, ≈ ωe L Δi_q / 2 per
    // tick. Measured on a 3 A q step at ωe = 300 rad/s (Servo.DqDecouplingCutsTheIdExcursionOfAQCurrentStepAtSpeed):
    // peak i_d 0.010 A with this form, 0.053 A with the reference form, 0.132 A without decoupling. Noise
    // gain ωe L (1.8 Ω at ωe = 300 rad/s, 6 mH) stays small beside Kcp (37.7 V/A).
    double u_dff = 0.0, u_qff = 0.0;
    if (phase && c.dq_decoupling) {
      const double wL = a.pole_pairs * omega_motor * a.inductance;  // ωe L [Ω]
      u_dff = -wL * i_q;
      u_qff = wL * i_d;
    }
    // d-axis PI to i_d = 0 (phase-current input only); it has priority on the voltage vector. The
    // feedforward is inside the clamp and the conditional-integration test.
    double u_d = 0.0;
    if (phase) {
      const double e_d = -i_d;
      const double pd = a.current_gain * e_d;
      const double ud_un = pd + s.cur_integral_d + u_dff;
      if (!((ud_un >= v_max && e_d > 0.0) || (ud_un <= -v_max && e_d < 0.0))) {
        s.cur_integral_d = std::clamp(s.cur_integral_d + a.current_integral_gain * e_d * dt_, -v_max, v_max);
      }
      const double ud = pd + s.cur_integral_d + u_dff;
      u_d = std::clamp(ud, -v_max, v_max);
      if (u_d != ud) out.saturated = true;
    }
    const double vq_max = std::sqrt(std::max(0.0, v_max * v_max - u_d * u_d));
    const double e_i = s.current_ref - i_q;
    const double u_dec = (c.back_emf_decoupling ? a.back_emf_constant * omega_motor : 0.0) + u_qff;
    const double p_term = a.current_gain * e_i;
    const double u_unclamped = p_term + s.cur_integral + u_dec;
    const bool sat_hi = u_unclamped >= vq_max, sat_lo = u_unclamped <= -vq_max;
    if (!((sat_hi && e_i > 0.0) || (sat_lo && e_i < 0.0))) {
      s.cur_integral += a.current_integral_gain * e_i * dt_;
      s.cur_integral = std::clamp(s.cur_integral, -v_max, v_max);
    }
    const double u = p_term + s.cur_integral + u_dec;
    const double u_c = std::clamp(u, -vq_max, vq_max);
    if (u_c != u) out.saturated = true;
    out.voltage_q(i) = u_c;
    out.voltage_d(i) = u_d;
  }

  // --- faults latch; safe state; never NaN out
  if (!out.voltage_q.allFinite() || !out.voltage_d.allFinite() || !out.current_ref.allFinite())
    trip(-1, ServoFault::NonFiniteInput);
  faults_ |= f;
  for (int i = 0; i < kNumJoints; ++i) axis_faults_[static_cast<std::size_t>(i)] |= af[static_cast<std::size_t>(i)];
  out.faults = faults_;
  out.axis_faults = axis_faults_;
  out.pwm_enabled = true;
  if (faults_ != 0u) safe_state(&out);
  if (!out.velocity_estimate.allFinite()) out.velocity_estimate.setZero();
  if (!out.following_error.allFinite()) out.following_error.setZero();
  return out;
}

}  // namespace legacy
}  // namespace ddscara
