#pragma once
//! Not real-time: allocates (SUNDIALS integrator state, std::string messages); offline simulation.
//! Plant model of a SCARA with compliant (or rigid) joints, motor electrical dynamics, friction, an
//! optional flexible base and encoder / current-sensor models, integrated with SUNDIALS CVODE.
//!
//! Mechanics (Liu et al. 2024, Fig. 6 and eq. 23, extended to the coupled two-link arm). All angles
//! are expressed on the LINK side (motor angle q_motor = N θm); the generalized coordinates are
//!   p = [φ, θm0, α0, θm1, θ2]
//! φ = base rotation about the shoulder axis (flexible base, optional), θm0 = absolute rotor angle
//! of motor 0, α0 = absolute angle of link 0, θm1 = rotor angle of motor 1 relative to link 0,
//! θ2 = elbow angle. The encoders read θm0 - φ and θm1; the load-side joint angles are
//! θL = (α0 - φ, θ2). Equations of motion (link side, Jm = J_M N² + ΔJ, ΔJ = transferred_inertia):
//!   Jm0 θm0'' = N0 (Kt0 i0 - f0) - τs0                         (rotor 0)
//!   (M(θ2) - diag(ΔJ)) [α0''; θ2''] + c(θ2, α0', θ2') = [τs0; τs1] + τ_ext   (arm, eqs. 11-16)
//!   Jm1 θm1'' = N1 (Kt1 i1 - f1) - τs1                         (rotor 1)
//!   J_B φ'' = -K_B φ - D_B φ' - N0 (Kt0 i0 - f0)                (base, reaction of motor 0)
//!   τs_k = K_S,k (θm_k - θL_k) + K_CV,k (θm_k' - θL_k')          (Fig. 6: K_S, K_CV)
//! with M, c from ddscara::mass_matrix / ddscara::coriolis_torque of the PLANT's model (its payload
//! may differ from the controller's). A rigid joint k merges rotor and link: Jm_k joins M(θ)'s
//! diagonal (= reflected_mass_matrix) and the rotor coordinate follows the link. As in the core
//! model, the gyroscopic coupling of rotor 1 (carried by link 0) is neglected.
//! Friction, motor side (eq. 18 with a smooth sign): f = Bv ω + Fc tanh(ω / w), ω = N (rotor rate
//! relative to its stator). Electrical, q axis: L di/dt = v - R i - Ke ω with Ke = Kt (SI units).
//!
//! Integration: by default (Integrator::Auto) one classical RK4 step per servo tick when the plant is not
//! stiff at that step (h · spectral_radius() <= kFixedStepStiffnessLimit; the preset: 0.26), otherwise,
//! and as the reference, SUNDIALS 6.4: ARKODE's ARKStep with a fully implicit L-stable ESDIRK
//! method, a dense direct solver and an exact Jacobian (forward-mode automatic differentiation of
//! the same right-hand side). Why implicit: a small Coulomb smoothing width (slope Fc / w against a
//! rotor inertia of a few g·m²) or stiff joints put eigenvalues beyond what an explicit method can
//! take at the 20 kHz tick. Why a one-step method rather than CVODE's BDF: the voltage is held over
//! each servo tick (zero-order hold), so the right-hand side jumps every 50 µs; a multistep method
//! carries its history across the jump, fails its error test and restarts at low order every tick
//! (measured: ~17 steps per tick at rtol 1e-7), while a one-step method needs no history and takes
//! ~1-2 steps per tick. advance() integrates to the tick end with a stop time so that no step
//! straddles a voltage jump. CVODE BDF and an explicit ARKODE method remain selectable
//! (PlantConfig::integrator) for comparison.

#include <ddscara/core/robot_params.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/types.hpp>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <string>

