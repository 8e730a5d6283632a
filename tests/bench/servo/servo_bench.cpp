// Real-time cost of the servo core per 20 kHz tick: the two-axis Servo::step() with DFF and full
// filter banks (4 filters per axis; the default bounded posture update, FilterUpdate::Incremental, and
// the per-tick reference EveryTick side by side), the filter bank alone, and the DFF
// alone. Every tick is timed individually with std::chrono::steady_clock; the counters give the
// median, p99 and max ns per tick and their share of the 50 µs budget. The clock's own overhead is
// measured by BM_ClockOverhead (same loop, nothing timed) and is included in the other figures.
// Inputs are replayed from a recorded closed-loop run (rigid arm) so the servo sees realistic,
// changing data. The maximum on a shared, non-real-time Linux host is set by preemption (a
// scheduler time slice, milliseconds), not by the code; p99 / p99.9 are the meaningful tails there.
#include <support/full_filter_bank.hpp>

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/elastic_feedforward.hpp>
#include <ddscara/core/feedforward.hpp>
#include <ddscara/core/filter_bank.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/servo/servo.hpp>

#include <benchmark/benchmark.h>

#include <algorithm>
#include <array>
#include <span>
#include <utility>
#include <chrono>
#include <cmath>
#include <string>
#include <vector>

namespace {

using namespace ddscara;  // NOLINT: benchmark TU
constexpr double kBudgetNs = 50000.0;  // 1 / 20 kHz
constexpr int kTicks = 20000;          // 1 s of recorded inputs

// A closed-loop run on a rigid arm with R-L motors, recorded as servo inputs.
std::vector<ServoInput> record_inputs() {
  const ScaraModel m(paper_ddscara());
  const ServoConfig c = ServoConfig::paper_default(m);
  Servo servo(m, c);
  const ScurveTrajectory tr(JointVec<>(0.0, 0.5), JointVec<>(1.2, 1.6), 0.8);
  JointVec<> q = tr.sample(0.0).q, v = JointVec<>::Zero(), i = JointVec<>::Zero();
  servo.reset(q);
  std::vector<ServoInput> rec(kTicks);
  const double T = servo.dt();
  for (int k = 0; k < kTicks; ++k) {
    ServoInput& in = rec[static_cast<std::size_t>(k)];
    in.setpoint = tr.sample(k * T);
    for (int a = 0; a < kNumJoints; ++a) in.encoder_counts[static_cast<std::size_t>(a)] = servo.link_to_counts(a, q(a));
    in.current_q = i;
    const ServoOutput out = servo.step(in);
    for (int a = 0; a < kNumJoints; ++a) {
      const JointParams& jp = m.params().joints[static_cast<std::size_t>(a)];
      const double e = std::exp(-jp.resistance * T / jp.inductance);
      i(a) = e * i(a) + (1 - e) * (out.voltage_q(a) - jp.torque_constant * v(a)) / jp.resistance;
    }
    v += forward_dynamics<double>(m, q, v, m.torque_constant().cwiseProduct(i)) * T;
    q += v * T;
  }
  return rec;
}

// paper_default with every axis's bank filled to the default: one low-pass, one notch and
// two Bi-Quads, all posture-scheduled (tests/support/full_filter_bank.hpp; the preset itself uses fewer slots).
ServoConfig full_banks(const ScaraModel& m) { return test::full_bank_servo_config(m); }

const std::vector<ServoInput>& inputs() {
  static const std::vector<ServoInput> rec = record_inputs();
  return rec;
}

// Runs `tick(k)` once per benchmark iteration, timing each call; sets the counters.
template <typename F>
void timed_ticks(benchmark::State& state, F&& tick) {
  std::vector<double> ns;
  ns.reserve(1 << 22);
  std::size_t k = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    tick(k);
    const auto t1 = std::chrono::steady_clock::now();
    if (ns.size() < ns.capacity()) ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count());
    k = k + 1 == kTicks ? 0 : k + 1;
  }
  if (ns.empty()) return;
  std::sort(ns.begin(), ns.end());
  const auto at = [&](double q) { return ns[std::min(ns.size() - 1, static_cast<std::size_t>(q * ns.size()))]; };
  state.counters["median_ns"] = at(0.5);
  state.counters["p99_ns"] = at(0.99);
  state.counters["p999_ns"] = at(0.999);
  state.counters["max_ns"] = ns.back();
  state.counters["median_budget_pct"] = 100.0 * at(0.5) / kBudgetNs;
  state.counters["p99_budget_pct"] = 100.0 * at(0.99) / kBudgetNs;
  state.counters["max_budget_pct"] = 100.0 * ns.back() / kBudgetNs;
  state.counters["ticks"] = static_cast<double>(ns.size());
  // Ticks that missed the 50 µs deadline (preempted on this host), as a count.
  state.counters["over_budget_ticks"] =
      static_cast<double>(ns.end() - std::upper_bound(ns.begin(), ns.end(), kBudgetNs));
}

