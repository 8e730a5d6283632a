#pragma once
//! Encoder reading and velocity estimation of one servo axis.
//!
//! AxisEncoder turns the interface's motor-side counts into the measured position: absolute counts are
//! taken as they are; a counter that wraps modulo encoder_count_modulus is differenced modulo it (wrapped to
//! ±modulus/2) and accumulated in an int64 of its own. Every reading is checked against the last one (and the
//! first after reset against the expected position): a step above the per-tick jump limit, or an error
//! flagged by the interface, is an encoder fault. Count arithmetic is overflow-free for every int64 reading.
//! The link angle is q = counts · 2π / (cpr · N).
//!
//! VelocityEstimator: the link rate from the count difference over one outer-loop period,
//! v = Δcounts · 2π / (cpr · N) / T_outer, optionally through a first-order low-pass
//! (velocity_filter_cutoff, discretized by the exact pole e^(−2π fc T_outer)).
//!
//! Real-time: read(), take_counts_since_velocity_sample() and update() are noexcept and allocation-free; the
//! constructor derives the jump limit and throws ConfigError when it cannot be represented.

#include <ddscara/core/biquad.hpp>
#include <ddscara/core/types.hpp>
#include <ddscara/servo/servo_config.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>

namespace ddscara {

namespace detail {
//! a − b, saturated to the int64 range instead of overflowing [counts].
constexpr std::int64_t saturating_count_diff(std::int64_t a, std::int64_t b) noexcept {
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min();
  if (b < 0 && a > kMax + b) return kMax;
  if (b > 0 && a < kMin + b) return kMin;
  return a - b;
}
//! a − b of a counter that wraps modulo `mod` (in [1, 2^62]), wrapped into (−mod/2, mod/2] [counts].
constexpr std::int64_t wrapped_count_diff(std::int64_t a, std::int64_t b, std::int64_t mod) noexcept {
  std::int64_t ra = a % mod, rb = b % mod;  // well defined for every int64 with mod > 0
  if (ra < 0) ra += mod;
  if (rb < 0) rb += mod;
  std::int64_t d = ra - rb;  // in (−mod, mod): no overflow for mod <= 2^62
  if (2 * d > mod) d -= mod;
  else if (2 * d <= -mod) d += mod;
  return d;
}
//! a + b with two's-complement wrap-around (no UB) [counts].
constexpr std::int64_t wrapping_count_add(std::int64_t a, std::int64_t b) noexcept {
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(a) + static_cast<std::uint64_t>(b));
}
}  // namespace detail

//! The motor encoder of one axis: counts → unwrapped position, plausibility of every reading.
class AxisEncoder {
 public:
  static constexpr std::int64_t kMaxCount = std::int64_t{1} << 62;  ///< bound of counts, jump limits, modulus
  static constexpr double kMaxCountMagnitude = 4611686018427387904.0;  ///< 2^62 as a double

  //! Axis `axis` of a validated configuration with gear ratio N and current-loop period dt [s]. The jump
  //! limit is encoder_max_jump, or for 0 four times velocity_limit worth of counts per tick plus 2. Throws
  //! ConfigError when that derived limit does not fit 2^62 or the modulus is not above twice the jump limit.
  AxisEncoder(const AxisServoConfig& a, int axis, double ratio, double dt)
      : counts_per_rev_(a.encoder_counts_per_rev),
        modulus_(a.encoder_count_modulus),
        rad_per_count_(detail::kTwoPi / (static_cast<double>(a.encoder_counts_per_rev) * ratio)) {
    const std::string p = "ServoConfig.axes[" + std::to_string(axis) + "].";
    std::int64_t jump = a.encoder_max_jump;
    if (jump == 0) {
      // 4 × velocity_limit worth of counts per tick; validated before the cast (a huge finite
      // velocity_limit would make the double → int64 conversion undefined).
      const double x = std::ceil(4.0 * a.velocity_limit * dt / rad_per_count_) + 2.0;
      if (!(x < kMaxCountMagnitude)) {
        std::ostringstream m;
        m.precision(12);
        m << p << "velocity_limit = " << a.velocity_limit
          << " is invalid: the derived encoder jump limit 4 · velocity_limit · dt · cpr · N / 2π + 2 = " << x
          << " counts must be < 2^62 (lower velocity_limit or set encoder_max_jump)";
        throw ConfigError(m.str());
      }
      jump = static_cast<std::int64_t>(x);
    }
    if (a.encoder_count_modulus != 0 && !((a.encoder_count_modulus - 1) / 2 >= jump)) {
      std::ostringstream m;
      m << p << "encoder_count_modulus = " << a.encoder_count_modulus << " is invalid: must be > 2 x the per-tick jump limit ("
        << 2 * jump << " counts), or wrapped differences are ambiguous";
      throw ConfigError(m.str());
    }
    max_jump_ = jump;
  }

  //! Expects the next reading near q_link [rad] (NaN = unknown: the next reading is taken unchecked). With a
  //! modulus, q_link also selects the turn: the position becomes the count congruent to the reading nearest it.
  void reset(double q_link) noexcept {
    reset_ref_valid_ = std::isfinite(q_link);
    reset_ref_ = reset_ref_valid_ ? link_to_counts(q_link) : 0;
    prev_raw_ = position_ = velocity_sample_position_ = reset_ref_;
    first_ = true;
  }

