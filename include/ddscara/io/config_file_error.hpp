#pragma once
//! The error of the servo and plant file readers and writers (servo_file.hpp, plant_file.hpp).

#include <ddscara/core/types.hpp>

namespace ddscara {

//! A servo or plant file could not be read, parsed or validated, or written. what() names the file,
//! the key path, the value and the problem or limit, e.g.
//! "servo.toml: axes[1].velocity_gain = -2 is invalid: must be >= 0 A/(rad/s)".
class ConfigFileError : public ConfigError {
 public:
  using ConfigError::ConfigError;
};

}  // namespace ddscara
