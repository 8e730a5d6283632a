#pragma once
//! Two-axis real-time servo of the seed's control system (Liu et al. 2024, Section III, Fig. 5), composed
//! of the blocks of this folder.
//!
//! Per axis, three loops in series:
//!   position P       v_cmd = Kpp (q_ref − q) + [velocity FF] v_ref,          clamped to ±velocity_command_limit
//!   velocity PI      i_pi  = Kvp (v_cmd − v) + ∫ Kvi (v_cmd − v) dt,          clamped to ±current_limit
//!   filter bank      i_fb  = F(θ2)[i_pi]  (up to kMaxFilters low-pass / notch / Bi-Quad slots, eq. 24,
//!                                          scheduled on θ2; paper_default: low-pass + 1 tuned Bi-Quad)
//!   + DFF            i_ref = i_fb + [DFF] I_FF,  I_FF = τ(q_ref, v_ref, a_ref) / Kt (eq. 25),
//!                                                                               clamped to ±current_limit
//!   current PI (q)   u     = Kcp (i_ref − i) + ∫ Kci (i_ref − i) dt + [decoupling] Ke ω_motor
//!                            + [dq decoupling, phase currents] ωe L i_d,       clamped to ±Vdc/√3 (SVPWM)
//! The current loop runs every tick at f_cur; the position/velocity loops, the filter bank, its
//! posture update and the DFF every k-th tick (f_cur / k), holding i_ref in between. q and v are
//! the link-side angle and rate measured by the motor encoder: q = counts · 2π / (cpr · N), v the
//! count difference over one outer period. θ2 for the schedules is the measured elbow angle.
//! With ServoConfig::dff_model = DffModel::Elastic the DFF is the inverse compliant model of
//! core/elastic_feedforward.hpp: I_FF from it, and q_ref, v_ref above are its motor-side references θL + δ,
//! θ̇L + δ̇ (ServoOutput::position_reference), also for the following-error trip.
//! With ServoConfig::payload_estimation either feedforward runs on the model with the payload mass replaced by
//! an online estimate m̂ (payload_estimator.hpp; ScaraModel::with_payload_mass when m̂ changes). Its regressor
//! y = I_FF(1 kg) − I_FF(0) comes from two more evaluations on friction-free models (for Elastic with the base
//! motion of the m̂ one); the estimator regresses the current measured at the next outer tick (the response to
//! this one's command) minus I_FF(m̂) − m̂ y on y. No sample while the reference rests, while a clamp acts, a
//! fault is latched or a following error exceeds kPayloadErrorGate × following_error_limit (a collision, a
//! stalled axis: not the payload).
//!
//! The blocks, each with its own comment and tests:
//!   encoder.hpp                 AxisEncoder (counts, unwrapping, jump check), VelocityEstimator
//!   velocity_loop.hpp           PositionVelocityLoop (position P, velocity PI with anti-windup, i_ref clamp)
//!   velocity_gain_schedule.hpp  velocity_gain_scale: J(θ2)/J_ref on Kvp, Kvi (velocity_gain_scheduling)
//!   core/filter_bank.hpp        FilterBank (the posture-scheduled filters on the current command)
//!   current_loop.hpp            clarke_park, CurrentLoop (q and d PI, back-EMF and dq decoupling)
//!   protection.hpp              ServoFault, FaultLatch, I2tMonitor, input checks, safe state
//! configured by servo_config.hpp (ServoConfig, validated here) and paper_design.hpp (paper_default).
//!
//! Safe state (any latched fault, protection.hpp): pwm_enabled = false — all gates off, open-circuit
//! windings — zero voltage, zero current reference, integrators and filters cleared. The output is never NaN.
//! Phase-current input: ServoInput::phase_currents default to NaN (= not measured); a PhaseCurrents
//! servo stepped without them latches NonFiniteInput instead of running on 0 A feedback.
//!
//! Real-time contract: step() is noexcept, allocation-free and takes/returns fixed-size structs.
//! Configuration is validated in the constructor (throws ConfigError naming field, value, limit).