void BM_ClockOverhead(benchmark::State& state) {
  timed_ticks(state, [](std::size_t k) { benchmark::DoNotOptimize(k); });
}
BENCHMARK(BM_ClockOverhead);

void BM_ServoStep_DffFullBanks(benchmark::State& state) {
  const ScaraModel m(paper_ddscara());
  ServoConfig c = full_banks(m);
  c.axes[0].following_error_limit = c.axes[1].following_error_limit = 10.0;  // replay must not trip
  Servo servo(m, c);
  const auto& rec = inputs();
  servo.reset(rec[0].setpoint.q);
  std::uint32_t faults = 0;
  timed_ticks(state, [&](std::size_t k) {
    if (k == 0) servo.reset(rec[0].setpoint.q);
    const ServoOutput out = servo.step(rec[k]);
    faults |= out.faults;
    benchmark::DoNotOptimize(out);
  });
  state.counters["faults"] = faults;
}
BENCHMARK(BM_ServoStep_DffFullBanks);

// The default (FilterUpdate::Incremental) and the per-tick reference (EveryTick) on the same inputs,
// ticks alternating between the two servos, each tick timed: both distributions and the ratio of the
// medians come from the same run.
void BM_ServoStep_DffFullBanks_IncrementalVsEveryTick(benchmark::State& state) {
  const ScaraModel m(paper_ddscara());
  ServoConfig c = full_banks(m);
  c.axes[0].following_error_limit = c.axes[1].following_error_limit = 10.0;
  ServoConfig c_ref = c;
  c.filter_update = FilterUpdate::Incremental;
  c_ref.filter_update = FilterUpdate::EveryTick;
  Servo servo(m, c), ref(m, c_ref);
  const auto& rec = inputs();
  std::vector<double> ns, ns_ref;
  ns.reserve(1 << 21);
  ns_ref.reserve(1 << 21);
  std::size_t k = 0;
  std::uint32_t faults = 0;
  using Clock = std::chrono::steady_clock;
  for (auto _ : state) {
    if (k == 0) {
      servo.reset(rec[0].setpoint.q);
      ref.reset(rec[0].setpoint.q);
    }
    const auto t0 = Clock::now();
    const ServoOutput out = servo.step(rec[k]);
    benchmark::DoNotOptimize(out);
    const auto t1 = Clock::now();
    const ServoOutput out_ref = ref.step(rec[k]);
    benchmark::DoNotOptimize(out_ref);
    const auto t2 = Clock::now();
    faults |= out.faults | out_ref.faults;
    if (ns.size() < ns.capacity()) {
      ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count());
      ns_ref.push_back(std::chrono::duration<double, std::nano>(t2 - t1).count());
    }
    k = k + 1 == kTicks ? 0 : k + 1;
  }
  if (ns.empty()) return;
  const auto stats = [&](std::vector<double>& x, const std::string& side) {
    std::sort(x.begin(), x.end());
    const auto at = [&](double q) { return x[std::min(x.size() - 1, static_cast<std::size_t>(q * x.size()))]; };
    state.counters[side + "median_ns"] = at(0.5);
    state.counters[side + "p99_ns"] = at(0.99);
    state.counters[side + "p999_ns"] = at(0.999);
    state.counters[side + "max_ns"] = x.back();
    return at(0.5);
  };
  const double med = stats(ns, ""), med_ref = stats(ns_ref, "every_tick_");
  state.counters["speedup"] = med_ref / med;
  state.counters["ticks"] = static_cast<double>(ns.size());
  state.counters["faults"] = faults;
}
BENCHMARK(BM_ServoStep_DffFullBanks_IncrementalVsEveryTick);