namespace ddscara::sim {

//! Outcome of a simulator call (SUNDIALS flags mapped to named values).
enum class SimStatus : int {
  Ok = 0,
  TooMuchWork = -1,       ///< CV_TOO_MUCH_WORK: max steps per tick reached.
  TooMuchAccuracy = -2,   ///< CV_TOO_MUCH_ACC.
  ErrorTestFailure = -3,  ///< CV_ERR_FAILURE: repeated error-test failures.
  ConvergenceFailure = -4,///< CV_CONV_FAILURE / linear solver failure.
  RhsFailure = -8,        ///< The right-hand side produced a non-finite value.
  NonFiniteInput = -20,   ///< A voltage or torque input was NaN/Inf (state left unchanged).
  SolverError = -99,      ///< Any other SUNDIALS error.
};

//! Short English name of a SimStatus.
const char* to_string(SimStatus s) noexcept;

//! ODE integrator used by Plant (all SUNDIALS 6.4; see docs/sim.md for the measured comparison).
enum class Integrator : int {
  ArkodeDirk = 0,  ///< ARKODE ARKStep, fully implicit ESDIRK (4th order, L-stable), Newton + dense LU.
  ArkodeErk = 1,   ///< ARKODE ARKStep, explicit adaptive Runge-Kutta (Dormand-Prince 5(4)); non-stiff only.
  CvodeBdf = 2,    ///< CVODE variable-order BDF (multistep), Newton + dense LU.
  //! Classical 4th-order Runge-Kutta at a fixed step, PlantConfig::fixed_substeps steps per advance(), in
  //! plain Eigen (no SUNDIALS, no error control): for a non-stiff plant (see Auto).
  FixedRk4 = 3,
  //! The same method through SUNDIALS: ARKODE ERK with the classical RK4 Butcher table at a fixed step
  //! (ARKStepSetFixedStep), continued across ticks (no re-initialization): the check of FixedRk4.
  ArkodeRk4Fixed = 4,
  //! FixedRk4 when the plant is non-stiff at the step used, ArkodeDirk otherwise (Plant::stiffness_ratio;
  //! the default).
  Auto = 5,
};

//! Auto uses FixedRk4 while h · ρ <= kFixedStepStiffnessLimit, with h = dt / fixed_substeps and ρ the
//! largest |eigenvalue| of the plant's linearization (Plant::spectral_radius). Classical RK4 is stable
//! on the negative real axis up to h|λ| = 2.785 and on the imaginary axis up to 2.828; 1.0 keeps a
//! factor of 2.8 to that boundary and the local error of the fastest mode below (h|λ|)^5 / 120 ≈ 1 %.
constexpr double kFixedStepStiffnessLimit = 1.0;

//! Compliance of one joint (Fig. 6): the transmission between rotor side and load side.
struct JointCompliance {
  bool compliant{true};          ///< false: rigid joint (rotor and link move together).
  double stiffness{1e4};         ///< K_S, link side [N·m/rad].
  double damping{0.1};           ///< K_CV, cross-coupled viscous damping, link side [N·m·s/rad].
  //! ΔJ: part of the axis's own diagonal inertia M_kk that sits on the motor side of the
  //! compliance (hub, flange, proximal structure; J_R of Fig. 6), link side [kg·m²]. The load side
  //! keeps M(θ) - diag(ΔJ), the motor side J N² + ΔJ, so the rigid limit is the core model exactly.
  double transferred_inertia{0.0};
};

//! Optional flexible base / mounting: a rotational body under the shoulder motor's stator.
struct BaseFlexibility {
  bool enabled{false};
  double inertia{1.0};      ///< J_B about the shoulder axis [kg·m²].
  double stiffness{1.6e4};  ///< K_B to ground [N·m/rad].
  double damping{4.0};      ///< D_B to ground [N·m·s/rad].
};

//! Largest PlantConfig::voltage_delay_ticks [ticks].
constexpr int kMaxVoltageDelayTicks = 4;

//! Configuration of the simulated plant. Validated by Plant's constructor.
struct PlantConfig {
  std::array<JointCompliance, kNumJoints> joints{};
  BaseFlexibility base{};
  double coulomb_width{0.01};        ///< w of the tanh friction sign, motor side [rad/s].
  double friction_scale{1.0};        ///< Plant friction = scale * model friction (Bv, Fc) [-].
  double payload_mass_scale{1.0};    ///< Plant payload = scale * model payload (mass and inertia) [-].
  std::array<std::int64_t, kNumJoints> encoder_counts_per_rev{{1 << 23, 1 << 23}};  ///< Per motor rev [-].
  double current_noise_std{0.0};     ///< Current-sensor white noise, standard deviation [A].
  JointVec<> current_offset{JointVec<>::Zero()};  ///< Current-sensor offset [A].
  std::uint64_t noise_seed{1};       ///< Seed of the current-sensor noise [-].
  double rtol{1e-7};                 ///< CVODE relative tolerance [-].
  double atol_position{1e-10};       ///< CVODE absolute tolerance on angles [rad].
  double atol_velocity{1e-7};        ///< ... on rates [rad/s].
  double atol_current{1e-7};         ///< ... on currents [A].
  long max_steps_per_tick{5000};     ///< CVODE mxstep for one advance() [-].
  Integrator integrator{Integrator::Auto};  ///< See Integrator.
  int fixed_substeps{1};             ///< Steps per advance() of FixedRk4 / ArkodeRk4Fixed, in [1, 1000] [-].
  bool reinit_every_tick{false};     ///< true: reinitialize the integrator at every advance().
  bool analytic_jacobian{true};      ///< false: CVODE difference-quotient Jacobian.
  //! Inverter timing: the voltage computed from the samples of tick k is applied during tick k + d
  //! (d = voltage_delay_ticks). 1 = the usual digital drive (currents and encoder sampled at the
  //! start of the PWM period, the new duty cycle loaded into double-buffered compare registers at
  //! the start of the next one); 0 = applied at once, an idealization. Gate shut-off (a latched
  //! fault) acts at once. In [0, kMaxVoltageDelayTicks] [ticks].
  int voltage_delay_ticks{1};

