#pragma once
//! Not real-time: allocates (std::string messages); configuration-time checks of robot descriptions.
//! Plausibility bounds of a robot description: ranges far outside any SCARA arm the library models,
//! meant to catch unit slips in robot files (lengths in mm, angles in degrees, masses in g,
//! inductances in mH ...) that RobotParams::validate() accepts because they are physically valid
//! numbers. Robot files are checked by default (io/robot_file.hpp); RobotFileOptions::allow_implausible
//! (Python: Robot.load(path, allow_implausible=True)) or wider bounds override it.

#include <ddscara/core/robot_params.hpp>
#include <ddscara/core/types.hpp>

#include <cmath>
#include <numbers>
#include <sstream>
#include <string>

namespace ddscara {

//! Upper bounds (SI) of the plausibility check; every field is checked with value <= bound.
struct PlausibilityBounds {
  double max_length{5.0};            ///< link_length, com_distance [m] (200 mm written as 200 reads 200 m).
  double max_mass{1000.0};           ///< link_mass, elbow_body.mass, payload.mass [kg].
  double max_inertia{100.0};         ///< link_inertia, rotor_inertia, body inertias [kg·m²].
  double max_joint_angle{2.0 * std::numbers::pi};  ///< |position_min|, |position_max| [rad] (150° reads 150 rad).
  double max_ratio{1000.0};          ///< ratio N [-].
  double max_torque_constant{100.0}; ///< Kt [N·m/A].
  double max_resistance{1000.0};     ///< R [Ω].
  double max_inductance{1.0};        ///< [H] (6 mH written as 6 reads 6 H).
  double max_current{10000.0};       ///< continuous_current, peak_current [A].
  double max_torque{1e5};            ///< torque_limit, coulomb [N·m]; viscous [N·m·s/rad].
};

//! Throws ConfigError for the first field of `p` above its bound in `b`, in the message format of
//! RobotParams::validate plus the unit the value probably was written in, e.g.
//! "joints[0].link_length = 200 is invalid: must be <= 5 m (plausibility bound; 200 looks like
//! millimetres: 0.2 m)". Call after validate().
inline void check_plausible(const RobotParams& p, const PlausibilityBounds& b = {}) {
  const auto check = [](const std::string& field, double v, double bound, const char* unit, const char* slip_unit,
                        double slip_factor, const char* si_unit) {
    if (std::abs(v) <= bound) return;
    std::ostringstream m;
    m.precision(12);
    m << field << " = " << v << " is invalid: must be <= " << bound << (*unit != '\0' ? " " : "") << unit
      << " (plausibility bound";
    if (slip_unit != nullptr && std::abs(v * slip_factor) <= bound)
      m << "; " << v << " looks like " << slip_unit << ": " << v * slip_factor << " " << si_unit;
    m << "; pass allow_implausible to accept it)";
    throw ConfigError(m.str());
  };
  constexpr double kDeg = std::numbers::pi / 180.0;
  for (int i = 0; i < kNumJoints; ++i) {
    const JointParams& j = p.joints[static_cast<std::size_t>(i)];
    const std::string f = "joints[" + std::to_string(i) + "].";
    check(f + "link_length", j.link_length, b.max_length, "m", "millimetres", 1e-3, "m");
    check(f + "com_distance", j.com_distance, b.max_length, "m", "millimetres", 1e-3, "m");
    check(f + "link_mass", j.link_mass, b.max_mass, "kg", "grams", 1e-3, "kg");
    check(f + "link_inertia", j.link_inertia, b.max_inertia, "kg·m²", "kg·cm²", 1e-4, "kg·m²");
    check(f + "rotor_inertia", j.rotor_inertia, b.max_inertia, "kg·m²", "kg·cm²", 1e-4, "kg·m²");
    check(f + "ratio", j.ratio, b.max_ratio, "", nullptr, 1.0, "");
    check(f + "viscous", j.viscous, b.max_torque, "N·m·s/rad", nullptr, 1.0, "");
    check(f + "coulomb", j.coulomb, b.max_torque, "N·m", "N·mm", 1e-3, "N·m");
    check(f + "torque_constant", j.torque_constant, b.max_torque_constant, "N·m/A", "N·mm/A", 1e-3, "N·m/A");
    check(f + "resistance", j.resistance, b.max_resistance, "Ω", "milliohms", 1e-3, "Ω");
    check(f + "inductance", j.inductance, b.max_inductance, "H", "millihenries", 1e-3, "H");
    check(f + "continuous_current", j.continuous_current, b.max_current, "A", "milliamperes", 1e-3, "A");
    check(f + "peak_current", j.peak_current, b.max_current, "A", "milliamperes", 1e-3, "A");
    check(f + "torque_limit", j.torque_limit, b.max_torque, "N·m", "N·mm", 1e-3, "N·m");
    check(f + "position_min", j.position_min, b.max_joint_angle, "rad", "degrees", kDeg, "rad");
    check(f + "position_max", j.position_max, b.max_joint_angle, "rad", "degrees", kDeg, "rad");
  }
  check("elbow_body.mass", p.elbow_body.mass, b.max_mass, "kg", "grams", 1e-3, "kg");
  check("elbow_body.inertia", p.elbow_body.inertia, b.max_inertia, "kg·m²", "kg·cm²", 1e-4, "kg·m²");
  check("payload.mass", p.payload.mass, b.max_mass, "kg", "grams", 1e-3, "kg");
  check("payload.inertia", p.payload.inertia, b.max_inertia, "kg·m²", "kg·cm²", 1e-4, "kg·m²");
}

}  // namespace ddscara
