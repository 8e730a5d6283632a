// Servo configuration (include/ddscara/servo/servo_config.hpp, paper_design.hpp): ConfigError messages naming
// field, value and limit, the conditional inductance check, and the paper design rule of the velocity gains.
#include "servo_test_support.hpp"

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
#include <string>

namespace ddscara {
namespace {

using namespace servo_test;  // NOLINT: test TU

TEST(Servo, ConfigurationErrorsNameFieldValueAndLimit) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  EXPECT_EQ(config_error(m, c), "");
  ServoConfig b = c;
  b.current_loop_rate = 0.0;
  EXPECT_NE(config_error(m, b).find("current_loop_rate = 0"), std::string::npos) << config_error(m, b);
  b = c;
  b.outer_loop_divider = 0;
  EXPECT_NE(config_error(m, b).find("outer_loop_divider = 0"), std::string::npos);
  b = c;
  b.axes[1].continuous_current = 40.0;
  EXPECT_NE(config_error(m, b).find("axes[1].continuous_current = 40"), std::string::npos) << config_error(m, b);
  b = c;
  b.axes[0].following_error_limit = -1.0;
  EXPECT_NE(config_error(m, b).find("axes[0].following_error_limit = -1"), std::string::npos);
  b = c;
  b.axes[0].filters.slots[1].schedule = PostureSchedule::constant(BiquadParams{2 * kPi * 272.0, 0.0, 2 * kPi * 272.0, 0.0});
  const std::string msg = config_error(m, b);
  EXPECT_NE(msg.find("axes[0].filters.slots[1]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("xp = 0"), std::string::npos) << msg;
  // Filter frequencies are checked against the OUTER loop rate, where the bank runs.
  b = c;
  b.outer_loop_divider = 40;  // 500 Hz: the 272 Hz notch is above 0.45 x 500 Hz
  // The Elastic default's 400 Hz reference filter is refused first at that rate (< 0.05 x 500 Hz) ...
  EXPECT_NE(config_error(m, b).find("dff_elastic.reference_filter_cutoff = 400"), std::string::npos)
      << config_error(m, b);
  b.dff_model = DffModel::Rigid;  // ... with eq. (25) the filter bank's own limit shows
  EXPECT_NE(config_error(m, b).find("0.45 fs"), std::string::npos) << config_error(m, b);
  // A huge finite velocity_limit: the derived jump limit would not fit an int64 (the old cast was UB).
  b = c;
  b.axes[0].velocity_limit = 1e300;
  EXPECT_NE(config_error(m, b).find("axes[0].velocity_limit = 1e+300"), std::string::npos) << config_error(m, b);
  EXPECT_NE(config_error(m, b).find("< 2^62"), std::string::npos) << config_error(m, b);
  b.axes[0].encoder_max_jump = 100000;  // an explicit jump limit needs no derived term
  EXPECT_EQ(config_error(m, b), "");
  b = c;
  b.axes[1].encoder_max_jump = std::numeric_limits<std::int64_t>::max();
  EXPECT_NE(config_error(m, b).find("axes[1].encoder_max_jump"), std::string::npos) << config_error(m, b);
  b = c;
  b.axes[0].encoder_count_modulus = 3;
  EXPECT_NE(config_error(m, b).find("axes[0].encoder_count_modulus = 3"), std::string::npos) << config_error(m, b);
  b.axes[0].encoder_count_modulus = 8000;  // < 2 x the derived 5343-count jump limit
  EXPECT_NE(config_error(m, b).find("> 2 x the per-tick jump limit"), std::string::npos) << config_error(m, b);
  b = c;
  b.axes[1].i2t_reset_level = 0.0;
  EXPECT_NE(config_error(m, b).find("axes[1].i2t_reset_level = 0"), std::string::npos) << config_error(m, b);
}

TEST(Servo, DqDecouplingInductanceIsValidatedWhenUsed) {
  const ScaraModel m = paper_model();
  ServoConfig c = ServoConfig::paper_default(m);
  EXPECT_EQ(c.axes[0].inductance, m.params().joints[0].inductance);  // from JointParams
  EXPECT_EQ(c.axes[1].inductance, m.params().joints[1].inductance);
  c.current_input = CurrentInput::PhaseCurrents;
  EXPECT_TRUE(c.dq_decoupling);
  EXPECT_EQ(config_error(m, c), "");
  c.axes[1].inductance = 0.0;
  std::string msg = config_error(m, c);
  EXPECT_NE(msg.find("ServoConfig.axes[1].inductance = 0 is invalid: must be > 0 H"), std::string::npos) << msg;
  EXPECT_NE(msg.find("dq_decoupling"), std::string::npos) << msg;
  c.axes[1].inductance = std::nan("");
  EXPECT_NE(config_error(m, c).find("axes[1].inductance = nan"), std::string::npos) << config_error(m, c);
  // Not used: 0 is accepted (decoupling off, or the q-axis input), a negative or NaN value is not.
  c.axes[1].inductance = 0.0;
  c.dq_decoupling = false;
  EXPECT_EQ(config_error(m, c), "");
  c.dq_decoupling = true;
  c.current_input = CurrentInput::QAxis;
  EXPECT_EQ(config_error(m, c), "");
  c.axes[0].inductance = -1e-3;
  msg = config_error(m, c);
  EXPECT_NE(msg.find("ServoConfig.axes[0].inductance = -0.001 is invalid: must be >= 0 H"), std::string::npos) << msg;
}

TEST(Servo, PaperDefaultVelocityGainsUseLockedAxisInertia) {
  // Design rule Kvp = A_ii(47°) ωv / (N Kt), Kvi = Kvp ωv / 8, ωv = 2π·40 Hz, A = reflected_mass_matrix.
  const ScaraModel m = paper_model();
  const ServoConfig c = ServoConfig::paper_default(m);
  const JointMat<> A = reflected_mass_matrix<double>(m, JointVec<>(0.0, 47.0 * kPi / 180.0));
  const double wv = 2 * kPi * 40.0;
  for (int i = 0; i < 2; ++i) {
    const auto& a = c.axes[static_cast<std::size_t>(i)];
    const double kvp = A(i, i) * wv / (m.ratio()(i) * m.torque_constant()(i));
    EXPECT_NEAR(a.velocity_gain, kvp, 1e-12 * kvp) << i;
    EXPECT_NEAR(a.velocity_integral_gain, kvp * wv / 8.0, 1e-9 * kvp * wv) << i;
  }
}

}  // namespace
}  // namespace ddscara
