#pragma once
//! Shared fixed-size types and the configuration error of ddscara.

#include <Eigen/Core>

#include <stdexcept>
#include <string>

namespace ddscara {

//! Number of actuated joints of the planar SCARA (axis 0 = shoulder, axis 1 = elbow).
constexpr int kNumJoints = 2;

//! A per-joint vector (angles [rad], rates [rad/s], torques [N·m], currents [A], ...).
template <typename T = double>
using JointVec = Eigen::Matrix<T, kNumJoints, 1>;

//! A per-joint square matrix (e.g. the inertia matrix M(θ) [kg·m²]).
template <typename T = double>
using JointMat = Eigen::Matrix<T, kNumJoints, kNumJoints>;

//! A point in the horizontal plane of the arm [m].
template <typename T = double>
using PlanarVec = Eigen::Matrix<T, 2, 1>;

//! Thrown by constructors and configuration code (never by a real-time `step()`) when a
//! parameter is out of range. The message names the field, the value and the limit.
class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

}  // namespace ddscara
