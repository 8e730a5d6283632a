// Plant configuration: the paper preset, the rigid preset, validation, the plant's own robot
// parameters (see include/ddscara/sim/plant.hpp and docs/sim.md, "Plant preset").
#include <ddscara/sim/plant.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

namespace ddscara::sim {

const char* to_string(SimStatus s) noexcept {
  switch (s) {
    case SimStatus::Ok: return "Ok";
    case SimStatus::TooMuchWork: return "TooMuchWork";
    case SimStatus::TooMuchAccuracy: return "TooMuchAccuracy";
    case SimStatus::ErrorTestFailure: return "ErrorTestFailure";
    case SimStatus::ConvergenceFailure: return "ConvergenceFailure";
    case SimStatus::RhsFailure: return "RhsFailure";
    case SimStatus::NonFiniteInput: return "NonFiniteInput";
    case SimStatus::SolverError: return "SolverError";
  }
  return "Unknown";
}

// ---- configuration ---------------------------------------------------------------------------

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;
}

PlantConfig PlantConfig::paper_default(const ScaraModel& robot) {
  // Assumptions (docs/sim.md, "Plant preset"): the dominant compliance of each direct-drive axis
  // sits between the motor's rotor side and the rest of the arm (Fig. 6, the "reducer" being the
  // structure on the rotor side of the compliance). Shoulder: ΔJ = 0.05 kg·m² of axis 0's diagonal
  // inertia is on the motor side (rotor, hub, flange and the proximal link structure up to the
  // compliance). Elbow: only the rotor's flange, ΔJ = 0.001 kg·m², so the motor side of axis 1 is
  // 0.0018 kg·m² against 0.072 kg·m² in all: a direct drive's small motor-to-load inertia ratio
  // (1 : 40), which is what makes it resonance-prone (Section I). Above the elbow resonance the
  // velocity loop then sees only that motor-side inertia, its gain rises 40-fold and, with the
  // drive's sampling and current-loop lags, the unfiltered loop is unstable (docs/sim.md). A
  // flexible mounting (J_B = 1 kg·m²) sits under the shoulder motor. The three stiffnesses were
  // fitted (scipy least squares on the undamped eigenproblem of this model, docs/sim.md) so that
  // at θ2 = 47° the flexible modes are 20 Hz (base), 74 Hz (shoulder) and 272 Hz (elbow), the
  // dominant resonances of Fig. 13; with θ2 the shoulder mode moves over 71...80 Hz and the elbow
  // mode over 265...281 Hz. Modal damping ratio 3 % (assumption). Values are for paper_ddscara();
  // other arms need their own fit (the preset is still valid, only the frequencies move).
  PlantConfig c;
  const double zeta = 0.03;
  c.joints[0].transferred_inertia = 0.05;   // [kg·m²]
  c.joints[1].transferred_inertia = 0.001;  // [kg·m²]
  c.joints[0].stiffness = 7926.96;          // [N·m/rad] -> 74 Hz at θ2 = 47°
  c.joints[1].stiffness = 4878.26;          // [N·m/rad] -> 272 Hz
  c.voltage_delay_ticks = 1;
  for (int j = 0; j < 2; ++j) {
    auto& jc = c.joints[static_cast<std::size_t>(j)];
    const double N = robot.ratio()(j);
    const double Jm = robot.rotor_inertia()(j) * N * N + jc.transferred_inertia;
    jc.damping = 2.0 * zeta * std::sqrt(jc.stiffness * Jm);
  }
  c.base.enabled = true;
  c.base.inertia = 1.0;                                            // [kg·m²], assumption
  c.base.stiffness = std::pow(kTwoPi * 20.0, 2) * c.base.inertia;  // 20 Hz (15791 N·m/rad)
  c.base.damping = 2.0 * zeta * std::sqrt(c.base.stiffness * c.base.inertia);
  return c;
}

PlantConfig PlantConfig::rigid() {
  PlantConfig c;
  for (auto& j : c.joints) j.compliant = false;
  c.base.enabled = false;
  return c;
}

