// Every ServoConfig / AxisServoConfig field against the linear analysis of
// include/ddscara/sim/frequency_response.hpp (frequency_response, closed_loop_stability): each field is
// modelled (changing it changes the analysed loop), rejected (the analysis throws ConfigError naming it)
// or irrelevant to a linear small-signal model (changing it leaves the analysis bit-identical), and the
// table below must list them all. Plus a time-domain cross-check of the analysed closed loop against the
// real Servo::step on the simulated plant with velocity_gain_scheduling on (issue 9, item 1).
#include <ddscara/core/presets.hpp>
#include <ddscara/servo/servo.hpp>
#include <ddscara/sim/closed_loop.hpp>
#include <ddscara/sim/frequency_response.hpp>
#include <ddscara/sim/servo_linear_model.hpp>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <complex>
#include <cstdio>
#include <functional>
#include <numbers>
#include <set>
#include <string>
#include <vector>

namespace {

using ddscara::AxisServoConfig;
using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::ServoConfig;
using ddscara::sim::PlantConfig;
using cd = std::complex<double>;

constexpr double kPi = std::numbers::pi;
constexpr double kTheta2 = 2.2;  // analysed posture [rad] (126°), far from the 47° the gains were designed at

// Compile-time field lists. A structured binding needs exactly as many names as the struct has
// fields: adding a field to ServoConfig or AxisServoConfig breaks the build of this test until the field
// is named here and classified in the tables below (whose names are checked against these lists).
[[maybe_unused]] void servo_config_fields(const ServoConfig& c) {
  [[maybe_unused]] const auto& [current_loop_rate, outer_loop_divider, axes, bus_voltage_nominal, bus_voltage_min,
                                bus_voltage_max, voltage_limit_factor, dff_enabled, velocity_ff_enabled,
                                back_emf_decoupling, dq_decoupling, filters_enabled, filter_update,
                                filter_update_threshold, dff_coulomb_width, current_input,
                                velocity_gain_scheduling, velocity_gain_reference_theta2, dff_model, dff_elastic,
                                state_feedback_enabled, payload_estimation, payload_estimation_prior_weight,
                                payload_estimation_memory, payload_estimation_max_mass,
                                payload_estimation_filter_cutoff] = c;
}
const std::vector<std::string> kServoConfigFields{
    "current_loop_rate", "outer_loop_divider", "axes", "bus_voltage_nominal", "bus_voltage_min", "bus_voltage_max",
    "voltage_limit_factor", "dff_enabled", "velocity_ff_enabled", "back_emf_decoupling", "dq_decoupling",
    "filters_enabled", "filter_update", "filter_update_threshold", "dff_coulomb_width", "current_input", "velocity_gain_scheduling",
    "velocity_gain_reference_theta2", "dff_model", "dff_elastic", "state_feedback_enabled", "payload_estimation",
    "payload_estimation_prior_weight", "payload_estimation_memory", "payload_estimation_max_mass",
    "payload_estimation_filter_cutoff"};
[[maybe_unused]] void axis_servo_config_fields(const AxisServoConfig& a) {
  [[maybe_unused]] const auto& [position_gain, velocity_command_limit, velocity_gain, velocity_integral_gain,
                                velocity_filter_cutoff, filters, current_limit, current_gain, current_integral_gain,
                                back_emf_constant, inductance, pole_pairs, electrical_offset, encoder_counts_per_rev,
                                encoder_max_jump, encoder_count_modulus, following_error_limit, velocity_limit,
                                overcurrent_limit, continuous_current, i2t_time, i2t_reset_level] = a;
}
const std::vector<std::string> kAxisServoConfigFields{
    "position_gain", "velocity_command_limit", "velocity_gain", "velocity_integral_gain", "velocity_filter_cutoff",
    "filters", "current_limit", "current_gain", "current_integral_gain", "back_emf_constant", "inductance",
    "pole_pairs", "electrical_offset", "encoder_counts_per_rev", "encoder_max_jump", "encoder_count_modulus",
    "following_error_limit", "velocity_limit", "overcurrent_limit", "continuous_current", "i2t_time",
    "i2t_reset_level"};

enum class Role {
  Modelled,             ///< changes frequency_response and (divider 1) closed_loop_stability's loop
  RejectedByStability,  ///< modelled by frequency_response; closed_loop_stability throws ConfigError naming it
  StateSpaceOnly,       ///< modelled by closed_loop_stability; frequency_response throws ConfigError naming it
  Irrelevant,           ///< does not enter the linear small-signal loop: the analysis is bit-identical
  PerAxis,              ///< `axes`: walked field by field in the axis table
};

struct Field {
  std::string name;
  Role role;
  const char* reason;
  std::function<void(ServoConfig&)> change;  // a valid different value
};

struct AxisField {
  std::string name;
  Role role;
  const char* reason;
  std::function<void(AxisServoConfig&)> change;
};

const char* kLimit = "a clamp / limit: inactive in the small-signal loop";
const char* kProtection = "a protection trip: no part of the loop while it does not trip";
const char* kPhase = "phase-current measurement: at rest (ωe = 0) the Park transform gives the same i_q";

std::vector<Field> servo_fields() {
  return {
      {"current_loop_rate", Role::Modelled, "sampling period T of every discrete block",
       [](ServoConfig& s) { s.current_loop_rate = 16000.0; }},
      {"outer_loop_divider", Role::RejectedByStability, "outer period k T; the state-space analysis needs k = 1",
       [](ServoConfig& s) { s.outer_loop_divider = 2; }},
      {"axes", Role::PerAxis, "walked in the axis table", nullptr},
      {"bus_voltage_nominal", Role::Irrelevant, "design / Python default only",
       [](ServoConfig& s) { s.bus_voltage_nominal = 300.0; }},
      {"bus_voltage_min", Role::Irrelevant, kProtection, [](ServoConfig& s) { s.bus_voltage_min = 40.0; }},
      {"bus_voltage_max", Role::Irrelevant, kProtection, [](ServoConfig& s) { s.bus_voltage_max = 400.0; }},
      {"voltage_limit_factor", Role::Irrelevant, kLimit, [](ServoConfig& s) { s.voltage_limit_factor = 0.5; }},
      {"dff_enabled", Role::Irrelevant, "feedforward: outside the feedback loop the analysis describes",
       [](ServoConfig& s) { s.dff_enabled = !s.dff_enabled; }},
      {"velocity_ff_enabled", Role::Irrelevant, "feedforward: the analysed closed loop is feedback only",
       [](ServoConfig& s) { s.velocity_ff_enabled = !s.velocity_ff_enabled; }},
      {"back_emf_decoupling", Role::Modelled, "Ke N D(z) added to the voltage",
       [](ServoConfig& s) { s.back_emf_decoupling = !s.back_emf_decoupling; }},
      {"dq_decoupling", Role::Irrelevant, "ωe L i terms: products of two rest-zero signals, no first-order part",
       [](ServoConfig& s) { s.dq_decoupling = !s.dq_decoupling; }},
      {"filters_enabled", Role::Modelled, "filter bank F(z) in or out",
       [](ServoConfig& s) { s.filters_enabled = !s.filters_enabled; }},
      {"filter_update", Role::Irrelevant,
       "when the banks reload while θ2 moves: at the analysed posture every mode holds the scheduled sections",
       [](ServoConfig& s) { s.filter_update = ddscara::FilterUpdate::EveryTick; }},
      {"filter_update_threshold", Role::Irrelevant, "the same: the reload trigger, not the loaded coefficients",
       [](ServoConfig& s) { s.filter_update_threshold = 1e-3; }},
      {"dff_coulomb_width", Role::Irrelevant, "feedforward (DFF) smoothing", [](ServoConfig& s) { s.dff_coulomb_width = 0.05; }},
      {"current_input", Role::Irrelevant, kPhase,
       [](ServoConfig& s) { s.current_input = ddscara::CurrentInput::PhaseCurrents; }},
      {"velocity_gain_scheduling", Role::Modelled, "Kvp, Kvi scaled by velocity_gain_scale(θ2)",
       [](ServoConfig& s) { s.velocity_gain_scheduling = !s.velocity_gain_scheduling; }},
      {"velocity_gain_reference_theta2", Role::Modelled, "J_ref of the scale (scheduling on in the base)",
       [](ServoConfig& s) { s.velocity_gain_reference_theta2 = 1.2; }},
      {"dff_model", Role::Irrelevant,
       "feedforward: the elastic model shapes the references and the current from the setpoint alone, outside the "
       "feedback loop (like dff_enabled); at rest its deflection and base model are zero",
       [](ServoConfig& s) {  // toggled: paper_default is Elastic
         s.dff_model = s.dff_model == ddscara::DffModel::Rigid ? ddscara::DffModel::Elastic : ddscara::DffModel::Rigid;
       }},
      {"dff_elastic", Role::Irrelevant, "parameters of that feedforward (the same reason)",
       [](ServoConfig& s) {
         s.dff_model = ddscara::DffModel::Elastic;
         s.dff_elastic.joints[0].stiffness *= 2.0;
         s.dff_elastic.base.enabled = !s.dff_elastic.base.enabled;
       }},
      {"state_feedback_enabled", Role::StateSpaceOnly,
       "observer and current-reference correction of both axes (multivariable: not in the z-domain view)",
       [](ServoConfig& s) { s.state_feedback_enabled = !s.state_feedback_enabled; }},
      // The estimate acts through the feedforward, and its regressor is zero at a resting reference (no data).
      {"payload_estimation", Role::Irrelevant, "feedforward's payload estimate: frozen at a resting reference",
       [](ServoConfig& s) { s.payload_estimation = !s.payload_estimation; }},
      {"payload_estimation_prior_weight", Role::Irrelevant, "the same estimate's prior",
       [](ServoConfig& s) { s.payload_estimation_prior_weight = 0.04; }},
      {"payload_estimation_memory", Role::Irrelevant, "the same estimate's memory",
       [](ServoConfig& s) { s.payload_estimation_memory = 3.0; }},
      {"payload_estimation_max_mass", Role::Irrelevant, "the same estimate's clamp",
       [](ServoConfig& s) { s.payload_estimation_max_mass = 5.0; }},
      {"payload_estimation_filter_cutoff", Role::Irrelevant, "the same estimate's regressor filter",
       [](ServoConfig& s) { s.payload_estimation_filter_cutoff = 30.0; }},
  };
}

std::vector<AxisField> axis_fields() {
  return {
      {"position_gain", Role::Modelled, "Kpp", [](AxisServoConfig& a) { a.position_gain *= 1.5; }},
      {"velocity_command_limit", Role::Irrelevant, kLimit, [](AxisServoConfig& a) { a.velocity_command_limit = 5.0; }},
      {"velocity_gain", Role::Modelled, "Kvp", [](AxisServoConfig& a) { a.velocity_gain *= 1.5; }},
      {"velocity_integral_gain", Role::Modelled, "Kvi", [](AxisServoConfig& a) { a.velocity_integral_gain *= 1.5; }},
      {"velocity_filter_cutoff", Role::Modelled, "low-pass in D(z)", [](AxisServoConfig& a) { a.velocity_filter_cutoff = 800.0; }},
      {"filters", Role::Modelled, "F(z)", [](AxisServoConfig& a) { a.filters.slots[0].enabled = false; }},
      {"current_limit", Role::Irrelevant, kLimit,
       [](AxisServoConfig& a) { a.current_limit = 0.5 * (a.current_limit + a.continuous_current); }},
      {"current_gain", Role::Modelled, "Kcp", [](AxisServoConfig& a) { a.current_gain *= 1.5; }},
      {"current_integral_gain", Role::Modelled, "Kci", [](AxisServoConfig& a) { a.current_integral_gain *= 1.5; }},
      {"back_emf_constant", Role::Modelled, "Ke of the decoupling (on in the base)",
       [](AxisServoConfig& a) { a.back_emf_constant *= 1.5; }},
      {"inductance", Role::Irrelevant, "L of the dq decoupling (see dq_decoupling)", [](AxisServoConfig& a) { a.inductance *= 2.0; }},
      {"pole_pairs", Role::Irrelevant, kPhase, [](AxisServoConfig& a) { a.pole_pairs = 4; }},
      {"electrical_offset", Role::Irrelevant, kPhase, [](AxisServoConfig& a) { a.electrical_offset = 0.3; }},
      {"encoder_counts_per_rev", Role::Irrelevant, "resolution: quantization is neglected by a linear model",
       [](AxisServoConfig& a) { a.encoder_counts_per_rev /= 2; }},
      {"encoder_max_jump", Role::Irrelevant, kProtection, [](AxisServoConfig& a) { a.encoder_max_jump = 1'000'000; }},
      {"encoder_count_modulus", Role::Irrelevant, "counter wrap: the unwrapped position is the same signal",
       [](AxisServoConfig& a) { a.encoder_count_modulus = std::int64_t{1} << 32; }},
      {"following_error_limit", Role::Irrelevant, kProtection, [](AxisServoConfig& a) { a.following_error_limit = 0.1; }},
      {"velocity_limit", Role::Irrelevant, kProtection, [](AxisServoConfig& a) { a.velocity_limit = 10.0; }},
      {"overcurrent_limit", Role::Irrelevant, kProtection, [](AxisServoConfig& a) { a.overcurrent_limit *= 1.2; }},
      {"continuous_current", Role::Irrelevant, kProtection, [](AxisServoConfig& a) { a.continuous_current *= 0.8; }},
      {"i2t_time", Role::Irrelevant, kProtection, [](AxisServoConfig& a) { a.i2t_time = 2.0; }},
      {"i2t_reset_level", Role::Irrelevant, kProtection, [](AxisServoConfig& a) { a.i2t_reset_level = 0.3; }},
  };
}

//! What the analysis says about a servo at kTheta2: open and closed loop of both axes on a fixed grid,
//! and the spectral radius of the sampled-data loop (NaN when outer_loop_divider != 1).
struct Analysis {
  std::vector<cd> values;
  double radius{std::nan("")};
};

Analysis analyse(const ScaraModel& m, const ServoConfig& s, const PlantConfig& plant) {
  ddscara::sim::FrequencyResponseOptions opt;
  opt.f_min = 2.0;
  opt.f_max = 3000.0;
  opt.points = 40;
  Analysis r;
  for (int a = 0; a < 2; ++a) {
    const auto fr = ddscara::sim::frequency_response(m, s, plant, kTheta2, a, opt);
    r.values.insert(r.values.end(), fr.open_loop.begin(), fr.open_loop.end());
    r.values.insert(r.values.end(), fr.closed_loop.begin(), fr.closed_loop.end());
  }
  if (s.outer_loop_divider == 1) r.radius = ddscara::sim::closed_loop_stability(m, s, plant, kTheta2).spectral_radius;
  return r;
}

//! Largest relative difference of the loop responses [-].
double response_change(const Analysis& a, const Analysis& b) {
  double d = 0.0;
  for (std::size_t k = 0; k < a.values.size(); ++k)
    d = std::max(d, std::abs(a.values[k] - b.values[k]) / std::max(std::abs(a.values[k]), 1e-12));
  return d;
}

ServoConfig base_servo(const ScaraModel& m) {
  ServoConfig s = ddscara::ServoConfig::paper_default(m);
  s.velocity_gain_scheduling = true;  // so that velocity_gain_reference_theta2 matters
  return s;
}

TEST(ServoConfigFields, TablesListEveryField) {
  std::vector<std::string> names, axis_names;
  for (const auto& f : servo_fields()) names.push_back(f.name);
  for (const auto& f : axis_fields()) axis_names.push_back(f.name);
  EXPECT_EQ(names, kServoConfigFields);
  EXPECT_EQ(axis_names, kAxisServoConfigFields);
}

TEST(ServoConfigFields, EveryFieldIsModelledRejectedOrIrrelevant) {
  const ScaraModel m(ddscara::paper_ddscara());
  const PlantConfig plant = PlantConfig::paper_default(m);
  const ServoConfig base = base_servo(m);
  ASSERT_NE(ddscara::velocity_gain_scale(m, base, 0, kTheta2), 1.0);
  const Analysis ref = analyse(m, base, plant);
  const auto check = [&](const std::string& name, Role role, const ServoConfig& changed) {
    SCOPED_TRACE(name);
    ASSERT_TRUE(changed.validate<false>()) << "the table's change must be a valid configuration";
    if (role == Role::RejectedByStability) {
      try {
        ddscara::sim::closed_loop_stability(m, changed, plant, kTheta2);
        ADD_FAILURE() << "closed_loop_stability accepted " << name;
      } catch (const ddscara::ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      }
    }
    if (role == Role::StateSpaceOnly) {
      try {
        ddscara::sim::frequency_response(m, changed, plant, kTheta2, 0);
        ADD_FAILURE() << "frequency_response accepted " << name;
      } catch (const ddscara::ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      }
      EXPECT_NE(ddscara::sim::closed_loop_stability(m, changed, plant, kTheta2).spectral_radius, ref.radius);
      return;
    }
    const Analysis got = analyse(m, changed, plant);
    const double d = response_change(ref, got);
    if (role == Role::Irrelevant) {
      EXPECT_EQ(d, 0.0);
      EXPECT_EQ(got.radius, ref.radius);
    } else {
      // Modelled: the loop responses move (and for divider-1 changes, the sampled-data loop's radius).
      EXPECT_GT(d, 1e-6);
      if (role == Role::Modelled) {
        EXPECT_NE(got.radius, ref.radius);
      }
    }
  };
  for (const Field& f : servo_fields()) {
    if (f.role == Role::PerAxis) continue;
    ServoConfig s = base;
    f.change(s);
    check(f.name, f.role, s);
  }
  for (int axis = 0; axis < 2; ++axis)
    for (const AxisField& f : axis_fields()) {
      ServoConfig s = base;
      f.change(s.axes[static_cast<std::size_t>(axis)]);
      check("axes[" + std::to_string(axis) + "]." + f.name, f.role, s);
    }
}

//! q_ref,0 = q0 + A sin(ω t) on the shoulder, elbow held at q0(1).
struct ShoulderSine {
  JointVec<> q0;
  double amplitude, omega, length;
  double duration() const { return length; }
  ddscara::TrajectorySample sample(double t) const noexcept {
    ddscara::TrajectorySample s;
    s.q = q0;
    s.q(0) += amplitude * std::sin(omega * t);
    s.v(0) = amplitude * omega * std::cos(omega * t);
    s.a(0) = -amplitude * omega * omega * std::sin(omega * t);
    return s;
  }
};

//! Complex amplitude Y (y ≈ Re(Y e^{jωt}) + c) by least squares over the samples with t >= t0.
cd fit_sine(const std::vector<double>& t, const std::vector<double>& y, double omega, double t0) {
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < t.size(); ++k) {
    if (t[k] < t0) continue;
    const Eigen::Vector3d r(std::cos(omega * t[k]), -std::sin(omega * t[k]), 1.0);
    N += r * r.transpose();
    b += r * y[k];
  }
  const Eigen::Vector3d x = N.ldlt().solve(b);
  return {x(0), x(1)};
}

