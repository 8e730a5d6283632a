// Closed-loop runner and the square task (include/ddscara/sim/closed_loop.hpp).
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/sim/closed_loop.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <sstream>

namespace ddscara::sim {

namespace {
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

void check_options(const SimOptions& o) {
  const auto fail = [](const std::string& field, double v, const std::string& limit) {
    std::ostringstream m;
    m.precision(12);
    m << "SimOptions." << field << " = " << v << " is invalid: must be " << limit;
    throw ConfigError(m.str());
  };
  if (!(std::isfinite(o.settle_time) && o.settle_time >= 0.0)) fail("settle_time", o.settle_time, ">= 0 s");
  if (!(std::isfinite(o.settle_band_deg) && o.settle_band_deg > 0.0))
    fail("settle_band_deg", o.settle_band_deg, "> 0 deg");
  if (!(std::isfinite(o.bus_voltage) && o.bus_voltage > 0.0)) fail("bus_voltage", o.bus_voltage, "> 0 V");
  if (o.log_every < 1) fail("log_every", o.log_every, ">= 1");
  if (o.faults.encoder_dropout_axis < 0 || o.faults.encoder_dropout_axis >= kNumJoints)
    fail("faults.encoder_dropout_axis", o.faults.encoder_dropout_axis, "0 or 1");
  if (o.faults.nonfinite_current_axis < 0 || o.faults.nonfinite_current_axis >= kNumJoints)
    fail("faults.nonfinite_current_axis", o.faults.nonfinite_current_axis, "0 or 1");
}

//! Terminal q-axis voltage of an inverter whose gates are all off (ServoOutput::pwm_enabled = false):
//! the windings are open, a flowing current decays through the free-wheeling diodes against the bus
//! (terminal voltage -sign(i) Vdc/√3), and once it has reached zero no current flows while the
//! back-EMF stays below Vdc/√3 (the terminal voltage then equals the back-EMF). Over one tick this is
//! the voltage that brings the current to zero by the end of the tick (L di/dt = v - R i - Ke ω),
//! clamped to the diode limit ±Vdc/√3.
JointVec<> gates_off_voltage(const Plant& plant, double bus_voltage, double dt) {
  const JointVec<> i = plant.current();
  const JointVec<> w_link = plant.motor_velocity();
  const double v_max = bus_voltage / std::sqrt(3.0);
  JointVec<> v;
  for (int a = 0; a < kNumJoints; ++a) {
    const JointParams& j = plant.model().params().joints[static_cast<std::size_t>(a)];
    const double back_emf = j.torque_constant * j.ratio * w_link(a);  // Ke = Kt (SI), motor-side speed
    const double to_zero = -j.inductance * i(a) / dt + j.resistance * i(a) + back_emf;
    v(a) = std::clamp(to_zero, -v_max, v_max);
  }
  return v;
}
}  // namespace

SimLog simulate(const ScaraModel& robot, const AnyTrajectory& trajectory, const ServoConfig& servo_config,
                const PlantConfig& plant_config, const SimOptions& opt) {
  check_options(opt);
  if (trajectory.empty() || !(trajectory.duration() > 0.0) || !std::isfinite(trajectory.duration()))
    throw ConfigError("simulate: trajectory duration = " + std::to_string(trajectory.duration()) +
                      " is invalid: must be > 0 s and finite");
  for (int i = 0; i < kNumJoints; ++i) {
    const auto u = static_cast<std::size_t>(i);
    if (servo_config.axes[u].encoder_counts_per_rev != plant_config.encoder_counts_per_rev[u]) {
      std::ostringstream m;
      m << "PlantConfig.encoder_counts_per_rev[" << i << "] = " << plant_config.encoder_counts_per_rev[u]
        << " is invalid: must equal ServoConfig.axes[" << i
        << "].encoder_counts_per_rev = " << servo_config.axes[u].encoder_counts_per_rev;
      throw ConfigError(m.str());
    }
  }
  // The plant is built from robot.params(); a model whose parameters were changed after
  // construction (through a reference) would give the servo and the plant different arms.
  {
    const ScaraModel fresh(robot.params());
    const bool same = fresh.ratio() == robot.ratio() && fresh.rotor_inertia() == robot.rotor_inertia() &&
                      fresh.torque_constant() == robot.torque_constant() && fresh.a() == robot.a() &&
                      fresh.b() == robot.b() && fresh.c() == robot.c();
    if (!same)
      throw ConfigError("simulate: robot model and robot.params() disagree (ratio " + std::to_string(robot.ratio()(0)) +
                        " vs " + std::to_string(fresh.ratio()(0)) +
                        " on axis 0, ...): the parameters were modified after the model was built");
  }
  if (servo_config.current_input == CurrentInput::PhaseCurrents)
    throw ConfigError("ServoConfig.current_input = PhaseCurrents is invalid for simulate: must be QAxis (the "
                      "simulated plant is a q-axis model and measures no phase currents)");
  // Sizes first (before the servo, the plant or the log allocate anything): the run length in
  // ticks, in floating point so that a huge settle_time cannot overflow the tick counter.
  servo_config.validate<true>();
  // The elastic feedforward differentiates the reference to its 4th derivative (elastic_feedforward.hpp):
  // refuse a reference that is not smooth enough for it, unless its derivative filter is configured.
  const bool elastic = servo_config.dff_enabled && servo_config.dff_model == DffModel::Elastic;
  if (elastic) {
    const Continuity have = trajectory.continuity(), need = required_reference_continuity(servo_config.dff_elastic);
    if (static_cast<int>(have) < static_cast<int>(need)) {
      std::ostringstream m;
      m << "simulate: trajectory continuity = " << to_string(have) << " is invalid: must be >= " << to_string(need)
        << " for ServoConfig.dff_model = Elastic with dff_elastic.reference_filter_cutoff = "
        << servo_config.dff_elastic.reference_filter_cutoff
        << " Hz (use a jerk-smoothed S-curve, jerk_smoothing > 0, or set dff_elastic.reference_filter_cutoff > 0)";
      throw ConfigError(m.str());
    }
  }
  const double dt = 1.0 / servo_config.current_loop_rate;
  const double T = trajectory.duration();
  {
    const double ticks = std::round(T / dt) + std::round(opt.settle_time / dt);
    if (!(ticks <= static_cast<double>(kMaxSimTicks))) {
      std::ostringstream m;
      m.precision(12);
      const double room = static_cast<double>(kMaxSimTicks) * dt - T;
      if (room > 0.0 && opt.settle_time > room)
        m << "SimOptions.settle_time = " << opt.settle_time << " is invalid: must be <= " << room;
      else
        m << "simulate: trajectory duration = " << T << " is invalid: must be <= "
          << static_cast<double>(kMaxSimTicks) * dt - opt.settle_time;
      m << " s (a run, T_traj + settle_time at " << servo_config.current_loop_rate
        << " Hz, is capped at kMaxSimTicks = " << kMaxSimTicks << " ticks)";
      throw ConfigError(m.str());
    }
    const double samples = std::floor(ticks / opt.log_every) + 1.0;
    if (samples > static_cast<double>(kMaxLogSamples)) {
      std::ostringstream m;
      m << "SimOptions.log_every = " << opt.log_every << " is invalid: must be >= "
        << static_cast<long>(std::ceil(ticks / static_cast<double>(kMaxLogSamples - 1))) << " for this run of "
        << static_cast<long>(ticks) << " ticks (the log is capped at kMaxLogSamples = " << kMaxLogSamples
        << " samples)";
      throw ConfigError(m.str());
    }
  }
  Servo servo(robot, servo_config);  // validates (throws ConfigError)
  Plant plant(robot, plant_config);
  const long n_traj = static_cast<long>(std::llround(T / dt));
  const long n_total = n_traj + static_cast<long>(std::llround(opt.settle_time / dt));
  const double k_loss = robot.params().copper_loss_phase_factor;
  const JointVec<> R = plant.model().resistance();

  const TrajectorySample s0 = trajectory.sample(0.0);
  plant.reset(s0.q);
  servo.reset(s0.q);

  SimLog log;
  const auto n_log = static_cast<std::size_t>(n_total / opt.log_every + 1);
  for (auto* v : {&log.q_ref, &log.v_ref, &log.q, &log.q_link, &log.following_error, &log.position_reference, &log.velocity,
                  &log.velocity_estimate, &log.current, &log.current_ref, &log.current_ff, &log.voltage})
    v->reserve(n_log);
  log.t.reserve(n_log);
  log.posture.reserve(n_log);
  log.faults.reserve(n_log);

  SimMetrics& m = log.metrics;
  m.trajectory_duration = T;
  JointVec<> abs_err_sum = JointVec<>::Zero(), abs_link_sum = JointVec<>::Zero(), i2_sum = JointVec<>::Zero();
  JointVec<> last_outside = JointVec<>::Constant(-1.0);  // last tick index after T_traj with |e| > band
  const double band = opt.settle_band_deg / kRadToDeg;
  std::array<std::int64_t, kNumJoints> stuck_counts{};
  bool stuck_latched = false;
  const FaultInjection& fi = opt.faults;
  bool torque_applied = false;

  const auto wall0 = std::chrono::steady_clock::now();
  long k = 0;
  JointVec<> e_last = JointVec<>::Zero();
  // Commands waiting for the inverter (PlantConfig::voltage_delay_ticks): pending[k % d] holds the
  // command of tick k - d until tick k applies it.
  const int delay = plant_config.voltage_delay_ticks;
  std::array<JointVec<>, kMaxVoltageDelayTicks> pending{};
  for (auto& v : pending) v.setZero();
  for (; k <= n_total; ++k) {
    if (k % kCancelPollTicks == 0) poll_cancel(opt.cancel, "simulate");
    const double t = k * dt;
    if (!torque_applied && t >= fi.external_torque_time) {
      plant.set_external_torque(fi.external_torque);
      torque_applied = true;
    }
    TrajectorySample sp = trajectory.sample(std::min(t, T));
    if (t > T) {  // the settle: the reference holds the end point at rest (a trajectory may end with a != 0)
      sp.v.setZero();
      sp.a.setZero();
      sp.jerk.setZero();
      sp.snap.setZero();
    }
    const PlantMeasurement meas = plant.measure();
    ServoInput in;
    in.setpoint = sp;
    in.encoder_counts = meas.encoder_counts;
    in.current_q = meas.current;
    in.bus_voltage = opt.bus_voltage;
    if (t >= fi.encoder_dropout_time) {
      const auto a = static_cast<std::size_t>(fi.encoder_dropout_axis);
      switch (fi.encoder_dropout_mode) {
        case EncoderDropout::Flagged: in.encoder_ok[a] = false; break;
        case EncoderDropout::Zero: in.encoder_counts[a] = 0; break;
        case EncoderDropout::Stuck:
          if (!stuck_latched) {
            stuck_counts = meas.encoder_counts;
            stuck_latched = true;
          }
          in.encoder_counts[a] = stuck_counts[a];
          break;
      }
    }
    if (t >= fi.nonfinite_current_time)
      in.current_q(fi.nonfinite_current_axis) = std::numeric_limits<double>::quiet_NaN();

    const ServoOutput out = servo.step(in);
    if (out.faults != 0u && std::isnan(log.first_fault_time)) log.first_fault_time = t;

    // Metrics (every tick) on the state at t_k.
    const JointVec<> qm = plant.motor_position();
    // The servo's following error: against the reference its position loop tracks (motor side with the
    // elastic feedforward, the link reference otherwise).
    const JointVec<> e = (elastic ? out.position_reference : sp.q) - qm;
    const JointVec<> i = plant.current();
    e_last = e;
    if (k < n_traj) {  // rectangle rule over [0, T): tick k covers [t_k, t_k + dt)
      abs_err_sum += e.cwiseAbs();
      abs_link_sum += (sp.q - plant.link_position()).cwiseAbs();
      m.max_error_deg = m.max_error_deg.cwiseMax(e.cwiseAbs() * kRadToDeg);
    } else {
      for (int j = 0; j < kNumJoints; ++j)
        if (std::abs(e(j)) > band) last_outside(j) = static_cast<double>(k);
    }
    m.peak_current = m.peak_current.cwiseMax(i.cwiseAbs());
    m.peak_voltage = m.peak_voltage.cwiseMax(out.voltage_q.cwiseAbs());

    if (k % opt.log_every == 0) {
      log.t.push_back(t);
      log.q_ref.push_back(sp.q);
      log.v_ref.push_back(sp.v);
      log.q.push_back(qm);
      log.q_link.push_back(plant.link_position());
      log.following_error.push_back(e);
      log.position_reference.push_back(elastic ? out.position_reference : sp.q);
      log.velocity.push_back(plant.motor_velocity());
      log.velocity_estimate.push_back(out.velocity_estimate);
      log.current.push_back(i);
      log.current_ref.push_back(out.current_ref);
      log.current_ff.push_back(out.current_ff);
      log.voltage.push_back(out.voltage_q);
      log.posture.push_back(out.posture);
      log.faults.push_back(out.faults);
    }
    if (k == n_total) break;

    // Integrate over [t_k, t_k+1]: copper loss and RMS by the trapezoid rule on the true current.
    const JointVec<> i0 = i;
    // Safe state: the servo switches the power stage off; model the open-circuit windings.
    JointVec<> command = out.voltage_q;
    if (delay > 0) std::swap(command, pending[static_cast<std::size_t>(k % delay)]);
    const JointVec<> terminal = out.pwm_enabled ? command : gates_off_voltage(plant, in.bus_voltage, dt);
    const SimStatus st = plant.advance(terminal, dt);
    if (st != SimStatus::Ok) {
      log.status = st;
      break;
    }
    if (k < n_traj) {
      const JointVec<> i1 = plant.current();
      const JointVec<> sq = 0.5 * (i0.cwiseAbs2() + i1.cwiseAbs2()) * dt;
      i2_sum += sq;
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  log.ticks = k;
  log.final_faults = servo.faults();
  log.plant_stats = plant.stats();

  const double n_motion = static_cast<double>(std::max<long>(1, std::min(n_traj, k)));
  m.mae_deg = abs_err_sum / n_motion * kRadToDeg;
  m.mae_link_deg = abs_link_sum / n_motion * kRadToDeg;
  m.copper_loss = k_loss * i2_sum.cwiseProduct(R);
  m.rms_current = (i2_sum / T).cwiseSqrt();
  m.final_error_deg = e_last * kRadToDeg;
  m.payload_mass = servo.payload_mass();
  for (int j = 0; j < kNumJoints; ++j) {
    if (log.status != SimStatus::Ok || k < n_total) {
      m.settling_time(j) = std::numeric_limits<double>::quiet_NaN();
    } else if (last_outside(j) < 0.0) {
      m.settling_time(j) = 0.0;
    } else if (last_outside(j) >= static_cast<double>(n_total)) {
      m.settling_time(j) = std::numeric_limits<double>::quiet_NaN();  // still outside at the end
    } else {
      m.settling_time(j) = (last_outside(j) + 1.0) * dt - T;
    }
  }
  m.wall_time = wall;
  m.real_time_factor = wall > 0.0 ? (k * dt) / wall : 0.0;
  return log;
}

// ---- square task ---------------------------------------------------------------------------------

std::array<PlanarVec<>, 4> square_task_corners() {
  return {PlanarVec<>(0.15, -0.10), PlanarVec<>(0.35, -0.10), PlanarVec<>(0.35, 0.10), PlanarVec<>(0.15, 0.10)};
}

std::array<JointVec<>, 4> square_task_joint_targets(const ScaraModel& robot, int elbow) {
  const auto corners = square_task_corners();
  std::array<JointVec<>, 4> q{};
  const char* names = "ABCD";
  for (std::size_t c = 0; c < 4; ++c) {
    const IkSolution s = inverse_kinematics(robot, corners[c], elbow);  // applies the joint limits
    if (!s.ok)
      throw ConfigError(std::string("square_task: corner ") + names[c] + ": " +
                        describe_ik_failure(robot, corners[c], elbow, s));
    q[c] = s.q;
  }
  return q;
}

TrajectorySequence square_task(const ScaraModel& robot, double tm, double rest, double alpha, double beta) {
  const auto q = square_task_joint_targets(robot);
  std::vector<AnyTrajectory> moves;
  for (std::size_t c = 0; c < 4; ++c) moves.emplace_back(ScurveTrajectory(q[c], q[(c + 1) % 4], tm, alpha, beta));
  return square_task(moves, rest);
}

TrajectorySequence square_task(const std::vector<AnyTrajectory>& moves, double rest) {
  if (moves.size() != 4)
    throw ConfigError("square_task: moves has " + std::to_string(moves.size()) +
                      " entries: must be 4 (A->B, B->C, C->D, D->A)");
  TrajectorySequence seq;
  for (const auto& mv : moves) {
    seq.add_move(mv);
    seq.add_rest(rest);
  }
  return seq;
}

}  // namespace ddscara::sim