#include <ddscara/core/elastic_feedforward.hpp>
#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/feedforward.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/core/types.hpp>
#include <ddscara/servo/current_loop.hpp>
#include <ddscara/servo/encoder.hpp>
#include <ddscara/servo/paper_design.hpp>  // defines ServoConfig::paper_default wherever Servo is used
#include <ddscara/servo/protection.hpp>
#include <ddscara/servo/servo_config.hpp>
#include <ddscara/servo/servo_signals.hpp>
#include <ddscara/servo/paper_state_feedback_table.hpp>
#include <ddscara/servo/payload_estimator.hpp>
#include <ddscara/servo/state_feedback.hpp>
#include <ddscara/servo/velocity_gain_schedule.hpp>
#include <ddscara/servo/velocity_loop.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <sstream>

namespace ddscara {

//! The two-axis servo; one step() per current-loop tick.
class Servo {
 public:
  //! Validates config (throws ConfigError) and builds the filter banks.
  Servo(const ScaraModel& model, const ServoConfig& config);

  //! One current-loop tick (noexcept, allocation-free).
  ServoOutput step(const ServoInput& in) noexcept;
  //! Clears integrators, filters and latched faults, except a latched I2t fault of an axis whose
  //! i²t level is still >= i2t_reset_level (the thermal estimate is never cleared; it keeps cooling).
  //! q_link [rad] is where the caller believes the arm is; the encoder stays the measurement:
  //!  - absolute counts (encoder_count_modulus = 0): the first step() after reset takes its reading as the
  //!    position, and checks it against q_link: a difference above the per-tick jump limit trips
  //!    EncoderFault (a reading that disagrees with the expected position is not silently accepted);
  //!  - wrapping counter (modulus > 0): q_link also selects the turn — the position is the count congruent
  //!    to the reading (mod modulus) nearest q_link, with the same jump check.
  //! A non-finite q_link(i) (e.g. NaN) means "unknown": the first reading of axis i is taken as is, unchecked
  //! (what the constructor does). The first step() after reset takes its counts as the velocity reference
  //! (velocity 0, no spike). The payload estimate (payload_estimation) is kept, like the thermal estimate:
  //! it describes the arm, not the motion; reset_payload_estimate() starts it again from the model.
  void reset(const JointVec<>& q_link) noexcept;
  //! The payload estimator back to the model's payload mass, without data.
  void reset_payload_estimate() noexcept { payload_.reset(); }
  //! Following errors above this fraction of following_error_limit stop the payload estimate's samples [-].
  static constexpr double kPayloadErrorGate = 0.1;
  //! The payload mass the next outer tick's feedforward uses [kg]: the estimate with payload_estimation, else the
  //! model's (ServoOutput::payload_mass: the one this tick's used).
  double payload_mass() const noexcept {
    return config_.payload_estimation ? payload_.mass() : model_.params().payload.mass;
  }
  double dt() const noexcept { return dt_; }  ///< 1 / current_loop_rate [s]
  double outer_dt() const noexcept { return dt_ * config_.outer_loop_divider; }  ///< [s]
  const ServoConfig& config() const noexcept { return config_; }
  const ScaraModel& model() const noexcept { return model_; }
  std::uint32_t faults() const noexcept { return faults_.faults(); }
  //! i²t energy / trip level per axis [-] (trips at 1; reset() clears I2t below i2t_reset_level).
  JointVec<> i2t_level() const noexcept {
    JointVec<> r;
    for (int i = 0; i < kNumJoints; ++i) r(i) = axis(i).i2t.level();
    return r;
  }
  //! Per-tick encoder jump limit of `axis` in use (encoder_max_jump or the derived default) [counts].
  std::int64_t encoder_jump_limit(int axis) const noexcept { return this->axis(axis).encoder.jump_limit(); }
  //! The filter bank of `axis` (its current coefficients, response()).
  const FilterBank<double>& filter_bank(int axis) const noexcept { return this->axis(axis).bank; }
  //! Encoder counts → link angle [rad] of `axis`.
  double counts_to_link(int axis, std::int64_t counts) const noexcept {
    return this->axis(axis).encoder.counts_to_link(counts);
  }
  //! Link angle [rad] → nearest encoder count of `axis`, saturated to ±2^62 (0 for NaN).
  std::int64_t link_to_counts(int axis, double q_link) const noexcept {
    return this->axis(axis).encoder.link_to_counts(q_link);
  }
  static constexpr std::int64_t kMaxCount = AxisEncoder::kMaxCount;  ///< bound of counts, jump limits, modulus
  static constexpr double kMaxCountMagnitude = AxisEncoder::kMaxCountMagnitude;  ///< 2^62 as a double