TEST(ServoConfigFields, GainScheduledClosedLoopMatchesTheRealServoInTheTimeDomain) {
  // The real Servo::step with velocity_gain_scheduling on drives the friction-free compliant plant
  // along a 0.1 mrad shoulder sine at θ2 = 126°; the measured q_0 / q_ref,0 (sine fit over whole periods
  // after the transient) must match frequency_response's closed loop, which must now include the
  // scheduled gains: the unscheduled analysis is checked to miss it.
  const ScaraModel m(ddscara::paper_ddscara());
  PlantConfig plant = PlantConfig::paper_default(m);
  plant.friction_scale = 0.0;  // Coulomb friction is not linear (and not in the linearization)
  ServoConfig servo = base_servo(m);
  servo.dff_enabled = false;         // the analysed closed loop is feedback only
  servo.velocity_ff_enabled = false;
  for (int a = 0; a < 2; ++a) {  // 30-bit encoders: quantization far below the test signal
    servo.axes[static_cast<std::size_t>(a)].encoder_counts_per_rev = std::int64_t{1} << 30;
    plant.encoder_counts_per_rev[static_cast<std::size_t>(a)] = std::int64_t{1} << 30;
  }
  ServoConfig unscheduled = servo;
  unscheduled.velocity_gain_scheduling = false;
  const double scale = ddscara::velocity_gain_scale(m, servo, 0, kTheta2);
  const std::vector<double> freqs{5.0, 20.0, 60.0};
  ddscara::sim::FrequencyResponseOptions fo;
  fo.frequencies = freqs;
  const auto fr_on = ddscara::sim::frequency_response(m, servo, plant, kTheta2, 0, fo);
  const auto fr_off = ddscara::sim::frequency_response(m, unscheduled, plant, kTheta2, 0, fo);
  double worst_off = 0.0;
  for (std::size_t k = 0; k < freqs.size(); ++k) {
    const double w = 2.0 * kPi * freqs[k];
    const double periods = std::ceil(0.3 * freqs[k]);  // fit window: whole periods, >= 0.3 s
    const double t0 = 0.4, length = t0 + periods / freqs[k];
    const ShoulderSine sine{JointVec<>(0.0, kTheta2), 1e-4, w, length};
    ddscara::sim::SimOptions so;
    so.settle_time = 0.0;
    const auto log = ddscara::sim::simulate(m, sine, servo, plant, so);
    ASSERT_EQ(log.final_faults, 0u);
    std::vector<double> t, qr, q;
    for (std::size_t j = 0; j < log.t.size(); ++j) {
      if (log.t[j] > length) break;  // whole periods only
      t.push_back(log.t[j]);
      qr.push_back(log.q_ref[j](0));
      q.push_back(log.q[j](0));
    }
    t.pop_back(), qr.pop_back(), q.pop_back();  // [t0, length): a whole number of periods
    const cd sim = fit_sine(t, q, w, t0) / fit_sine(t, qr, w, t0);
    const cd on = fr_on.closed_loop[k], off = fr_off.closed_loop[k];
    std::printf("[ scheduling ] %5.1f Hz (scale %.3f): time domain |T| %.4f %7.2f deg, analysis %.4f %7.2f deg, "
                "unscheduled analysis %.4f %7.2f deg\n",
                freqs[k], scale, std::abs(sim), std::arg(sim) * 180.0 / kPi, std::abs(on), std::arg(on) * 180.0 / kPi,
                std::abs(off), std::arg(off) * 180.0 / kPi);
    EXPECT_LT(std::abs(sim - on) / std::abs(sim), 0.02) << freqs[k] << " Hz";
    worst_off = std::max(worst_off, std::abs(sim - off) / std::abs(sim));
  }
  EXPECT_GT(worst_off, 0.1) << "the test does not tell the scheduled loop from the unscheduled one";
}

