#pragma once
//! Real-time step()/update(); not real-time: allocates (FilterBankConfig::validate builds std::string messages).
//! Per-axis bank of posture-scheduled filters in the velocity loop (Liu et al. 2024, Section III-B:
//! "a low-pass filter, a Notch filter, and two Bi-Quad filters"), in series, each slot's physical
//! parameters following a PostureSchedule on θ2. update(θ2) recomputes every coefficient;
//! update_incremental(θ2, threshold) is its bounded-cost form for the real-time loop (constant slots
//! loaded once, at most one scheduled slot reloaded per call; docs/servo.md section 4); step() filters
//! one sample through the active slots. The filters are TPT state-variable realizations (see
//! biquad.hpp), chosen by the modulation test in tests/servo/filter_bank_test.cpp.

#include <ddscara/core/biquad.hpp>
#include <ddscara/core/posture_schedule.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <limits>
#include <string>
#include <utility>

#ifndef DDSCARA_MAX_FILTERS
#define DDSCARA_MAX_FILTERS 6
#endif

namespace ddscara {

//! Compile-time maximum number of filters per axis (override with -DDDSCARA_MAX_FILTERS=n).
constexpr int kMaxFilters = DDSCARA_MAX_FILTERS;

//! One slot of the bank.
struct FilterSlotConfig {
  bool enabled{false};
  FilterType type{FilterType::Biquad};
  PostureSchedule schedule{};  ///< parameters over θ2
};

//! Configuration of a bank: up to kMaxFilters slots, applied in index order when enabled.
struct FilterBankConfig {
  std::array<FilterSlotConfig, kMaxFilters> slots{};

  //! Number of enabled slots.
  int active_count() const noexcept {
    int n = 0;
    for (const auto& s : slots) n += s.enabled ? 1 : 0;
    return n;
  }
  //! Checks every enabled slot's schedule at sample rate fs [Hz] (field e.g. "axes[0].filters").
  template <bool Throw>
  bool validate(double fs, const std::string& field, std::string* why = nullptr) const {
    for (int i = 0; i < kMaxFilters; ++i) {
      const FilterSlotConfig& s = slots[static_cast<std::size_t>(i)];
      if (!s.enabled) continue;
      if (!s.schedule.validate<Throw>(s.type, fs, field + ".slots[" + std::to_string(i) + "]", why)) return false;
    }
    return true;
  }
  //! Product of the analog prototypes of the enabled slots at posture θ2, at ω [rad/s].
  std::complex<double> analog_response(double omega, double theta2) const noexcept {
    std::complex<double> h(1.0, 0.0);
    for (const auto& s : slots)
      if (s.enabled) h *= ddscara::analog_response(s.type, s.schedule.evaluate(theta2), omega);
    return h;
  }
  //! Product of the discrete responses of the enabled slots at posture θ2, sample rate fs [Hz].
  std::complex<double> response(double omega, double theta2, double fs) const noexcept {
    std::complex<double> h(1.0, 0.0);
    for (const auto& s : slots)
      if (s.enabled) {
        const BiquadParams p = detail::sanitize(s.type, s.schedule.evaluate(theta2), s.schedule.evaluate(theta2), fs);
        h *= digital_response(discretize(s.type, p, fs), omega, fs);
      }
    return h;
  }
};

//! The real-time bank. Filter = Biquad<T> (TPT SVF) by default; BiquadDf2t / BiquadDf1 can be
//! plugged in for comparison.
template <typename T = double, template <typename> class Filter = Biquad>
class FilterBank {
 public:
  //! Validates the configuration at sample rate fs [Hz] (throws ConfigError) and loads θ2 = theta2.
  FilterBank(const FilterBankConfig& config, double fs, double theta2 = 0.0)
      : config_(config), fs_(fs), filters_(make_filters(config, fs)) {
    config_.validate<true>(fs, "FilterBank");
    for (int i = 0; i < kMaxFilters; ++i) {
      const FilterSlotConfig& s = config_.slots[static_cast<std::size_t>(i)];
      if (!s.enabled || s.schedule.mode() == ScheduleMode::Constant) continue;
      const auto n = static_cast<std::size_t>(n_scheduled_++);
      scheduled_[n] = i;
      range_lo_[n] = s.schedule.theta_min();
      range_hi_[n] = s.schedule.theta_max();
    }
    update(theta2);
  }

