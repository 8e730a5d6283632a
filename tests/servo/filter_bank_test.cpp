// Filter bank: response = product of its filters; and the structure choice BY MEASUREMENT: θ2 is
// swept across its whole range in 50 ms while a steady signal is filtered, and the output is
// compared with the frozen-coefficient (steady-state) output at the instantaneous posture, for the
// TPT state-variable filter (used), direct form I and transposed direct form II.
#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/servo.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdio>
#include <string>

namespace ddscara {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kFs = 20000.0;

FilterBankConfig paper_bank(int axis) {
  const ScaraModel m(paper_ddscara());
  return ServoConfig::paper_default(m).axes[static_cast<std::size_t>(axis)].filters;
}

TEST(FilterBank, ResponseIsProductOfSlotsAndFollowsSchedule) {
  for (int axis = 0; axis < 2; ++axis) {
    const FilterBankConfig cfg = paper_bank(axis);
    ASSERT_GE(cfg.active_count(), 2) << axis;  // the low-pass and at least one scheduled Bi-Quad
    FilterBank<double> bank(cfg, kFs, 0.82);
    for (double th : {-2.0, 0.0, 0.82, 2.3}) {
      bank.update(th);
      for (double f : {3.0, 20.0, 74.0, 150.0, 272.0, 900.0}) {
        const double w = 2 * kPi * f;
        std::complex<double> prod(1.0, 0.0);
        for (int i = 0; i < kMaxFilters; ++i) {
          const FilterSlotConfig& s = cfg.slots[static_cast<std::size_t>(i)];
          if (!s.enabled) continue;
          const Biquad<double> single(s.type, s.schedule.evaluate(th), kFs);
          prod *= single.response(w);
        }
        EXPECT_NEAR(std::abs(bank.response(w) - prod), 0.0, 1e-12);
        EXPECT_NEAR(std::abs(bank.response(w, th) - prod), 0.0, 1e-12);
      }
    }
  }
  // The elbow's Bi-Quad (tuned on the compliant plant, paper_filter_schedule.hpp) sits at the
  // seed's 272 Hz at θ2 = 47° (Fig. 13), attenuates there, and lowers the gain above it: eq. (24)
  // with ωp < ωz has the high-frequency gain (ωp / ωz)².
  const FilterBankConfig elbow = paper_bank(1);
  const double th47 = 47.0 * kPi / 180.0;
  const BiquadParams p = elbow.slots[1].schedule.evaluate(th47);
  EXPECT_NEAR(p.wz / (2 * kPi), 272.0, 0.03 * 272.0);
  EXPECT_LT(p.wp, p.wz);
  const Biquad<double> bq(FilterType::Biquad, p, kFs);
  EXPECT_LT(std::abs(bq.response(p.wz)), 0.1);  // below -20 dB at the resonance
  const double hf = (p.wp / p.wz) * (p.wp / p.wz);
  EXPECT_NEAR(std::abs(bq.response(2 * kPi * 3000.0)) / hf, 1.0, 0.1);
  // It follows the posture (the elbow mode moves with θ2).
  EXPECT_GT(std::abs(elbow.slots[1].schedule.evaluate(0.0).wz - p.wz), 0.01 * p.wz);
}

struct SweepResult {
  double max_dev{0.0};     // max |y − y_frozen| over the sweep and 50 ms after [units of input]
  double end_dev{0.0};     // max |y − y_frozen| in the last 10 ms of the 50 ms after the sweep
};

// Steady input x(t) = dc + Σ a_k sin(w_k t). Before the sweep the bank settles for 3 s at θ_start;
// θ2 then moves linearly to θ_end in 50 ms and stays there for 50 ms. The frozen-coefficient output
// is Re/Im of H(jw; θ2(t)) applied to each component (DC gain 1).
template <template <typename> class F, typename T = double>
SweepResult sweep(const FilterBankConfig& cfg, double th0, double th1, double dc,
                  const std::vector<std::pair<double, double>>& sines) {
  FilterBank<T, F> bank(cfg, kFs, th0);
  const auto input = [&](double t) {
    double x = dc;
    for (const auto& [a, f] : sines) x += a * std::sin(2 * kPi * f * t);
    return x;
  };
  const auto frozen = [&](double t, double th) {
    double y = dc;
    for (const auto& [a, f] : sines) {
      const double w = 2 * kPi * f;
      const std::complex<double> h = bank.response(w, th);
      y += a * std::abs(h) * std::sin(w * t + std::arg(h));
    }
    return y;
  };
  bank.reset(static_cast<T>(dc));
  const int settle = static_cast<int>(3.0 * kFs), nsweep = static_cast<int>(0.05 * kFs);
  int n = 0;
  for (; n < settle; ++n) bank.step(static_cast<T>(input(n / kFs)));
  SweepResult r;
  for (int j = 0; j < 2 * nsweep; ++j, ++n) {
    const double th = j < nsweep ? th0 + (th1 - th0) * j / nsweep : th1;
    bank.update(th);
    const double t = n / kFs;
    const double d = std::abs(static_cast<double>(bank.step(static_cast<T>(input(t)))) - frozen(t, th));
    r.max_dev = std::max(r.max_dev, d);
    if (j >= 2 * nsweep - static_cast<int>(0.01 * kFs)) r.end_dev = std::max(r.end_dev, d);
  }
  return r;
}

TEST(FilterBank, StructureChosenBySweepMeasurement) {
  const ScaraModel m(paper_ddscara());
  const double lo = m.params().joints[1].position_min, hi = m.params().joints[1].position_max;
  struct Signal {
    const char* name;
    double dc;
    std::vector<std::pair<double, double>> sines;  // (amplitude, Hz)
    double bound;
  };
  // bound = stated limit on max |y - y_frozen| for the structure used, as a fraction of the input peak.
  const Signal signals[] = {
      {"DC 1", 1.0, {}, 1e-9},
      {"DC 1 + 0.3 sin 5 Hz", 1.0, {{0.3, 5.0}}, 0.03},
      {"DC 0.5 + 0.5 sin 150 Hz", 0.5, {{0.5, 150.0}}, 0.10},
  };
  std::printf("theta2 sweep %.0f..%.0f deg in 50 ms, paper_default banks at 20 kHz: max |y - y_frozen|\n",
              lo * 180 / kPi, hi * 180 / kPi);
  std::printf("%-30s %10s %10s %10s | float: %10s %10s %10s\n", "signal", "TPT-SVF", "DF-I", "DF-II-T", "TPT-SVF",
              "DF-I", "DF-II-T");
  for (int axis = 0; axis < 2; ++axis) {
    const FilterBankConfig cfg = paper_bank(axis);
    for (const Signal& s : signals) {
      const SweepResult svf = sweep<Biquad>(cfg, lo, hi, s.dc, s.sines);
      const SweepResult df1 = sweep<BiquadDf1>(cfg, lo, hi, s.dc, s.sines);
      const SweepResult df2 = sweep<BiquadDf2t>(cfg, lo, hi, s.dc, s.sines);
      const SweepResult svf_f = sweep<Biquad, float>(cfg, lo, hi, s.dc, s.sines);
      const SweepResult df1_f = sweep<BiquadDf1, float>(cfg, lo, hi, s.dc, s.sines);
      const SweepResult df2_f = sweep<BiquadDf2t, float>(cfg, lo, hi, s.dc, s.sines);
      std::printf("axis %d %-23s %10.3e %10.3e %10.3e | float: %10.3e %10.3e %10.3e\n", axis, s.name, svf.max_dev,
                  df1.max_dev, df2.max_dev, svf_f.max_dev, df1_f.max_dev, df2_f.max_dev);
      const std::string key = "axis" + std::to_string(axis) + " " + s.name;
      RecordProperty(key + " svf_max_dev", std::to_string(svf.max_dev));
      RecordProperty(key + " df1_max_dev", std::to_string(df1.max_dev));
      RecordProperty(key + " df2t_max_dev", std::to_string(df2.max_dev));
      RecordProperty(key + " float_svf_max_dev", std::to_string(svf_f.max_dev));
      RecordProperty(key + " float_df1_max_dev", std::to_string(df1_f.max_dev));
      // Stated bound for the structure used over the whole sweep, and back within 0.5 % of the
      // peak 40 ms after the sweep ends.
      const double peak = std::abs(s.dc) + (s.sines.empty() ? 0.0 : s.sines[0].first);
      EXPECT_LT(svf.max_dev, s.bound * peak) << key;
      EXPECT_LT(svf.end_dev, 0.005 * peak) << key;
      // The measured comparison that justifies the choice.
      EXPECT_LT(svf.max_dev, df2.max_dev) << key;
      EXPECT_LT(svf_f.max_dev, df2_f.max_dev) << key;
    }
  }
}

TEST(FilterBank, SingleNotchFastSweepComparison) {
  // The harshest case: one deep notch swept 60 -> 300 Hz in 50 ms on a DC + 10 Hz signal.
  FilterBankConfig cfg;
  cfg.slots[0].enabled = true;
  cfg.slots[0].type = FilterType::Notch;
  const std::array<ScheduleKnot, 2> k{{{0.0, {2 * kPi * 60.0, 0.0, 0.0, 0.2}}, {1.0, {2 * kPi * 300.0, 0.0, 0.0, 0.2}}}};
  cfg.slots[0].schedule = PostureSchedule::pchip(k);
  const SweepResult svf = sweep<Biquad>(cfg, 0.0, 1.0, 1.0, {{0.2, 10.0}});
  const SweepResult df1 = sweep<BiquadDf1>(cfg, 0.0, 1.0, 1.0, {{0.2, 10.0}});
  const SweepResult df2 = sweep<BiquadDf2t>(cfg, 0.0, 1.0, 1.0, {{0.2, 10.0}});
  std::printf("single notch 60->300 Hz in 50 ms, DC 1 + 0.2 sin 10 Hz: SVF %.3e  DF-I %.3e  DF-II-T %.3e\n",
              svf.max_dev, df1.max_dev, df2.max_dev);
  RecordProperty("notch_sweep svf", std::to_string(svf.max_dev));
  RecordProperty("notch_sweep df1", std::to_string(df1.max_dev));
  RecordProperty("notch_sweep df2t", std::to_string(df2.max_dev));
  EXPECT_LT(svf.max_dev, 0.02 * 1.2);
  EXPECT_LT(svf.max_dev, df2.max_dev);
}

}  // namespace
}  // namespace ddscara
