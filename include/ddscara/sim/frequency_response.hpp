#pragma once
//! Not real-time: allocates (response and peak std::vectors, filter tuning); offline analysis.
//! Frequency response of one servo axis on the linearized compliant plant (Liu et al. 2024, Fig. 13
//! and Section V-B), its resonance peaks and margins, and a tool that places notch / Bi-Quad filters
//! (eq. 24) at those peaks over a grid of postures and builds the θ2 schedules.
//!
//! Linear model at a posture (θ1 irrelevant, θ2 given, at rest): the plant of plant.hpp linearized
//! (Plant::linearize, Coulomb friction left out: a moving axis sees a constant sign), voltage in,
//! currents and encoder angles out: H(s) = C (sI - A)^-1 B. The servo is its one linear model,
//! ServoLinearModel (servo_linear_model.hpp), whose blocks this analysis evaluates at z = exp(jωT)
//! and closed_loop_stability steps as difference equations (T = 1 / f_cur, outer loops at T_o = k T):
//!   current PI  Ci(z) = Kcp + Kci T / (1 - z^-1)             (+ back-EMF decoupling Ke N D(z))
//!   velocity    D(z)  = (1 - z^-k) / T_o, optional 1st-order low-pass
//!   velocity PI Cv(z) = g(θ2) (Kvp + Kvi T_o / (1 - z^-k)),  g = velocity_gain_scale() of servo.hpp
//!                       (the scale Servo::step applies with velocity_gain_scheduling; 1 when off)
//!   filters     F(z)  = FilterBankConfig::response(ω, θ2, f_outer)  (the servo's own discretization)
//!   position P  Kpp
//!   hold        Ho(z) = (1 - z^-k) / (k (1 - z^-1)) on i_ref and on the velocity of the back-EMF term
//! and the plant input is the voltage through the inverter's command delay and a zero-order hold,
//! e^-jωdT (1 - e^-jωT) / (jωT), d = PlantConfig::voltage_delay_ticks (sampling aliases are
//! neglected, valid well below f_cur / 2).
//! Open loop of axis a: the velocity loop broken at the current reference of axis a (after the
//! filters), position loop of axis a open, every other loop closed (current loops of both axes,
//! position + velocity loop of the other axis): L(jω) = F Cv D θa / u. Closed loop: q_ref,a -> q_a
//! with all loops closed (feedback only). Plant: u -> D θa (current loops closed), whose peaks are
//! the resonances.
//! ServoConfig fields that do not enter this linear model, and why (the test
//! ServoConfigFields.EveryFieldIsModelledRejectedOrIrrelevant walks every field; ServoLinearModel.* hold
//! the model to Servo::step tick by tick and frequency by frequency): limits, clamps and
//! protections (inactive in the small-signal loop: current/voltage/velocity-command limits, bus
//! voltages, trips, i²t, encoder jump/modulus), encoder resolution (quantization is neglected), the
//! feedforwards (DFF, velocity FF, dff_coulomb_width: outside the feedback loop, which is all that L
//! and the closed loop describe), and the phase-current measurement (current_input, pole_pairs,
//! electrical_offset, dq_decoupling, inductance: at rest ωe = 0, the Park transform returns the same
//! i_q and the dq cross-coupling terms ωe L i vanish to first order).

#include <ddscara/core/cancel.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/servo/servo.hpp>
#include <ddscara/sim/plant.hpp>

#include <complex>
#include <limits>
#include <vector>