void BM_ServoStep_NoDffNoFilters(benchmark::State& state) {
  const ScaraModel m(paper_ddscara());
  ServoConfig c = ServoConfig::paper_default(m);
  c.dff_enabled = false;
  c.filters_enabled = false;
  c.axes[0].following_error_limit = c.axes[1].following_error_limit = 10.0;
  Servo servo(m, c);
  const auto& rec = inputs();
  timed_ticks(state, [&](std::size_t k) {
    if (k == 0) servo.reset(rec[0].setpoint.q);
    benchmark::DoNotOptimize(servo.step(rec[k]));
  });
}
BENCHMARK(BM_ServoStep_NoDffNoFilters);

// paper_default (Elastic DFF, its filter banks) without and with the observer-based state feedback
// (state_feedback.hpp, issue 13 item 4) on the same inputs, and the block alone (interpolation at θ2,
// correction, observer update: what it adds per tick with outer_loop_divider 1); with the online payload
// estimate (payload_estimator.hpp, issue 13 item 1), Elastic and Rigid.
void servo_step_paper(benchmark::State& state, bool state_feedback, bool payload_estimation = false,
                      DffModel dff_model = DffModel::Elastic) {
  const ScaraModel m(paper_ddscara());
  ServoConfig c = ServoConfig::paper_default(m);
  c.state_feedback_enabled = state_feedback;
  c.payload_estimation = payload_estimation;
  c.dff_model = dff_model;
  c.axes[0].following_error_limit = c.axes[1].following_error_limit = 10.0;  // replay must not trip
  Servo servo(m, c);
  const auto& rec = inputs();
  std::uint32_t faults = 0;
  timed_ticks(state, [&](std::size_t k) {
    if (k == 0) servo.reset(rec[0].setpoint.q);
    const ServoOutput out = servo.step(rec[k]);
    faults |= out.faults;
    benchmark::DoNotOptimize(out);
  });
  state.counters["faults"] = faults;
}
void BM_ServoStep_PaperDefault(benchmark::State& state) { servo_step_paper(state, false); }
BENCHMARK(BM_ServoStep_PaperDefault);
void BM_ServoStep_PaperDefaultStateFeedback(benchmark::State& state) { servo_step_paper(state, true); }
BENCHMARK(BM_ServoStep_PaperDefaultStateFeedback);
void BM_ServoStep_PaperDefaultPayloadEstimation(benchmark::State& state) { servo_step_paper(state, false, true); }
BENCHMARK(BM_ServoStep_PaperDefaultPayloadEstimation);
void BM_ServoStep_PaperDefaultRigid(benchmark::State& state) {
  servo_step_paper(state, false, false, DffModel::Rigid);
}
BENCHMARK(BM_ServoStep_PaperDefaultRigid);
void BM_ServoStep_PaperDefaultRigidPayloadEstimation(benchmark::State& state) {
  servo_step_paper(state, false, true, DffModel::Rigid);
}
BENCHMARK(BM_ServoStep_PaperDefaultRigidPayloadEstimation);

