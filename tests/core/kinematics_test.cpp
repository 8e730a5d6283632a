// Kinematics of eqs. (5)-(10): FK/IK round trips on both branches, the workspace boundary,
// unreachable targets, the Jacobian against finite differences.
#include <ddscara/core/kinematics.hpp>
#include <ddscara/core/presets.hpp>
#include <support/random_states.hpp>

#include <gtest/gtest.h>

#include <cmath>

namespace ddscara {
namespace {

//! The geometry of eqs. (9)-(10) alone: joint limits opened to ±π (IK applies the limits).
RobotParams unlimited(RobotParams p) {
  for (auto& j : p.joints) {
    j.position_min = -M_PI;
    j.position_max = M_PI;
  }
  return p;
}

ScaraModel unequal_arm() {
  RobotParams p = unlimited(paper_ddscara());
  p.joints[0].link_length = 0.25;
  p.joints[1].link_length = 0.15;
  return ScaraModel(p);
}

TEST(Kinematics, ForwardMatchesEquations6And7) {
  const ScaraModel m(paper_ddscara());
  const JointVec<> q(0.3, 1.2);
  const PlanarVec<> p = forward_kinematics(m, q);
  EXPECT_NEAR(p(0), 0.2 * std::cos(0.3) + 0.2 * std::cos(1.5), 1e-15);
  EXPECT_NEAR(p(1), 0.2 * std::sin(0.3) + 0.2 * std::sin(1.5), 1e-15);
}

TEST(Kinematics, RoundTripBothBranchesOverWorkspace) {
  for (const ScaraModel& m : {ScaraModel(unlimited(paper_ddscara())), unequal_arm()}) {
    const double rmin = std::abs(m.link_length()(0) - m.link_length()(1)), rmax = m.link_length().sum();
    for (int ir = 0; ir <= 40; ++ir) {
      // include points 1e-9 m inside both boundaries
      const double r = ir == 0 ? rmin + 1e-9 : ir == 40 ? rmax - 1e-9 : rmin + (rmax - rmin) * ir / 40.0;
      for (int ia = 0; ia < 24; ++ia) {
        const double ang = -M_PI + 2 * M_PI * ia / 24.0;
        const PlanarVec<> target(r * std::cos(ang), r * std::sin(ang));
        if (target.norm() < 1e-6) continue;
        for (int elbow : {+1, -1}) {
          const IkSolution s = inverse_kinematics(m, target, elbow);
          ASSERT_TRUE(s.ok) << "r = " << r;
          EXPECT_LT((forward_kinematics(m, s.q) - target).norm(), 1e-7) << "r = " << r << " elbow " << elbow;
          EXPECT_TRUE(elbow > 0 ? s.q(1) >= 0.0 : s.q(1) <= 0.0);
        }
      }
    }
  }
}

TEST(Kinematics, InverseOfForwardRecoversAngles) {
  const ScaraModel m(unlimited(paper_ddscara()));
  test::Randomizer rnd;
  for (int k = 0; k < test::sample_count(); ++k) {
    const JointVec<> q(rnd.uniform(-3.0, 3.0), rnd.uniform(0.05, 3.0) * (k % 2 ? 1 : -1));
    const IkSolution s = inverse_kinematics(m, forward_kinematics(m, q), q(1) >= 0 ? +1 : -1);
    ASSERT_TRUE(s.ok);
    EXPECT_NEAR(s.q(1), q(1), 1e-9);
    EXPECT_NEAR(std::remainder(s.q(0) - q(0), 2 * M_PI), 0.0, 1e-9);
  }
}

TEST(Kinematics, UnreachableTargetsRejectedWithDistance) {
  const ScaraModel m = unequal_arm();  // annulus 0.10 .. 0.40 m
  const IkSolution far = inverse_kinematics(m, PlanarVec<>(0.5, 0.0));
  EXPECT_FALSE(far.ok);
  EXPECT_NEAR(far.reach.distance_outside, 0.1, 1e-12);
  const IkSolution hole = inverse_kinematics(m, PlanarVec<>(0.03, 0.04));  // r = 0.05
  EXPECT_FALSE(hole.ok);
  EXPECT_NEAR(hole.reach.distance_outside, 0.05, 1e-12);
  EXPECT_FALSE(inverse_kinematics(m, PlanarVec<>(std::nan(""), 0.1)).ok);
  EXPECT_TRUE(reachability(m, PlanarVec<>(0.2, 0.1)).reachable);
}

TEST(Kinematics, JacobianMatchesFiniteDifferences) {
  const ScaraModel m(paper_ddscara());
  test::Randomizer rnd;
  const double h = 1e-7;
  for (int k = 0; k < 50; ++k) {
    const JointVec<> q = rnd.joint(-3, 3);
    const JointMat<> J = jacobian(m, q);
    for (int j = 0; j < 2; ++j) {
      JointVec<> dq = JointVec<>::Zero();
      dq(j) = h;
      const PlanarVec<> col = (forward_kinematics(m, JointVec<>(q + dq)) - forward_kinematics(m, JointVec<>(q - dq))) / (2 * h);
      EXPECT_NEAR(J(0, j), col(0), 1e-7);
      EXPECT_NEAR(J(1, j), col(1), 1e-7);
    }
  }
}

TEST(Kinematics, IkSucceedsExactlyWhenTheBranchIsWithinTheLimits) {
  // Paper arm: shoulder ±170°, elbow ±150°. The unlimited arm's solution (same geometry) decides
  // independently, through within_joint_limits, whether the limited IK must succeed.
  const ScaraModel limited(paper_ddscara()), free_arm(unlimited(paper_ddscara()));
  test::Randomizer rnd;
  int refused = 0, accepted = 0;
  for (int k = 0; k < 400; ++k) {
    const double r = rnd.uniform(0.001, 0.399), ang = rnd.uniform(-M_PI, M_PI);
    const PlanarVec<> p(r * std::cos(ang), r * std::sin(ang));
    for (int elbow : {+1, -1}) {
      const IkSolution g = inverse_kinematics(free_arm, p, elbow);
      ASSERT_TRUE(g.ok);
      const IkSolution s = inverse_kinematics(limited, p, elbow);
      EXPECT_EQ(s.ok, within_joint_limits(limited, g.q)) << p.transpose() << " elbow " << elbow;
      if (s.ok) {
        EXPECT_LT((forward_kinematics(limited, s.q) - p).norm(), 1e-9);
        ++accepted;
      } else {
        EXPECT_NE(s.limit_joint, -1);
        ++refused;
      }
    }
  }
  EXPECT_GT(refused, 0);
  EXPECT_GT(accepted, 0);
}

TEST(Kinematics, JointLimits) {
  const ScaraModel m(paper_ddscara());
  EXPECT_TRUE(within_joint_limits(m, JointVec<>(0.0, 0.0)));
  EXPECT_FALSE(within_joint_limits(m, JointVec<>(0.0, 2.7)));  // elbow limit ±150°
  EXPECT_FALSE(within_joint_limits(m, JointVec<>(std::nan(""), 0.0)));
}

}  // namespace
}  // namespace ddscara