  //! Recomputes the coefficients of every active slot from its schedule at θ2 [rad] (real-time).
  void update(double theta2) noexcept {
    theta2_ = theta2;
    for (int i = 0; i < kMaxFilters; ++i) {
      const auto u = static_cast<std::size_t>(i);
      if (config_.slots[u].enabled) filters_[u].set_params(config_.slots[u].schedule.evaluate(theta2));
    }
    for (int n = 0; n < n_scheduled_; ++n) {  // where evaluate() took the parameters (a non-finite θ2: the first knot)
      const auto u = static_cast<std::size_t>(n);
      loaded_[u] = std::isfinite(theta2) ? clamped(n, theta2) : range_lo_[u];
    }
  }
  //! Bounded-cost posture update (real-time): constant slots keep what the constructor / update()
  //! loaded (their coefficients do not depend on θ2); of the scheduled slots, the one whose loaded
  //! posture is farthest from θ2 [rad] (both clamped to its schedule's range) is reloaded if that
  //! distance exceeds threshold [rad]. At most one slot is reloaded per call, so no call does the work
  //! others skip; with n scheduled slots and θ2 moving at most δ per call, every slot stays within
  //! n·δ + threshold of θ2 (the stalest-first rule is a round robin while θ2 moves). Every loaded
  //! parameter set is the schedule's value at some posture, sanitized like update()'s, so every section
  //! is always one the schedule itself produces. Returns the slot index reloaded, or -1.
  int update_incremental(double theta2, double threshold) noexcept {
    theta2_ = theta2;
    int pick = -1;
    double worst = threshold;
    for (int n = 0; n < n_scheduled_; ++n) {
      const double d = std::abs(clamped(n, theta2) - loaded_[static_cast<std::size_t>(n)]);
      if (d > worst) {
        worst = d;
        pick = n;
      }
    }
    if (pick < 0) return -1;
    const auto n = static_cast<std::size_t>(pick);
    const auto u = static_cast<std::size_t>(scheduled_[n]);
    loaded_[n] = clamped(pick, theta2);
    filters_[u].set_params(config_.slots[u].schedule.evaluate(loaded_[n]));
    return scheduled_[n];
  }
  //! Largest distance [rad] between θ2 and the posture a scheduled slot was loaded at (both clamped to
  //! the slot's range; 0 without scheduled slots or for a non-finite θ2): what update_incremental
  //! compares with its threshold.
  double staleness(double theta2) const noexcept {
    double worst = 0.0;
    for (int n = 0; n < n_scheduled_; ++n) {
      const double d = std::abs(clamped(n, theta2) - loaded_[static_cast<std::size_t>(n)]);
      if (d > worst) worst = d;
    }
    return worst;
  }
  //! Posture [rad] the coefficients of slot i were last computed at (clamped to its schedule's range;
  //! θ2 of the last call for a constant or disabled slot).
  double slot_posture(int i) const noexcept {
    for (int n = 0; n < n_scheduled_; ++n)
      if (scheduled_[static_cast<std::size_t>(n)] == i) return loaded_[static_cast<std::size_t>(n)];
    return theta2_;
  }
  //! Number of enabled slots whose schedule depends on θ2.
  int scheduled_count() const noexcept { return n_scheduled_; }
  //! Filters one sample through the active slots in order (real-time).
  T step(T x) noexcept {
    for (int i = 0; i < kMaxFilters; ++i) {
      const auto u = static_cast<std::size_t>(i);
      if (config_.slots[u].enabled) x = filters_[u].step(x);
    }
    return x;
  }
  //! Steady state for a constant input x (every slot has unit DC gain).
  void reset(T x = T(0)) noexcept {
    for (auto& f : filters_) f.reset(x);
  }
  //! Discrete response of the bank with the coefficients currently loaded, ω [rad/s].
  std::complex<double> response(double omega) const noexcept {
    std::complex<double> h(1.0, 0.0);
    for (int i = 0; i < kMaxFilters; ++i) {
      const auto u = static_cast<std::size_t>(i);
      if (config_.slots[u].enabled) h *= filters_[u].response(omega);
    }
    return h;
  }
  //! Discrete response of the bank at posture θ2 [rad] (from the schedules; state untouched).
  std::complex<double> response(double omega, double theta2) const noexcept {
    return config_.response(omega, theta2, fs_);
  }
  const FilterBankConfig& config() const noexcept { return config_; }
  double sample_rate() const noexcept { return fs_; }  ///< [Hz]
  double posture() const noexcept { return theta2_; }   ///< θ2 of the last update call [rad]
  const Filter<T>& filter(int i) const noexcept { return filters_[static_cast<std::size_t>(i)]; }

 private:
  static std::array<Filter<T>, kMaxFilters> make_filters(const FilterBankConfig& c, double fs) {
    c.validate<true>(fs, "FilterBank");
    return make_filters_impl(c, fs, std::make_index_sequence<kMaxFilters>{});
  }
  template <std::size_t... I>
  static std::array<Filter<T>, kMaxFilters> make_filters_impl(const FilterBankConfig& c, double fs,
                                                              std::index_sequence<I...>) {
    // Disabled slots hold a harmless placeholder filter.
    const auto one = [&](std::size_t i) {
      const FilterSlotConfig& s = c.slots[i];
      if (s.enabled) return Filter<T>(s.type, s.schedule.evaluate(s.schedule.theta_min()), fs);
      return Filter<T>(FilterType::LowPass, BiquadParams{1.0, 0.0, 0.1 * fs, 0.7}, fs);
    };
    return {one(I)...};
  }

  //! θ2 clamped to the range of the n-th scheduled slot [rad]; a non-finite θ2 gives NaN, so that
  //! update_incremental() keeps the coefficients loaded.
  double clamped(int n, double theta2) const noexcept {
    const auto u = static_cast<std::size_t>(n);
    return std::isfinite(theta2) ? std::clamp(theta2, range_lo_[u], range_hi_[u])
                                 : std::numeric_limits<double>::quiet_NaN();
  }

  FilterBankConfig config_;
  double fs_{1.0};
  std::array<Filter<T>, kMaxFilters> filters_;
  double theta2_{0.0};
  // Enabled slots with a θ2-dependent schedule: their index, schedule range and loaded posture.
  std::array<int, kMaxFilters> scheduled_{};
  std::array<double, kMaxFilters> range_lo_{}, range_hi_{}, loaded_{};
  int n_scheduled_{0};
};

}  // namespace ddscara
