// Timing of the model core: inverse/forward dynamics, feedforward, S-curve sampling, copper loss.
#include <ddscara/ddscara.hpp>

#include <benchmark/benchmark.h>

#include <random>
#include <vector>

namespace {

struct States {
  std::vector<ddscara::JointVec<>> q, v, a;
  explicit States(std::size_t n) : q(n), v(n), a(n) {
    std::mt19937 gen(42);
    std::uniform_real_distribution<double> u(-2.0, 2.0);
    for (std::size_t k = 0; k < n; ++k) {
      q[k] = {u(gen), u(gen)};
      v[k] = {u(gen), u(gen)};
      a[k] = {10 * u(gen), 10 * u(gen)};
    }
  }
};

void BM_MotorTorque(benchmark::State& state) {
  const ddscara::ScaraModel m(ddscara::paper_ddscara());
  const States s(256);
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ddscara::motor_torque(m, s.q[k], s.v[k], s.a[k]));
    k = (k + 1) & 255;
  }
}
BENCHMARK(BM_MotorTorque);

void BM_ForwardDynamics(benchmark::State& state) {
  const ddscara::ScaraModel m(ddscara::paper_ddscara());
  const States s(256);
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ddscara::forward_dynamics(m, s.q[k], s.v[k], s.a[k]));
    k = (k + 1) & 255;
  }
}
BENCHMARK(BM_ForwardDynamics);

void BM_FeedforwardCurrentRealTime(benchmark::State& state) {
  const ddscara::ScaraModel m(ddscara::paper_ddscara());
  const States s(256);
  ddscara::JointVec<> i;
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ddscara::feedforward_current(m, s.q[k], s.v[k], s.a[k], &i));
    benchmark::DoNotOptimize(i);
    k = (k + 1) & 255;
  }
}
BENCHMARK(BM_FeedforwardCurrentRealTime);

void BM_ScurveSample(benchmark::State& state) {
  const ddscara::ScurveTrajectory tr({-0.52, 2.06}, {0.51, 0.54}, 0.4);
  double t = 0.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(tr.sample(t));
    t = t > 0.4 ? 0.0 : t + 5e-5;
  }
}
BENCHMARK(BM_ScurveSample);

void BM_CopperLossTable2Move(benchmark::State& state) {
  const ddscara::ScaraModel m(ddscara::paper_ddscara());
  const ddscara::ScurveTrajectory tr({-0.52, 2.06}, {0.51, 0.54}, 0.4);
  for (auto _ : state) benchmark::DoNotOptimize(ddscara::copper_loss(m, tr).total);
}
BENCHMARK(BM_CopperLossTable2Move)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
