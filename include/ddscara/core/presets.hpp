#pragma once
//! Preset arms: the seed's direct-drive platform and a reducer SCARA with the same links.
//! Figures from Liu et al. 2024 Tables 3-4 where the paper gives them; every other figure is an
//! assumption documented in docs/model.md (section "Assumptions behind the presets").

#include <ddscara/core/robot_params.hpp>

#include <cmath>

namespace ddscara {

namespace detail {
constexpr double kDeg = 3.14159265358979323846 / 180.0;

//! Links, lumped bodies and limits shared by both presets (Table 3).
inline RobotParams paper_arm() {
  RobotParams p;
  JointParams& j0 = p.joints[0];
  JointParams& j1 = p.joints[1];
  j0.link_length = 0.2;    // Table 3
  j0.com_distance = 0.095; // Table 3
  j0.link_mass = 1.55;     // Table 3
  j0.link_inertia = 1.55 * 0.2 * 0.2 / 12.0;  // assumption: slender rod, m L² / 12
  j1.link_length = 0.2;    // Table 3
  j1.com_distance = 0.091; // Table 3
  j1.link_mass = 0.73;     // Table 3
  j1.link_inertia = 0.73 * 0.2 * 0.2 / 12.0;  // assumption: slender rod
  // Motor 2 (2.15 kg, Table 3) sits at the elbow; its stator turns with link 0.
  p.elbow_body = LumpedBody{2.15, 0.5 * 2.15 * 0.045 * 0.045};  // assumption: cylinder, r = 45 mm
  // Load 1.55 kg (Table 3) at the tool point.
  p.payload = LumpedBody{1.55, 0.0006};  // assumption: compact body, ~50 mm cube
  j0.position_min = -170.0 * kDeg;  // assumption: typical SCARA shoulder range
  j0.position_max = 170.0 * kDeg;
  j1.position_min = -150.0 * kDeg;  // assumption: typical SCARA elbow range
  j1.position_max = 150.0 * kDeg;
  return p;
}
}  // namespace detail

//! The seed's DDSCARA (N = 1): Tables 3 and 4, the embedded default robot.
inline RobotParams paper_ddscara() {
  RobotParams p = detail::paper_arm();
  JointParams& j0 = p.joints[0];
  JointParams& j1 = p.joints[1];
  j0.ratio = j1.ratio = 1.0;
  j0.torque_constant = 2.0;  // Table 4 [N·m/A_rms]
  j1.torque_constant = 0.7;  // Table 4
  j0.resistance = 0.69;      // Table 4 [Ω]
  j1.resistance = 0.83;      // Table 4
  j0.continuous_current = j1.continuous_current = 15.0;  // Table 3, servo driver [A]
  j0.peak_current = j1.peak_current = 30.0;              // Table 3, servo driver [A]
  j0.torque_limit = j0.torque_constant * j0.peak_current;  // 60 N·m
  j1.torque_limit = j1.torque_constant * j1.peak_current;  // 21 N·m
  j0.rotor_inertia = 0.004;   // assumption: rotor ring ~1 kg at r ~ 60 mm
  j1.rotor_inertia = 0.0008;  // assumption: smaller motor (2.15 kg)
  j0.viscous = 0.01;          // assumption [N·m·s/rad]
  j1.viscous = 0.005;
  j0.coulomb = 0.2;           // assumption [N·m]
  j1.coulomb = 0.1;
  j0.inductance = 6e-3;       // assumption [H]: τe = L/R ≈ 8.7 ms (many-turn torque motor, 1692 turns)
  j1.inductance = 4e-3;       // assumption: τe ≈ 4.8 ms (1242 turns)
  return p;
}

//! A SCARA with reducers of ratio N on both joints (the seed's comparison arm): the same links and
//! bodies as paper_ddscara(), driven by small AC servo motors (assumed figures: 400 W class on
//! axis 0, 200 W class on axis 1). Throws ConfigError if N < 1.
inline RobotParams paper_reducer(double N = 100.0) {
  RobotParams p = detail::paper_arm();
  JointParams& j0 = p.joints[0];
  JointParams& j1 = p.joints[1];
  j0.ratio = j1.ratio = N;
  j0.rotor_inertia = 3.4e-5;  // assumption [kg·m²], motor side
  j1.rotor_inertia = 1.8e-5;
  j0.torque_constant = 0.64;  // assumption [N·m/A_rms]
  j1.torque_constant = 0.45;
  j0.resistance = 1.9;        // assumption [Ω]
  j1.resistance = 3.4;
  j0.inductance = 6e-3;       // assumption [H]
  j1.inductance = 9e-3;
  j0.continuous_current = 2.8;  // assumption [A]
  j1.continuous_current = 1.6;
  j0.peak_current = 8.4;
  j1.peak_current = 4.8;
  j0.torque_limit = j0.torque_constant * j0.peak_current;  // ≈ 5.4 N·m motor side
  j1.torque_limit = j1.torque_constant * j1.peak_current;  // ≈ 2.2 N·m
  j0.viscous = 1e-4;  // assumption, motor side [N·m·s/rad]
  j1.viscous = 5e-5;
  j0.coulomb = 0.02;  // assumption, motor side [N·m]
  j1.coulomb = 0.01;
  p.validate<true>();
  return p;
}

}  // namespace ddscara
