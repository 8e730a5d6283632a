#pragma once
// Internal to src/sim: what frequency_response.cpp, stability.cpp and filter_tuner.cpp share. Every servo
// quantity comes from ServoLinearModel (include/ddscara/sim/servo_linear_model.hpp); this adds the plant
// side (linearization, encoder outputs, the inverter delay and the zero-order hold).
#include <ddscara/sim/frequency_response.hpp>
#include <ddscara/sim/servo_linear_model.hpp>

#include <Eigen/Dense>

#include <complex>
#include <numbers>
#include <vector>

namespace ddscara::sim::detail {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

//! Plant outputs: the currents and the encoder angles θ_a (rotor relative to the stator, link units).
using OutputMatrix = Eigen::Matrix<double, 4, kPlantStates>;
OutputMatrix output_matrix(const PlantConfig& p);

//! H(jω) = C (jωI - A)^-1 B: voltages to (currents, encoder angles); servo-independent.
using PlantFrf = Eigen::Matrix<std::complex<double>, 4, kNumJoints>;
PlantFrf plant_frf(const PlantLinearization& lin, const OutputMatrix& C, double omega);

//! Validates the servo, θ2 and the axis (ConfigError naming them).
void check_args(const ServoConfig& servo, double theta2, int axis);

//! frequency_response() on a given linearization (the filter tuner reuses one per posture). cache: the
//! plant FRF at opt.frequencies (used when the sizes agree); other_axis_closed = false leaves the other
//! axis under its current loop only; raw_peak_sensitivity_db receives max |1 / (1 + L)| [dB] whether or not
//! the loop is stable.
FrequencyResponse response_on(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant_cfg,
                              const PlantLinearization& lin, double theta2, int axis,
                              const FrequencyResponseOptions& opt, bool closed_loop,
                              const std::vector<PlantFrf>* cache = nullptr, bool other_axis_closed = true,
                              double* raw_peak_sensitivity_db = nullptr);

//! Eigenvalues of P after a diagonal balancing similarity (powers of 2), which keeps the slow modes'
//! damping ratios accurate when the states have very different scales.
Eigen::VectorXcd balanced_eigenvalues(Eigen::MatrixXd P);

//! The sampled-data loop over one tick T (outer_loop_divider 1): state [plant (12), the model's controller
//! states, per axis the inverter's delay line]; Phi its transition matrix, G the response to a current-
//! reference correction di [A] added after the filter bank; Ad, Bd the plant's ZOH discretization, C its outputs.
struct LoopMatrices {
  Eigen::MatrixXd Phi, G;
  PlantMatrix Ad;
  Eigen::Matrix<double, kPlantStates, kNumJoints> Bd;
  OutputMatrix C;
};
LoopMatrices loop_matrices(const ServoLinearModel& model, const PlantConfig& plant_cfg, const PlantLinearization& lin);

//! closed_loop_stability() on a given linearization (outer_loop_divider 1, not checked here).
StabilityResult stability_on(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant_cfg,
                             const PlantLinearization& lin, double theta2, const CancelHook& cancel = {});

}  // namespace ddscara::sim::detail
