// TEMPORARY (deleted before the branch is finished): ns per Servo::step of the split servo against the
// pre-split header (legacy/servo_legacy.hpp) in the same process, on the same recorded inputs as
// tests/bench/servo/servo_bench.cpp, ticks interleaved (the order alternating every tick), each tick timed.
#include "servo_legacy.hpp"

#include <support/full_filter_bank.hpp>

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/servo/servo.hpp>

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <vector>

namespace {

using namespace ddscara;  // NOLINT: benchmark TU
constexpr int kTicks = 20000;

std::vector<ServoInput> record_inputs() {  // as servo_bench.cpp
  const ScaraModel m(paper_ddscara());
  Servo servo(m, ServoConfig::paper_default(m));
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

legacy::ServoConfig to_legacy(const ServoConfig& c) {
  legacy::ServoConfig l;
  l.current_loop_rate = c.current_loop_rate;
  l.outer_loop_divider = c.outer_loop_divider;
  l.bus_voltage_nominal = c.bus_voltage_nominal;
  l.bus_voltage_min = c.bus_voltage_min;
  l.bus_voltage_max = c.bus_voltage_max;
  l.voltage_limit_factor = c.voltage_limit_factor;
  l.dff_enabled = c.dff_enabled;
  l.velocity_ff_enabled = c.velocity_ff_enabled;
  l.back_emf_decoupling = c.back_emf_decoupling;
  l.dq_decoupling = c.dq_decoupling;
  l.filters_enabled = c.filters_enabled;
  l.filter_update = static_cast<legacy::FilterUpdate>(static_cast<int>(c.filter_update));
  l.filter_update_threshold = c.filter_update_threshold;
  l.dff_coulomb_width = c.dff_coulomb_width;
  l.current_input = static_cast<legacy::CurrentInput>(static_cast<int>(c.current_input));
  l.velocity_gain_scheduling = c.velocity_gain_scheduling;
  l.velocity_gain_reference_theta2 = c.velocity_gain_reference_theta2;
  for (std::size_t i = 0; i < 2; ++i) {
    const AxisServoConfig& a = c.axes[i];
    legacy::AxisServoConfig& b = l.axes[i];
    b.position_gain = a.position_gain;
    b.velocity_command_limit = a.velocity_command_limit;
    b.velocity_gain = a.velocity_gain;
    b.velocity_integral_gain = a.velocity_integral_gain;
    b.velocity_filter_cutoff = a.velocity_filter_cutoff;
    b.filters = a.filters;
    b.current_limit = a.current_limit;
    b.current_gain = a.current_gain;
    b.current_integral_gain = a.current_integral_gain;
    b.back_emf_constant = a.back_emf_constant;
    b.inductance = a.inductance;
    b.pole_pairs = a.pole_pairs;
    b.electrical_offset = a.electrical_offset;
    b.encoder_counts_per_rev = a.encoder_counts_per_rev;
    b.encoder_max_jump = a.encoder_max_jump;
    b.encoder_count_modulus = a.encoder_count_modulus;
    b.following_error_limit = a.following_error_limit;
    b.velocity_limit = a.velocity_limit;
    b.overcurrent_limit = a.overcurrent_limit;
    b.continuous_current = a.continuous_current;
    b.i2t_time = a.i2t_time;
    b.i2t_reset_level = a.i2t_reset_level;
  }
  return l;
}

legacy::ServoInput to_legacy(const ServoInput& in) {
  legacy::ServoInput l;
  l.setpoint = in.setpoint;
  l.encoder_counts = in.encoder_counts;
  l.current_q = in.current_q;
  l.bus_voltage = in.bus_voltage;
  l.encoder_ok = in.encoder_ok;
  l.phase_currents = in.phase_currents;
  return l;
}

void compare(benchmark::State& state, ServoConfig c) {
  const ScaraModel m(paper_ddscara());
  c.axes[0].following_error_limit = c.axes[1].following_error_limit = 10.0;
  Servo n(m, c);
  legacy::Servo o(m, to_legacy(c));
  const std::vector<ServoInput> rec = record_inputs();
  std::vector<legacy::ServoInput> rec_old;
  for (const auto& in : rec) rec_old.push_back(to_legacy(in));
  std::vector<double> ns_new, ns_old;
  ns_new.reserve(1 << 21);
  ns_old.reserve(1 << 21);
  std::size_t k = 0;
  std::uint32_t faults = 0;
  bool new_first = true;
  using Clock = std::chrono::steady_clock;
  for (auto _ : state) {
    if (k == 0) {
      n.reset(rec[0].setpoint.q);
      o.reset(rec[0].setpoint.q);
    }
    double dn = 0.0, dold = 0.0;
    for (int side = 0; side < 2; ++side) {
      const bool run_new = (side == 0) == new_first;
      const auto t0 = Clock::now();
      if (run_new) {
        const ServoOutput out = n.step(rec[k]);
        benchmark::DoNotOptimize(out);
        faults |= out.faults;
      } else {
        const legacy::ServoOutput out = o.step(rec_old[k]);
        benchmark::DoNotOptimize(out);
        faults |= out.faults;
      }
      const double d = std::chrono::duration<double, std::nano>(Clock::now() - t0).count();
      (run_new ? dn : dold) = d;
    }
    new_first = !new_first;
    if (ns_new.size() < ns_new.capacity()) {
      ns_new.push_back(dn);
      ns_old.push_back(dold);
    }
    k = k + 1 == kTicks ? 0 : k + 1;
  }
  if (ns_new.empty()) return;
  const auto stats = [&](std::vector<double>& x, const std::string& side) {
    std::sort(x.begin(), x.end());
    const auto at = [&](double q) { return x[std::min(x.size() - 1, static_cast<std::size_t>(q * x.size()))]; };
    state.counters[side + "median_ns"] = at(0.5);
    state.counters[side + "p90_ns"] = at(0.90);
    state.counters[side + "p99_ns"] = at(0.99);
    return at(0.5);
  };
  const double med_new = stats(ns_new, "split_"), med_old = stats(ns_old, "old_");
  state.counters["split_over_old"] = med_new / med_old;
  state.counters["faults"] = faults;
}

void BM_SplitVsOld_DffFullBanks(benchmark::State& state) { compare(state, test::full_bank_servo_config(ScaraModel(paper_ddscara()))); }
BENCHMARK(BM_SplitVsOld_DffFullBanks);
void BM_SplitVsOld_PaperDefault(benchmark::State& state) { compare(state, ServoConfig::paper_default(ScaraModel(paper_ddscara()))); }
BENCHMARK(BM_SplitVsOld_PaperDefault);
void BM_SplitVsOld_NoDffNoFilters(benchmark::State& state) {
  ServoConfig c = ServoConfig::paper_default(ScaraModel(paper_ddscara()));
  c.dff_enabled = false;
  c.filters_enabled = false;
  compare(state, c);
}
BENCHMARK(BM_SplitVsOld_NoDffNoFilters);

// One servo alone per benchmark (no interleaving): split, then old, same inputs and config.
template <bool kSplit>
void alone(benchmark::State& state, ServoConfig c) {
  const ScaraModel m(paper_ddscara());
  c.axes[0].following_error_limit = c.axes[1].following_error_limit = 10.0;
  Servo n(m, c);
  legacy::Servo o(m, to_legacy(c));
  const std::vector<ServoInput> rec = record_inputs();
  std::vector<legacy::ServoInput> rec_old;
  for (const auto& in : rec) rec_old.push_back(to_legacy(in));
  std::vector<double> ns;
  ns.reserve(1 << 22);
  std::size_t k = 0;
  using Clock = std::chrono::steady_clock;
  for (auto _ : state) {
    if (k == 0) {
      n.reset(rec[0].setpoint.q);
      o.reset(rec[0].setpoint.q);
    }
    const auto t0 = Clock::now();
    if constexpr (kSplit) {
      benchmark::DoNotOptimize(n.step(rec[k]));
    } else {
      benchmark::DoNotOptimize(o.step(rec_old[k]));
    }
    if (ns.size() < ns.capacity()) ns.push_back(std::chrono::duration<double, std::nano>(Clock::now() - t0).count());
    k = k + 1 == kTicks ? 0 : k + 1;
  }
  std::sort(ns.begin(), ns.end());
  const auto at = [&](double q) { return ns[std::min(ns.size() - 1, static_cast<std::size_t>(q * ns.size()))]; };
  state.counters["median_ns"] = at(0.5);
  state.counters["p90_ns"] = at(0.9);
  state.counters["p99_ns"] = at(0.99);
}
ServoConfig no_dff_no_filters() {
  ServoConfig c = ServoConfig::paper_default(ScaraModel(paper_ddscara()));
  c.dff_enabled = false;
  c.filters_enabled = false;
  return c;
}
void BM_SplitAlone_NoDffNoFilters(benchmark::State& state) { alone<true>(state, no_dff_no_filters()); }
void BM_OldAlone_NoDffNoFilters(benchmark::State& state) { alone<false>(state, no_dff_no_filters()); }
void BM_SplitAlone_DffFullBanks(benchmark::State& state) { alone<true>(state, test::full_bank_servo_config(ScaraModel(paper_ddscara()))); }
void BM_OldAlone_DffFullBanks(benchmark::State& state) { alone<false>(state, test::full_bank_servo_config(ScaraModel(paper_ddscara()))); }
BENCHMARK(BM_SplitAlone_NoDffNoFilters);
BENCHMARK(BM_OldAlone_NoDffNoFilters);
BENCHMARK(BM_SplitAlone_DffFullBanks);
BENCHMARK(BM_OldAlone_DffFullBanks);

}  // namespace

BENCHMARK_MAIN();
