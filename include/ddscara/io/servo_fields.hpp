#pragma once
//! The fields of ServoConfig and of the structs inside it (ConfigFields, config_fields.hpp): what a
//! servo file holds, what the TOML reader accepts and the writer writes (sorted by key), and what
//! pickling carries. A new ServoConfig / AxisServoConfig field needs one line here (key, member,
//! file comment with its unit); the reader, the writer, pickling and the Python to_dict follow.
//! Posture schedules are not field lists: a table {mode, knots} (or {mode = "Polynomial",
//! coefficients, theta_min, theta_max}), read and written by servo_file.cpp.

#include <ddscara/core/biquad.hpp>
#include <ddscara/core/elastic_feedforward.hpp>
#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/posture_schedule.hpp>
#include <ddscara/servo/servo.hpp>
#include <ddscara/io/config_fields.hpp>

#include <array>
#include <string_view>
#include <tuple>
#include <utility>

namespace ddscara {

template <>
struct EnumNames<FilterType> {
  static constexpr std::array<std::pair<std::string_view, FilterType>, 3> values{
      {{"LowPass", FilterType::LowPass}, {"Notch", FilterType::Notch}, {"Biquad", FilterType::Biquad}}};
};
template <>
struct EnumNames<ScheduleMode> {
  static constexpr std::array<std::pair<std::string_view, ScheduleMode>, 3> values{
      {{"Constant", ScheduleMode::Constant}, {"Pchip", ScheduleMode::Pchip}, {"Polynomial", ScheduleMode::Polynomial}}};
};
template <>
struct EnumNames<CurrentInput> {
  static constexpr std::array<std::pair<std::string_view, CurrentInput>, 2> values{
      {{"QAxis", CurrentInput::QAxis}, {"PhaseCurrents", CurrentInput::PhaseCurrents}}};
};
template <>
struct EnumNames<FilterUpdate> {
  static constexpr std::array<std::pair<std::string_view, FilterUpdate>, 2> values{
      {{"Incremental", FilterUpdate::Incremental}, {"EveryTick", FilterUpdate::EveryTick}}};
};

template <>
struct EnumNames<DffModel> {
  static constexpr std::array<std::pair<std::string_view, DffModel>, 2> values{
      {{"Rigid", DffModel::Rigid}, {"Elastic", DffModel::Elastic}}};
};

//! File comments of a posture schedule's keys.
inline constexpr std::string_view kScheduleModeComment =
    "\"Constant\" (first knot's parameters everywhere) or \"Pchip\" (monotone cubic in θ2)";
inline constexpr std::string_view kScheduleKnotsComment =
    "rows: theta2 [rad], wz [rad/s], xz [-], wp [rad/s], xp [-] (eq. 24)";

template <>
struct ConfigFields<BiquadParams> {
  static constexpr std::string_view name = "BiquadParams";
  static constexpr auto fields = std::make_tuple(
      field("wz", &BiquadParams::wz, "ωz [rad/s]"), field("xz", &BiquadParams::xz, "ξz [-]"),
      field("wp", &BiquadParams::wp, "ωp [rad/s]"), field("xp", &BiquadParams::xp, "ξp [-]"));
};

template <>
struct ConfigFields<FilterSlotConfig> {
  static constexpr std::string_view name = "FilterSlotConfig";
  static constexpr auto fields = std::make_tuple(
      field("enabled", &FilterSlotConfig::enabled), field("type", &FilterSlotConfig::type),
      field("schedule", &FilterSlotConfig::schedule, "posture schedule of the filter parameters over θ2"));
};

template <>
struct ConfigFields<FilterBankConfig> {
  static constexpr std::string_view name = "FilterBankConfig";
  static constexpr auto fields = std::make_tuple(field(
      "slots", &FilterBankConfig::slots, "one table per filter slot, in the order they run; enabled = false skips a slot"));
};

template <>
struct ConfigFields<AxisServoConfig> {
  using A = AxisServoConfig;
  static constexpr std::string_view name = "AxisServoConfig";
  static constexpr auto fields = std::make_tuple(
      field("position_gain", &A::position_gain, "Kpp [1/s]"),
      field("velocity_command_limit", &A::velocity_command_limit, "[rad/s]"),
      field("velocity_gain", &A::velocity_gain, "Kvp [A/(rad/s)]"),
      field("velocity_integral_gain", &A::velocity_integral_gain, "Kvi [A/rad]"),
      field("velocity_filter_cutoff", &A::velocity_filter_cutoff, "[Hz], 0 = off"),
      field("filters", &A::filters, "the axis's filter bank: the slots below run in series (eq. 24)"),
      field("current_limit", &A::current_limit, "[A]"),
      field("current_gain", &A::current_gain, "Kcp [V/A]"),
      field("current_integral_gain", &A::current_integral_gain, "Kci [V/(A·s)]"),
      field("back_emf_constant", &A::back_emf_constant, "Ke, motor side [V·s/rad]"),
      field("inductance", &A::inductance,
            "L of the dq decoupling ωe L i [H] (> 0 when used: PhaseCurrents and dq_decoupling)"),
      field("pole_pairs", &A::pole_pairs, "p, for the Park transform"),
      field("electrical_offset", &A::electrical_offset, "θe at motor angle 0 [rad]"),
      field("encoder_counts_per_rev", &A::encoder_counts_per_rev, "motor side"),
      field("encoder_max_jump", &A::encoder_max_jump, "[counts/tick], 0 = derived"),
      field("encoder_count_modulus", &A::encoder_count_modulus,
            "the counter wraps modulo this [counts]; 0 = absolute counts (no wrap)"),
      field("following_error_limit", &A::following_error_limit, "[rad]"),
      field("velocity_limit", &A::velocity_limit, "link side [rad/s]"),
      field("overcurrent_limit", &A::overcurrent_limit, "[A]"),
      field("continuous_current", &A::continuous_current, "i²t rating [A]"),
      field("i2t_time", &A::i2t_time, "time allowed at current_limit [s]"),
      field("i2t_reset_level", &A::i2t_reset_level,
            "reset() clears a latched I2t fault only below this fraction of the trip level [-]"));
};

template <>
struct ConfigFields<ElasticJointModel> {
  using J = ElasticJointModel;
  static constexpr std::string_view name = "ElasticJointModel";
  static constexpr auto fields = std::make_tuple(
      field("stiffness", &J::stiffness, "K_S [N·m/rad]"), field("damping", &J::damping, "K_CV [N·m·s/rad]"),
      field("transferred_inertia", &J::transferred_inertia, "ΔJ on the motor side of the compliance [kg·m²]"));
};

template <>
struct ConfigFields<ElasticBaseModel> {
  using B = ElasticBaseModel;
  static constexpr std::string_view name = "ElasticBaseModel";
  static constexpr auto fields = std::make_tuple(
      field("enabled", &B::enabled, "false: rigid ground"), field("inertia", &B::inertia, "J_B [kg·m²]"),
      field("stiffness", &B::stiffness, "K_B [N·m/rad]"), field("damping", &B::damping, "D_B [N·m·s/rad]"));
};

template <>
struct ConfigFields<ElasticFeedforwardConfig> {
  using E = ElasticFeedforwardConfig;
  static constexpr std::string_view name = "ElasticFeedforwardConfig";
  static constexpr auto fields = std::make_tuple(
      field("joints", &E::joints, "one table per joint: the transmission the elastic feedforward assumes (eq. 23)"),
      field("base", &E::base, "the flexible mounting under the shoulder motor"),
      field("reference_filter_cutoff", &E::reference_filter_cutoff,
            "[Hz], 0 = the setpoint's own jerk and snap (C4 reference); > 0 = derived by a 2nd-order filter"));
};

template <>
struct ConfigFields<ServoConfig> {
  using S = ServoConfig;
  static constexpr std::string_view name = "ServoConfig";
  static constexpr auto fields = std::make_tuple(
      field("current_loop_rate", &S::current_loop_rate, "f_cur [Hz]"),
      field("outer_loop_divider", &S::outer_loop_divider, "k: outer loops at f_cur / k"),
      field("axes", &S::axes, "one table per axis, in order: axis 0 (shoulder), axis 1 (elbow)"),
      field("bus_voltage_nominal", &S::bus_voltage_nominal, "[V]"),
      field("bus_voltage_min", &S::bus_voltage_min, "[V]"),
      field("bus_voltage_max", &S::bus_voltage_max, "[V]"),
      field("voltage_limit_factor", &S::voltage_limit_factor, "|u| <= factor · Vdc"),
      field("dff_enabled", &S::dff_enabled, "dynamics feedforward, eq. (25)"),
      field("velocity_ff_enabled", &S::velocity_ff_enabled),
      field("back_emf_decoupling", &S::back_emf_decoupling),
      field("dq_decoupling", &S::dq_decoupling,
            "u_d -= ωe L i_q, u_q += ωe L i_d (measured currents) [bool]; PhaseCurrents only"),
      field("filters_enabled", &S::filters_enabled),
      field("filter_update", &S::filter_update,
            "FilterUpdate.Incremental (default: at most one scheduled slot of the two banks per tick, the "
            "stalest) or EveryTick"),
      field("filter_update_threshold", &S::filter_update_threshold,
            "Incremental: theta2 change that triggers a slot reload [rad], [0, 0.01]"),
      field("dff_coulomb_width", &S::dff_coulomb_width, "[rad/s]"),
      field("dff_model", &S::dff_model,
            "\"Rigid\" (eq. 25 on the link reference) or \"Elastic\" (motor-side references θL + δ and the "
            "compliant-model current)"),
      field("dff_elastic", &S::dff_elastic, "parameters of dff_model = \"Elastic\""),
      field("current_input", &S::current_input,
            "\"QAxis\" (the q-axis current) or \"PhaseCurrents\" (two phase currents, Park transform)"),
      field("velocity_gain_scheduling", &S::velocity_gain_scheduling, "scale Kvp, Kvi by J(θ2)/J(reference θ2)"),
      field("velocity_gain_reference_theta2", &S::velocity_gain_reference_theta2, "[rad]"),
      field("state_feedback_enabled", &S::state_feedback_enabled,
            "observer-based vibration-damping state feedback (paper arm's table, 20 kHz, divider 1)"),
      field("payload_estimation", &S::payload_estimation, "estimate the payload mass online for the DFF [bool]"),
      field("payload_estimation_prior_weight", &S::payload_estimation_prior_weight,
            "weight of the model's payload mass [A²·s/kg²]"),
      field("payload_estimation_memory", &S::payload_estimation_memory, "excitation the estimate remembers [A²·s/kg²]"),
      field("payload_estimation_max_mass", &S::payload_estimation_max_mass, "clamp of the estimate [kg]"),
      field("payload_estimation_filter_cutoff", &S::payload_estimation_filter_cutoff,
            "low-pass on the estimator's regressor and residual [Hz], 0 = none"));
};

}  // namespace ddscara

// Every member of these structs is in its list (a new member needs its Field line above).
static_assert(ddscara::field_list_is_complete<ddscara::BiquadParams>(), "BiquadParams has a member that is not in its field list");
static_assert(ddscara::field_list_is_complete<ddscara::FilterSlotConfig>(), "FilterSlotConfig has a member that is not in its field list");
static_assert(ddscara::field_list_is_complete<ddscara::FilterBankConfig>(), "FilterBankConfig has a member that is not in its field list");
static_assert(ddscara::field_list_is_complete<ddscara::AxisServoConfig>(), "AxisServoConfig has a member that is not in its field list");
static_assert(ddscara::field_list_is_complete<ddscara::ElasticJointModel>(), "ElasticJointModel has a member that is not in its field list");
static_assert(ddscara::field_list_is_complete<ddscara::ElasticBaseModel>(), "ElasticBaseModel has a member that is not in its field list");
static_assert(ddscara::field_list_is_complete<ddscara::ElasticFeedforwardConfig>(), "ElasticFeedforwardConfig has a member that is not in its field list");
static_assert(ddscara::field_list_is_complete<ddscara::ServoConfig>(), "ServoConfig has a member that is not in its field list");