 private:
  //! The blocks of one axis.
  struct AxisState {
    AxisState(const ServoConfig& c, int axis, double ratio, double dt)
        : encoder(c.axes[static_cast<std::size_t>(axis)], axis, ratio, dt),
          velocity(encoder.rad_per_count(), dt * c.outer_loop_divider,
                   c.axes[static_cast<std::size_t>(axis)].velocity_filter_cutoff),
          loop(c.axes[static_cast<std::size_t>(axis)], dt * c.outer_loop_divider),
          bank(c.axes[static_cast<std::size_t>(axis)].filters, c.current_loop_rate / c.outer_loop_divider),
          current(c.axes[static_cast<std::size_t>(axis)], c, dt),
          i2t(c.axes[static_cast<std::size_t>(axis)]) {}
    AxisEncoder encoder;
    VelocityEstimator velocity;
    PositionVelocityLoop loop;
    FilterBank<double> bank;
    CurrentLoop current;
    I2tMonitor i2t;
    double current_ff{0.0};  // DFF part of the held current reference [A]
  };
  static std::array<AxisState, kNumJoints> make_axes(const ScaraModel& model, const ServoConfig& c);
  AxisState& axis(int i) noexcept { return axes_[static_cast<std::size_t>(i)]; }
  const AxisState& axis(int i) const noexcept { return axes_[static_cast<std::size_t>(i)]; }
  void outer_loops(const TrajectorySample& sp, bool sp_finite, const JointVec<>& q, const JointVec<>& e_q) noexcept;
  void safe_state(ServoOutput* out) noexcept;
  void payload_sample(const TrajectorySample& sp, bool sp_finite, bool outer, const JointVec<>& e_q,
                      const ServoOutput& out) noexcept;

  //! `model` without friction (viscous, Coulomb) and with `mass` kg of payload: payload_estimation's regressor
  //! models (eq. 25's friction does not depend on the mass; the elastic model's does only through θ̇L + δ̇).
  static ScaraModel regressor_model(const ScaraModel& model, double mass) {
    RobotParams p = model.params();
    for (JointParams& j : p.joints) j.viscous = j.coulomb = 0.0;
    return ScaraModel(p).with_payload_mass(mass);
  }
  //! The regressor y = I_FF(1 kg) − I_FF(0) and I_FF(m̂) − m̂ y of payload_estimation, from I_FF(m̂) (the
  //! feedforward applied) and the 0 kg and 1 kg evaluations of the regressor models.
  void set_payload_regression(const JointVec<>& i_applied, const JointVec<>& i_zero, const JointVec<>& i_unit) noexcept {
    ff_regressor_ = i_unit - i_zero;
    ff_zero_current_ = i_applied - payload_.mass() * ff_regressor_;
    if (!ff_zero_current_.allFinite() || !ff_regressor_.allFinite()) ff_zero_current_ = ff_regressor_ = JointVec<>::Zero();
  }

