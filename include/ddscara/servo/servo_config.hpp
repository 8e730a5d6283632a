#pragma once
//! Not real-time: allocates (validate() builds std::string messages and throws ConfigError); configuration time.
//! Configuration of the two-axis servo: AxisServoConfig (one axis's gains, limits, filters, encoder),
//! CurrentInput, FilterUpdate and ServoConfig, with ServoConfig::validate. Configuration time, not the real-time
//! path: validate() builds its messages in std::string (allocates) and throws ConfigError naming field, value and
//! limit. ServoConfig::paper_default (the paper's design) is declared here and defined in
//! <ddscara/servo/paper_design.hpp>, which <ddscara/servo/servo.hpp> includes.

#include <ddscara/core/elastic_feedforward.hpp>
#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/robot_params.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/types.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <string>

namespace ddscara {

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
  //! Rigid: eq. (25) on the link reference, the position loop tracks the link reference. Elastic: the
  //! inverse compliant model (elastic_feedforward.hpp) gives the current and the motor-side position/rate
  //! references θL + δ, θ̇L + δ̇ that the position loop (and the following-error trip) then track.
  DffModel dff_model{DffModel::Rigid};
  ElasticFeedforwardConfig dff_elastic{};  ///< the compliance the Elastic model assumes (used only then)
  CurrentInput current_input{CurrentInput::QAxis};  ///< measurement used by the current loop
  //! Scale Kvp and Kvi of each axis by J(θ2) / J(velocity_gain_reference_theta2), the link-side
  //! inertia the axis sees with the other axis locked, J_i = A_ii of reflected_mass_matrix
  //! (M_ii + J_i N_i², eqs. 11-14), so the velocity-loop bandwidth stays constant over postures (the
  //! seed changes its loop gains with posture, Section III-B). Off by default.
  bool velocity_gain_scheduling{false};
  double velocity_gain_reference_theta2{0.82030474843733492};  ///< θ2 the gains were designed at [rad] (47°)
  //! Vibration-damping state feedback (state_feedback.hpp, docs/vibration.md): an observer of the base and both
  //! axes' rotor and link states and of an external torque on each link from the encoders and the measured
  //! currents, and a current-reference correction on both axes, both scheduled on θ2 from
  //! paper_state_feedback_table.hpp — designed for paper_ddscara() on the simulator's paper plant at 20 kHz
  //! (another arm needs its own table). Needs
  //! current_loop_rate = 20 kHz and outer_loop_divider = 1. Off by default.
  bool state_feedback_enabled{false};
  //! Estimate the payload mass online and use the estimate in the DFF, Rigid or Elastic (payload_estimator.hpp,
  //! docs/servo.md "Payload estimation"): recursive least squares of the measured q-axis currents on the
  //! feedforward's payload regressor, starting from the model's payload. Needs dff_enabled. Off by default.
  bool payload_estimation{false};
  //! How strongly the model's payload mass holds the estimate before the moves excite it: w of
  //! payload_estimator.hpp [A²·s/kg²], > 0. The default is 1 % of the Table-2 move's excitation on the paper arm
  //! (0.38 A²·s/kg²), so the data outweigh the prior within the first tenth of such a move.
  double payload_estimation_prior_weight{0.004};
  //! The excitation the estimate remembers [A²·s/kg²], > 0: older data are forgotten as new moves bring this
  //! much |y|² dt (about 2.6 Table-2 moves by default); nothing is forgotten at rest.
  double payload_estimation_memory{1.0};
  //! Clamp of the estimate [kg], > 0 and >= the model's payload mass.
  double payload_estimation_max_mass{20.0};
  //! The first-order low-pass on the estimator's regressor and residual [Hz], >= 0 (0 = none) and < 0.45 × the
  //! outer-loop rate (checked with payload_estimation). 10 Hz: below the slowest closed-loop mode of the paper arm (10-18 Hz), whose ringing would
  //! otherwise enter the estimate (docs/servo.md, "Payload estimation", measured 5-100 Hz).
  double payload_estimation_filter_cutoff{10.0};

  //! Checks every field. Throw = true: throws ConfigError naming field, value and limit.
  template <bool Throw>
  bool validate(std::string* why = nullptr) const;

  //! Gains for paper_ddscara() (or any model) by the design rule of docs/servo.md (defined in
  //! <ddscara/servo/paper_design.hpp>):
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

  //! Servo files (TOML, docs/config.md; include/ddscara/io/servo_file.hpp). Configuration time, defined in
  //! ddscara::io (link it to use them; the header-only core itself needs no TOML library). A file holds the
  //! changes to `base`; errors throw ConfigFileError naming the file, the key, the value and the limit.
  static ServoConfig load(const std::string& path, const ServoConfig& base);
  static ServoConfig load(const std::string& path);  ///< onto ServoConfig{}
  static ServoConfig from_toml(const std::string& text, const ServoConfig& base, const std::string& source = "<string>");
  static ServoConfig from_toml(const std::string& text);  ///< onto ServoConfig{}
  std::string to_toml(const std::string& header = "") const;  ///< every field, keys sorted, units in comments
  void save(const std::string& path, const std::string& header = "") const;  ///< to_toml, written atomically
};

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
  c.require(dff_model == DffModel::Rigid || dff_model == DffModel::Elastic, "ServoConfig.dff_model",
            static_cast<int>(dff_model), "0 (Rigid) or 1 (Elastic)");
  c.require(!state_feedback_enabled || (current_loop_rate == 20000.0 && outer_loop_divider == 1),
            "ServoConfig.state_feedback_enabled", state_feedback_enabled ? 1.0 : 0.0,
            "0 unless current_loop_rate = 20000 Hz and outer_loop_divider = 1 (the table's rate; current_loop_rate = " +
                std::to_string(current_loop_rate) + " Hz, outer_loop_divider = " + std::to_string(outer_loop_divider) + ")");
  c.require(!payload_estimation || dff_enabled, "ServoConfig.payload_estimation", payload_estimation ? 1.0 : 0.0,
            "0 unless dff_enabled (the estimate acts through the dynamics feedforward)");
  c.require(fin(payload_estimation_prior_weight) && payload_estimation_prior_weight > 0.0,
            "ServoConfig.payload_estimation_prior_weight", payload_estimation_prior_weight, "> 0 A²·s/kg²");
  c.require(fin(payload_estimation_memory) && payload_estimation_memory > 0.0, "ServoConfig.payload_estimation_memory",
            payload_estimation_memory, "> 0 A²·s/kg²");
  c.require(fin(payload_estimation_max_mass) && payload_estimation_max_mass > 0.0,
            "ServoConfig.payload_estimation_max_mass", payload_estimation_max_mass, "> 0 kg");
  if (!c.ok()) return false;
  const double f_outer = current_loop_rate / outer_loop_divider;
  c.require(!payload_estimation || (fin(payload_estimation_filter_cutoff) && payload_estimation_filter_cutoff >= 0.0 &&
                                    payload_estimation_filter_cutoff < kMaxFilterFrequencyRatio * f_outer),
            "ServoConfig.payload_estimation_filter_cutoff", payload_estimation_filter_cutoff,
            ">= 0 Hz and < 0.45 x outer loop rate (" + std::to_string(kMaxFilterFrequencyRatio * f_outer) + " Hz)");
  if (!c.ok()) return false;
  if (dff_model == DffModel::Elastic && !dff_elastic.validate<Throw>("ServoConfig.dff_elastic", f_outer, why))
    return false;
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

}  // namespace ddscara
