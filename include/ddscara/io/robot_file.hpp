#pragma once
//! Not real-time: allocates (TOML parsing, std::string, file I/O); configuration time.
//! Robot files in TOML: load, save (atomically) and parse. Part of ddscara::io (compiled).
//!
//! Layout (SI units). With preset "paper_ddscara" (the default when `preset` is absent) or
//! "paper_reducer", every key is optional and overrides the preset; with preset "none" both joint
//! tables and all their keys are required ([elbow_body] and [payload] stay optional, default: none).
//!   preset = "paper_ddscara"          # or "paper_reducer" (then `ratio` of each joint applies), or "none"
//!   copper_loss_phase_factor = 1.0    # 1 = eq. (29), 3 = three-phase with Kt in N·m/A_rms
//!   [joint0]  link_length = 0.2  com_distance = 0.095  link_mass = 1.55  link_inertia = ...
//!             rotor_inertia, ratio, viscous, coulomb, torque_constant, resistance, inductance,
//!             continuous_current, peak_current, torque_limit, position_min, position_max
//!   [joint1]  ... the same keys ...
//!   [elbow_body] mass, inertia        [payload] mass, inertia
//! Fields not given keep the preset's value. Unknown keys are errors (they are usually typos).

#include <ddscara/core/plausibility.hpp>
#include <ddscara/core/robot_params.hpp>
#include <ddscara/core/types.hpp>

#include <string>

namespace ddscara {

//! A robot file could not be read, parsed or validated. what() names the file, the key path and
//! the problem, e.g. "robot.toml: joint1.ratio = 0.5 is invalid: must be >= 1 (1 = direct drive)".
class RobotFileError : public ConfigError {
 public:
  using ConfigError::ConfigError;
};

//! How robot files are checked beyond RobotParams::validate().
struct RobotFileOptions {
  //! false (default): the file must also pass check_plausible(bounds) (core/plausibility.hpp), which
  //! catches unit slips (lengths in mm, angles in degrees, masses in g ...) and names the likely unit.
  bool allow_implausible{false};
  PlausibilityBounds bounds{};
};

//! Parses TOML text; `source` names it in messages. Throws RobotFileError.
RobotParams parse_robot_toml(const std::string& text, const std::string& source = "<string>",
                             const RobotFileOptions& options = {});

//! Reads and validates a robot file. Throws RobotFileError: "file not found", "is a directory",
//! "is not a regular file" (a device such as /dev/null, a FIFO) or "is empty" (an empty file is a
//! mistake, not the default robot: write `preset = "paper_ddscara"` for that), or what
//! parse_robot_toml() reports.
RobotParams load_robot(const std::string& path, const RobotFileOptions& options = {});

//! Serializes every field of `params` (validated first) as TOML text with units in comments.
std::string robot_to_toml(const RobotParams& params);

//! Writes `params` to `path` atomically: a temporary file beside it, then rename. Throws
//! RobotFileError on I/O failure (the target is then untouched).
void save_robot(const RobotParams& params, const std::string& path);

}  // namespace ddscara
