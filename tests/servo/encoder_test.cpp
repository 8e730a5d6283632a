// Encoder reading and velocity estimation (include/ddscara/servo/encoder.hpp) through the servo: velocity from
// quantized counts, dropouts and jumps, the reset position check, int64 extremes without UB, wrapping counters.
#include "servo_test_support.hpp"

#include <support/random_states.hpp>

#include <ddscara/core/dynamics.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/servo/servo.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>

namespace ddscara {
namespace {

using namespace servo_test;  // NOLINT: test TU

TEST(Servo, VelocityEstimateFromQuantizedCounts) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.axes[0].encoder_counts_per_rev = 4096;  // coarse on purpose
  Servo s(m, c);
  ServoInput in;
  const double w = 2.0;  // rad/s, link
  double q_prev = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const double q = w * k * s.dt();
    in.encoder_counts[0] = counts(m, c, 0, q);
    in.setpoint.q(0) = q;
    const ServoOutput out = s.step(in);
    const double step = 2 * kPi / 4096.0;
    EXPECT_NEAR(out.position(0), static_cast<double>(in.encoder_counts[0]) * step, 1e-12);
    if (k > 0) {
      const double expect = static_cast<double>(in.encoder_counts[0] - counts(m, c, 0, q_prev)) * step / s.dt();
      EXPECT_NEAR(out.velocity_estimate(0), expect, 1e-9);
    }
    q_prev = q;
  }
}

TEST(Servo, EncoderDropoutAndJumpTrip) {
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  {
    Servo s(m, c);
    ServoInput in;
    in.encoder_counts = {1000000, 2000000};
    in.setpoint.q = JointVec<>(s.counts_to_link(0, 1000000), s.counts_to_link(1, 2000000));
    for (int k = 0; k < 10; ++k) EXPECT_EQ(s.step(in).faults, 0u) << "no fault before the dropout";
  }
  {  // The interface reports the encoder invalid.
    Servo s(m, c);
    ServoInput in;
    for (int k = 0; k < 10; ++k) s.step(in);
    in.encoder_ok[1] = false;
    const ServoOutput out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::EncoderFault));
    EXPECT_TRUE(has_fault(out.axis_faults[1], ServoFault::EncoderFault));
    expect_safe(out);
  }
  {  // The counts drop to 0 (a dropout the interface does not flag): implausible jump.
    Servo s(m, c);
    ServoInput in;
    in.setpoint.q = JointVec<>(1.0, 0.5);
    for (int i = 0; i < 2; ++i) in.encoder_counts[static_cast<std::size_t>(i)] = counts(m, c, i, in.setpoint.q(i));
    s.reset(in.setpoint.q);
    for (int k = 0; k < 10; ++k) EXPECT_EQ(s.step(in).faults, 0u);
    in.encoder_counts[0] = 0;
    const ServoOutput out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::EncoderFault));
    expect_safe(out);
    EXPECT_TRUE(has_fault(s.step(in).faults, ServoFault::EncoderFault));  // latched
  }
}

TEST(Servo, ResetPositionIsCheckedAgainstTheFirstReading) {
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  Servo s(m, c);
  const double jump_rad = s.counts_to_link(1, s.encoder_jump_limit(1));  // ~4 mrad per tick
  ServoInput in;
  const JointVec<> q(1.0, 0.5);
  for (int i = 0; i < 2; ++i) in.encoder_counts[static_cast<std::size_t>(i)] = counts(m, c, i, q(i));
  in.setpoint.q = JointVec<>(s.counts_to_link(0, in.encoder_counts[0]), s.counts_to_link(1, in.encoder_counts[1]));
  // Consistent: no fault; the position is the encoder's, not q_link.
  s.reset(q + JointVec<>(0.0, 0.5 * jump_rad));
  ServoOutput out = s.step(in);
  EXPECT_EQ(out.faults, 0u);
  EXPECT_EQ(out.position(1), s.counts_to_link(1, in.encoder_counts[1]));
  EXPECT_EQ(out.velocity_estimate, JointVec<>::Zero());
  // A first reading further from q_link than the jump limit is an encoder fault, not a silent re-alignment.
  s.reset(q + JointVec<>(0.0, 2.0 * jump_rad));
  out = s.step(in);
  EXPECT_TRUE(has_fault(out.axis_faults[1], ServoFault::EncoderFault));
  EXPECT_FALSE(has_fault(out.axis_faults[0], ServoFault::EncoderFault));
  expect_safe(out);
  // Unknown position (NaN): the first reading is taken unchecked.
  s.reset(JointVec<>::Constant(std::nan("")));
  in.encoder_counts = {123456789, -987654321};
  in.setpoint.q = JointVec<>(s.counts_to_link(0, in.encoder_counts[0]), s.counts_to_link(1, in.encoder_counts[1]));
  EXPECT_EQ(s.step(in).faults, 0u);
  EXPECT_EQ(s.step(in).faults, 0u);
}

