#pragma once
// The default per-axis bank for tests: paper_default's bank of `axis` (a constant 2 kHz low-pass
// and the tuned, θ2-scheduled Bi-Quad) with slots 1-3 replaced by a notch and two Bi-Quads, all three
// scheduled on knots derived from the tuned Bi-Quad's (frequencies × 1, 0.6, 1.4) — the same bank as
// tests/bench/servo's full_banks().
#include <ddscara/core/presets.hpp>
#include <ddscara/servo/servo.hpp>

#include <array>
#include <span>
#include <utility>

namespace ddscara::test {

inline FilterBankConfig full_filter_bank(const ServoConfig& base, int axis) {
  FilterBankConfig b = base.axes[static_cast<std::size_t>(axis)].filters;
  const auto src = b.slots[1].schedule.knots();
  const std::array<std::pair<FilterType, double>, 3> shapes{
      {{FilterType::Notch, 1.0}, {FilterType::Biquad, 0.6}, {FilterType::Biquad, 1.4}}};
  for (std::size_t s = 0; s < shapes.size(); ++s) {
    std::array<ScheduleKnot, kMaxScheduleKnots> knots{};
    for (std::size_t k = 0; k < src.size(); ++k) {
      BiquadParams p = src[k].params;
      p.wz *= shapes[s].second;
      p.wp = shapes[s].first == FilterType::Notch ? p.wz : p.wp * shapes[s].second;
      if (shapes[s].first == FilterType::Notch) p.xz = 0.0;
      knots[k] = ScheduleKnot{src[k].theta2, p};
    }
    b.slots[s + 1].enabled = true;
    b.slots[s + 1].type = shapes[s].first;
    b.slots[s + 1].schedule = PostureSchedule::pchip(std::span<const ScheduleKnot>(knots.data(), src.size()));
  }
  return b;
}

//! ServoConfig::paper_default(model) with both banks replaced by full_filter_bank().
inline ServoConfig full_bank_servo_config(const ScaraModel& model) {
  ServoConfig c = ServoConfig::paper_default(model);
  for (int i = 0; i < kNumJoints; ++i) c.axes[static_cast<std::size_t>(i)].filters = full_filter_bank(c, i);
  c.validate<true>();
  return c;
}

}  // namespace ddscara::test