//! The configurations the linear model must reproduce: the base and every field the analysis models
//! (each changed as in the tables, on each axis), plus outer_loop_divider = 2 (modelled by the z-domain
//! view; the state-space view steps it tick by tick here). Feedforwards off: outside the feedback loop.
std::vector<std::pair<std::string, ServoConfig>> modelled_variants(const ScaraModel& m) {
  ServoConfig base = base_servo(m);
  base.dff_enabled = false;
  base.velocity_ff_enabled = false;
  for (auto& a : base.axes) a.encoder_counts_per_rev = std::int64_t{1} << 44;  // quantization far below the signal
  std::vector<std::pair<std::string, ServoConfig>> out{{"base", base}};
  for (const Field& f : servo_fields()) {
    if (f.role == Role::Irrelevant || f.role == Role::PerAxis) continue;
    ServoConfig s = base;
    f.change(s);
    out.emplace_back(f.name, s);
  }
  for (int axis = 0; axis < 2; ++axis)
    for (const AxisField& f : axis_fields()) {
      if (f.role == Role::Irrelevant) continue;
      ServoConfig s = base;
      f.change(s.axes[static_cast<std::size_t>(axis)]);
      out.emplace_back("axes[" + std::to_string(axis) + "]." + f.name, s);
    }
  ServoConfig lp = base;  // the velocity low-pass (off in the preset)
  for (auto& a : lp.axes) a.velocity_filter_cutoff = 800.0;
  lp.outer_loop_divider = 2;
  out.emplace_back("velocity_filter_cutoff with outer_loop_divider 2", lp);
  return out;
}

