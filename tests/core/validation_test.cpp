// Bad input to the core is an error that names the value (issue 10): S-curve time and NaN
// sampling, inverse kinematics / reachability within the joint limits, elbow values, continuous
// sequences, copper-loss options, plausibility bounds of robot descriptions and robot-file errors.
#include <ddscara/core/copper_loss.hpp>
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/plausibility.hpp>
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scurve.hpp>
#include <ddscara/core/trajectory.hpp>
#include <ddscara/io/robot_file.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <unistd.h>

namespace {

using ddscara::ConfigError;
using ddscara::IkStatus;
using ddscara::JointVec;
using ddscara::PlanarVec;
using ddscara::ScaraModel;

constexpr double kDeg = std::numbers::pi / 180.0;

//! Expects `f` to throw ConfigError whose message contains every fragment.
template <typename F>
void expect_config_error(F&& f, std::initializer_list<const char*> fragments) {
  try {
    f();
    ADD_FAILURE() << "no ConfigError";
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    for (const char* s : fragments) EXPECT_NE(what.find(s), std::string::npos) << "'" << s << "' not in: " << what;
  }
}

//! L1 = L2 = 0.2 m with the elbow limited to ±150° and the shoulder to ±90°.
ScaraModel limited_arm() {
  ddscara::RobotParams p = ddscara::paper_ddscara();
  p.joints[1].position_min = -150.0 * kDeg;
  p.joints[1].position_max = 150.0 * kDeg;
  p.joints[0].position_min = -90.0 * kDeg;
  p.joints[0].position_max = 90.0 * kDeg;
  return ScaraModel(p);
}

TEST(ScurveValidation, TinyMotionTimeAndJerkOverflowAreErrors) {
  const JointVec<> a(0.0, 0.0), b(1.0, 1.0);
  expect_config_error([&] { ddscara::ScurveTrajectory(a, b, 1e-300); }, {"tm = 1e-300", "1e-06"});
  // alpha so small that A / (alpha tm / 4) overflows.
  expect_config_error([&] { ddscara::ScurveTrajectory(a, b, 0.5, 1e-310); }, {"alpha = ", "peak jerk"});
  // The smallest accepted tm gives finite peaks.
  const ddscara::ScurveTrajectory s(a, b, ddscara::kMinScurveDuration);
  EXPECT_TRUE(std::isfinite(s.profile().peak_jerk()));
}

TEST(ScurveValidation, NaNTimeSamplesAsNaNNotAsTheStart) {
  const ddscara::ScurveTrajectory s(JointVec<>(0.1, 0.2), JointVec<>(1.0, 1.0), 0.5);
  EXPECT_TRUE(s.sample(std::nan("")).q.array().isNaN().all());
  ddscara::TrajectorySequence seq;
  seq.add_move(s).add_rest(0.2);
  EXPECT_TRUE(seq.sample(std::nan("")).q.array().isNaN().all());
  EXPECT_EQ(s.sample(-1.0).q, JointVec<>(0.1, 0.2));  // before the start: held (unchanged)
}

TEST(SequenceValidation, DiscontinuousMovesAreRejected) {
  ddscara::TrajectorySequence seq;
  seq.add_move(ddscara::ScurveTrajectory(JointVec<>(0.0, 0.0), JointVec<>(1.0, 0.5), 0.3));
  seq.add_rest(0.1);
  expect_config_error([&] { seq.add_move(ddscara::ScurveTrajectory(JointVec<>(0.0, 0.0), JointVec<>(0.2, 0.2), 0.3)); },
                      {"segment 2 start q[0] = 0", "must equal the end of the sequence, 1 rad"});
  // Continuous: accepted.
  seq.add_move(ddscara::ScurveTrajectory(JointVec<>(1.0, 0.5), JointVec<>(0.0, 0.0), 0.3));
  EXPECT_EQ(seq.size(), 3u);
}

TEST(KinematicsLimits, WorkspaceAnnulusFollowsTheElbowLimits) {
  const ScaraModel m = limited_arm();
  const ddscara::WorkspaceAnnulus w = ddscara::workspace_annulus(m);
  // r² = L1² + L2² + 2 L1 L2 cos 150°, L1 = L2 = 0.2 m: r = 0.4 sin(15°) (independent closed form).
  EXPECT_NEAR(w.radius_min, 0.4 * std::sin(15.0 * kDeg), 1e-12);
  EXPECT_NEAR(w.radius_max, 0.4, 1e-12);
  // Unlimited elbow: the geometric annulus.
  ddscara::RobotParams unlimited = ddscara::paper_ddscara();
  unlimited.joints[1].position_min = -std::numbers::pi;
  unlimited.joints[1].position_max = std::numbers::pi;
  const ScaraModel free_arm(unlimited);
  EXPECT_NEAR(ddscara::workspace_annulus(free_arm).radius_min, 0.0, 1e-12);
}

TEST(KinematicsLimits, IkRefusesAnElbowAngleOutsideItsLimitsAndNamesIt) {
  const ScaraModel m = limited_arm();
  // A point built from θ2 = 177° (r = 0.4 cos 88.5° = 0.0105 m): inside the geometric annulus [0, 0.4] m,
  // outside the ±150° elbow's [0.1035, 0.4] m.
  const PlanarVec<> p = ddscara::forward_kinematics(m, JointVec<>(0.3, 177.0 * kDeg));
  const ddscara::IkSolution s = ddscara::inverse_kinematics(m, p, +1);
  EXPECT_FALSE(s.ok);
  EXPECT_EQ(s.status, IkStatus::OutsideWorkspace);
  EXPECT_EQ(s.limit_joint, 1);
  EXPECT_NEAR(s.q(1), 177.0 * kDeg, 1e-9);  // the angle the limit excludes is reported
  const ddscara::Reachability r = ddscara::reachability(m, p);
  EXPECT_FALSE(r.reachable);
  EXPECT_EQ(r.limiting_joint, 1);
  const std::string why = ddscara::describe_ik_failure(m, p, 1, s);
  EXPECT_NE(why.find("elbow limits [-150, 150] deg"), std::string::npos) << why;
  EXPECT_NE(why.find("outside the workspace [0.103528, 0.4] m"), std::string::npos) << why;
}

TEST(KinematicsLimits, ShoulderLimitExcludesOneBranchAndTheOtherIsReported) {
  const ScaraModel m = limited_arm();
  // θ = (80°, 60°) is inside the limits; its elbow -1 mirror needs θ1 = 80° + 60° + ... > 90°.
  const JointVec<> q(80.0 * kDeg, 60.0 * kDeg);
  const PlanarVec<> p = ddscara::forward_kinematics(m, q);
  const ddscara::IkSolution up = ddscara::inverse_kinematics(m, p, +1);
  ASSERT_TRUE(up.ok);
  EXPECT_NEAR(up.q(0), q(0), 1e-9);
  EXPECT_NEAR(up.q(1), q(1), 1e-9);
  const ddscara::IkSolution down = ddscara::inverse_kinematics(m, p, -1);
  EXPECT_FALSE(down.ok);
  EXPECT_EQ(down.status, IkStatus::JointLimit);
  EXPECT_EQ(down.limit_joint, 0);
  EXPECT_NEAR(down.q(0), 140.0 * kDeg, 1e-9);  // θ1' = θ1 + θ2 (mirror about the line to p)
  EXPECT_TRUE(down.reach.reachable);            // the +1 branch reaches it
  const std::string why = ddscara::describe_ik_failure(m, p, -1, down);
  EXPECT_NE(why.find("theta1 = 140"), std::string::npos) << why;
  EXPECT_NE(why.find("joint 0's limits [-90, 90] deg"), std::string::npos) << why;
  EXPECT_NE(why.find("other elbow branch"), std::string::npos) << why;
  // A point behind the shoulder: no branch fits θ1 in ±90°.
  const PlanarVec<> behind(-0.3, 0.0);
  const ddscara::Reachability r = ddscara::reachability(m, behind);
  EXPECT_FALSE(r.reachable);
  EXPECT_EQ(r.limiting_joint, 0);
  EXPECT_EQ(r.distance_outside, 0.0);
}

TEST(KinematicsLimits, ElbowMustBePlusOrMinusOne) {
  const ScaraModel m(ddscara::paper_ddscara());
  for (int elbow : {0, 5, -2}) {
    const ddscara::IkSolution s = ddscara::inverse_kinematics(m, PlanarVec<>(0.2, 0.1), elbow);
    EXPECT_FALSE(s.ok) << elbow;
    EXPECT_EQ(s.status, IkStatus::InvalidElbow) << elbow;
    const std::string why = ddscara::describe_ik_failure(m, PlanarVec<>(0.2, 0.1), elbow, s);
    EXPECT_NE(why.find("elbow = " + std::to_string(elbow) + " is invalid: must be +1 or -1"), std::string::npos) << why;
  }
}

TEST(CopperLossValidation, NegativeOrNaNToleranceAndWidthAreErrors) {
  const ScaraModel m(ddscara::paper_ddscara());
  const ddscara::ScurveTrajectory s(JointVec<>(0.0, 0.5), JointVec<>(0.5, 1.0), 0.4);
  ddscara::CopperLossOptions o;
  o.rtol = -1.0;
  expect_config_error([&] { ddscara::copper_loss(m, s, o); }, {"CopperLossOptions.rtol = -1 is invalid"});
  o.rtol = std::nan("");
  expect_config_error([&] { ddscara::copper_loss(m, s, o); }, {"CopperLossOptions.rtol = nan"});
  o = {};
  o.coulomb_width = -0.1;
  expect_config_error([&] { ddscara::copper_loss(m, s, o); }, {"CopperLossOptions.coulomb_width = -0.1"});
  o = {};
  o.max_panels_per_piece = 1 << 30;
  expect_config_error([&] { ddscara::copper_loss(m, s, o); }, {"max_panels_per_piece", "kMaxCopperLossPanels"});
}

TEST(Plausibility, UnitSlipsAreCaughtWithTheLikelyUnit) {
  ddscara::RobotParams p = ddscara::paper_ddscara();
  EXPECT_NO_THROW(ddscara::check_plausible(p));
  EXPECT_NO_THROW(ddscara::check_plausible(ddscara::paper_reducer(100.0)));
  p.joints[0].link_length = 200.0;  // mm written as m
  expect_config_error([&] { ddscara::check_plausible(p); },
                      {"joints[0].link_length = 200 is invalid: must be <= 5 m", "millimetres: 0.2 m"});
  p = ddscara::paper_ddscara();
  p.joints[1].position_max = 150.0;  // degrees written as rad
  expect_config_error([&] { ddscara::check_plausible(p); }, {"joints[1].position_max = 150", "degrees: 2.61799"});
  p = ddscara::paper_ddscara();
  p.payload.mass = 1e30;
  expect_config_error([&] { ddscara::check_plausible(p); }, {"payload.mass = 1e+30", "<= 1000 kg"});
  // Wider bounds accept it.
  ddscara::PlausibilityBounds wide;
  wide.max_mass = 1e31;
  EXPECT_NO_THROW(ddscara::check_plausible(p, wide));
}

TEST(Plausibility, HugePayloadIsNamedInsteadOfASingularDeterminant) {
  ddscara::RobotParams p = ddscara::paper_ddscara();
  p.payload.mass = 1e30;
  expect_config_error([&] { (void)p.validate<true>(); },
                      {"payload.mass = 1e+30 is invalid", "well conditioned", "outweighs the rest", "kg?"});
  // A genuinely singular arm (no inertia about joint 0 apart from link 1) keeps its message.
  ddscara::RobotParams q = ddscara::paper_ddscara();
  q.joints[0].link_mass = q.joints[0].link_inertia = q.joints[0].rotor_inertia = 0.0;
  q.joints[0].com_distance = 0.0;
  q.elbow_body = {};
  q.joints[1].link_inertia = q.joints[1].rotor_inertia = 0.0;
  q.payload = {};
  expect_config_error([&] { (void)q.validate<true>(); }, {"det(M(θ2) + diag(J N²))"});
}

class RobotFileErrors : public ::testing::Test {
 protected:
  std::filesystem::path dir_ = std::filesystem::temp_directory_path() / ("ddscara_val_" + std::to_string(::getpid()));
  void SetUp() override { std::filesystem::create_directories(dir_); }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    const auto p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }
};

TEST_F(RobotFileErrors, DirectoryDeviceAndEmptyFileAreNamed) {
  expect_config_error([&] { ddscara::load_robot(dir_.string()); }, {"is a directory"});
  expect_config_error([&] { ddscara::load_robot("/dev/null"); }, {"/dev/null", "not a regular file"});
  expect_config_error([&] { ddscara::load_robot(write("empty.toml", "\n  \n")); }, {"is empty"});
  expect_config_error([&] { ddscara::load_robot((dir_ / "missing.toml").string()); }, {"file not found"});
}

TEST_F(RobotFileErrors, ImplausibleFilesAreRejectedUnlessAllowed) {
  const std::string f = write("mm.toml", "[joint0]\nlink_length = 200\ncom_distance = 95\n");
  expect_config_error([&] { ddscara::load_robot(f); }, {"mm.toml: joint0.link_length = 200", "millimetres"});
  ddscara::RobotFileOptions o;
  o.allow_implausible = true;
  EXPECT_EQ(ddscara::load_robot(f, o).joints[0].link_length, 200.0);
}

}  // namespace