TEST(Servo, EncoderCountExtremesAreDefinedAndTrip) {
  // Built with -fsanitize=undefined -fno-sanitize-recover, any signed overflow in the count arithmetic
  // aborts this test. Readings further apart than the jump limit trip EncoderFault, including
  // INT64_MIN -> INT64_MAX (a 64-bit modular difference would call that a 1-count step). The
  // reference difference is computed exactly in 128 bits.
  __extension__ typedef __int128 i128;
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min();
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  const auto check_pair = [&](std::int64_t a, std::int64_t b) {
    Servo s(m, c);
    ServoInput in;
    in.encoder_counts = {a, 0};
    in.setpoint.q = JointVec<>(s.counts_to_link(0, a), 0.0);
    ServoOutput out = s.step(in);  // unaligned start: the first reading is the position
    EXPECT_EQ(out.faults, 0u) << a;
    in.encoder_counts = {b, 0};
    in.setpoint.q = JointVec<>(s.counts_to_link(0, b), 0.0);
    out = s.step(in);
    const i128 d = static_cast<i128>(b) - static_cast<i128>(a);
    const bool jump = d > s.encoder_jump_limit(0) || d < -static_cast<i128>(s.encoder_jump_limit(0));
    EXPECT_EQ(has_fault(out.axis_faults[0], ServoFault::EncoderFault), jump) << a << " -> " << b;
    EXPECT_TRUE(out.voltage_q.allFinite() && out.position.allFinite() && out.velocity_estimate.allFinite());
    s.step(in);
  };
  const std::int64_t cases[][2] = {{kMin, kMax}, {kMax, kMin}, {0, kMin},          {0, kMax},
                                   {kMin, kMin + 1}, {kMax - 1, kMax}, {kMax, kMax - 5000}, {-1, kMax}};
  for (const auto& p : cases) check_pair(p[0], p[1]);
  std::mt19937_64 gen(test::seed());
  for (int k = 0; k < test::sample_count(300); ++k) {
    const auto a = static_cast<std::int64_t>(gen()), b = static_cast<std::int64_t>(gen());
    const auto near = static_cast<std::int64_t>(static_cast<std::uint64_t>(a) + gen() % 9000 - 4500);  // wraps, no UB
    check_pair(a, k % 3 == 0 ? near : b);
  }
  {  // Huge q_link: saturated expected count, no UB; extremes with a modulus and in phase-current mode.
    Servo s(m, c);
    s.reset(JointVec<>(1e300, -1e300));
    ServoInput in;
    in.encoder_counts = {kMax, kMin};
    const ServoOutput out = s.step(in);
    EXPECT_TRUE(has_fault(out.faults, ServoFault::EncoderFault));
    EXPECT_TRUE(out.position.allFinite());
    EXPECT_EQ(s.link_to_counts(0, 1e300), Servo::kMaxCount);
    EXPECT_EQ(s.link_to_counts(0, -std::numeric_limits<double>::infinity()), -Servo::kMaxCount);
    EXPECT_EQ(s.link_to_counts(0, std::nan("")), 0);
  }
  {
    ServoConfig w = c;
    w.current_input = CurrentInput::PhaseCurrents;
    for (auto& a : w.axes) a.encoder_count_modulus = std::int64_t{1} << 32;
    Servo s(m, w);
    ServoInput in;
    in.phase_currents = {{{0.0, 0.0}, {0.0, 0.0}}};  // measured 0 A (the default NaN = not measured trips)
    in.encoder_counts = {kMin, kMax};
    in.setpoint.q = JointVec<>(s.counts_to_link(0, 0), s.counts_to_link(1, (std::int64_t{1} << 32) - 1));
    EXPECT_EQ(s.step(in).faults, 0u);
    in.encoder_counts = {kMax, kMin};  // kMin ≡ 0, kMax ≡ 2^32 − 1 (mod 2^32): a 1-count step on each axis
    const ServoOutput out = s.step(in);
    EXPECT_EQ(out.faults & static_cast<std::uint32_t>(ServoFault::EncoderFault), 0u);
    EXPECT_NEAR(out.position(0), s.counts_to_link(0, -1), 1e-12);
    EXPECT_NEAR(out.position(1), s.counts_to_link(1, std::int64_t{1} << 32), 1e-12);
  }
}