  //! The documented preset for paper_ddscara() (see docs/sim.md, "Assumptions"): compliant hubs
  //! on both joints and a flexible base, tuned so that the undamped modes at θ2 = 47° are 20 Hz
  //! (base), 74 Hz (shoulder hub) and 272 Hz (elbow hub), Fig. 13; modal damping ratio 3 %.
  static PlantConfig paper_default(const ScaraModel& robot);
  //! A rigid-joint plant without base flexibility (the core model plus electrics and sensors).
  static PlantConfig rigid();

  //! Plant files (TOML, docs/config.md; include/ddscara/io/plant_file.hpp), defined in ddscara::io (link it
  //! to use them). A file holds the changes to `base`; errors throw ConfigFileError.
  static PlantConfig load(const std::string& path, const PlantConfig& base);
  static PlantConfig load(const std::string& path);  ///< onto PlantConfig{}
  static PlantConfig from_toml(const std::string& text, const PlantConfig& base, const std::string& source = "<string>");
  static PlantConfig from_toml(const std::string& text);  ///< onto PlantConfig{}
  std::string to_toml(const std::string& header = "") const;  ///< every field, keys sorted
  void save(const std::string& path, const std::string& header = "") const;  ///< to_toml, written atomically

  //! Checks every field (ConfigError naming field, value and limit when Throw).
  template <bool Throw>
  bool validate(std::string* why = nullptr) const;
};

//! The plant's RobotParams: the controller's robot with the payload scaled (payload mismatch).
RobotParams plant_params(const RobotParams& robot, const PlantConfig& config);

//! Number of states: positions p (5), velocities (5), currents (2).
constexpr int kPlantStates = 12;
using PlantState = Eigen::Matrix<double, kPlantStates, 1>;
using PlantMatrix = Eigen::Matrix<double, kPlantStates, kPlantStates>;

//! Indices into PlantState.
struct PlantIndex {
  static constexpr int kBase = 0, kRotor0 = 1, kLink0 = 2, kRotor1 = 3, kLink1 = 4;
  static constexpr int kVel = 5;      ///< velocity of coordinate k is kVel + k
  static constexpr int kCurrent = 10; ///< current of axis j is kCurrent + j
};

//! Measurements taken at a tick (what the servo sees).
struct PlantMeasurement {
  std::array<std::int64_t, kNumJoints> encoder_counts{};  ///< floor(q_motor / 2π · counts_per_rev) [-].
  JointVec<> current{JointVec<>::Zero()};                  ///< Measured q-axis current (noise, offset) [A].
};

//! Integrator statistics since construction / reset.
struct PlantStats {
  long steps{0};        ///< CVODE internal steps.
  long rhs_evals{0};    ///< Right-hand-side evaluations.
  long jac_evals{0};    ///< Jacobian evaluations.
  long ticks{0};        ///< advance() calls.
  long failures{0};     ///< advance() calls that returned an error.
};

//! Linearization of the plant at rest at a posture: x' = A x + B v (+ Bt τ_ext), x = PlantState.
struct PlantLinearization {
  PlantMatrix A{PlantMatrix::Zero()};
  Eigen::Matrix<double, kPlantStates, kNumJoints> B{Eigen::Matrix<double, kPlantStates, kNumJoints>::Zero()};
  //! Undamped natural frequencies of the flexible modes [Hz], ascending (rigid-body modes removed).
  Eigen::VectorXd mode_frequencies;
};

//! The simulated arm. Not real-time (configuration and integration allocate nothing per tick after
//! construction, but CVODE is not noexcept-audited); one instance per simulation.
class Plant {
 public:
  //! robot: the controller's robot (the plant applies payload_mass_scale to it). Throws ConfigError.
  Plant(const ScaraModel& robot, const PlantConfig& config);
  ~Plant();
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  //! Puts the arm at rest at link angles q_link [rad], springs relaxed, currents 0, t = 0.
  void reset(const JointVec<>& q_link);
  //! Sets an arbitrary state (for tests) and restarts the integrator at time t [s].
  void set_state(const PlantState& x, double t = 0.0);

