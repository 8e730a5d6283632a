#pragma once
//! Not real-time: allocates (the log's std::vectors, the plant's integrator); offline simulation.
//! Closed-loop runner: the real-time servo (ddscara::Servo, include/ddscara/core/servo.hpp) driving
//! the simulated plant (ddscara::sim::Plant) along a trajectory, with a log and the metrics of the
//! seed's experiments (Liu et al. 2024, Section V: MAE per axis, Fig. 14; copper loss, eq. 29;
//! currents, Figs. 16-20), plus the square task of Fig. 15.
//!
//! Timing of one tick k (t_k = k / f_cur): the plant is sampled at t_k (encoder counts, measured
//! currents), the setpoint is the trajectory at t_k, Servo::step() computes the voltage, and the
//! inverter applies it over [t_k+d, t_k+d+1] (zero-order hold; d = PlantConfig::voltage_delay_ticks,
//! 1 by default as in a drive with double-buffered PWM registers). A latched fault switches the
//! gates off at once (the open-circuit windings are modelled, not a zero voltage). SimLog::voltage
//! logs the command of each tick, not the voltage applied during it.

#include <ddscara/core/cancel.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/servo/servo.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>
#include <ddscara/sim/plant.hpp>

#include <array>
#include <cstdint>
#include <limits>
#include <vector>