template <bool Throw>
bool PlantConfig::validate(std::string* why) const {
  ddscara::detail::FieldChecker<Throw> c(why);
  const auto fin = [](double v) { return std::isfinite(v); };
  for (int i = 0; i < kNumJoints; ++i) {
    const JointCompliance& j = joints[static_cast<std::size_t>(i)];
    const std::string p = "PlantConfig.joints[" + std::to_string(i) + "].";
    c.require(fin(j.transferred_inertia) && j.transferred_inertia >= 0.0, p + "transferred_inertia",
              j.transferred_inertia, ">= 0 kg·m²");
    if (j.compliant) {
      c.require(fin(j.stiffness) && j.stiffness > 0.0, p + "stiffness", j.stiffness, "> 0 N·m/rad");
      c.require(fin(j.damping) && j.damping >= 0.0, p + "damping", j.damping, ">= 0 N·m·s/rad");
    }
    c.require(encoder_counts_per_rev[static_cast<std::size_t>(i)] > 0,
              "PlantConfig.encoder_counts_per_rev[" + std::to_string(i) + "]",
              static_cast<double>(encoder_counts_per_rev[static_cast<std::size_t>(i)]), "> 0");
    c.require(fin(current_offset(i)), "PlantConfig.current_offset[" + std::to_string(i) + "]", current_offset(i),
              "finite");
  }
  if (base.enabled) {
    c.require(fin(base.inertia) && base.inertia > 0.0, "PlantConfig.base.inertia", base.inertia, "> 0 kg·m²");
    c.require(fin(base.stiffness) && base.stiffness > 0.0, "PlantConfig.base.stiffness", base.stiffness,
              "> 0 N·m/rad");
    c.require(fin(base.damping) && base.damping >= 0.0, "PlantConfig.base.damping", base.damping, ">= 0 N·m·s/rad");
  }
  c.require(fin(coulomb_width) && coulomb_width > 0.0, "PlantConfig.coulomb_width", coulomb_width,
            "> 0 rad/s (tanh smoothing of the Coulomb sign)");
  c.require(fin(friction_scale) && friction_scale >= 0.0, "PlantConfig.friction_scale", friction_scale, ">= 0");
  c.require(fin(payload_mass_scale) && payload_mass_scale >= 0.0, "PlantConfig.payload_mass_scale",
            payload_mass_scale, ">= 0");
  c.require(fin(current_noise_std) && current_noise_std >= 0.0, "PlantConfig.current_noise_std", current_noise_std,
            ">= 0 A");
  c.require(fin(rtol) && rtol > 0.0 && rtol < 1e-2, "PlantConfig.rtol", rtol, "in (0, 1e-2)");
  c.require(fin(atol_position) && atol_position > 0.0, "PlantConfig.atol_position", atol_position, "> 0 rad");
  c.require(fin(atol_velocity) && atol_velocity > 0.0, "PlantConfig.atol_velocity", atol_velocity, "> 0 rad/s");
  c.require(fin(atol_current) && atol_current > 0.0, "PlantConfig.atol_current", atol_current, "> 0 A");
  c.require(voltage_delay_ticks >= 0 && voltage_delay_ticks <= kMaxVoltageDelayTicks, "PlantConfig.voltage_delay_ticks",
            static_cast<double>(voltage_delay_ticks), "in [0, " + std::to_string(kMaxVoltageDelayTicks) + "] ticks");
  c.require(max_steps_per_tick > 0, "PlantConfig.max_steps_per_tick", static_cast<double>(max_steps_per_tick),
            "> 0");
  c.require(fixed_substeps >= 1 && fixed_substeps <= 1000, "PlantConfig.fixed_substeps",
            static_cast<double>(fixed_substeps), "in [1, 1000]");
  c.require(static_cast<int>(integrator) >= 0 && static_cast<int>(integrator) <= static_cast<int>(Integrator::Auto),
            "PlantConfig.integrator", static_cast<double>(static_cast<int>(integrator)),
            "in [0, 5] (ArkodeDirk, ArkodeErk, CvodeBdf, FixedRk4, ArkodeRk4Fixed, Auto)");
  return c.ok();
}
template bool PlantConfig::validate<true>(std::string*) const;
template bool PlantConfig::validate<false>(std::string*) const;

RobotParams plant_params(const RobotParams& robot, const PlantConfig& config) {
  config.validate<true>();
  RobotParams p = robot;
  p.payload.mass *= config.payload_mass_scale;
  p.payload.inertia *= config.payload_mass_scale;
  for (auto& j : p.joints) {
    j.viscous *= config.friction_scale;
    j.coulomb *= config.friction_scale;
  }
  return p;
}

}  // namespace ddscara::sim
