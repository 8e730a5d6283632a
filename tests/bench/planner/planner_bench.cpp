// Cold: <0> default (certified Newton-KKT from eq. 33, Ipopt fallback), <1> Ipopt only, <2> Ipopt tuned.
// Planner timing on the seed's Table-2 task: A (0.18, 0.10) m -> B (0.275, 0.27) m in 400 ms,
// elbow +1, paper_ddscara(). Cold = eq. (33) guess; "Construct" variants include building the
// Planner (Ipopt application + option parsing); warm = re-solve for an end point a few mm away
// (B' = (0.278, 0.266) m, 5 mm) from the previous solution, alternating B <-> B'.
// "Tuned" = the Ipopt options of PlanOptions below (accept_after_max_steps = 2, MUMPS scaling off),
// which cut the line-search backtracking on this problem (see docs/planner.md).
// Warm: the default warm path (Newton on the KKT conditions with a banded LU, no Ipopt call when no
// inequality is active) and, for comparison, Ipopt's own warm start (warm_newton = false).
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/planner/planner.hpp>

#include <benchmark/benchmark.h>

#include <stdexcept>

namespace {

using namespace ddscara;           // NOLINT: benchmark file
using namespace ddscara::planner;  // NOLINT

struct Task {
  ScaraModel model{paper_ddscara()};
  JointVec<> a{inverse_kinematics(model, PlanarVec<>(0.18, 0.10), 1).q};
  JointVec<> b{inverse_kinematics(model, PlanarVec<>(0.275, 0.27), 1).q};
  JointVec<> b2{inverse_kinematics(model, PlanarVec<>(0.278, 0.266), 1).q};
};

const Task& task() {
  static const Task t;
  return t;
}

// Mode of the cold benchmarks: 0 = default (certified Newton-KKT first, Ipopt fallback),
// 1 = Ipopt only (cold_newton = false), 2 = Ipopt only with the tuned options.
PlanOptions cold_options(int n, int mode) {
  PlanOptions o;
  o.segments = n;
  o.cold_newton = mode == 0;
  if (mode == 2) {
    o.ipopt_int_options["accept_after_max_steps"] = 2;
    o.ipopt_int_options["mumps_scaling"] = 0;
    o.ipopt_int_options["mumps_permuting_scaling"] = 0;
  }
  return o;
}

PlanOptions options(int n, bool tuned, bool newton = true) {
  PlanOptions o;
  o.segments = n;
  o.warm_newton = newton;
  if (tuned) {
    o.ipopt_int_options["accept_after_max_steps"] = 2;
    o.ipopt_int_options["mumps_scaling"] = 0;
    o.ipopt_int_options["mumps_permuting_scaling"] = 0;
  }
  return o;
}

void check(benchmark::State& st, const PlanResult& r) {
  if (!r.ok()) st.SkipWithError(r.message.c_str());
}

void report(benchmark::State& st, const PlanResult& r) {
  st.counters["iterations"] = r.iterations;
  st.counters["objective_J"] = r.objective;
  st.counters["ipopt_ms"] = r.ipopt_time * 1e3;
}

template <int Mode>
void BM_ColdWithConstruction(benchmark::State& st) {
  const Task& t = task();
  PlanResult r;
  for (auto _ : st) {
    Planner p(t.model, cold_options(static_cast<int>(st.range(0)), Mode));
    r = p.solve(t.a, t.b, 0.4);
    benchmark::ClobberMemory();
  }
  check(st, r);
  report(st, r);
  st.counters["newton_path"] = r.newton_kkt ? 1 : 0;
}

template <int Mode>
void BM_ColdReusedPlanner(benchmark::State& st) {
  const Task& t = task();
  Planner p(t.model, cold_options(static_cast<int>(st.range(0)), Mode));
  PlanResult r = p.solve(t.a, t.b, 0.4);  // first solve: Ipopt's one-time structures
  for (auto _ : st) {
    r = p.solve(t.a, t.b, 0.4);
    benchmark::ClobberMemory();
  }
  check(st, r);
  report(st, r);
}

template <bool Newton>
void BM_Warm(benchmark::State& st) {
  const Task& t = task();
  Planner p(t.model, options(static_cast<int>(st.range(0)), false, Newton));
  PlanResult prev = p.solve(t.a, t.b, 0.4);
  bool to_b2 = true;
  PlanResult r;
  for (auto _ : st) {
    r = p.solve_warm(t.a, to_b2 ? t.b2 : t.b, 0.4, prev);
    st.PauseTiming();
    if (!r.ok()) {
      st.SkipWithError(r.message.c_str());
      break;
    }
    prev = r;
    to_b2 = !to_b2;
    st.ResumeTiming();
  }
  report(st, r);
  st.counters["newton_path"] = r.newton_kkt ? 1 : 0;
}

void BM_PlannerConstruction(benchmark::State& st) {
  const Task& t = task();
  for (auto _ : st) {
    Planner p(t.model, options(50, false));
    benchmark::DoNotOptimize(&p);
  }
}

}  // namespace

BENCHMARK(BM_PlannerConstruction)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ColdWithConstruction<0>)->Arg(25)->Arg(50)->Arg(100)->Arg(200)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ColdWithConstruction<1>)->Arg(25)->Arg(50)->Arg(100)->Arg(200)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ColdWithConstruction<2>)->Arg(25)->Arg(50)->Arg(100)->Arg(200)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ColdReusedPlanner<1>)->Arg(50)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Warm<true>)->Arg(25)->Arg(50)->Arg(100)->Arg(200)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Warm<false>)->Arg(25)->Arg(50)->Arg(100)->Arg(200)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