TEST(Servo, WrappingEncoderCounterIsUnwrapped) {
  // Axis 0: a counter modulo 2^24 with 2^23 counts/rev (wraps every 4π rad of link angle), moving at
  // 10 rad/s through several wraps, negative start. Axis 1: a signed 32-bit counter (modulus 2^32, values
  // in [−2^31, 2^31)) crossing +2^31 → −2^31 at 2 rad/s. The servo's position must be the unwrapped angle.
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  c.axes[0].encoder_count_modulus = std::int64_t{1} << 24;
  c.axes[1].encoder_count_modulus = std::int64_t{1} << 32;
  Servo s(m, c);
  const double step0 = 2 * kPi / 8388608.0;
  const double q1_start = s.counts_to_link(1, (std::int64_t{1} << 31) - 100000);
  const auto q_true = [&](double t) { return JointVec<>(-1.0 + 10.0 * t, q1_start + 2.0 * t); };
  const auto raw = [&](const JointVec<>& q) {
    const std::int64_t n0 = counts(m, c, 0, q(0)), n1 = counts(m, c, 1, q(1));
    std::int64_t r0 = n0 % (std::int64_t{1} << 24);
    if (r0 < 0) r0 += std::int64_t{1} << 24;
    const auto r1 = static_cast<std::int32_t>(static_cast<std::uint32_t>(static_cast<std::uint64_t>(n1)));
    return std::array<std::int64_t, 2>{r0, r1};
  };
  s.reset(q_true(0.0));  // q_link selects the turn
  ServoInput in;
  double max_err = 0.0, max_verr = 0.0;
  bool wrapped1 = false;
  const int n = static_cast<int>(1.5 / s.dt());
  for (int k = 0; k < n; ++k) {
    const double t = k * s.dt();
    in.setpoint.q = q_true(t);
    in.setpoint.v = JointVec<>(10.0, 2.0);
    in.encoder_counts = raw(in.setpoint.q);
    wrapped1 = wrapped1 || in.encoder_counts[1] < 0;
    const ServoOutput out = s.step(in);
    ASSERT_EQ(out.faults, 0u) << k;
    max_err = std::max(max_err, (out.position - in.setpoint.q).cwiseAbs().maxCoeff());
    if (k > 0) max_verr = std::max(max_verr, std::abs(out.velocity_estimate(0) - 10.0));
  }
  std::printf("wrapping counters: max |q - q_true| %.3g rad (1 count = %.3g rad), max velocity error %.3g rad/s\n",
              max_err, step0, max_verr);
  EXPECT_TRUE(wrapped1);
  EXPECT_LE(max_err, 1.01 * step0);
  EXPECT_LE(max_verr, 1.01 * step0 / s.dt());  // one count over one tick
  // A q_link one wrap period away selects that turn (the reading alone cannot tell).
  const JointVec<> q = q_true(0.2);
  in.setpoint.q = q + JointVec<>(4 * kPi, 0.0);
  in.encoder_counts = raw(q);
  s.reset(in.setpoint.q);
  const ServoOutput out = s.step(in);
  EXPECT_EQ(out.faults, 0u);
  EXPECT_NEAR(out.position(0), q(0) + 4 * kPi, 1.01 * step0);
}

// ---- the blocks alone (AxisEncoder, VelocityEstimator, the count arithmetic)

TEST(AxisEncoder, CountDifferencesMatchA128BitReference) {
  // saturating_count_diff = clamp(a − b) to int64; wrapped_count_diff = (a − b) mod m mapped into (−m/2, m/2],
  // both computed here exactly in 128 bits.
  __extension__ typedef __int128 i128;
  std::mt19937_64 gen(test::seed());
  const std::int64_t mods[] = {4, 5, 1000, std::int64_t{1} << 24, (std::int64_t{1} << 32) + 7, std::int64_t{1} << 62};
  constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min();
  constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
  for (int k = 0; k < test::sample_count(20000); ++k) {
    std::int64_t a = static_cast<std::int64_t>(gen()), b = static_cast<std::int64_t>(gen());
    if (k % 7 == 0) a = k % 2 == 0 ? kMin : kMax;
    if (k % 5 == 0) b = static_cast<std::int64_t>(static_cast<std::uint64_t>(a) + gen() % 2001 - 1000);
    const i128 d = static_cast<i128>(a) - static_cast<i128>(b);
    const i128 sat = d > kMax ? kMax : (d < kMin ? kMin : d);
    ASSERT_EQ(detail::saturating_count_diff(a, b), static_cast<std::int64_t>(sat)) << a << " " << b;
    const std::int64_t m = mods[static_cast<std::size_t>(k) % 6];
    i128 r = d % m;
    if (r < 0) r += m;                 // in [0, m)
    if (2 * r > m) r -= m;             // in (−m/2, m/2]
    ASSERT_EQ(detail::wrapped_count_diff(a, b, m), static_cast<std::int64_t>(r)) << a << " " << b << " " << m;
  }
  EXPECT_EQ(detail::wrapping_count_add(kMax, 1), kMin);
}

