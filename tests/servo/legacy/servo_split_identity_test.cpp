// TEMPORARY (deleted before the branch is finished): the split servo (include/ddscara/servo/) against the
// pre-split header (legacy/servo_legacy.hpp, namespace ddscara::legacy) on identical inputs. Every field of
// every ServoOutput of every tick must be bit-for-bit equal, over long closed-loop runs of 11 configurations
// with injected faults and resets, over random garbage inputs, and the ConfigError messages of invalid
// configurations must be the same strings.
#include "servo_legacy.hpp"

#include <support/full_filter_bank.hpp>

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/servo/servo.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace ddscara {
namespace {

#define DD_AXIS_FIELDS(X)                                                                                         \
  X(position_gain) X(velocity_command_limit) X(velocity_gain) X(velocity_integral_gain) X(velocity_filter_cutoff) \
  X(current_limit) X(current_gain) X(current_integral_gain) X(back_emf_constant) X(inductance) X(pole_pairs)     \
  X(electrical_offset) X(encoder_counts_per_rev) X(encoder_max_jump) X(encoder_count_modulus)                    \
  X(following_error_limit) X(velocity_limit) X(overcurrent_limit) X(continuous_current) X(i2t_time)             \
  X(i2t_reset_level)
#define DD_SERVO_FIELDS(X)                                                                                       \
  X(current_loop_rate) X(outer_loop_divider) X(bus_voltage_nominal) X(bus_voltage_min) X(bus_voltage_max)       \
  X(voltage_limit_factor) X(dff_enabled) X(velocity_ff_enabled) X(back_emf_decoupling) X(dq_decoupling)        \
  X(filters_enabled) X(filter_update_threshold) X(dff_coulomb_width) X(velocity_gain_scheduling)               \
  X(velocity_gain_reference_theta2)
#define DD_OUT_FIELDS(X)                                                                                         \
  X(voltage_q) X(current_ref) X(current_ff) X(position) X(velocity_estimate) X(following_error)                 \
  X(velocity_command) X(i2t_level) X(voltage_d) X(current_q_measured) X(current_d_measured) X(electrical_angle)  \
  X(velocity_gain_scale) X(velocity_integral) X(faults) X(axis_faults) X(saturated) X(pwm_enabled) X(posture)

legacy::ServoConfig to_legacy(const ServoConfig& c) {
  legacy::ServoConfig l;
#define X(f) l.f = c.f;
  DD_SERVO_FIELDS(X)
  for (std::size_t i = 0; i < 2; ++i) {
    const AxisServoConfig& a = c.axes[i];
    legacy::AxisServoConfig& b = l.axes[i];
#undef X
#define X(f) b.f = a.f;
    DD_AXIS_FIELDS(X)
    b.filters = a.filters;
  }
#undef X
  l.filter_update = static_cast<legacy::FilterUpdate>(static_cast<int>(c.filter_update));
  l.current_input = static_cast<legacy::CurrentInput>(static_cast<int>(c.current_input));
  return l;
}

template <typename T>
bool same_bits(const T& a, const T& b) {
  return std::memcmp(&a, &b, sizeof(T)) == 0;
}
bool same_bits(const JointVec<>& a, const JointVec<>& b) { return std::memcmp(a.data(), b.data(), sizeof(double) * 2) == 0; }

// Field-by-field bitwise comparison; returns the names of the fields that differ.
std::string differing(const ServoOutput& n, const legacy::ServoOutput& o) {
  std::string d;
#define X(f) \
  if (!same_bits(n.f, o.f)) d += #f " ";
  DD_OUT_FIELDS(X)
#undef X
  return d;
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

struct Pair {
  Servo n;
  legacy::Servo o;
  long ticks{0}, faulted_ticks{0}, saturated_ticks{0};
  ServoOutput step(const ServoInput& in) {
    const ServoOutput a = n.step(in);
    const legacy::ServoOutput b = o.step(to_legacy(in));
    const std::string d = differing(a, b);
    EXPECT_EQ(d, "") << "tick " << ticks;
    EXPECT_EQ(n.faults(), o.faults());
    EXPECT_TRUE(same_bits(n.i2t_level(), o.i2t_level())) << "tick " << ticks;
    ++ticks;
    if (a.faults != 0u) ++faulted_ticks;
    if (a.saturated) ++saturated_ticks;
    return a;
  }
  void reset(const JointVec<>& q) {
    n.reset(q);
    o.reset(q);
  }
};

// Rigid coupled arm + R-L motors (the servo test's RigidPlant).
struct Plant {
  const ScaraModel& m;
  JointVec<> q{JointVec<>::Zero()}, v{JointVec<>::Zero()}, i{JointVec<>::Zero()};
  void advance(const JointVec<>& u, double T) {
    for (int k = 0; k < 2; ++k) {
      const JointParams& jp = m.params().joints[static_cast<std::size_t>(k)];
      const double a = std::exp(-jp.resistance * T / jp.inductance);
      i(k) = a * i(k) + (1 - a) * (u(k) - jp.torque_constant * jp.ratio * v(k)) / jp.resistance;
    }
    for (int s = 0; s < 4; ++s) {
      v += forward_dynamics<double>(m, q, v, m.torque_constant().cwiseProduct(i), 1e-3) * (T / 4);
      q += v * (T / 4);
    }
  }
};

std::array<double, 2> phase_of(double id, double iq, double th) {
  const double ia = id * std::cos(th) - iq * std::sin(th);
  const double ibeta = id * std::sin(th) + iq * std::cos(th);
  return {ia, 0.5 * (-ia + std::sqrt(3.0) * ibeta)};
}

// A 4 s closed loop (moves there and back) with quantization noise, injected faults and resets.
void closed_loop(const ScaraModel& m, const ServoConfig& c, const legacy::ServoConfig& lc, unsigned seed,
                 long* total_ticks, long* total_faulted) {
  ServoConfig cn = c;
  // DD_PERTURB=1: the new servo's Kvp of axis 0 one ulp off, to show that this comparison sees it.
  if (std::getenv("DD_PERTURB") != nullptr) cn.axes[0].velocity_gain = std::nextafter(cn.axes[0].velocity_gain, 1e9);
  Pair p{Servo(m, cn), legacy::Servo(m, lc)};
  Plant plant{m};
  const ScurveTrajectory fwd(JointVec<>(0.0, 0.5), JointVec<>(1.2, 1.8), 0.7), back(JointVec<>(1.2, 1.8), JointVec<>(0.0, 0.5), 0.7);
  plant.q = fwd.sample(0.0).q;
  p.reset(plant.q);
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double T = p.n.dt();
  const int n = static_cast<int>(4.0 / T), leg = static_cast<int>(1.0 / T);
  int fault_until = -1, kind = 0, resets = 0;
  std::uint32_t seen = 0;
  for (int k = 0; k < n; ++k) {
    const ScurveTrajectory& tr = (k / leg) % 2 == 0 ? fwd : back;
    ServoInput in;
    in.setpoint = tr.sample((k % leg) * T);
    for (int a = 0; a < 2; ++a) {
      const auto u = static_cast<std::size_t>(a);
      std::int64_t cnt = p.n.link_to_counts(a, plant.q(a)) + static_cast<std::int64_t>(u01(gen) * 5.0) - 2;
      const std::int64_t mod = c.axes[u].encoder_count_modulus;
      if (mod > 0) cnt = ((cnt % mod) + mod) % mod;
      in.encoder_counts[u] = cnt;
      const double th_e = c.axes[u].pole_pairs * m.ratio()(a) * plant.q(a) + c.axes[u].electrical_offset;
      in.phase_currents[u] = phase_of(0.3 * std::sin(400.0 * k * T + a), plant.i(a), th_e);
    }
    in.current_q = plant.i;
    in.bus_voltage = 310.0 + 20.0 * std::sin(7.0 * k * T);
    if (fault_until < 0 && k > 2000 && u01(gen) < 1.0 / 4000.0) {
      fault_until = k + 300;
      kind = static_cast<int>(u01(gen) * 6.0);
      if (kind == 5 && k < n - leg / 2) kind = 4;  // a 1e200 A sample saturates i²t: 4.5 s to cool, so only at the end
    }
    if (fault_until >= 0 && k < fault_until && k > fault_until - 5) {  // a few ticks of bad input
      switch (kind) {
        case 0: in.current_q(1) = std::nan(""); in.phase_currents[1][0] = std::nan(""); break;
        case 1: in.bus_voltage = 30.0; break;
        case 2: in.encoder_ok[0] = false; break;
        case 3: in.encoder_counts[1] += 1000000; break;
        case 4: in.setpoint.q(0) += 1.0; break;
        default: in.current_q(0) = 1e200; in.phase_currents[0] = {1e200, -1e200}; break;
      }
    }
    const ServoOutput out = p.step(in);
    if (fault_until < 0 && out.faults != 0u) fault_until = k + 300;  // a fault of the run itself: reset later
    if (k == fault_until) {  // restart the arm on the set-point (it coasted while the gates were off)
      plant.q = in.setpoint.q;
      plant.v = in.setpoint.v;
      plant.i.setZero();
      p.reset(plant.q);
      fault_until = -1;
      ++resets;
    }
    if (seen == 0u && out.faults != 0u) std::printf("  first fault 0x%x at tick %d (injected: %d)\n", out.faults, k, fault_until >= 0 && k < fault_until ? kind : -1);
    seen |= out.faults;
    plant.advance(out.pwm_enabled ? out.voltage_q : JointVec<>::Zero(), T);
    if (!plant.q.allFinite() || !plant.v.allFinite() || !plant.i.allFinite()) {
      plant.q = in.setpoint.q;
      plant.v.setZero();
      plant.i.setZero();
    }
  }
  *total_ticks += p.ticks;
  *total_faulted += p.faulted_ticks;
  std::printf("  %ld ticks, %ld faulted, %ld saturated, %d resets, faults seen 0x%x\n", p.ticks, p.faulted_ticks,
              p.saturated_ticks, resets, seen);
}

TEST(ServoSplitIdentity, PaperDefaultAndVelocityGainScaleAreTheSame) {
  const ScaraModel m(paper_ddscara());
  const ServoConfig n = ServoConfig::paper_default(m);
  const legacy::ServoConfig o = legacy::ServoConfig::paper_default(m);
#define X(f) EXPECT_TRUE(same_bits(n.f, o.f)) << #f;
  DD_SERVO_FIELDS(X)
  for (std::size_t i = 0; i < 2; ++i) {
    const AxisServoConfig& a = n.axes[i];
    const legacy::AxisServoConfig& b = o.axes[i];
#undef X
#define X(f) EXPECT_TRUE(same_bits(a.f, b.f)) << #f;
    DD_AXIS_FIELDS(X)
    for (double th = -2.6; th < 2.6; th += 0.1) {
      FilterBank<double> fa(a.filters, 20000.0), fb(b.filters, 20000.0);
      fa.update(th);
      fb.update(th);
      for (int s = 0; s < kMaxFilters; ++s) {
        const DigitalBiquad da = fa.filter(s).coefficients(), db = fb.filter(s).coefficients();
        EXPECT_TRUE(same_bits(da, db)) << i << " " << s << " " << th;
      }
    }
  }
#undef X
  ServoConfig ns = n;
  legacy::ServoConfig os = o;
  ns.velocity_gain_scheduling = os.velocity_gain_scheduling = true;
  for (int ax = 0; ax < 2; ++ax)
    for (double th = -3.0; th < 3.0; th += 0.05)
      EXPECT_TRUE(same_bits(velocity_gain_scale(m, ns, ax, th), legacy::velocity_gain_scale(m, os, ax, th)));
}

TEST(ServoSplitIdentity, LongClosedLoopRunsAreBitIdentical) {
  const ScaraModel m(paper_ddscara());
  std::vector<std::pair<std::string, std::function<void(ServoConfig&)>>> variants = {
      {"paper_default", [](ServoConfig&) {}},
      {"full banks, Incremental", [&](ServoConfig& c) { c = test::full_bank_servo_config(m); }},
      {"full banks, EveryTick", [&](ServoConfig& c) { c = test::full_bank_servo_config(m); c.filter_update = FilterUpdate::EveryTick; }},
      {"divider 4, velocity filter 300 Hz", [](ServoConfig& c) { c.outer_loop_divider = 4; for (auto& a : c.axes) a.velocity_filter_cutoff = 300.0; }},
      {"phase currents, dq decoupling", [](ServoConfig& c) { c.current_input = CurrentInput::PhaseCurrents; c.axes[0].pole_pairs = 20; c.axes[1].pole_pairs = 16; c.axes[0].electrical_offset = 0.4; }},
      {"phase currents, no dq / back-EMF decoupling", [](ServoConfig& c) { c.current_input = CurrentInput::PhaseCurrents; c.dq_decoupling = false; c.back_emf_decoupling = false; c.axes[1].pole_pairs = 7; }},
      {"velocity gain scheduling", [](ServoConfig& c) { c.velocity_gain_scheduling = true; }},
      {"wrapping counters", [](ServoConfig& c) { c.axes[0].encoder_count_modulus = std::int64_t{1} << 24; c.axes[1].encoder_count_modulus = std::int64_t{1} << 32; }},
      {"no DFF, no velocity FF, no filters", [](ServoConfig& c) { c.dff_enabled = c.velocity_ff_enabled = c.filters_enabled = false; }},
      {"exact Coulomb sign, hot i2t", [](ServoConfig& c) { c.dff_coulomb_width = 0.0; for (auto& a : c.axes) { a.i2t_time = 0.05; a.following_error_limit = 0.05; } }},
      {"low voltage, stiff gains", [](ServoConfig& c) { c.voltage_limit_factor = 0.2; for (auto& a : c.axes) { a.velocity_gain *= 3; a.position_gain *= 2; } }},
  };
  long ticks = 0, faulted = 0;
  unsigned seed = 1;
  for (const auto& [name, f] : variants) {
    ServoConfig c = ServoConfig::paper_default(m);
    f(c);
    std::printf("%s\n", name.c_str());
    closed_loop(m, c, to_legacy(c), seed++, &ticks, &faulted);
  }
  std::printf("total %ld ticks compared bit for bit (%ld faulted)\n", ticks, faulted);
  EXPECT_GT(faulted, 0);
}

TEST(ServoSplitIdentity, RandomGarbageIsBitIdentical) {
  const ScaraModel m(paper_ddscara());
  for (bool phase : {false, true}) {
    ServoConfig c = ServoConfig::paper_default(m);
    if (phase) c.current_input = CurrentInput::PhaseCurrents;
    Pair p{Servo(m, c), legacy::Servo(m, to_legacy(c))};
    std::mt19937_64 gen(42);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const double specials[] = {std::nan(""), std::numeric_limits<double>::infinity(), -1e300, 1e300, 0.0};
    const auto val = [&](double scale) {
      return u(gen) > 0.96 ? specials[static_cast<std::size_t>((u(gen) + 1.0) * 2.49)] : scale * u(gen);
    };
    for (int k = 0; k < 40000; ++k) {
      if (k % 500 == 0) p.reset(JointVec<>(val(0.1), val(0.1)));
      ServoInput in;
      in.setpoint.q = JointVec<>(val(0.05), val(0.05));
      in.setpoint.v = JointVec<>(val(2), val(2));
      in.setpoint.a = JointVec<>(val(50), val(50));
      in.current_q = JointVec<>(val(40), val(40));
      in.phase_currents = {{{val(40), val(40)}, {val(40), val(40)}}};
      in.bus_voltage = 310.0 + val(50);
      in.encoder_ok = {u(gen) > -0.99, u(gen) > -0.99};
      in.encoder_counts = {static_cast<std::int64_t>(300 * u(gen)), static_cast<std::int64_t>(gen())};
      p.step(in);
    }
  }
}

TEST(ServoSplitIdentity, ConfigErrorMessagesAreTheSame) {
  const ScaraModel m(paper_ddscara());
  const auto msg_new = [&](const ServoConfig& c) -> std::string {
    try { Servo s(m, c); } catch (const ConfigError& e) { return e.what(); }
    return "";
  };
  const auto msg_old = [&](const legacy::ServoConfig& c) -> std::string {
    try { legacy::Servo s(m, c); } catch (const ConfigError& e) { return e.what(); }
    return "";
  };
  const double bad[] = {std::nan(""), -1.0, 0.0, 1e300, -1e300, 3.0, 1e-9};
  int compared = 0, errors = 0;
  const auto check = [&](const ServoConfig& c) {
    const std::string a = msg_new(c), b = msg_old(to_legacy(c));
    EXPECT_EQ(a, b);
    ++compared;
    if (!a.empty()) ++errors;
  };
  for (double v : bad) {
    for (int field = 0; field < 40; ++field) {
      ServoConfig c = ServoConfig::paper_default(m);
      int k = 0;
#define X(f) if (k++ == field) c.f = static_cast<decltype(c.f)>(v);
      DD_SERVO_FIELDS(X)
      for (auto& a : c.axes) {
        (void)a;
      }
      AxisServoConfig& a = c.axes[static_cast<std::size_t>(field % 2)];
      int j = 15;
#undef X
#define X(f) if (j++ == field) a.f = static_cast<decltype(a.f)>(v);
      DD_AXIS_FIELDS(X)
#undef X
      check(c);
      c.current_input = CurrentInput::PhaseCurrents;
      check(c);
    }
  }
  ServoConfig c = ServoConfig::paper_default(m);
  c.axes[0].encoder_count_modulus = 8000;
  check(c);
  c.axes[0].encoder_max_jump = std::numeric_limits<std::int64_t>::max();
  check(c);
  c = ServoConfig::paper_default(m);
  c.axes[1].velocity_limit = 1e300;
  check(c);
  c.outer_loop_divider = 40;
  check(c);
  c = ServoConfig::paper_default(m);
  c.filter_update = static_cast<FilterUpdate>(7);
  check(c);
  std::printf("%d configurations compared, %d rejected with the same message\n", compared, errors);
  EXPECT_GT(errors, 50);
}

}  // namespace
}  // namespace ddscara