namespace ddscara::sim {

//! How an injected encoder dropout looks to the servo.
enum class EncoderDropout : int {
  Flagged = 0,  ///< The interface reports an error (ServoInput::encoder_ok = false).
  Zero = 1,     ///< The count reads 0 (a reset / lost position).
  Stuck = 2,    ///< The count freezes at its last value (silent loss).
};

//! Faults injected into the loop (times [s]; infinity = never).
struct FaultInjection {
  double encoder_dropout_time{std::numeric_limits<double>::infinity()};  ///< [s]
  int encoder_dropout_axis{0};
  EncoderDropout encoder_dropout_mode{EncoderDropout::Flagged};
  double nonfinite_current_time{std::numeric_limits<double>::infinity()};  ///< NaN current reading from [s]
  int nonfinite_current_axis{0};
  double external_torque_time{std::numeric_limits<double>::infinity()};  ///< [s]
  JointVec<> external_torque{JointVec<>::Zero()};  ///< Applied on the links from that time [N·m].
};

//! Cap on the ticks of one run, (T_traj + settle_time) · current_loop_rate: 1e8 ticks = 5000 s at
//! 20 kHz (hours of wall time). Checked before anything is allocated.
constexpr long kMaxSimTicks = 100'000'000;
//! Cap on the logged samples of one run, ticks / log_every + 1: 5e6 samples ≈ 1 GB of SimLog
//! (about 200 bytes each). Raise SimOptions::log_every to log a longer run.
constexpr long kMaxLogSamples = 5'000'000;

//! Options of simulate().
struct SimOptions {
  double settle_time{0.2};       ///< Simulated after the trajectory ends [s].
  double settle_band_deg{0.01};  ///< |error| band for the settling time [deg].
  double bus_voltage{310.0};     ///< DC bus [V].
  int log_every{1};              ///< Keep every n-th tick in the log (metrics use every tick).
  FaultInjection faults{};
  //! Polled every kCancelPollTicks ticks; true stops the run with ddscara::Cancelled (no log is returned).
  CancelHook cancel{};
};

//! Metrics of a run (per axis unless stated). Errors are q_ref - q_motor, with q_motor the true
//! rotor angle relative to its stator (what the encoder measures, before quantization), and q_ref the
//! reference the servo's position loop tracks: the link reference, or with ServoConfig::dff_model = Elastic
//! the motor-side reference θL + δ (ServoOutput::position_reference), which leads the link by the deflection.
//! mae_link_deg is always against the link reference.
struct SimMetrics {
  JointVec<> mae_deg{JointVec<>::Zero()};        ///< Mean |error| over the ticks in [0, T_traj) (rectangle rule) [deg].
  JointVec<> max_error_deg{JointVec<>::Zero()};  ///< Max |error| over the ticks in [0, T_traj) [deg].
  JointVec<> mae_link_deg{JointVec<>::Zero()};   ///< Mean |q_ref - θL| (load side) over the ticks in [0, T_traj) (rectangle rule) [deg].
  //! ∫ k R i² dt over [0, T_traj] from the simulated currents, k = copper_loss_phase_factor [J].
  JointVec<> copper_loss{JointVec<>::Zero()};
  JointVec<> rms_current{JointVec<>::Zero()};    ///< Over [0, T_traj] [A].
  JointVec<> peak_current{JointVec<>::Zero()};   ///< Max |i| over the whole run [A].
  JointVec<> peak_voltage{JointVec<>::Zero()};   ///< Max |v| over the whole run [V].
  //! Time after T_traj from which |error| stays inside settle_band_deg [s]; NaN if it never does.
  JointVec<> settling_time{JointVec<>::Zero()};
  JointVec<> final_error_deg{JointVec<>::Zero()}; ///< Error at the end of the run [deg].
  double trajectory_duration{0.0};               ///< T_traj [s].
  double wall_time{0.0};                         ///< Wall-clock time of the run [s].
  double real_time_factor{0.0};                  ///< Simulated time / wall time [-].
  //! The servo's payload mass at the end of the run (Servo::payload_mass): the online estimate with
  //! ServoConfig::payload_estimation, else the model's [kg].
  double payload_mass{0.0};
};

//! Log and metrics of one closed-loop run. Vectors hold one entry per logged tick.
struct SimLog {
  std::vector<double> t;                    ///< [s]
  std::vector<JointVec<>> q_ref;            ///< [rad]
  std::vector<JointVec<>> v_ref;            ///< [rad/s]
  std::vector<JointVec<>> q;                ///< True motor-side angle (link units) [rad].
  std::vector<JointVec<>> q_link;           ///< True load-side angle θL [rad].
  std::vector<JointVec<>> following_error;  ///< position_reference - q [rad] (see SimMetrics).
  //! What the servo's position loop tracked (ServoOutput::position_reference) [rad]: q_ref, or with
  //! DffModel::Elastic the motor-side reference q_ref + δ.
  std::vector<JointVec<>> position_reference;
  std::vector<JointVec<>> velocity;         ///< True motor-side rate (link units) [rad/s].
  std::vector<JointVec<>> velocity_estimate;///< Servo's encoder velocity [rad/s].
  std::vector<JointVec<>> current;          ///< True q-axis current [A].
  std::vector<JointVec<>> current_ref;      ///< Servo's current reference [A].
  std::vector<JointVec<>> current_ff;       ///< DFF part of it, eq. (25) [A].
  std::vector<JointVec<>> voltage;          ///< q-axis voltage applied over the tick [V].
  std::vector<double> posture;              ///< θ2 used by the filter schedules [rad].
  std::vector<std::uint32_t> faults;        ///< Servo fault bits (latched).
  SimMetrics metrics{};
  SimStatus status{SimStatus::Ok};          ///< Ok unless the integrator failed (run stopped).
  std::uint32_t final_faults{0};            ///< Servo faults at the end.
  double first_fault_time{std::numeric_limits<double>::quiet_NaN()};  ///< [s]
  PlantStats plant_stats{};
  long ticks{0};                            ///< Simulated ticks.
};

//! Runs `servo_config` on `robot` (the controller's model) against the plant built from the same
//! robot and `plant` (payload mismatch, compliance ...) along `trajectory`, for T_traj + settle_time.
//! Throws ConfigError for invalid configurations (servo, plant, options), an empty trajectory, or a
//! run longer than kMaxSimTicks / a log longer than kMaxLogSamples (checked before allocating);
//! throws Cancelled when options.cancel asks to stop. Reentrant: no shared state, runs in parallel
//! in several threads (each call owns its servo, plant and CVODE memory).
SimLog simulate(const ScaraModel& robot, const AnyTrajectory& trajectory, const ServoConfig& servo_config,
                const PlantConfig& plant, const SimOptions& options = {});

// ---- the square task of Fig. 15 ----------------------------------------------------------------

//! Corners A, B, C, D [m] of the 200 mm x 200 mm square task (Fig. 15), in that order, for an arm
//! with L1 = L2 = 0.2 m: the square spans x in [0.15, 0.35] m, y in [-0.10, 0.10] m (centre
//! (0.25, 0)); corner radii 0.180 m (A, D) and 0.364 m (B, C) lie inside the reachable annulus
//! [0, 0.4] m with 36 mm to spare, and θ2 runs over about 49°...126° (elbow +1).
std::array<PlanarVec<>, 4> square_task_corners();

//! Joint-space targets of the corners for `robot` (inverse kinematics, elbow branch `elbow`).
//! Throws ConfigError if a corner is unreachable or outside the joint limits.
std::array<JointVec<>, 4> square_task_joint_targets(const ScaraModel& robot, int elbow = +1);

//! The square task A -> B -> C -> D -> A as joint-space S-curve PTP moves of duration tm [s] each,
//! every move followed by a rest of `rest` [s] (Table 5: α = β = 0.2, rest 100 ms).
TrajectorySequence square_task(const ScaraModel& robot, double tm, double rest = 0.1, double alpha = 0.2,
                               double beta = 0.2);

//! The same task from any four moves (e.g. planned ones, A->B, B->C, C->D, D->A) with rests.
TrajectorySequence square_task(const std::vector<AnyTrajectory>& moves, double rest = 0.1);

}  // namespace ddscara::sim
