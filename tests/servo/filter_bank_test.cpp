// Filter bank: response = product of its filters; and the structure choice BY MEASUREMENT: θ2 is
// swept across its whole range in 50 ms while a steady signal is filtered, and the output is
// compared with the frozen-coefficient (steady-state) output at the instantaneous posture, for the
// TPT state-variable filter (used), direct form I and transposed direct form II.
#include <support/full_filter_bank.hpp>

#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/servo/servo.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <random>
#include <span>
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

// ---- bounded-cost posture update (FilterBank::update_incremental, FilterUpdate::Incremental) --------

FilterBankConfig full_bank(int axis) {
  const ScaraModel m(paper_ddscara());
  const FilterBankConfig b = test::full_filter_bank(ServoConfig::paper_default(m), axis);
  b.validate<true>(kFs, "full_bank");
  return b;
}

// Discrete section poles inside the unit circle: |a2| < 1 and |a1| < 1 + a2 (Jury's test).
bool stable(const DigitalBiquad& d) { return std::abs(d.a2) < 1.0 && std::abs(d.a1) < 1.0 + d.a2; }

TEST(FilterBank, IncrementalUpdateStaysWithinToleranceOfPerTickUpdateOnPostureSweep) {
  // The posture sweep of StructureChosenBySweepMeasurement (θ2 across the elbow's whole range in 50 ms,
  // ≈ 60 rad/s, three times the servo's velocity trip) on the full banks: the bank updated every tick
  // (the reference) and the bounded update, fed the same signal. Stated tolerance: max |Δy| < 1e-3 of
  // the input peak (measured 4.0e-4); 40 ms after the sweep the difference has decayed below 1e-5
  // (the coefficients are equal again; what is left is the lightly damped sections' memory).
  const ScaraModel m(paper_ddscara());
  const double lo = m.params().joints[1].position_min, hi = m.params().joints[1].position_max;
  const std::vector<std::pair<double, std::vector<std::pair<double, double>>>> signals{
      {1.0, {}}, {1.0, {{0.3, 5.0}}}, {0.5, {{0.5, 150.0}}}, {0.2, {{0.3, 75.0}, {0.3, 700.0}}}};
  double worst = 0.0;
  for (int axis = 0; axis < 2; ++axis) {
    const FilterBankConfig cfg = full_bank(axis);
    for (const auto& [dc, sines] : signals) {
      FilterBank<double> ref(cfg, kFs, lo), inc(cfg, kFs, lo);
      ASSERT_EQ(inc.scheduled_count(), 3);
      const auto input = [&](double t) {
        double x = dc;
        for (const auto& [a, f] : sines) x += a * std::sin(2 * kPi * f * t);
        return x;
      };
      double peak = std::abs(dc);
      for (const auto& sn : sines) peak += sn.first;
      int n = 0;
      for (; n < static_cast<int>(1.0 * kFs); ++n) {  // settle at θ_start
        const double x = input(n / kFs);
        ref.step(x);
        inc.step(x);
      }
      const int nsweep = static_cast<int>(0.05 * kFs);
      double dev = 0.0, end_dev = 0.0;
      for (int j = 0; j < 2 * nsweep; ++j, ++n) {
        const double th = j < nsweep ? lo + (hi - lo) * j / nsweep : hi;
        ref.update(th);
        inc.update_incremental(th, 1e-4);
        const double x = input(n / kFs);
        const double d = std::abs(ref.step(x) - inc.step(x));
        dev = std::max(dev, d);
        if (j >= 2 * nsweep - static_cast<int>(0.01 * kFs)) end_dev = std::max(end_dev, d);
      }
      worst = std::max(worst, dev / peak);
      EXPECT_LT(dev, 1e-3 * peak) << "axis " << axis << " dc " << dc;
      EXPECT_LT(end_dev, 1e-5 * peak) << "axis " << axis << " dc " << dc;
    }
  }
  std::printf("[ incremental ] posture sweep, full banks: max |y_incremental - y_every_tick| = %.3g of the input peak\n",
              worst);
  RecordProperty("incremental_vs_every_tick_sweep", std::to_string(worst));
}

