// Reliability of the simulator's long work (issue 10): output sizes checked against the documented
// caps before allocating, cancellation through the CancelHook (simulate, frequency_response,
// closed_loop_stability, tune_filters), option validation of frequency_response, and simulate run
// in several threads at once giving the serial result.
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/sim/closed_loop.hpp>
#include <ddscara/sim/frequency_response.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

namespace {

using ddscara::Cancelled;
using ddscara::ConfigError;
using ddscara::JointVec;
using ddscara::ScaraModel;
using ddscara::ScurveTrajectory;
using ddscara::ServoConfig;
using ddscara::sim::PlantConfig;
using ddscara::sim::SimLog;
using ddscara::sim::SimOptions;

ScaraModel paper() { return ScaraModel(ddscara::paper_ddscara()); }

ScurveTrajectory gentle(double tm = 0.05) { return ScurveTrajectory(JointVec<>(0.2, 0.8), JointVec<>(0.25, 0.85), tm); }

template <typename F>
std::string config_error(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(SimCaps, SettleTimeBeyondTheTickCapIsRefusedBeforeAllocating) {
  const ScaraModel m = paper();
  SimOptions o;
  o.settle_time = 1e6;  // 2e10 ticks at 20 kHz: used to grow the log to 16 GB
  const std::string why = config_error(
      [&] { ddscara::sim::simulate(m, gentle(), ServoConfig::paper_default(m), PlantConfig::paper_default(m), o); });
  EXPECT_NE(why.find("SimOptions.settle_time = 1000000 is invalid: must be <= "), std::string::npos) << why;
  EXPECT_NE(why.find("kMaxSimTicks = 100000000"), std::string::npos) << why;
  o.settle_time = 1e300;  // would overflow the tick counter
  EXPECT_NE(config_error([&] {
              ddscara::sim::simulate(m, gentle(), ServoConfig::paper_default(m), PlantConfig::paper_default(m), o);
            }).find("settle_time"),
            std::string::npos);
}

TEST(SimCaps, LogBeyondTheSampleCapAsksForLogEvery) {
  const ScaraModel m = paper();
  SimOptions o;
  o.settle_time = 300.0;  // 6e6 ticks: within kMaxSimTicks, a log of 6e6 samples exceeds kMaxLogSamples
  const std::string why = config_error(
      [&] { ddscara::sim::simulate(m, gentle(), ServoConfig::paper_default(m), PlantConfig::paper_default(m), o); });
  EXPECT_NE(why.find("SimOptions.log_every = 1 is invalid: must be >= 2"), std::string::npos) << why;
  EXPECT_NE(why.find("kMaxLogSamples = 5000000"), std::string::npos) << why;
}

TEST(SimCaps, PhaseCurrentServoIsRefusedByTheQAxisPlant) {
  const ScaraModel m = paper();
  ServoConfig s = ServoConfig::paper_default(m);
  s.current_input = ddscara::CurrentInput::PhaseCurrents;
  const std::string why =
      config_error([&] { ddscara::sim::simulate(m, gentle(), s, PlantConfig::paper_default(m), SimOptions{}); });
  EXPECT_NE(why.find("ServoConfig.current_input = PhaseCurrents is invalid"), std::string::npos) << why;
}

TEST(SimCancel, SimulateStopsWithCancelledWhenTheHookAsks) {
  const ScaraModel m = paper();
  SimOptions o;
  o.settle_time = 1.0;  // 21000 ticks
  std::atomic<int> calls{0};
  o.cancel = [&] { return ++calls >= 5; };  // stop at the 5th poll: tick 4 * kCancelPollTicks
  try {
    ddscara::sim::simulate(m, gentle(), ServoConfig::paper_default(m), PlantConfig::rigid(), o);
    ADD_FAILURE() << "not cancelled";
  } catch (const Cancelled& e) {
    EXPECT_NE(std::string(e.what()).find("simulate: cancelled"), std::string::npos);
  }
  EXPECT_EQ(calls.load(), 5);
  // A hook that never fires: the run completes and polled once per kCancelPollTicks ticks.
  calls = 0;
  o.cancel = [&] { ++calls; return false; };
  const SimLog log = ddscara::sim::simulate(m, gentle(), ServoConfig::paper_default(m), PlantConfig::rigid(), o);
  EXPECT_EQ(calls.load(), static_cast<int>(log.ticks / ddscara::kCancelPollTicks) + 1);
}

TEST(SimCancel, FrequencyWorkStopsWithCancelled) {
  const ScaraModel m = paper();
  const ServoConfig s = ServoConfig::paper_default(m);
  const PlantConfig p = PlantConfig::paper_default(m);
  int calls = 0;
  ddscara::sim::FrequencyResponseOptions fo;
  fo.cancel = [&] { return ++calls > 3; };
  EXPECT_THROW(ddscara::sim::frequency_response(m, s, p, 1.0, 0, fo), Cancelled);
  EXPECT_EQ(calls, 4);  // one poll per kCancelPollPoints points: stopped after 3 * 64 of 1200 points
  EXPECT_THROW(ddscara::sim::closed_loop_stability(m, s, p, 1.0, [] { return true; }), Cancelled);
  ddscara::sim::TuneFiltersOptions to;
  to.cancel = [] { return true; };
  EXPECT_THROW(ddscara::sim::tune_filters(m, s, p, to), Cancelled);
}

TEST(FrequencyOptions, GridsAreCheckedAndNamed) {
  const ScaraModel m = paper();
  const ServoConfig s = ServoConfig::paper_default(m);
  const PlantConfig p = PlantConfig::paper_default(m);
  const auto err = [&](const ddscara::sim::FrequencyResponseOptions& o) {
    return config_error([&] { ddscara::sim::frequency_response(m, s, p, 1.0, 0, o); });
  };
  ddscara::sim::FrequencyResponseOptions o;
  o.frequencies = {10.0, 100.0, 50.0, 200.0};  // unsorted: used to give NaN margins
  EXPECT_NE(err(o).find("frequencies[2] = 50 is invalid: must be > frequencies[1] = 100 Hz"), std::string::npos) << err(o);
  o.frequencies = {10.0};
  EXPECT_NE(err(o).find("len(frequencies) = 1 is invalid: must be >= 2"), std::string::npos) << err(o);
  o.frequencies = {};
  o.points = 1;  // bode --points 1 printed NaN margins
  EXPECT_NE(err(o).find("points = 1 is invalid: must be >= 2"), std::string::npos) << err(o);
  o.points = ddscara::sim::kMaxFrequencyPoints + 1;
  EXPECT_NE(err(o).find("points = 1000001 is invalid: must be <= kMaxFrequencyPoints = 1000000"), std::string::npos)
      << err(o);
  o.points = 100;
  o.f_max = std::nan("");
  EXPECT_NE(err(o).find("f_max = nan is invalid"), std::string::npos) << err(o);
  o.f_max = 0.5;  // below f_min = 1 Hz
  EXPECT_NE(err(o).find("f_max = 0.5 is invalid: must be > f_min = 1 Hz"), std::string::npos) << err(o);
}

TEST(FrequencyOptions, TunerCandidateCountIsCapped) {
  const ScaraModel m = paper();
  ddscara::sim::TuneFiltersOptions o;
  o.candidate_pole_ratio = std::vector<double>(100, 0.5);
  o.candidate_zero_damping = std::vector<double>(100, 0.1);  // 1 + 3 (1 + 100 * 100) = 30004 shapes
  const std::string why = config_error([&] {
    ddscara::sim::tune_filters(m, ServoConfig::paper_default(m), PlantConfig::paper_default(m), o);
  });
  EXPECT_NE(why.find("candidate shapes = 30004"), std::string::npos) << why;
  EXPECT_NE(why.find("kMaxTunerCandidates = 1000"), std::string::npos) << why;
}

TEST(SimThreads, FourThreadsGiveTheSerialResult) {
  // simulate() is reentrant (each call owns its servo, plant and CVODE memory): 4 threads x 3 runs
  // of different moves must reproduce the serial logs bit for bit.
  const ScaraModel m = paper();
  const ServoConfig s = ServoConfig::paper_default(m);
  const PlantConfig p = PlantConfig::paper_default(m);
  SimOptions o;
  o.settle_time = 0.02;
  constexpr int kThreads = 4, kRuns = 3;
  const auto move = [](int k) {
    return ScurveTrajectory(JointVec<>(0.1 * k, 0.6), JointVec<>(0.1 * k + 0.08, 0.7 - 0.02 * k), 0.04);
  };
  std::vector<SimLog> serial;
  for (int k = 0; k < kThreads * kRuns; ++k) serial.push_back(ddscara::sim::simulate(m, move(k), s, p, o));
  std::vector<SimLog> parallel(kThreads * kRuns);
  std::vector<std::thread> pool;
  for (int t = 0; t < kThreads; ++t)
    pool.emplace_back([&, t] {
      for (int r = 0; r < kRuns; ++r) {
        const int k = t * kRuns + r;
        parallel[static_cast<std::size_t>(k)] = ddscara::sim::simulate(m, move(k), s, p, o);
      }
    });
  for (auto& th : pool) th.join();
  for (std::size_t k = 0; k < serial.size(); ++k) {
    ASSERT_EQ(serial[k].ticks, parallel[k].ticks) << k;
    ASSERT_EQ(serial[k].t.size(), parallel[k].t.size()) << k;
    EXPECT_EQ(serial[k].metrics.mae_deg, parallel[k].metrics.mae_deg) << k;
    EXPECT_EQ(serial[k].metrics.copper_loss, parallel[k].metrics.copper_loss) << k;
    for (std::size_t i = 0; i < serial[k].t.size(); ++i) {
      ASSERT_EQ(serial[k].current[i], parallel[k].current[i]) << k << " " << i;
      ASSERT_EQ(serial[k].q[i], parallel[k].q[i]) << k << " " << i;
    }
  }
}

}  // namespace
