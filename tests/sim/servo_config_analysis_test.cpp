// Every ServoConfig / AxisServoConfig field against the linear analysis of
// include/ddscara/sim/frequency_response.hpp (frequency_response, closed_loop_stability): each field is
// modelled (changing it changes the analysed loop), rejected (the analysis throws ConfigError naming it)
// or irrelevant to a linear small-signal model (changing it leaves the analysis bit-identical), and the
// table below must list them all. Plus a time-domain cross-check of the analysed closed loop against the
// real Servo::step on the simulated plant with velocity_gain_scheduling on (issue 9, item 1).
#include <ddscara/core/presets.hpp>
#include <ddscara/core/servo.hpp>
#include <ddscara/sim/closed_loop.hpp>
#include <ddscara/sim/frequency_response.hpp>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <cmath>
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
                                velocity_gain_scheduling, velocity_gain_reference_theta2, dff_model, dff_elastic] = c;
}
const std::vector<std::string> kServoConfigFields{
    "current_loop_rate", "outer_loop_divider", "axes", "bus_voltage_nominal", "bus_voltage_min", "bus_voltage_max",
    "voltage_limit_factor", "dff_enabled", "velocity_ff_enabled", "back_emf_decoupling", "dq_decoupling",
    "filters_enabled", "filter_update", "filter_update_threshold", "dff_coulomb_width", "current_input", "velocity_gain_scheduling",
    "velocity_gain_reference_theta2", "dff_model", "dff_elastic"};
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

}  // namespace