TEST(AxisEncoder, UnwrapsAModularCounterAndFlagsJumps) {
  // A counter modulo 1000 with a 100-count jump limit, driven by a random walk of the true position (steps up to
  // ±100 counts, many wraps, negative positions): the unwrapped position must be the true one at every reading.
  AxisServoConfig a;
  a.encoder_counts_per_rev = 4096;
  a.encoder_count_modulus = 1000;
  a.encoder_max_jump = 100;
  AxisEncoder enc(a, 0, 10.0, 5e-5);
  EXPECT_EQ(enc.jump_limit(), 100);
  EXPECT_DOUBLE_EQ(enc.rad_per_count(), 2 * kPi / (4096.0 * 10.0));
  std::mt19937_64 gen(test::seed());
  std::int64_t p = -123456;
  enc.reset(enc.counts_to_link(p + 40));  // the expected position selects the turn (40 counts off: within the limit)
  const auto raw = [](std::int64_t x) { return ((x % 1000) + 1000) % 1000; };
  for (int k = 0; k < 5000; ++k) {
    ASSERT_TRUE(enc.read(raw(p), true)) << k;
    ASSERT_EQ(enc.position_counts(), p) << k;
    ASSERT_EQ(enc.position(), static_cast<double>(p) * enc.rad_per_count());
    p += static_cast<std::int64_t>(gen() % 201) - 100;
  }
  const std::int64_t last = enc.position_counts();
  EXPECT_FALSE(enc.read(raw(last + 150), true));  // 150 counts in one tick: a fault (the position follows anyway)
  EXPECT_EQ(enc.position_counts(), last + 150);
  EXPECT_TRUE(enc.read(raw(last + 240), true));   // 90 counts: plausible again
  EXPECT_FALSE(enc.read(raw(last + 240), false));  // the interface's own error flag
  // Motor angle in [0, 2π) from the unwrapped position: −1 count is one count short of a full turn.
  AxisServoConfig b;
  b.encoder_counts_per_rev = 4096;
  AxisEncoder abs_enc(b, 1, 1.0, 5e-5);
  abs_enc.reset(std::nan(""));
  ASSERT_TRUE(abs_enc.read(-1, true));
  EXPECT_DOUBLE_EQ(abs_enc.motor_angle(), 2 * kPi * 4095.0 / 4096.0);
  EXPECT_FALSE(abs_enc.read(4096 * 3 + 1024, false));  // flagged (and a jump), the position follows the reading
  EXPECT_DOUBLE_EQ(abs_enc.motor_angle(), 2 * kPi * 0.25);
}

TEST(VelocityEstimator, LowPassIsTheExactFirstOrderPole) {
  // A constant count rate: v_raw = Δ · rad_per_count / T. The low-pass v_k = v_raw (1 − e^(−2π fc T k)) from
  // rest (the exact first-order pole); without a cutoff v_k = v_raw at once.
  const double rpc = 1e-6, T = 1e-4, fc = 100.0;
  const std::int64_t dc = 37;
  const double v_raw = static_cast<double>(dc) * rpc / T;
  VelocityEstimator filt(rpc, T, fc), raw(rpc, T, 0.0);
  for (int k = 1; k <= 400; ++k) {
    const double v = filt.update(dc);
    EXPECT_NEAR(v, v_raw * (1.0 - std::exp(-2 * kPi * fc * T * k)), 1e-12 * v_raw) << k;
    EXPECT_EQ(raw.update(dc), v_raw);
  }
  filt.reset();
  EXPECT_EQ(filt.velocity(), 0.0);
}

}  // namespace
}  // namespace ddscara