void BM_StateFeedbackBlock(benchmark::State& state) {
  StateFeedback sf(&paper_state_feedback_table());
  const auto& rec = inputs();
  sf.reset(rec[0].setpoint.q);
  timed_ticks(state, [&](std::size_t k) {
    const ServoInput& in = rec[k];
    sf.set_posture(in.setpoint.q(1));
    benchmark::DoNotOptimize(sf.correction());
    sf.update(in.setpoint.q, in.current_q, in.setpoint.q, in.current_q);
  });
}
BENCHMARK(BM_StateFeedbackBlock);

template <typename T>
void BM_FilterBankTwoAxes(benchmark::State& state) {
  const ScaraModel m(paper_ddscara());
  const ServoConfig c = full_banks(m);
  FilterBank<T> b0(c.axes[0].filters, c.current_loop_rate), b1(c.axes[1].filters, c.current_loop_rate);
  const auto& rec = inputs();
  timed_ticks(state, [&](std::size_t k) {
    const double th = rec[k].setpoint.q(1);
    b0.update(th);
    b1.update(th);
    benchmark::DoNotOptimize(b0.step(static_cast<T>(rec[k].current_q(0))));
    benchmark::DoNotOptimize(b1.step(static_cast<T>(rec[k].current_q(1))));
  });
}
BENCHMARK(BM_FilterBankTwoAxes<double>);
BENCHMARK(BM_FilterBankTwoAxes<float>);

// The same with the bounded-cost update the servo uses by default (FilterUpdate::Incremental).
void BM_FilterBankTwoAxesIncremental(benchmark::State& state) {
  const ScaraModel m(paper_ddscara());
  const ServoConfig c = full_banks(m);
  FilterBank<double> b0(c.axes[0].filters, c.current_loop_rate), b1(c.axes[1].filters, c.current_loop_rate);
  const auto& rec = inputs();
  timed_ticks(state, [&](std::size_t k) {
    const double th = rec[k].setpoint.q(1);
    b0.update_incremental(th, c.filter_update_threshold);
    b1.update_incremental(th, c.filter_update_threshold);
    benchmark::DoNotOptimize(b0.step(rec[k].current_q(0)));
    benchmark::DoNotOptimize(b1.step(rec[k].current_q(1)));
  });
}
BENCHMARK(BM_FilterBankTwoAxesIncremental);

void BM_Dff(benchmark::State& state) {
  const ScaraModel m(paper_ddscara());
  const auto& rec = inputs();
  timed_ticks(state, [&](std::size_t k) {
    const TrajectorySample& s = rec[k].setpoint;
    benchmark::DoNotOptimize(feedforward_current<double>(m, s.q, s.v, s.a, 0.01));
  });
}
BENCHMARK(BM_Dff);

// The compliance-aware feedforward (elastic_feedforward.hpp) on the same setpoints, beside BM_Dff (eq. 25):
// the stateless inversion, and the servo's stateful form with the base model integrated (paper_default).
void BM_DffElastic(benchmark::State& state) {
  const ScaraModel m(paper_ddscara());
  ElasticFeedforwardConfig c = ElasticFeedforwardConfig::paper_default(m);
  c.base.enabled = false;
  const auto& rec = inputs();
  timed_ticks(state, [&](std::size_t k) {
    const TrajectorySample& s = rec[k].setpoint;
    benchmark::DoNotOptimize(
        elastic_feedforward<double>(m, c, s.q, s.v, s.a, s.jerk, s.snap, BaseMotion<double>{}, 0.01).current);
  });
}
BENCHMARK(BM_DffElastic);

void BM_DffElasticWithBase(benchmark::State& state) {
  const ScaraModel m(paper_ddscara());
  ElasticFeedforward ff(ElasticFeedforwardConfig::paper_default(m), 5e-5);
  ff.reset();
  const auto& rec = inputs();
  timed_ticks(state, [&](std::size_t k) {
    if (k == 0) ff.reset();
    benchmark::DoNotOptimize(ff.step(m, rec[k].setpoint, 0.01).current);
  });
}
BENCHMARK(BM_DffElasticWithBase);

}  // namespace

BENCHMARK_MAIN();