  //! Takes one reading `raw` [counts]; `ok` = the interface reports the encoder healthy. Returns false for an
  //! encoder fault (not ok, or a step above the jump limit); the position follows the reading anyway.
  bool read(std::int64_t raw, bool ok) noexcept {
    const std::int64_t mod = modulus_;
    const std::int64_t mj = max_jump_;
    const auto diff = [mod](std::int64_t a, std::int64_t b) {
      return mod > 0 ? detail::wrapped_count_diff(a, b, mod) : detail::saturating_count_diff(a, b);
    };
    bool bad = !ok;
    if (first_) {
      // After reset(): check the reading against the expected position (if any); with a modulus that
      // position also selects the turn.
      std::int64_t pos = raw;
      if (mod > 0) {
        pos = raw % mod;
        if (pos < 0) pos += mod;
      }
      if (reset_ref_valid_) {
        const std::int64_t d = diff(raw, reset_ref_);
        if (d > mj || d < -mj) bad = true;
        if (mod > 0) pos = detail::wrapping_count_add(reset_ref_, d);
      }
      position_ = velocity_sample_position_ = pos;
    } else {
      const std::int64_t d = diff(raw, prev_raw_);
      if (d > mj || d < -mj) bad = true;
      position_ = mod > 0 ? detail::wrapping_count_add(position_, d) : raw;
    }
    first_ = false;
    prev_raw_ = raw;
    return !bad;
  }

  //! Counts moved since the last call (or since the first reading after reset), saturated to int64; the
  //! velocity estimate's Δcounts over one outer period.
  std::int64_t take_counts_since_velocity_sample() noexcept {
    const std::int64_t d = detail::saturating_count_diff(position_, velocity_sample_position_);
    velocity_sample_position_ = position_;
    return d;
  }

  std::int64_t position_counts() const noexcept { return position_; }  ///< measured motor position [counts]
  double position() const noexcept { return counts_to_link(position_); }  ///< measured link angle [rad]
  //! Motor shaft angle in [0, 2π) from the measured position [rad] (the Park transform's θ_motor).
  double motor_angle() const noexcept {
    const std::int64_t cpr = counts_per_rev_;
    std::int64_t rem = position_ % cpr;
    if (rem < 0) rem += cpr;
    return detail::kTwoPi * static_cast<double>(rem) / static_cast<double>(cpr);
  }
  std::int64_t jump_limit() const noexcept { return max_jump_; }  ///< per-tick jump limit [counts]
  double rad_per_count() const noexcept { return rad_per_count_; }  ///< link angle of one count [rad]
  //! Encoder counts → link angle [rad].
  double counts_to_link(std::int64_t counts) const noexcept { return static_cast<double>(counts) * rad_per_count_; }
  //! Link angle [rad] → nearest encoder count, saturated to ±2^62 (0 for NaN).
  std::int64_t link_to_counts(double q_link) const noexcept {
    const double x = q_link / rad_per_count_;
    if (!(std::abs(x) < kMaxCountMagnitude)) return x > 0.0 ? kMaxCount : (x < 0.0 ? -kMaxCount : 0);
    return static_cast<std::int64_t>(std::llround(x));
  }

 private:
  std::int64_t counts_per_rev_{4};
  std::int64_t modulus_{0};
  double rad_per_count_{1.0};
  std::int64_t max_jump_{0};
  std::int64_t prev_raw_{0};                  // raw reading of the last tick [counts]
  std::int64_t position_{0};                  // measured motor position (accumulated when wrapping) [counts]
  std::int64_t velocity_sample_position_{0};  // position at the last velocity sample [counts]
  std::int64_t reset_ref_{0};                 // expected first reading after reset() [counts]
  bool reset_ref_valid_{false};               // reset() got a finite q_link
  bool first_{true};                          // the next reading is the first after reset()
};

//! Link rate from the encoder's count difference over one outer-loop period T_outer, optionally low-passed:
//! v_raw = Δcounts · rad_per_count / T_outer;  v += α (v_raw − v),  α = 1 − e^(−2π fc T_outer)  (fc = 0: v = v_raw).
class VelocityEstimator {
 public:
  //! rad_per_count [rad], outer_dt = T_outer [s], cutoff_hz = velocity_filter_cutoff [Hz] (0 = off).
  VelocityEstimator(double rad_per_count, double outer_dt, double cutoff_hz) noexcept
      : rad_per_count_(rad_per_count),
        outer_dt_(outer_dt),
        filtered_(cutoff_hz > 0.0),
        alpha_(cutoff_hz > 0.0 ? 1.0 - std::exp(-detail::kTwoPi * cutoff_hz * outer_dt) : 1.0) {}
  //! One outer-loop sample from the counts moved over T_outer; returns the estimate [rad/s].
  double update(std::int64_t counts_moved) noexcept {
    const double v_raw = static_cast<double>(counts_moved) * rad_per_count_ / outer_dt_;
    if (filtered_) {
      velocity_ += alpha_ * (v_raw - velocity_);
    } else {
      velocity_ = v_raw;
    }
    return velocity_;
  }
  void reset() noexcept { velocity_ = 0.0; }
  double velocity() const noexcept { return velocity_; }  ///< the estimate [rad/s]

 private:
  double rad_per_count_{1.0};
  double outer_dt_{1.0};
  bool filtered_{false};
  double alpha_{1.0};
  double velocity_{0.0};
};

}  // namespace ddscara