  //! Holds the q-axis voltages v [V] over dt [s] (zero-order hold) and integrates.
  SimStatus advance(const JointVec<>& voltage, double dt);
  //! External torque on the links (collisions, a blocked joint), link side [N·m]; held until changed.
  void set_external_torque(const JointVec<>& tau) { external_torque_ = tau; }

  //! Encoder counts and measured currents now (draws the current-sensor noise).
  PlantMeasurement measure();

  double time() const noexcept { return t_; }                 ///< [s]
  const PlantState& state() const noexcept { return x_; }
  JointVec<> motor_position() const noexcept;   ///< Rotor angle relative to its stator, link side [rad].
  JointVec<> motor_velocity() const noexcept;   ///< [rad/s], link side.
  JointVec<> link_position() const noexcept;    ///< Load-side joint angles θL [rad].
  JointVec<> link_velocity() const noexcept;    ///< [rad/s].
  JointVec<> current() const noexcept;          ///< True q-axis currents [A].
  const PlantStats& stats() const noexcept { return stats_; }
  const ScaraModel& model() const noexcept { return model_; }  ///< The PLANT's model.
  const PlantConfig& config() const noexcept { return config_; }

  //! Right-hand side x' = f(x, v, τ_ext) (the function CVODE integrates; exposed for tests).
  PlantState derivative(const PlantState& x, const JointVec<>& voltage,
                        const JointVec<>& external_torque = JointVec<>::Zero()) const;
  //! Exact Jacobian df/dx at (x, v) by forward-mode automatic differentiation.
  PlantMatrix jacobian(const PlantState& x, const JointVec<>& voltage) const;
  //! Total stored energy: kinetic + spring + magnetic (½ L i²) [J].
  double energy(const PlantState& x) const;
  //! Power dissipated at x (resistive, friction, K_CV, base damping) [W].
  double dissipation(const PlantState& x) const;
  //! ρ: the largest |eigenvalue| of the plant's Jacobian at rest over a 9-point θ2 grid of the elbow's
  //! joint range, with the Coulomb tanh linearized at zero speed (its steepest slope, Fc / w) [1/s].
  //! Computed once at construction. Rest is the worst case for the friction term, which dominates the
  //! preset's ρ; the velocity-dependent Coriolis terms are not included.
  double spectral_radius() const noexcept { return spectral_radius_; }
  //! The integrator advance(voltage, dt) uses for a tick of dt [s] (resolves Integrator::Auto: FixedRk4 if
  //! dt / fixed_substeps · spectral_radius() <= kFixedStepStiffnessLimit, else ArkodeDirk).
  Integrator integrator_for(double dt) const noexcept;

  //! Linearization at rest at link angles q_link. include_coulomb = false (default) leaves the
  //! Coulomb term out (an axis in motion sees a constant sign; its tanh slope at rest would act as a
  //! huge viscous damper); true linearizes the tanh at zero speed.
  PlantLinearization linearize(const JointVec<>& q_link, bool include_coulomb = false) const;

  struct Impl;  // SUNDIALS objects (opaque)

 private:
  ScaraModel model_;
  PlantConfig config_;
  JointVec<> inductance_{JointVec<>::Ones()};
  JointVec<> voltage_{JointVec<>::Zero()};
  JointVec<> external_torque_{JointVec<>::Zero()};
  PlantState x_{PlantState::Zero()};
  double t_{0.0};
  PlantStats stats_{};
  std::mt19937_64 rng_{1};
  std::normal_distribution<double> noise_{0.0, 1.0};
  double spectral_radius_{0.0};
  double fixed_step_h_{-1.0};   // ArkodeRk4Fixed: the fixed step set in ARKODE [s]
  bool sundials_stale_{false};  // x_ advanced by FixedRk4: SUNDIALS must restart from x_ before its next step
  std::unique_ptr<Impl> impl_;
};

}  // namespace ddscara::sim
