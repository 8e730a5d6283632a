#pragma once
//! Forwarding header, kept for one release: the servo moved to include/ddscara/servo/ (one header per
//! block: servo.hpp composes encoder.hpp, velocity_loop.hpp, current_loop.hpp, protection.hpp and the filter
//! bank; servo_config.hpp and paper_design.hpp hold the configuration). Include <ddscara/servo/servo.hpp>.

#include <ddscara/servo/servo.hpp>