//! Drives the real Servo at rest at (0, kTheta2) with encoder and current deviations dq(n), di(n) after a
//! warm-up (filter banks loaded at the posture); returns the voltage deviations u(n) - u_rest.
std::vector<JointVec<>> servo_voltages(const ScaraModel& m, const ServoConfig& cfg,
                                       const std::function<JointVec<>(long)>& dq,
                                       const std::function<JointVec<>(long)>& di, long ticks) {
  ddscara::Servo servo(m, cfg);
  const JointVec<> q0(0.0, kTheta2);
  ddscara::ServoInput in;
  in.setpoint.q = q0;
  in.bus_voltage = cfg.bus_voltage_nominal;
  const long warmup = 400L * cfg.outer_loop_divider;
  JointVec<> u_rest = JointVec<>::Zero();
  std::vector<JointVec<>> u;
  for (long n = -warmup; n < ticks; ++n) {
    const JointVec<> d = n < 0 ? JointVec<>::Zero() : dq(n);
    for (int a = 0; a < 2; ++a) in.encoder_counts[static_cast<std::size_t>(a)] = servo.link_to_counts(a, q0(a) + d(a));
    in.current_q = n < 0 ? JointVec<>::Zero() : di(n);
    const ddscara::ServoOutput o = servo.step(in);
    EXPECT_EQ(o.faults, 0u);
    if (n == -1) u_rest = o.voltage_q;
    if (n >= 0) u.push_back(o.voltage_q - u_rest);
  }
  return u;
}