namespace ddscara::sim {

//! One resonance peak of the plant response.
struct ResonancePeak {
  double frequency{0.0};      ///< [Hz]
  double magnitude_db{0.0};   ///< Open-loop |L| at the peak [dB].
  double prominence_db{0.0};  ///< Height of |P| ω above the lower neighbouring minimum [dB].
};

//! Bode data and margins of one axis at one posture.
struct FrequencyResponse {
  std::vector<double> frequency;                    ///< [Hz]
  std::vector<std::complex<double>> open_loop;      ///< L(jω) (velocity loop), [-]
  std::vector<std::complex<double>> closed_loop;    ///< q_a / q_ref,a, [-]
  std::vector<std::complex<double>> plant;          ///< D θa / u (current loops closed) [(rad/s)/A]
  std::vector<std::complex<double>> filters;        ///< F(z) of axis a at this posture, [-]
  //! ∠L unwrapped along the grid from f_min, on the branch (-270°, 90°] there: the phase the margins
  //! below are read on [deg].
  std::vector<double> open_loop_phase_deg;
  //! The 0 dB crossing of |L| where the phase margin is smallest, i.e. where phase_margin_deg is
  //! read [Hz] (NaN if |L| never crosses 0 dB); every crossing is in `crossings`.
  double crossover_frequency{0.0};
  double crossover_phase_deg{0.0};  ///< open_loop_phase_deg at crossover_frequency (NaN if none) [deg]
  std::vector<double> crossings;                   ///< Every 0 dB crossing of |L|, by frequency [Hz].
  std::vector<double> crossing_phase_margins_deg;  ///< The phase margin at each of `crossings` [deg].
  //! min over all 0 dB crossings of 180° + ∠L (180° - ∠L where the loop leads, ∠L > 0), the phase
  //! unwrapped along the grid from f_min (branch (-270°, 90°] there); negative: L has lagged past
  //! -180° with |L| > 1 and the loop is unstable (Nyquist, for an open loop without unstable poles;
  //! closed_loop_stability() is exact) [deg].
  double phase_margin_deg{0.0};
  //! Stable loop (phase margin >= 0): min over the -180° (mod 360°) phase crossings with |L| < 1 of
  //! -20 log10 |L| (+inf if none). Unstable loop: the negative margin -min 20 log10 |L| over the
  //! -180° crossings with |L| > 1, the gain reduction that brings the nearest onto -1 (-inf if
  //! none) [dB]. Interpolated in dB between grid points.
  double gain_margin_db{0.0};
  //! max |1 / (1 + L)| [dB] (robustness; > 6 dB is poor); NaN for an unstable loop (phase margin < 0),
  //! where it has no meaning.
  double peak_sensitivity_db{0.0};
  std::vector<ResonancePeak> peaks; ///< Resonance peaks of the plant, by frequency.
  std::vector<double> mode_frequencies;  ///< Undamped flexible modes of the plant [Hz].
  double theta2{0.0};               ///< [rad]
  int axis{0};
};

//! Cap on the frequency points of one response (points, or the size of frequencies): 1e6 points,
//! about 100 MB of FrequencyResponse. Checked before anything is allocated.
constexpr int kMaxFrequencyPoints = 1'000'000;

//! Options of frequency_response().
struct FrequencyResponseOptions {
  double f_min{1.0};           ///< > 0 [Hz]
  double f_max{0.0};           ///< > f_min [Hz]; 0 = 0.45 f_cur.
  int points{1200};            ///< Log-spaced points, in [2, kMaxFrequencyPoints].
  //! If not empty: use these [Hz] instead: finite, > 0, strictly increasing, 2 to kMaxFrequencyPoints
  //! of them (the margins interpolate between neighbours).
  std::vector<double> frequencies{};
  double min_prominence_db{3.0};      ///< Peak detection threshold, >= 0 [dB].
  //! Polled every kCancelPollPoints points; true stops with ddscara::Cancelled.
  CancelHook cancel{};
};

//! Bode data of `axis` at posture θ2 [rad]. Throws ConfigError for invalid arguments (naming the
//! option, its value and the limit), Cancelled when options.cancel asks to stop.
FrequencyResponse frequency_response(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant,
                                     double theta2, int axis, const FrequencyResponseOptions& options = {});

//! Stability of the full sampled-data loop at a posture (all loops closed, both axes): the
//! spectral radius of the closed-loop discrete-time system, plant discretized exactly under the
//! zero-order hold (matrix exponential), servo as its linear difference equations (current PI,
//! encoder differentiator, velocity PI, filter banks in direct form, position P, back-EMF
//! decoupling, the inverter's delay line); outer_loop_divider must be 1. Saturations, quantization and friction are left out.
//! One closed-loop mode: an eigenvalue z of the sampled-data loop's transition matrix, mapped to the
//! continuous plane by s = ln(z) / T (T = 1 / current_loop_rate; principal branch, so |Im s| <= π / T).
struct ClosedLoopMode {
  std::complex<double> eigenvalue{};  ///< z [-]
  double frequency{0.0};      ///< |s| / 2π, the undamped natural frequency [Hz]
  //! ζ = -Re(s) / |s| [-]: 1 = no oscillation per decay, 0 = undamped, < 0 = growing (|z| > 1).
  double damping_ratio{0.0};
  double damped_frequency{0.0};  ///< |Im s| / 2π, the frequency the mode rings at [Hz]
};

struct StabilityResult {
  double spectral_radius{0.0};  ///< max |eigenvalue|; < 1 = stable [-].
  bool stable{false};
  double dominant_frequency{0.0};  ///< Frequency of the eigenvalue with the largest modulus [Hz].
  //! The oscillatory modes, one per complex-conjugate pair (Im z > 0) plus the negative real eigenvalues
  //! (which alternate sign every tick: damped frequency 1 / 2T), sorted by damped frequency. Real positive
  //! eigenvalues (non-oscillatory), pairs with |Im s| <= 0.01 |s| (ζ > 0.99995: they do not ring) and
  //! z = 0 (the inverter's delay line, dead-beat) are left out. The eigenvalues are computed after a
  //! diagonal balancing of the transition matrix (its states mix radians, amperes and volts).
  std::vector<ClosedLoopMode> modes;
  //! The oscillatory mode of the lowest damped frequency (NaN fields if there is none): on the compliant
  //! arm the base / joint mode under the position-velocity cascade, the one issue 13 wants at ζ >= 0.2.
  double slowest_mode_frequency{std::numeric_limits<double>::quiet_NaN()};      ///< its natural frequency [Hz]
  double slowest_mode_damping_ratio{std::numeric_limits<double>::quiet_NaN()};  ///< its ζ [-]
  //! The oscillatory mode of the smallest ζ (NaN fields if there is none).
  double least_damped_mode_frequency{std::numeric_limits<double>::quiet_NaN()};      ///< its natural frequency [Hz]
  double least_damped_mode_damping_ratio{std::numeric_limits<double>::quiet_NaN()};  ///< its ζ [-]
};
//! `cancel` is polled while the transition matrix is built (throws Cancelled when it returns true).
StabilityResult closed_loop_stability(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant,
                                      double theta2, const CancelHook& cancel = {});

//! The linear sampled-data loop closed_loop_stability analyses, as matrices (for offline design and checks).
//! State z = [plant (PlantState, 12), the servo's controller states (ServoLinearModel's layout), per axis
//! the inverter's delay line u(k-1) ... u(k-d) [V]]; one current-loop tick T: z+ = phi z + current_injection di,
//! di [A] a per-axis current-reference correction added after the filter bank.
struct SampledLoopMatrices {
  double period{0.0};                  ///< T [s]
  Eigen::MatrixXd phi;                 ///< transition matrix over one tick [-]
  Eigen::MatrixXd current_injection;   ///< (n, 2) [state units / A]
  PlantMatrix plant_a;                 ///< continuous plant x' = A x + B v, PlantLinearization [1/s]
  Eigen::Matrix<double, kPlantStates, kNumJoints> plant_b;  ///< [state units / (V s)]
  PlantMatrix plant_ad;                ///< ZOH over T [-]
  Eigen::Matrix<double, kPlantStates, kNumJoints> plant_bd;  ///< [state units / V]
  Eigen::Matrix<double, 4, kPlantStates> plant_c;  ///< outputs (current 0, current 1, encoder 0, encoder 1)
  int controller_states{0};            ///< ServoLinearModel::states()
};
//! At rest at (0, θ2) [rad]; outer_loop_divider must be 1 (ConfigError).
SampledLoopMatrices sampled_loop_matrices(const ScaraModel& robot, const ServoConfig& servo, const PlantConfig& plant,
                                          double theta2);

//! Cap on the candidate shapes of the tuner's search, 1 + |pole_damping| (1 + |pole_ratio| |zero_damping|):
//! each is scored over the whole grid at every step.
constexpr int kMaxTunerCandidates = 1000;

//! Options of tune_filters().
struct TuneFiltersOptions {
  std::vector<double> theta2_grid{};  ///< Postures [rad]; empty = 9 points over the elbow range.
  int max_filters{3};                 ///< Resonances treated per axis (slots after the low-pass).
  double depth_db{20.0};              ///< Notch attenuation at the peak (ξz / ξp = 10^(-depth/20)) [dB].
  double min_width{0.15};             ///< Lower bound of ξp [-].
  double min_prominence_db{3.0};      ///< Peaks below this are ignored [dB].
  double min_frequency{0.0};          ///< Ignore peaks below this [Hz] (0 = none).
  //! Keep slot 0 of the base configuration if it is a low-pass; every other slot of the base's
  //! banks is replaced by the tuner's filters.
  bool keep_low_pass{true};
  //! true (default): the model chooses each slot's shape. ωz(θ2) follows the slot's resonance,
  //! ωp = κ ωz, and one (κ, ξz, ξp) per slot for all postures (so the schedule stays smooth) is
  //! picked from the candidates below — notches (κ = 1, depth depth_db), eq.-24 Bi-Quads with
  //! ωp < ωz (high-frequency gain κ² < 1, which takes back the gain a compliance adds above its
  //! resonance) and "no filter" — to minimize the sum over both axes of the worst peak sensitivity
  //! max |1/(1+L)| over the grid, any candidate that leaves the sampled-data loop unstable at some
  //! grid posture (closed_loop_stability; with outer_loop_divider != 1, a negative phase margin)
  //! ranking behind every stable one. Greedy best improvement: each step applies the single
  //! (slot, shape) change that lowers the cost most, at most passes × (number of slots) steps.
  //! false: the heuristic shapes below, from each peak's width.
  bool optimize_shape{true};
  std::vector<double> candidate_pole_ratio{0.7, 0.5, 0.35};   ///< κ = ωp / ωz of the Bi-Quads [-].
  std::vector<double> candidate_pole_damping{0.3, 0.5, 0.7};  ///< ξp (notches and Bi-Quads) [-].
  std::vector<double> candidate_zero_damping{0.03, 0.1};      ///< ξz of the Bi-Quads [-].
  int passes{2};                      ///< Step budget of the search, in units of the slot count, [1, 10] [-].
  int evaluation_points{300};         ///< Log-spaced frequencies (2 Hz ... 0.45 f_cur) of each margin evaluation, [50, 20000].
  //! optimize_shape = false only. true: a two-mass compensating Bi-Quad per peak — zeros at the
  //! resonance (ωz = ω_r, ξz = max(2 ζ_r, 0.05)), poles at the anti-resonance below it (ωp = ω_a,
  //! ξp = antiresonance_damping). false: notch-shaped Bi-Quads (ωz = ωp) of depth depth_db, width
  //! 3 ζ_r (at least min_width).
  bool compensate_antiresonance{false};
  double antiresonance_damping{0.5};  ///< ξp of the compensating Bi-Quad [-].
  //! Polled between frequency points and candidate evaluations; true stops with ddscara::Cancelled
  //! (no partial result).
  CancelHook cancel{};
};

//! Result of tune_filters(): the servo configuration with the new schedules and what was found.
struct TunedFilters {
  ServoConfig servo{};
  //! Per axis, per grid posture: the peaks found [Hz] in track order (by frequency rank, see tune_filters; bank slots
  //! are these tracks after the kept low-pass, minus the tracks that got no filter), NaN where none.
  std::vector<std::vector<std::vector<double>>> peak_frequencies{};
  std::vector<double> theta2_grid{};  ///< [rad]
  //! Of the result, over the grid (evaluation_points frequencies): worst peak sensitivity [dB] and
  //! worst phase margin [deg] per axis, largest spectral radius of the sampled-data loop (NaN when
  //! outer_loop_divider != 1) and whether every grid posture is stable.
  std::array<double, kNumJoints> worst_peak_sensitivity_db{};
  std::array<double, kNumJoints> worst_phase_margin_deg{};
  double max_spectral_radius{0.0};
  bool stable{false};
};

//! Places notch / Bi-Quad filters (eq. 24) at the resonance peaks of each axis — the strongest
//! peaks, at most max_filters, found on the plant response (filters off, the other axis under its
//! current loop only: unfiltered, its velocity loop may be unstable) at every posture of the grid, slot assignment by frequency rank so each schedule
//! follows one mode (at a posture with fewer peaks, each joins the track nearest in frequency at the
//! nearest posture with the most peaks, so a plant symmetric in θ2 gets symmetric schedules) — and builds their θ2 schedules (PCHIP over the grid, physical parameters).
//! The shapes are chosen by the model (optimize_shape, default) or by the peak-width heuristics.
//! Throws ConfigError for invalid options, Cancelled when options.cancel asks to stop.
TunedFilters tune_filters(const ScaraModel& robot, const ServoConfig& base, const PlantConfig& plant,
                          const TuneFiltersOptions& options = {});

}  // namespace ddscara::sim
