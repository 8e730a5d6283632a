#pragma once
//! The fields of PlantConfig and of the structs inside it (ConfigFields, config_fields.hpp): what a
//! plant file holds, what the TOML reader accepts and the writer writes (sorted by key), and what
//! pickling carries. A new PlantConfig field needs one line here (key, member, file comment with
//! its unit); the reader, the writer, pickling and the Python to_dict follow. Only the struct
//! definitions of ddscara/sim/plant.hpp are used (no SUNDIALS).

#include <ddscara/io/config_fields.hpp>
#include <ddscara/sim/plant.hpp>

#include <array>
#include <string_view>
#include <tuple>
#include <utility>

namespace ddscara {

template <>
struct EnumNames<sim::Integrator> {
  using I = sim::Integrator;
  static constexpr std::array<std::pair<std::string_view, I>, 6> values{
      {{"ArkodeDirk", I::ArkodeDirk}, {"ArkodeErk", I::ArkodeErk}, {"CvodeBdf", I::CvodeBdf}, {"FixedRk4", I::FixedRk4},
       {"ArkodeRk4Fixed", I::ArkodeRk4Fixed}, {"Auto", I::Auto}}};
};

template <>
struct ConfigFields<sim::JointCompliance> {
  using J = sim::JointCompliance;
  static constexpr std::string_view name = "JointCompliance";
  static constexpr auto fields = std::make_tuple(
      field("compliant", &J::compliant, "false: rigid joint"), field("stiffness", &J::stiffness, "K_S [N·m/rad]"),
      field("damping", &J::damping, "K_CV [N·m·s/rad]"),
      field("transferred_inertia", &J::transferred_inertia,
            "ΔJ: part of M_kk on the motor side of the compliance [kg·m²]"));
};

template <>
struct ConfigFields<sim::BaseFlexibility> {
  using B = sim::BaseFlexibility;
  static constexpr std::string_view name = "BaseFlexibility";
  static constexpr auto fields =
      std::make_tuple(field("enabled", &B::enabled), field("inertia", &B::inertia, "J_B [kg·m²]"),
                      field("stiffness", &B::stiffness, "K_B [N·m/rad]"), field("damping", &B::damping, "D_B [N·m·s/rad]"));
};

template <>
struct ConfigFields<sim::PlantConfig> {
  using P = sim::PlantConfig;
  static constexpr std::string_view name = "PlantConfig";
  static constexpr auto fields = std::make_tuple(
      field("joints", &P::joints, "one table per joint, in order: axis 0 (shoulder), axis 1 (elbow)"),
      field("base", &P::base), field("coulomb_width", &P::coulomb_width, "[rad/s], motor side"),
      field("friction_scale", &P::friction_scale),
      field("payload_mass_scale", &P::payload_mass_scale, "plant payload / model payload"),
      field("encoder_counts_per_rev", &P::encoder_counts_per_rev),
      field("current_noise_std", &P::current_noise_std, "[A]"),
      field("current_offset", &P::current_offset, "[A], one value per axis"), field("noise_seed", &P::noise_seed),
      field("rtol", &P::rtol), field("atol_position", &P::atol_position, "[rad]"),
      field("atol_velocity", &P::atol_velocity, "[rad/s]"), field("atol_current", &P::atol_current, "[A]"),
      field("max_steps_per_tick", &P::max_steps_per_tick),
      field("integrator", &P::integrator,
            "Integrator; Auto (default): FixedRk4 if dt / fixed_substeps * spectral radius <= 1, else ArkodeDirk"),
      field("fixed_substeps", &P::fixed_substeps, "RK4 steps per servo tick of FixedRk4 / ArkodeRk4Fixed [1, 1000]"),
      field("reinit_every_tick", &P::reinit_every_tick), field("analytic_jacobian", &P::analytic_jacobian),
      field("voltage_delay_ticks", &P::voltage_delay_ticks,
            "ticks between sampling and the inverter applying the voltage (1: double-buffered PWM) [0, 4]"));
};

}  // namespace ddscara

// Every member of these structs is in its list (a new member needs its Field line above).
static_assert(ddscara::field_list_is_complete<ddscara::sim::JointCompliance>(), "JointCompliance has a member that is not in its field list");
static_assert(ddscara::field_list_is_complete<ddscara::sim::BaseFlexibility>(), "BaseFlexibility has a member that is not in its field list");
static_assert(ddscara::field_list_is_complete<ddscara::sim::PlantConfig>(), "PlantConfig has a member that is not in its field list");