TEST(ServoLinearModel, StateSpaceIsTheRealServoTickByTick) {
  // The model's difference equations (what closed_loop_stability steps) against Servo::step, for every
  // modelled option: deterministic pseudo-random encoder and current deviations on both axes, the
  // voltages compared tick by tick. The model is fed the angles the servo measures (the encoder counts
  // converted back), so only the second-order terms (gain scale and filter schedule following the
  // measured θ2) separate the two.
  const ScaraModel m(ddscara::paper_ddscara());
  for (const auto& [name, cfg] : modelled_variants(m)) {
    SCOPED_TRACE(name);
    const ddscara::Servo probe(m, cfg);
    const JointVec<> q0(0.0, kTheta2);
    std::uint64_t seed = 12345;
    const auto rnd = [&seed]() {  // uniform in [-1, 1)
      seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
      return static_cast<double>(seed >> 11) / static_cast<double>(1ULL << 52) - 1.0;
    };
    const long ticks = 3000;
    std::vector<JointVec<>> dq(ticks), di(ticks);
    for (long n = 0; n < ticks; ++n) {
      for (int a = 0; a < 2; ++a) {
        const double q = q0(a) + 1e-7 * rnd();  // [rad]
        dq[static_cast<std::size_t>(n)](a) =
            probe.counts_to_link(a, probe.link_to_counts(a, q)) - probe.counts_to_link(a, probe.link_to_counts(a, q0(a)));
        di[static_cast<std::size_t>(n)](a) = 1e-3 * rnd();  // [A]
      }
    }
    const auto u_servo = servo_voltages(
        m, cfg, [&](long n) { return dq[static_cast<std::size_t>(n)]; }, [&](long n) { return di[static_cast<std::size_t>(n)]; },
        ticks);
    const ddscara::sim::ServoLinearModel model(m, cfg, kTheta2);
    std::vector<double> x(static_cast<std::size_t>(model.states()), 0.0);
    double worst = 0.0, scale = 0.0;
    for (long n = 0; n < ticks; ++n) {
      const JointVec<> u = model.step(x.data(), dq[static_cast<std::size_t>(n)], di[static_cast<std::size_t>(n)], n);
      worst = std::max(worst, (u - u_servo[static_cast<std::size_t>(n)]).cwiseAbs().maxCoeff());
      scale = std::max(scale, u_servo[static_cast<std::size_t>(n)].cwiseAbs().maxCoeff());
    }
    EXPECT_GT(scale, 1e-3);
    EXPECT_LT(worst, 1e-5 * scale) << "largest |u_model - u_servo| " << worst << " V of " << scale << " V";
  }
}

