#pragma once
//! Per-axis bank of posture-scheduled filters in the velocity loop (Liu et al. 2024, Section III-B:
//! "a low-pass filter, a Notch filter, and two Bi-Quad filters"), in series, each slot's physical
//! parameters following a PostureSchedule on θ2. update(θ2) recomputes every coefficient (call it
//! every cycle); step() filters one sample through the active slots. The filters are TPT
//! state-variable realizations (see biquad.hpp), chosen by the modulation test in
//! tests/servo/filter_bank_test.cpp.

#include <ddscara/core/biquad.hpp>
#include <ddscara/core/posture_schedule.hpp>

#include <array>
#include <complex>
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
    update(theta2);
  }

  //! Recomputes the coefficients of every active slot from its schedule at θ2 [rad] (real-time).
  void update(double theta2) noexcept {
    theta2_ = theta2;
    for (int i = 0; i < kMaxFilters; ++i) {
      const auto u = static_cast<std::size_t>(i);
      if (config_.slots[u].enabled) filters_[u].set_params(config_.slots[u].schedule.evaluate(theta2));
    }
  }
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
  double posture() const noexcept { return theta2_; }   ///< θ2 last loaded [rad]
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

  FilterBankConfig config_;
  double fs_{1.0};
  std::array<Filter<T>, kMaxFilters> filters_;
  double theta2_{0.0};
};

}  // namespace ddscara
