#pragma once
//! Not real-time: allocates (PCHIP schedules of the tuned Bi-Quads; may throw ConfigError); configuration time.
//! The paper's servo design: ServoConfig::paper_default, the gains, limits and filters of the seed's
//! control system (Liu et al. 2024, Section III-B; the design rule of docs/servo.md) computed for a
//! ScaraModel, with the posture-scheduled Bi-Quads that ddscara::sim::tune_filters placed on the paper arm
//! (generated table paper_filter_schedule.hpp). Configuration time, not the real-time path (it builds PCHIP
//! schedules and may throw ConfigError).

#include <ddscara/core/biquad.hpp>
#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/paper_filter_schedule.hpp>
#include <ddscara/core/posture_schedule.hpp>
#include <ddscara/core/robot_params.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/servo/servo_config.hpp>
#include <ddscara/servo/velocity_gain_schedule.hpp>

#include <array>
#include <cstddef>
#include <span>

namespace ddscara {

inline ServoConfig ServoConfig::paper_default(const ScaraModel& model) {
  ServoConfig cfg;
  // Dynamics feedforward: the inverse compliant model (elastic_feedforward.hpp) with the plant preset's
  // documented compliance, its jerk/snap from a 400 Hz reference filter so any C0 reference is accepted (as
  // eq. 25). On the Table-2 move it cuts the link-side MAE ~40x vs no feedforward and ~17-33x vs Rigid
  // (docs/servo.md, "Default feedforward"; reproduce section dff).
  cfg.dff_model = DffModel::Elastic;
  cfg.dff_elastic = ElasticFeedforwardConfig::paper_default(model);  // the plant preset's documented values
  cfg.dff_elastic.reference_filter_cutoff = 400.0;  // [Hz], < 0.05 x the outer-loop rate (1 kHz at 20 kHz)
  constexpr double kTwoPi = detail::kTwoPi;
  const double theta_nom = 47.0 * kTwoPi / 360.0;  // Fig. 13 posture
  const double wc = kTwoPi * 1000.0;               // current-loop bandwidth [rad/s]
  const double wv = kTwoPi * 40.0;                 // velocity-loop bandwidth [rad/s]
  const RobotParams& rp = model.params();
  for (int i = 0; i < kNumJoints; ++i) {
    AxisServoConfig& a = cfg.axes[static_cast<std::size_t>(i)];
    const JointParams& jp = rp.joints[static_cast<std::size_t>(i)];
    const double N = jp.ratio, Kt = jp.torque_constant;
    const double J = detail::axis_inertia(model, i, theta_nom);
    a.current_gain = jp.inductance * wc;
    a.current_integral_gain = jp.resistance * wc;
    a.back_emf_constant = Kt;
    a.inductance = jp.inductance;
    a.velocity_gain = J * wv / (N * Kt);
    a.velocity_integral_gain = a.velocity_gain * wv / 8.0;  // PI zero at ωv/8, an octave below Kpp
    a.position_gain = wv / 4.0;
    a.current_limit = jp.peak_current;
    a.overcurrent_limit = 1.25 * jp.peak_current;
    a.continuous_current = jp.continuous_current;
    a.i2t_time = 1.0;
    a.velocity_limit = 20.0;
    a.velocity_command_limit = 15.0;
    a.following_error_limit = 0.2;
    a.encoder_counts_per_rev = 8388608;
    // Filter bank (Section III-B): the low-pass, then the tuned, posture-scheduled Bi-Quads.
    FilterBankConfig& fb = a.filters;
    fb.slots[0].enabled = true;
    fb.slots[0].type = FilterType::LowPass;
    fb.slots[0].schedule = PostureSchedule::constant(BiquadParams{kTwoPi * 2000.0, 0.0, kTwoPi * 2000.0, 0.7});
    std::size_t slot = 1;
    for (const auto& bq : paper_filters::kBiquads) {
      if (bq.axis != i || slot >= fb.slots.size()) continue;
      std::array<ScheduleKnot, kMaxScheduleKnots> knots{};
      for (int k = 0; k < bq.knot_count; ++k) {
        const auto& r = bq.knots[static_cast<std::size_t>(k)];
        knots[static_cast<std::size_t>(k)] = ScheduleKnot{r[0], BiquadParams{r[1], r[2], r[3], r[4]}};
      }
      fb.slots[slot].enabled = true;
      fb.slots[slot].type = FilterType::Biquad;
      fb.slots[slot].schedule =
          PostureSchedule::pchip(std::span<const ScheduleKnot>(knots.data(), static_cast<std::size_t>(bq.knot_count)));
      ++slot;
    }
  }
  return cfg;
}

}  // namespace ddscara
