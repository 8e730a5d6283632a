// Simulator benchmarks (ctest label bench). The counter "rtf" is the real-time factor: simulated
// seconds per wall-clock second (> 1 = faster than real time); "steps_per_tick" the integrator
// steps per 50 µs servo tick.
#include <ddscara/core/presets.hpp>
#include <ddscara/sim/closed_loop.hpp>
#include <ddscara/sim/frequency_response.hpp>

#include <benchmark/benchmark.h>

#include <cmath>

namespace {

using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::ServoConfig;
using ddscara::sim::Integrator;
using ddscara::sim::PlantConfig;

const ScaraModel& model() {
  static const ScaraModel m(ddscara::paper_ddscara());
  return m;
}

//! The square task (tm = 0.3 s, 100 ms rests, + 0.2 s settle = 1.8 s simulated) at 20 kHz.
void BM_SquareTask(benchmark::State& state) {
  const auto integ = static_cast<Integrator>(state.range(0));
  const ScaraModel& m = model();
  const auto task = ddscara::sim::square_task(m, 0.3);
  PlantConfig plant = PlantConfig::paper_default(m);
  plant.integrator = integ;
  const ServoConfig servo = ServoConfig::paper_default(m);
  double sim_time = 0.0, steps = 0.0, ticks = 0.0;
  for (auto _ : state) {
    const auto log = ddscara::sim::simulate(m, task, servo, plant);
    benchmark::DoNotOptimize(log.metrics.mae_deg);
    sim_time += static_cast<double>(log.ticks) / servo.current_loop_rate;
    steps += static_cast<double>(log.plant_stats.steps);
    ticks += static_cast<double>(log.ticks);
  }
  state.counters["rtf"] = benchmark::Counter(sim_time, benchmark::Counter::kIsRate);
  state.counters["steps_per_tick"] = steps / ticks;
}
BENCHMARK(BM_SquareTask)
    ->ArgName("integrator")
    ->Arg(static_cast<int>(Integrator::ArkodeDirk))
    ->Arg(static_cast<int>(Integrator::ArkodeErk))
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_SquareTask)
    ->ArgName("integrator")
    ->Arg(static_cast<int>(Integrator::Auto))
    ->Arg(static_cast<int>(Integrator::FixedRk4))
    ->Arg(static_cast<int>(Integrator::ArkodeRk4Fixed))
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true);

//! The default (Integrator::Auto, FixedRk4 on this plant) and the adaptive reference ARKODE ESDIRK
//! alternating in one loop: "rtf" / "rtf_reference" and their ratio from the same run.
void BM_SquareTaskDefaultVsDirk(benchmark::State& state) {
  const ScaraModel& m = model();
  const auto task = ddscara::sim::square_task(m, 0.3);
  PlantConfig plant = PlantConfig::paper_default(m), ref = plant;
  ref.integrator = Integrator::ArkodeDirk;
  const ServoConfig servo = ServoConfig::paper_default(m);
  double sim = 0.0, wall = 0.0, sim_ref = 0.0, wall_ref = 0.0;
  for (auto _ : state) {
    const auto a = ddscara::sim::simulate(m, task, servo, plant);
    const auto b = ddscara::sim::simulate(m, task, servo, ref);
    sim += static_cast<double>(a.ticks) / servo.current_loop_rate;
    wall += a.metrics.wall_time;
    sim_ref += static_cast<double>(b.ticks) / servo.current_loop_rate;
    wall_ref += b.metrics.wall_time;
  }
  state.counters["rtf"] = sim / wall;
  state.counters["rtf_reference"] = sim_ref / wall_ref;
  state.counters["speedup"] = (sim / wall) / (sim_ref / wall_ref);
}
BENCHMARK(BM_SquareTaskDefaultVsDirk)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_SquareTask)
    ->ArgName("integrator")
    ->Arg(static_cast<int>(Integrator::CvodeBdf))
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

//! One plant tick (zero-order hold over 50 µs) under a rich voltage excitation.
void BM_PlantTick(benchmark::State& state) {
  const ScaraModel& m = model();
  PlantConfig cfg = PlantConfig::paper_default(m);
  cfg.integrator = static_cast<Integrator>(state.range(0));
  ddscara::sim::Plant plant(m, cfg);
  plant.reset(JointVec<>(0.1, 0.82));
  long k = 0;
  for (auto _ : state) {
    const double t = static_cast<double>(k++) * 5e-5;
    const JointVec<> v(20.0 * std::sin(2 * M_PI * 7 * t) + 8.0 * std::sin(2 * M_PI * 75 * t),
                       10.0 * std::cos(2 * M_PI * 5 * t) + 4.0 * std::sin(2 * M_PI * 270 * t));
    benchmark::DoNotOptimize(plant.advance(v, 5e-5));
  }
  state.counters["steps_per_tick"] = static_cast<double>(plant.stats().steps) / static_cast<double>(plant.stats().ticks);
}
BENCHMARK(BM_PlantTick)->ArgName("integrator")->DenseRange(0, 4)->Unit(benchmark::kMicrosecond);

void BM_FrequencyResponse(benchmark::State& state) {
  const ScaraModel& m = model();
  const ServoConfig servo = ServoConfig::paper_default(m);
  const PlantConfig plant = PlantConfig::paper_default(m);
  for (auto _ : state) benchmark::DoNotOptimize(ddscara::sim::frequency_response(m, servo, plant, 0.82, 0));
}
BENCHMARK(BM_FrequencyResponse)->Unit(benchmark::kMillisecond);

void BM_TuneFilters(benchmark::State& state) {
  const ScaraModel& m = model();
  const ServoConfig servo = ServoConfig::paper_default(m);
  const PlantConfig plant = PlantConfig::paper_default(m);
  ddscara::sim::TuneFiltersOptions opt;
  opt.min_frequency = 60.0;
  for (auto _ : state) benchmark::DoNotOptimize(ddscara::sim::tune_filters(m, servo, plant, opt));
}
BENCHMARK(BM_TuneFilters)->Unit(benchmark::kMillisecond)->Iterations(2);

}  // namespace

BENCHMARK_MAIN();
