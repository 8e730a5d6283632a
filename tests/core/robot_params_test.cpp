// RobotParams validation, lumped bodies, presets (Tables 3-4) and TOML robot files.
#include <ddscara/core/presets.hpp>
#include <ddscara/core/scara_model.hpp>
#include <ddscara/io/robot_file.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace ddscara {
namespace {

std::string message_of(const RobotParams& p) {
  std::string why;
  EXPECT_FALSE(p.validate<false>(&why));
  return why;
}

TEST(RobotParams, ValidationNamesFieldValueAndLimit) {
  RobotParams p = paper_ddscara();
  p.joints[1].ratio = 0.5;
  EXPECT_EQ(message_of(p), "joints[1].ratio = 0.5 is invalid: must be >= 1 (1 = direct drive)");
  EXPECT_THROW(ScaraModel{p}, ConfigError);
  p = paper_ddscara();
  p.joints[0].link_length = -0.2;
  EXPECT_NE(message_of(p).find("joints[0].link_length = -0.2"), std::string::npos);
  p = paper_ddscara();
  p.joints[0].resistance = std::nan("");
  EXPECT_NE(message_of(p).find("joints[0].resistance"), std::string::npos);
  p = paper_ddscara();
  p.joints[0].peak_current = 5.0;  // below the continuous 15 A
  EXPECT_NE(message_of(p).find("peak_current"), std::string::npos);
  p = paper_ddscara();
  p.copper_loss_phase_factor = 0.0;
  EXPECT_NE(message_of(p).find("copper_loss_phase_factor"), std::string::npos);
  p = paper_ddscara();
  p.joints[1].position_max = p.joints[1].position_min;
  EXPECT_NE(message_of(p).find("position_max"), std::string::npos);
  EXPECT_TRUE(paper_ddscara().validate<false>());
}

TEST(RobotParams, SingularReflectedInertiaRejected) {
  // Link 0 without mass or inertia, no rotor inertia and a bare link 1: M + diag(J N²) is singular at
  // θ2 = 0, where forward dynamics would divide by zero.
  RobotParams p = paper_ddscara();
  p.joints[0].link_mass = p.joints[0].link_inertia = p.joints[0].rotor_inertia = 0.0;
  p.elbow_body = {};
  p.joints[1].link_inertia = p.joints[1].rotor_inertia = 0.0;
  p.payload = {};
  EXPECT_NE(message_of(p).find("det(M(θ2) + diag(J N²)) at θ2 = 0"), std::string::npos) << message_of(p);
  p.joints[0].rotor_inertia = 1e-3;  // a rotor on joint 0 makes it regular
  EXPECT_TRUE(p.validate<false>());
}

TEST(RobotParams, LumpedBodiesFoldByParallelAxisTheorem) {
  // A point mass at the tip of a massless link: effective inertia about the joint = m L².
  RobotParams p = paper_ddscara();
  p.joints[1].link_mass = 0.0;
  p.joints[1].link_inertia = 0.0;
  p.payload = LumpedBody{2.0, 0.0};
  const EffectiveLink e = effective_link(p, 1);
  EXPECT_NEAR(e.mass, 2.0, 1e-15);
  EXPECT_NEAR(e.com_distance, p.joints[1].link_length, 1e-15);
  EXPECT_NEAR(e.inertia, 0.0, 1e-15);
  // Inertia about the joint is conserved by folding: I_eff + m_eff Lc_eff² = Σ (I + m d²).
  const RobotParams q = paper_ddscara();
  const EffectiveLink e0 = effective_link(q, 0);
  const auto& j0 = q.joints[0];
  const double about_joint = j0.link_inertia + j0.link_mass * j0.com_distance * j0.com_distance + q.elbow_body.inertia +
                             q.elbow_body.mass * j0.link_length * j0.link_length;
  EXPECT_NEAR(e0.inertia + e0.mass * e0.com_distance * e0.com_distance, about_joint, 1e-14);
}

TEST(Presets, PaperFiguresFromTables3And4) {
  const RobotParams p = paper_ddscara();
  EXPECT_EQ(p.joints[0].link_length, 0.2);
  EXPECT_EQ(p.joints[1].link_length, 0.2);
  EXPECT_EQ(p.joints[0].com_distance, 0.095);
  EXPECT_EQ(p.joints[1].com_distance, 0.091);
  EXPECT_EQ(p.joints[0].link_mass, 1.55);
  EXPECT_EQ(p.joints[1].link_mass, 0.73);
  EXPECT_EQ(p.payload.mass, 1.55);
  EXPECT_EQ(p.elbow_body.mass, 2.15);
  EXPECT_EQ(p.joints[0].torque_constant, 2.0);
  EXPECT_EQ(p.joints[1].torque_constant, 0.7);
  EXPECT_EQ(p.joints[0].resistance, 0.69);
  EXPECT_EQ(p.joints[1].resistance, 0.83);
  EXPECT_EQ(p.joints[0].continuous_current, 15.0);
  EXPECT_EQ(p.joints[0].peak_current, 30.0);
  EXPECT_EQ(p.joints[0].ratio, 1.0);
  EXPECT_EQ(paper_reducer(100).joints[1].ratio, 100.0);
  EXPECT_THROW(paper_reducer(0.5), ConfigError);
}

class RobotFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("ddscara_robot_file_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path(name)) << text;
    return path(name);
  }
  static std::string load_error(const std::string& file) {
    try {
      load_robot(file);
    } catch (const RobotFileError& e) {
      return e.what();
    }
    return "";
  }
  std::filesystem::path dir_;
};