TEST(FilterBank, IncrementalUpdateReloadsAtMostOneScheduledSlotPerCall) {
  const FilterBankConfig cfg = full_bank(1);
  const double lo = cfg.slots[1].schedule.theta_min(), hi = cfg.slots[1].schedule.theta_max();
  FilterBank<double> bank(cfg, kFs, lo);
  const BiquadParams lowpass = bank.filter(0).params();
  const auto same = [](const BiquadParams& a, const BiquadParams& b) {
    return a.wz == b.wz && a.xz == b.xz && a.wp == b.wp && a.xp == b.xp;
  };
  const int n = 2000;
  const double delta = (hi - lo) / n;  // θ2 step per call [rad]
  for (int k = 1; k <= n; ++k) {
    const double th = lo + delta * k;
    std::array<BiquadParams, kMaxFilters> before{};
    for (int i = 0; i < kMaxFilters; ++i) before[static_cast<std::size_t>(i)] = bank.filter(i).params();
    const int reloaded = bank.update_incremental(th, 1e-4);
    int changed = 0;
    for (int i = 0; i < kMaxFilters; ++i) changed += same(before[static_cast<std::size_t>(i)], bank.filter(i).params()) ? 0 : 1;
    ASSERT_LE(changed, 1) << "call " << k;
    ASSERT_NE(reloaded, 0) << "the constant low-pass is never reloaded";
    ASSERT_TRUE(same(bank.filter(0).params(), lowpass));
    // Staleness bound: n_scheduled · δ + threshold.
    for (int i = 1; i <= 3; ++i) ASSERT_LE(std::abs(bank.slot_posture(i) - th), 3 * delta + 1e-4 + 1e-12) << k;
  }
  // θ2 at rest (or moving less than the threshold): nothing is reloaded after the slots caught up.
  for (int k = 0; k < 3; ++k) bank.update_incremental(hi, 1e-4);
  for (int k = 0; k < 100; ++k) EXPECT_EQ(bank.update_incremental(hi + 0.5e-4 * ((k % 2) ? 1 : -1), 1e-4), -1);
  // The old update() ignores the bound (every slot, every call); the new one takes the same values at rest.
  FilterBank<double> ref(cfg, kFs, hi);
  for (int i = 0; i < kMaxFilters; ++i) EXPECT_TRUE(same(ref.filter(i).params(), bank.filter(i).params())) << i;
}

TEST(FilterBank, IncrementalScheduleNeverLoadsAnUnstableSection) {
  // Random postures: jumps across and beyond the range, tiny moves, NaN and ±inf, on the full bank plus a
  // polynomial slot whose fit is validated only on its grid. After every call every enabled section's
  // discrete poles are inside the unit circle, and its parameters are the schedule's (sanitized) at the
  // posture it reports.
  FilterBankConfig cfg = full_bank(0);
  std::array<ScheduleKnot, 5> pts{};
  for (int k = 0; k < 5; ++k)
    pts[static_cast<std::size_t>(k)] = {0.3 + 0.5 * k, {2 * kPi * (300.0 + 40.0 * k * k), 0.05, 2 * kPi * 320.0, 0.3}};
  cfg.slots[4].enabled = true;
  cfg.slots[4].type = FilterType::Biquad;
  cfg.slots[4].schedule = PostureSchedule::fit_polynomial(pts, 3);
  FilterBank<double> bank(cfg, kFs, 1.0);
  std::mt19937 gen(7);
  std::uniform_real_distribution<double> u(-8.0, 8.0), small(-3e-4, 3e-4);
  std::uniform_int_distribution<int> kind(0, 9);
  double th = 1.0, y = 0.0;
  for (int k = 0; k < 100000; ++k) {
    const int c = kind(gen);
    double arg = th;
    if (c == 0) arg = th = u(gen);  // jump
    else if (c == 1) arg = std::numeric_limits<double>::quiet_NaN();
    else if (c == 2) arg = (k % 2 ? 1 : -1) * std::numeric_limits<double>::infinity();
    else arg = th = th + small(gen);  // motion near the threshold
    bank.update_incremental(arg, 1e-4);
    y = bank.step(std::sin(0.01 * k));
    for (int i = 0; i < kMaxFilters; ++i) {
      const FilterSlotConfig& s = cfg.slots[static_cast<std::size_t>(i)];
      if (!s.enabled) continue;
      ASSERT_TRUE(stable(bank.filter(i).coefficients())) << "slot " << i << " call " << k;
      const BiquadParams want = detail::sanitize(s.type, s.schedule.evaluate(bank.slot_posture(i)), bank.filter(i).params(), kFs);
      const BiquadParams got = bank.filter(i).params();
      ASSERT_NEAR(got.wz, want.wz, 1e-9 * want.wz) << i;
      ASSERT_NEAR(got.wp, want.wp, 1e-9 * want.wp) << i;
      ASSERT_NEAR(got.xp, want.xp, 1e-12) << i;
      ASSERT_NEAR(got.xz, want.xz, 1e-12) << i;
    }
    ASSERT_TRUE(std::isfinite(y));
  }
}

}  // namespace
}  // namespace ddscara
