#pragma once
//! Umbrella header of the header-only real-time core (ddscara::core).

#include <ddscara/core/cancel.hpp>
#include <ddscara/core/copper_loss.hpp>
#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/elastic_feedforward.hpp>
#include <ddscara/core/feedforward.hpp>
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/plausibility.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/robot_params.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/core/status.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>
#include <ddscara/core/biquad.hpp>
#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/posture_schedule.hpp>
#include <ddscara/servo/servo.hpp>