  ScaraModel model_;
  ServoConfig config_;
  ScaraModel model_ff_;            // the model the DFF uses: model_, or with payload_estimation its payload at m̂
  ScaraModel model_zero_payload_;  // payload_estimation: the friction-free model with 0 kg and with 1 kg of payload
  ScaraModel model_unit_payload_;
  double dt_{5e-5};
  JointVec<> reference_inertia_{JointVec<>::Ones()};  // J(θ2_ref) per axis [kg·m²]
  JointVec<> gain_scale_{JointVec<>::Ones()};
  std::array<AxisState, kNumJoints> axes_;
  ElasticFeedforward elastic_{};                        // DffModel::Elastic state (base model, filter)
  PayloadEstimator payload_{};                          // payload_estimation: m̂
  JointVec<> ff_zero_current_{JointVec<>::Zero()};      // I_FF(m̂) − m̂ y of the last outer tick [A]
  JointVec<> ff_regressor_{JointVec<>::Zero()};         // y = I_FF(1 kg) − I_FF(0) [A/kg]
  JointVec<> pending_regressor_{JointVec<>::Zero()};     // the last outer tick's y and I_FF(m̂) − m̂ y, waiting
  JointVec<> pending_zero_current_{JointVec<>::Zero()};  // for the current its command produces
  bool payload_sample_ok_{false};  // that sample is usable (moving reference, no clamp, fault or large error since)
  JointVec<> elastic_offset_{JointVec<>::Zero()};       // δ of the last outer tick [rad]
  JointVec<> elastic_rate_offset_{JointVec<>::Zero()};  // δ̇ of the last outer tick [rad/s]
  JointVec<> elastic_current_{JointVec<>::Zero()};      // its feedforward current [A]
  StateFeedback state_feedback_{};                      // state_feedback_enabled: observer and gains
  JointVec<> state_feedback_current_{JointVec<>::Zero()};  // its correction of the last outer tick [A]
  FaultLatch faults_;
  int tick_{0};
};

// ---------------------------------------------------------------------------------------------
// Implementation

inline std::array<Servo::AxisState, kNumJoints> Servo::make_axes(const ScaraModel& model, const ServoConfig& c) {
  c.validate<true>();
  const double dt = 1.0 / c.current_loop_rate;
  return {AxisState(c, 0, model.ratio()(0), dt), AxisState(c, 1, model.ratio()(1), dt)};
}

inline Servo::Servo(const ScaraModel& model, const ServoConfig& config)
    : model_(model), config_(config), model_ff_(model), model_zero_payload_(regressor_model(model, 0.0)),
      model_unit_payload_(regressor_model(model, 1.0)), dt_(1.0 / config.current_loop_rate),
      axes_(make_axes(model, config)), elastic_(config.dff_elastic, dt_ * config.outer_loop_divider),
      payload_(model.params().payload.mass, config.payload_estimation_prior_weight, config.payload_estimation_memory,
               config.payload_estimation_max_mass, config.payload_estimation_filter_cutoff,
               dt_ * config.outer_loop_divider),
      state_feedback_(config.state_feedback_enabled ? &paper_state_feedback_table() : nullptr) {
  std::ostringstream payload;
  payload << ">= the model's payload mass (" << model.params().payload.mass << " kg) with payload_estimation";
  detail::FieldChecker<true>(nullptr).require(
      !config.payload_estimation || config.payload_estimation_max_mass >= model.params().payload.mass,
      "ServoConfig.payload_estimation_max_mass", config.payload_estimation_max_mass, payload.str());
  for (int i = 0; i < kNumJoints; ++i)
    reference_inertia_(i) = detail::axis_inertia(model_, i, config_.velocity_gain_reference_theta2);
  reset(JointVec<>::Constant(std::numeric_limits<double>::quiet_NaN()));  // position unknown until the first reading
}

inline void Servo::reset(const JointVec<>& q_link) noexcept {
  std::array<bool, kNumJoints> keep_i2t{};
  for (int i = 0; i < kNumJoints; ++i) {
    AxisState& s = axis(i);
    s.bank.reset(0.0);
    if (std::isfinite(q_link(1))) s.bank.update(q_link(1));
    s.loop.reset();
    s.current.reset();
    s.velocity.reset();
    s.current_ff = 0.0;
    // s.i2t is a thermal estimate of the motor: kept (it cools on the measured current every tick).
    s.encoder.reset(q_link(i));
    keep_i2t[static_cast<std::size_t>(i)] = !s.i2t.cooled_for_reset();
  }
  faults_.clear(keep_i2t);
  gain_scale_.setOnes();
  elastic_.reset();
  ff_zero_current_.setZero();
  ff_regressor_.setZero();
  payload_sample_ok_ = false;
  payload_.pause();
  elastic_offset_.setZero();
  elastic_rate_offset_.setZero();
  elastic_current_.setZero();
  state_feedback_.reset(q_link);
  state_feedback_.set_posture(q_link(1));
  state_feedback_current_.setZero();
  tick_ = 0;
}

// The payload estimator's sample: the current measured at this outer tick answers the previous outer tick's
// command, so it pairs with that tick's regressor; then this tick's regressor waits for the next outer tick.
inline void Servo::payload_sample(const TrajectorySample& sp, bool sp_finite, bool outer, const JointVec<>& e_q,
                                  const ServoOutput& out) noexcept {
  bool small_error = true;
  for (int i = 0; i < kNumJoints; ++i)
    small_error = small_error && std::abs(e_q(i)) <= kPayloadErrorGate * config_.axes[static_cast<std::size_t>(i)].following_error_limit;
  const bool clean = !out.saturated && faults_.faults() == 0u && small_error;
  if (!outer) {
    payload_sample_ok_ = payload_sample_ok_ && clean;
    return;
  }
  // This tick's own faults (e.g. a non-finite measured current, read as 0 A) spoil its current as well.
  if (payload_sample_ok_ && faults_.faults() == 0u)
    payload_.update(pending_regressor_, out.current_q_measured - pending_zero_current_);
  else
    payload_.pause();
  // "Moving": a rate or acceleration above round-off (a streamed setpoint may rest at 1e-17 rad/s).
  constexpr double kAtRest = 1e-9;  // [rad/s], [rad/s²]
  const bool moving = sp_finite && (sp.v.cwiseAbs().maxCoeff() > kAtRest || sp.a.cwiseAbs().maxCoeff() > kAtRest);
  payload_sample_ok_ = clean && moving;
  pending_regressor_ = ff_regressor_;
  pending_zero_current_ = ff_zero_current_;
}

inline void Servo::safe_state(ServoOutput* out) noexcept {
  for (auto& s : axes_) {
    s.loop.clear_integrator_and_reference();
    s.current.reset();
    s.current_ff = 0.0;
    s.bank.reset(0.0);
  }
  enter_safe_state(out);
}

// Position P, velocity PI, filter bank and DFF of both axes: one outer tick. Inlined into step() (as in the
// monolithic step() before the split): out of line, the median tick was a few ns shorter but one tick in ten
// longer (p90 110 vs 82 ns, p99 up to 2x, without DFF and filters, in the same run as the old header).
[[gnu::always_inline]] inline void Servo::outer_loops(const TrajectorySample& sp, bool sp_finite, const JointVec<>& q,
                               const JointVec<>& e_q) noexcept {
  const ServoConfig& c = config_;
  JointVec<> i_ff = JointVec<>::Zero();
  if (c.dff_enabled && sp_finite && c.dff_model == DffModel::Elastic) {
    i_ff = elastic_current_;  // elastic_feedforward.hpp, evaluated by step() for this outer tick
  } else if (c.dff_enabled && sp_finite) {
    i_ff = feedforward_current<double>(model_ff_, sp.q, sp.v, sp.a, c.dff_coulomb_width);  // eq. (25)
    if (!i_ff.allFinite()) i_ff.setZero();
    if (c.payload_estimation)
      set_payload_regression(i_ff, feedforward_current<double>(model_zero_payload_, sp.q, sp.v, sp.a, c.dff_coulomb_width),
                             feedforward_current<double>(model_unit_payload_, sp.q, sp.v, sp.a, c.dff_coulomb_width));
  }
  if (c.velocity_gain_scheduling) {
    for (int i = 0; i < kNumJoints; ++i) {
      gain_scale_(i) =
          detail::velocity_gain_scale_from_inertia(detail::axis_inertia(model_, i, q(1)), reference_inertia_(i));
    }
  }
  // FilterUpdate::Incremental: of the two banks (same θ2), the one holding the stalest slot reloads it.
  int filter_axis = -1;
  if (c.filters_enabled && c.filter_update == FilterUpdate::Incremental)
    filter_axis = axes_[0].bank.staleness(q(1)) >= axes_[1].bank.staleness(q(1)) ? 0 : 1;
  state_feedback_current_.setZero();
  if (c.state_feedback_enabled && sp_finite) {
    state_feedback_.set_posture(q(1));
    state_feedback_current_ = state_feedback_.correction();
    if (!state_feedback_current_.allFinite()) state_feedback_current_.setZero();
  }
  for (int i = 0; i < kNumJoints; ++i) {
    AxisState& s = axis(i);
    const double v = s.velocity.update(s.encoder.take_counts_since_velocity_sample());
    if (std::abs(v) > c.axes[static_cast<std::size_t>(i)].velocity_limit) faults_.trip(i, ServoFault::OverVelocity);
    const bool elastic = c.dff_enabled && c.dff_model == DffModel::Elastic;
    const double v_ref = elastic ? sp.v(i) + elastic_rate_offset_(i) : sp.v(i);  // motor side with Elastic
    const double v_ff = c.velocity_ff_enabled && sp_finite ? v_ref : 0.0;
    const double i_pi = s.loop.step(e_q(i), v_ff, v, gain_scale_(i));
    // Filter bank on the current command, scheduled on the measured θ2.
    double i_fb = i_pi;
    if (c.filters_enabled) {
      if (c.filter_update == FilterUpdate::EveryTick) s.bank.update(q(1));
      else if (i == filter_axis) s.bank.update_incremental(q(1), c.filter_update_threshold);
      i_fb = s.bank.step(i_pi);
    }
    s.current_ff = i_ff(i);
    s.loop.limit_current_reference(i_fb + state_feedback_current_(i) + s.current_ff);
  }
}

inline ServoOutput Servo::step(const ServoInput& in) noexcept {
  ServoOutput out;
  const ServoConfig& c = config_;
  const TrajectorySample& sp = in.setpoint;
  const bool elastic = c.dff_enabled && c.dff_model == DffModel::Elastic;  // also needs jerk and snap
  const bool sp_finite = sp.q.allFinite() && sp.v.allFinite() && sp.a.allFinite() &&
                         (!elastic || (sp.jerk.allFinite() && sp.snap.allFinite()));
  check_inputs(in, c, sp_finite, &faults_);

  // --- encoder: measured position (unwrapped), plausibility
  JointVec<> q;
  for (int i = 0; i < kNumJoints; ++i) {
    const auto u = static_cast<std::size_t>(i);
    AxisEncoder& enc = axis(i).encoder;
    if (!enc.read(in.encoder_counts[u], in.encoder_ok[u])) faults_.trip(i, ServoFault::EncoderFault);
    q(i) = enc.position();
  }
  out.position = q;
  out.posture = q(1);

  // --- outer loops (velocity estimate, position P, velocity PI, filter bank, DFF) every k-th tick
  const bool outer = tick_ == 0;
  if (outer && c.payload_estimation && payload_.mass() != model_ff_.params().payload.mass)
    model_ff_ = model_.with_payload_mass(payload_.mass());
  out.payload_mass = model_ff_.params().payload.mass;
  if (outer && elastic && sp_finite) {  // motor-side references and current of the elastic model
    const ElasticReference<double> r = elastic_.step(model_ff_, sp, c.dff_coulomb_width);
    if (c.payload_estimation)
      set_payload_regression(r.current, elastic_.reevaluate(model_zero_payload_, sp, c.dff_coulomb_width).current,
                             elastic_.reevaluate(model_unit_payload_, sp, c.dff_coulomb_width).current);
    const bool ok = r.current.allFinite() && r.deflection.allFinite() && r.velocity.allFinite();
    elastic_current_ = ok ? r.current : JointVec<>::Zero();
    elastic_offset_ = ok ? r.deflection : JointVec<>::Zero();
    elastic_rate_offset_ = ok ? JointVec<>(r.velocity - sp.v) : JointVec<>::Zero();
  }
  JointVec<> e_q;
  for (int i = 0; i < kNumJoints; ++i) {
    const double q_ref = elastic ? sp.q(i) + elastic_offset_(i) : sp.q(i);  // motor side with Elastic
    out.position_reference(i) = q_ref;
    e_q(i) = sp_finite ? q_ref - q(i) : 0.0;
    if (std::abs(e_q(i)) > c.axes[static_cast<std::size_t>(i)].following_error_limit)
      faults_.trip(i, ServoFault::FollowingError);
  }
  out.following_error = e_q;
  tick_ = (tick_ + 1) % c.outer_loop_divider;
  if (outer) outer_loops(sp, sp_finite, q, e_q);
  out.velocity_gain_scale = gain_scale_;
  for (int i = 0; i < kNumJoints; ++i) {
    const AxisState& s = axis(i);
    out.velocity_estimate(i) = s.velocity.velocity();
    out.velocity_command(i) = s.loop.velocity_command();
    out.velocity_integral(i) = s.loop.integral();
    out.current_ff(i) = s.current_ff;
    out.current_ref(i) = s.loop.current_reference();
    if (s.loop.saturated()) out.saturated = true;
  }

  // --- current loop every tick
  const double v_max = (std::isfinite(in.bus_voltage) ? std::max(in.bus_voltage, 0.0) : 0.0) * c.voltage_limit_factor;
  const bool phase = c.current_input == CurrentInput::PhaseCurrents;
  for (int i = 0; i < kNumJoints; ++i) {
    const auto u = static_cast<std::size_t>(i);
    AxisState& s = axis(i);
    const AxisServoConfig& a = c.axes[u];
    // Measured currents: q axis directly, or phase currents through Clarke and Park with the encoder's θe.
    DqCurrents i_dq;
    if (phase) {
      const double th_e = electrical_angle(s.encoder.motor_angle(), a.pole_pairs, a.electrical_offset);
      i_dq = clarke_park(in.phase_currents[u], th_e);
      out.electrical_angle(i) = th_e;
    } else {
      i_dq.q = std::isfinite(in.current_q(i)) ? in.current_q(i) : 0.0;
    }
    if (!std::isfinite(i_dq.q) || !std::isfinite(i_dq.d)) {  // finite phase currents near 1e308 overflow Clarke
      faults_.trip(i, ServoFault::NonFiniteInput);
      i_dq = DqCurrents{};
    }
    out.current_q_measured(i) = i_dq.q;
    out.current_d_measured(i) = i_dq.d;
    const double i_mag2 = i_dq.q * i_dq.q + i_dq.d * i_dq.d;
    if (i_mag2 > a.overcurrent_limit * a.overcurrent_limit) faults_.trip(i, ServoFault::OverCurrent);
    // i²t runs in every state, faulted or not, on the measured current.
    if (s.i2t.update(i_mag2, dt_)) faults_.trip(i, ServoFault::I2t);
    out.i2t_level(i) = s.i2t.level();
    const double omega_motor = s.velocity.velocity() * model_.ratio()(i);
    const CurrentLoopVoltages v = s.current.step(s.loop.current_reference(), i_dq, omega_motor, v_max);
    if (v.saturated) out.saturated = true;
    out.voltage_q(i) = v.q;
    out.voltage_d(i) = v.d;
  }
  if (c.payload_estimation) payload_sample(sp, sp_finite, outer, e_q, out);
  // x̂ for the next tick; the reference predictor on the position references and the feedforward current.
  if (c.state_feedback_enabled) {
    const JointVec<> y_ref = sp_finite ? out.position_reference : q;
    const JointVec<> i_ff(axis(0).current_ff, axis(1).current_ff);
    state_feedback_.update(q, out.current_q_measured, y_ref, sp_finite ? i_ff : JointVec<>::Zero());
  }

  // --- faults latch; safe state; never NaN out
  if (!out.voltage_q.allFinite() || !out.voltage_d.allFinite() || !out.current_ref.allFinite())
    faults_.trip(-1, ServoFault::NonFiniteInput);
  out.faults = faults_.faults();
  out.axis_faults = faults_.axis_faults();
  out.pwm_enabled = true;
  if (out.faults != 0u) safe_state(&out);
  if (!out.velocity_estimate.allFinite()) out.velocity_estimate.setZero();
  if (!out.following_error.allFinite()) out.following_error.setZero();
  if (!out.position_reference.allFinite()) out.position_reference.setZero();
  return out;
}

}  // namespace ddscara