TEST_F(RobotFile, SaveLoadRoundTripIsExact) {
  RobotParams p = paper_reducer(37.5);
  p.payload = LumpedBody{0.123456789012345, 1.0 / 3.0};
  p.copper_loss_phase_factor = 3.0;
  save_robot(p, path("r.toml"));
  const RobotParams q = load_robot(path("r.toml"));
  for (int i = 0; i < 2; ++i) {
    const auto& a = p.joints[i];
    const auto& b = q.joints[i];
    EXPECT_EQ(a.link_length, b.link_length);
    EXPECT_EQ(a.com_distance, b.com_distance);
    EXPECT_EQ(a.link_inertia, b.link_inertia);
    EXPECT_EQ(a.rotor_inertia, b.rotor_inertia);
    EXPECT_EQ(a.ratio, b.ratio);
    EXPECT_EQ(a.coulomb, b.coulomb);
    EXPECT_EQ(a.torque_constant, b.torque_constant);
    EXPECT_EQ(a.inductance, b.inductance);
    EXPECT_EQ(a.torque_limit, b.torque_limit);
    EXPECT_EQ(a.position_min, b.position_min);
    EXPECT_EQ(a.position_max, b.position_max);
  }
  EXPECT_EQ(q.payload.mass, p.payload.mass);
  EXPECT_EQ(q.payload.inertia, p.payload.inertia);
  EXPECT_EQ(q.copper_loss_phase_factor, 3.0);
  // Atomic write: nothing but the target is left in the folder.
  int files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir_)) ++files;
  EXPECT_EQ(files, 1);
}

TEST_F(RobotFile, PresetWithOverrides) {
  const RobotParams p = load_robot(write("o.toml", "preset = \"paper_ddscara\"\n[payload]\nmass = 0.5\n"));
  EXPECT_EQ(p.payload.mass, 0.5);
  EXPECT_EQ(p.joints[0].torque_constant, 2.0);
}

TEST_F(RobotFile, ErrorsNameFileKeyAndProblem) {
  const std::string f1 = write("bad_range.toml", "[joint1]\nratio = 0.5\n");
  EXPECT_EQ(load_error(f1), f1 + ": joint1.ratio = 0.5 is invalid: must be >= 1 (1 = direct drive)");
  const std::string f2 = write("typo.toml", "[joint0]\nlink_lenght = 0.2\n");
  EXPECT_EQ(load_error(f2), f2 + ": joint0.link_lenght: unknown key");
  const std::string f3 = write("type.toml", "[joint0]\nlink_length = \"long\"\n");
  EXPECT_NE(load_error(f3).find("joint0.link_length (line 2): expected a number"), std::string::npos) << load_error(f3);
  const std::string f4 = write("syntax.toml", "[joint0\n");
  EXPECT_NE(load_error(f4).find(f4 + ": line 1"), std::string::npos) << load_error(f4);
  EXPECT_NE(load_error(path("missing.toml")).find("cannot open"), std::string::npos);
  const std::string f6 = write("none.toml", "preset = \"none\"\n[joint0]\nlink_length = 0.2\n");
  EXPECT_NE(load_error(f6).find("joint0.com_distance: missing"), std::string::npos) << load_error(f6);
  const std::string f5 = write("preset.toml", "preset = \"scara9000\"\n");
  EXPECT_NE(load_error(f5).find("preset = \"scara9000\" is invalid"), std::string::npos);
}

TEST_F(RobotFile, FailedSaveLeavesTargetUntouched) {
  RobotParams bad = paper_ddscara();
  bad.joints[0].ratio = 0.0;
  write("keep.toml", "# original\n");
  EXPECT_THROW(save_robot(bad, path("keep.toml")), ConfigError);
  std::ifstream in(path("keep.toml"));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "# original");
  EXPECT_THROW(save_robot(paper_ddscara(), path("no/such/dir/r.toml")), RobotFileError);
}

}  // namespace
}  // namespace ddscara
