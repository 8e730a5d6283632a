#pragma once
//! Servo files in TOML: parse, load, write (atomically). Part of ddscara::io (compiled, toml++ stays
//! in src/io). The keys are the fields of servo_fields.hpp (docs/config.md):
//!   current_loop_rate = 20000.0 ...           # ServoConfig's scalars; enums by name ("QAxis")
//!   [[axes]]  position_gain = 62.8 ...        # axes[0], then axes[1] (at most 2 tables)
//!   [axes.filters]
//!   [[axes.filters.slots]]  enabled, type     # slots[0..MAX_FILTERS-1] of the last [[axes]]
//!   [axes.filters.slots.schedule]  mode = "Pchip", knots = [[θ2, ωz, ξz, ωp, ξp], ...]  (rad, rad/s)
//!     (mode = "Constant": the first knot's parameters everywhere; mode = "Polynomial":
//!      coefficients = 4 rows (ωz, ξz, ωp, ξp) of ascending powers of θ2, theta_min, theta_max)
//! A file holds the CHANGES to a base configuration (usually ServoConfig::paper_default(model)):
//! keys not given keep the base's value; the i-th [[axes]] / [[slots]] table changes the i-th
//! element. Unknown keys, wrong types and out-of-range values (ServoConfig::validate) are errors.

#include <ddscara/servo/servo.hpp>
#include <ddscara/io/config_file_error.hpp>

#include <string>

namespace ddscara {

//! `base` with the TOML text's keys applied, then validated; `source` names it in messages.
//! Throws ConfigFileError "<source>: <key path> ...".
ServoConfig parse_servo_toml(const std::string& text, const std::string& source = "<string>",
                             const ServoConfig& base = ServoConfig{});

//! Reads a servo file onto `base` (see parse_servo_toml). Throws ConfigFileError, also for a missing
//! file, a directory or a file that is not a regular file.
ServoConfig load_servo_config(const std::string& path, const ServoConfig& base = ServoConfig{});

//! Every field of `config` as TOML text, keys sorted, each with its comment (units); `header` lines
//! are written first as comments. parse_servo_toml() of the text gives `config` back exactly.
std::string servo_to_toml(const ServoConfig& config, const std::string& header = "");

//! Writes servo_to_toml(config, header) to `path` atomically (temporary file beside it, then
//! rename). Throws ConfigFileError on I/O failure (the target is then untouched).
void save_servo_config(const ServoConfig& config, const std::string& path, const std::string& header = "");

}  // namespace ddscara