TEST(ServoLinearModel, ZDomainResponseIsTheRealServosLoopGain) {
  // The model's z-domain controller (what frequency_response and tune_filters compose with the plant)
  // against Servo::step driven by sines, for every modelled option: u / θ_a (the velocity and position
  // loops through the filters into the current PI, plus the back-EMF term) and u / i_a (the current PI),
  // fitted over whole periods after the transient. With outer_loop_divider 2 the fit takes the
  // fundamental, which the hold Ho(z) describes (on i_ref and on the back-EMF velocity alike).
  const ScaraModel m(ddscara::paper_ddscara());
  const std::vector<double> freqs{10.0, 100.0, 1000.0};  // whole numbers of 20 kHz ticks per period
  for (const auto& [name, cfg] : modelled_variants(m)) {
    SCOPED_TRACE(name);
    if (cfg.state_feedback_enabled) continue;  // StateSpaceOnly: response() refuses it
    const ddscara::sim::ServoLinearModel model(m, cfg, kTheta2);
    const double T = 1.0 / cfg.current_loop_rate;
    for (int a = 0; a < 2; ++a)
      for (double f : freqs) {
        const double w = 2.0 * kPi * f;
        const long ticks = static_cast<long>(std::lround((0.1 + std::ceil(0.2 * f) / f) / T));
        const double amp_q = 1e-7, amp_i = 1e-3;
        const auto unit = [a](double v) {
          JointVec<> r = JointVec<>::Zero();
          r(a) = v;
          return r;
        };
        const auto zero = [](long) { return JointVec<>::Zero(); };
        const auto u_q = servo_voltages(m, cfg, [&](long n) { return unit(amp_q * std::sin(w * n * T)); }, zero, ticks);
        const auto u_i = servo_voltages(m, cfg, zero, [&](long n) { return unit(amp_i * std::sin(w * n * T)); }, ticks);
        // Least squares u ≈ Re(U e^{jωt}) + c0 + c1 t over t >= 0.1 s (integrators leave an offset and a ramp).
        const auto fit = [&](const std::vector<JointVec<>>& u) {
          Eigen::Matrix4d N = Eigen::Matrix4d::Zero();
          Eigen::Vector4d b = Eigen::Vector4d::Zero();
          for (long n = static_cast<long>(std::lround(0.1 / T)); n < ticks; ++n) {
            const double t = n * T;
            const Eigen::Vector4d r(std::cos(w * t), -std::sin(w * t), 1.0, t);
            N += r * r.transpose();
            b += r * u[static_cast<std::size_t>(n)](a);
          }
          const Eigen::Vector4d x = N.ldlt().solve(b);
          return cd(x(0), x(1));
        };
        // The input sin(ωt) = Re(-j e^{jωt}).
        const cd g_q = fit(u_q) / (cd(0.0, -1.0) * amp_q), g_i = fit(u_i) / (cd(0.0, -1.0) * amp_i);
        const auto [m_q, m_i] = model.voltage_response(a, w);
        // Whole periods of the sine and of its images about the outer rate: the fundamental fit is exact
        // for k = 2 too.
        const double tol = 1e-4;
        EXPECT_LT(std::abs(g_q - m_q) / std::abs(m_q), tol) << "u/theta axis " << a << " at " << f << " Hz: servo " << g_q << ", model " << m_q;
        EXPECT_LT(std::abs(g_i - m_i) / std::abs(m_i), tol) << "u/i axis " << a << " at " << f << " Hz: servo " << g_i << ", model " << m_i;
      }
  }
}

}  // namespace
